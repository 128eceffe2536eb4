#pragma once

#include <string>

#include <Eigen/Core>

#include "vinsm/camera/camera_model.h"

namespace vinsm {

/// Equidistant / Kannala-Brandt fisheye model (Kannala & Brandt, PAMI 2006, eq. 6, with four
/// coefficients), identical to cv::fisheye::projectPoints for points in front of the camera:
///   theta = angle between the ray and the optical axis (atan2(|XY|, Z), so Z <= 0 is allowed)
///   theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
///   (xd, yd) = theta_d (X, Y) / |XY|,  u = fx xd + cx,  v = fy yd + cy.
/// Valid for theta < max_theta(): the smaller of the first angle where theta_d stops increasing
/// (beyond: kOutsideFov) and a cap just under pi (beyond: kBehindCamera), where all rays of
/// the image circle theta_d(pi) would meet.
class EquidistantCamera final : public CameraModel {
 public:
  /// Default cap on the incidence angle (rad), 0.01 rad short of the backward optical axis.
  static constexpr double kDefaultMaxTheta = 3.14159265358979323846 - 0.01;

  /// Validates `intrinsics` (model must be "equidistant" or an alias) and `max_theta_cap`
  /// (in (0, pi]); throws vinsm::Error prefixed by `where` when invalid.
  explicit EquidistantCamera(const CameraIntrinsics& intrinsics, const std::string& where = "",
                             double max_theta_cap = kDefaultMaxTheta);

  /// Analytic Jacobian; within 1e-7 rad of the optical axis the exact limit (the undistorted
  /// pinhole Jacobian, error O(theta^2)) is used so the axis itself is well defined.
  ProjectionStatus Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                           Eigen::Matrix<double, 2, 3>* J = nullptr) const override;
  /// Safeguarded Newton on theta_d(theta) = |(xd, yd)| over [0, max_theta()].
  bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const override;
  std::unique_ptr<CameraModel> Clone() const override;

  /// Largest valid incidence angle (exclusive), rad.
  double max_theta() const { return max_theta_; }
  /// True when max_theta() is set by the distortion's fold rather than by the cap.
  bool fov_limited_by_distortion() const { return limited_by_distortion_; }

 private:
  double k_[4] = {0.0, 0.0, 0.0, 0.0};
  double max_theta_;
  bool limited_by_distortion_;
};

}  // namespace vinsm
