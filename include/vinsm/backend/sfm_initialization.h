#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "vinsm/core/geometry.h"

namespace vinsm::backend {

/// One frame of a monocular camera: its features (track id, undistorted normalized xy).
struct SfmFrame {
  std::vector<std::pair<std::int64_t, Eigen::Vector2d>> features;
};

struct SfmOptions {
  /// Minimum mean rotation-compensated parallax (rad) of the reference pair (see
  /// SolveMonocularSfm); 0.03 rad is ~14 px at f = 460.
  double min_parallax_rad = 0.03;
  /// Minimum number of features the reference pair shares (and keeps as essential-matrix
  /// inliers); also the minimum number of PnP inliers to register any other frame is
  /// min(min_correspondences, 10).
  int min_correspondences = 25;
  /// RANSAC inlier threshold in normalized-plane units for the essential matrix (epipolar
  /// distance); PnP uses twice this value for its 2-D reprojection error.
  double ransac_threshold = 1.0 / 460.0;
  /// Maximum Ceres iterations of the final bundle adjustment.
  int ba_iterations = 30;
};

struct SfmResult {
  bool ok = false;
  std::string failure;  ///< why not ok
  /// Pose of every frame's camera in the FIRST frame's camera frame, up to scale: the camera
  /// centres of frame reference_frame and of the last frame are exactly 1 apart.
  std::vector<Pose3> T_c0_c;
  /// Triangulated points (track id -> position in frame c0, same scale), in front of every
  /// camera that observes them after the bundle adjustment.
  std::map<std::int64_t, Eigen::Vector3d> points;
  /// The frame l of the reference pair (l, last frame); -1 when not ok.
  int reference_frame = -1;
};

/// Monocular visual SfM of a window up to scale (VINS-Mono, Qin et al. TRO 2018, sec. V-A):
///  1. Reference pair: the EARLIEST frame l whose features shared with the last frame are at
///     least min_correspondences and whose essential matrix (cv::findEssentialMat, RANSAC, on
///     normalized coordinates with K = I; cv::recoverPose for R, t) keeps at least that many
///     inliers with mean parallax >= min_parallax_rad. The parallax is the mean angle between
///     the inlier bearings of the last frame and those of frame l rotated by the recovered R,
///     so pure rotation or rest shows none (their essential matrices also keep few inliers
///     through recoverPose's cheirality test).
///  2. Triangulation (DLT) of the pair's inliers; then frames l+1 .. last-1 and l-1 .. 0 are
///     registered one by one, each by cv::solvePnPRansac on the points triangulated so far
///     (started from the neighbour's pose), followed by triangulating every track seen by two
///     registered frames.
///  3. Bundle adjustment of all poses and points with Ceres (normalized-plane residuals, Huber
///     loss at ransac_threshold). Gauge: frame l's pose is fixed and the last camera centre
///     lives on the unit sphere around it (ceres::SphereManifold), which fixes the scale with
///     exactly seven constraints.
/// The result is re-expressed in frame 0's camera frame (the scale stays |c_l - c_last| = 1).
/// Never throws on bad input: ok = false with `failure` saying why (fewer than 2 frames, no
/// pair with enough features / parallax, a frame PnP cannot register, or a failed adjustment).
SfmResult SolveMonocularSfm(const std::vector<SfmFrame>& frames, const SfmOptions& options = {});

}  // namespace vinsm::backend
