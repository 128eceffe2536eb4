#include "vinsm/imu/pose_manifold.h"

#include "vinsm/core/geometry.h"
#include "vinsm/core/pose_block.h"

namespace vinsm {

bool PoseManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  const auto p = BlockPosition(x);
  const auto q = BlockRotation(x);
  Eigen::Map<const Eigen::Vector3d> dp(delta);
  Eigen::Map<const Eigen::Vector3d> dtheta(delta + 3);
  auto p_out = BlockPosition(x_plus_delta);
  auto q_out = BlockRotation(x_plus_delta);
  p_out = p + dp;
  q_out = (q * ExpSO3(dtheta)).normalized();
  return true;
}

// d(q * Exp(dtheta))/d dtheta at 0 = 0.5 * q (x) [dtheta; 0]: rows x y z = 0.5 (q_w I + [q_v]x),
// row w = -0.5 q_v^T.
bool PoseManifold::PlusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  const Eigen::Quaterniond q = BlockRotation(x);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  J.block<3, 3>(3, 3) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + Skew(q.vec()));
  J.block<1, 3>(6, 3) = -0.5 * q.vec().transpose();
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  const auto py = BlockPosition(y);
  const auto qy = BlockRotation(y);
  const auto px = BlockPosition(x);
  const auto qx = BlockRotation(x);
  Eigen::Map<Eigen::Vector3d> dp(y_minus_x);
  Eigen::Map<Eigen::Vector3d> dtheta(y_minus_x + 3);
  dp = py - px;
  dtheta = LogSO3(qx.conjugate() * qy);
  return true;
}

Eigen::Matrix<double, 3, 4> PoseManifold::QuaternionMinusJacobian(const Eigen::Quaterniond& q) {
  Eigen::Matrix<double, 3, 4> M;
  M.leftCols<3>() = 2.0 * (q.w() * Eigen::Matrix3d::Identity() - Skew(q.vec()));
  M.col(3) = -2.0 * q.vec();
  return M;
}

bool PoseManifold::MinusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
  const Eigen::Quaterniond q = BlockRotation(x);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  J.block<3, 4>(3, 3) = QuaternionMinusJacobian(q);
  return true;
}

}  // namespace vinsm
