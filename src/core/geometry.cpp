#include "vinsm/core/geometry.h"

#include <cmath>

namespace vinsm {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return S;
}

Eigen::Quaterniond ExpSO3(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  const double half = 0.5 * theta;
  double real;
  double imag_factor;
  if (theta < 1e-8) {
    // Taylor expansion avoids 0/0; exact to double precision below this angle.
    real = 1.0 - theta * theta / 8.0;
    imag_factor = 0.5 - theta * theta / 48.0;
  } else {
    real = std::cos(half);
    imag_factor = std::sin(half) / theta;
  }
  Eigen::Quaterniond q(real, imag_factor * omega.x(), imag_factor * omega.y(),
                       imag_factor * omega.z());
  return q.normalized();
}

Eigen::Vector3d LogSO3(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest rotation, angle in [0, pi]
  const Eigen::Vector3d imag = q.vec();
  const double sin_half = imag.norm();
  if (sin_half < 1e-10) {
    // theta ~ 2 * sin_half; first-order expansion.
    return 2.0 * imag / q.w();
  }
  const double theta = 2.0 * std::atan2(sin_half, q.w());
  return theta / sin_half * imag;
}

Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d W = Skew(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 6.0;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / t2 * W +
         (theta - std::sin(theta)) / (t2 * theta) * W * W;
}

Eigen::Matrix3d RightJacobianInvSO3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d W = Skew(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() + 0.5 * W + W * W / 12.0;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() + 0.5 * W +
         (1.0 / t2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta))) * W * W;
}

bool IsRotationMatrix(const Eigen::Matrix3d& R, double tol) {
  if (!R.allFinite()) return false;
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > tol) return false;
  return std::abs(R.determinant() - 1.0) < tol;
}

Pose3 Pose3::FromMatrix(const Eigen::Matrix4d& T) {
  return Pose3(Eigen::Quaterniond(T.topLeftCorner<3, 3>()), T.topRightCorner<3, 1>());
}

Eigen::Matrix4d Pose3::Matrix() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R();
  T.topRightCorner<3, 1>() = p;
  return T;
}

Pose3 Pose3::Inverse() const {
  const Eigen::Quaterniond qi = q.conjugate();
  return Pose3(qi, -(qi * p));
}

Pose3 Pose3::operator*(const Pose3& other) const { return Pose3(q * other.q, q * other.p + p); }

Pose3 Interpolate(const Pose3& a, const Pose3& b, double alpha) {
  return Pose3(a.q.slerp(alpha, b.q), (1.0 - alpha) * a.p + alpha * b.p);
}

}  // namespace vinsm
