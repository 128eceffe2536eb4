#pragma once

#include <vector>

#include "estimator_state.h"

namespace vinsm::backend {

/// The window and its landmark database (Basalt's landmark database; OpenVINS' state):
/// inserting frames and observations, the IMU intervals between states, keyframe decisions,
/// removing a frame's observations (moving anchored depths), triangulation, re-timing states
/// to the t_d estimate, and the raw IMU buffer (docs/BACKEND.md, "Structure").
class SlidingWindow {
 public:
  explicit SlidingWindow(EstimatorState* state) : s_(*state) {}

  /// A new state for frame `m` at stamp + t_d, inserted in time order.
  Frame* InsertFrame(const FrameMeasurement& m);
  /// Adds m's features as observations of `frame` (dt_to_state: frame time minus state time).
  void AddObservations(const FrameMeasurement& m, Frame* frame, double dt_to_state);
  /// (Re)builds the preintegration of every interval whose end moved.
  void EnsureImuIntervals();
  /// The state of a new frame predicted by the IMU from its predecessor.
  void PredictState(Frame* frame);
  /// Parallax to the module's previous frame at least keyframe_parallax_deg, or few tracks.
  bool IsKeyframe(const Frame& frame) const;
  /// Removes the frame's observations; when the anchor leaves and `transfer_depth`, its depth
  /// moves to the next observation.
  void RemoveObservationsOf(const Frame* frame, bool transfer_depth);
  /// Depth for features without one: RGB-D, stereo, or multi-view DLT.
  void TriangulateFeatures();
  /// Moves states to stamp + the current t_d estimate (BackendOptions::estimate_td).
  void RetimeFrames();
  /// Re-integrates intervals whose bias estimate left the linearization point.
  void UpdateLinearization();
  /// Drops IMU samples no interval can need any more.
  void TrimImuBuffer();
  int FrameIndex(const Frame* frame) const;
  Pose3 CameraPose(const Frame& frame, int module) const;
  /// Estimator::Landmarks().
  std::vector<Landmark> Landmarks() const;

 private:
  EstimatorState& s_;
};

}  // namespace vinsm::backend
