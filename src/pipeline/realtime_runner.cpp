#include "vinsm/pipeline/realtime_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <variant>

#include <pthread.h>
#include <sched.h>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_propagator.h"
#include "vinsm/pipeline/bounded_queue.h"
#include "vinsm/pipeline/frontend_stage.h"
#include "vinsm/pipeline/input_guard.h"

namespace vinsm {
namespace {

using Clock = std::chrono::steady_clock;

// IMU samples the propagation thread keeps for re-basing on a new estimate: an estimate lags
// the newest sample by the front-end and back-end latency, far less than this at any IMU rate.
constexpr std::size_t kRecentImuSamples = 2000;
// IMU queues never drop: the back end needs every sample, and the propagation thread keeps up.
constexpr std::size_t kUnbounded = std::numeric_limits<std::size_t>::max();

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

struct ReleasedImu {
  ImuSample sample;
  Clock::time_point released;
};

struct ImuRateOutput {
  StampedPose pose;
  Clock::time_point released;
  Clock::time_point output;
};

// A stretch of wall time the back-end thread spent inside the estimator for a frame.
struct BusyInterval {
  Clock::time_point begin;
  Clock::time_point end;
};

// The latest estimate: written by the back end, read by the propagation thread. The mutex is
// held only to copy one FrameEstimate, never during a solve; the sequence number lets the
// reader skip the lock when nothing is new.
class EstimateSlot {
 public:
  void Publish(const backend::FrameEstimate& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    estimate_ = e;
    sequence_.store(sequence_.load(std::memory_order_relaxed) + 1, std::memory_order_release);
  }

  // Copies the estimate when it is newer than *seen (and updates *seen).
  bool FetchIfNewer(std::uint64_t* seen, backend::FrameEstimate* out) const {
    if (sequence_.load(std::memory_order_acquire) == *seen) return false;
    std::lock_guard<std::mutex> lock(mutex_);
    *out = estimate_;
    *seen = sequence_.load(std::memory_order_relaxed);
    return true;
  }

 private:
  mutable std::mutex mutex_;
  backend::FrameEstimate estimate_;
  std::atomic<std::uint64_t> sequence_{0};
};

// The first exception of any thread; the player stops early once one is recorded.
class FirstError {
 public:
  void Record(std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = std::move(e);
    failed_.store(true, std::memory_order_release);
  }
  bool failed() const { return failed_.load(std::memory_order_acquire); }
  void RethrowIfAny() const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (error_) std::rethrow_exception(error_);
  }

 private:
  mutable std::mutex mutex_;
  std::exception_ptr error_;
  std::atomic<bool> failed_{false};
};

// SCHED_FIFO for the calling thread while in scope (the player and the IMU-rate path: they
// sleep or block almost always and work for microseconds, so they cannot starve the others).
// Without the privilege (CAP_SYS_NICE) the thread keeps its normal scheduling.
class RealtimePriority {
 public:
  explicit RealtimePriority(int priority) {
    if (priority <= 0) return;
    if (pthread_getschedparam(pthread_self(), &old_policy_, &old_param_) != 0) return;
    sched_param param{};
    param.sched_priority = priority;
    granted_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
  }
  ~RealtimePriority() {
    if (granted_) pthread_setschedparam(pthread_self(), old_policy_, &old_param_);
  }
  RealtimePriority(const RealtimePriority&) = delete;
  RealtimePriority& operator=(const RealtimePriority&) = delete;
  bool granted() const { return granted_; }

