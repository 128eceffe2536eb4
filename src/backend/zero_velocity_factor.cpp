#include "vinsm/backend/factors/zero_velocity_factor.h"

#include <string>

#include <Eigen/Core>

#include "vinsm/core/error.h"

namespace vinsm::backend {

ZeroVelocityFactor::ZeroVelocityFactor(double sigma_v) {
  if (!(sigma_v > 0.0)) {
    throw Error("ZeroVelocityFactor: expected a positive sigma, got " + std::to_string(sigma_v));
  }
  inv_sigma_ = 1.0 / sigma_v;
}

bool ZeroVelocityFactor::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> v(parameters[0]);
  Eigen::Map<Eigen::Vector3d> r(residuals);
  r = inv_sigma_ * v;
  if (jacobians && jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 3, 9, Eigen::RowMajor>> J(jacobians[0]);
    J.setZero();
    J.leftCols<3>().diagonal().setConstant(inv_sigma_);
  }
  return true;
}

}  // namespace vinsm::backend
