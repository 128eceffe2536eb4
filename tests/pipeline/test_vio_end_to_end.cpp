// The whole estimator (front ends, coordinator, sliding window) on rendered images: the CI-sized
// simulated flight with an accuracy bound that IMU-only dead reckoning from the same start
// cannot meet, and real EuRoC images at rest.
#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/imu/imu_propagator.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/vio_runner.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

// Target of the ci_flight scenario (posyaw-aligned ATE, metres); measured 0.010 m.
constexpr double kCiAteBound = 0.05;

Trajectory GroundTruthTrajectory(const std::string& dir) {
  Diagnostics diag;
  return ReadTrajectory(dir + "/mav0/state_groundtruth_estimate0/data.csv",
                        TrajectoryFormat::kEuroc, &diag);
}

double PosYawAte(const Trajectory& ref, const Trajectory& est) {
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  return EvaluateTrajectories(ref, est, options).ape.stats.rmse;
}

// Dead reckoning with the IMU alone from the estimator's first output state (same start, same
// biases), sampled at the estimator's output times.
Trajectory ImuOnly(const std::vector<ImuSample>& imu, const backend::FrameEstimate& start,
                   const Trajectory& at) {
  ImuPropagator propagator;
  auto it = std::lower_bound(imu.begin(), imu.end(), start.t_ns,
                             [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; });
  propagator.Reset(start.state, *it);
  Trajectory out;
  for (const StampedPose& p : at) {
    const std::int64_t t_ns = SecToNs(p.t);
    while (it != imu.end() && it->t_ns <= t_ns) propagator.Propagate(*it++);
    out.push_back(
        {NsToSec(propagator.TimeNs()), Pose3(propagator.State().q, propagator.State().p)});
  }
  return out;
}

TEST(VioEndToEnd, CiFlightMeetsAteBoundThatImuOnlyMisses) {
  const std::string dir = testing::MakeTempDir("vio_ci_flight");
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  const sim::SimReport report = sim::RunSimulation(sim::LoadScenario("ci_flight"), sim_options);
  ASSERT_GE(report.duration_s, 30.0);

  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  auto source = OpenAslDataset(dir, rig);

  // Window invariants after every frame: time order, and frames of different cameras
  // interleaved (the asynchronous window of VINS-Multi, not one camera after another).
  int frames_checked = 0;
  int max_module_changes = 0;
  bool ordered = true;
  RunOptions options;
  options.after_frame = [&](const backend::Estimator& e) {
    const std::vector<backend::WindowFrameInfo> window = e.Window();
    int changes = 0;
    for (std::size_t i = 1; i < window.size(); ++i) {
      ordered = ordered && window[i - 1].t_ns < window[i].t_ns;
      changes += window[i].module != window[i - 1].module;
    }
    max_module_changes = std::max(max_module_changes, changes);
    ++frames_checked;
  };
  const RunResult result = RunVio(source.get(), rig, config, options);

  EXPECT_GT(frames_checked, 1000);
  EXPECT_TRUE(ordered);
  EXPECT_GT(max_module_changes, static_cast<int>(rig.modules.size()));
  EXPECT_EQ(result.backend.initializations, 1);
  EXPECT_EQ(result.backend.resets, 0);
  ASSERT_GT(result.trajectory.size(), 500u);
  for (std::size_t i = 1; i < result.trajectory.size(); ++i) {
    ASSERT_GT(result.trajectory[i].t, result.trajectory[i - 1].t) << "row " << i;
  }
  for (std::size_t m = 0; m < rig.modules.size(); ++m) {
    EXPECT_GT(result.backend.modules[m].frames_marginalized, 0) << rig.modules[m].id;
  }

  const Trajectory gt = GroundTruthTrajectory(dir);
  const double ate = PosYawAte(gt, result.trajectory);
  EXPECT_LT(ate, kCiAteBound);

  // IMU-rate output: one row per IMU sample after the first estimate, as accurate as the
  // camera-rate output to within 20 %.
  Diagnostics diag;
  const std::vector<ImuSample> imu = ReadAslImu(dir + "/mav0/imu0/data.csv", &diag);
  const std::size_t imu_after_first = static_cast<std::size_t>(
      imu.end() - std::upper_bound(imu.begin(), imu.end(), result.states.front().t_ns,
                                   [](std::int64_t t, const ImuSample& s) { return t < s.t_ns; }));
  EXPECT_NEAR(static_cast<double>(result.imu_rate.size()), static_cast<double>(imu_after_first),
              2.0);
  const double ate_imu_rate = PosYawAte(gt, result.imu_rate);
  EXPECT_LT(ate_imu_rate, 1.2 * ate);
  const double ate_imu_only = PosYawAte(gt, ImuOnly(imu, result.states.front(), result.trajectory));
  EXPECT_GT(ate_imu_only, kCiAteBound) << "the bound does not need vision";
  RecordProperty("ate_m", std::to_string(ate));
  RecordProperty("ate_imu_only_m", std::to_string(ate_imu_only));
  std::cout << "ci_flight ATE " << ate << " m, IMU-rate output " << ate_imu_rate << " m, IMU only "
            << ate_imu_only << " m\n";
}

