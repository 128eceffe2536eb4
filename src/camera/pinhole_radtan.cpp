#include "vinsm/camera/pinhole_radtan.h"

#include <cassert>
#include <cmath>
#include <limits>

#include "odd_polynomial.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMaxNewtonIterations = 20;
// Newton stops once the residual is at round-off level; success needs the documented 1e-10.
constexpr double kResidualTight = 1e-14;
constexpr double kResidualAccept = 1e-10;

camera_internal::OddPolynomial RadialPolynomial(double k1, double k2, double k3) {
  camera_internal::OddPolynomial poly;
  poly.c = {k1, k2, k3, 0.0};
  return poly;
}

}  // namespace

PinholeRadtanCamera::PinholeRadtanCamera(const CameraIntrinsics& intrinsics,
                                         const std::string& where)
    : CameraModel(intrinsics) {
  ValidateCameraIntrinsics(intrinsics_, where);
  if (CanonicalCameraModelName(intrinsics_.model) != "pinhole-radtan") {
    throw Error((where.empty() ? std::string("camera intrinsics") : where) +
                ": model: expected pinhole-radtan for a pinhole camera, got '" + intrinsics_.model +
                "'");
  }
  intrinsics_.model = "pinhole-radtan";
  const std::vector<double>& d = intrinsics_.distortion;
  if (d.size() >= 4) {
    k1_ = d[0];
    k2_ = d[1];
    p1_ = d[2];
    p2_ = d[3];
  }
  if (d.size() == 5) k3_ = d[4];
  has_distortion_ = k1_ != 0.0 || k2_ != 0.0 || p1_ != 0.0 || p2_ != 0.0 || k3_ != 0.0;
  max_radius_ =
      RadialPolynomial(k1_, k2_, k3_).FirstStationaryPoint(std::numeric_limits<double>::infinity());
  max_radius2_ = max_radius_ * max_radius_;
}

Eigen::Vector2d PinholeRadtanCamera::Distort(const Eigen::Vector2d& xy, Eigen::Matrix2d* J) const {
  const double x = xy.x(), y = xy.y();
  const double x2 = x * x, y2 = y * y, xy1 = x * y, r2 = x2 + y2;
  const double radial = 1.0 + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
  if (J != nullptr) {
    // d(radial)/dx = dradial * x, d(radial)/dy = dradial * y.
    const double dradial = 2.0 * k1_ + r2 * (4.0 * k2_ + 6.0 * k3_ * r2);
    (*J)(0, 0) = radial + dradial * x2 + 2.0 * p1_ * y + 6.0 * p2_ * x;
    (*J)(0, 1) = dradial * xy1 + 2.0 * p1_ * x + 2.0 * p2_ * y;
    (*J)(1, 0) = (*J)(0, 1);
    (*J)(1, 1) = radial + dradial * y2 + 6.0 * p1_ * y + 2.0 * p2_ * x;
  }
  return {x * radial + 2.0 * p1_ * xy1 + p2_ * (r2 + 2.0 * x2),
          y * radial + p1_ * (r2 + 2.0 * y2) + 2.0 * p2_ * xy1};
}

ProjectionStatus PinholeRadtanCamera::Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                                              Eigen::Matrix<double, 2, 3>* J) const {
  assert(uv != nullptr);
  if (!p_c.allFinite() || !(p_c.z() > kMinDepth)) {
    uv->setConstant(kNaN);
    return ProjectionStatus::kBehindCamera;
  }
  const double inv_z = 1.0 / p_c.z();
  const Eigen::Vector2d xy = p_c.head<2>() * inv_z;
  const double r2 = xy.squaredNorm();
  if (!std::isfinite(r2) || r2 >= max_radius2_) {
    uv->setConstant(kNaN);
    return ProjectionStatus::kOutsideFov;
  }
  const double fx = intrinsics_.fx, fy = intrinsics_.fy;
  Eigen::Matrix2d Jd;
  const Eigen::Vector2d d = Distort(xy, J != nullptr ? &Jd : nullptr);
  *uv << fx * d.x() + intrinsics_.cx, fy * d.y() + intrinsics_.cy;
  if (!uv->allFinite()) {
    uv->setConstant(kNaN);
    return ProjectionStatus::kOutsideFov;
  }
  if (J != nullptr) {
    // d(uv)/d(p_c) = K * d(xd)/d(xy) * d(xy)/d(p_c), d(xy)/d(p_c) = [I/z, -xy/z].
    J->col(0) << fx * Jd(0, 0) * inv_z, fy * Jd(1, 0) * inv_z;
    J->col(1) << fx * Jd(0, 1) * inv_z, fy * Jd(1, 1) * inv_z;
    J->col(2) = -(J->col(0) * xy.x() + J->col(1) * xy.y());
  }
  return ImageStatus(*uv);
}

bool PinholeRadtanCamera::UnprojectToNormalized(const Eigen::Vector2d& uv,
                                                Eigen::Vector2d* xy) const {
  assert(xy != nullptr);
  const Eigen::Vector2d target((uv.x() - intrinsics_.cx) / intrinsics_.fx,
                               (uv.y() - intrinsics_.cy) / intrinsics_.fy);
  if (!target.allFinite()) return false;
  if (!has_distortion_) {
    *xy = target;
    return true;
  }
  // Start from the inverse of the radial part along the pixel's direction (to 1e-7, the 2-D
  // Newton below squares the error per step); tangential terms are small, so a few steps do.
  const double rd = target.norm();
  double r = 0.0;
  if (!RadialPolynomial(k1_, k2_, k3_).Invert(rd, max_radius_, 1e-7, &r)) {
    if (!std::isfinite(max_radius_)) return false;
    r = max_radius_ * (1.0 - 1e-9);  // radially beyond the fold; tangential terms may save it
  }
  Eigen::Vector2d x = rd > 0.0 ? Eigen::Vector2d(target * (r / rd)) : target;

  Eigen::Matrix2d J;
  double residual = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kMaxNewtonIterations; ++i) {
    const Eigen::Vector2d f = Distort(x, &J) - target;
    residual = f.norm();
    if (residual <= kResidualTight * (1.0 + rd)) break;
    const double det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
    if (!(std::abs(det) > 1e-12)) return false;
    x.x() -= (J(1, 1) * f.x() - J(0, 1) * f.y()) / det;
    x.y() -= (J(0, 0) * f.y() - J(1, 0) * f.x()) / det;
    if (!x.allFinite()) return false;
    if (i + 1 == kMaxNewtonIterations) residual = (Distort(x) - target).norm();
  }
  if (!(residual <= kResidualAccept) || !(x.squaredNorm() < max_radius2_)) return false;
  *xy = x;
  return true;
}

bool PinholeRadtanCamera::Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const {
  assert(bearing != nullptr);
  Eigen::Vector2d xy;
  if (!UnprojectToNormalized(uv, &xy)) return false;
  *bearing = Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
  return true;
}

std::unique_ptr<CameraModel> PinholeRadtanCamera::Clone() const {
  return std::make_unique<PinholeRadtanCamera>(*this);
}

}  // namespace vinsm
