// End-to-end tests of the sliding-window Estimator on synthetic feature tracks: landmarks on the
// surfaces of a room are projected into the cameras of a multi-module rig flying a smooth
// WaypointTrajectory, with IMU data from SynthesizeImu. No images, no front end: the tracks are
// exact (or carry seeded pixel noise), so estimator errors are the estimator's own.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>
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
      {0.0, V(0.0, 0.0, 1.5), 0.0, 0.0, 0.0},
      {1.5, V(0.0, 0.0, 1.5), 0.0, 0.0, 0.0},
      {3.0, V(1.0, 0.3, 1.6), 0.5, 0.05, -0.05},
      {4.5, V(1.8, 1.5, 1.4), 1.3, -0.05, 0.05},
      {5.5, V(1.2, 2.0, 1.5), 1.8, 0.0, 0.0},
      {7.0, V(1.2, 2.0, 1.5), 1.8, 0.0, 0.0},
      {8.5, V(-0.2, 1.2, 1.6), 2.6, -0.04, 0.05},
      {10.0, V(-1.0, -0.5, 1.4), 3.4, 0.05, -0.04},
      {11.0, V(-0.4, -1.0, 1.5), 3.9, 0.0, 0.0},
  };
}

struct Scenario {
  std::vector<sim::Waypoint> waypoints = DefaultWaypoints();
  double duration_s = 11.0;
  bool with_rgbd = false;
  bool imu_noise = false;       // SynthesizeImu default noise (white + bias walk) when true
  double pixel_sigma = 0.0;     // feature noise (px)
  int landmarks = 1200;
  std::uint64_t seed = 1;
  int silent_module = -1;       // this module sends nothing in [silent_from, silent_to)
  double silent_from = 0.0;
  double silent_to = 0.0;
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
    return uv->x() >= 2.0 && uv->y() >= 2.0 && uv->x() <= kImageW - 3.0 &&
           uv->y() <= kImageH - 3.0;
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
  const RigConfig rig = MakeRig(sc.with_rgbd);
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
      frames.push_back(
          cam.Observe(landmarks, motion.Evaluate(ToSim(t_ns)).T_w_b, t_ns, k, period));
      ++result.frames_sent[m];
    }
  }
  std::stable_sort(frames.begin(), frames.end(),
                   [](const FrameMeasurement& a, const FrameMeasurement& b) {
                     return a.t_ns < b.t_ns;
                   });

  Estimator estimator(rig, config);
  estimator.SetOutputCallback([&](const FrameEstimate& e) { result.outputs.push_back(e); });
  FrameDecision insert;
  insert.action = FrameAction::kInsert;
  insert.reason = "ok";
  int processed = 0;
  const auto snapshot = [&](std::int64_t t_ns) {
    const int now = TotalProcessed(estimator.stats());
    if (now == processed) return;
    processed = now;
    result.snapshots.push_back({ToSim(t_ns), estimator.initialized(), estimator.Window(),
                                estimator.stats().modules});
  };
  const auto start = std::chrono::steady_clock::now();
  std::size_t j = 0;
  for (const ImuSample& s : imu) {
    // IMU first for equal stamps: the frame then finds its state time covered.
    while (j < frames.size() && frames[j].t_ns < s.t_ns) {
      estimator.AddFrame(frames[j], insert);
      snapshot(frames[j].t_ns);
      ++j;
    }
    estimator.AddImu(s);
    snapshot(s.t_ns);
  }
  estimator.Finish();
  result.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats = estimator.stats();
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
      return ::testing::AssertionFailure()
             << "t = " << s.t << ": window holds " << s.window.size() << " frames, more than "
             << r.window_size;
    }
    for (std::size_t i = 1; i < s.window.size(); ++i) {
      if (!(s.window[i - 1].t_ns < s.window[i].t_ns)) {
        return ::testing::AssertionFailure() << "t = " << s.t << ": window not strictly sorted at "
                                             << i << " (" << s.window[i - 1].t_ns << ", "
                                             << s.window[i].t_ns << ")";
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
  return static_cast<int>(std::count_if(window.begin(), window.end(),
                                        [&](const WindowFrameInfo& f) { return f.module == module; }));
}

int Sum(const std::vector<ModuleBackendStats>& modules, int ModuleBackendStats::*field) {
  int n = 0;
  for (const ModuleBackendStats& m : modules) n += m.*field;
  return n;
}


TEST(Estimator, Probe) {
  Scenario sc;
  if (std::getenv("NOISY")) { sc.imu_noise = true; sc.pixel_sigma = 0.5; }
  if (std::getenv("RGBD")) sc.with_rgbd = true;
  if (std::getenv("PIXONLY")) sc.pixel_sigma = 0.5;
  if (std::getenv("IMUONLY")) sc.imu_noise = true;
  if (std::getenv("DBG")) spdlog::set_level(spdlog::level::debug);
  const RunResult r = Simulate(sc);
  EXPECT_TRUE(WindowInvariantsHold(r)); std::printf("%d %d\n", CountModule(r.snapshots.back().window, 0), Sum(r.stats.modules, &ModuleBackendStats::frames_inserted));
  const Accuracy a = Evaluate(r, sc);
  std::printf("%s\n", Describe(a, r).c_str());
  std::printf("init %d resets %d outputs %zu\n", r.stats.initializations, r.stats.resets, r.outputs.size());
  for (std::size_t m = 0; m < r.stats.modules.size(); ++m) {
    const auto& s = r.stats.modules[m];
    std::printf("module %zu sent %d ins %d att %d marg %d disc %d\n", m, r.frames_sent[m], s.frames_inserted, s.frames_attached, s.frames_marginalized, s.frames_discarded);
  }
  double mx = 0; for (double x : r.stats.solver_ms) mx = std::max(mx, x);
  std::printf("solver max %.1f ms n %zu\n", mx, r.stats.solver_ms.size());
  for (std::size_t i = 0; i < r.snapshots.size(); i += 10) {
    const auto& s = r.snapshots[i];
    std::printf("t %.3f init %d size %zu front %.3f back %.3f changes %d\n", s.t, s.initialized, s.window.size(), s.window.empty()?0:ToSim(s.window.front().t_ns), s.window.empty()?0:ToSim(s.window.back().t_ns), ModuleChanges(s.window));
  }
  const sim::WaypointTrajectory motion(sc.waypoints, "t");
  for (std::size_t i = 0; i < r.outputs.size(); i += (i < 40 ? 2 : 20)) {
    const auto& e = r.outputs[i];
    const auto gt = motion.Evaluate(ToSim(e.t_ns));
    std::printf("out t %.3f p %.3f %.3f %.3f gt %.3f %.3f %.3f v %.3f gtv %.3f ba %.3f %.3f %.3f\n", ToSim(e.t_ns), e.state.p.x(), e.state.p.y(), e.state.p.z(), gt.T_w_b.p.x(), gt.T_w_b.p.y(), gt.T_w_b.p.z(), e.state.v.norm(), gt.v_w.norm(), e.state.ba.x(), e.state.ba.y(), e.state.ba.z());
    std::printf("    bg %.4f %.4f %.4f rot err %.3f deg\n", e.state.bg.x(), e.state.bg.y(), e.state.bg.z(), Eigen::AngleAxisd(gt.T_w_b.q.conjugate() * e.state.q).angle() * 180 / M_PI);
  }
}

}  // namespace
}  // namespace vinsm::backend
