#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <mutex>

#include "vinsm/core/running_stats.h"

namespace vinsm {

/// A stretch of wall time the back end spent inside the estimator for a frame.
struct BusyInterval {
  std::chrono::steady_clock::time_point begin;
  std::chrono::steady_clock::time_point end;
};

/// The real-time driver's "during solve" statistics (RealtimeStats, docs/REALTIME.md), kept
/// online in a fixed size: the back-end thread opens and closes its busy intervals (a frame in
/// the estimator), the IMU-propagation thread classifies each IMU-rate output by its sample's
/// release time as it makes it. An output is "during solve" when its release time lies in a
/// busy interval [begin, end], and "before solve end" when it was made before that end: the
/// same rule as the offline classification it replaces. Both sides take begin, end and the
/// classification under one mutex, held for a few comparisons (never for a solve), so an
/// interval the IMU thread does not see yet began after its output; an output released inside
/// the open interval waits in `pending` until the interval closes (it then is before the end)
/// or turns out not to have been a frame (dropped).
/// Limit: the last kHistory closed intervals are kept; an output made more than kHistory back
/// -end calls after its release (an IMU path late by several solves) counts as not during one.
class BackendBusyLog {
 public:
  static constexpr std::size_t kHistory = 16;

  using Clock = std::chrono::steady_clock;

  /// Back-end thread: the estimator may be about to process a frame.
  void Open();
  /// Back-end thread: the open interval ends; `frame` false if no frame was processed in it
  /// (an IMU sample that released no held-back frame): it is forgotten.
  void Close(bool frame);
  /// IMU-propagation thread: one output of the sample released at `released`, made at
  /// `output` (<= now), latency output - released.
  void Classify(Clock::time_point released, Clock::time_point output);

  /// After both threads are done.
  int calls() const { return calls_; }       ///< closed intervals with a frame
  double busy_s() const { return busy_s_; }  ///< their total wall time
  /// Latency (ms) of the outputs released during a solve.
  const RunningStats& during_solve_ms() const { return during_ms_; }
  /// Of those, the outputs made before that solve ended.
  std::uint64_t before_solve_end() const { return before_end_; }

 private:
  std::mutex mutex_;
  std::array<BusyInterval, kHistory> recent_{};  // ring of the last closed intervals
  std::size_t next_ = 0;                         // where the next closed interval goes
  bool open_ = false;
  Clock::time_point open_begin_{};
  RunningStats pending_ms_;  // released inside the open interval (made before its end)
  RunningStats during_ms_;
  std::uint64_t before_end_ = 0;
  int calls_ = 0;
  double busy_s_ = 0.0;
};

}  // namespace vinsm
