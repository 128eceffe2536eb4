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
/// "tum", "euroc" or "kitti".
const char* TrajectoryFormatName(TrajectoryFormat format);
/// Format from the file extension: .tum/.txt -> TUM, .csv -> EuRoC, .kitti -> KITTI.
/// Throws vinsm::Error naming the file for any other extension.
TrajectoryFormat GuessTrajectoryFormat(const std::string& path);

/// TUM: "t x y z qx qy qz qw", whitespace separated, lines starting with '#' are comments.
/// EuRoC: ground-truth CSV "t_ns, p_xyz, q_wxyz[, anything]" (header line allowed; t = t_ns / 1e9
/// exactly as evo converts it). KITTI: 12 values (3x4 row-major T_w_b) per line, no stamps:
/// t = 0-based index of the pose line (frames), so a skipped line leaves a gap instead of shifting
/// later poses. Malformed lines (wrong field count, non-numbers, non-finite values, zero
/// quaternion, non-rotation matrix) are skipped with a counted warning "trajectory_bad_line"
/// naming file:line; non-increasing stamps are kept (as evo does) but counted as
/// "trajectory_unsorted". Throws vinsm::Error when the file cannot be opened.
Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format, Diagnostics* diag);
/// KITTI poses with stamps from a times file (one stamp in seconds per line, as KITTI's
/// times.txt): pose line k gets stamp k. Throws vinsm::Error when either file cannot be opened or
/// the numbers of lines differ.
Trajectory ReadKittiTrajectory(const std::string& poses_path, const std::string& times_path,
                               Diagnostics* diag);
/// Writes TUM ("%.9f" stamps and values), EuRoC ("t_ns,p,q_wxyz" with a '#' header) or KITTI
/// (12 values per row, stamps dropped). Throws vinsm::Error when the file cannot be written.
void WriteTrajectory(const std::string& path, const Trajectory& trajectory,
                     TrajectoryFormat format);

}  // namespace vinsm
