#pragma once

#include <memory>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>

#include "estimator_state.h"
#include "vinsm/backend/structured_solver.h"

namespace vinsm::backend {

/// One residual block with its parameter blocks, owned until the problem / prior is done.
struct FactorSpec {
  std::unique_ptr<ceres::CostFunction> cost;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> blocks;
  std::vector<const ceres::Manifold*> manifolds;
};

/// Every factor of one feature: reprojections into the other observing frames, stereo (right
/// eye at the anchor and at other frames) and depth (gated by disagreement, depth_gate_m).
void FeatureFactors(const Feature& feature, ModuleState& mod, const PoseManifold* pose_manifold,
                    double depth_gate_m, std::vector<FactorSpec>* out);

/// The factors of a window state at rest (backend.zupt; docs/BACKEND.md, "Rest"): zero velocity,
/// and no motion to its window successor `next` (may be null) in the same rest period; in the
/// solve and in the marginalization of the oldest frame. Nothing for a state not at rest.
void AddRestFactors(const EstimatorState& s, Frame* frame, Frame* next,
                    std::vector<FactorSpec>* out);

/// Builds and solves the window's problem (OpenVINS' Updater, VINS-Mono's optimization): IMU,
/// visual and prior factors over a fixed block layout, the calibration blocks freed by their
/// excitation gates, then the gauge restored (docs/BACKEND.md).
class ProblemBuilder {
 public:
  explicit ProblemBuilder(EstimatorState* state) : s_(*state) {}

  /// One solve of the window; sets EstimatorState::last_solve_failed, last_active_features and
  /// every feature's `active`.
  void Solve();

 private:
  double SecondAxisRotationRateDegS() const;
  bool ExtrinsicExcited(int module, double second_axis_rate) const;
  bool TimeOffsetExcited(int module) const;
  void RestoreGauge(const Pose3& oldest_before);

  EstimatorState& s_;
  /// backend.solver "structured": kept between solves so its buffers are reused.
  StructuredProblem structured_;
};

}  // namespace vinsm::backend