 private:
  int old_policy_ = SCHED_OTHER;
  sched_param old_param_{};
  bool granted_ = false;
};

int ProcessedFrames(const backend::EstimatorStats& s) {
  int n = 0;
  for (const backend::ModuleBackendStats& m : s.modules) n += m.frames_inserted + m.frames_attached;
  return n;
}

// The IMU-rate path: integrates every released sample from the latest estimate, re-basing
// through its own buffer of recent samples when the back end has published a new one (the
// estimate is older than the newest sample: the frame behind it waited for the front end and
// the solve). It never waits for the back end.
void PropagationLoop(BoundedQueue<ReleasedImu>* in, const EstimateSlot& slot,
                     const Eigen::Vector3d& gravity_w, const RealtimeOptions& realtime,
                     std::deque<ImuRateOutput>* outputs, std::size_t* without_estimate) {
  std::deque<ImuSample> recent;
  ImuPropagator propagator(gravity_w);
  bool propagating = false;
  std::uint64_t seen = 0;
  backend::FrameEstimate fetched;
  std::optional<backend::FrameEstimate> next;  // published, not yet reached by the samples
  while (std::optional<ReleasedImu> r = in->Pop()) {
    const ImuSample& sample = r->sample;
    recent.push_back(sample);
    if (recent.size() > kRecentImuSamples) recent.pop_front();
    if (slot.FetchIfNewer(&seen, &fetched)) next = fetched;
    if (next && next->t_ns <= sample.t_ns) {
      propagator.Rebase(next->state, next->t_ns, recent);
      propagating = true;
      next.reset();
    }
    if (!propagating) {
      ++*without_estimate;
      continue;
    }
    const ImuState& s = propagator.Propagate(sample);
    if (realtime.imu_output) realtime.imu_output(sample.t_ns, s);
    outputs->push_back({{NsToSec(sample.t_ns), Pose3(s.q, s.p)}, r->released, {}});
    outputs->back().output = Clock::now();
  }
}

// The back end (its own thread, owner of the Estimator). A frame is handed to the estimator
// only once IMU samples up to its state time stamp + t_d (+ margin) have been added: frames
// reach this thread after their front end, in completion order, while IMU samples come straight
// from the player, so neither order is implied as in the sequential driver.
struct BackendLoopArgs {
  backend::Estimator* estimator;
  BoundedQueue<TrackedFrame>* frames;
  BoundedQueue<ImuSample>* imu;
  ParallelFrontend* frontend;
  std::vector<std::int64_t> t_d_ns;  // per selected module
  std::int64_t margin_ns;
  int max_deferred;
  const RunOptions* options;
  std::vector<ModuleRealtimeStats>* stats;
  std::vector<BusyInterval>* busy;
};

void BackendLoop(const BackendLoopArgs& a) {
  std::int64_t latest_imu = std::numeric_limits<std::int64_t>::min();
  int deferred_in_a_row = 0;
  auto add_imu = [&](const ImuSample& s) {
    // A frame the estimator still held back (online t_d beyond the margin) is solved here.
    const int processed = ProcessedFrames(a.estimator->stats());
    const Clock::time_point begin = Clock::now();
    a.estimator->AddImu(s);
    latest_imu = std::max(latest_imu, s.t_ns);
    if (ProcessedFrames(a.estimator->stats()) != processed)
      a.busy->push_back({begin, Clock::now()});
  };
  while (std::optional<TrackedFrame> tf = a.frames->Pop()) {
    const int module = tf->measurement.module;
    const std::int64_t needed = tf->measurement.t_ns + a.t_d_ns[module] + a.margin_ns;
    while (std::optional<ImuSample> s = a.imu->TryPop()) add_imu(*s);
    while (latest_imu < needed) {
      std::optional<ImuSample> s = a.imu->Pop();
      if (!s) break;  // end of stream: the estimator holds the frame back, Finish discards it
      add_imu(*s);
    }
    // Behind its input, the back end solves once for the frames waiting (the next solve
    // covers this one) rather than letting the bounded queue drop them; but it never defers
    // more than max_deferred in a row, so a back end that stays behind still solves.
    const bool defer = a.frames->Size() > 0 && deferred_in_a_row < a.max_deferred;
    deferred_in_a_row = defer ? deferred_in_a_row + 1 : 0;
    const backend::WindowSolve solve =
        defer ? backend::WindowSolve::kDeferred : backend::WindowSolve::kNow;
    const Clock::time_point begin = Clock::now();
    a.estimator->AddFrame(tf->measurement, tf->decision, solve);
    a.busy->push_back({begin, Clock::now()});
    ++(*a.stats)[module].frames_to_backend;
    const auto [oldest, newest] = a.estimator->WindowSpan();
    a.frontend->SetWindowSpan(oldest, newest);
    if (a.options->after_frame) a.options->after_frame(*a.estimator);
  }
  while (std::optional<ImuSample> s = a.imu->Pop()) add_imu(*s);
  a.estimator->Finish();
}

}  // namespace

