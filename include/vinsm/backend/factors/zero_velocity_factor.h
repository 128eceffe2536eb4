#pragma once

#include <ceres/sized_cost_function.h>
#include <Eigen/Core>

namespace vinsm::backend {

/// Zero-velocity update (ZUPT; OpenVINS' UpdaterZeroVelocity, here as a factor): r = v / sigma
/// on a speed-bias block [v, b_a, b_g] (9) of a state at which the platform rests
/// (docs/BACKEND.md, "Rest"). With a monocular rig at rest no landmark has a depth yet, and
/// the IMU factors alone would let the window drift quadratically.
class ZeroVelocityFactor : public ceres::SizedCostFunction<3, 9> {
 public:
  /// Throws vinsm::Error unless sigma (m/s) is positive.
  explicit ZeroVelocityFactor(double sigma_v);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  double inv_sigma_;
};

/// No motion between two window states of one rest period (OpenVINS' "explicitly enforce zero
/// motion"): r = [(p_j - p_i) / sigma_p, Log(q_i^-1 q_j) / sigma_q] on two pose blocks [p, q_xyzw]
/// (PoseManifold, body-frame perturbation). Zero velocity at both ends does not suffice: at rest
/// the dropped non-keyframes merge the IMU intervals into one of seconds, across which an
/// accelerometer-bias error integrates quadratically into the position (6.7 mm over the first
/// 4.5 s of rest_move with one monocular camera).
class NoMotionFactor : public ceres::SizedCostFunction<6, 7, 7> {
 public:
  /// Throws vinsm::Error unless both sigmas (m, rad) are positive.
  NoMotionFactor(double sigma_p, double sigma_q);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  double inv_sigma_p_;
  double inv_sigma_q_;
};

}  // namespace vinsm::backend
