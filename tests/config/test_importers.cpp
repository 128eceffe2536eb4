#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "test_data.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

void WriteFile(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

// Reads an EuRoC sensor.yaml independently of the importer (yaml-cpp directly).
YAML::Node LoadEurocYaml(const std::string& path) {
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);  // "%YAML:1.0"
  std::stringstream rest;
  rest << in.rdbuf();
  return YAML::Load(rest.str());
}

Eigen::Matrix4d EurocTbs(const YAML::Node& sensor) {
  const std::vector<double> d = sensor["T_BS"]["data"].as<std::vector<double>>();
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = d[static_cast<std::size_t>(4 * r + c)];
  }
  return T;
}

void ExpectCameraMatchesEurocFile(const CameraIntrinsics& cam, const Pose3& T_imu_cam,
                                  const std::string& file) {
  SCOPED_TRACE(file);
  const YAML::Node s = LoadEurocYaml(file);
  // The file's matrix is orthonormal to ~1e-11; the quaternion reproduces it to that level.
  EXPECT_LT((T_imu_cam.Matrix() - EurocTbs(s)).cwiseAbs().maxCoeff(), 1e-9);
  const std::vector<double> k = s["intrinsics"].as<std::vector<double>>();
  EXPECT_EQ(cam.fx, k[0]);
  EXPECT_EQ(cam.fy, k[1]);
  EXPECT_EQ(cam.cx, k[2]);
  EXPECT_EQ(cam.cy, k[3]);
  EXPECT_EQ(cam.distortion, s["distortion_coefficients"].as<std::vector<double>>());
  const std::vector<int> res = s["resolution"].as<std::vector<int>>();
  EXPECT_EQ(cam.width, res[0]);
  EXPECT_EQ(cam.height, res[1]);
  EXPECT_EQ(cam.model, "pinhole-radtan");
}

void ExpectImuMatchesEurocFile(const ImuCalib& imu, const std::string& file) {
  const YAML::Node s = LoadEurocYaml(file);
  EXPECT_EQ(imu.rate_hz, s["rate_hz"].as<double>());
  EXPECT_EQ(imu.gyro_noise_density, s["gyroscope_noise_density"].as<double>());
  EXPECT_EQ(imu.gyro_random_walk, s["gyroscope_random_walk"].as<double>());
  EXPECT_EQ(imu.accel_noise_density, s["accelerometer_noise_density"].as<double>());
  EXPECT_EQ(imu.accel_random_walk, s["accelerometer_random_walk"].as<double>());
}

TEST(ImportEuroc, Mav0LayoutWithSensorYamlPerFolder) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string mav0 = data + "/euroc_micro/mav0";
  const RigConfig rig = ImportEurocRig(mav0);
  ASSERT_EQ(rig.modules.size(), 1u);
  const ModuleCalib& m = rig.modules[0];
  EXPECT_EQ(m.id, "cam0");
  EXPECT_EQ(m.type, ModuleType::kStereo);
  EXPECT_EQ(m.folder, "cam0");
  EXPECT_EQ(m.folder_right, "cam1");
  EXPECT_EQ(m.rate_hz, 20.0);
  ASSERT_TRUE(m.cam1 && m.T_imu_cam1);
  ExpectCameraMatchesEurocFile(m.cam0, m.T_imu_cam, mav0 + "/cam0/sensor.yaml");
  ExpectCameraMatchesEurocFile(*m.cam1, *m.T_imu_cam1, mav0 + "/cam1/sensor.yaml");
  ExpectImuMatchesEurocFile(rig.imu, mav0 + "/imu0/sensor.yaml");
  // EuRoC's stereo baseline is about 11 cm.
  EXPECT_NEAR((m.T_imu_cam1->p - m.T_imu_cam.p).norm(), 0.11, 0.005);
}