// keep_rows off (long and live runs): RunResult keeps no rows, the callbacks get exactly the
// rows a normal run returns, in order.
TEST(VioEndToEnd, StreamedOutputsEqualTheKeptRows) {
  const std::string dir = testing::MakeTempDir("vio_ci_flight_stream");
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  sim_options.duration_s = 8.0;
  sim::RunSimulation(sim::LoadScenario("ci_flight"), sim_options);
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  auto kept_source = OpenAslDataset(dir, rig);
  const RunResult kept = RunVio(kept_source.get(), rig, config);
  ASSERT_GT(kept.trajectory.size(), 50u);

  std::vector<backend::FrameEstimate> estimates;
  Trajectory imu_rate;
  RunOptions options;
  options.keep_rows = false;
  options.on_estimate = [&](const backend::FrameEstimate& e) { estimates.push_back(e); };
  options.on_imu_rate = [&](const StampedPose& p) { imu_rate.push_back(p); };
  auto streamed_source = OpenAslDataset(dir, rig);
  const RunResult streamed = RunVio(streamed_source.get(), rig, config, options);
  EXPECT_TRUE(streamed.trajectory.empty());
  EXPECT_TRUE(streamed.states.empty());
  EXPECT_TRUE(streamed.imu_rate.empty());
  // The timing statistics are kept either way (a fixed size).
  EXPECT_EQ(streamed.modules.front().frontend_ms.count(), kept.modules.front().frontend_ms.count());
  EXPECT_EQ(streamed.modules.front().frames_received, kept.modules.front().frames_received);
  ASSERT_EQ(estimates.size(), kept.states.size());
  for (std::size_t k = 0; k < estimates.size(); ++k) {
    ASSERT_EQ(estimates[k].t_ns, kept.states[k].t_ns) << "row " << k;
    ASSERT_EQ(estimates[k].state.p, kept.states[k].state.p) << "row " << k;
    ASSERT_EQ(estimates[k].state.q.coeffs(), kept.states[k].state.q.coeffs()) << "row " << k;
  }
  ASSERT_EQ(imu_rate.size(), kept.imu_rate.size());
  for (std::size_t k = 0; k < imu_rate.size(); ++k) {
    ASSERT_EQ(imu_rate[k].t, kept.imu_rate[k].t) << "row " << k;
    ASSERT_EQ(imu_rate[k].T_w_b.p, kept.imu_rate[k].T_w_b.p) << "row " << k;
  }
}

// The same flight with only the monocular front camera: visual SfM + scaled alignment
// (measured: initialized during take-off at 2.25 s, ATE 0.079 m).
TEST(VioEndToEnd, CiFlightMonocularCameraAloneInitializesAndTracks) {
  const std::string dir = testing::MakeTempDir("vio_ci_flight_mono");
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  sim::RunSimulation(sim::LoadScenario("ci_flight"), sim_options);
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  auto source = OpenAslDataset(dir, rig);
  RunOptions options;
  options.cameras = {rig.ModuleIndex("front")};
  ASSERT_GE(options.cameras.front(), 0);
  ASSERT_EQ(rig.modules[options.cameras.front()].type, ModuleType::kMono);
  const RunResult result = RunVio(source.get(), rig, config, options);
  EXPECT_EQ(result.backend.initializations, 1);
  EXPECT_EQ(result.backend.resets, 0);
  ASSERT_GT(result.trajectory.size(), 400u);
  const double ate = PosYawAte(GroundTruthTrajectory(dir), result.trajectory);
  EXPECT_LT(ate, 0.15);
  std::cout << "ci_flight, front camera only: ATE " << ate << " m\n";
}

