#pragma once

#include <algorithm>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <optional>

namespace vinsm {

/// A bounded multi-producer multi-consumer queue joining two pipeline stages. It can be shut
/// down (waking all waiters), counts what it dropped and keeps its high-water mark (the most
/// items it held: how close overload came to the bound).
///
/// `Push` blocks while full (back-pressure, used in sequential-equivalent offline runs);
/// `PushOrDropOldest` never blocks (real-time paths: the stale item is discarded and counted).
/// Waiters are notified after the lock is released, so a woken consumer does not block again
/// on the producer's mutex (it matters for the IMU-rate latency, docs/REALTIME.md).
template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity == 0 ? 1 : capacity) {}

  /// Blocks while full. Returns false (and discards `item`) after Shutdown().
  bool Push(T item) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      not_full_.wait(lock, [&] { return shutdown_ || items_.size() < capacity_; });
      if (shutdown_) return false;
      items_.push_back(std::move(item));
      high_water_ = std::max(high_water_, items_.size());
    }
    not_empty_.notify_one();
    return true;
  }

  /// Never blocks: when full, the oldest item is dropped (and counted); if `evicted` is given it
  /// receives that item (or nullopt), so callers can account for it. False after Shutdown().
  bool PushOrDropOldest(T item, std::optional<T>* evicted = nullptr) {
    if (evicted) evicted->reset();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (shutdown_) return false;
      if (items_.size() >= capacity_) {
        if (evicted) *evicted = std::move(items_.front());
        items_.pop_front();
        ++dropped_;
      }
      items_.push_back(std::move(item));
      high_water_ = std::max(high_water_, items_.size());
    }
    not_empty_.notify_one();
    return true;
  }

  /// Blocks until an item is available; nullopt once shut down and drained.
  std::optional<T> Pop() {
    std::optional<T> item;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      not_empty_.wait(lock, [&] { return shutdown_ || !items_.empty(); });
      if (items_.empty()) return std::nullopt;
      item.emplace(std::move(items_.front()));
      items_.pop_front();
    }
    not_full_.notify_one();
    return item;
  }

  /// Non-blocking pop.
  std::optional<T> TryPop() {
    std::optional<T> item;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (items_.empty()) return std::nullopt;
      item.emplace(std::move(items_.front()));
      items_.pop_front();
    }
    not_full_.notify_one();
    return item;
  }

  /// Refuses further pushes; consumers drain what is left, then Pop returns nullopt.
  void Shutdown() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      shutdown_ = true;
    }
    not_empty_.notify_all();
    not_full_.notify_all();
  }

  std::size_t Size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return items_.size();
  }
  std::size_t Dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }
  std::size_t HighWater() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return high_water_;
  }
  std::size_t capacity() const { return capacity_; }

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable not_empty_;
  std::condition_variable not_full_;
  std::deque<T> items_;
  std::size_t dropped_ = 0;
  std::size_t high_water_ = 0;
  bool shutdown_ = false;
};

}  // namespace vinsm
