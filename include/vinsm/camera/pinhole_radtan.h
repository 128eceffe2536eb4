#pragma once

#include <string>

#include <Eigen/Core>

#include "vinsm/camera/camera_model.h"

namespace vinsm {

/// Pinhole camera with OpenCV's radial-tangential ("plumb bob") distortion, the model of
/// cv::projectPoints with coefficients (k1, k2, p1, p2[, k3]):
///   x = X/Z, y = Y/Z, r^2 = x^2 + y^2, radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
///   xd = x radial + 2 p1 x y + p2 (r^2 + 2 x^2),  yd = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
///   u = fx xd + cx,  v = fy yd + cy.
/// Strong distortion folds the image: beyond the first radius where r * radial(r) stops
/// increasing (computed once, exactly, at construction) projections report kOutsideFov.
class PinholeRadtanCamera final : public CameraModel {
 public:
  /// Points with Z <= kMinDepth are kBehindCamera.
  static constexpr double kMinDepth = 1e-9;

  /// Validates `intrinsics` (model must be "pinhole-radtan" or its alias) and throws
  /// vinsm::Error prefixed by `where` when invalid.
  explicit PinholeRadtanCamera(const CameraIntrinsics& intrinsics, const std::string& where = "");

  ProjectionStatus Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                           Eigen::Matrix<double, 2, 3>* J = nullptr) const override;
  /// Newton iteration on the 2-D distortion map with its analytic Jacobian, started from the
  /// exact inverse of the radial part; converges to 1e-10 on the normalized plane or fails.
  bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const override;
  bool UnprojectToNormalized(const Eigen::Vector2d& uv, Eigen::Vector2d* xy) const override;
  std::unique_ptr<CameraModel> Clone() const override;

  /// Distorts a normalized point (x, y) -> (xd, yd); `J` receives d(xd, yd)/d(x, y).
  Eigen::Vector2d Distort(const Eigen::Vector2d& xy, Eigen::Matrix2d* J = nullptr) const;

  /// Normalized radius where the radial distortion stops being monotonic (+inf if never).
  double max_radius() const { return max_radius_; }

 private:
  double k1_ = 0.0, k2_ = 0.0, p1_ = 0.0, p2_ = 0.0, k3_ = 0.0;
  bool has_distortion_ = false;
  double max_radius_;
  double max_radius2_;
};

}  // namespace vinsm
