#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace vinsm {

/// Skew-symmetric matrix [v]x such that [v]x * w = v.cross(w).
Eigen::Matrix3d Skew(const Eigen::Vector3d& v);

/// SO(3) exponential map (Rodrigues), exact for all angles.
Eigen::Quaterniond ExpSO3(const Eigen::Vector3d& omega);
/// SO(3) logarithm; returns the rotation vector with angle in [0, pi].
Eigen::Vector3d LogSO3(const Eigen::Quaterniond& q);
/// Right Jacobian of SO(3), Jr(phi) (Forster et al., eq. 8).
Eigen::Matrix3d RightJacobianSO3(const Eigen::Vector3d& phi);
/// Inverse of the right Jacobian of SO(3).
Eigen::Matrix3d RightJacobianInvSO3(const Eigen::Vector3d& phi);

/// Returns true when R is a rotation matrix to tolerance `tol` (R^T R = I, det R = +1).
bool IsRotationMatrix(const Eigen::Matrix3d& R, double tol = 1e-6);

/// Rigid transform T_a_b: maps points from frame b to frame a, p_a = q * p_b + p.
/// The quaternion is kept normalized by every operation.
struct Pose3 {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();

  Pose3() = default;
  Pose3(const Eigen::Quaterniond& q_in, const Eigen::Vector3d& p_in)
      : q(q_in.normalized()), p(p_in) {}

  static Pose3 Identity() { return Pose3(); }
  /// From a 4x4 homogeneous matrix; the caller validates the rotation block.
  static Pose3 FromMatrix(const Eigen::Matrix4d& T);
  Eigen::Matrix4d Matrix() const;
  Eigen::Matrix3d R() const { return q.toRotationMatrix(); }

  Pose3 Inverse() const;
  /// Composition: (T_a_b * T_b_c) = T_a_c.
  Pose3 operator*(const Pose3& other) const;
  /// Transforms a point: p_a = T_a_b * p_b.
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const { return q * point + p; }
};

/// Interpolates between two poses on SE(3) as SO(3) x R^3 (slerp + linear), alpha in [0, 1].
Pose3 Interpolate(const Pose3& a, const Pose3& b, double alpha);

}  // namespace vinsm
