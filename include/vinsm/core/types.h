#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace vinsm {

/// One IMU reading in the IMU (body) frame. The accelerometer measures specific force
/// R_w_b^T (a_w - g_w) with g_w = (0, 0, -9.81).
struct ImuSample {
  std::int64_t t_ns = 0;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   ///< rad/s
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  ///< m/s^2
};

/// One exposure of one camera module, timestamped with the camera's own stamp (the exposure
/// happened at IMU time t_ns + t_d). Images are 8-bit (grey or BGR); depth is CV_16UC1 in the
/// module's depth units or CV_32FC1 in metres. Unused images are empty.
struct CameraFrame {
  int module = -1;        ///< index into RigConfig::modules
  std::int64_t t_ns = 0;  ///< camera timestamp
  cv::Mat image;          ///< left / only image
  cv::Mat image_right;    ///< stereo modules only
  cv::Mat depth;          ///< RGB-D modules only
};

}  // namespace vinsm
