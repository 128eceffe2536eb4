#pragma once

#include <memory>

#include "estimator_state.h"
#include "sliding_window.h"

namespace vinsm::backend {

/// Slides the full window (Basalt's marginalization helper): the oldest frame is Schur-
/// complemented into the prior, or a non-keyframe is dropped (taken out of the prior if it is
/// in it). docs/BACKEND.md, "Marginalization".
class Marginalizer {
 public:
  Marginalizer(EstimatorState* state, SlidingWindow* window) : s_(*state), sliding_(*window) {}

  /// With the window over window_size after `newest` of `module` arrived: marginalizes the
  /// oldest frame if the module's last frame is a keyframe, else drops that frame.
  void SlideWindow(int module, Frame* newest);

  /// The prior that marginalizing the oldest frame gives now: the Schur complement of its
  /// pose, speed-bias and the landmarks anchored in it out of the prior, its IMU factor and
  /// those landmarks' factors. The window is left unchanged. Null (with a warning) when the
  /// Schur complement fails. Needs at least two window frames.
  std::shared_ptr<const MarginalizationPrior> OldestFramePrior() const;

 private:
  void MarginalizeOldest();
  void DropFrame(Frame* frame);

  EstimatorState& s_;
  SlidingWindow& sliding_;
};

}  // namespace vinsm::backend
