#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

#include "vinsm/backend/estimator.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/frontend/frame_measurement.h"
#include "vinsm/imu/imu_propagator.h"
#include "vinsm/pipeline/backend_busy.h"
#include "vinsm/pipeline/bounded_queue.h"
#include "vinsm/pipeline/frontend_stage.h"
#include "vinsm/pipeline/realtime_runner.h"
#include "vinsm/pipeline/vio_runner.h"

namespace vinsm {

/// The camera modules a run uses (RunOptions::cameras): the dataset rig restricted to them and
/// the map from a dataset module index to its index in that rig.
class ModuleSelection {
 public:
  /// `cameras` empty: every module. Throws vinsm::Error as SelectModules does.
  ModuleSelection(const RigConfig& dataset_rig, const std::vector<int>& cameras);
  const RigConfig& rig() const { return rig_; }
  /// Maps a dataset module index in place to the selected rig's; false: not selected (skip it).
  bool Map(int* module) const;

 private:
  RigConfig rig_;
  std::vector<int> to_selected_;
};

/// The latest camera-rate estimate, handed from the back end to the IMU-rate output. The mutex
/// is held only to copy one FrameEstimate, never during a solve; the sequence number lets the
/// reader skip the lock when nothing is new. Any two threads.
class EstimateSlot {
 public:
  void Publish(const backend::FrameEstimate& e);
  /// Copies the estimate when it is newer than *seen (and updates *seen).
  bool FetchIfNewer(std::uint64_t* seen, backend::FrameEstimate* out) const;

 private:
  mutable std::mutex mutex_;
  backend::FrameEstimate estimate_;
  std::atomic<std::uint64_t> sequence_{0};
};

/// The IMU-rate output (docs/BACKEND.md, "IMU-rate output"): the latest estimate propagated by
/// ImuPropagator through the samples that followed it. An estimate is older than the newest
/// sample (its frame waited for the front end and the solve), so the output keeps the recent
/// samples, a bounded buffer, and re-bases through them at the first sample that reaches the
/// estimate's time. An estimate older than every kept sample is skipped and counted
/// (ImuRateCounts::stale_estimates), never integrated across the missing samples. One thread.
class ImuRateOutput {
 public:
  /// Samples kept for re-basing (5 s at 400 Hz): an estimate lags the newest sample by the
  /// front-end and back-end latency (and, in the node, the reorder delay), which the bounded
  /// back-end queue and deferred solves kept below this in every measured run (up to 3.5 s at
  /// 400 Hz played 4x on a loaded machine; RealtimeStats::imu_rate, docs/RELIABILITY.md).
  static constexpr std::size_t kRecentSamples = 2000;

  explicit ImuRateOutput(const Eigen::Vector3d& gravity_w) : propagator_(gravity_w) {}
  /// A new estimate; the output moves to it at the next sample at or after its time.
  void SetEstimate(const backend::FrameEstimate& e) { next_ = e; }
  /// The state at `sample`, or null before the first estimate or for a sample not after the
  /// newest one (ignored).
  const ImuState* Add(const ImuSample& sample);
  const ImuRateCounts& counts() const { return counts_; }

 private:
  std::deque<ImuSample> recent_;
  ImuPropagator propagator_;
  std::optional<backend::FrameEstimate> next_;
  bool propagating_ = false;
  ImuRateCounts counts_;
};

/// How a pipeline runs its front ends.
enum class FrontendKind {
  kImages,          ///< SequentialFrontend on the feeding thread (deterministic)
  kTracks,          ///< no image front end: precomputed tracks go to the coordinator
  kParallelImages,  ///< ParallelFrontend: one thread per module, frames to a back-end queue
};

/// The whole estimator as one object (docs/DESIGN.md, "Data flow"): the module selection, the
/// front ends and the coordinator, the Estimator, the IMU-rate output, the recording of the
/// RunResult and the feedback from the back end to the coordinator (window span, current
/// calibration). The drivers only feed it, and differ in their threads and queues:
/// - sequential (RunVio, RunVioOnTracks; kImages / kTracks): one thread calls AddImu and
///   AddImage / AddTracks in stream order;
/// - concurrent (RunVioRealtime, vinsm_node; kParallelImages): a feeding thread calls
///   SubmitImu / SubmitImage, a back-end thread runs RunBackend, an IMU-rate thread calls
///   PropagateImu; CloseInput ends the stream, RunBackend then drains and returns.
/// RunOptions callbacks: on_frame on the front-end side (under the coordinator mutex when
/// concurrent), on_estimate and after_frame on the back-end side, on_imu_rate on the IMU-rate
/// side.
class VioPipeline {
 public:
  /// `realtime` gives the concurrent pipeline's queues and deferral (kParallelImages only).
  /// Throws vinsm::Error for a bad selection or a config that does not fit the rig.
  VioPipeline(const RigConfig& dataset_rig, const EstimatorConfig& config,
              const RunOptions& options, FrontendKind kind, const RealtimeOptions& realtime = {});
  ~VioPipeline();
  VioPipeline(const VioPipeline&) = delete;
  VioPipeline& operator=(const VioPipeline&) = delete;

