// Unit tests of the back end's components on a hand-built window (no solver, no simulator):
// re-timing states to a new t_d (SlidingWindow), failure detection and outlier rejection
// (HealthMonitor). The end-to-end behaviour is in test_estimator.cpp.

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "backend/estimator_state.h"
#include "backend/health_monitor.h"
#include "backend/sliding_window.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/time.h"

namespace vinsm::backend {
namespace {

constexpr std::int64_t kT0 = 1'000'000'000'000;  // 1000 s
constexpr double kFocal = 160.0;

// One monocular camera whose frame is the body frame (T_imu_cam = identity).
RigConfig MonoRig() {
  RigConfig rig;
  rig.source = "test_backend_components rig";
  ModuleCalib cam;
  cam.id = "cam";
  cam.type = ModuleType::kMono;
  cam.cam0.model = "pinhole-radtan";
  cam.cam0.width = 320;
  cam.cam0.height = 240;
  cam.cam0.fx = cam.cam0.fy = kFocal;
  cam.cam0.cx = 159.5;
  cam.cam0.cy = 119.5;
  cam.rate_hz = 10.0;
  cam.folder = "cam0";
  rig.modules.push_back(cam);
  return rig;
}

std::int64_t At(double t_s) { return kT0 + SecToNs(t_s); }

// A window of frames at `times` (s) moving at 1 m/s along x, hovering (the IMU measures the
// specific force of gravity only), IMU at 200 Hz over [0, 1] s. Feature 7 is the scene point
// (0.5, 0.3, 4) seen in every frame, anchored in the first at its true depth.
struct Fixture {
  explicit Fixture(const std::vector<double>& times, EstimatorConfig config = {})
      : s(MonoRig(), config), window(&s), health(&s) {
    for (int k = 0; k <= 200; ++k) {
      ImuSample sample;
      sample.t_ns = At(0.005 * k);
      sample.accel = Eigen::Vector3d(0.0, 0.0, s.rig.imu.gravity_magnitude);
      s.imu.push_back(sample);
    }
    for (const double t : times) {
      FrameMeasurement m;
      m.module = 0;
      m.t_ns = At(t);
      FeatureObservation f;
      f.id = 7;
      f.xy = Project(t);
      f.velocity = Eigen::Vector2d(-1.0 / kPoint.z(), 0.0);  // d xy / dt at 1 m/s along x
      m.features.push_back(f);
      Frame* frame = window.InsertFrame(m);
      window.AddObservations(m, frame, 0.0);
      ImuState state;
      state.p = Eigen::Vector3d(t, 0.0, 0.0);
      state.v = Eigen::Vector3d(1.0, 0.0, 0.0);
      frame->SetState(state);
    }
    window.EnsureImuIntervals();
    Feature& feature = s.features.at({0, 7});
    feature.rho[0] = 1.0 / kPoint.z();
    feature.has_depth = true;
    feature.active = true;
    s.last_active_features = 100;
  }

  static Eigen::Vector2d Project(double t) {
    const Eigen::Vector3d p_c = kPoint - Eigen::Vector3d(t, 0.0, 0.0);
    return p_c.head<2>() / p_c.z();
  }

  Feature& feature() { return s.features.at({0, 7}); }
  void OutputFrame(int i) {
    const Frame& f = *s.window[i];
    s.last_output = FrameEstimate{f.module, f.stamp_ns, f.t_ns, f.State()};
  }

