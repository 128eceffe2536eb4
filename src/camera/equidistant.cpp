#include "vinsm/camera/equidistant.h"

#include <cassert>
#include <cmath>
#include <limits>

#include "odd_polynomial.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
// Below this angle the distortion and the curvature of atan are O(theta^2) < 1e-14 relative.
constexpr double kSmallTheta = 1e-7;

camera_internal::OddPolynomial ThetaPolynomial(const double k[4]) {
  camera_internal::OddPolynomial poly;
  poly.c = {k[0], k[1], k[2], k[3]};
  return poly;
}

}  // namespace

EquidistantCamera::EquidistantCamera(const CameraIntrinsics& intrinsics, const std::string& where,
                                     double max_theta_cap)
    : CameraModel(intrinsics) {
  const std::string prefix = where.empty() ? std::string("camera intrinsics") : where;
  ValidateCameraIntrinsics(intrinsics_, where);
  if (CanonicalCameraModelName(intrinsics_.model) != "equidistant") {
    throw Error(prefix + ": model: expected equidistant for a fisheye camera, got '" +
                intrinsics_.model + "'");
  }
  if (!(max_theta_cap > 0.0 && max_theta_cap <= kPi)) {
    throw Error(prefix + ": max_theta: expected an angle in (0, pi], got " +
                std::to_string(max_theta_cap));
  }
  intrinsics_.model = "equidistant";
  for (std::size_t i = 0; i < intrinsics_.distortion.size(); ++i) k_[i] = intrinsics_.distortion[i];
  const double fold = ThetaPolynomial(k_).FirstStationaryPoint(max_theta_cap);
  limited_by_distortion_ = fold < max_theta_cap;
  max_theta_ = limited_by_distortion_ ? fold : max_theta_cap;
}

ProjectionStatus EquidistantCamera::Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                                            Eigen::Matrix<double, 2, 3>* J) const {
  assert(uv != nullptr);
  const double X = p_c.x(), Y = p_c.y(), Z = p_c.z();
  const double rho2 = X * X + Y * Y;
  const double n2 = rho2 + Z * Z;
  if (!p_c.allFinite() || !(n2 > 0.0) || !std::isfinite(n2)) {
    uv->setConstant(kNaN);
    return ProjectionStatus::kBehindCamera;
  }
  const double rho = std::sqrt(rho2);
  const double theta = std::atan2(rho, Z);
  if (theta >= max_theta_) {
    uv->setConstant(kNaN);
    return limited_by_distortion_ ? ProjectionStatus::kOutsideFov : ProjectionStatus::kBehindCamera;
  }
  const double fx = intrinsics_.fx, fy = intrinsics_.fy;
  if (theta < kSmallTheta) {
    // On the axis theta_d / rho -> 1 / Z; the distortion enters only at O(theta^2).
    const double inv_z = 1.0 / Z;
    *uv << fx * X * inv_z + intrinsics_.cx, fy * Y * inv_z + intrinsics_.cy;
    if (J != nullptr) {
      *J << fx * inv_z, 0.0, -fx * X * inv_z * inv_z, 0.0, fy * inv_z, -fy * Y * inv_z * inv_z;
    }
    return ImageStatus(*uv);
  }
  const auto poly = ThetaPolynomial(k_);
  const double theta_d = poly.Eval(theta);
  const double s = theta_d / rho;  // (xd, yd) = s (X, Y)
  *uv << fx * s * X + intrinsics_.cx, fy * s * Y + intrinsics_.cy;
  if (J != nullptr) {
    // d theta / d(X, Y, Z) = (Z X / (rho n^2), Z Y / (rho n^2), -rho / n^2), so
    // d s / d(X, Y) = g (X, Y) with g = (theta_d' Z / n^2 - s) / rho^2 and
    // d s / d Z = -theta_d' / n^2. The cancellation in g is harmless: it is multiplied by
    // X^2, XY or Y^2 <= rho^2.
    const double dtheta_d = poly.Derivative(theta);
    const double g = (dtheta_d * Z / n2 - s) / rho2;
    const double sz = -dtheta_d / n2;
    *J << fx * (s + g * X * X), fx * g * X * Y, fx * sz * X,  //
        fy * g * X * Y, fy * (s + g * Y * Y), fy * sz * Y;
  }
  return ImageStatus(*uv);
}

bool EquidistantCamera::Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const {
  assert(bearing != nullptr);
  const Eigen::Vector2d d((uv.x() - intrinsics_.cx) / intrinsics_.fx,
                          (uv.y() - intrinsics_.cy) / intrinsics_.fy);
  if (!d.allFinite()) return false;
  const double theta_d = d.norm();
  if (theta_d == 0.0) {
    *bearing = Eigen::Vector3d::UnitZ();
    return true;
  }
  double theta = 0.0;
  if (!ThetaPolynomial(k_).Invert(theta_d, max_theta_, 0.0, &theta) || !(theta < max_theta_)) {
    return false;
  }
  const double scale = std::sin(theta) / theta_d;
  *bearing << scale * d.x(), scale * d.y(), std::cos(theta);
  return true;
}

std::unique_ptr<CameraModel> EquidistantCamera::Clone() const {
  return std::make_unique<EquidistantCamera>(*this);
}

}  // namespace vinsm
