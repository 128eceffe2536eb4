// End-to-end tests of the sliding-window Estimator on synthetic feature tracks: landmarks on the
// surfaces of a room are projected into the cameras of a multi-module rig flying a smooth
// WaypointTrajectory, with IMU data from SynthesizeImu. No images, no front end: the tracks are
// exact (or carry seeded pixel noise), so estimator errors are the estimator's own.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/backend/estimator.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/coordinator/coordinator.h"
#include "vinsm/core/geometry.h"
#include "vinsm/eval/alignment.h"
#include "vinsm/eval/metrics.h"
#include "vinsm/frontend/frame_measurement.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/sim/imu_synth.h"
#include "vinsm/sim/trajectory.h"

namespace vinsm::backend {
namespace {

constexpr std::int64_t kStartNs = 1'000'000'000'000;  // the streams start at t = 1000 s
constexpr int kImageW = 320;
constexpr int kImageH = 240;
constexpr double kFocal = 160.0;
constexpr int kMaxFeatures = 100;
constexpr int kStereo = 0;
constexpr int kMono = 1;
constexpr int kRgbd = 2;

double ToSim(std::int64_t t_ns) { return static_cast<double>(t_ns - kStartNs) * 1e-9; }

// R_b_c from the camera axes (x right, y down, z optical) expressed in the body frame.
Eigen::Quaterniond CameraAxes(const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                              const Eigen::Vector3d& z) {
  Eigen::Matrix3d R;
  R << x, y, z;
  return Eigen::Quaterniond(R);
}

CameraIntrinsics Pinhole() {
  CameraIntrinsics c;
  c.model = "pinhole-radtan";
  c.width = kImageW;
  c.height = kImageH;
  c.fx = c.fy = kFocal;
  c.cx = 0.5 * (kImageW - 1);
  c.cy = 0.5 * (kImageH - 1);
  return c;
}

// Stereo module looking along body x (0.1 m baseline), mono looking along body +y, RGB-D
// looking down.
RigConfig MakeRig(bool with_rgbd) {
  RigConfig rig;
  rig.source = "test_estimator rig";
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d Y = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d Z = Eigen::Vector3d::UnitZ();

  ModuleCalib front;
  front.id = "front";
  front.type = ModuleType::kStereo;
  front.cam0 = Pinhole();
  front.cam1 = Pinhole();
  front.T_imu_cam = Pose3(CameraAxes(-Y, -Z, X), Eigen::Vector3d(0.08, 0.05, 0.02));
  front.T_imu_cam1 = front.T_imu_cam * Pose3(Eigen::Quaterniond::Identity(), 0.1 * X);
  front.rate_hz = 20.0;
  front.folder = "cam0";
  front.folder_right = "cam1";
  rig.modules.push_back(front);

  ModuleCalib side;
  side.id = "side";
  side.type = ModuleType::kMono;
  side.cam0 = Pinhole();
  side.T_imu_cam = Pose3(CameraAxes(X, -Z, Y), Eigen::Vector3d(0.0, 0.07, -0.01));
  side.rate_hz = 15.0;
  side.folder = "cam2";
  rig.modules.push_back(side);

  if (with_rgbd) {
    ModuleCalib down;
    down.id = "down";
    down.type = ModuleType::kRgbd;
    down.cam0 = Pinhole();
    down.T_imu_cam = Pose3(CameraAxes(-Y, -X, -Z), Eigen::Vector3d(0.02, 0.0, -0.05));
    down.rate_hz = 10.0;
    down.folder = "cam3";
    down.depth_folder = "depth3";
    down.depth.noise_sigma_m = 0.005;
    rig.modules.push_back(down);
  }
  return rig;
}

// Per-module frame phase (s): the cameras are not synchronised.
double PhaseS(int module) {
  switch (module) {
    case kMono:
      return 0.013;
    case kRgbd:
      return 0.027;
    default:
      return 0.0;
  }
}

// Landmarks spread over walls, floor and ceiling of the room [-5, 5]^2 x [0, 3] (area-weighted).
std::vector<Eigen::Vector3d> RoomLandmarks(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double kHalf = 5.0;
  const double kHeight = 3.0;
  const double wall = 2.0 * kHalf * kHeight;
  const double floor = 4.0 * kHalf * kHalf;
  const double total = 4.0 * wall + 2.0 * floor;
  std::vector<Eigen::Vector3d> points;
  points.reserve(count);
  for (int i = 0; i < count; ++i) {
    double s = u(rng) * total;
    const double a = (2.0 * u(rng) - 1.0) * kHalf;  // along the surface
    const double b = u(rng);                        // across it
    if (s < 4.0 * wall) {
      const int w = static_cast<int>(s / wall);
      const double z = b * kHeight;
      const double sign = (w % 2 == 0) ? 1.0 : -1.0;
      points.emplace_back(w < 2 ? Eigen::Vector3d(sign * kHalf, a, z)
                                : Eigen::Vector3d(a, sign * kHalf, z));
    } else {
      s -= 4.0 * wall;
      const double z = s < floor ? 0.0 : kHeight;
      points.emplace_back(a, (2.0 * b - 1.0) * kHalf, z);
    }
  }
  return points;
}

// The default flight: 1.5 s at rest (initialization), then a few metres with yaw turns and
// roll/pitch swings, a hover in the middle.
std::vector<sim::Waypoint> DefaultWaypoints() {
  using V = Eigen::Vector3d;
  return {
      {0.0, V(0.0, 0.0, 1.5), 0.0, 0.0, 0.0},     {1.5, V(0.0, 0.0, 1.5), 0.0, 0.0, 0.0},
      {3.0, V(1.0, 0.3, 1.6), 0.5, 0.05, -0.05},  {4.5, V(1.8, 1.5, 1.4), 1.3, -0.05, 0.05},
      {5.5, V(1.2, 2.0, 1.5), 1.8, 0.0, 0.0},     {7.0, V(1.2, 2.0, 1.5), 1.8, 0.0, 0.0},
      {8.5, V(-0.2, 1.2, 1.6), 2.6, -0.04, 0.05}, {10.0, V(-1.0, -0.5, 1.4), 3.4, 0.05, -0.04},
      {11.0, V(-0.4, -1.0, 1.5), 3.9, 0.0, 0.0},
  };
}

struct Scenario {
  std::vector<sim::Waypoint> waypoints = DefaultWaypoints();
  double duration_s = 11.0;
  bool with_rgbd = false;
  bool imu_noise = false;    // SynthesizeImu default noise (white + bias walk) when true
  double pixel_sigma = 0.0;  // feature noise (px)
  int landmarks = 1200;
  std::uint64_t seed = 1;
  int silent_module = -1;  // this module sends nothing in [silent_from, silent_to)
  double silent_from = 0.0;
  double silent_to = 0.0;
  // Every solve_every-th frame is solved, the others are WindowSolve::kDeferred (a back end
  // behind its input, RunVioRealtime).
  int solve_every = 1;
  bool mono_only = false;  // the rig is the monocular "side" module alone (module 0)
  // The rig the estimator is given (the simulator always uses the true one): a calibration error.
  std::function<RigConfig(RigConfig)> estimator_rig;
};

// The estimator's state after one processed frame.
struct Snapshot {
  double t = 0.0;  // time of the input that was just fed (s from the start)
  bool initialized = false;
  std::vector<WindowFrameInfo> window;
  std::vector<ModuleBackendStats> modules;
};

struct RunResult {
  std::vector<FrameEstimate> outputs;
  EstimatorStats stats;
  std::vector<Snapshot> snapshots;
  int window_size = 0;
  double wall_s = 0.0;
  std::vector<int> frames_sent;
  std::vector<std::int64_t> deferred_stamps;  // frames sent as WindowSolve::kDeferred
  std::vector<Landmark> landmarks;            // Estimator::Landmarks() at the end
  InitializationReport init_report;           // at the end
};

// Projects the landmarks into one camera module at one instant: the measurement a perfect front
// end would give (plus noise), with track bookkeeping against that camera's previous frame.
class CameraSim {
 public:
  CameraSim(const ModuleCalib& calib, int module, std::uint64_t seed, double pixel_sigma,
            std::size_t num_landmarks)
      : calib_(calib),
        module_(module),
        rng_(seed * 1000003u + static_cast<std::uint64_t>(module)),
        pixel_sigma_(pixel_sigma),
        last_seen_(num_landmarks, -2),
        last_xy_(num_landmarks, Eigen::Vector2d::Zero()),
        track_length_(num_landmarks, 0) {}

