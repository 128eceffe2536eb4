#include "vinsm/backend/factors/reprojection_factor.h"

#include <Eigen/Geometry>

#include "vinsm/core/pose_block.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

// d pi(P) / d P for pi(P) = (P_x / P_z, P_y / P_z).
Eigen::Matrix<double, 2, 3> ProjectionJacobian(const Eigen::Vector3d& P) {
  const double inv_z = 1.0 / P.z();
  Eigen::Matrix<double, 2, 3> D;
  D << inv_z, 0.0, -P.x() * inv_z * inv_z, 0.0, inv_z, -P.y() * inv_z * inv_z;
  return D;
}

void WriteColumn(double* out, const Eigen::Vector2d& column) {
  out[0] = column.x();
  out[1] = column.y();
}

void WritePoseJacobian(const Eigen::Matrix<double, 2, 6>& tangent, const double* block,
                       double* ambient) {
  if (ambient) PoseManifold::AmbientFromTangentJacobian<2>(tangent, BlockRotation(block), ambient);
}

// Residual of eq. 5 and, when d_proj is given, the projection Jacobian scaled by sqrt_info.
void ProjectResidual(const PointTransfer& transfer, const TimedObservation& obs, double td,
                     double sqrt_info, double* residuals, Eigen::Matrix<double, 2, 3>* d_proj) {
  const Eigen::Vector3d& P = transfer.p_target;
  Eigen::Map<Eigen::Vector2d> r(residuals);
  r = sqrt_info * (P.head<2>() / P.z() - obs.AtStateTime(td));
  if (d_proj) *d_proj = sqrt_info * ProjectionJacobian(P);
}

}  // namespace

ReprojectionFactor::ReprojectionFactor(const TimedObservation& anchor, const TimedObservation& obs,
                                       double sqrt_information)
    : anchor_(anchor), obs_(obs), sqrt_information_(sqrt_information) {}

bool ReprojectionFactor::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  const double* pose_i = parameters[0];
  const double* pose_j = parameters[1];
  const double* ext = parameters[2];
  const double rho = parameters[3][0];
  const double td = parameters[4][0];
  PointTransfer t;
  TransferPoint(pose_i, pose_j, ext, ext, rho, td, anchor_, jacobians != nullptr, &t);
  Eigen::Matrix<double, 2, 3> D;
  ProjectResidual(t, obs_, td, sqrt_information_, residuals, jacobians ? &D : nullptr);
  if (!jacobians) return true;
  WritePoseJacobian(D * t.d_pose_i, pose_i, jacobians[0]);
  WritePoseJacobian(D * t.d_pose_j, pose_j, jacobians[1]);
  WritePoseJacobian(D * (t.d_ext_anchor + t.d_ext_target), ext, jacobians[2]);
  if (jacobians[3]) WriteColumn(jacobians[3], D * t.d_rho);
  if (jacobians[4]) {
    WriteColumn(jacobians[4], D * t.d_td + sqrt_information_ * obs_.velocity);
  }
  return true;
}

StereoAnchorFactor::StereoAnchorFactor(const TimedObservation& anchor,
                                       const TimedObservation& obs_right, double sqrt_information)
    : anchor_(anchor), obs_(obs_right), sqrt_information_(sqrt_information) {}

bool StereoAnchorFactor::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  const double* ext0 = parameters[0];
  const double* ext1 = parameters[1];
  const double rho = parameters[2][0];
  const double td = parameters[3][0];
  PointTransfer t;
  TransferPoint(kIdentityPoseBlock, kIdentityPoseBlock, ext0, ext1, rho, td, anchor_,
                jacobians != nullptr, &t);
  Eigen::Matrix<double, 2, 3> D;
  ProjectResidual(t, obs_, td, sqrt_information_, residuals, jacobians ? &D : nullptr);
  if (!jacobians) return true;
  WritePoseJacobian(D * t.d_ext_anchor, ext0, jacobians[0]);
  WritePoseJacobian(D * t.d_ext_target, ext1, jacobians[1]);
  if (jacobians[2]) WriteColumn(jacobians[2], D * t.d_rho);
  if (jacobians[3]) {
    WriteColumn(jacobians[3], D * t.d_td + sqrt_information_ * obs_.velocity);
  }
  return true;
}

StereoReprojectionFactor::StereoReprojectionFactor(const TimedObservation& anchor,
                                                   const TimedObservation& obs_right,
                                                   double sqrt_information)
    : anchor_(anchor), obs_(obs_right), sqrt_information_(sqrt_information) {}

bool StereoReprojectionFactor::Evaluate(double const* const* parameters, double* residuals,
                                        double** jacobians) const {
  const double* pose_i = parameters[0];
  const double* pose_j = parameters[1];
  const double* ext0 = parameters[2];
  const double* ext1 = parameters[3];
  const double rho = parameters[4][0];
  const double td = parameters[5][0];
  PointTransfer t;
  TransferPoint(pose_i, pose_j, ext0, ext1, rho, td, anchor_, jacobians != nullptr, &t);
  Eigen::Matrix<double, 2, 3> D;
  ProjectResidual(t, obs_, td, sqrt_information_, residuals, jacobians ? &D : nullptr);
  if (!jacobians) return true;
  WritePoseJacobian(D * t.d_pose_i, pose_i, jacobians[0]);
  WritePoseJacobian(D * t.d_pose_j, pose_j, jacobians[1]);
  WritePoseJacobian(D * t.d_ext_anchor, ext0, jacobians[2]);
  WritePoseJacobian(D * t.d_ext_target, ext1, jacobians[3]);
  if (jacobians[4]) WriteColumn(jacobians[4], D * t.d_rho);
  if (jacobians[5]) {
    WriteColumn(jacobians[5], D * t.d_td + sqrt_information_ * obs_.velocity);
  }
  return true;
}

}  // namespace vinsm::backend
