#include "vinsm/pipeline/vio_runner.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <deque>
#include <limits>
#include <optional>
#include <variant>

#include <opencv2/core/utility.hpp>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_propagator.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm {
namespace {

// IMU samples kept for re-basing the IMU-rate output on a new estimate: frames wait at most
// their camera's t_d for IMU data, far less than this at any IMU rate.
constexpr std::size_t kRecentImuSamples = 2000;

}  // namespace

RigConfig SelectModules(const RigConfig& rig, const std::vector<int>& cameras) {
  RigConfig out = rig;
  out.modules.clear();
  std::vector<bool> used(rig.modules.size(), false);
  for (int c : cameras) {
    if (c < 0 || c >= static_cast<int>(rig.modules.size())) {
      throw Error(rig.source + ": camera index " + std::to_string(c) + " is not in the rig (" +
                  std::to_string(rig.modules.size()) + " modules)");
    }
    if (used[c]) throw Error(rig.source + ": camera index " + std::to_string(c) + " given twice");
    used[c] = true;
    out.modules.push_back(rig.modules[c]);
  }
  return out;
}

RunResult RunVio(MeasurementSource* source, const RigConfig& rig, const EstimatorConfig& config,
                 const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<int> cameras = options.cameras;
  if (cameras.empty()) {
    for (std::size_t i = 0; i < rig.modules.size(); ++i) cameras.push_back(static_cast<int>(i));
  }
  RunResult result;
  result.rig = SelectModules(rig, cameras);
  ValidateAgainstRig(config, static_cast<int>(result.rig.modules.size()));
  // Dataset module index -> index in the selected rig (-1: skipped).
  std::vector<int> to_selected(rig.modules.size(), -1);
  for (std::size_t i = 0; i < cameras.size(); ++i) to_selected[cameras[i]] = static_cast<int>(i);
  if (config.sequential) cv::setNumThreads(1);

  SequentialFrontend frontend(result.rig, config);
  backend::Estimator estimator(result.rig, config);
  for (const ModuleCalib& m : result.rig.modules) result.modules.push_back({m.id});
  // IMU-rate output: each new estimate re-bases the propagator at its own time, using the
  // samples that arrived since (the frame waited for them), so later rows start from it.
  std::deque<ImuSample> recent;
  ImuPropagator propagator(GravityW(rig.imu.gravity_magnitude));
  bool propagating = false;
  estimator.SetOutputCallback([&](const backend::FrameEstimate& e) {
    result.trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
    result.states.push_back(e);
    if (propagator.Rebase(e.state, e.t_ns, recent)) propagating = true;
  });

  while (auto m = source->Next()) {
    if (const auto* imu = std::get_if<ImuSample>(&*m)) {
      recent.push_back(*imu);
      if (recent.size() > kRecentImuSamples) recent.pop_front();
      estimator.AddImu(*imu);
      if (propagating) {
        // A no-op when a new estimate has just re-based the propagator through this sample.
        const ImuState& s = propagator.Propagate(*imu);
        result.imu_rate.push_back({NsToSec(imu->t_ns), Pose3(s.q, s.p)});
      }
      continue;
    }
    auto& frame = std::get<CameraFrame>(*m);
    if (frame.module < 0 || frame.module >= static_cast<int>(to_selected.size()) ||
        to_selected[frame.module] < 0) {
      continue;
    }
    frame.module = to_selected[frame.module];
    const TrackedFrame tf = frontend.Process(frame);
    ModuleRunStats& s = result.modules[frame.module];
    ++s.frames_received;
    s.features_sum += static_cast<double>(tf.measurement.features.size());
    if (tf.decision.action == FrameAction::kDrop) {
      ++s.frames_dropped;
    } else {
      ++s.frames_forwarded;
    }
    estimator.AddFrame(tf.measurement, tf.decision);
    const auto [oldest, newest] = estimator.WindowSpan();
    frontend.coordinator().SetWindowSpan(oldest, newest);
    if (options.after_frame) options.after_frame(estimator);
  }
  estimator.Finish();
  result.backend = estimator.stats();
  for (std::size_t i = 0; i < result.rig.modules.size(); ++i) {
    result.calibration.push_back(estimator.Calibration(static_cast<int>(i)));
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

RunResult RunVioOnTracks(MeasurementSource* imu, const std::vector<FrameMeasurement>& frames,
                         const RigConfig& rig, const EstimatorConfig& config,
                         const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<int> cameras = options.cameras;
  if (cameras.empty()) {
    for (std::size_t i = 0; i < rig.modules.size(); ++i) cameras.push_back(static_cast<int>(i));
  }
  RunResult result;
  result.rig = SelectModules(rig, cameras);
  ValidateAgainstRig(config, static_cast<int>(result.rig.modules.size()));
  std::vector<int> to_selected(rig.modules.size(), -1);
  for (std::size_t i = 0; i < cameras.size(); ++i) to_selected[cameras[i]] = static_cast<int>(i);
  // The back end's initialization uses OpenCV too: one thread, as in RunVio.
  if (config.sequential) cv::setNumThreads(1);

  std::vector<double> t_d;
  for (const ModuleCalib& m : result.rig.modules) t_d.push_back(m.t_d);
  Coordinator coordinator(config.coordinator, t_d);
  backend::Estimator estimator(result.rig, config);
  for (const ModuleCalib& m : result.rig.modules) result.modules.push_back({m.id});
  std::deque<ImuSample> recent;
  ImuPropagator propagator(GravityW(rig.imu.gravity_magnitude));
  bool propagating = false;
  estimator.SetOutputCallback([&](const backend::FrameEstimate& e) {
    result.trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
    result.states.push_back(e);
    if (propagator.Rebase(e.state, e.t_ns, recent)) propagating = true;
  });

  std::optional<Measurement> pending = imu->Next();
  // Feeds the IMU samples stamped up to `t_ns` (all of them for the maximum).
  const auto feed_imu = [&](std::int64_t t_ns) {
    for (; pending && MeasurementTime(*pending) <= t_ns; pending = imu->Next()) {
      const auto* sample = std::get_if<ImuSample>(&*pending);
      if (!sample) continue;
      recent.push_back(*sample);
      if (recent.size() > kRecentImuSamples) recent.pop_front();
      estimator.AddImu(*sample);
      if (propagating) {
        const ImuState& s = propagator.Propagate(*sample);
        result.imu_rate.push_back({NsToSec(sample->t_ns), Pose3(s.q, s.p)});
      }
    }
  };
  FrameMeasurement m;  // reused: copy-assignment keeps the feature buffer
  for (const FrameMeasurement& in : frames) {
    assert(in.module >= 0 && in.module < static_cast<int>(to_selected.size()));
    if (to_selected[in.module] < 0) continue;
    feed_imu(in.t_ns);
    m = in;
    m.module = to_selected[in.module];
    m.budget = coordinator.Budget(m.module);
    const FrameDecision decision = coordinator.OnFrame(m);
    ModuleRunStats& s = result.modules[m.module];
    ++s.frames_received;
    s.features_sum += static_cast<double>(m.features.size());
    if (decision.action == FrameAction::kDrop) {
      ++s.frames_dropped;
    } else {
      ++s.frames_forwarded;
    }
    estimator.AddFrame(m, decision);
    const auto [oldest, newest] = estimator.WindowSpan();
    coordinator.SetWindowSpan(oldest, newest);
    if (options.after_frame) options.after_frame(estimator);
  }
  feed_imu(std::numeric_limits<std::int64_t>::max());
  estimator.Finish();
  result.backend = estimator.stats();
  for (std::size_t i = 0; i < result.rig.modules.size(); ++i) {
    result.calibration.push_back(estimator.Calibration(static_cast<int>(i)));
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace vinsm
