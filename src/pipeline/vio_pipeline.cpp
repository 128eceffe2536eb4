#include "vinsm/pipeline/vio_pipeline.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <utility>

#include <opencv2/core/utility.hpp>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

using Clock = std::chrono::steady_clock;

std::vector<int> AllOrGiven(const RigConfig& rig, const std::vector<int>& cameras) {
  if (!cameras.empty()) return cameras;
  std::vector<int> all;
  for (std::size_t i = 0; i < rig.modules.size(); ++i) all.push_back(static_cast<int>(i));
  return all;
}

// The configuration the pipeline runs with, checked against the selected rig; the concurrent
// pipeline solves against the wall clock (EstimatorConfig::sequential off).
EstimatorConfig ValidatedConfig(FrontendKind kind, const EstimatorConfig& config,
                                const RigConfig& rig, const RealtimeOptions& realtime) {
  EstimatorConfig out = config;
  if (kind == FrontendKind::kParallelImages) out.sequential = false;
  ValidateAgainstRig(out, static_cast<int>(rig.modules.size()));
  if (kind == FrontendKind::kParallelImages && realtime.max_deferred_solves < 0) {
    throw Error("real-time pipeline: max_deferred_solves must be >= 0, got " +
                std::to_string(realtime.max_deferred_solves));
  }
  if (kind == FrontendKind::kParallelImages &&
      !(realtime.test_backend_delay_s >= 0.0 && std::isfinite(realtime.test_backend_delay_s))) {
    throw Error("real-time pipeline: test_backend_delay_s must be a finite number >= 0 (s), got " +
                std::to_string(realtime.test_backend_delay_s));
  }
  return out;
}

int ProcessedFrames(const backend::EstimatorStats& s) {
  int n = 0;
  for (const backend::ModuleBackendStats& m : s.modules) n += m.frames_inserted + m.frames_attached;
  return n;
}

}  // namespace

ModuleSelection::ModuleSelection(const RigConfig& dataset_rig, const std::vector<int>& cameras)
    : rig_(SelectModules(dataset_rig, AllOrGiven(dataset_rig, cameras))),
      to_selected_(dataset_rig.modules.size(), -1) {
  const std::vector<int> used = AllOrGiven(dataset_rig, cameras);
  for (std::size_t i = 0; i < used.size(); ++i) to_selected_[used[i]] = static_cast<int>(i);
}

bool ModuleSelection::Map(int* module) const {
  if (*module < 0 || *module >= static_cast<int>(to_selected_.size())) return false;
  if (to_selected_[*module] < 0) return false;
  *module = to_selected_[*module];
  return true;
}

void EstimateSlot::Publish(const backend::FrameEstimate& e) {
  std::lock_guard<std::mutex> lock(mutex_);
  estimate_ = e;
  sequence_.store(sequence_.load(std::memory_order_relaxed) + 1, std::memory_order_release);
}

bool EstimateSlot::FetchIfNewer(std::uint64_t* seen, backend::FrameEstimate* out) const {
  if (sequence_.load(std::memory_order_acquire) == *seen) return false;
  std::lock_guard<std::mutex> lock(mutex_);
  *out = estimate_;
  *seen = sequence_.load(std::memory_order_relaxed);
  return true;
}

const ImuState* ImuRateOutput::Add(const ImuSample& sample) {
  if (!recent_.empty() && sample.t_ns <= recent_.back().t_ns) return nullptr;
  recent_.push_back(sample);
  if (recent_.size() > kRecentSamples) recent_.pop_front();
  if (next_ && next_->t_ns <= sample.t_ns) {
    if (propagator_.Rebase(next_->state, next_->t_ns, recent_)) {
      propagating_ = true;
      ++counts_.rebased;
      counts_.max_estimate_lag_s =
          std::max(counts_.max_estimate_lag_s, NsToSec(sample.t_ns - next_->t_ns));
    } else {
      ++counts_.stale_estimates;
    }
    next_.reset();
  }
  if (!propagating_) return nullptr;
  // A no-op when the re-basing has just reached this sample.
  return &propagator_.Propagate(sample);
}

