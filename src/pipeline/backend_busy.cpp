#include "vinsm/pipeline/backend_busy.h"

#include <algorithm>

namespace vinsm {
namespace {

double Ms(BackendBusyLog::Clock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

}  // namespace

void BackendBusyLog::Open() {
  std::lock_guard<std::mutex> lock(mutex_);
  // Taken under the lock: an output classified before this cannot have been released after it.
  open_begin_ = Clock::now();
  open_ = true;
}

void BackendBusyLog::Close(bool frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  // Taken under the lock: every pending output was made before it.
  const Clock::time_point end = Clock::now();
  open_ = false;
  if (frame) {
    recent_[next_] = {open_begin_, end};
    next_ = (next_ + 1) % kHistory;
    ++calls_;
    busy_s_ += Ms(end - open_begin_) * 1e-3;
    during_ms_.Merge(pending_ms_);
    before_end_ += pending_ms_.count();
  }
  if (!pending_ms_.empty()) pending_ms_ = RunningStats{};
}

void BackendBusyLog::Classify(Clock::time_point released, Clock::time_point output) {
  const double ms = Ms(output - released);
  std::lock_guard<std::mutex> lock(mutex_);
  const std::size_t known = std::min<std::size_t>(static_cast<std::size_t>(calls_), kHistory);
  for (std::size_t i = 0; i < known; ++i) {
    const BusyInterval& b = recent_[i];
    if (b.begin <= released && released <= b.end) {
      during_ms_.Add(ms);
      before_end_ += output < b.end;
      return;
    }
  }
  if (open_ && open_begin_ <= released) pending_ms_.Add(ms);
}

}  // namespace vinsm
