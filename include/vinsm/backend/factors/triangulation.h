#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "vinsm/core/geometry.h"

namespace vinsm::backend {

/// A normalized-plane observation xy of a point by a camera with pose T_w_c.
struct BearingObservation {
  Pose3 T_w_c;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
};

/// Linear (DLT) triangulation (Hartley and Zisserman, sec. 12.2): the null vector of the
/// stacked rows x P_3 - P_1, y P_3 - P_2 of every camera matrix P = [R_c_w | t_c_w].
/// Returns the world point, or nullopt for fewer than two observations, rank-deficient
/// geometry (all rays through one centre), a point at infinity (parallel rays), or a point not
/// in front of every camera by more than min_depth.
std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<BearingObservation>& observations,
                                              double min_depth = 0.0);

/// Midpoint triangulation: the point minimising the sum of squared distances to the rays,
/// p = (sum A_k)^-1 sum A_k c_k with A_k = I - d_k d_k^T (d_k unit ray, c_k camera centre).
/// Same failure cases as TriangulateDlt.
std::optional<Eigen::Vector3d> TriangulateMidpoint(
    const std::vector<BearingObservation>& observations, double min_depth = 0.0);

/// Stereo pair: the point in the LEFT camera frame from xy in both images and the extrinsic
/// T_left_right (e.g. T_imu_cam0^-1 T_imu_cam1), by DLT.
std::optional<Eigen::Vector3d> TriangulateStereo(const Pose3& T_left_right,
                                                 const Eigen::Vector2d& xy_left,
                                                 const Eigen::Vector2d& xy_right,
                                                 double min_depth = 0.0);

}  // namespace vinsm::backend