  // `index` counts nominal frames (also the silent ones), so a gap breaks every track.
  FrameMeasurement Observe(const std::vector<Eigen::Vector3d>& landmarks, const Pose3& T_w_b,
                           std::int64_t t_ns, int index, double period_s) {
    FrameMeasurement m;
    m.module = module_;
    m.t_ns = t_ns;
    const Pose3 T_c_w = (T_w_b * calib_.T_imu_cam).Inverse();
    const bool stereo = calib_.type == ModuleType::kStereo;
    const bool rgbd = calib_.type == ModuleType::kRgbd;
    const Pose3 T_c1_w = stereo ? (T_w_b * *calib_.T_imu_cam1).Inverse() : Pose3();
    std::normal_distribution<double> px(0.0, 1.0);
    for (std::size_t id = 0; id < landmarks.size() && m.features.size() < kMaxFeatures; ++id) {
      Eigen::Vector2d uv;
      if (!Visible(T_c_w * landmarks[id], &uv)) continue;
      const Eigen::Vector3d p_c = T_c_w * landmarks[id];
      FeatureObservation f;
      f.id = static_cast<std::int64_t>(id);
      f.uv = uv + pixel_sigma_ * Eigen::Vector2d(px(rng_), px(rng_));
      f.xy = (f.uv - Eigen::Vector2d(calib_.cam0.cx, calib_.cam0.cy)) / kFocal;
      if (stereo) {
        Eigen::Vector2d uv_r;
        if (Visible(T_c1_w * landmarks[id], &uv_r)) {
          f.has_right = true;
          f.uv_right = uv_r + pixel_sigma_ * Eigen::Vector2d(px(rng_), px(rng_));
          f.xy_right = (f.uv_right - Eigen::Vector2d(calib_.cam1->cx, calib_.cam1->cy)) / kFocal;
          ++m.stereo_matched;
        }
      }
      if (rgbd && p_c.z() <= calib_.depth.max_m) {
        const double sigma = calib_.depth.noise_sigma_m * p_c.z() * p_c.z();
        f.depth = p_c.z() + (pixel_sigma_ > 0.0 ? sigma * px(rng_) : 0.0);
        ++m.with_depth;
      }
      if (last_seen_[id] == index - 1) {
        f.velocity = (f.xy - last_xy_[id]) / period_s;
        f.track_length = track_length_[id] + 1;
        ++m.tracked;
      } else {
        ++m.detected;
      }
      last_seen_[id] = index;
      last_xy_[id] = f.xy;
      track_length_[id] = f.track_length;
      m.features.push_back(f);
    }
    return m;
  }

 private:
  static bool Visible(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv) {
    if (p_c.z() < 0.2) return false;
    *uv = kFocal * p_c.head<2>() / p_c.z() +
          Eigen::Vector2d(0.5 * (kImageW - 1), 0.5 * (kImageH - 1));
    return uv->x() >= 2.0 && uv->y() >= 2.0 && uv->x() <= kImageW - 3.0 && uv->y() <= kImageH - 3.0;
  }

