#pragma once

#include <ceres/manifold.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace vinsm {

/// Manifold of a pose parameter block x = [p (3), q (4, Eigen order x y z w)] with the
/// right (body-frame) perturbation used by every vinsm factor:
///   Plus(x, [dp, dtheta]) = [p + dp, q * Exp(dtheta)],  Minus(y, x) = [p_y - p_x,
///   Log(q_x^-1 q_y)].
/// Unlike ceres::EigenQuaternionManifold (left perturbation, half-angle delta) the tangent
/// rotation is a full rotation vector in the body frame, matching the IMU covariance.
/// PlusJacobian and MinusJacobian are the true derivatives, so MinusJacobian * PlusJacobian = I;
/// a factor with tangent Jacobian J_t (N x 6) reports the ambient Jacobian J_t * MinusJacobian,
/// which Ceres maps back to J_t exactly (see AmbientFromTangentJacobian).
class PoseManifold : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

  /// d Log(q^-1 y) / d y at y = q (3x4, columns x y z w): 2 [q_w I - [q_v]x, -q_v].
  static Eigen::Matrix<double, 3, 4> QuaternionMinusJacobian(const Eigen::Quaterniond& q);

  /// Writes the row-major N x 7 ambient Jacobian J_t * MinusJacobian(x) for a tangent Jacobian
  /// J_t (N x 6, columns [dp, dtheta]) at pose q.
  template <int N>
  static void AmbientFromTangentJacobian(const Eigen::Matrix<double, N, 6>& tangent,
                                         const Eigen::Quaterniond& q, double* ambient) {
    Eigen::Map<Eigen::Matrix<double, N, 7, Eigen::RowMajor>> out(ambient);
    out.template leftCols<3>() = tangent.template leftCols<3>();
    out.template rightCols<4>() = tangent.template rightCols<3>() * QuaternionMinusJacobian(q);
  }
};

}  // namespace vinsm
