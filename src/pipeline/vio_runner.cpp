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
#include "vinsm/pipeline/input_guard.h"

namespace vinsm {
namespace {

// IMU samples kept for re-basing the IMU-rate output on a new estimate: frames wait at most
// their camera's t_d for IMU data, far less than this at any IMU rate.
constexpr std::size_t kRecentImuSamples = 2000;

// The selected modules of a run: the rig restricted to them and, per dataset module index, its
// index in that rig (-1: skipped).
struct Selection {
  RigConfig rig;
  std::vector<int> to_selected;
};

Selection Select(const RigConfig& rig, const RunOptions& options) {
  std::vector<int> cameras = options.cameras;
  if (cameras.empty()) {
    for (std::size_t i = 0; i < rig.modules.size(); ++i) cameras.push_back(static_cast<int>(i));
  }
  Selection out{SelectModules(rig, cameras), std::vector<int>(rig.modules.size(), -1)};
  for (std::size_t i = 0; i < cameras.size(); ++i)
    out.to_selected[cameras[i]] = static_cast<int>(i);
  return out;
}

// The back end of a sequential run and what it records into the RunResult: camera-rate states,
// IMU-rate rows (each new estimate re-bases the propagator at its own time, using the samples
// that arrived since, so later rows start from it), per-module counters and the final
// calibration. Shared by the image and the tracks driver so both record identically.
class SequentialBackend {
 public:
  SequentialBackend(const RigConfig& dataset_rig, const EstimatorConfig& config,
                    const RunOptions& options, RunResult* result)
      : options_(options),
        result_(result),
        estimator_(result->rig, config),
        propagator_(GravityW(dataset_rig.imu.gravity_magnitude)) {
    ValidateAgainstRig(config, static_cast<int>(result->rig.modules.size()));
    for (const ModuleCalib& m : result->rig.modules) result->modules.push_back({m.id});
    estimator_.SetOutputCallback([this](const backend::FrameEstimate& e) {
      if (options_.keep_rows) {
        result_->trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
        result_->states.push_back(e);
      }
      if (options_.on_estimate) options_.on_estimate(e);
      if (propagator_.Rebase(e.state, e.t_ns, recent_)) propagating_ = true;
    });
  }

  void AddImu(const ImuSample& sample) {
    recent_.push_back(sample);
    if (recent_.size() > kRecentImuSamples) recent_.pop_front();
    estimator_.AddImu(sample);
    if (propagating_) {
      // A no-op when a new estimate has just re-based the propagator through this sample.
      const ImuState& s = propagator_.Propagate(sample);
      const StampedPose row{NsToSec(sample.t_ns), Pose3(s.q, s.p)};
      if (options_.keep_rows) result_->imu_rate.push_back(row);
      if (options_.on_imu_rate) options_.on_imu_rate(row);
    }
  }

  void AddFrame(const FrameMeasurement& m, const FrameDecision& decision,
                Coordinator* coordinator) {
    if (options_.on_frame) options_.on_frame(FrameRecord::Of(m, decision.action));
    result_->modules[m.module].Count(m, decision.action);
    estimator_.AddFrame(m, decision);
    const auto [oldest, newest] = estimator_.WindowSpan();
    coordinator->SetWindowSpan(oldest, newest);
    if (options_.after_frame) options_.after_frame(estimator_);
  }

  void Finish() {
    estimator_.Finish();
    result_->backend = estimator_.stats();
    for (std::size_t i = 0; i < result_->rig.modules.size(); ++i) {
      result_->calibration.push_back(estimator_.Calibration(static_cast<int>(i)));
    }
  }

 private:
  const RunOptions& options_;
  RunResult* result_;
  backend::Estimator estimator_;
  std::deque<ImuSample> recent_;
  ImuPropagator propagator_;
  bool propagating_ = false;
};

}  // namespace

void ModuleRunStats::Count(const FrameMeasurement& m, FrameAction action) {
  ++frames_received;
  features_sum += static_cast<double>(m.features.size());
  if (action == FrameAction::kDrop) {
    ++frames_dropped;
  } else {
    ++frames_forwarded;
  }
}

FrameRecord FrameRecord::Of(const FrameMeasurement& m, FrameAction action) {
  return {m.t_ns, m.module, m.budget, m.tracked, static_cast<int>(m.features.size()), action};
}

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
  Selection selection = Select(rig, options);
  RunResult result;
  result.rig = std::move(selection.rig);
  const std::vector<int>& to_selected = selection.to_selected;
  if (config.sequential) cv::setNumThreads(1);

