#include "vinsm/backend/factors/point_transfer.h"

#include <Eigen/Geometry>

#include "vinsm/core/geometry.h"
#include "vinsm/core/pose_block.h"

namespace vinsm::backend {

// Derivation in docs/BACKEND_FACTORS.md eq. 2-4. With M = R_ct^T R_wj^T (world to target
// camera rotation) and the chain P_ca -> P_bi -> P_w -> P_bj -> P_ct, every perturbation
// x * Exp(dtheta) of a rotation that maps INTO the chain adds -R [P]x dtheta at its input P,
// and every inverse rotation adds +[P]x dtheta at its output.
void TransferPoint(const double* pose_i, const double* pose_j, const double* ext_anchor,
                   const double* ext_target, double rho, double td, const TimedObservation& anchor,
                   bool jacobians, PointTransfer* out) {
  const auto p_wi = BlockPosition(pose_i);
  const auto q_wi = BlockRotation(pose_i);
  const auto p_wj = BlockPosition(pose_j);
  const auto q_wj = BlockRotation(pose_j);
  const auto p_ba = BlockPosition(ext_anchor);
  const auto q_ba = BlockRotation(ext_anchor);
  const auto p_bt = BlockPosition(ext_target);
  const auto q_bt = BlockRotation(ext_target);

  const double inv_rho = 1.0 / rho;
  const Eigen::Vector2d xy = anchor.AtStateTime(td);
  const Eigen::Vector3d P_ca = Eigen::Vector3d(xy.x(), xy.y(), 1.0) * inv_rho;
  const Eigen::Vector3d P_bi = q_ba * P_ca + p_ba;
  const Eigen::Vector3d P_w = q_wi * P_bi + p_wi;
  const Eigen::Vector3d P_bj = q_wj.conjugate() * (P_w - p_wj);
  const Eigen::Vector3d P_ct = q_bt.conjugate() * (P_bj - p_bt);
  out->p_anchor = P_ca;
  out->p_target = P_ct;
  if (!jacobians) return;

  const Eigen::Matrix3d R_wi = q_wi.toRotationMatrix();
  const Eigen::Matrix3d R_ba = q_ba.toRotationMatrix();
  const Eigen::Matrix3d R_tb = q_bt.toRotationMatrix().transpose();
  const Eigen::Matrix3d M = R_tb * q_wj.toRotationMatrix().transpose();
  const Eigen::Matrix3d M_wi = M * R_wi;
  const Eigen::Matrix3d M_a = M_wi * R_ba;  // anchor camera to target camera rotation

  out->d_pose_i.leftCols<3>() = M;
  out->d_pose_i.rightCols<3>() = -M_wi * Skew(P_bi);
  out->d_pose_j.leftCols<3>() = -M;
  out->d_pose_j.rightCols<3>() = R_tb * Skew(P_bj);
  out->d_ext_anchor.leftCols<3>() = M_wi;
  out->d_ext_anchor.rightCols<3>() = -M_a * Skew(P_ca);
  out->d_ext_target.leftCols<3>() = -R_tb;
  out->d_ext_target.rightCols<3>() = Skew(P_ct);
  out->d_rho = -M_a * P_ca * inv_rho;
  // d xy_a / d t_d = -velocity (eq. 1).
  out->d_td = M_a * Eigen::Vector3d(-anchor.velocity.x(), -anchor.velocity.y(), 0.0) * inv_rho;
}

}  // namespace vinsm::backend