// Online calibration (issue 6): the calibration flight's rig.yaml gives every camera t_d = 0
// and extrinsics off by 3 cm / 2 deg; the true t_d are 5, 10 and 15 ms. The estimates must
// reach 1 cm per axis, 0.5 deg and 1 ms.
TEST(VioEndToEnd, OnlineCalibrationConvergesOnTheCalibrationFlight) {
  const std::string dir = testing::MakeTempDir("vio_calibration");
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  sim_options.duration_s = 14.0;
  sim::RunSimulation(sim::LoadScenario("calibration"), sim_options);
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const RigConfig truth = LoadRigConfig(dir + "/rig_true.yaml");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  ASSERT_TRUE(config.backend.estimate_extrinsic && config.backend.estimate_td);
  auto source = OpenAslDataset(dir, rig);
  const RunResult result = RunVio(source.get(), rig, config);
  EXPECT_EQ(result.backend.resets, 0);
  ASSERT_EQ(result.calibration.size(), truth.modules.size());
  for (std::size_t m = 0; m < truth.modules.size(); ++m) {
    const ModuleCalib& t = truth.modules[m];
    const auto error = [&](const ModuleCalib& c) {
      return std::make_pair(t.T_imu_cam.Inverse() * c.T_imu_cam, std::abs(c.t_d - t.t_d));
    };
    const auto [given_T, given_td] = error(rig.modules[m]);
    const auto [est_T, est_td] = error(result.calibration[m]);
    const double given_deg = LogSO3(given_T.q).norm() * 180.0 / M_PI;
    const double est_deg = LogSO3(est_T.q).norm() * 180.0 / M_PI;
    // The test starts far from the truth...
    EXPECT_GT(given_deg, 1.9) << t.id;
    EXPECT_GT(given_T.p.norm(), 0.025) << t.id;
    EXPECT_GT(given_td, 0.004) << t.id;
    // ... and ends near it.
    EXPECT_LT(est_T.p.cwiseAbs().maxCoeff(), 0.01) << t.id;
    EXPECT_LT(est_deg, 0.5) << t.id;
    EXPECT_LT(est_td, 0.001) << t.id;
    EXPECT_GT(result.backend.modules[m].solves_extrinsic_free, 0) << t.id;
    std::cout << t.id << ": extrinsic error " << est_T.p.transpose() * 100.0 << " cm, " << est_deg
              << " deg (given " << given_deg << " deg), t_d error " << est_td * 1e3
              << " ms; solves with the extrinsic free "
              << result.backend.modules[m].solves_extrinsic_free << ", t_d free "
              << result.backend.modules[m].solves_td_free << ", states re-timed "
              << result.backend.modules[m].frames_retimed << "\n";
  }
}

// Calibration owned once (issue 17): with online t_d on and a rig whose t_d is wrong (0 instead
// of 5 / 10 / 15 ms), every coordinator decision uses the estimator's current t_d (frame time
// for the time priority and the attach test), not the rig's.
TEST(VioEndToEnd, CoordinatorDecisionsUseTheEstimatedTimeOffset) {
  const std::string dir = testing::MakeTempDir("vio_td_feedback");
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  sim_options.duration_s = 5.0;
  sim::RunSimulation(sim::LoadScenario("calibration"), sim_options);
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  ASSERT_TRUE(config.backend.estimate_td);
  std::vector<double> estimated;  // each module's t_d after the latest back-end frame
  for (const ModuleCalib& m : rig.modules) estimated.push_back(m.t_d);
  int frames = 0;
  int moved = 0;  // decisions while the estimate was > 1 ms away from the rig's t_d
  RunOptions options;
  options.after_frame = [&](const backend::Estimator& e) {
    for (std::size_t m = 0; m < estimated.size(); ++m) {
      estimated[m] = e.Calibration(static_cast<int>(m)).t_d;
    }
  };
  options.on_frame = [&](const FrameRecord& f) {
    ++frames;
    ASSERT_EQ(f.t_d, estimated[f.module]) << "frame " << frames << " of module " << f.module;
    moved += std::abs(estimated[f.module] - rig.modules[f.module].t_d) > 0.001;
  };
  auto source = OpenAslDataset(dir, rig);
  const RunResult result = RunVio(source.get(), rig, config, options);
  EXPECT_GT(frames, 200);
  EXPECT_GT(moved, 50) << "the t_d estimate never left the rig's value: nothing was tested";
  std::cout << moved << " of " << frames << " decisions with t_d > 1 ms from the rig's\n";
}

// ci_flight (24 s) with every camera switched `off` at t_off and `on` again at t_on (scripted
// simulator faults), run sequentially. The dataset stays in `dir` for the ground truth.
RunResult RunCiFlightWithAllCamerasOff(const std::string& dir, sim::FaultKind off,
                                       sim::FaultKind on, double t_off, double t_on) {
  sim::Scenario scenario = sim::LoadScenario("ci_flight");
  for (int m = 0; m < static_cast<int>(scenario.rig.modules.size()); ++m) {
    scenario.faults.push_back({t_off, m, off});
    scenario.faults.push_back({t_on, m, on});
  }
  std::stable_sort(scenario.faults.begin(), scenario.faults.end(),
                   [](const sim::FaultEvent& a, const sim::FaultEvent& b) { return a.t < b.t; });
  sim::SimOptions sim_options;
  sim_options.out_dir = dir;
  sim_options.overwrite = true;
  sim_options.duration_s = 24.0;
  sim::RunSimulation(scenario, sim_options);
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  auto source = OpenAslDataset(dir, rig);
  return RunVio(source.get(), rig, config);
}