  SequentialFrontend frontend(result.rig, config);
  SequentialBackend backend(rig, config, options, &result);
  std::optional<std::int64_t> first_ns;
  std::int64_t last_ns = 0;
  InputGuard guard(source, rig);
  while (auto m = guard.Next()) {
    last_ns = MeasurementTime(*m);
    if (!first_ns) first_ns = last_ns;
    if (const auto* imu = std::get_if<ImuSample>(&*m)) {
      backend.AddImu(*imu);
      continue;
    }
    auto& frame = std::get<CameraFrame>(*m);
    if (frame.module < 0 || frame.module >= static_cast<int>(to_selected.size()) ||
        to_selected[frame.module] < 0) {
      continue;
    }
    frame.module = to_selected[frame.module];
    const TrackedFrame tf = frontend.Process(frame);
    if (options.keep_rows) {
      result.modules[frame.module].frontend_ms.push_back(tf.track_ms);
      result.modules[frame.module].coordinator_ms.push_back(tf.coordinator_ms);
    }
    backend.AddFrame(tf.measurement, tf.decision, &frontend.coordinator());
  }
  backend.Finish();
  result.input = guard.diagnostics();
  if (first_ns) result.data_span_s = NsToSec(last_ns - *first_ns);
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

RunResult RunVioOnTracks(MeasurementSource* imu, const std::vector<FrameMeasurement>& frames,
                         const RigConfig& rig, const EstimatorConfig& config,
                         const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  Selection selection = Select(rig, options);
  RunResult result;
  result.rig = std::move(selection.rig);
  const std::vector<int>& to_selected = selection.to_selected;
  // The back end's initialization uses OpenCV too: one thread, as in RunVio.
  if (config.sequential) cv::setNumThreads(1);

  std::vector<double> t_d;
  for (const ModuleCalib& m : result.rig.modules) t_d.push_back(m.t_d);
  Coordinator coordinator(config.coordinator, t_d);
  SequentialBackend backend(rig, config, options, &result);
  InputGuard guard(imu, rig);
  std::optional<Measurement> pending = guard.Next();
  std::int64_t first_ns = std::numeric_limits<std::int64_t>::max();
  std::int64_t last_ns = std::numeric_limits<std::int64_t>::min();
  const auto span = [&](std::int64_t t_ns) {
    first_ns = std::min(first_ns, t_ns);
    last_ns = std::max(last_ns, t_ns);
  };
  // Feeds the IMU samples stamped up to `t_ns` (all of them for the maximum).
  const auto feed_imu = [&](std::int64_t t_ns) {
    for (; pending && MeasurementTime(*pending) <= t_ns; pending = guard.Next()) {
      span(MeasurementTime(*pending));
      if (const auto* sample = std::get_if<ImuSample>(&*pending)) backend.AddImu(*sample);
    }
  };
  FrameMeasurement m;  // reused: copy-assignment keeps the feature buffer
  for (const FrameMeasurement& in : frames) {
    assert(in.module >= 0 && in.module < static_cast<int>(to_selected.size()));
    if (to_selected[in.module] < 0) continue;
    feed_imu(in.t_ns);
    span(in.t_ns);
    m = in;
    m.module = to_selected[in.module];
    const auto decide = std::chrono::steady_clock::now();
    m.budget = coordinator.Budget(m.module);
    const FrameDecision decision = coordinator.OnFrame(m);
    if (options.keep_rows) {
      result.modules[m.module].coordinator_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - decide)
              .count());
    }
    backend.AddFrame(m, decision, &coordinator);
  }
  feed_imu(std::numeric_limits<std::int64_t>::max());
  backend.Finish();
  result.input = guard.diagnostics();
  if (first_ns <= last_ns) result.data_span_s = NsToSec(last_ns - first_ns);
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace vinsm
