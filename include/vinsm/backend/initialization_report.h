#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vinsm::backend {

/// What the initializer measured while the estimator was not initialized, per camera that
/// initialization was tried with (docs/BACKEND.md, "Initialization"): enough to tell a
/// calibration or time-offset problem (the alignment's checks fail with ample motion and
/// features) from too little motion (small parallax or IMU excitation) or too few features.
struct InitializationReport {
  struct Camera {
    int module = -1;
    std::string id;
    int attempts = 0;  ///< attempts with this camera's frames (one per processed frame)
    /// Most features seen in both the first and the last frame of an attempt.
    int best_features = 0;
    /// Largest mean parallax angle of those features between an attempt's first and last
    /// frame (deg).
    double best_parallax_deg = 0.0;
    /// Largest IMU excitation over an attempt's frames: RMS deviation of the specific force
    /// from its mean (m/s^2); near 0 at rest or at constant velocity.
    double best_accel_excitation = 0.0;
    /// The check that rejected the attempt that got furthest (the latest of those reaching
    /// the same check): "frames", "pnp", "sfm", "alignment" (gyro bias / gravity / velocities /
    /// scale), "consistency" (two successive monocular alignments disagree); empty if none.
    std::string rejected_by;
    std::string reason;  ///< that check's message
  };
  std::vector<Camera> cameras;  ///< in module order, only those tried
  /// Static path (docs/BACKEND.md, "Rest"): attempts, and why the latest found no rest.
  int static_attempts = 0;
  std::string static_reason;
  /// The latest successful initialization: "static" or "dynamic" (empty if none), the state
  /// time of its newest frame and the cameras that initialized it (static: those that saw the
  /// features stand still).
  std::string path;
  std::int64_t t_ns = 0;
  std::vector<std::string> initialized_by;

  /// One line per camera, e.g. for the error when a run never initializes.
  std::string Describe() const;
};

}  // namespace vinsm::backend
