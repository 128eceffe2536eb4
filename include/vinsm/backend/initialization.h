#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/core/geometry.h"
#include "vinsm/imu/preintegration.h"

namespace vinsm::backend {

/// One frame of a visual-inertial initialization: the body (IMU) pose in a reference frame r
/// (T_r_b, e.g. the first frame's body frame) measured by vision with metric scale (stereo or
/// RGB-D), and the preintegration from this frame to the next one (nullptr for the last).
struct AlignmentFrame {
  Eigen::Quaterniond q_r_b = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_r_b = Eigen::Vector3d::Zero();
  const Preintegration* to_next = nullptr;
};

struct AlignmentOptions {
  double gravity_magnitude = 9.81;
  /// The unconstrained gravity estimate must have a norm within this fraction of the magnitude.
  double max_gravity_norm_error = 0.1;
  /// Metric vision: when the least-squares scale of the visual translations is well determined
  /// (enough acceleration, >= 4 frames, standard deviation below a tenth of this value), it
  /// must be within this fraction of 1. A wrong scale barely changes |g| (the velocities
  /// absorb it), so this is the check that catches it.
  double max_scale_error = 0.1;
};

/// Result of VisualInertialAlignment: gyro bias, per-frame velocities and gravity in frame r.
struct AlignmentResult {
  bool ok = false;
  std::string failure;  ///< why not ok
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> v_r;               ///< velocity of each frame, frame r
  Eigen::Vector3d g_r = Eigen::Vector3d::Zero();  ///< gravity in frame r, |g_r| = magnitude
};

/// Gyroscope bias from visual relative rotations (VINS-Mono, Qin et al. TRO 2018, sec. V-B1):
/// minimises sum_k || Log(dq_k(bg)^-1 q_r_bk^-1 q_r_bk+1) ||^2 by Gauss-Newton with the
/// preintegration's first-order bias Jacobian (3 iterations, started at the first interval's
/// linearization bias). Returns the absolute bias (the preintegrations' linearization bias plus
/// the correction). Intervals without a preintegration are skipped; with none at all the
/// starting value (zero if no preintegration exists) is returned.
Eigen::Vector3d SolveGyroBias(const std::vector<AlignmentFrame>& frames);

/// Velocities and gravity from metric visual poses and preintegrations (VINS-Mono sec. V-B2/3
/// without the scale unknown, because stereo / depth poses are metric). With T_k, dp_k, dv_k of
/// interval k (deltas corrected for bias bg, accel bias taken as the linearization bias):
///   R_k dp_k = p_k+1 - p_k - v_k T_k - 0.5 g T_k^2,   R_k dv_k = v_k+1 - v_k - g T_k
/// is solved by linear least squares for all v_k and g (rows unweighted: position rows in m,
/// velocity rows in m/s, which for 10-20 Hz frames roughly matches their relative accuracy
/// under visual pose noise); then g is scaled to |g| = magnitude and the velocities re-solved
/// with it. No tangent-space refinement of g is needed: all unknowns enter through scalar
/// multiples of I_3, so the cost is c |g - g_free|^2 + const and the normalized g_free is the
/// exact optimum on the sphere. Then the scale of the visual translations is checked (see
/// AlignmentOptions::max_scale_error). Needs at least 3 frames (6 (n-1) >= 3n + 3 equations)
/// with preintegrations between consecutive ones. `bg` is the gyro bias to correct the deltas
/// with. Never throws on bad input: returns ok = false with `failure` saying why (too few
/// frames, a missing preintegration, a degenerate system, |g| off by more than
/// max_gravity_norm_error, or a wrong visual scale).
AlignmentResult VisualInertialAlignment(const std::vector<AlignmentFrame>& frames,
                                        const Eigen::Vector3d& bg,
                                        const AlignmentOptions& options = {});

/// Result of ScaledVisualInertialAlignment: metric scale of the visual poses, the gyro bias it
/// was solved with, per-frame velocities and gravity, all in frame r (first BODY frame).
struct ScaledAlignmentResult {
  bool ok = false;
  std::string failure;  ///< why not ok
  double scale = 0.0;   ///< metric length of one unit of the visual translations
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> v_r;               ///< velocity of each frame, frame r, m/s
  Eigen::Vector3d g_r = Eigen::Vector3d::Zero();  ///< gravity in frame r, |g_r| = magnitude
};

/// Velocities, gravity and the metric scale from up-to-scale camera poses (VINS-Mono sec. V-B2
/// with the scale unknown, V-B3 gravity refinement on the sphere). Body positions are
/// p_r_bk = s * R_b_c p_c0_ck + p_b_c - R_r_bk p_b_c with r = the first frame's BODY frame
/// (R_r_bk = R_b_c R_c0_ck R_c_b). T_b_c = T_imu_cam. pre[k] is the preintegration from frame k
/// to k+1 (size = frames - 1), corrected for bias bg (accel bias: the linearization bias).
/// Per interval, with a_k = R_b_c p_c0_ck and the known lever-arm terms c_k:
///   v_k T + 0.5 g T^2 - s (a_k+1 - a_k) = c_k+1 - c_k - R_k dp_k,
///   v_k+1 - v_k - g T = R_k dv_k,
/// solved by linear least squares for [v_0 .. v_n-1, g, s] (rows unweighted as in
/// VisualInertialAlignment). Conditioning: instead of VINS-Mono's fixed s / 100, the normal
/// equations are Jacobi-equilibrated (every unknown scaled by the inverse square root of its
/// diagonal entry), which is invariant to the arbitrary unit of the visual translations.
/// Then g is refined on the sphere |g| = magnitude: g = |g| g0/|g0| + B w with B a tangent
/// basis, solved for [v, w, s] and renormalized, 4 times (needed here: the scale couples the
/// position rows, so the normalized free solution is not the constrained optimum); finally v
/// and s are re-solved with the refined g fixed. Needs at least 4 frames (6 (n-1) >= 3 n + 4).
/// Fails (ok = false, never throws) if s <= 0, |g| is off by more than
/// options.max_gravity_norm_error before refinement, a preintegration is missing or the
/// sizes disagree, or the system is degenerate. options.max_scale_error is not used.
ScaledAlignmentResult ScaledVisualInertialAlignment(const std::vector<Pose3>& T_c0_c,
                                                    const Pose3& T_b_c,
                                                    const std::vector<const Preintegration*>& pre,
                                                    const Eigen::Vector3d& bg,
                                                    const AlignmentOptions& options = {});

/// The rotation R_w_r that maps gravity g_r onto g_w = (0, 0, -|g|) with zero yaw change
/// (the minimal rotation between the two directions, then the ZYX yaw of the result removed,
/// so R_w_r = Ry(pitch) Rx(roll)). Throws vinsm::Error if g_r is zero or not finite.
Eigen::Quaterniond GravityAlignedRotation(const Eigen::Vector3d& g_r);

}  // namespace vinsm::backend
