#pragma once

#include <ceres/sized_cost_function.h>

#include "vinsm/imu/preintegration.h"

namespace vinsm {

/// Ceres IMU factor between frames i and j (VINS-Mono eq. 16, Forster et al. eq. 45 in vinsm's
/// sign convention, docs/IMU.md eq. 12-14). Parameter blocks:
///   pose_i [p(3), q_xyzw(4)] (PoseManifold), speed_bias_i [v(3), ba(3), bg(3)],
///   pose_j, speed_bias_j.
/// The residual S * r is weighted by the square-root information S of the preintegration,
/// captured when the factor is built; rebuild the factor after Repropagate(). The
/// preintegration is referenced, not copied, and must outlive the factor.
class ImuFactor : public ceres::SizedCostFunction<15, 7, 9, 7, 9> {
 public:
  /// Throws vinsm::Error if the preintegration's covariance is not positive definite.
  explicit ImuFactor(const Preintegration& preintegration);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

  /// The state stored in a (pose, speed_bias) parameter block pair.
  static ImuState StateFromBlocks(const double* pose, const double* speed_bias);

 private:
  const Preintegration& preintegration_;
  Matrix15d sqrt_information_;
};

}  // namespace vinsm
