#include "vinsm/config/rig_config.h"

#include <cmath>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ostream.h>

#include "vinsm/core/error.h"
#include "yaml_reader.h"

namespace vinsm {

using config_internal::FormatDouble;
using config_internal::QuoteString;
using config_internal::YamlMap;
using config_internal::YamlValue;

const char* ToString(ModuleType t) {
  switch (t) {
    case ModuleType::kMono:
      return "mono";
    case ModuleType::kStereo:
      return "stereo";
    case ModuleType::kRgbd:
      return "rgbd";
  }
  return "?";
}

int RigConfig::ModuleIndex(const std::string& id) const {
  for (std::size_t i = 0; i < modules.size(); ++i) {
    if (modules[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

namespace {

// ---- parsing --------------------------------------------------------------------------------

ImuCalib ReadImu(const YamlValue& value) {
  const YamlMap m(value,
                  {"rate_hz", "gyro_noise_density", "gyro_random_walk", "accel_noise_density",
                   "accel_random_walk", "gravity_magnitude", "topic", "folder"});
  ImuCalib imu;
  // Noise values are calibration: silently using another IMU's numbers would be wrong.
  imu.rate_hz = m.Required("rate_hz").AsDouble();
  imu.gyro_noise_density = m.Required("gyro_noise_density").AsDouble();
  imu.gyro_random_walk = m.Required("gyro_random_walk").AsDouble();
  imu.accel_noise_density = m.Required("accel_noise_density").AsDouble();
  imu.accel_random_walk = m.Required("accel_random_walk").AsDouble();
  m.Read("gravity_magnitude", &imu.gravity_magnitude);
  m.Read("topic", &imu.topic);
  m.Read("folder", &imu.folder);
  return imu;
}

CameraIntrinsics ReadCamera(const YamlValue& value) {
  const YamlMap m(value, {"model", "width", "height", "intrinsics", "distortion"});
  CameraIntrinsics c;
  c.model = m.Required("model").AsString();
  c.width = m.Required("width").AsInt();
  c.height = m.Required("height").AsInt();
  const std::vector<double> k = m.Required("intrinsics").AsDoubleList(4, "[fx, fy, cx, cy]");
  c.fx = k[0];
  c.fy = k[1];
  c.cx = k[2];
  c.cy = k[3];
  if (const auto d = m.Optional("distortion")) c.distortion = d->AsDoubleList();
  return c;
}

DepthParams ReadDepth(const YamlValue& value) {
  const YamlMap m(value, {"scale", "min_m", "max_m", "noise_sigma_m"});
  DepthParams d;
  m.Read("scale", &d.scale);
  m.Read("min_m", &d.min_m);
  m.Read("max_m", &d.max_m);
  m.Read("noise_sigma_m", &d.noise_sigma_m);
  return d;
}

std::string DefaultTopic(const std::string& folder) {
  return folder.empty() ? std::string() : "/" + folder + "/image_raw";
}

ModuleCalib ReadModule(const YamlValue& value) {
  const YamlMap m(value, {"id", "type", "rate_hz", "t_d", "folder", "folder_right", "depth_folder",
                          "image_topic", "image_topic_right", "depth_topic", "cam0", "T_imu_cam",
                          "cam1", "T_imu_cam1", "depth"});
  ModuleCalib mod;
  mod.id = m.Required("id").AsString();
  const YamlValue type = m.Required("type");
  const std::string type_name = type.AsString();
  if (type_name == "mono") {
    mod.type = ModuleType::kMono;
  } else if (type_name == "stereo") {
    mod.type = ModuleType::kStereo;
  } else if (type_name == "rgbd") {
    mod.type = ModuleType::kRgbd;
  } else {
    type.Fail("one of mono, stereo, rgbd");
  }
  m.Read("rate_hz", &mod.rate_hz);
  m.Read("t_d", &mod.t_d);
  mod.folder = mod.id;
  m.Read("folder", &mod.folder);
  m.Read("folder_right", &mod.folder_right);
  m.Read("depth_folder", &mod.depth_folder);
  mod.image_topic = DefaultTopic(mod.folder);
  if (mod.type == ModuleType::kStereo) mod.image_topic_right = DefaultTopic(mod.folder_right);
  if (mod.type == ModuleType::kRgbd) mod.depth_topic = DefaultTopic(mod.depth_folder);
  m.Read("image_topic", &mod.image_topic);
  m.Read("image_topic_right", &mod.image_topic_right);
  m.Read("depth_topic", &mod.depth_topic);
  mod.cam0 = ReadCamera(m.Required("cam0"));
  mod.T_imu_cam = m.Required("T_imu_cam").AsRigidTransform();
  if (const auto c = m.Optional("cam1")) mod.cam1 = ReadCamera(*c);
  if (const auto t = m.Optional("T_imu_cam1")) mod.T_imu_cam1 = t->AsRigidTransform();
  if (const auto d = m.Optional("depth")) {
    if (mod.type != ModuleType::kRgbd) {
      d->FailMessage(std::string("not allowed for a ") + ToString(mod.type) +
                     " module (only type rgbd has depth parameters)");
    }
    mod.depth = ReadDepth(*d);
  }
  return mod;
}

// ---- validation -----------------------------------------------------------------------------

// Range checks on an in-memory rig; messages name the source file and the rig.yaml key path.
class RigChecker {
 public:
  explicit RigChecker(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& message) const {
    throw Error(config_internal::OneLine(source_ + ": " + key + ": " + message));
  }
  void Positive(const std::string& key, double v, const char* unit) const {
    if (!(std::isfinite(v) && v > 0.0))
      Fail(key, fmt::format("expected a number > 0 {}, got {}", unit, v));
  }
  void NonNegative(const std::string& key, double v, const char* unit) const {
    if (!(std::isfinite(v) && v >= 0.0)) {
      Fail(key, fmt::format("expected a number >= 0 {}, got {}", unit, v));
    }
  }
  void NonEmpty(const std::string& key, const std::string& s, const char* what) const {
    if (s.empty()) Fail(key, std::string("expected a non-empty ") + what);
  }
  void Empty(const std::string& key, const std::string& s, ModuleType type,
             const char* only_for) const {
    if (!s.empty()) {
      Fail(key, fmt::format("not allowed for a {} module (only {}), got '{}'", ToString(type),
                            only_for, s));
    }
  }
  void Transform(const std::string& key, const Pose3& T) const {
    if (!T.q.coeffs().allFinite() || std::abs(T.q.norm() - 1.0) > 1e-9 || !T.p.allFinite()) {
      Fail(key, "expected a finite rigid transform with a unit quaternion");
    }
  }
  void Intrinsics(const std::string& key, const CameraIntrinsics& c) const {
    if (c.width <= 0)
      Fail(key + ".width", fmt::format("expected an integer > 0 (pixels), got {}", c.width));
    if (c.height <= 0) {
      Fail(key + ".height", fmt::format("expected an integer > 0 (pixels), got {}", c.height));
    }
    const std::string k = key + ".intrinsics";
    if (!(std::isfinite(c.fx) && c.fx > 0.0 && std::isfinite(c.fy) && c.fy > 0.0)) {
      Fail(k,
           fmt::format("expected fx > 0 and fy > 0 (pixels) in [fx, fy, cx, cy], got fx {} fy {}",
                       c.fx, c.fy));
    }
    // A principal point outside the image means swapped or mistyped entries.
    if (!(c.cx >= 0.0 && c.cx <= c.width && c.cy >= 0.0 && c.cy <= c.height)) {
      Fail(k,
           fmt::format("expected the principal point inside the {}x{} image in [fx, fy, cx, cy], "
                       "got cx {} cy {}",
                       c.width, c.height, c.cx, c.cy));
    }
    for (const double d : c.distortion) {
      if (!std::isfinite(d)) Fail(key + ".distortion", "expected finite coefficients");
    }
    try {
      ValidateCameraIntrinsics(c, source_ + ": " + key);
    } catch (const Error& e) {  // the camera module quotes the model name as read
      throw Error(config_internal::OneLine(e.what()));
    }
  }

 private:
  std::string source_;
};

// ---- writing --------------------------------------------------------------------------------

std::string List(const std::vector<double>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i > 0) out += ", ";
    out += FormatDouble(v[i]);
  }
  return out + "]";
}

void WriteCamera(const CameraIntrinsics& c, const std::string& indent, std::ostream& os) {
  os << indent << "model: " << QuoteString(c.model) << "\n"
     << indent << "width: " << c.width << "\n"
     << indent << "height: " << c.height << "\n"
     << indent << "intrinsics: " << List({c.fx, c.fy, c.cx, c.cy}) << "  # fx, fy, cx, cy\n"
     << indent << "distortion: " << List(c.distortion) << "\n";
}

void WriteTransform(const Pose3& T, const std::string& indent, std::ostream& os) {
  const Eigen::Matrix4d M = T.Matrix();
  for (int r = 0; r < 4; ++r) {
    os << indent << "- " << List({M(r, 0), M(r, 1), M(r, 2), M(r, 3)}) << "\n";
  }
}

// ---- printing -------------------------------------------------------------------------------

void PrintTransform(const std::string& name, const Pose3& T, std::ostream& os) {
  // Round-off below the printed resolution would show as "-0.000000000".
  const Eigen::Matrix4d M =
      T.Matrix().unaryExpr([](double v) { return std::abs(v) < 5e-10 ? 0.0 : v; });
  os << fmt::format("    {}\n", name);
  for (int r = 0; r < 4; ++r) {
    os << fmt::format("      [{:>13.9f} {:>13.9f} {:>13.9f} {:>13.9f}]\n", M(r, 0), M(r, 1),
                      M(r, 2), M(r, 3));
  }
  const Eigen::AngleAxisd aa(T.q);
  os << fmt::format("      q_wxyz ({}, {}, {}, {}), rotation {:.4f} deg, |p| {:.6f} m\n", T.q.w(),
                    T.q.x(), T.q.y(), T.q.z(), aa.angle() * 180.0 / EIGEN_PI, T.p.norm());
}

void PrintCamera(const std::string& name, const CameraIntrinsics& c, std::ostream& os) {
  os << fmt::format("    {:<18}{} {}x{}\n", name, c.model, c.width, c.height);
  os << fmt::format("      intrinsics      fx {} fy {} cx {} cy {} (pixels)\n", c.fx, c.fy, c.cx,
                    c.cy);
  os << "      distortion      " << (c.distortion.empty() ? "none" : List(c.distortion)) << "\n";
}

}  // namespace

RigConfig ParseRigConfig(const std::string& yaml_text, const std::string& source) {
  const YAML::Node root = config_internal::ParseYamlText(yaml_text, source);
  if (!root.IsDefined() || root.IsNull()) {
    throw Error(config_internal::OneLine(source +
                                         ": empty file: expected a rig with keys imu and modules"));
  }
  const YamlMap top(YamlValue(root, source, ""), {"imu", "modules"});
  RigConfig rig;
  rig.source = source;
  rig.imu = ReadImu(top.Required("imu"));
  const YamlValue modules = top.Required("modules");
  if (!modules.IsList()) modules.Fail("a list of camera modules");
  for (std::size_t i = 0; i < modules.size(); ++i) rig.modules.push_back(ReadModule(modules.At(i)));
  ValidateRigConfig(rig);
  return rig;
}

RigConfig LoadRigConfig(const std::string& path) {
  return ParseRigConfig(config_internal::ReadTextFile(path), path);
}

void ValidateRigConfig(const RigConfig& rig) {
  const RigChecker check(rig.source.empty() ? "<rig>" : rig.source);
  const ImuCalib& imu = rig.imu;
  check.Positive("imu.rate_hz", imu.rate_hz, "(Hz)");
  check.Positive("imu.gyro_noise_density", imu.gyro_noise_density, "(rad/s/sqrt(Hz))");
  check.NonNegative("imu.gyro_random_walk", imu.gyro_random_walk, "(rad/s^2/sqrt(Hz))");
  check.Positive("imu.accel_noise_density", imu.accel_noise_density, "(m/s^2/sqrt(Hz))");
  check.NonNegative("imu.accel_random_walk", imu.accel_random_walk, "(m/s^3/sqrt(Hz))");
  check.Positive("imu.gravity_magnitude", imu.gravity_magnitude, "(m/s^2)");
  check.NonEmpty("imu.folder", imu.folder, "folder name");
  if (rig.modules.empty()) check.Fail("modules", "expected at least one camera module");

  std::set<std::string> folders = {imu.folder};
  auto claim_folder = [&](const std::string& key, const std::string& folder) {
    if (!folders.insert(folder).second) {
      check.Fail(key,
                 fmt::format("expected a folder used by no other sensor, got '{}' twice", folder));
    }
  };
  for (std::size_t i = 0; i < rig.modules.size(); ++i) {
    const ModuleCalib& m = rig.modules[i];
    const std::string key = fmt::format("modules[{}]", i);
    check.NonEmpty(key + ".id", m.id, "module id");
    for (std::size_t j = 0; j < i; ++j) {
      if (rig.modules[j].id == m.id) {
        check.Fail(
            key + ".id",
            fmt::format("expected a unique module id, got '{}' (also modules[{}])", m.id, j));
      }
    }
    check.Positive(key + ".rate_hz", m.rate_hz, "(Hz)");
    if (!(std::isfinite(m.t_d) && std::abs(m.t_d) <= 1.0)) {
      check.Fail(key + ".t_d",
                 fmt::format("expected a time offset in seconds with |t_d| <= 1, got {}", m.t_d));
    }
    check.NonEmpty(key + ".folder", m.folder, "folder name");
    claim_folder(key + ".folder", m.folder);
    check.Intrinsics(key + ".cam0", m.cam0);
    check.Transform(key + ".T_imu_cam", m.T_imu_cam);

    const char* type = ToString(m.type);
    if (m.type == ModuleType::kStereo) {
      if (!m.cam1)
        check.Fail(key, "missing required key 'cam1' (stereo modules need the right camera)");
      if (!m.T_imu_cam1) {
        check.Fail(key,
                   "missing required key 'T_imu_cam1' (stereo modules need the right camera pose)");
      }
      if (m.folder_right.empty()) {
        check.Fail(
            key,
            "missing required key 'folder_right' (stereo modules need the right image folder)");
      }
      claim_folder(key + ".folder_right", m.folder_right);
      check.Intrinsics(key + ".cam1", *m.cam1);
      check.Transform(key + ".T_imu_cam1", *m.T_imu_cam1);
      if ((m.T_imu_cam1->p - m.T_imu_cam.p).norm() < 1e-4) {
        check.Fail(
            key + ".T_imu_cam1",
            "expected a stereo baseline >= 0.1 mm (T_imu_cam and T_imu_cam1 positions coincide)");
      }
    } else {
      if (m.cam1)
        check.Fail(key + ".cam1", fmt::format("not allowed for a {} module (only stereo)", type));
      if (m.T_imu_cam1) {
        check.Fail(key + ".T_imu_cam1",
                   fmt::format("not allowed for a {} module (only stereo)", type));
      }
      check.Empty(key + ".folder_right", m.folder_right, m.type, "stereo");
      check.Empty(key + ".image_topic_right", m.image_topic_right, m.type, "stereo");
    }
    if (m.type == ModuleType::kRgbd) {
      if (m.depth_folder.empty()) {
        check.Fail(
            key, "missing required key 'depth_folder' (rgbd modules need the depth image folder)");
      }
      claim_folder(key + ".depth_folder", m.depth_folder);
      check.Positive(key + ".depth.scale", m.depth.scale, "(metres per raw unit)");
      check.NonNegative(key + ".depth.min_m", m.depth.min_m, "(m)");
      check.Positive(key + ".depth.max_m", m.depth.max_m, "(m)");
      if (!(m.depth.min_m < m.depth.max_m)) {
        check.Fail(key + ".depth.min_m",
                   fmt::format("expected min_m < max_m, got min_m {} max_m {}", m.depth.min_m,
                               m.depth.max_m));
      }
      check.Positive(key + ".depth.noise_sigma_m", m.depth.noise_sigma_m, "(m at 1 m)");
    } else {
      check.Empty(key + ".depth_folder", m.depth_folder, m.type, "rgbd");
      check.Empty(key + ".depth_topic", m.depth_topic, m.type, "rgbd");
    }
  }
}

std::string RigConfigToYaml(const RigConfig& rig) {
  std::ostringstream os;
  os << "# vinsm rig configuration (format: docs/CONFIG.md). Units: Hz, s, m, pixels.\n";
  os << "imu:\n";
  const ImuCalib& imu = rig.imu;
  os << "  rate_hz: " << FormatDouble(imu.rate_hz) << "\n"
     << "  gyro_noise_density: " << FormatDouble(imu.gyro_noise_density) << "  # rad/s/sqrt(Hz)\n"
     << "  gyro_random_walk: " << FormatDouble(imu.gyro_random_walk) << "  # rad/s^2/sqrt(Hz)\n"
     << "  accel_noise_density: " << FormatDouble(imu.accel_noise_density) << "  # m/s^2/sqrt(Hz)\n"
     << "  accel_random_walk: " << FormatDouble(imu.accel_random_walk) << "  # m/s^3/sqrt(Hz)\n"
     << "  gravity_magnitude: " << FormatDouble(imu.gravity_magnitude) << "  # m/s^2\n"
     << "  topic: " << QuoteString(imu.topic) << "\n"
     << "  folder: " << QuoteString(imu.folder) << "\n";
  os << "modules:\n";
  for (const ModuleCalib& m : rig.modules) {
    os << "  - id: " << QuoteString(m.id) << "\n"
       << "    type: " << ToString(m.type) << "\n"
       << "    rate_hz: " << FormatDouble(m.rate_hz) << "\n"
       << "    t_d: " << FormatDouble(m.t_d) << "  # s, t_imu = t_stamp + t_d\n"
       << "    folder: " << QuoteString(m.folder) << "\n";
    const bool stereo = m.type == ModuleType::kStereo;
    const bool rgbd = m.type == ModuleType::kRgbd;
    if (stereo || !m.folder_right.empty()) {
      os << "    folder_right: " << QuoteString(m.folder_right) << "\n";
    }
    if (rgbd || !m.depth_folder.empty()) {
      os << "    depth_folder: " << QuoteString(m.depth_folder) << "\n";
    }
    os << "    image_topic: " << QuoteString(m.image_topic) << "\n";
    if (stereo || !m.image_topic_right.empty()) {
      os << "    image_topic_right: " << QuoteString(m.image_topic_right) << "\n";
    }
    if (rgbd || !m.depth_topic.empty()) {
      os << "    depth_topic: " << QuoteString(m.depth_topic) << "\n";
    }
    os << "    cam0:\n";
    WriteCamera(m.cam0, "      ", os);
    os << "    T_imu_cam:  # cam0 -> IMU, rows of the 4x4 matrix\n";
    WriteTransform(m.T_imu_cam, "      ", os);
    if (m.cam1) {
      os << "    cam1:\n";
      WriteCamera(*m.cam1, "      ", os);
    }
    if (m.T_imu_cam1) {
      os << "    T_imu_cam1:  # cam1 -> IMU\n";
      WriteTransform(*m.T_imu_cam1, "      ", os);
    }
    if (rgbd) {
      os << "    depth:\n"
         << "      scale: " << FormatDouble(m.depth.scale) << "  # m per raw unit\n"
         << "      min_m: " << FormatDouble(m.depth.min_m) << "\n"
         << "      max_m: " << FormatDouble(m.depth.max_m) << "\n"
         << "      noise_sigma_m: " << FormatDouble(m.depth.noise_sigma_m) << "  # at 1 m\n";
    }
  }
  return os.str();
}

void PrintRigConfig(const RigConfig& rig, std::ostream& os) {
  const ImuCalib& imu = rig.imu;
  os << "rig: " << (rig.source.empty() ? "<in memory>" : rig.source) << "\n";
  os << "imu (body frame)\n";
  os << fmt::format("  {:<20}{} Hz\n", "rate_hz", imu.rate_hz);
  os << fmt::format("  {:<20}{} rad/s/sqrt(Hz)\n", "gyro_noise_density", imu.gyro_noise_density);
  os << fmt::format("  {:<20}{} rad/s^2/sqrt(Hz)\n", "gyro_random_walk", imu.gyro_random_walk);
  os << fmt::format("  {:<20}{} m/s^2/sqrt(Hz)\n", "accel_noise_density", imu.accel_noise_density);
  os << fmt::format("  {:<20}{} m/s^3/sqrt(Hz)\n", "accel_random_walk", imu.accel_random_walk);
  os << fmt::format("  {:<20}{} m/s^2\n", "gravity_magnitude", imu.gravity_magnitude);
  os << fmt::format("  {:<20}{}\n", "topic", imu.topic);
  os << fmt::format("  {:<20}{}\n", "folder", imu.folder);
  os << "modules: " << rig.modules.size() << "\n";
  for (std::size_t i = 0; i < rig.modules.size(); ++i) {
    const ModuleCalib& m = rig.modules[i];
    os << fmt::format("  [{}] {} ({})\n", i, m.id, ToString(m.type));
    os << fmt::format("    {:<18}{} Hz\n", "rate_hz", m.rate_hz);
    os << fmt::format("    {:<18}{} s\n", "t_d", m.t_d);
    os << fmt::format("    {:<18}{}\n", "folder", m.folder);
    if (!m.folder_right.empty())
      os << fmt::format("    {:<18}{}\n", "folder_right", m.folder_right);
    if (!m.depth_folder.empty())
      os << fmt::format("    {:<18}{}\n", "depth_folder", m.depth_folder);
    os << fmt::format("    {:<18}{}\n", "image_topic", m.image_topic);
    if (!m.image_topic_right.empty()) {
      os << fmt::format("    {:<18}{}\n", "image_topic_right", m.image_topic_right);
    }
    if (!m.depth_topic.empty()) os << fmt::format("    {:<18}{}\n", "depth_topic", m.depth_topic);
    PrintCamera("cam0", m.cam0, os);
    PrintTransform("T_imu_cam (cam0 -> IMU)", m.T_imu_cam, os);
    if (m.cam1) PrintCamera("cam1", *m.cam1, os);
    if (m.T_imu_cam1) {
      PrintTransform("T_imu_cam1 (cam1 -> IMU)", *m.T_imu_cam1, os);
      os << fmt::format("    {:<18}{:.6f} m\n", "stereo baseline",
                        (m.T_imu_cam1->p - m.T_imu_cam.p).norm());
    }
    if (m.type == ModuleType::kRgbd) {
      os << fmt::format(
          "    depth             scale {} m/unit, range [{}, {}] m, noise {} m at 1 m\n",
          m.depth.scale, m.depth.min_m, m.depth.max_m, m.depth.noise_sigma_m);
    }
  }
}

}  // namespace vinsm