  const RigConfig& rig() const { return selection_.rig(); }
  /// Maps a dataset module index to the selected rig's in place; false: not selected.
  bool Select(int* module) const { return selection_.Map(module); }

  // ---- sequential (one thread) ----
  /// An IMU sample: the back end, then the IMU-rate output.
  void AddImu(const ImuSample& sample);
  /// A frame of a selected module (index already mapped): front end, coordinator, back end.
  void AddImage(const CameraFrame& frame);
  /// A precomputed frame (kTracks; module already mapped): the coordinator's budget is
  /// recorded, not applied, then the decision and the back end as in AddImage.
  void AddTracks(const FrameMeasurement& m);

  // ---- concurrent (kParallelImages) ----
  /// Feeding thread: a frame to its module's front-end thread (never blocks).
  void SubmitImage(CameraFrame frame);
  /// Feeding thread: an IMU sample to the back end (never dropped).
  void SubmitImu(const ImuSample& sample);
  /// Feeding thread: end of the stream; the front ends finish what they were given.
  void CloseInput();
  /// The back-end thread's loop: takes each forwarded frame once IMU samples up to its state
  /// time (stamp + the current t_d) + RealtimeOptions::imu_margin_s are in, defers its solve
  /// when others wait (at most max_deferred_solves in a row), returns after CloseInput once
  /// everything is processed (Estimator::Finish).
  void RunBackend();
  /// The first exception a front-end thread threw, or null; check after CloseInput.
  std::exception_ptr FrontendError() const;
  /// Called on the back-end thread with every frame RunBackend takes, before the estimator
  /// does (vinsm_node: track images, stereo / depth points). Set before the threads start.
  void SetBackendFrameTap(std::function<void(const TrackedFrame&)> tap) {
    backend_tap_ = std::move(tap);
  }
  /// Per-module counts of the concurrent stages (frames_released is the feeder's). Any thread,
  /// also while running.
  std::vector<ModuleRealtimeStats> RealtimeCounts() const;
  /// The back end's IMU and frame queues. Any thread, also while running.
  QueueStats BackendImuQueue() const;
  QueueStats BackendFrameQueue() const;
  /// The IMU-rate output's counts; the IMU-rate thread, or after it stopped.
  const ImuRateCounts& imu_rate_counts() const { return imu_rate_.counts(); }
  /// The back end's busy intervals (RunBackend) and the IMU-rate outputs classified against
  /// them (the IMU-propagation thread calls Classify); read the totals after RunBackend returned.
  BackendBusyLog& busy() { return busy_; }

  /// The IMU-rate output (one thread: the IMU-rate thread, or the sequential feeder): the
  /// latest estimate propagated to `sample`; records the row and calls on_imu_rate. Null
  /// before the first estimate.
  const ImuState* PropagateImu(const ImuSample& sample);

  /// Back-end thread (or sequential feeder): the current calibration of a selected module.
  ModuleCalib Calibration(int module) const { return estimator_.Calibration(module); }
  /// Back-end thread (or sequential feeder): the window's landmarks (Estimator::Landmarks).
  std::vector<backend::Landmark> Landmarks() const { return estimator_.Landmarks(); }

  /// After every thread is done: the recorded result with the back-end statistics and the
  /// final calibration. wall_s, data_span_s and input are the driver's.
  RunResult TakeResult();

 private:
  void RecordDecision(const TrackedFrame& tf);
  bool BackendImu(const ImuSample& sample);
  void BackendFrame(const FrameMeasurement& m, const FrameDecision& decision,
                    backend::WindowSolve solve);
  void Feedback();

  const RunOptions& options_;
  const RealtimeOptions realtime_;
  ModuleSelection selection_;
  const EstimatorConfig config_;  // validated against the selected rig
  RunResult result_;
  backend::Estimator estimator_;
  EstimateSlot slot_;
  // IMU-rate side.
  ImuRateOutput imu_rate_;
  std::uint64_t seen_ = 0;
  backend::FrameEstimate fetched_;
  // Front ends: one of these by kind (kTracks: the coordinator alone).
  std::unique_ptr<SequentialFrontend> sequential_;
  std::unique_ptr<Coordinator> coordinator_;
  // Concurrent queues and counts.
  BoundedQueue<TrackedFrame> backend_frames_;
  BoundedQueue<ImuSample> backend_imu_;
  // Written by the front-end sink (under the coordinator mutex) and the back-end thread, read
  // by RealtimeCounts from any thread.
  std::vector<std::atomic<int>> dropped_backend_;
  std::vector<std::atomic<int>> to_backend_;
  std::vector<double> t_d_;  // back-end thread: each module's current t_d (s)
  BackendBusyLog busy_;      // back-end thread opens and closes, IMU thread classifies
  std::function<void(const TrackedFrame&)> backend_tap_;
  std::unique_ptr<ParallelFrontend> parallel_;
};

}  // namespace vinsm