TEST(ImportEuroc, CalibrationFolderLayoutGivesSameRig) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string calib = data + "/euroc_motion/calibration";
  const RigConfig flat = ImportEurocRig(calib);
  ASSERT_EQ(flat.modules.size(), 1u);
  const ModuleCalib& m = flat.modules[0];
  EXPECT_EQ(m.type, ModuleType::kStereo);
  ExpectCameraMatchesEurocFile(m.cam0, m.T_imu_cam, calib + "/cam0.yaml");
  ExpectCameraMatchesEurocFile(*m.cam1, *m.T_imu_cam1, calib + "/cam1.yaml");
  ExpectImuMatchesEurocFile(flat.imu, calib + "/imu0.yaml");
  // Same calibration as the mav0 copy, and as config/euroc/rig.yaml.
  const RigConfig mav0 = ImportEurocRig(data + "/euroc_micro/mav0");
  const RigConfig shipped = LoadRigConfig(std::string(VINSM_SOURCE_DIR) + "/config/euroc/rig.yaml");
  for (const RigConfig* other : {&mav0, &shipped}) {
    EXPECT_EQ(other->modules[0].T_imu_cam.Matrix(), m.T_imu_cam.Matrix());
    EXPECT_EQ(other->modules[0].cam1->distortion, m.cam1->distortion);
    EXPECT_EQ(other->imu.gyro_noise_density, flat.imu.gyro_noise_density);
  }
}

TEST(ImportEuroc, ResolveDatasetFolderFindsMav0) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const RigConfig rig = ResolveRigForDataset(data + "/euroc_micro", "");
  ASSERT_EQ(rig.modules.size(), 1u);
  EXPECT_EQ(rig.modules[0].type, ModuleType::kStereo);
  EXPECT_EQ(ImportEurocRig(data + "/euroc_micro").modules[0].T_imu_cam.Matrix(),
            rig.modules[0].T_imu_cam.Matrix());
}

std::string EurocCameraText(const Eigen::Matrix4d& T, double fx) {
  std::string data;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) data += (data.empty() ? "" : ", ") + fmt::format("{}", T(r, c));
  }
  return "%YAML:1.0\nsensor_type: camera\ncomment: synthetic\nT_BS:\n  cols: 4\n  rows: 4\n"
         "  data: [" +
         data + "]\nrate_hz: 30\nresolution: [640, 480]\ncamera_model: pinhole\n" +
         fmt::format("intrinsics: [{}, {}, 320, 240]\n", fx, fx) +
         "distortion_model: radial-tangential\ndistortion_coefficients: [0.01, -0.002, 0, 0]\n";
}

std::string EurocImuText(const Eigen::Matrix4d& T) {
  std::string data;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) data += (data.empty() ? "" : ", ") + fmt::format("{}", T(r, c));
  }
  return "%YAML:1.0\nsensor_type: imu\nT_BS:\n  cols: 4\n  rows: 4\n  data: [" + data +
         "]\nrate_hz: 400\ngyroscope_noise_density: 1.0e-4\ngyroscope_random_walk: 2.0e-5\n"
         "accelerometer_noise_density: 3.0e-3\naccelerometer_random_walk: 4.0e-4\n";
}

