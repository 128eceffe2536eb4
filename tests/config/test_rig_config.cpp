#include <random>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"

namespace vinsm {
namespace {

// Matrices survive text exactly (shortest round-trip digits), but q -> R -> q moves the quaternion
// by a few ulp, so rotations compare to 1e-14 (measured: up to 1.1e-15).
constexpr double kRotationRoundTripTol = 1e-14;

Pose3 RandomPose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Pose3(ExpSO3(Eigen::Vector3d(n(rng), n(rng), n(rng))),
               0.1 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

CameraIntrinsics RandomCamera(std::mt19937& rng, const std::string& model) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  CameraIntrinsics c;
  c.model = model;
  c.width = 640 + static_cast<int>(u(rng) * 200);
  c.height = 400 + static_cast<int>(u(rng) * 100);
  c.fx = 300.0 + 200.0 * u(rng);
  c.fy = c.fx * (1.0 + 0.01 * u(rng));
  c.cx = 0.5 * c.width + 10.0 * (u(rng) - 0.5);
  c.cy = 0.5 * c.height + 10.0 * (u(rng) - 0.5);
  for (int i = 0; i < 4; ++i) c.distortion.push_back(0.1 * (u(rng) - 0.5));
  return c;
}

// A rig with one module of each type and non-round values everywhere.
RigConfig RandomRig(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  RigConfig rig;
  rig.source = "random.yaml";
  rig.imu.rate_hz = 100.0 + 300.0 * u(rng);
  rig.imu.gyro_noise_density = 1e-4 * (1.0 + u(rng));
  rig.imu.gyro_random_walk = 1e-5 * (1.0 + u(rng));
  rig.imu.accel_noise_density = 1e-3 * (1.0 + u(rng));
  rig.imu.accel_random_walk = 1e-3 * (1.0 + u(rng));
  rig.imu.gravity_magnitude = 9.8 + 0.01 * u(rng);
  rig.imu.topic = "/imu \"quoted\"";
  rig.imu.folder = "imu_a";

  ModuleCalib mono;
  mono.id = "front";
  mono.type = ModuleType::kMono;
  mono.cam0 = RandomCamera(rng, "pinhole-radtan");
  mono.T_imu_cam = RandomPose(rng);
  mono.t_d = 0.01 * (u(rng) - 0.5);
  mono.rate_hz = 30.0 * (0.5 + u(rng));
  mono.folder = "front_cam";
  mono.image_topic = "/front/image";
  rig.modules.push_back(mono);

  ModuleCalib stereo;
  stereo.id = "top";
  stereo.type = ModuleType::kStereo;
  stereo.cam0 = RandomCamera(rng, "equidistant");
  stereo.cam1 = RandomCamera(rng, "equidistant");
  stereo.T_imu_cam = RandomPose(rng);
  stereo.T_imu_cam1 = RandomPose(rng);
  stereo.t_d = -0.003 * u(rng);
  stereo.rate_hz = 20.0 * (0.5 + u(rng));
  stereo.folder = "top_l";
  stereo.folder_right = "top_r";
  stereo.image_topic = "/top/l";
  stereo.image_topic_right = "";  // explicitly no bag topic: must survive the round trip
  rig.modules.push_back(stereo);

  ModuleCalib rgbd;
  rgbd.id = "down";
  rgbd.type = ModuleType::kRgbd;
  rgbd.cam0 = RandomCamera(rng, "pinhole-radtan");
  rgbd.cam0.distortion.clear();
  rgbd.T_imu_cam = RandomPose(rng);
  rgbd.rate_hz = 15.0 * (0.5 + u(rng));
  rgbd.folder = "down_rgb";
  rgbd.depth_folder = "down_depth";
  rgbd.image_topic = "/down/rgb";
  rgbd.depth_topic = "/down/depth";
  rgbd.depth.scale = 1e-3 * (1.0 + u(rng));
  rgbd.depth.min_m = 0.1 + 0.1 * u(rng);
  rgbd.depth.max_m = 5.0 + u(rng);
  rgbd.depth.noise_sigma_m = 0.01 * (1.0 + u(rng));
  rig.modules.push_back(rgbd);
  return rig;
}

void ExpectIntrinsicsEqual(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.fx, b.fx);
  EXPECT_EQ(a.fy, b.fy);
  EXPECT_EQ(a.cx, b.cx);
  EXPECT_EQ(a.cy, b.cy);
  EXPECT_EQ(a.distortion, b.distortion);
}

void ExpectPoseEqual(const Pose3& a, const Pose3& b) {
  EXPECT_EQ(a.p, b.p);
  EXPECT_LE((a.R() - b.R()).cwiseAbs().maxCoeff(), kRotationRoundTripTol);
}

void ExpectRigsEqual(const RigConfig& a, const RigConfig& b) {
  EXPECT_EQ(a.imu.rate_hz, b.imu.rate_hz);
  EXPECT_EQ(a.imu.gyro_noise_density, b.imu.gyro_noise_density);
  EXPECT_EQ(a.imu.gyro_random_walk, b.imu.gyro_random_walk);
  EXPECT_EQ(a.imu.accel_noise_density, b.imu.accel_noise_density);
  EXPECT_EQ(a.imu.accel_random_walk, b.imu.accel_random_walk);
  EXPECT_EQ(a.imu.gravity_magnitude, b.imu.gravity_magnitude);
  EXPECT_EQ(a.imu.topic, b.imu.topic);
  EXPECT_EQ(a.imu.folder, b.imu.folder);
  ASSERT_EQ(a.modules.size(), b.modules.size());
  for (std::size_t i = 0; i < a.modules.size(); ++i) {
    SCOPED_TRACE("module " + std::to_string(i));
    const ModuleCalib& x = a.modules[i];
    const ModuleCalib& y = b.modules[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.type, y.type);
    ExpectIntrinsicsEqual(x.cam0, y.cam0);
    ASSERT_EQ(x.cam1.has_value(), y.cam1.has_value());
    if (x.cam1) ExpectIntrinsicsEqual(*x.cam1, *y.cam1);
    ExpectPoseEqual(x.T_imu_cam, y.T_imu_cam);
    ASSERT_EQ(x.T_imu_cam1.has_value(), y.T_imu_cam1.has_value());
    if (x.T_imu_cam1) ExpectPoseEqual(*x.T_imu_cam1, *y.T_imu_cam1);
    EXPECT_EQ(x.t_d, y.t_d);
    EXPECT_EQ(x.rate_hz, y.rate_hz);
    EXPECT_EQ(x.depth.scale, y.depth.scale);
    EXPECT_EQ(x.depth.min_m, y.depth.min_m);
    EXPECT_EQ(x.depth.max_m, y.depth.max_m);
    EXPECT_EQ(x.depth.noise_sigma_m, y.depth.noise_sigma_m);
    EXPECT_EQ(x.folder, y.folder);
    EXPECT_EQ(x.folder_right, y.folder_right);
    EXPECT_EQ(x.depth_folder, y.depth_folder);
    EXPECT_EQ(x.image_topic, y.image_topic);
    EXPECT_EQ(x.image_topic_right, y.image_topic_right);
    EXPECT_EQ(x.depth_topic, y.depth_topic);
  }
}

TEST(RigConfig, RoundTripRandomRigs) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const RigConfig rig = RandomRig(seed);
    ValidateRigConfig(rig);
    const std::string text = RigConfigToYaml(rig);
    const RigConfig back = ParseRigConfig(text, "roundtrip.yaml");
    ExpectRigsEqual(rig, back);
    EXPECT_EQ(back.source, "roundtrip.yaml");
  }
}

