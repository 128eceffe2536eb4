// Importers of foreign calibration formats (EuRoC/ASL sensor.yaml, Kalibr camchain + imu.yaml)
// and dataset rig resolution. Foreign files may carry keys we do not use, so their maps are read
// leniently; every key we do use is type-checked like rig.yaml.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>
#include <sstream>

#include <fmt/format.h>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "yaml_reader.h"

namespace vinsm {

using config_internal::YamlMap;
using config_internal::YamlValue;
namespace fs = std::filesystem;

namespace {

YamlValue LoadYamlFile(const std::string& path) {
  return YamlValue(config_internal::ParseYamlText(config_internal::ReadTextFile(path), path), path,
                   "");
}

std::pair<int, int> ReadResolution(const YamlValue& v) {
  if (!v.IsList() || v.size() != 2) v.Fail("a list of 2 integers [width, height]");
  return {v.At(0).AsInt(), v.At(1).AsInt()};
}

// ---- EuRoC / ASL ----------------------------------------------------------------------------

struct EurocCamera {
  std::string folder;
  CameraIntrinsics intrinsics;
  Pose3 T_body_cam;
  double rate_hz = 20.0;
};

Pose3 ReadEurocTransform(const YamlValue& value) {
  const YamlMap m(value, {});
  const int rows = m.Required("rows").AsInt();
  const int cols = m.Required("cols").AsInt();
  if (rows != 4 || cols != 4) {
    value.FailMessage(
        fmt::format("expected a 4x4 matrix (rows: 4, cols: 4), got {}x{}", rows, cols));
  }
  const std::vector<double> d = m.Required("data").AsDoubleList(16, "(row-major 4x4)");
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = d[static_cast<std::size_t>(4 * r + c)];
  }
  return value.ToRigidTransform(T);
}

void CheckSensorType(const YamlMap& m, const char* expected) {
  if (const auto t = m.Optional("sensor_type")) {
    if (t->AsString() != expected) t->Fail(std::string("sensor_type ") + expected);
  }
}

EurocCamera ReadEurocCamera(const std::string& path, const std::string& folder) {
  const YamlMap m(LoadYamlFile(path), {});
  CheckSensorType(m, "camera");
  EurocCamera cam;
  cam.folder = folder;
  cam.T_body_cam = ReadEurocTransform(m.Required("T_BS"));
  cam.rate_hz = m.Required("rate_hz").AsDouble();
  const auto [w, h] = ReadResolution(m.Required("resolution"));
  cam.intrinsics.width = w;
  cam.intrinsics.height = h;
  const YamlValue model = m.Required("camera_model");
  if (model.AsString() != "pinhole") model.Fail("camera_model pinhole");
  const std::vector<double> k = m.Required("intrinsics").AsDoubleList(4, "[fu, fv, cu, cv]");
  cam.intrinsics.fx = k[0];
  cam.intrinsics.fy = k[1];
  cam.intrinsics.cx = k[2];
  cam.intrinsics.cy = k[3];
  const YamlValue dist_model = m.Required("distortion_model");
  const std::string dm = dist_model.AsString();
  if (dm == "radial-tangential" || dm == "radtan") {
    cam.intrinsics.model = "pinhole-radtan";
  } else if (dm == "equidistant") {
    cam.intrinsics.model = "equidistant";
  } else {
    dist_model.Fail("distortion_model radial-tangential or equidistant");
  }
  cam.intrinsics.distortion = m.Required("distortion_coefficients").AsDoubleList();
  return cam;
}

// The two EuRoC layouts: DIR/camN/sensor.yaml (a mav0 folder) or DIR/camN.yaml (a calibration
// folder). Returns (N, folder name, file) sorted by N.
struct SensorFile {
  int index;
  std::string folder;
  std::string path;
};

std::vector<SensorFile> FindEurocCameras(const fs::path& dir) {
  std::vector<SensorFile> in_folders;
  std::vector<SensorFile> flat;
  static const std::regex kFolder("cam([0-9]+)");
  static const std::regex kFile("cam([0-9]+)\\.yaml");
  std::smatch match;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && std::regex_match(name, match, kFolder) &&
        fs::is_regular_file(entry.path() / "sensor.yaml")) {
      in_folders.push_back({std::stoi(match[1]), name, (entry.path() / "sensor.yaml").string()});
    } else if (entry.is_regular_file() && std::regex_match(name, match, kFile)) {
      flat.push_back({std::stoi(match[1]), "cam" + match[1].str(), entry.path().string()});
    }
  }
  std::vector<SensorFile> found = in_folders.empty() ? flat : in_folders;
  std::sort(found.begin(), found.end(),
            [](const SensorFile& a, const SensorFile& b) { return a.index < b.index; });
  return found;
}

std::string FindEurocImu(const fs::path& dir) {
  if (fs::is_regular_file(dir / "imu0" / "sensor.yaml"))
    return (dir / "imu0" / "sensor.yaml").string();
  if (fs::is_regular_file(dir / "imu0.yaml")) return (dir / "imu0.yaml").string();
  return "";
}