TEST(ImportEuroc, ModulesFromCameraSetAndNonIdentityImuMount) {
  std::mt19937 rng(42);
  std::normal_distribution<double> n;
  auto random_pose = [&]() {
    return Pose3(ExpSO3(Eigen::Vector3d(n(rng), n(rng), n(rng))),
                 Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.1);
  };
  const Pose3 T_body_imu = random_pose();
  const Pose3 T_body_c0 = random_pose();
  const Pose3 T_body_c1 = random_pose();
  const Pose3 T_body_c2 = random_pose();

  const std::string dir = testing::MakeTempDir("euroc_import");
  WriteFile(dir + "/mav0/imu0/sensor.yaml", EurocImuText(T_body_imu.Matrix()));
  WriteFile(dir + "/mav0/cam0/sensor.yaml", EurocCameraText(T_body_c0.Matrix(), 400));
  {
    const RigConfig mono = ImportEurocRig(dir + "/mav0");
    ASSERT_EQ(mono.modules.size(), 1u);
    EXPECT_EQ(mono.modules[0].type, ModuleType::kMono);
    EXPECT_EQ(mono.modules[0].id, "cam0");
    EXPECT_EQ(mono.modules[0].rate_hz, 30.0);
    EXPECT_EQ(mono.imu.rate_hz, 400.0);
    EXPECT_EQ(mono.imu.accel_random_walk, 4.0e-4);
  }
  WriteFile(dir + "/mav0/cam1/sensor.yaml", EurocCameraText(T_body_c1.Matrix(), 410));
  WriteFile(dir + "/mav0/cam2/sensor.yaml", EurocCameraText(T_body_c2.Matrix(), 420));
  const RigConfig rig = ImportEurocRig(dir + "/mav0");
  ASSERT_EQ(rig.modules.size(), 2u);
  EXPECT_EQ(rig.modules[0].type, ModuleType::kStereo);
  EXPECT_EQ(rig.modules[0].cam1->fx, 410.0);
  EXPECT_EQ(rig.modules[1].type, ModuleType::kMono);
  EXPECT_EQ(rig.modules[1].id, "cam2");
  EXPECT_EQ(rig.modules[1].folder, "cam2");
  EXPECT_EQ(rig.modules[1].cam0.fx, 420.0);
  // Extrinsics are re-expressed in the IMU frame: T_imu_cam = T_body_imu^-1 * T_body_cam.
  const Pose3 expect = T_body_imu.Inverse() * T_body_c2;
  EXPECT_LT((rig.modules[1].T_imu_cam.Matrix() - expect.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  const Pose3 expect1 = T_body_imu.Inverse() * T_body_c1;
  EXPECT_LT((rig.modules[0].T_imu_cam1->Matrix() - expect1.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  // The import is a valid rig.yaml.
  ParseRigConfig(RigConfigToYaml(rig), "imported.yaml");
}

TEST(ImportEuroc, EmptyFolderIsAnError) {
  const std::string dir = testing::MakeTempDir("euroc_empty");
  try {
    ImportEurocRig(dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no EuRoC camera calibration found"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(dir), std::string::npos);
  }
  EXPECT_THROW(ResolveRigForDataset(dir, ""), Error);
  EXPECT_THROW(ResolveRigForDataset(dir + "/missing", ""), Error);
}

TEST(ResolveRig, PrefersExplicitFileThenDatasetRigYaml) {
  const std::string dir = testing::MakeTempDir("resolve_rig");
  const std::string euroc = std::string(VINSM_SOURCE_DIR) + "/config/euroc/rig.yaml";
  const std::string quad = std::string(VINSM_SOURCE_DIR) + "/config/quadrotor_3cam/rig.yaml";
  fs::copy_file(quad, dir + "/rig.yaml");
  EXPECT_EQ(ResolveRigForDataset(dir, "").modules.size(), 3u);
  EXPECT_EQ(ResolveRigForDataset(dir, euroc).modules.size(), 1u);
}

// ---- Kalibr -------------------------------------------------------------------------------------

std::string KalibrMatrix(const Eigen::Matrix4d& T) {
  std::string out;
  for (int r = 0; r < 4; ++r) {
    out += fmt::format("  - [{}, {}, {}, {}]\n", T(r, 0), T(r, 1), T(r, 2), T(r, 3));
  }
  return out;
}

std::string KalibrCamera(const std::string& name, const Eigen::Matrix4d& T_cam_imu,
                         const Eigen::Matrix4d* T_cn_cnm1, double timeshift,
                         const std::string& model = "pinhole") {
  std::string out = name + ":\n";
  out += "  cam_overlaps: [1]\n  camera_model: " + model + "\n";
  out += "  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n";
  out += "  distortion_model: radtan\n";
  out += "  intrinsics: [458.654, 457.296, 367.215, 248.375]\n";
  out += "  resolution: [752, 480]\n";
  out += "  rostopic: /" + name + "/image_raw\n";
  out += fmt::format("  timeshift_cam_imu: {}\n", timeshift);
  out += "  T_cam_imu:\n" + KalibrMatrix(T_cam_imu);
  if (T_cn_cnm1 != nullptr) out += "  T_cn_cnm1:\n" + KalibrMatrix(*T_cn_cnm1);
  return out;
}

constexpr const char* kKalibrImu =
    "accelerometer_noise_density: 2.0000e-3\naccelerometer_random_walk: 3.0000e-3\n"
    "gyroscope_noise_density: 1.6968e-04\ngyroscope_random_walk: 1.9393e-05\n"
    "rostopic: /imu0\nupdate_rate: 200.0\n";

// EuRoC's T_BS (= T_imu_cam) of cam0 and cam1.
Eigen::Matrix4d EurocTbsCam0() {
  Eigen::Matrix4d T;
  T << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008,
      0.0149672133247, 0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797,
      0.999660727178, 0.00981073058949, 0.0, 0.0, 0.0, 1.0;
  return T;
}
Eigen::Matrix4d EurocTbsCam1() {
  Eigen::Matrix4d T;
  T << 0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556, 0.999598781151,
      0.0130119051815, 0.0251588363115, 0.0453689425024, -0.0253898008918, 0.0179005838253,
      0.999517347078, 0.00786212447038, 0.0, 0.0, 0.0, 1.0;
  return T;
}

TEST(ImportKalibr, InvertsTCamImuAndPairsChainedCameras) {
  // Kalibr stores T_cam_imu = T_BS^-1 (general 4x4 inverse, independent of Pose3).
  const Eigen::Matrix4d T_c0_imu = EurocTbsCam0().inverse();
  const Eigen::Matrix4d T_c1_imu = EurocTbsCam1().inverse();
  const Eigen::Matrix4d T_c1_c0 = T_c1_imu * EurocTbsCam0();
  const std::string dir = testing::MakeTempDir("kalibr_import");
  WriteFile(dir + "/camchain-imucam.yaml", KalibrCamera("cam0", T_c0_imu, nullptr, 0.0021) +
                                               KalibrCamera("cam1", T_c1_imu, &T_c1_c0, 0.0021));
  WriteFile(dir + "/imu.yaml", kKalibrImu);
  const RigConfig rig = ImportKalibrRig(dir + "/camchain-imucam.yaml", dir + "/imu.yaml");

  ASSERT_EQ(rig.modules.size(), 1u);
  const ModuleCalib& m = rig.modules[0];
  EXPECT_EQ(m.type, ModuleType::kStereo);
  EXPECT_EQ(m.folder, "cam0");
  EXPECT_EQ(m.folder_right, "cam1");
  EXPECT_EQ(m.image_topic, "/cam0/image_raw");
  EXPECT_EQ(m.image_topic_right, "/cam1/image_raw");
  EXPECT_EQ(m.t_d, 0.0021);  // t_imu = t_cam + timeshift_cam_imu
  EXPECT_EQ(m.cam0.fx, 458.654);
  EXPECT_EQ(m.cam0.model, "pinhole-radtan");
  EXPECT_EQ(m.cam0.distortion.size(), 4u);
  EXPECT_EQ(rig.imu.rate_hz, 200.0);
  EXPECT_EQ(rig.imu.accel_noise_density, 2.0e-3);
  EXPECT_EQ(rig.imu.gyro_random_walk, 1.9393e-05);
  EXPECT_EQ(rig.imu.topic, "/imu0");

  // Inverse correctness: a point given in the camera frame maps into the IMU frame so that
  // Kalibr's T_cam_imu (from the file) maps it back. EuRoC's rotations are orthonormal to ~1e-11
  // only, which bounds the agreement with the exact 4x4 inverse.
  std::mt19937 rng(3);
  std::normal_distribution<double> n;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d p_c(n(rng), n(rng), 2.0 + n(rng));
    const Eigen::Vector3d p_imu = m.T_imu_cam * p_c;
    EXPECT_LT(((T_c0_imu * p_imu.homogeneous()).head<3>() - p_c).norm(), 1e-10);
    const Eigen::Vector3d p_imu1 = *m.T_imu_cam1 * p_c;
    EXPECT_LT(((T_c1_imu * p_imu1.homogeneous()).head<3>() - p_c).norm(), 1e-10);
  }
  // ... and the result is EuRoC's T_BS again.
  EXPECT_LT((m.T_imu_cam.Matrix() - EurocTbsCam0()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((m.T_imu_cam1->Matrix() - EurocTbsCam1()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(ImportKalibr, ThirdCameraChainedToAPairedOneIsMono) {
  const Eigen::Matrix4d T_c0_imu = EurocTbsCam0().inverse();
  const Eigen::Matrix4d T_c1_imu = EurocTbsCam1().inverse();
  const Eigen::Matrix4d T_c1_c0 = T_c1_imu * EurocTbsCam0();
  Eigen::Matrix4d T_c2_imu = Eigen::Matrix4d::Identity();
  T_c2_imu(0, 3) = 0.3;
  const Eigen::Matrix4d T_c2_c1 = T_c2_imu * EurocTbsCam1();
  const std::string dir = testing::MakeTempDir("kalibr_three");
  WriteFile(dir + "/chain.yaml", KalibrCamera("cam0", T_c0_imu, nullptr, 0.0) +
                                     KalibrCamera("cam1", T_c1_imu, &T_c1_c0, 0.0) +
                                     KalibrCamera("cam2", T_c2_imu, &T_c2_c1, -0.004));
  // Kalibr's result files nest the IMU keys under imu0.
  std::string nested = "imu0:\n";
  std::istringstream lines(kKalibrImu);
  for (std::string line; std::getline(lines, line);) nested += "  " + line + "\n";
  WriteFile(dir + "/imu.yaml", nested);
  const RigConfig rig = ImportKalibrRig(dir + "/chain.yaml", dir + "/imu.yaml");
  ASSERT_EQ(rig.modules.size(), 2u);
  EXPECT_EQ(rig.modules[0].type, ModuleType::kStereo);
  EXPECT_EQ(rig.modules[1].type, ModuleType::kMono);
  EXPECT_EQ(rig.modules[1].id, "cam2");
  EXPECT_EQ(rig.modules[1].t_d, -0.004);
  EXPECT_EQ(rig.modules[1].T_imu_cam.p, Eigen::Vector3d(-0.3, 0.0, 0.0));
}

TEST(ImportKalibr, RejectsInconsistentChainAndOmniCameras) {
  const Eigen::Matrix4d T_c0_imu = EurocTbsCam0().inverse();
  const Eigen::Matrix4d T_c1_imu = EurocTbsCam1().inverse();
  Eigen::Matrix4d wrong = T_c1_imu * EurocTbsCam0();
  wrong(0, 3) += 0.01;  // 1 cm off
  const std::string dir = testing::MakeTempDir("kalibr_bad");
  WriteFile(dir + "/imu.yaml", kKalibrImu);
  WriteFile(dir + "/chain.yaml", KalibrCamera("cam0", T_c0_imu, nullptr, 0.0) +
                                     KalibrCamera("cam1", T_c1_imu, &wrong, 0.0));
  try {
    ImportKalibrRig(dir + "/chain.yaml", dir + "/imu.yaml");
    FAIL() << "inconsistent T_cn_cnm1 accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("chain.yaml"), std::string::npos) << msg;
    EXPECT_NE(msg.find("cam1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("T_cn_cnm1 disagrees"), std::string::npos) << msg;
  }
  WriteFile(dir + "/omni.yaml", KalibrCamera("cam0", T_c0_imu, nullptr, 0.0, "omni"));
  try {
    ImportKalibrRig(dir + "/omni.yaml", dir + "/imu.yaml");
    FAIL() << "omni accepted";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("omni.yaml"), std::string::npos) << msg;
    EXPECT_NE(msg.find("cam0.camera_model: expected camera_model pinhole"), std::string::npos)
        << msg;
  }
  WriteFile(dir + "/noimu.yaml", "rostopic: /imu0\n");
  EXPECT_THROW(ImportKalibrRig(dir + "/chain.yaml", dir + "/noimu.yaml"), Error);
}

}  // namespace
}  // namespace vinsm
