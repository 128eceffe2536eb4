#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace vinsm {

/// One tracked feature in one frame of one camera module.
struct FeatureObservation {
  std::int64_t id = -1;  ///< persistent along a track; unique within the module
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  ///< undistorted normalized plane (x/z, y/z)
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();  ///< distorted pixel (OpenCV convention)
  /// Velocity on the normalized plane (1/s), from the previous frame of the same track; zero on
  /// the first observation. Used for time-offset compensation (VINS-Mono, t_d estimation).
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
  bool has_right = false;  ///< stereo modules: matched in the right image of the same frame
  Eigen::Vector2d xy_right = Eigen::Vector2d::Zero();
  Eigen::Vector2d uv_right = Eigen::Vector2d::Zero();
  double depth = 0.0;    ///< RGB-D modules: camera-frame z in metres; <= 0 when invalid
  int track_length = 1;  ///< number of consecutive frames this feature has been tracked in
};

/// Front-end output for one camera frame (the paper's per-camera measurement).
struct FrameMeasurement {
  int module = -1;
  std::int64_t t_ns = 0;  ///< camera stamp (without t_d)
  std::vector<FeatureObservation> features;
  int budget = 0;    ///< fn_i the coordinator allowed when this frame was processed
  int tracked = 0;   ///< tfn_i: features tracked from the previous frame
  int detected = 0;  ///< newly detected in this frame
  /// Good corners found beyond the budget while probing (bounded by the probe count): how many
  /// more features this view could give. The coordinator's exploration term uses it.
  int spare = 0;
  int rejected = 0;        ///< lost in tracking, forward-backward check, border or RANSAC
  int stereo_matched = 0;  ///< features with a right observation
  int with_depth = 0;      ///< features with valid depth
  double ms = 0.0;         ///< processing time of this frame
};

}  // namespace vinsm