ImuCalib ReadEurocImu(const std::string& path, Pose3* T_body_imu) {
  const YamlMap m(LoadYamlFile(path), {});
  CheckSensorType(m, "imu");
  ImuCalib imu;
  imu.rate_hz = m.Required("rate_hz").AsDouble();
  imu.gyro_noise_density = m.Required("gyroscope_noise_density").AsDouble();
  imu.gyro_random_walk = m.Required("gyroscope_random_walk").AsDouble();
  imu.accel_noise_density = m.Required("accelerometer_noise_density").AsDouble();
  imu.accel_random_walk = m.Required("accelerometer_random_walk").AsDouble();
  imu.topic = "/imu0";
  imu.folder = "imu0";
  *T_body_imu = Pose3::Identity();
  if (const auto t = m.Optional("T_BS")) *T_body_imu = ReadEurocTransform(*t);
  return imu;
}

ModuleCalib MonoModule(const std::string& id, const CameraIntrinsics& intrinsics,
                       const Pose3& T_imu_cam) {
  ModuleCalib m;
  m.id = id;
  m.type = ModuleType::kMono;
  m.cam0 = intrinsics;
  m.T_imu_cam = T_imu_cam;
  m.folder = id;
  m.image_topic = "/" + id + "/image_raw";
  return m;
}

// ---- Kalibr ---------------------------------------------------------------------------------

struct KalibrCamera {
  std::string name;
  CameraIntrinsics intrinsics;
  Pose3 T_imu_cam;
  std::optional<Pose3> T_cn_cnm1;
  double timeshift = 0.0;
  std::string topic;
  YamlValue where;
};

KalibrCamera ReadKalibrCamera(const std::string& name, const YamlValue& value) {
  const YamlMap m(value, {});
  KalibrCamera cam{name, {}, {}, std::nullopt, 0.0, "/" + name + "/image_raw", value};
  const YamlValue model = m.Required("camera_model");
  if (model.AsString() != "pinhole") {
    model.Fail(
        "camera_model pinhole (vinsm has no omnidirectional/unified model; recalibrate "
        "with pinhole-radtan or pinhole-equi)");
  }
  const std::vector<double> k = m.Required("intrinsics").AsDoubleList(4, "[fu, fv, pu, pv]");
  cam.intrinsics.fx = k[0];
  cam.intrinsics.fy = k[1];
  cam.intrinsics.cx = k[2];
  cam.intrinsics.cy = k[3];
  const YamlValue dist_model = m.Required("distortion_model");
  const std::string dm = dist_model.AsString();
  if (dm == "radtan") {
    cam.intrinsics.model = "pinhole-radtan";
  } else if (dm == "equidistant") {
    cam.intrinsics.model = "equidistant";
  } else if (dm == "none") {
    cam.intrinsics.model = "pinhole-radtan";
  } else {
    dist_model.Fail("distortion_model radtan, equidistant or none");
  }
  if (const auto d = m.Optional("distortion_coeffs")) cam.intrinsics.distortion = d->AsDoubleList();
  const auto [w, h] = ReadResolution(m.Required("resolution"));
  cam.intrinsics.width = w;
  cam.intrinsics.height = h;
  // Kalibr's T_cam_imu maps IMU points into the camera: T_imu_cam is its inverse.
  cam.T_imu_cam = m.Required("T_cam_imu").AsRigidTransform().Inverse();
  if (const auto t = m.Optional("T_cn_cnm1")) cam.T_cn_cnm1 = t->AsRigidTransform();
  // Kalibr: t_imu = t_cam + timeshift_cam_imu, i.e. exactly vinsm's t_d.
  m.Read("timeshift_cam_imu", &cam.timeshift);
  m.Read("rostopic", &cam.topic);
  return cam;
}

// T_cn_cnm1 is redundant with both T_cam_imu; a large disagreement means a broken file.
void CheckStereoChain(const KalibrCamera& left, const KalibrCamera& right) {
  const Pose3 from_imu = right.T_imu_cam.Inverse() * left.T_imu_cam;  // T_right_left
  const Pose3& chain = *right.T_cn_cnm1;
  const double dp = (from_imu.p - chain.p).norm();
  const double dr = from_imu.q.angularDistance(chain.q);
  if (dp > 1e-3 || dr > 1e-3) {
    right.where.FailMessage(fmt::format(
        "T_cn_cnm1 disagrees with T_cam_imu of {} and {} by {:.4g} m / {:.4g} rad (expected "
        "agreement within 1 mm / 1 mrad)",
        left.name, right.name, dp, dr));
  }
}

}  // namespace

