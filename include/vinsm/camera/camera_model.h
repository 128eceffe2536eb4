#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace vinsm {

/// Intrinsic calibration of one image sensor, as stored in rig.yaml.
/// `model` is "pinhole-radtan" (distortion k1, k2, p1, p2[, k3]) or "equidistant"
/// (Kannala-Brandt, k1..k4), matching OpenCV's `projectPoints` and `fisheye::projectPoints`.
struct CameraIntrinsics {
  std::string model = "pinhole-radtan";
  int width = 0;
  int height = 0;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  std::vector<double> distortion;  ///< model-specific coefficients, may be empty (no distortion)
};

/// Outcome of a projection; anything but kOk means the pixel output is not meaningful.
enum class ProjectionStatus {
  kOk,
  kBehindCamera,   ///< z <= min depth (pinhole) or angle beyond the model's valid range
  kOutsideFov,     ///< distortion polynomial outside its monotonic (invertible) range
  kOutsideImage,   ///< projected, but not inside [-0.5, w-0.5) x [-0.5, h-0.5)
};

const char* ToString(ProjectionStatus s);

/// A central camera model. Pixel convention is OpenCV's: integer (u, v) is a pixel centre.
class CameraModel {
 public:
  virtual ~CameraModel() = default;

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }

  /// Projects a point in the camera frame to pixels. When `J` is given it receives d(uv)/d(p_c).
  /// Returns kOutsideImage (with a valid uv) when the pixel falls outside the image.
  virtual ProjectionStatus Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                                   Eigen::Matrix<double, 2, 3>* J = nullptr) const = 0;

  /// Unprojects a pixel to a unit-norm bearing in the camera frame. Returns false when the
  /// pixel cannot be undistorted (iteration did not converge / outside the valid range).
  virtual bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const = 0;

  /// Unprojects to the normalized image plane (x/z, y/z). False for bearings with z <= 0.
  bool UnprojectToNormalized(const Eigen::Vector2d& uv, Eigen::Vector2d* xy) const;

  /// Focal length in pixels used to convert pixel thresholds to angles (mean of fx, fy).
  double MeanFocal() const { return 0.5 * (intrinsics_.fx + intrinsics_.fy); }

  virtual std::unique_ptr<CameraModel> Clone() const = 0;

 protected:
  explicit CameraModel(CameraIntrinsics intrinsics) : intrinsics_(std::move(intrinsics)) {}
  CameraIntrinsics intrinsics_;
};

/// Builds the model named by `intrinsics.model`. Throws vinsm::Error for an unknown model or a
/// wrong number of distortion coefficients; `where` prefixes the message (e.g. "rig.yaml:
/// modules[0].cam0").
std::unique_ptr<CameraModel> MakeCameraModel(const CameraIntrinsics& intrinsics,
                                             const std::string& where = "");

}  // namespace vinsm