TEST(RigConfig, ExampleFilesLoadAndRoundTrip) {
  for (const char* name : {"config/euroc/rig.yaml", "config/quadrotor_3cam/rig.yaml"}) {
    SCOPED_TRACE(name);
    const RigConfig rig = LoadRigConfig(std::string(VINSM_SOURCE_DIR) + "/" + name);
    ExpectRigsEqual(rig, ParseRigConfig(RigConfigToYaml(rig), "again.yaml"));
  }
  const RigConfig quad =
      LoadRigConfig(std::string(VINSM_SOURCE_DIR) + "/config/quadrotor_3cam/rig.yaml");
  ASSERT_EQ(quad.modules.size(), 3u);
  EXPECT_EQ(quad.modules[0].type, ModuleType::kMono);
  EXPECT_EQ(quad.modules[1].type, ModuleType::kStereo);
  EXPECT_EQ(quad.modules[2].type, ModuleType::kRgbd);
  EXPECT_EQ(quad.ModuleIndex("down"), 2);
  EXPECT_EQ(quad.ModuleIndex("nope"), -1);
  // The front camera looks along IMU +x: its optical axis (camera z) maps to IMU x.
  EXPECT_LT(
      (quad.modules[0].T_imu_cam.R() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(),
      1e-12);
}

TEST(RigConfig, OptionalKeysTakeDocumentedDefaults) {
  const std::string text = R"(
imu:
  rate_hz: 200
  gyro_noise_density: 1.0e-4
  gyro_random_walk: 0
  accel_noise_density: 1.0e-3
  accel_random_walk: 0
modules:
  - id: left
    type: stereo
    folder_right: right
    cam0: {model: pinhole-radtan, width: 640, height: 480, intrinsics: [400, 400, 320, 240]}
    T_imu_cam: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    cam1: {model: pinhole-radtan, width: 640, height: 480, intrinsics: [400, 400, 320, 240]}
    T_imu_cam1: [[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  - id: d
    type: rgbd
    depth_folder: d_depth
    cam0: {model: pinhole-radtan, width: 640, height: 480, intrinsics: [400, 400, 320, 240]}
    T_imu_cam: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
)";
  const RigConfig rig = ParseRigConfig(text, "min.yaml");
  const ImuCalib imu_defaults;
  EXPECT_EQ(rig.imu.gravity_magnitude, imu_defaults.gravity_magnitude);
  EXPECT_EQ(rig.imu.topic, imu_defaults.topic);
  EXPECT_EQ(rig.imu.folder, imu_defaults.folder);
  const ModuleCalib module_defaults;
  const ModuleCalib& s = rig.modules[0];
  EXPECT_EQ(s.folder, "left");  // folder defaults to the id
  EXPECT_EQ(s.image_topic, "/left/image_raw");
  EXPECT_EQ(s.image_topic_right, "/right/image_raw");
  EXPECT_EQ(s.rate_hz, module_defaults.rate_hz);
  EXPECT_EQ(s.t_d, module_defaults.t_d);
  EXPECT_TRUE(s.cam0.distortion.empty());
  EXPECT_EQ(s.T_imu_cam1->p, Eigen::Vector3d(0.1, 0.0, 0.0));
  const ModuleCalib& d = rig.modules[1];
  EXPECT_EQ(d.depth_topic, "/d_depth/image_raw");
  EXPECT_TRUE(d.image_topic_right.empty());
  const DepthParams depth_defaults;
  EXPECT_EQ(d.depth.scale, depth_defaults.scale);
  EXPECT_EQ(d.depth.min_m, depth_defaults.min_m);
  EXPECT_EQ(d.depth.max_m, depth_defaults.max_m);
  EXPECT_EQ(d.depth.noise_sigma_m, depth_defaults.noise_sigma_m);
}

TEST(RigConfig, PrintShowsEveryValue) {
  const RigConfig rig = RandomRig(7);
  std::ostringstream os;
  PrintRigConfig(rig, os);
  const std::string out = os.str();
  auto expect_value = [&](double v) {
    EXPECT_NE(out.find(fmt::format("{}", v)), std::string::npos) << v << " missing in\n" << out;
  };
  expect_value(rig.imu.rate_hz);
  expect_value(rig.imu.gyro_noise_density);
  expect_value(rig.imu.gyro_random_walk);
  expect_value(rig.imu.accel_noise_density);
  expect_value(rig.imu.accel_random_walk);
  expect_value(rig.imu.gravity_magnitude);
  for (const ModuleCalib& m : rig.modules) {
    EXPECT_NE(out.find(m.id), std::string::npos);
    EXPECT_NE(out.find(m.folder), std::string::npos);
    EXPECT_NE(out.find(m.image_topic), std::string::npos);
    expect_value(m.rate_hz);
    expect_value(m.t_d);
    for (const CameraIntrinsics* c : {&m.cam0, m.cam1 ? &*m.cam1 : nullptr}) {
      if (c == nullptr) continue;
      EXPECT_NE(out.find(fmt::format("{}x{}", c->width, c->height)), std::string::npos);
      for (const double v : {c->fx, c->fy, c->cx, c->cy}) expect_value(v);
      for (const double v : c->distortion) expect_value(v);
    }
    // Matrices are printed with 9 decimals.
    const Eigen::Matrix4d T = m.T_imu_cam.Matrix();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        EXPECT_NE(out.find(fmt::format("{:.9f}", T(r, c))), std::string::npos) << T(r, c);
      }
    }
  }
  const ModuleCalib& d = rig.modules[2];
  for (const double v : {d.depth.scale, d.depth.min_m, d.depth.max_m, d.depth.noise_sigma_m}) {
    expect_value(v);
  }
  EXPECT_NE(out.find(rig.modules[1].folder_right), std::string::npos);
  EXPECT_NE(out.find(d.depth_folder), std::string::npos);
  EXPECT_NE(out.find(d.depth_topic), std::string::npos);
}

TEST(RigConfig, ValidateRejectsInconsistentInMemoryRig) {
  RigConfig rig = RandomRig(3);
  rig.source = "mem.yaml";
  rig.modules[1].cam1.reset();
  try {
    ValidateRigConfig(rig);
    FAIL() << "stereo module without cam1 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mem.yaml: modules[1]: missing required key 'cam1'"),
              std::string::npos)
        << e.what();
  }
  rig = RandomRig(3);
  rig.modules[0].T_imu_cam.q.coeffs() *= 2.0;  // not a unit quaternion
  EXPECT_THROW(ValidateRigConfig(rig), Error);
  rig = RandomRig(3);
  rig.modules.clear();
  EXPECT_THROW(ValidateRigConfig(rig), Error);
}

}  // namespace
}  // namespace vinsm
