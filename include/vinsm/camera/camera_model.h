#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

namespace vinsm {

/// Intrinsic calibration of one image sensor, as stored in rig.yaml.
/// `model` is "pinhole-radtan" (distortion k1, k2, p1, p2[, k3]) or "equidistant"
/// (Kannala-Brandt, k1..k4), matching OpenCV's `projectPoints` and `fisheye::projectPoints`.
/// Aliases: "pinhole" = "pinhole-radtan"; "fisheye", "kannala-brandt" = "equidistant".
struct CameraIntrinsics {
  std::string model = "pinhole-radtan";
  int width = 0;
  int height = 0;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  std::vector<double> distortion;  ///< model-specific coefficients, may be empty (no distortion)
};

/// Outcome of a projection; anything but kOk and kOutsideImage means the pixel output is not
/// meaningful (it is set to NaN).
enum class ProjectionStatus {
  kOk,
  kBehindCamera,  ///< z <= min depth (pinhole) or angle beyond the model's valid range; also
                  ///< non-finite input points
  kOutsideFov,    ///< distortion polynomial outside its monotonic (invertible) range
  kOutsideImage,  ///< projected, but not inside [-0.5, w-0.5) x [-0.5, h-0.5)
};

const char* ToString(ProjectionStatus s);

/// "pinhole-radtan" or "equidistant" for a known model name or alias, "" otherwise.
std::string CanonicalCameraModelName(const std::string& name);

/// Checks a calibration: known model, coefficient count (pinhole-radtan: 0, 4 or 5; equidistant:
/// 0 or 4), positive focal lengths and image size, finite values. Throws vinsm::Error whose
/// message starts with `where` (e.g. "rig.yaml: modules[0].cam0") and names the bad field.
void ValidateCameraIntrinsics(const CameraIntrinsics& intrinsics, const std::string& where);

/// A central camera model. Pixel convention is OpenCV's: integer (u, v) is a pixel centre.
/// Models are immutable after construction and safe to share between threads.
class CameraModel {
 public:
  virtual ~CameraModel() = default;

  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }

  /// Projects a point in the camera frame to pixels. When `J` is given it receives d(uv)/d(p_c)
  /// (for kOk and kOutsideImage only). Returns kOutsideImage (with a valid uv) when the pixel
  /// falls outside the image; for the other failures uv is set to NaN.
  virtual ProjectionStatus Project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                                   Eigen::Matrix<double, 2, 3>* J = nullptr) const = 0;

  /// Unprojects a pixel to a unit-norm bearing in the camera frame. Returns false when the
  /// pixel cannot be undistorted (iteration did not converge / outside the valid range).
  virtual bool Unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const = 0;

  /// Unprojects to the normalized image plane (x/z, y/z). False for bearings with z <= 0.
  /// Models whose inverse lives on that plane (pinhole) override it to skip the bearing.
  virtual bool UnprojectToNormalized(const Eigen::Vector2d& uv, Eigen::Vector2d* xy) const;

  /// Front-end fast path: UnprojectToNormalized for many pixels. `xy` and `ok` are resized to
  /// uv.size() (their capacity is reused); failed entries get ok = 0 and a NaN xy.
  void UnprojectToNormalizedBatch(const std::vector<cv::Point2f>& uv,
                                  std::vector<Eigen::Vector2d>* xy,
                                  std::vector<std::uint8_t>* ok) const;

  /// True when uv lies in [-0.5, w-0.5) x [-0.5, h-0.5).
  bool IsInImage(const Eigen::Vector2d& uv) const {
    return uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < intrinsics_.width - 0.5 &&
           uv.y() < intrinsics_.height - 0.5;
  }

  /// Focal length in pixels used to convert pixel thresholds to angles (mean of fx, fy).
  double MeanFocal() const { return 0.5 * (intrinsics_.fx + intrinsics_.fy); }

  virtual std::unique_ptr<CameraModel> Clone() const = 0;

 protected:
  explicit CameraModel(CameraIntrinsics intrinsics) : intrinsics_(std::move(intrinsics)) {}
  /// kOk or kOutsideImage for a finite projected pixel.
  ProjectionStatus ImageStatus(const Eigen::Vector2d& uv) const {
    return IsInImage(uv) ? ProjectionStatus::kOk : ProjectionStatus::kOutsideImage;
  }
  CameraIntrinsics intrinsics_;
};

/// Builds the model named by `intrinsics.model` (PinholeRadtanCamera or EquidistantCamera).
/// Throws vinsm::Error (see ValidateCameraIntrinsics) for an unknown model, a wrong number of
/// distortion coefficients or invalid values; `where` prefixes the message (e.g. "rig.yaml:
/// modules[0].cam0").
std::unique_ptr<CameraModel> MakeCameraModel(const CameraIntrinsics& intrinsics,
                                             const std::string& where = "");

}  // namespace vinsm
