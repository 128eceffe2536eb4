#pragma once

#include <cstdint>
#include <vector>

#include "estimator_state.h"

namespace vinsm::backend {

/// Outliers, failure and recovery (VINS-Mono's outlierRejection / failureDetection; docs/
/// BACKEND.md, "Failure detection and recovery"): after a solve it removes features that do
/// not reproject and decides whether the window failed; on a reset it keeps the last output
/// as the anchor that places the re-initialized window in the old world frame.
class HealthMonitor {
 public:
  explicit HealthMonitor(EstimatorState* state) : s_(*state) {}

  /// Forgets the depth of features that reproject badly in some frames, removes those that
  /// fail in at least half of them; drops depths outside [kMinDepth, kMaxDepth].
  void RejectOutliers();
  /// A failed solve, an implausible state, a pose jump or a starved window.
  bool DetectFailure();
  /// Called on a reset: the last output becomes the dead-reckoning anchor; the starvation
  /// timer restarts.
  void OnReset();
  /// After a re-initialization: moves the new window into the old world frame when the IMU
  /// bridges the gap from the anchor to frames.back() (at most kMaxDeadReckoningS).
  void ContinueWorldFrame(const std::vector<Frame*>& frames);

 private:
  void StartDeadReckoningAnchor();

  EstimatorState& s_;
  std::int64_t few_features_since_ns_ = -1;  ///< first solve of a run of starved solves
};

}  // namespace vinsm::backend
