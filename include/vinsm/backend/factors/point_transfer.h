#pragma once

#include <Eigen/Core>

#include "vinsm/frontend/frame_measurement.h"

namespace vinsm::backend {

/// One feature observation as the visual factors use it (docs/BACKEND_FACTORS.md, sec. 1).
/// The image was exposed at IMU time t_stamp + t_d; the frame's state was placed at
/// t_stamp + td_at_obs - dt_to_state, i.e. dt_to_state (s) is how much later the frame's own
/// time is than the state it is attached to (non-zero only for a near-simultaneous frame
/// attached to a neighbouring state). With the feature moving at `velocity` on the normalized
/// plane, its position at the state's time is eq. 1:
///   xy_state(t_d) = xy - velocity * (dt_to_state + (t_d - td_at_obs)).
struct TimedObservation {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();        ///< undistorted normalized plane
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< normalized plane, 1/s
  double td_at_obs = 0.0;    ///< t_d used when the frame's state time was fixed (s)
  double dt_to_state = 0.0;  ///< frame time minus state time (s)

  /// Eq. 1: the observation moved to the state's time for the current offset estimate t_d.
  Eigen::Vector2d AtStateTime(double td) const {
    return xy - velocity * (dt_to_state + (td - td_at_obs));
  }

  /// The left (or only) observation of a front-end feature.
  static TimedObservation Left(const FeatureObservation& f, double td_at_obs,
                               double dt_to_state = 0.0) {
    return {f.xy, f.velocity, td_at_obs, dt_to_state};
  }
  /// The right observation of a stereo feature. The front end tracks velocity on the left image
  /// only; the right image moves alike up to the disparity change, so the left velocity is used.
  static TimedObservation Right(const FeatureObservation& f, double td_at_obs,
                                double dt_to_state = 0.0) {
    return {f.xy_right, f.velocity, td_at_obs, dt_to_state};
  }
};

/// A feature anchored in camera a of frame i (inverse depth rho along the anchor observation)
/// expressed in camera t of frame j, with tangent Jacobians (docs/BACKEND_FACTORS.md eq. 2-4):
///   P_ca = (xy_a(t_d), 1) / rho,   P_ct = T_imu_ct^-1 T_w_bj^-1 T_w_bi T_imu_ca P_ca.
/// Pose-like inputs are [p(3), q_xyzw(4)] blocks (PoseManifold); Jacobian columns are the
/// manifold's tangent [dp, dtheta] (right perturbation).
struct PointTransfer {
  Eigen::Vector3d p_anchor = Eigen::Vector3d::Zero();  ///< P_ca
  Eigen::Vector3d p_target = Eigen::Vector3d::Zero();  ///< P_ct
  Eigen::Matrix<double, 3, 6> d_pose_i;
  Eigen::Matrix<double, 3, 6> d_pose_j;
  Eigen::Matrix<double, 3, 6> d_ext_anchor;
  Eigen::Matrix<double, 3, 6> d_ext_target;
  Eigen::Vector3d d_rho;
  Eigen::Vector3d d_td;  ///< through the anchor's time compensation only
};

/// Identity pose block [0 0 0, 0 0 0 1], for transfers within one frame.
inline constexpr double kIdentityPoseBlock[7] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0};

/// Computes P_ct (and, when `jacobians`, all derivatives). For a transfer within one frame pass
/// the same block (or kIdentityPoseBlock) as pose_i and pose_j.
void TransferPoint(const double* pose_i, const double* pose_j, const double* ext_anchor,
                   const double* ext_target, double rho, double td, const TimedObservation& anchor,
                   bool jacobians, PointTransfer* out);

}  // namespace vinsm::backend
