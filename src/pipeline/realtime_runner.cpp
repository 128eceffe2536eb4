#include "vinsm/pipeline/realtime_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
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
#include "vinsm/pipeline/bounded_queue.h"
#include "vinsm/pipeline/input_guard.h"
#include "vinsm/pipeline/vio_pipeline.h"

namespace vinsm {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

struct ReleasedImu {
  ImuSample sample;
  Clock::time_point released;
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

}  // namespace

LatencyStats SummarizeLatency(const RunningStats& ms) {
  LatencyStats out;
  out.count = static_cast<std::size_t>(ms.count());
  out.p50_ms = ms.Percentile(0.50);
  out.p99_ms = ms.Percentile(0.99);
  out.max_ms = ms.max();
  return out;
}

RealtimeRunResult RunVioRealtime(MeasurementSource* source, const RigConfig& rig,
                                 const EstimatorConfig& config, const RunOptions& options,
                                 const RealtimeOptions& realtime) {
  if (!(realtime.speed > 0.0) || !std::isfinite(realtime.speed)) {
    throw Error("real-time playback: speed must be a positive number, got " +
                std::to_string(realtime.speed));
  }
  if (realtime.max_deferred_solves < 0) {
    throw Error("real-time playback: max_deferred_solves must be >= 0, got " +
                std::to_string(realtime.max_deferred_solves));
  }
  const Clock::time_point start = Clock::now();
  VioPipeline pipeline(rig, config, options, FrontendKind::kParallelImages, realtime);
  RealtimeRunResult out;
  RealtimeStats& rt = out.realtime;
  const int num_modules = static_cast<int>(pipeline.rig().modules.size());
  rt.speed = realtime.speed;
  std::vector<int> frames_released(num_modules, 0);

  BoundedQueue<Measurement> read_ahead(realtime.read_ahead);
  // Drop oldest when full (imu_output_capacity): the propagation thread takes microseconds per
  // sample at SCHED_FIFO, so only a stalled thread fills it; each drop is a missing row, counted.
  BoundedQueue<ReleasedImu> propagation_in(realtime.imu_output_capacity);
  FirstError error;
  RunningStats latency_ms;  // the propagation thread's, every output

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
  // The IMU-rate path: one output per released sample, never waiting for the back end.
  std::atomic<bool> propagation_priority{false};
  std::thread propagation([&] {
    const RealtimePriority priority(realtime.imu_thread_priority);
    propagation_priority.store(priority.granted());
    try {
      while (std::optional<ReleasedImu> r = propagation_in.Pop()) {
        const ImuState* s = pipeline.PropagateImu(r->sample);
        if (!s) {
          ++rt.imu_without_estimate;
          continue;
        }
        if (realtime.imu_output) realtime.imu_output(r->sample.t_ns, *s);
        const Clock::time_point output = Clock::now();
        latency_ms.Add(Ms(output - r->released));
        pipeline.busy().Classify(r->released, output);
      }
    } catch (...) {
      error.Record(std::current_exception());
    }
  });
  std::thread backend_thread([&] {
    try {
      pipeline.RunBackend();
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
        pipeline.SubmitImu(*imu);
        ++rt.imu_samples;
        continue;
      }
      auto& frame = std::get<CameraFrame>(*m);
      if (!pipeline.Select(&frame.module)) continue;
      ++frames_released[frame.module];
      pipeline.SubmitImage(std::move(frame));
    }
  } catch (...) {
    error.Record(std::current_exception());
  }
  rt.imu_thread_priority_granted = player_priority->granted();
  player_priority.reset();
  // Shutdown in pipeline order, each stage draining what it was given.
  read_ahead.Shutdown();
  reader.join();
  pipeline.CloseInput();
  backend_thread.join();
  propagation_in.Shutdown();
  propagation.join();
  rt.imu_thread_priority_granted = rt.imu_thread_priority_granted && propagation_priority.load();
  if (std::exception_ptr e = pipeline.FrontendError()) error.Record(e);
  error.RethrowIfAny();

  rt.modules = pipeline.RealtimeCounts();
  rt.read_ahead = {read_ahead.capacity(), read_ahead.HighWater(), read_ahead.Dropped()};
  rt.imu_output = {propagation_in.capacity(), propagation_in.HighWater(), propagation_in.Dropped()};
  rt.backend_imu = pipeline.BackendImuQueue();
  rt.backend_frames = pipeline.BackendFrameQueue();
  rt.imu_rate = pipeline.imu_rate_counts();
  for (int m = 0; m < num_modules; ++m) rt.modules[m].frames_released = frames_released[m];
  out.run = pipeline.TakeResult();
  const BackendBusyLog& busy = pipeline.busy();
  rt.imu_latency = SummarizeLatency(latency_ms);
  rt.imu_latency_during_solve = SummarizeLatency(busy.during_solve_ms());
  rt.imu_output_before_solve_end = static_cast<std::size_t>(busy.before_solve_end());
  rt.backend_calls = busy.calls();
  rt.backend_busy_s = busy.busy_s();
  out.run.input = guard.diagnostics();
  out.run.wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  return out;
}

}  // namespace vinsm
