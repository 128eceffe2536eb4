#pragma once

#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/coordinator/coordinator.h"
#include "vinsm/core/types.h"
#include "vinsm/frontend/feature_tracker.h"
#include "vinsm/pipeline/bounded_queue.h"

namespace vinsm {

/// A front-end result with the coordinator's decision about it.
struct TrackedFrame {
  FrameMeasurement measurement;
  FrameDecision decision;
  std::vector<int> budgets;     ///< all cameras' budgets right after this frame's reallocation
  double track_ms = 0.0;        ///< wall time of the front end (FeatureTracker::Process)
  double coordinator_ms = 0.0;  ///< wall time of the coordinator's decision and reallocation
  cv::Mat image;  ///< the frame's (left) image, sharing its pixels (visualisation, vinsm_node)
};

/// Front ends of all modules plus the coordinator, driven sequentially in input order: the
/// deterministic mode used by tests, benchmarks and offline runs.
class SequentialFrontend {
 public:
  SequentialFrontend(const RigConfig& rig, const EstimatorConfig& config);

  /// Tracks one frame with its camera's current budget and lets the coordinator decide.
  TrackedFrame Process(const CameraFrame& frame);

  Coordinator& coordinator() { return coordinator_; }
  const FeatureTracker& tracker(int module) const { return *trackers_[module]; }

 private:
  std::vector<std::unique_ptr<FeatureTracker>> trackers_;
  Coordinator coordinator_;
};

/// The same stages with one thread per front end (paper Fig. 2): frames are queued per module
/// (bounded; the oldest frame is dropped and counted when a front end falls behind), each
/// worker tracks with its camera's budget at the time it starts, and the coordinator (behind a
/// short mutex) decides. `sink` is called from the worker threads, serialised by the same mutex,
/// in completion order. A worker that throws stops taking frames; error() reports it.
class ParallelFrontend {
 public:
  using Sink = std::function<void(TrackedFrame&&)>;
  ParallelFrontend(const RigConfig& rig, const EstimatorConfig& config, Sink sink,
                   std::size_t queue_capacity = 4);
  ~ParallelFrontend();
  ParallelFrontend(const ParallelFrontend&) = delete;
  ParallelFrontend& operator=(const ParallelFrontend&) = delete;

  /// Hands a frame to its module's worker; never blocks (drops the oldest queued frame).
  void Submit(CameraFrame frame);
  /// Processes everything queued, then stops the workers. Idempotent.
  void Finish();
  /// Frames dropped because a front end was still busy, per module.
  std::vector<std::size_t> DroppedForOverload() const;
  /// Back-end feedback to the coordinator (Coordinator::SetWindowSpan, SetTimeOffset per
  /// module: `t_d` has one entry per module); any thread.
  void SetFeedback(double t_oldest, double t_newest, const std::vector<double>& t_d);
  /// The first exception a worker threw, or null. Check after Finish().
  std::exception_ptr error() const;

 private:
  void Worker(int module);

  std::vector<std::unique_ptr<FeatureTracker>> trackers_;
  std::vector<std::unique_ptr<BoundedQueue<CameraFrame>>> queues_;
  Coordinator coordinator_;
  mutable std::mutex coordinator_mutex_;  ///< also guards error_
  Sink sink_;
  std::exception_ptr error_;
  std::vector<std::thread> threads_;
};

}  // namespace vinsm