  inline static const Eigen::Vector3d kPoint{0.5, 0.3, 4.0};
  EstimatorState s;
  SlidingWindow window;
  HealthMonitor health;
};

EstimatorConfig TdConfig() {
  EstimatorConfig config;
  config.backend.estimate_td = true;
  return config;
}

TEST(SlidingWindow, RetimeMovesAllButTheOldestStateAlongTheImuMotion) {
  Fixture fx({0.1, 0.2, 0.3}, TdConfig());
  fx.s.modules[0]->td[0] = 0.002;  // the solver moved t_d by 2 ms
  fx.window.RetimeFrames();
  ASSERT_EQ(fx.s.window.size(), 3u);
  EXPECT_EQ(fx.s.window[0]->t_ns, At(0.1));  // the gauge frame stays
  for (int i = 1; i < 3; ++i) {
    const Frame& f = *fx.s.window[i];
    EXPECT_EQ(f.t_ns, f.stamp_ns + SecToNs(0.002)) << i;
    // Moved along the motion: 1 m/s for 2 ms.
    EXPECT_NEAR(f.State().p.x(), NsToSec(f.stamp_ns - kT0) + 0.002, 1e-9) << i;
    EXPECT_NEAR(f.State().v.x(), 1.0, 1e-9) << i;
  }
  // The observations' compensation is re-based on the new state time (eq. 1).
  const Feature& feature = fx.feature();
  ASSERT_EQ(feature.obs.size(), 3u);
  EXPECT_EQ(feature.obs[0].dt_to_state, 0.0);
  EXPECT_NEAR(feature.obs[1].dt_to_state, -0.002, 1e-12);
  EXPECT_NEAR(feature.obs[2].dt_to_state, -0.002, 1e-12);
  EXPECT_EQ(fx.s.stats.modules[0].frames_retimed, 2);
  // The IMU intervals end at the new times.
  EXPECT_EQ(fx.s.window[0]->to_next_t_ns, fx.s.window[1]->t_ns);
  EXPECT_EQ(fx.s.window[1]->to_next_t_ns, fx.s.window[2]->t_ns);
}

TEST(SlidingWindow, RetimeIgnoresSmallOffsetsAndFixedTd) {
  Fixture small({0.1, 0.2, 0.3}, TdConfig());
  small.s.modules[0]->td[0] = 0.0004;  // under retime_threshold_s (0.5 ms)
  small.window.RetimeFrames();
  EXPECT_EQ(small.s.window[2]->t_ns, At(0.3));
  EXPECT_EQ(small.s.stats.modules[0].frames_retimed, 0);

  Fixture fixed({0.1, 0.2, 0.3});  // estimate_td off
  fixed.s.modules[0]->td[0] = 0.002;
  fixed.window.RetimeFrames();
  EXPECT_EQ(fixed.s.window[2]->t_ns, At(0.3));
}

TEST(SlidingWindow, RetimeKeepsStatesApartAndReSorts) {
  // Frames 1 ms apart: moving the middle one by -2 ms would put it closer than
  // min_state_interval_s to the first, so it stays; the last moves past nothing.
  Fixture fx({0.100, 0.1015, 0.300}, TdConfig());
  fx.s.modules[0]->td[0] = -0.002;
  fx.window.RetimeFrames();
  EXPECT_EQ(fx.s.window[1]->t_ns, At(0.1015));
  EXPECT_EQ(fx.s.window[2]->t_ns, At(0.300) - SecToNs(0.002));
  for (std::size_t i = 1; i < fx.s.window.size(); ++i) {
    EXPECT_LT(fx.s.window[i - 1]->t_ns, fx.s.window[i]->t_ns);
  }
}

TEST(HealthMonitor, PlausibleWindowIsNoFailure) {
  Fixture fx({0.1, 0.2, 0.3});
  fx.OutputFrame(1);
  EXPECT_FALSE(fx.health.DetectFailure());
}

TEST(HealthMonitor, FailedSolveAndImplausibleStatesFail) {
  Fixture failed({0.1, 0.2});
  failed.s.last_solve_failed = true;
  EXPECT_TRUE(failed.health.DetectFailure());

  Fixture fast({0.1, 0.2});
  ImuState s = fast.s.window[1]->State();
  s.v.x() = fast.s.config.backend.failure_max_speed_m_s + 1.0;
  fast.s.window[1]->SetState(s);
  EXPECT_TRUE(fast.health.DetectFailure());

  Fixture biased({0.1, 0.2});
  s = biased.s.window[0]->State();
  s.bg.z() = biased.s.config.backend.failure_max_gyro_bias * 1.1;
  biased.s.window[0]->SetState(s);
  EXPECT_TRUE(biased.health.DetectFailure());
}

TEST(HealthMonitor, PoseJumpBeyondTheBoundFails) {
  const double dt = 0.1;
  Fixture fx({0.1, 0.1 + dt});
  fx.OutputFrame(0);
  const BackendOptions& b = fx.s.config.backend;
  const double bound = b.failure_max_jump_m + b.failure_max_speed_m_s * dt;
  ImuState s = fx.s.window[1]->State();
  s.p = fx.s.last_output->state.p + Eigen::Vector3d(0.0, bound - 0.01, 0.0);
  s.v.setZero();
  fx.s.window[1]->SetState(s);
  EXPECT_FALSE(fx.health.DetectFailure());
  s.p = fx.s.last_output->state.p + Eigen::Vector3d(0.0, bound + 0.01, 0.0);
  fx.s.window[1]->SetState(s);
  EXPECT_TRUE(fx.health.DetectFailure());
}

TEST(HealthMonitor, StarvedWindowFailsOnlyAfterTheTimeout) {
  Fixture fx({0.1, 0.2});
  fx.s.last_active_features = fx.s.config.backend.failure_min_features - 1;
  EXPECT_FALSE(fx.health.DetectFailure());  // starts the timer at t = 0.2 s
  fx.s.window[1]->t_ns = At(0.2 + 0.9 * fx.s.config.backend.failure_max_starved_s);
  EXPECT_FALSE(fx.health.DetectFailure());
  fx.s.window[1]->t_ns = At(0.2 + 1.1 * fx.s.config.backend.failure_max_starved_s);
  EXPECT_TRUE(fx.health.DetectFailure());
  // Enough features again: the timer restarts.
  Fixture again({0.1, 0.2});
  again.s.last_active_features = 1;
  EXPECT_FALSE(again.health.DetectFailure());
  again.s.last_active_features = 100;
  EXPECT_FALSE(again.health.DetectFailure());
  again.s.last_active_features = 1;
  again.s.window[1]->t_ns = At(0.2 + 1.1 * again.s.config.backend.failure_max_starved_s);
  EXPECT_FALSE(again.health.DetectFailure());
}

TEST(HealthMonitor, OutliersLoseDepthOrAreRemoved) {
  const std::vector<double> times = {0.1, 0.2, 0.3, 0.4};
  Fixture good(times);
  good.health.RejectOutliers();
  ASSERT_EQ(good.s.features.count({0, 7}), 1u);
  EXPECT_TRUE(good.feature().has_depth);

  // One bad observation of three: the depth is re-triangulated later, the track kept.
  Fixture one(times);
  one.feature().obs[3].f.xy.x() += 10.0 / kFocal;
  one.health.RejectOutliers();
  ASSERT_EQ(one.s.features.count({0, 7}), 1u);
  EXPECT_FALSE(one.feature().has_depth);

  // Two of three: a wrong track, removed.
  Fixture two(times);
  two.feature().obs[2].f.xy.x() += 10.0 / kFocal;
  two.feature().obs[3].f.xy.y() -= 10.0 / kFocal;
  two.health.RejectOutliers();
  EXPECT_EQ(two.s.features.count({0, 7}), 0u);

  // A depth beyond max_depth_m is dropped.
  Fixture far(times);
  far.feature().rho[0] = 0.5 / far.s.config.backend.max_depth_m;
  far.health.RejectOutliers();
  ASSERT_EQ(far.s.features.count({0, 7}), 1u);
  EXPECT_FALSE(far.feature().has_depth);
}

}  // namespace
}  // namespace vinsm::backend
