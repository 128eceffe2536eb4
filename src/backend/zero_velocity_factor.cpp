#include "vinsm/backend/factors/zero_velocity_factor.h"

#include <string>

#include <Eigen/Geometry>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/pose_block.h"
#include "vinsm/imu/pose_manifold.h"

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

NoMotionFactor::NoMotionFactor(double sigma_p, double sigma_q) {
  if (!(sigma_p > 0.0) || !(sigma_q > 0.0)) {
    throw Error("NoMotionFactor: expected positive sigmas, got " + std::to_string(sigma_p) +
                " and " + std::to_string(sigma_q));
  }
  inv_sigma_p_ = 1.0 / sigma_p;
  inv_sigma_q_ = 1.0 / sigma_q;
}

bool NoMotionFactor::Evaluate(double const* const* parameters, double* residuals,
                              double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> p_i(parameters[0]), p_j(parameters[1]);
  const Eigen::Quaterniond q_i = BlockRotation(parameters[0]);
  const Eigen::Quaterniond q_j = BlockRotation(parameters[1]);
  const Eigen::Quaterniond q_ij = q_i.conjugate() * q_j;
  const Eigen::Vector3d phi = LogSO3(q_ij);
  Eigen::Map<Eigen::Matrix<double, 6, 1>> r(residuals);
  r.head<3>() = inv_sigma_p_ * (p_j - p_i);
  r.tail<3>() = inv_sigma_q_ * phi;
  if (!jacobians) return true;
  // Right perturbations q Exp(dtheta): d phi / d theta_j = Jr^-1(phi) and
  // d phi / d theta_i = -Jr^-1(phi) R_ij^T (Exp(-a) R_ij = R_ij Exp(-R_ij^T a)).
  const Eigen::Matrix3d jr_inv = RightJacobianInvSO3(phi);
  for (int k = 0; k < 2; ++k) {
    if (!jacobians[k]) continue;
    Eigen::Matrix<double, 6, 6> tangent = Eigen::Matrix<double, 6, 6>::Zero();
    const double sign = k == 0 ? -1.0 : 1.0;
    tangent.block<3, 3>(0, 0).diagonal().setConstant(sign * inv_sigma_p_);
    tangent.block<3, 3>(3, 3) =
        inv_sigma_q_ *
        (k == 0 ? Eigen::Matrix3d(-jr_inv * q_ij.toRotationMatrix().transpose()) : jr_inv);
    PoseManifold::AmbientFromTangentJacobian<6>(tangent, k == 0 ? q_i : q_j, jacobians[k]);
  }
  return true;
}

}  // namespace vinsm::backend
