#include "vinsm/backend/factors/bias_prior_factor.h"

#include "vinsm/core/error.h"

namespace vinsm::backend {

BiasPriorFactor::BiasPriorFactor(const Eigen::Vector3d& ba0, const Eigen::Vector3d& bg0,
                                 double sigma_ba, double sigma_bg)
    : ba0_(ba0), bg0_(bg0) {
  if (!(sigma_ba > 0.0) || !(sigma_bg > 0.0)) {
    throw Error("BiasPriorFactor: expected positive sigmas, got " + std::to_string(sigma_ba) +
                " and " + std::to_string(sigma_bg));
  }
  inv_sigma_ba_ = 1.0 / sigma_ba;
  inv_sigma_bg_ = 1.0 / sigma_bg;
}

bool BiasPriorFactor::Evaluate(double const* const* parameters, double* residuals,
                               double** jacobians) const {
  const Eigen::Map<const Eigen::Matrix<double, 9, 1>> sb(parameters[0]);
  Eigen::Map<Eigen::Matrix<double, 6, 1>> r(residuals);
  r.head<3>() = inv_sigma_ba_ * (sb.segment<3>(3) - ba0_);
  r.tail<3>() = inv_sigma_bg_ * (sb.segment<3>(6) - bg0_);
  if (jacobians && jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 6, 9, Eigen::RowMajor>> J(jacobians[0]);
    J.setZero();
    J.block<3, 3>(0, 3).diagonal().setConstant(inv_sigma_ba_);
    J.block<3, 3>(3, 6).diagonal().setConstant(inv_sigma_bg_);
  }
  return true;
}

}  // namespace vinsm::backend