RigConfig ImportEurocRig(const std::string& mav0_dir) {
  fs::path dir(mav0_dir);
  if (!fs::is_directory(dir))
    throw Error(mav0_dir + ": not a directory (expected an EuRoC mav0 folder)");
  std::vector<SensorFile> cams = FindEurocCameras(dir);
  if (cams.empty() && fs::is_directory(dir / "mav0")) {
    dir /= "mav0";
    cams = FindEurocCameras(dir);
  }
  if (cams.empty()) {
    throw Error(mav0_dir +
                ": no EuRoC camera calibration found (expected camN/sensor.yaml or camN.yaml)");
  }
  const std::string imu_path = FindEurocImu(dir);
  if (imu_path.empty()) {
    throw Error(mav0_dir +
                ": no EuRoC IMU calibration found (expected imu0/sensor.yaml or imu0.yaml)");
  }
  RigConfig rig;
  rig.source = mav0_dir;
  Pose3 T_body_imu;
  rig.imu = ReadEurocImu(imu_path, &T_body_imu);
  // EuRoC extrinsics are relative to the body frame; vinsm's body is the IMU.
  const Pose3 T_imu_body = T_body_imu.Inverse();

  std::vector<EurocCamera> read;
  read.reserve(cams.size());
  for (const SensorFile& f : cams) read.push_back(ReadEurocCamera(f.path, f.folder));
  std::size_t next = 0;
  if (read.size() >= 2 && read[0].folder == "cam0" && read[1].folder == "cam1") {
    ModuleCalib m = MonoModule("cam0", read[0].intrinsics, T_imu_body * read[0].T_body_cam);
    m.type = ModuleType::kStereo;
    m.rate_hz = read[0].rate_hz;
    m.cam1 = read[1].intrinsics;
    m.T_imu_cam1 = T_imu_body * read[1].T_body_cam;
    m.folder_right = "cam1";
    m.image_topic_right = "/cam1/image_raw";
    rig.modules.push_back(m);
    next = 2;
  }
  for (; next < read.size(); ++next) {
    ModuleCalib m =
        MonoModule(read[next].folder, read[next].intrinsics, T_imu_body * read[next].T_body_cam);
    m.rate_hz = read[next].rate_hz;
    rig.modules.push_back(m);
  }
  ValidateRigConfig(rig);
  return rig;
}

RigConfig ImportKalibrRig(const std::string& camchain_path, const std::string& imu_path) {
  const YamlValue chain_root = LoadYamlFile(camchain_path);
  const YamlMap chain(chain_root, {});
  std::vector<KalibrCamera> cams;
  for (int i = 0;; ++i) {
    const std::string name = "cam" + std::to_string(i);
    const auto v = chain.Optional(name);
    if (!v) break;
    cams.push_back(ReadKalibrCamera(name, *v));
  }
  if (cams.empty()) chain_root.FailMessage("missing required key 'cam0' (Kalibr camchain)");

  const YamlValue imu_root = LoadYamlFile(imu_path);
  // Kalibr's input imu.yaml is flat; its result files nest the same keys under imu0.
  const YamlMap imu_top(imu_root, {});
  const YamlMap imu_map = imu_top.Has("imu0") && imu_top.Required("imu0").IsMap()
                              ? YamlMap(imu_top.Required("imu0"), {})
                              : imu_top;
  RigConfig rig;
  rig.source = camchain_path;
  rig.imu.accel_noise_density = imu_map.Required("accelerometer_noise_density").AsDouble();
  rig.imu.accel_random_walk = imu_map.Required("accelerometer_random_walk").AsDouble();
  rig.imu.gyro_noise_density = imu_map.Required("gyroscope_noise_density").AsDouble();
  rig.imu.gyro_random_walk = imu_map.Required("gyroscope_random_walk").AsDouble();
  rig.imu.rate_hz = imu_map.Required("update_rate").AsDouble();
  imu_map.Read("rostopic", &rig.imu.topic);
  rig.imu.folder = "imu0";

  for (std::size_t i = 0; i < cams.size(); ++i) {
    const KalibrCamera& c = cams[i];
    ModuleCalib m = MonoModule(c.name, c.intrinsics, c.T_imu_cam);
    m.t_d = c.timeshift;
    m.image_topic = c.topic;
    // A camera whose successor is chained to it (T_cn_cnm1) forms a stereo pair with it.
    if (i + 1 < cams.size() && cams[i + 1].T_cn_cnm1) {
      const KalibrCamera& r = cams[i + 1];
      CheckStereoChain(c, r);
      m.type = ModuleType::kStereo;
      m.cam1 = r.intrinsics;
      m.T_imu_cam1 = r.T_imu_cam;
      m.folder_right = r.name;
      m.image_topic_right = r.topic;
      ++i;
    }
    rig.modules.push_back(m);
  }
  ValidateRigConfig(rig);
  return rig;
}

RigConfig ResolveRigForDataset(const std::string& dataset_dir, const std::string& rig_path) {
  if (!rig_path.empty()) return LoadRigConfig(rig_path);
  const fs::path dir(dataset_dir);
  if (!fs::is_directory(dir)) throw Error(dataset_dir + ": dataset folder not found");
  if (fs::is_regular_file(dir / "rig.yaml")) return LoadRigConfig((dir / "rig.yaml").string());
  if (fs::is_directory(dir / "mav0") && !FindEurocCameras(dir / "mav0").empty()) {
    return ImportEurocRig((dir / "mav0").string());
  }
  throw Error(dataset_dir +
              ": no rig found: expected a rig file (--rig FILE), DIR/rig.yaml, or EuRoC "
              "calibration DIR/mav0/camN/sensor.yaml");
}

}  // namespace vinsm