VioPipeline::VioPipeline(const RigConfig& dataset_rig, const EstimatorConfig& config,
                         const RunOptions& options, FrontendKind kind,
                         const RealtimeOptions& realtime)
    : options_(options),
      realtime_(realtime),
      selection_(dataset_rig, options.cameras),
      config_(ValidatedConfig(kind, config, selection_.rig(), realtime)),
      estimator_(selection_.rig(), config_),
      imu_rate_(GravityW(dataset_rig.imu.gravity_magnitude)),
      backend_frames_(realtime.backend_queue_capacity),
      backend_imu_(realtime.backend_imu_capacity),
      dropped_backend_(selection_.rig().modules.size()),
      to_backend_(selection_.rig().modules.size()) {
  // The back end's initialization uses OpenCV too: one thread in the deterministic mode.
  if (config_.sequential) cv::setNumThreads(1);
  result_.rig = rig();
  for (const ModuleCalib& m : rig().modules) result_.modules.push_back({m.id});
  for (const ModuleCalib& m : rig().modules) t_d_.push_back(m.t_d);
  estimator_.SetOutputCallback([this](const backend::FrameEstimate& e) {
    if (options_.keep_rows) {
      result_.trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
      result_.states.push_back(e);
    }
    if (options_.on_estimate) options_.on_estimate(e);
    slot_.Publish(e);
  });
  switch (kind) {
    case FrontendKind::kImages:
      sequential_ = std::make_unique<SequentialFrontend>(rig(), config_);
      break;
    case FrontendKind::kTracks: {
      std::vector<double> t_d;
      for (const ModuleCalib& m : rig().modules) t_d.push_back(m.t_d);
      coordinator_ = std::make_unique<Coordinator>(config_.coordinator, t_d);
      break;
    }
    case FrontendKind::kParallelImages:
      // Runs on the front-end workers, serialised by the coordinator mutex.
      parallel_ = std::make_unique<ParallelFrontend>(
          rig(), config_,
          [this](TrackedFrame&& tf) {
            RecordDecision(tf);
            // A dropped frame is counted but the estimator ignores it, as in sequential mode.
            if (tf.decision.action == FrameAction::kDrop) return;
            std::optional<TrackedFrame> evicted;
            backend_frames_.PushOrDropOldest(std::move(tf), &evicted);
            if (evicted) ++dropped_backend_[evicted->measurement.module];
          },
          realtime.frontend_queue_capacity);
      break;
  }
}

VioPipeline::~VioPipeline() {
  // The front-end workers use this object: they stop first.
  if (parallel_) parallel_->Finish();
}

// ---- front-end side ----------------------------------------------------------------------------

void VioPipeline::RecordDecision(const TrackedFrame& tf) {
  const FrameMeasurement& m = tf.measurement;
  if (options_.on_frame) options_.on_frame(FrameRecord::Of(m, tf.decision));
  ModuleRunStats& s = result_.modules[m.module];
  s.Count(m, tf.decision.action);
  if (!coordinator_) s.frontend_ms.Add(tf.track_ms);  // tracks: no image front end
  s.coordinator_ms.Add(tf.coordinator_ms);
}

void VioPipeline::AddImu(const ImuSample& sample) {
  BackendImu(sample);
  PropagateImu(sample);
}

void VioPipeline::AddImage(const CameraFrame& frame) {
  assert(sequential_);
  const TrackedFrame tf = sequential_->Process(frame);
  RecordDecision(tf);
  BackendFrame(tf.measurement, tf.decision, backend::WindowSolve::kNow);
}

void VioPipeline::AddTracks(const FrameMeasurement& in) {
  assert(coordinator_);
  TrackedFrame tf;  // the measurement is copied: its budget is the coordinator's
  tf.measurement = in;
  const auto decide = Clock::now();
  tf.measurement.budget = coordinator_->Budget(in.module);
  tf.decision = coordinator_->OnFrame(tf.measurement);
  tf.coordinator_ms = std::chrono::duration<double, std::milli>(Clock::now() - decide).count();
  RecordDecision(tf);
  BackendFrame(tf.measurement, tf.decision, backend::WindowSolve::kNow);
}

void VioPipeline::SubmitImage(CameraFrame frame) {
  assert(parallel_);
  parallel_->Submit(std::move(frame));
}

// Drop oldest when full (RealtimeOptions::backend_imu_capacity): blocking would stall the
// feeder and with it the IMU-rate output; the hole is counted and the estimator restarts across
// it when it is longer than backend.imu_gap_restart_s.
void VioPipeline::SubmitImu(const ImuSample& sample) { backend_imu_.PushOrDropOldest(sample); }

void VioPipeline::CloseInput() {
  if (parallel_) parallel_->Finish();
  backend_frames_.Shutdown();
  backend_imu_.Shutdown();
}

// ---- back-end side -----------------------------------------------------------------------------

bool VioPipeline::BackendImu(const ImuSample& sample) {
  // A frame the estimator held back (waiting for IMU) is processed here.
  const int processed = ProcessedFrames(estimator_.stats());
  estimator_.AddImu(sample);
  return ProcessedFrames(estimator_.stats()) != processed;
}

void VioPipeline::BackendFrame(const FrameMeasurement& m, const FrameDecision& decision,
                               backend::WindowSolve solve) {
  estimator_.AddFrame(m, decision, solve);
  Feedback();
  if (options_.after_frame) options_.after_frame(estimator_);
}

