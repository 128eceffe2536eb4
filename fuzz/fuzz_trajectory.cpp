// Fuzzes the trajectory readers. The first byte picks the format (value % 4: '0' TUM, '1' EuRoC,
// '2' KITTI, '3' KITTI with a times file); the rest is the file. For '3' the text up to the
// first NUL byte is the poses file and the rest the times file. Malformed lines are skipped with
// warnings, so every returned pose is finite with a unit quaternion; only a poses / times line
// count mismatch may throw, with a vinsm::Error naming the times file.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/core/error.h"
#include "vinsm/io/trajectory.h"

namespace {

void CheckPoses(const vinsm::Trajectory& trajectory) {
  for (const vinsm::StampedPose& s : trajectory) {
    FUZZ_CHECK(std::isfinite(s.t), "non-finite stamp");
    FUZZ_CHECK(s.T_w_b.p.allFinite() && s.T_w_b.q.coeffs().allFinite(), "non-finite pose");
    FUZZ_CHECK(std::abs(s.T_w_b.q.norm() - 1.0) < 1e-9,
               "quaternion norm " + std::to_string(s.T_w_b.q.norm()));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const vinsm::fuzz::InputFile poses_file("trajectory", ".txt");
  static const vinsm::fuzz::InputFile times_file("trajectory_times", ".txt");
  const std::string_view body = vinsm::fuzz::AsText(data + 1, size - 1);
  vinsm::Diagnostics diag;
  const int mode = data[0] % 4;
  if (mode < 3) {
    const vinsm::TrajectoryFormat format = mode == 0   ? vinsm::TrajectoryFormat::kTum
                                           : mode == 1 ? vinsm::TrajectoryFormat::kEuroc
                                                       : vinsm::TrajectoryFormat::kKitti;
    CheckPoses(vinsm::ReadTrajectory(poses_file.Write(body), format, &diag));
    return 0;
  }
  const std::size_t split = body.find('\0');
  const std::string_view poses = body.substr(0, split);
  const std::string_view times =
      split == std::string_view::npos ? std::string_view() : body.substr(split + 1);
  try {
    CheckPoses(vinsm::ReadKittiTrajectory(poses_file.Write(poses), times_file.Write(times), &diag));
  } catch (const vinsm::Error& e) {
    FUZZ_CHECK(vinsm::fuzz::NamesSource(e.what(), times_file.path()), e.what());
  }
  return 0;
}
