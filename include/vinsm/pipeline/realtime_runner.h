#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "vinsm/core/running_stats.h"
#include "vinsm/imu/imu_types.h"
#include "vinsm/pipeline/vio_runner.h"

namespace vinsm {

/// Real-time playback through the concurrent pipeline (`vinsm run --realtime`,
/// docs/REALTIME.md).
struct RealtimeOptions {
  double speed = 1.0;  ///< sensor seconds played per wall-clock second (> 0)
  /// Frames that may wait for a busy front end; a newer frame beyond that drops the oldest.
  std::size_t frontend_queue_capacity = 1;
  /// Forwarded frames that may wait for a busy back end (all cameras together).
  std::size_t backend_queue_capacity = 4;
  /// A frame the back end takes while others wait behind it is inserted without a solve of
  /// its own (WindowSolve::kDeferred), at most this many in a row: one solve then covers the
  /// backlog, and a back end that stays behind still solves every max + 1 frames. 0: every
  /// frame is solved, and under overload the full queue drops the oldest frames instead.
  int max_deferred_solves = 3;
  /// The back end takes a frame once IMU samples up to stamp + t_d + margin have been added
  /// (t_d: the estimator's current value), so the estimator never has to hold it back.
  double imu_margin_s = 0.005;
  /// IMU samples that may wait for the back end (samples; 8192 = 5 s at 400 Hz played 4x).
  /// Full: the oldest is dropped and counted (QueueStats::dropped, a warning); the estimator
  /// sees the hole and restarts across one longer than backend.imu_gap_restart_s.
  std::size_t backend_imu_capacity = 8192;
  /// IMU samples that may wait for the IMU-propagation thread (samples); full: the oldest is
  /// dropped and counted, and that sample gets no IMU-rate row.
  std::size_t imu_output_capacity = 8192;
  /// Measurements read (and images decoded) ahead of their release time (the reader blocks
  /// when full: nothing is dropped).
  std::size_t read_ahead = 64;
  /// SCHED_FIFO priority of the player and the IMU-propagation thread (0: normal scheduling).
  /// On a loaded machine the IMU-rate latency depends on it; without the privilege the
  /// threads keep normal scheduling (RealtimeStats::imu_thread_priority_granted).
  int imu_thread_priority = 10;
  /// Called on the IMU-propagation thread with every IMU-rate state (time on the IMU clock);
  /// it runs inside the measured latency, so it must be quick.
  std::function<void(std::int64_t t_ns, const ImuState&)> imu_output;
  /// Test / benchmark option, 0 in production: wall time (s) the back end sleeps after each
  /// frame, inside its busy interval, to play a computer slower than the sensors
  /// (docs/REALTIME.md, "Overload").
  double test_backend_delay_s = 0.0;
};

/// One bounded queue between two stages: its bound, the most items it held and what it
/// dropped (its policy is documented where it is declared).
struct QueueStats {
  std::size_t capacity = 0;
  std::size_t high_water = 0;
  std::size_t dropped = 0;
};

/// What the IMU-rate output did with the estimates it was given (docs/REALTIME.md, "What is
/// dropped, and counted").
struct ImuRateCounts {
  std::size_t rebased = 0;  ///< estimates the output moved to
  /// Estimates older than the oldest kept sample: they cannot be re-based (the samples after
  /// them are gone), so they are skipped and the output goes on from the previous estimate.
  std::size_t stale_estimates = 0;
  /// Largest age of a re-based estimate: newest sample time - estimate time (s, IMU clock).
  double max_estimate_lag_s = 0.0;
};

/// Nearest-rank percentiles of a latency sample, milliseconds (from a RunningStats: p50 and
/// p99 within RunningStats::RelativeError(), max exact).
struct LatencyStats {
  std::size_t count = 0;
  double p50_ms = 0.0;
  double p99_ms = 0.0;
  double max_ms = 0.0;
};

/// Where each camera's frames went in a real-time run. With ModuleRunStats:
/// frames_released = frames_received + dropped_overload_frontend and
/// frames_forwarded = frames_to_backend + dropped_overload_backend.
struct ModuleRealtimeStats {
  int frames_released = 0;            ///< handed to its front end by the player
  int dropped_overload_frontend = 0;  ///< replaced by a newer frame while its front end was busy
  int dropped_overload_backend = 0;   ///< forwarded, replaced while the back end was busy
  int frames_to_backend = 0;          ///< forwarded frames the back end took
};

struct RealtimeStats {
  double speed = 1.0;
  std::vector<ModuleRealtimeStats> modules;
  std::size_t imu_samples = 0;  ///< released by the player
  /// Samples the propagation thread took before it had an estimate to start from (no output).
  std::size_t imu_without_estimate = 0;
  /// Release (player) to IMU-rate output (propagation thread), every output.
  LatencyStats imu_latency;
  /// The same for the samples released while the back end was processing a frame (solve).
  LatencyStats imu_latency_during_solve;
  /// Of those, the samples output before that solve ended: the path did not wait for it.
  std::size_t imu_output_before_solve_end = 0;
  int backend_calls = 0;        ///< frames the back end processed (intervals of "during solve")
  double backend_busy_s = 0.0;  ///< wall time spent in them
  double max_release_late_ms = 0.0;  ///< worst delay of the player behind the sensor schedule
  bool imu_thread_priority_granted = false;  ///< both threads ran with imu_thread_priority
  QueueStats read_ahead;                     ///< reader -> player (blocking: never drops)
  QueueStats imu_output;                     ///< player -> IMU propagation (drop oldest)
  QueueStats backend_imu;                    ///< player -> back end, IMU (drop oldest)
  QueueStats backend_frames;  ///< front ends -> back end (drop oldest: dropped_overload_backend)
  ImuRateCounts imu_rate;
  /// Heap bytes these statistics own: `modules` only, constant over a run (issue 23).
  std::size_t HeapBytes() const { return modules.capacity() * sizeof(ModuleRealtimeStats); }
};

struct RealtimeRunResult {
  RunResult run;  ///< as RunVio; imu_rate holds one row per output of the propagation thread
  RealtimeStats realtime;
};

/// Plays `source` at sensor rate (times `realtime.speed`) through the concurrent VioPipeline
/// (FrontendKind::kParallelImages; vinsm_node feeds the same): a reader thread decodes ahead;
/// the player (calling thread) releases every measurement at its stamp on steady_clock; IMU
/// samples go to the IMU-propagation thread (VioPipeline::PropagateImu) and to the back end;
/// frames go to the pipeline's front-end threads, whose forwarded frames reach the back-end
/// thread (VioPipeline::RunBackend) through a bounded queue. The back end publishes each
/// estimate into a slot that the propagation thread reads without ever waiting on a solve.
/// `config.sequential` is forced false (wall-clock solver budget). Every RunOptions field
/// works (threads: see RunOptions). Not deterministic. Rethrows the first exception of any
/// stage after stopping all threads.
RealtimeRunResult RunVioRealtime(MeasurementSource* source, const RigConfig& rig,
                                 const EstimatorConfig& config, const RunOptions& options = {},
                                 const RealtimeOptions& realtime = {});

/// Nearest-rank p50 / p99 (RunningStats::Percentile, within its 1 % bound) and exact max of `ms`.
LatencyStats SummarizeLatency(const RunningStats& ms);

}  // namespace vinsm
