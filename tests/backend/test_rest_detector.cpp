// RestCheck (src/backend/rest_detector.h) on hand-built IMU streams and windows: rest with
// rotor-like vibration, constant velocity (the IMU alone cannot tell), acceleration, blind
// cameras, and an IMU that does not yet cover the rest window.

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "backend/estimator_state.h"
#include "backend/rest_detector.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/time.h"

namespace vinsm::backend {
namespace {

constexpr std::int64_t kT0 = 1'000'000'000'000;  // 1000 s
constexpr double kFocal = 200.0;

RigConfig TwoMonoRig() {
  RigConfig rig;
  rig.source = "test_rest_detector rig";
  for (const char* id : {"front", "down"}) {
    ModuleCalib cam;
    cam.id = id;
    cam.type = ModuleType::kMono;
    cam.cam0.model = "pinhole-radtan";
    cam.cam0.width = 320;
    cam.cam0.height = 240;
    cam.cam0.fx = cam.cam0.fy = kFocal;
    cam.cam0.cx = 159.5;
    cam.cam0.cy = 119.5;
    cam.rate_hz = 20.0;
    cam.folder = id;
    rig.modules.push_back(cam);
  }
  return rig;
}

std::int64_t At(double t_s) { return kT0 + SecToNs(t_s); }

struct Fixture {
  Fixture() : s(TwoMonoRig(), EstimatorConfig{}) {}

  // IMU at 200 Hz over [0, duration]: gravity's specific force on a level body, a gyro bias,
  // white "vibration" of `vibration` m/s^2 per sample and axis, and an optional sinusoidal
  // acceleration of amplitude `accel_amplitude` along x at 1 Hz.
  void AddImu(double duration, double vibration, double accel_amplitude = 0.0) {
    std::mt19937 rng(17);
    std::normal_distribution<double> noise(0.0, 1.0);
    for (int k = 0; k * 0.005 <= duration + 1e-9; ++k) {
      const double t = 0.005 * k;
      ImuSample sample;
      sample.t_ns = At(t);
      sample.accel = Eigen::Vector3d(accel_amplitude * std::sin(2.0 * M_PI * t), 0.0,
                                     s.rig.imu.gravity_magnitude);
      for (int i = 0; i < 3; ++i) sample.accel[i] += vibration * noise(rng);
      sample.gyro = gyro_bias;
      for (int i = 0; i < 3; ++i) sample.gyro[i] += 0.01 * noise(rng);
      s.imu.push_back(sample);
    }
  }

  // Frames of `module` every 50 ms over [0, duration], `features` features each, moving
  // `px_per_frame` pixels per frame along x.
  void AddFrames(int module, double duration, int features, double px_per_frame) {
    for (int k = 0; k * 0.05 <= duration + 1e-9; ++k) {
      auto f = std::make_unique<Frame>();
      f->module = module;
      f->t_ns = At(0.05 * k);
      for (int i = 0; i < features; ++i) {
        const Eigen::Vector2d xy(-0.5 + 0.02 * i + k * px_per_frame / kFocal, 0.1 * (i % 5));
        f->own.emplace_back(i, xy);
      }
      frames.push_back(std::move(f));
    }
  }

  // The window in time order.
  RestCheck Check(double t_s) {
    std::sort(frames.begin(), frames.end(),
              [](const auto& a, const auto& b) { return a->t_ns < b->t_ns; });
    s.window = std::move(frames);
    frames.clear();
    return CheckRest(s, At(t_s));
  }

