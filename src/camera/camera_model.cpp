#include "vinsm/camera/camera_model.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "vinsm/camera/equidistant.h"
#include "vinsm/camera/pinhole_radtan.h"
#include "vinsm/core/error.h"

namespace vinsm {
namespace {

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw Error((where.empty() ? std::string("camera intrinsics") : where) + ": " + what);
}

std::string Num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

}  // namespace

const char* ToString(ProjectionStatus s) {
  switch (s) {
    case ProjectionStatus::kOk:
      return "ok";
    case ProjectionStatus::kBehindCamera:
      return "behind_camera";
    case ProjectionStatus::kOutsideFov:
      return "outside_fov";
    case ProjectionStatus::kOutsideImage:
      return "outside_image";
  }
  return "unknown";
}

std::string CanonicalCameraModelName(const std::string& name) {
  if (name == "pinhole-radtan" || name == "pinhole") return "pinhole-radtan";
  if (name == "equidistant" || name == "fisheye" || name == "kannala-brandt") return "equidistant";
  return "";
}

void ValidateCameraIntrinsics(const CameraIntrinsics& in, const std::string& where) {
  const std::string model = CanonicalCameraModelName(in.model);
  if (model.empty()) {
    Fail(where, "model: unknown camera model '" + in.model +
                    "' (expected pinhole-radtan, pinhole, equidistant, fisheye or "
                    "kannala-brandt)");
  }
  const std::size_t n = in.distortion.size();
  if (model == "pinhole-radtan" && n != 0 && n != 4 && n != 5) {
    Fail(where, "distortion: expected 0, 4 or 5 coefficients (k1, k2, p1, p2[, k3]) for model '" +
                    in.model + "', got " + std::to_string(n));
  }
  if (model == "equidistant" && n != 0 && n != 4) {
    Fail(where, "distortion: expected 0 or 4 coefficients (k1, k2, k3, k4) for model '" + in.model +
                    "', got " + std::to_string(n));
  }
  if (in.width <= 0 || in.height <= 0) {
    Fail(where, "resolution: expected a positive width and height, got " +
                    std::to_string(in.width) + "x" + std::to_string(in.height));
  }
  const std::pair<const char*, double> values[] = {
      {"fx", in.fx}, {"fy", in.fy}, {"cx", in.cx}, {"cy", in.cy}};
  for (const auto& [key, v] : values) {
    if (!std::isfinite(v))
      Fail(where, std::string(key) + ": expected a finite value, got " + Num(v));
  }
  if (in.fx <= 0.0 || in.fy <= 0.0) {
    Fail(where, "fx, fy: expected positive focal lengths, got " + Num(in.fx) + ", " + Num(in.fy));
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(in.distortion[i])) {
      Fail(where, "distortion[" + std::to_string(i) + "]: expected a finite value, got " +
                      Num(in.distortion[i]));
    }
  }
}

bool CameraModel::UnprojectToNormalized(const Eigen::Vector2d& uv, Eigen::Vector2d* xy) const {
  Eigen::Vector3d f;
  if (!Unproject(uv, &f) || !(f.z() > 0.0)) return false;
  *xy = f.head<2>() / f.z();
  return true;
}

void CameraModel::UnprojectToNormalizedBatch(const std::vector<cv::Point2f>& uv,
                                             std::vector<Eigen::Vector2d>* xy,
                                             std::vector<std::uint8_t>* ok) const {
  xy->resize(uv.size());
  ok->resize(uv.size());
  const Eigen::Vector2d nan = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < uv.size(); ++i) {
    const bool good = UnprojectToNormalized(Eigen::Vector2d(uv[i].x, uv[i].y), &(*xy)[i]);
    (*ok)[i] = good ? 1 : 0;
    if (!good) (*xy)[i] = nan;
  }
}

std::unique_ptr<CameraModel> MakeCameraModel(const CameraIntrinsics& intrinsics,
                                             const std::string& where) {
  ValidateCameraIntrinsics(intrinsics, where);
  if (CanonicalCameraModelName(intrinsics.model) == "equidistant") {
    return std::make_unique<EquidistantCamera>(intrinsics, where);
  }
  return std::make_unique<PinholeRadtanCamera>(intrinsics, where);
}

}  // namespace vinsm