LatencyStats SummarizeLatency(std::vector<double> ms) {
  LatencyStats out;
  out.count = ms.size();
  if (ms.empty()) return out;
  std::sort(ms.begin(), ms.end());
  const auto rank = [&](double p) {
    const auto k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(ms.size())));
    return ms[std::clamp<std::size_t>(k, 1, ms.size()) - 1];
  };
  out.p50_ms = rank(0.50);
  out.p99_ms = rank(0.99);
  out.max_ms = ms.back();
  return out;
}

RealtimeRunResult RunVioRealtime(MeasurementSource* source, const RigConfig& rig,
                                 const EstimatorConfig& sequential_config,
                                 const RunOptions& options, const RealtimeOptions& realtime) {
  if (!(realtime.speed > 0.0) || !std::isfinite(realtime.speed)) {
    throw Error("real-time playback: speed must be a positive number, got " +
                std::to_string(realtime.speed));
  }
  if (realtime.max_deferred_solves < 0) {
    throw Error("real-time playback: max_deferred_solves must be >= 0, got " +
                std::to_string(realtime.max_deferred_solves));
  }
  const Clock::time_point start = Clock::now();
  EstimatorConfig config = sequential_config;
  config.sequential = false;
  std::vector<int> cameras = options.cameras;
  if (cameras.empty()) {
    for (std::size_t i = 0; i < rig.modules.size(); ++i) cameras.push_back(static_cast<int>(i));
  }
  RealtimeRunResult out;
  RunResult& result = out.run;
  RealtimeStats& rt = out.realtime;
  result.rig = SelectModules(rig, cameras);
  const int num_modules = static_cast<int>(result.rig.modules.size());
  ValidateAgainstRig(config, num_modules);
  std::vector<int> to_selected(rig.modules.size(), -1);
  for (std::size_t i = 0; i < cameras.size(); ++i) to_selected[cameras[i]] = static_cast<int>(i);
  rt.speed = realtime.speed;
  rt.modules.resize(num_modules);
  std::vector<std::int64_t> t_d_ns;
  for (const ModuleCalib& m : result.rig.modules) {
    result.modules.push_back({m.id});
    t_d_ns.push_back(SecToNs(m.t_d));
  }

  backend::Estimator estimator(result.rig, config);
  EstimateSlot slot;
  estimator.SetOutputCallback([&](const backend::FrameEstimate& e) {
    result.trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
    result.states.push_back(e);
    slot.Publish(e);
  });

  BoundedQueue<Measurement> read_ahead(realtime.read_ahead);
  BoundedQueue<ReleasedImu> propagation_in(kUnbounded);
  BoundedQueue<ImuSample> backend_imu(kUnbounded);
  BoundedQueue<TrackedFrame> backend_frames(realtime.backend_queue_capacity);
  FirstError error;
  std::deque<ImuRateOutput> outputs;
  std::vector<BusyInterval> busy;

  // Runs on the front-end workers, serialised by the coordinator mutex.
  ParallelFrontend frontend(
      result.rig, config,
      [&](TrackedFrame&& tf) {
        const FrameMeasurement& m = tf.measurement;
        if (options.on_frame) options.on_frame(FrameRecord::Of(m, tf.decision.action));
        ModuleRunStats& s = result.modules[m.module];
        s.Count(m, tf.decision.action);
        s.frontend_ms.push_back(tf.track_ms);
        s.coordinator_ms.push_back(tf.coordinator_ms);
        // A dropped frame is counted but the estimator ignores it, as in the sequential driver.
        if (tf.decision.action == FrameAction::kDrop) return;
        std::optional<TrackedFrame> evicted;
        backend_frames.PushOrDropOldest(std::move(tf), &evicted);
        if (evicted) ++rt.modules[evicted->measurement.module].dropped_overload_backend;
      },
      realtime.frontend_queue_capacity);

  InputGuard guard(source, rig);
  std::thread reader([&] {
    try {
      while (!error.failed()) {
        std::optional<Measurement> m = guard.Next();
        if (!m || !read_ahead.Push(std::move(*m))) break;
      }
    } catch (...) {
      error.Record(std::current_exception());
    }
    read_ahead.Shutdown();
  });
  std::atomic<bool> propagation_priority{false};
  std::thread propagation([&] {
    const RealtimePriority priority(realtime.imu_thread_priority);
    propagation_priority.store(priority.granted());
    try {
      PropagationLoop(&propagation_in, slot, GravityW(rig.imu.gravity_magnitude), realtime,
                      &outputs, &rt.imu_without_estimate);
    } catch (...) {
      error.Record(std::current_exception());
    }
  });
  const BackendLoopArgs backend_args{&estimator,
                                     &backend_frames,
                                     &backend_imu,
                                     &frontend,
                                     t_d_ns,
                                     SecToNs(realtime.imu_margin_s),
                                     realtime.max_deferred_solves,
                                     &options,
                                     &rt.modules,
                                     &busy};
  std::thread backend_thread([&] {
    try {
      BackendLoop(backend_args);
    } catch (...) {
      error.Record(std::current_exception());
    }
  });

  // The player: releases each measurement at its stamp on the wall clock.
  std::optional<RealtimePriority> player_priority(std::in_place, realtime.imu_thread_priority);
  try {
    bool started = false;
    Clock::time_point wall0;
    std::int64_t sensor0 = 0;
    while (!error.failed()) {
      std::optional<Measurement> m = read_ahead.Pop();
      if (!m) break;
      const std::int64_t t_ns = MeasurementTime(*m);
      if (!started) {
        started = true;
        wall0 = Clock::now();
        sensor0 = t_ns;
      }
      const Clock::time_point due =
          wall0 + std::chrono::duration_cast<Clock::duration>(
                      std::chrono::duration<double>(NsToSec(t_ns - sensor0) / realtime.speed));
      std::this_thread::sleep_until(due);
      const Clock::time_point released = Clock::now();
      rt.max_release_late_ms = std::max(rt.max_release_late_ms, Ms(released - due));
      if (const auto* imu = std::get_if<ImuSample>(&*m)) {
        propagation_in.PushOrDropOldest({*imu, released});
        backend_imu.PushOrDropOldest(*imu);
        ++rt.imu_samples;
        continue;
      }
      auto& frame = std::get<CameraFrame>(*m);
      if (frame.module < 0 || frame.module >= static_cast<int>(to_selected.size()) ||
          to_selected[frame.module] < 0) {
        continue;
      }
      frame.module = to_selected[frame.module];
      ++rt.modules[frame.module].frames_released;
      frontend.Submit(std::move(frame));
    }
  } catch (...) {
    error.Record(std::current_exception());
  }
  rt.imu_thread_priority_granted = player_priority->granted();
  player_priority.reset();
  // Shutdown in pipeline order, each stage draining what it was given.
  read_ahead.Shutdown();
  reader.join();
  frontend.Finish();
  backend_frames.Shutdown();
  backend_imu.Shutdown();
  backend_thread.join();
  propagation_in.Shutdown();
  propagation.join();
  rt.imu_thread_priority_granted = rt.imu_thread_priority_granted && propagation_priority.load();
  if (std::exception_ptr e = frontend.error()) error.Record(e);
  error.RethrowIfAny();

  const std::vector<std::size_t> dropped = frontend.DroppedForOverload();
  for (int m = 0; m < num_modules; ++m) {
    rt.modules[m].dropped_overload_frontend = static_cast<int>(dropped[m]);
  }
  // Busy intervals (one thread, chronological) against release times (chronological).
  std::vector<double> all_ms;
  std::vector<double> during_ms;
  all_ms.reserve(outputs.size());
  std::size_t j = 0;
  for (const ImuRateOutput& o : outputs) {
    result.imu_rate.push_back(o.pose);
    const double ms = Ms(o.output - o.released);
    all_ms.push_back(ms);
    while (j < busy.size() && busy[j].end < o.released) ++j;
    if (j < busy.size() && busy[j].begin <= o.released) {
      during_ms.push_back(ms);
      rt.imu_output_before_solve_end += o.output < busy[j].end;
    }
  }
  rt.imu_latency = SummarizeLatency(std::move(all_ms));
  rt.imu_latency_during_solve = SummarizeLatency(std::move(during_ms));
  rt.backend_calls = static_cast<int>(busy.size());
  for (const BusyInterval& b : busy) rt.backend_busy_s += Ms(b.end - b.begin) * 1e-3;
  result.backend = estimator.stats();
  result.input = guard.diagnostics();
  for (int m = 0; m < num_modules; ++m) result.calibration.push_back(estimator.Calibration(m));
  result.wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  return out;
}

}  // namespace vinsm