// The one feedback path from the back end: the window span (the coordinator's silence limit)
// and each module's current time offset, which the estimator owns (online t_d): the
// coordinator's frame times and the back end's wait for IMU use it.
void VioPipeline::Feedback() {
  const auto [oldest, newest] = estimator_.WindowSpan();
  for (std::size_t i = 0; i < t_d_.size(); ++i) {
    t_d_[i] = estimator_.Calibration(static_cast<int>(i)).t_d;
  }
  if (parallel_) {
    parallel_->SetFeedback(oldest, newest, t_d_);
    return;
  }
  Coordinator& c = coordinator_ ? *coordinator_ : sequential_->coordinator();
  c.SetWindowSpan(oldest, newest);
  for (std::size_t i = 0; i < t_d_.size(); ++i) c.SetTimeOffset(static_cast<int>(i), t_d_[i]);
}

void VioPipeline::RunBackend() {
  assert(parallel_);
  const std::int64_t margin_ns = SecToNs(realtime_.imu_margin_s);
  std::int64_t latest_imu = std::numeric_limits<std::int64_t>::min();
  int deferred_in_a_row = 0;
  const auto add_imu = [&](const ImuSample& s) {
    busy_.Open();
    busy_.Close(BackendImu(s));
    latest_imu = std::max(latest_imu, s.t_ns);
  };
  while (std::optional<TrackedFrame> tf = backend_frames_.Pop()) {
    const int module = tf->measurement.module;
    const std::int64_t needed = tf->measurement.t_ns + SecToNs(t_d_[module]) + margin_ns;
    while (std::optional<ImuSample> s = backend_imu_.TryPop()) add_imu(*s);
    while (latest_imu < needed) {
      std::optional<ImuSample> s = backend_imu_.Pop();
      if (!s) break;  // end of stream: the estimator holds the frame back, Finish discards it
      add_imu(*s);
    }
    // Behind its input, the back end solves once for the frames waiting (the next solve
    // covers this one) rather than letting the bounded queue drop them; but it never defers
    // more than max_deferred_solves in a row, so a back end that stays behind still solves.
    const bool defer =
        backend_frames_.Size() > 0 && deferred_in_a_row < realtime_.max_deferred_solves;
    deferred_in_a_row = defer ? deferred_in_a_row + 1 : 0;
    if (backend_tap_) backend_tap_(*tf);
    busy_.Open();
    BackendFrame(tf->measurement, tf->decision,
                 defer ? backend::WindowSolve::kDeferred : backend::WindowSolve::kNow);
    if (realtime_.test_backend_delay_s > 0.0) {
      std::this_thread::sleep_for(std::chrono::duration<double>(realtime_.test_backend_delay_s));
    }
    busy_.Close(true);
    ++to_backend_[module];
  }
  while (std::optional<ImuSample> s = backend_imu_.Pop()) add_imu(*s);
  estimator_.Finish();
}

std::exception_ptr VioPipeline::FrontendError() const {
  return parallel_ ? parallel_->error() : nullptr;
}

std::vector<ModuleRealtimeStats> VioPipeline::RealtimeCounts() const {
  std::vector<ModuleRealtimeStats> out(rig().modules.size());
  const std::vector<std::size_t> dropped =
      parallel_ ? parallel_->DroppedForOverload() : std::vector<std::size_t>(out.size(), 0);
  for (std::size_t m = 0; m < out.size(); ++m) {
    out[m].dropped_overload_frontend = static_cast<int>(dropped[m]);
    out[m].dropped_overload_backend = dropped_backend_[m].load();
    out[m].frames_to_backend = to_backend_[m].load();
  }
  return out;
}

QueueStats VioPipeline::BackendImuQueue() const {
  return {backend_imu_.capacity(), backend_imu_.HighWater(), backend_imu_.Dropped()};
}

QueueStats VioPipeline::BackendFrameQueue() const {
  return {backend_frames_.capacity(), backend_frames_.HighWater(), backend_frames_.Dropped()};
}

// ---- IMU-rate side -----------------------------------------------------------------------------

const ImuState* VioPipeline::PropagateImu(const ImuSample& sample) {
  if (slot_.FetchIfNewer(&seen_, &fetched_)) imu_rate_.SetEstimate(fetched_);
  const ImuState* s = imu_rate_.Add(sample);
  if (!s) return nullptr;
  if (options_.keep_rows || options_.on_imu_rate) {
    const StampedPose row{NsToSec(sample.t_ns), Pose3(s->q, s->p)};
    if (options_.keep_rows) result_.imu_rate.push_back(row);
    if (options_.on_imu_rate) options_.on_imu_rate(row);
  }
  return s;
}

RunResult VioPipeline::TakeResult() {
  if (!parallel_) estimator_.Finish();  // RunBackend finished the concurrent one
  result_.backend = estimator_.stats();
  result_.calibration.clear();
  for (std::size_t i = 0; i < rig().modules.size(); ++i) {
    result_.calibration.push_back(estimator_.Calibration(static_cast<int>(i)));
  }
  return std::move(result_);
}

}  // namespace vinsm
