#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "vinsm/core/geometry.h"

namespace vinsm::backend {

/// RANSAC PnP (OpenCV's iterative solver) of points given in a reference frame r against their
/// observations on a camera's normalized image plane (identity camera matrix, no distortion);
/// shared by the metric (stereo / RGB-D) initialization and the monocular SfM.
struct PnpOptions {
  int iterations = 100;      ///< RANSAC iterations
  float threshold = 0.0f;    ///< inlier distance on the normalized plane
  double confidence = 0.99;  ///< RANSAC confidence
};

/// Camera pose T_r_c from RANSAC PnP; `T_r_c_guess` (may be null) seeds the iterative solver.
/// Returns false when OpenCV finds no pose; the caller judges the inlier count.
bool SolvePnpRansac(const std::vector<cv::Point3d>& points_r, const std::vector<cv::Point2d>& xy,
                    const Pose3* T_r_c_guess, const PnpOptions& options, Pose3* T_r_c,
                    std::vector<int>* inliers);

}  // namespace vinsm::backend
