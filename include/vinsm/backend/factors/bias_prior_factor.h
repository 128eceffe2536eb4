#pragma once

#include <ceres/sized_cost_function.h>
#include <Eigen/Core>

namespace vinsm::backend {

/// Gaussian prior on the IMU biases of one frame, r = [(b_a - b_a0) / sigma_a,
/// (b_g - b_g0) / sigma_g], on a speed-bias block [v, b_a, b_g] (9). At initialization it is
/// the window's first prior: at rest the accelerometer bias and the tilt are not separable
/// (only their sum is measured), so without it the bias wanders along that direction.
class BiasPriorFactor : public ceres::SizedCostFunction<6, 9> {
 public:
  /// Throws vinsm::Error unless both sigmas are positive.
  BiasPriorFactor(const Eigen::Vector3d& ba0, const Eigen::Vector3d& bg0, double sigma_ba,
                  double sigma_bg);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  Eigen::Vector3d ba0_;
  Eigen::Vector3d bg0_;
  double inv_sigma_ba_;
  double inv_sigma_bg_;
};

}  // namespace vinsm::backend
