#include "vinsm/backend/factors/depth_factor.h"

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "vinsm/core/error.h"
#include "vinsm/core/pose_block.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

double InverseSigma(double measured_z, double sigma_1m) {
  if (!(measured_z > 0.0) || !std::isfinite(measured_z)) {
    throw Error("DepthFactor: measured depth must be a positive finite value, got " +
                std::to_string(measured_z));
  }
  if (!(sigma_1m > 0.0) || !std::isfinite(sigma_1m)) {
    throw Error("DepthFactor: sigma_1m must be positive, got " + std::to_string(sigma_1m));
  }
  return 1.0 / DepthSigma(sigma_1m, measured_z);
}

}  // namespace

DepthAnchorFactor::DepthAnchorFactor(double measured_z, double sigma_1m)
    : measured_z_(measured_z), inv_sigma_(InverseSigma(measured_z, sigma_1m)) {}

bool DepthAnchorFactor::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  const double rho = parameters[0][0];
  residuals[0] = (1.0 / rho - measured_z_) * inv_sigma_;
  if (jacobians && jacobians[0]) jacobians[0][0] = -inv_sigma_ / (rho * rho);
  return true;
}

DepthFactor::DepthFactor(const TimedObservation& anchor, double measured_z, double sigma_1m)
    : anchor_(anchor), measured_z_(measured_z), inv_sigma_(InverseSigma(measured_z, sigma_1m)) {}

bool DepthFactor::Evaluate(double const* const* parameters, double* residuals,
                           double** jacobians) const {
  const double* pose_i = parameters[0];
  const double* pose_j = parameters[1];
  const double* ext = parameters[2];
  PointTransfer t;
  TransferPoint(pose_i, pose_j, ext, ext, parameters[3][0], parameters[4][0], anchor_,
                jacobians != nullptr, &t);
  residuals[0] = (t.p_target.z() - measured_z_) * inv_sigma_;
  if (!jacobians) return true;
  const auto pose_jacobian = [&](const Eigen::Matrix<double, 3, 6>& d, const double* block,
                                 double* ambient) {
    if (!ambient) return;
    const Eigen::Matrix<double, 1, 6> tangent = inv_sigma_ * d.row(2);
    const Eigen::Quaterniond q = BlockRotation(block);
    PoseManifold::AmbientFromTangentJacobian<1>(tangent, q, ambient);
  };
  pose_jacobian(t.d_pose_i, pose_i, jacobians[0]);
  pose_jacobian(t.d_pose_j, pose_j, jacobians[1]);
  pose_jacobian(t.d_ext_anchor + t.d_ext_target, ext, jacobians[2]);
  if (jacobians[3]) jacobians[3][0] = inv_sigma_ * t.d_rho.z();
  if (jacobians[4]) jacobians[4][0] = inv_sigma_ * t.d_td.z();
  return true;
}

}  // namespace vinsm::backend
