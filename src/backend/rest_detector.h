#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "estimator_state.h"

namespace vinsm::backend {

/// Whether the platform rests at a time, from the IMU and the cameras (docs/BACKEND.md,
/// "Rest: static initialization and zero-velocity updates"). The IMU alone cannot tell rest
/// from constant velocity, so the tracked features must also stand still; a camera that tracks
/// too few features (dark, covered) does not vote.
struct RestCheck {
  bool imu_covered = false;  ///< IMU samples span the whole rest window
  int samples = 0;
  Eigen::Vector3d mean_accel = Eigen::Vector3d::Zero();  ///< m/s^2, body frame
  Eigen::Vector3d mean_gyro = Eigen::Vector3d::Zero();   ///< rad/s: the gyro bias at rest
  /// Largest distance of a rest_filter_s block mean of the specific force from the window's
  /// mean (m/s^2).
  double accel_deviation = 0.0;
  double gyro_deviation = 0.0;  ///< rad/s, the same for the angular rate
  int voting_cameras = 0;       ///< cameras with enough features shared across the window
  int moving_cameras = 0;       ///< voters whose median feature displacement is above the bound
  /// Largest median feature displacement among the voters (px; spans longer than the rest
  /// window scaled to one window).
  double max_disparity_px = 0.0;
  std::uint32_t still_modules = 0;  ///< bit m: module m voted "still"
  bool imu_still = false;

  bool at_rest() const { return imu_still && voting_cameras > 0 && moving_cameras == 0; }
  /// The IMU or a camera saw motion (not merely too little data to tell).
  bool MotionSeen() const { return (imu_covered && !imu_still) || moving_cameras > 0; }
};

/// The check at t_ns: the IMU samples of s.imu in [t_ns - rest_window_s, t_ns], and for each
/// camera module its newest window frame at or before t_ns against its latest window frame at
/// least rest_window_s / 2 older.
RestCheck CheckRest(const EstimatorState& s, std::int64_t t_ns);

}  // namespace vinsm::backend