  ModuleCalib calib_;
  int module_;
  std::mt19937_64 rng_;
  double pixel_sigma_;
  std::vector<int> last_seen_;
  std::vector<Eigen::Vector2d> last_xy_;
  std::vector<int> track_length_;
};

EstimatorConfig TestConfig() {
  EstimatorConfig config;
  // Iterations, not wall time, bound every solve: on a loaded 2-core machine the default 40 ms
  // limit would make the result depend on timing.
  config.backend.max_solver_time_s = 10.0;
  return config;
}

int TotalProcessed(const EstimatorStats& s) {
  int n = 0;
  for (const ModuleBackendStats& m : s.modules) n += m.frames_inserted + m.frames_attached;
  return n;
}

RunResult Simulate(const Scenario& sc, const EstimatorConfig& config = TestConfig()) {
  RigConfig rig = MakeRig(sc.with_rgbd);
  if (sc.mono_only) rig.modules = {rig.modules[kMono]};
  const sim::WaypointTrajectory motion(sc.waypoints, "test trajectory");
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> imu_truth;
  sim::ImuSynthOptions imu_options;
  imu_options.white_noise = sc.imu_noise;
  imu_options.bias_walk = sc.imu_noise;
  sim::SynthesizeImu(motion, kStartNs, sc.duration_s, rig.imu, imu_options, sc.seed, &imu,
                     &imu_truth);
  const std::vector<Eigen::Vector3d> landmarks = RoomLandmarks(sc.landmarks, sc.seed);

  // All frames of all modules, in time order (ties: lower module first).
  std::vector<FrameMeasurement> frames;
  RunResult result;
  result.frames_sent.assign(rig.modules.size(), 0);
  for (std::size_t m = 0; m < rig.modules.size(); ++m) {
    const int module = static_cast<int>(m);
    CameraSim cam(rig.modules[m], module, sc.seed, sc.pixel_sigma, landmarks.size());
    const double period = 1.0 / rig.modules[m].rate_hz;
    for (int k = 0;; ++k) {
      const double t = PhaseS(module) + k * period;
      if (t > sc.duration_s) break;
      if (module == sc.silent_module && t >= sc.silent_from && t < sc.silent_to) continue;
      const std::int64_t t_ns = kStartNs + static_cast<std::int64_t>(std::llround(t * 1e9));
      frames.push_back(cam.Observe(landmarks, motion.Evaluate(ToSim(t_ns)).T_w_b, t_ns, k, period));
      ++result.frames_sent[m];
    }
  }
  std::stable_sort(
      frames.begin(), frames.end(),
      [](const FrameMeasurement& a, const FrameMeasurement& b) { return a.t_ns < b.t_ns; });

  Estimator estimator(sc.estimator_rig ? sc.estimator_rig(rig) : rig, config);
  estimator.SetOutputCallback([&](const FrameEstimate& e) { result.outputs.push_back(e); });
  FrameDecision insert;
  insert.action = FrameAction::kInsert;
  insert.reason = "ok";
  int processed = 0;
  const auto snapshot = [&](std::int64_t t_ns) {
    const int now = TotalProcessed(estimator.stats());
    if (now == processed) return;
    processed = now;
    result.snapshots.push_back(
        {ToSim(t_ns), estimator.initialized(), estimator.Window(), estimator.stats().modules});
  };
  const auto add_frame = [&](std::size_t k) {
    const bool deferred = (k + 1) % static_cast<std::size_t>(sc.solve_every) != 0;
    if (deferred) result.deferred_stamps.push_back(frames[k].t_ns);
    estimator.AddFrame(frames[k], insert, deferred ? WindowSolve::kDeferred : WindowSolve::kNow);
    snapshot(frames[k].t_ns);
  };
  const auto start = std::chrono::steady_clock::now();
  std::size_t j = 0;
  for (const ImuSample& s : imu) {
    // IMU first for equal stamps: the frame then finds its state time covered.
    while (j < frames.size() && frames[j].t_ns < s.t_ns) add_frame(j++);
    estimator.AddImu(s);
    snapshot(s.t_ns);
  }
  while (j < frames.size()) add_frame(j++);  // frames at the last IMU stamp
  estimator.Finish();
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats = estimator.stats();
  result.landmarks = estimator.Landmarks();
  result.init_report = estimator.initialization_report();
  result.window_size = config.backend.window_size;
  return result;
}

struct Accuracy {
  double ate_rmse = 0.0;  // posyaw-aligned position error (m)
  double ate_max = 0.0;
  double rot_max_deg = 0.0;  // rotation error after the same alignment
  double rot_rmse_deg = 0.0;
  std::size_t count = 0;
};

// Posyaw alignment of the causal outputs (t >= from_s) to the truth at their state times.
Accuracy Evaluate(const RunResult& r, const Scenario& sc, double from_s = 0.0) {
  const sim::WaypointTrajectory motion(sc.waypoints, "test trajectory");
  Trajectory est;
  Trajectory ref;
  for (const FrameEstimate& e : r.outputs) {
    const double t = ToSim(e.t_ns);
    if (t < from_s) continue;
    est.push_back({t, Pose3(e.state.q, e.state.p)});
    ref.push_back({t, motion.Evaluate(t).T_w_b});
  }
  Accuracy acc;
  acc.count = est.size();
  if (est.empty()) return acc;
  Eigen::Matrix3Xd P_est(3, est.size());
  Eigen::Matrix3Xd P_ref(3, ref.size());
  for (std::size_t i = 0; i < est.size(); ++i) {
    P_est.col(i) = est[i].T_w_b.p;
    P_ref.col(i) = ref[i].T_w_b.p;
  }
  TransformTrajectory(ComputeAlignment(AlignmentType::kPosYaw, P_est, P_ref), &est);
  const ApeResult ape = ComputeApe(ref, est);
  acc.ate_rmse = ape.stats.rmse;
  acc.ate_max = ape.stats.max;
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const double deg =
        Eigen::AngleAxisd(ref[i].T_w_b.q.conjugate() * est[i].T_w_b.q).angle() * 180.0 / M_PI;
    acc.rot_max_deg = std::max(acc.rot_max_deg, deg);
    sum_sq += deg * deg;
  }
  acc.rot_rmse_deg = std::sqrt(sum_sq / static_cast<double>(est.size()));
  return acc;
}

std::string Describe(const Accuracy& a, const RunResult& r) {
  return "ATE rmse " + std::to_string(a.ate_rmse) + " m, max " + std::to_string(a.ate_max) +
         " m; rotation rmse " + std::to_string(a.rot_rmse_deg) + " deg, max " +
         std::to_string(a.rot_max_deg) + " deg over " + std::to_string(a.count) +
         " outputs; wall " + std::to_string(r.wall_s) + " s";
}

// Structural invariants of the window after every processed frame; returns the first failure.
::testing::AssertionResult WindowInvariantsHold(const RunResult& r) {
  for (const Snapshot& s : r.snapshots) {
    if (static_cast<int>(s.window.size()) > r.window_size) {
      return ::testing::AssertionFailure() << "t = " << s.t << ": window holds " << s.window.size()
                                           << " frames, more than " << r.window_size;
    }
    for (std::size_t i = 1; i < s.window.size(); ++i) {
      if (!(s.window[i - 1].t_ns < s.window[i].t_ns)) {
        return ::testing::AssertionFailure()
               << "t = " << s.t << ": window not strictly sorted at " << i << " ("
               << s.window[i - 1].t_ns << ", " << s.window[i].t_ns << ")";
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// Times the module changes between consecutive window frames.
int ModuleChanges(const std::vector<WindowFrameInfo>& window) {
  int changes = 0;
  for (std::size_t i = 1; i < window.size(); ++i) {
    if (window[i].module != window[i - 1].module) ++changes;
  }
  return changes;
}

int CountModule(const std::vector<WindowFrameInfo>& window, int module) {
  return static_cast<int>(std::count_if(
      window.begin(), window.end(), [&](const WindowFrameInfo& f) { return f.module == module; }));
}

int Sum(const std::vector<ModuleBackendStats>& modules, int ModuleBackendStats::*field) {
  int n = 0;
  for (const ModuleBackendStats& m : modules) n += m.*field;
  return n;
}

Scenario NoiseFree() { return Scenario(); }

// SynthesizeImu's default noise (EuRoC densities, white noise and bias random walk) and 0.5 px
// feature noise.
Scenario Noisy() {
  Scenario sc;
  sc.imu_noise = true;
  sc.pixel_sigma = 0.5;
  sc.seed = 3;
  return sc;
}

// Snapshots with t in [from, to).
std::vector<const Snapshot*> Between(const RunResult& r, double from, double to) {
  std::vector<const Snapshot*> out;
  for (const Snapshot& s : r.snapshots) {
    if (s.t >= from && s.t < to) out.push_back(&s);
  }
  return out;
}

// a. Exact tracks and IMU: the estimate follows the truth to a fraction of a millimetre.
TEST(Estimator, NoiseFreeInitializesAtRestAndTracksTruth) {
  const Scenario sc = NoiseFree();
  const RunResult r = Simulate(sc);
  EXPECT_EQ(r.stats.initializations, 1);
  EXPECT_EQ(r.stats.resets, 0);
  ASSERT_FALSE(r.outputs.empty());
  // Initialized during the rest at the start (stereo + IMU alignment needs no motion).
  EXPECT_LT(ToSim(r.outputs.front().t_ns), 1.5);
  for (std::size_t i = 1; i < r.outputs.size(); ++i) {
    ASSERT_LT(r.outputs[i - 1].t_ns, r.outputs[i].t_ns) << "outputs not in time order at " << i;
  }
  // Every frame became a state or joined one (frames of another camera within
  // near_simultaneous_s of a state attach to it).
  for (std::size_t m = 0; m < r.stats.modules.size(); ++m) {
    EXPECT_EQ(r.stats.modules[m].frames_inserted + r.stats.modules[m].frames_attached,
              r.frames_sent[m])
        << "module " << m;
  }
  EXPECT_GT(r.stats.modules[kStereo].frames_attached, 0);
  // Measured: ATE rmse 0.5 mm (max 1.1 mm), rotation rmse 0.015 deg (max 0.06 deg).
  const Accuracy a = Evaluate(r, sc);
  SCOPED_TRACE(Describe(a, r));
  EXPECT_GT(a.count, 250u);
  EXPECT_LT(a.ate_rmse, 0.005);
  EXPECT_LT(a.ate_max, 0.01);
  EXPECT_LT(a.rot_max_deg, 0.3);
  EXPECT_TRUE(WindowInvariantsHold(r));
}

// b. Noisy IMU (white noise + bias walk) and 0.5 px feature noise.
TEST(Estimator, NoisyImuAndPixelsStayWithinBound) {
  const Scenario sc = Noisy();
  const RunResult r = Simulate(sc);
  EXPECT_EQ(r.stats.initializations, 1);
  EXPECT_EQ(r.stats.resets, 0);
  // Measured: ATE rmse 4.4 mm (max 15 mm), rotation rmse 0.18 deg (max 0.66 deg, soon after
  // the initialization).
  const Accuracy a = Evaluate(r, sc);
  SCOPED_TRACE(Describe(a, r));
  EXPECT_GT(a.count, 250u);
  EXPECT_LT(a.ate_rmse, 0.015);
  EXPECT_LT(a.ate_max, 0.04);
  EXPECT_LT(a.rot_rmse_deg, 0.5);
  EXPECT_LT(a.rot_max_deg, 2.0);
  EXPECT_TRUE(WindowInvariantsHold(r));
}

// b2. Every other frame deferred (inserted without its own solve, as RunVioRealtime does when
// frames wait for the back end): half the solves, the same accuracy bound, and the camera-rate
// output holds only solved frames.
TEST(Estimator, DeferredSolvesKeepAccuracyAndOutputOnlySolvedFrames) {
  Scenario sc = Noisy();
  sc.duration_s = 6.0;
  const RunResult every = Simulate(sc);
  sc.solve_every = 2;
  const RunResult half = Simulate(sc);
  EXPECT_EQ(half.stats.initializations, 1);
  EXPECT_EQ(half.stats.resets, 0);
  // Deferred frames that attach to another camera's state (or arrive before the
  // initialization) are not counted.
  EXPECT_GT(half.stats.deferred_solves, static_cast<int>(half.deferred_stamps.size()) / 3);
  EXPECT_EQ(every.stats.deferred_solves, 0);
  EXPECT_LT(half.stats.solver_iterations.count(), every.stats.solver_iterations.count() * 2 / 3);
  // Only the frame that completed the initialization may be a deferred one among the outputs.
  std::size_t deferred_outputs = 0;
  for (const FrameEstimate& e : half.outputs) {
    deferred_outputs +=
        std::count(half.deferred_stamps.begin(), half.deferred_stamps.end(), e.stamp_ns);
  }
  EXPECT_LE(deferred_outputs, 1u);
  for (std::size_t i = 1; i < half.outputs.size(); ++i) {
    ASSERT_LT(half.outputs[i - 1].t_ns, half.outputs[i].t_ns) << "outputs not in time order";
  }
  const Accuracy a_every = Evaluate(every, sc);
  const Accuracy a_half = Evaluate(half, sc);
  SCOPED_TRACE("every frame solved: " + Describe(a_every, every));
  SCOPED_TRACE("every other frame deferred: " + Describe(a_half, half));
  EXPECT_GT(a_half.count, a_every.count / 3);
  EXPECT_LT(a_half.ate_rmse, 0.015);
  EXPECT_LT(a_half.ate_max, 0.04);
  EXPECT_LT(a_half.rot_max_deg, 2.0);
  EXPECT_TRUE(WindowInvariantsHold(half));
}

// A stereo rig at rest sees its metric translations (all zero) directly, so it must initialize
// before the motion starts at 1.5 s also with noisy features, as it does without noise.
TEST(Estimator, NoisyInitializesDuringRest) {
  Scenario sc = Noisy();
  sc.duration_s = 2.2;
  const RunResult r = Simulate(sc);
  EXPECT_EQ(r.stats.initializations, 1);
  ASSERT_FALSE(r.outputs.empty());
  EXPECT_LT(ToSim(r.outputs.front().t_ns), 1.5) << "first output (initialization) time";
}

// c. Window structure after every processed frame, with three asynchronous modules.
TEST(Estimator, WindowIsSortedBoundedAndInterleaved) {
  Scenario sc = NoiseFree();
  sc.with_rgbd = true;
  sc.duration_s = 6.0;
  const RunResult r = Simulate(sc);
  EXPECT_EQ(r.stats.initializations, 1);
  EXPECT_EQ(r.stats.resets, 0);
  ASSERT_FALSE(r.snapshots.empty());
  EXPECT_TRUE(WindowInvariantsHold(r));

  // What the code does: a new frame is inserted and solved with window_size + 1 states, then
  // one frame leaves (marginalized or dropped), so between frames the window holds exactly
  // window_size frames once it has filled after the initialization.
  bool full = false;
  bool marginalized = false;
  int most_changes = 0;
  bool all_modules = false;
  for (const Snapshot& s : r.snapshots) {
    const int size = static_cast<int>(s.window.size());
    if (full) {
      ASSERT_EQ(size, r.window_size) << "t = " << s.t;
    }
    full = full || (s.initialized && size == r.window_size);
    // Once the oldest frame has been marginalized, the window's oldest frame is always tied to
    // the prior (the IMU factor of the marginalized frame ends there).
    marginalized = marginalized || Sum(s.modules, &ModuleBackendStats::frames_marginalized) > 0;
    if (marginalized) {
      ASSERT_TRUE(s.window.front().in_prior) << "t = " << s.t;
    }
    if (s.initialized) {
      most_changes = std::max(most_changes, ModuleChanges(s.window));
      all_modules =
          all_modules || (CountModule(s.window, kStereo) > 0 && CountModule(s.window, kMono) > 0 &&
                          CountModule(s.window, kRgbd) > 0);
    }
  }
  EXPECT_TRUE(full);
  EXPECT_TRUE(marginalized);
  EXPECT_TRUE(all_modules);
  // Interleaved, not grouped per camera: the module changes along the window more often than
  // there are modules.
  EXPECT_GT(most_changes, 3);  // measured: 20 of 20 possible
  // Measured: ATE rmse 0.2 mm.
  const Accuracy a = Evaluate(r, sc);
  EXPECT_LT(a.ate_rmse, 0.005) << Describe(a, r);
}

// Per-module counters of a snapshot.
ModuleBackendStats Delta(const Snapshot& from, const Snapshot& to, int module) {
  const ModuleBackendStats& a = from.modules[module];
  const ModuleBackendStats& b = to.modules[module];
  ModuleBackendStats d;
  d.frames_inserted = b.frames_inserted - a.frames_inserted;
  d.frames_attached = b.frames_attached - a.frames_attached;
  d.frames_marginalized = b.frames_marginalized - a.frames_marginalized;
  d.frames_discarded = b.frames_discarded - a.frames_discarded;
  return d;
}

// While nothing moves, every new frame of camera i finds camera i's last frame without parallax:
// that frame is dropped (same camera), nothing is marginalized, the oldest frame stays.
void ExpectHover(const RunResult& r, double from, double to) {
  const std::vector<const Snapshot*> hover = Between(r, from, to);
  ASSERT_GT(hover.size(), 20u) << "hover [" << from << ", " << to << ")";
  ASSERT_TRUE(hover.front()->initialized);
  ASSERT_EQ(static_cast<int>(hover.front()->window.size()), r.window_size);
  const std::int64_t oldest = hover.front()->window.front().t_ns;
  int inserted = 0;
  for (std::size_t k = 1; k < hover.size(); ++k) {
    const Snapshot& s = *hover[k];
    EXPECT_EQ(s.window.front().t_ns, oldest) << "oldest frame changed at t = " << s.t;
    for (int m = 0; m < static_cast<int>(s.modules.size()); ++m) {
      const ModuleBackendStats d = Delta(*hover[k - 1], s, m);
      EXPECT_EQ(d.frames_marginalized, 0) << "t = " << s.t << " module " << m;
      EXPECT_EQ(d.frames_discarded, d.frames_inserted) << "t = " << s.t << " module " << m;
      inserted += d.frames_inserted;
    }
  }
  EXPECT_GT(inserted, 20);
}

// d. Marginalization strategy (paper sec. II-C): keyframe -> marginalize the oldest frame,
// otherwise drop the camera's last frame.
TEST(Estimator, HoverDropsLastFrameMotionMarginalizesOldest) {
  const Scenario sc = NoiseFree();
  const RunResult r = Simulate(sc);
  ASSERT_EQ(r.stats.resets, 0);
  // Rest before take-off (once the window has filled after the initialization) and the hover
  // at (1.2, 2.0, 1.5) from 5.5 s to 7 s (settled by 5.7 s).
  double full_at = -1.0;
  for (const Snapshot& s : r.snapshots) {
    if (s.initialized && static_cast<int>(s.window.size()) == r.window_size) {
      full_at = s.t;
      break;
    }
  }
  ASSERT_GT(full_at, 0.0);
  ASSERT_LT(full_at, 1.2);  // measured: 0.65 s (initialized at 0.45 s)
  ExpectHover(r, full_at, 1.5);
  ExpectHover(r, 5.7, 7.0);

  // In flight the latest frames have parallax: oldest frames leave the window, from both
  // cameras, and the window moves on.
  for (const auto& [from, to] : {std::pair<double, double>{2.0, 5.0}, {7.5, 10.5}}) {
    const std::vector<const Snapshot*> flight = Between(r, from, to);
    ASSERT_GT(flight.size(), 40u);
    const Snapshot& a = *flight.front();
    const Snapshot& b = *flight.back();
    const int inserted = Sum(b.modules, &ModuleBackendStats::frames_inserted) -
                         Sum(a.modules, &ModuleBackendStats::frames_inserted);
    const int marginalized = Sum(b.modules, &ModuleBackendStats::frames_marginalized) -
                             Sum(a.modules, &ModuleBackendStats::frames_marginalized);
    const int discarded = Sum(b.modules, &ModuleBackendStats::frames_discarded) -
                          Sum(a.modules, &ModuleBackendStats::frames_discarded);
    SCOPED_TRACE("flight [" + std::to_string(from) + ", " + std::to_string(to) + ")");
    EXPECT_EQ(marginalized + discarded, inserted);  // one frame leaves per new state
    EXPECT_GT(marginalized, inserted / 3);          // measured: 85 and 89 of 89
    EXPECT_GT(Delta(a, b, kStereo).frames_marginalized, 0);
    EXPECT_GT(Delta(a, b, kMono).frames_marginalized, 0);
    EXPECT_GT(b.window.front().t_ns - a.window.front().t_ns, static_cast<std::int64_t>(2e9));
    // In steady flight (not just after a hover) the window spans a few seconds at most.
    for (const Snapshot* s : flight) {
      if (s->t < from + 1.0) continue;
      EXPECT_LT(ToSim(s->window.back().t_ns) - ToSim(s->window.front().t_ns), 2.5)
          << "t = " << s->t;
    }
  }
  // The timing counters of summary.json: one marginalization time per frame that left the
  // window, one Ceres time and iteration count per solve, within the iteration cap.
  const int left = Sum(r.stats.modules, &ModuleBackendStats::frames_marginalized) +
                   Sum(r.stats.modules, &ModuleBackendStats::frames_discarded);
  EXPECT_EQ(r.stats.marginalization_ms.count(), static_cast<std::uint64_t>(left));
  ASSERT_EQ(r.stats.ceres_ms.count(), r.stats.solver_iterations.count());
  EXPECT_GE(r.stats.ceres_ms.count(), r.stats.solver_ms.count());
  const int cap = EstimatorConfig{}.backend.max_solver_iterations;
  EXPECT_EQ(r.stats.solver_iterations.max(), cap);
  EXPECT_GE(r.stats.solver_iterations.min(), 0);
}

// e. The side camera is silent for 3 s in flight, then comes back.
TEST(Estimator, SilentCameraKeepsEstimateAndLeavesWindow) {
  Scenario sc = Noisy();
  sc.silent_module = kMono;
  sc.silent_from = 2.5;
  sc.silent_to = 5.5;
  sc.duration_s = 9.0;
  const RunResult r = Simulate(sc);
  EXPECT_EQ(r.stats.initializations, 1);
  EXPECT_EQ(r.stats.resets, 0);
  // Measured: ATE rmse 7.2 mm (max 19 mm), rotation rmse 0.21 deg.
  const Accuracy a = Evaluate(r, sc);
  EXPECT_LT(a.ate_rmse, 0.015) << Describe(a, r);
  EXPECT_LT(a.rot_rmse_deg, 0.5) << Describe(a, r);

  // Its frames leave the window one by one and none remains well before it is back (measured:
  // the last one leaves at 3.5 s, 1 s into the silence).
  const std::vector<const Snapshot*> silent = Between(r, sc.silent_from, sc.silent_to);
  ASSERT_GT(silent.size(), 40u);
  int mono = CountModule(silent.front()->window, kMono);
  EXPECT_GT(mono, 0);
  double gone_at = -1.0;
  for (const Snapshot* s : silent) {
    const int n = CountModule(s->window, kMono);
    EXPECT_LE(n, mono) << "t = " << s->t;
    mono = n;
    if (n == 0 && gone_at < 0.0) gone_at = s->t;
  }
  EXPECT_GT(gone_at, 0.0) << "side camera frames still in the window at the end of its silence";
  EXPECT_LT(gone_at, sc.silent_to - 1.0);
  for (const FrameEstimate& e : r.outputs) {
    const double t = ToSim(e.t_ns);
    if (t >= sc.silent_from && t < sc.silent_to) {
      EXPECT_EQ(e.module, kStereo) << "t = " << t;
    }
  }
  // Back: its frames are in the window again.
  const std::vector<const Snapshot*> back = Between(r, sc.silent_to + 0.5, sc.duration_s);
  ASSERT_FALSE(back.empty());
  EXPECT_GT(CountModule(back.front()->window, kMono), 0);
  EXPECT_GT(Delta(*silent.back(), *back.back(), kMono).frames_inserted, 40);
}

// g. The window's landmarks are the scene points their tracks came from (the simulator's track
// id is the point's index), in (module, track id) order, observed at least min_observations
// times and anchored in the window.
TEST(Estimator, LandmarksMatchScenePoints) {
  Scenario sc = NoiseFree();
  sc.duration_s = 3.0;
  const RunResult r = Simulate(sc);
  const std::vector<Eigen::Vector3d> points = RoomLandmarks(sc.landmarks, sc.seed);
  ASSERT_FALSE(r.outputs.empty());
  // Align the estimate's world frame to the truth's with the last output (position and yaw are
  // unobservable: the estimator's world frame is its own).
  const FrameEstimate& last = r.outputs.back();
  const sim::WaypointTrajectory motion(sc.waypoints, "test trajectory");
  const Pose3 T_true_est =
      motion.Evaluate(ToSim(last.t_ns)).T_w_b * Pose3(last.state.q, last.state.p).Inverse();
  ASSERT_GT(r.landmarks.size(), 50u);
  std::vector<double> errors;
  for (std::size_t i = 0; i < r.landmarks.size(); ++i) {
    const Landmark& l = r.landmarks[i];
    ASSERT_GE(l.module, 0);
    ASSERT_LT(l.track_id, static_cast<std::int64_t>(points.size()));
    if (i > 0) {
      const Landmark& p = r.landmarks[i - 1];
      ASSERT_TRUE(p.module < l.module || (p.module == l.module && p.track_id < l.track_id)) << i;
    }
    EXPECT_GE(l.observations, TestConfig().backend.min_observations);
    EXPECT_LE(l.anchor_t_ns, last.t_ns);
    errors.push_back((T_true_est * l.p_w - points[l.track_id]).norm());
  }
  // Exact tracks: most landmarks sit within millimetres of their scene point (a missing
  // extrinsic would shift all of them by ~0.1 m). A few with a short baseline along their ray
  // keep a depth error of decimetres after the iteration-bounded solves.
  std::sort(errors.begin(), errors.end());
  const double p90 = errors[errors.size() * 9 / 10];
  EXPECT_LT(errors[errors.size() / 2], 0.005) << r.landmarks.size() << " landmarks";
  EXPECT_LT(p90, 0.02) << r.landmarks.size() << " landmarks";
  EXPECT_LT(errors.back(), 0.5) << r.landmarks.size() << " landmarks";
}

// h. A monocular rig whose given extrinsic is rotated by 90 deg about the body x axis: with
// ample motion and features the attempts are rejected by the alignment's checks, and the
// report names the check, while the true extrinsic initializes after fewer attempts. (The
// wrong rig still initializes eventually, about a second later, with a wrong alignment: the
// consistency check of two successive alignments is the only guard; docs/BACKEND.md.)
TEST(Estimator, InitializationReportNamesTheFailingCheck) {
  Scenario sc = NoiseFree();
  sc.mono_only = true;
  sc.duration_s = 4.0;
  // The dynamic path's report: at rest the static path would start from the IMU alone,
  // whatever the extrinsic (and the rotated rig would then fail and reset).
  EstimatorConfig config = TestConfig();
  config.backend.static_init = false;
  const RunResult good = Simulate(sc, config);
  EXPECT_EQ(good.stats.initializations, 1);
  ASSERT_EQ(good.init_report.cameras.size(), 1u);
  sc.estimator_rig = [](RigConfig rig) {
    rig.modules[0].T_imu_cam =
        Pose3(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2.0, Eigen::Vector3d::UnitX())),
              Eigen::Vector3d::Zero()) *
        rig.modules[0].T_imu_cam;
    return rig;
  };
  const RunResult bad = Simulate(sc, config);
  ASSERT_EQ(bad.init_report.cameras.size(), 1u);
  const InitializationReport::Camera& c = bad.init_report.cameras[0];
  EXPECT_EQ(c.id, "side");
  EXPECT_GT(c.attempts, good.init_report.cameras[0].attempts);
  EXPECT_GT(c.best_parallax_deg, 2.0);
  EXPECT_GT(c.best_features, 20);
  EXPECT_GT(c.best_accel_excitation, 0.1);
  EXPECT_TRUE(c.rejected_by == "alignment" || c.rejected_by == "consistency" ||
              c.rejected_by == "gyro bias")
      << c.rejected_by;
  EXPECT_FALSE(c.reason.empty());
  const std::string text = bad.init_report.Describe();
  EXPECT_NE(text.find("camera 'side'"), std::string::npos) << text;
  EXPECT_NE(text.find("rejected by the " + c.rejected_by + " check"), std::string::npos) << text;
  std::cout << "true rig: " << good.init_report.Describe() << "rotated rig: " << text;
}

// Every bit of an output state.
std::vector<double> Bits(const FrameEstimate& e) {
  const ImuState& s = e.state;
  return {s.p.x(), s.p.y(), s.p.z(),  s.q.x(),  s.q.y(),  s.q.z(),  s.q.w(),  s.v.x(),
          s.v.y(), s.v.z(), s.ba.x(), s.ba.y(), s.ba.z(), s.bg.x(), s.bg.y(), s.bg.z()};
}

// f. Same input, same output, bit for bit (num_threads 1, iteration-bounded solves).
TEST(Estimator, RunsAreBitIdentical) {
  Scenario sc = Noisy();
  sc.duration_s = 3.0;
  const RunResult a = Simulate(sc);
  const RunResult b = Simulate(sc);
  ASSERT_GT(a.outputs.size(), 30u);
  ASSERT_EQ(a.outputs.size(), b.outputs.size());
  for (std::size_t i = 0; i < a.outputs.size(); ++i) {
    const FrameEstimate& x = a.outputs[i];
    const FrameEstimate& y = b.outputs[i];
    ASSERT_EQ(x.module, y.module) << i;
    ASSERT_EQ(x.stamp_ns, y.stamp_ns) << i;
    ASSERT_EQ(x.t_ns, y.t_ns) << i;
    const std::vector<double> bx = Bits(x);
    const std::vector<double> by = Bits(y);
    ASSERT_EQ(std::memcmp(bx.data(), by.data(), bx.size() * sizeof(double)), 0)
        << "output " << i << " at t = " << ToSim(x.t_ns) << " differs";
  }
  for (std::size_t m = 0; m < a.stats.modules.size(); ++m) {
    EXPECT_EQ(a.stats.modules[m].frames_inserted, b.stats.modules[m].frames_inserted);
    EXPECT_EQ(a.stats.modules[m].frames_attached, b.stats.modules[m].frames_attached);
    EXPECT_EQ(a.stats.modules[m].frames_marginalized, b.stats.modules[m].frames_marginalized);
    EXPECT_EQ(a.stats.modules[m].frames_discarded, b.stats.modules[m].frames_discarded);
  }
}

// g. The structured solver (backend.solver: structured) on the same noisy flight: the same
// trajectory as the Ceres path to a fraction of its error, the same accuracy bound, and its
// reruns bit-identical too.
TEST(Estimator, StructuredSolverFollowsCeresAndIsDeterministic) {
  Scenario sc = Noisy();
  sc.duration_s = 6.0;
  const RunResult ceres_run = Simulate(sc);
  EstimatorConfig config = TestConfig();
  config.backend.solver = "structured";
  const RunResult a = Simulate(sc, config);
  const RunResult b = Simulate(sc, config);
  ASSERT_EQ(a.outputs.size(), b.outputs.size());
  for (std::size_t i = 0; i < a.outputs.size(); ++i) {
    const std::vector<double> ba = Bits(a.outputs[i]);
    const std::vector<double> bb = Bits(b.outputs[i]);
    ASSERT_EQ(std::memcmp(ba.data(), bb.data(), ba.size() * sizeof(double)), 0) << i;
  }
  EXPECT_EQ(a.stats.resets, 0);
  const Accuracy acc_ceres = Evaluate(ceres_run, sc);
  const Accuracy acc = Evaluate(a, sc);
  SCOPED_TRACE("ceres: " + Describe(acc_ceres, ceres_run));
  SCOPED_TRACE("structured: " + Describe(acc, a));
  EXPECT_GT(acc.count, acc_ceres.count * 9 / 10);
  EXPECT_LT(acc.ate_rmse, 0.015);
  EXPECT_LT(acc.ate_rmse, acc_ceres.ate_rmse * 1.1 + 0.0005);
  // Both solvers use Ceres' dogleg rules on the same factors, but each solve stops at the
  // iteration cap, so the paths part by rounding: the two estimates stay closer to each other
  // than either is to the truth.
  double sum_sq = 0.0;
  std::size_t matched = 0;
  for (const FrameEstimate& e : a.outputs) {
    for (const FrameEstimate& c : ceres_run.outputs) {
      if (c.t_ns != e.t_ns) continue;
      sum_sq += (c.state.p - e.state.p).squaredNorm();
      ++matched;
    }
  }
  ASSERT_GT(matched, a.outputs.size() * 9 / 10);
  const double rms_diff = std::sqrt(sum_sq / static_cast<double>(matched));
  EXPECT_LT(rms_diff, acc_ceres.ate_rmse) << "rms difference " << rms_diff;
}

}  // namespace
}  // namespace vinsm::backend
