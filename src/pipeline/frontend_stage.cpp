#include "vinsm/pipeline/frontend_stage.h"

#include <cassert>
#include <chrono>

namespace vinsm {
namespace {

std::vector<std::unique_ptr<FeatureTracker>> MakeTrackers(const RigConfig& rig,
                                                          const EstimatorConfig& config) {
  std::vector<std::unique_ptr<FeatureTracker>> trackers;
  for (std::size_t i = 0; i < rig.modules.size(); ++i) {
    trackers.push_back(
        std::make_unique<FeatureTracker>(static_cast<int>(i), rig.modules[i], config.frontend));
  }
  return trackers;
}

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

std::vector<double> TimeOffsets(const RigConfig& rig) {
  std::vector<double> t_d;
  for (const ModuleCalib& m : rig.modules) t_d.push_back(m.t_d);
  return t_d;
}

}  // namespace

SequentialFrontend::SequentialFrontend(const RigConfig& rig, const EstimatorConfig& config)
    : trackers_(MakeTrackers(rig, config)), coordinator_(config.coordinator, TimeOffsets(rig)) {}

TrackedFrame SequentialFrontend::Process(const CameraFrame& frame) {
  assert(frame.module >= 0 && frame.module < static_cast<int>(trackers_.size()));
  TrackedFrame out;
  const auto start = std::chrono::steady_clock::now();
  out.measurement = trackers_[frame.module]->Process(frame, coordinator_.Budget(frame.module),
                                                     coordinator_.ProbeCount());
  out.track_ms = MsSince(start);
  out.image = frame.image;
  const auto decide = std::chrono::steady_clock::now();
  out.decision = coordinator_.OnFrame(out.measurement);
  out.budgets = coordinator_.Budgets();
  out.coordinator_ms = MsSince(decide);
  return out;
}

ParallelFrontend::ParallelFrontend(const RigConfig& rig, const EstimatorConfig& config, Sink sink,
                                   std::size_t queue_capacity)
    : trackers_(MakeTrackers(rig, config)),
      coordinator_(config.coordinator, TimeOffsets(rig)),
      sink_(std::move(sink)) {
  for (std::size_t i = 0; i < trackers_.size(); ++i) {
    queues_.push_back(std::make_unique<BoundedQueue<CameraFrame>>(queue_capacity));
  }
  for (std::size_t i = 0; i < trackers_.size(); ++i) {
    threads_.emplace_back(&ParallelFrontend::Worker, this, static_cast<int>(i));
  }
}

ParallelFrontend::~ParallelFrontend() { Finish(); }

void ParallelFrontend::Submit(CameraFrame frame) {
  assert(frame.module >= 0 && frame.module < static_cast<int>(queues_.size()));
  queues_[frame.module]->PushOrDropOldest(std::move(frame));
}

void ParallelFrontend::Finish() {
  for (auto& q : queues_) q->Shutdown();
  for (auto& t : threads_) {
    if (t.joinable()) t.join();
  }
}

std::vector<std::size_t> ParallelFrontend::DroppedForOverload() const {
  std::vector<std::size_t> dropped;
  for (const auto& q : queues_) dropped.push_back(q->Dropped());
  return dropped;
}

void ParallelFrontend::SetFeedback(double t_oldest, double t_newest,
                                   const std::vector<double>& t_d) {
  std::lock_guard<std::mutex> lock(coordinator_mutex_);
  coordinator_.SetWindowSpan(t_oldest, t_newest);
  for (std::size_t i = 0; i < t_d.size(); ++i)
    coordinator_.SetTimeOffset(static_cast<int>(i), t_d[i]);
}

std::exception_ptr ParallelFrontend::error() const {
  std::lock_guard<std::mutex> lock(coordinator_mutex_);
  return error_;
}

void ParallelFrontend::Worker(int module) {
  // An exception must not leave the thread (std::terminate): it is kept for the caller.
  try {
    while (std::optional<CameraFrame> frame = queues_[module]->Pop()) {
      int budget;
      int probe;
      {
        std::lock_guard<std::mutex> lock(coordinator_mutex_);
        budget = coordinator_.Budget(module);
        probe = coordinator_.ProbeCount();
      }
      TrackedFrame out;
      const auto start = std::chrono::steady_clock::now();
      out.measurement = trackers_[module]->Process(*frame, budget, probe);
      out.track_ms = MsSince(start);
      out.image = frame->image;
      std::lock_guard<std::mutex> lock(coordinator_mutex_);
      const auto decide = std::chrono::steady_clock::now();  // after waiting for the mutex
      out.decision = coordinator_.OnFrame(out.measurement);
      out.budgets = coordinator_.Budgets();
      out.coordinator_ms = MsSince(decide);
      sink_(std::move(out));
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(coordinator_mutex_);
    if (!error_) error_ = std::current_exception();
  }
}

}  // namespace vinsm
