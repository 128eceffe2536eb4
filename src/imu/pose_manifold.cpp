#include "vinsm/imu/pose_manifold.h"

#include "vinsm/core/geometry.h"

namespace vinsm {

bool PoseManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  Eigen::Map<const Eigen::Vector3d> p(x);
  Eigen::Map<const Eigen::Quaterniond> q(x + 3);
  Eigen::Map<const Eigen::Vector3d> dp(delta);
  Eigen::Map<const Eigen::Vector3d> dtheta(delta + 3);
  Eigen::Map<Eigen::Vector3d> p_out(x_plus_delta);
  Eigen::Map<Eigen::Quaterniond> q_out(x_plus_delta + 3);
  p_out = p + dp;
  q_out = (q * ExpSO3(dtheta)).normalized();
  return true;
}

// d(q * Exp(dtheta))/d dtheta at 0 = 0.5 * q (x) [dtheta; 0]: rows x y z = 0.5 (q_w I + [q_v]x),
// row w = -0.5 q_v^T.
bool PoseManifold::PlusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  const Eigen::Quaterniond q(x[6], x[3], x[4], x[5]);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  J.block<3, 3>(3, 3) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + Skew(q.vec()));
  J.block<1, 3>(6, 3) = -0.5 * q.vec().transpose();
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  Eigen::Map<const Eigen::Vector3d> py(y);
  Eigen::Map<const Eigen::Quaterniond> qy(y + 3);
  Eigen::Map<const Eigen::Vector3d> px(x);
  Eigen::Map<const Eigen::Quaterniond> qx(x + 3);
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
  const Eigen::Quaterniond q(x[6], x[3], x[4], x[5]);
  J.setZero();
  J.topLeftCorner<3, 3>().setIdentity();
  J.block<3, 4>(3, 3) = QuaternionMinusJacobian(q);
  return true;
}

}  // namespace vinsm