  EstimatorState s;
  Eigen::Vector3d gyro_bias{0.004, -0.002, 0.03};
  std::vector<std::unique_ptr<Frame>> frames;
};

TEST(RestCheck, VibratingImuAndStillFeaturesAreAtRestAndGiveTheGyroBias) {
  Fixture fx;
  // 0.4 m/s^2 per sample and axis (~0.7 in norm, like EuRoC's rotors on the pad): above the
  // bound per sample, but the 50 ms block means (10 samples) deviate only ~0.2 in norm.
  fx.AddImu(1.0, 0.4);
  fx.AddFrames(0, 1.0, 30, 0.0);
  const RestCheck r = fx.Check(1.0);
  EXPECT_TRUE(r.imu_covered);
  EXPECT_TRUE(r.imu_still) << r.accel_deviation << " " << r.gyro_deviation;
  EXPECT_EQ(r.voting_cameras, 1);
  EXPECT_TRUE(r.at_rest());
  EXPECT_EQ(r.still_modules, 1u);
  EXPECT_LT((r.mean_gyro - fx.gyro_bias).norm(), 0.003);
  EXPECT_NEAR(r.mean_accel.z(), fx.s.rig.imu.gravity_magnitude, 0.1);
  EXPECT_LT(r.accel_deviation, fx.s.config.backend.rest_max_accel_deviation);
}

TEST(RestCheck, ConstantVelocityIsNotRestBecauseTheFeaturesMove) {
  Fixture fx;
  fx.AddImu(1.0, 0.05);           // the IMU sees no acceleration at all
  fx.AddFrames(0, 1.0, 30, 1.0);  // 1 px per frame: 10 px over the rest window
  const RestCheck r = fx.Check(1.0);
  EXPECT_TRUE(r.imu_still);
  EXPECT_EQ(r.voting_cameras, 1);
  EXPECT_EQ(r.moving_cameras, 1);
  EXPECT_NEAR(r.max_disparity_px, 5.0, 1e-6);
  EXPECT_FALSE(r.at_rest());
}

TEST(RestCheck, AccelerationIsNotRest) {
  Fixture fx;
  // 2 m/s^2 at 1 Hz: over the half period in the rest window the block means deviate ~1 m/s^2
  // from their mean, twice the bound (1 m/s^2 gives ~0.49, at the bound: gentler motion is
  // left to the cameras).
  fx.AddImu(1.0, 0.05, 2.0);
  fx.AddFrames(0, 1.0, 30, 0.0);
  const RestCheck r = fx.Check(1.0);
  EXPECT_FALSE(r.imu_still) << r.accel_deviation;
  EXPECT_FALSE(r.at_rest());
}

TEST(RestCheck, ABlindCameraDoesNotVoteAndAloneCannotDeclareRest) {
  Fixture fx;
  fx.AddImu(1.0, 0.05);
  fx.AddFrames(0, 1.0, 3, 5.0);  // too few features: its motion is not a vote
  const RestCheck blind = fx.Check(1.0);
  EXPECT_TRUE(blind.imu_still);
  EXPECT_EQ(blind.voting_cameras, 0);
  EXPECT_FALSE(blind.at_rest());

  fx.AddFrames(0, 1.0, 3, 5.0);
  fx.AddFrames(1, 1.0, 30, 0.0);
  const RestCheck one = fx.Check(1.0);
  EXPECT_EQ(one.voting_cameras, 1);
  EXPECT_EQ(one.still_modules, 2u);
  EXPECT_TRUE(one.at_rest());
}

TEST(RestCheck, NeedsTheImuOverTheWholeRestWindowAndFramesHalfAWindowApart) {
  Fixture fx;
  fx.AddImu(0.3, 0.05);  // 0.3 s of IMU, the rest window is 0.5 s
  fx.AddFrames(0, 0.3, 30, 0.0);
  const RestCheck early = fx.Check(0.3);
  EXPECT_FALSE(early.imu_covered);
  EXPECT_FALSE(early.at_rest());

  Fixture late;
  late.AddImu(1.0, 0.05);
  late.AddFrames(0, 0.2, 30, 0.0);  // frames span 0.2 s < half the rest window
  const RestCheck short_span = late.Check(0.2 + 0.5);
  EXPECT_EQ(short_span.voting_cameras, 0);
  EXPECT_FALSE(short_span.at_rest());
}

}  // namespace
}  // namespace vinsm::backend