// Every camera unplugged for 2 s mid-flight, then back (issue 6): the estimate recovers.
TEST(VioEndToEnd, AllCamerasLostForTwoSecondsRecover) {
  const std::string dir = testing::MakeTempDir("vio_all_cameras_lost");
  constexpr double kLost = 14.0;
  constexpr double kBack = 16.0;
  const RunResult result = RunCiFlightWithAllCamerasOff(dir, sim::FaultKind::kUnplug,
                                                        sim::FaultKind::kPlug, kLost, kBack);
  ASSERT_FALSE(result.trajectory.empty());
  const Trajectory gt = GroundTruthTrajectory(dir);
  const double t0 = gt.front().t;
  Trajectory after;
  for (const StampedPose& p : result.trajectory) {
    if (p.t > t0 + kBack + 1.0) after.push_back(p);
  }
  ASSERT_GT(after.size(), 100u) << "no output after the cameras came back";
  const double ate = PosYawAte(gt, result.trajectory);
  EXPECT_LT(ate, 0.15);
  EXPECT_LT(PosYawAte(gt, after), 0.05);
  std::cout << "all cameras lost for 2 s: ATE " << ate << " m, after recovery "
            << PosYawAte(gt, after) << " m, resets " << result.backend.resets << "\n";
}

// Every camera covered for 3 s: the frames keep coming without features, the dead-reckoning
// check resets the estimator, and the window re-initializes when the covers come off. The
// re-initialized trajectory must continue in the old world frame: the alignment fitted to the
// output before the reset must also fit the output after it (a new world frame would put the
// second part metres away).
TEST(VioEndToEnd, ResetWhileCamerasAreCoveredContinuesInTheSameWorldFrame) {
  const std::string dir = testing::MakeTempDir("vio_all_cameras_covered");
  constexpr double kCovered = 14.0;
  constexpr double kUncovered = 17.0;
  const RunResult result = RunCiFlightWithAllCamerasOff(
      dir, sim::FaultKind::kCover, sim::FaultKind::kUncover, kCovered, kUncovered);
  EXPECT_EQ(result.backend.resets, 1);
  EXPECT_EQ(result.backend.initializations, 2);

  const Trajectory gt = GroundTruthTrajectory(dir);
  const double t0 = gt.front().t;
  Trajectory before, after;
  for (const StampedPose& p : result.trajectory) {
    if (p.t < t0 + kCovered) before.push_back(p);
    if (p.t > t0 + kUncovered + 1.0) after.push_back(p);
  }
  ASSERT_GT(before.size(), 100u);
  ASSERT_GT(after.size(), 100u) << "no output after the covers came off";
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  const Sim3Transform before_alignment = EvaluateTrajectories(gt, before, options).alignment;
  TransformTrajectory(before_alignment, &after);
  options.alignment = AlignmentType::kNone;
  const double after_in_old_frame = EvaluateTrajectories(gt, after, options).ape.stats.rmse;
  EXPECT_LT(after_in_old_frame, 0.3);
  const double ate = PosYawAte(gt, result.trajectory);
  EXPECT_LT(ate, 0.15);
  std::cout << "all cameras covered for 3 s: resets " << result.backend.resets << ", ATE " << ate
            << " m; after the reset, in the alignment of the output before it: "
            << after_in_old_frame << " m\n";
}

TEST(VioEndToEnd, RealEurocImagesAtRestInitializeAndHold) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string dir = data + "/euroc_micro";
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config =
      LoadEstimatorConfig(std::string(VINSM_SOURCE_DIR) + "/config/euroc/estimator.yaml");
  auto source = OpenAslDataset(dir, rig);
  const RunResult result = RunVio(source.get(), rig, config);
  ASSERT_EQ(result.backend.initializations, 1);
  EXPECT_EQ(result.backend.resets, 0);
  ASSERT_GT(result.trajectory.size(), 40u);
  double drift = 0.0;
  for (const StampedPose& p : result.trajectory) {
    drift = std::max(drift, (p.T_w_b.p - result.trajectory.front().T_w_b.p).norm());
  }
  EXPECT_LT(drift, 0.02);
  std::cout << "euroc_micro: " << result.trajectory.size() << " poses, max drift " << drift
            << " m\n";
}

}  // namespace
}  // namespace vinsm
