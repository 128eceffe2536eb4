#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vinsm/core/diagnostics.h"
#include "vinsm/core/geometry.h"

namespace vinsm {

/// A stamped pose T_w_b (body = IMU frame unless said otherwise).
struct StampedPose {
  double t = 0.0;  ///< seconds
  Pose3 T_w_b;
};

using Trajectory = std::vector<StampedPose>;

enum class TrajectoryFormat { kTum, kEuroc, kKitti };
/// Parses "tum", "euroc", "kitti"; throws vinsm::Error otherwise.
TrajectoryFormat ParseTrajectoryFormat(const std::string& name);

/// TUM: "t x y z qx qy qz qw" (comments '#'). EuRoC: ground-truth CSV (t_ns, p, q_wxyz, ...).
/// KITTI: 12 values (3x4 row-major) per line, no stamps: t = line index (frames).
/// Malformed lines are skipped with a counted warning naming file and line. Throws vinsm::Error
/// when the file cannot be opened.
Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format, Diagnostics* diag);
/// Writes TUM with %.9f stamps, or KITTI rows.
void WriteTrajectory(const std::string& path, const Trajectory& trajectory,
                     TrajectoryFormat format);

}  // namespace vinsm
