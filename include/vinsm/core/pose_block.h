#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/core/geometry.h"

namespace vinsm {

/// The pose parameter block [p (3), q (4, Eigen order x y z w)] in which the estimator stores
/// T_w_b and T_imu_cam and every factor and the PoseManifold read them
/// (docs/BACKEND_FACTORS.md). The views map the block in place (no copy).
inline constexpr int kPoseBlockSize = 7;

inline Eigen::Map<const Eigen::Vector3d> BlockPosition(const double* block) {
  return Eigen::Map<const Eigen::Vector3d>(block);
}
inline Eigen::Map<Eigen::Vector3d> BlockPosition(double* block) {
  return Eigen::Map<Eigen::Vector3d>(block);
}
inline Eigen::Map<const Eigen::Quaterniond> BlockRotation(const double* block) {
  return Eigen::Map<const Eigen::Quaterniond>(block + 3);
}
inline Eigen::Map<Eigen::Quaterniond> BlockRotation(double* block) {
  return Eigen::Map<Eigen::Quaterniond>(block + 3);
}

/// The block as a Pose3 (its quaternion normalized).
inline Pose3 ReadPoseBlock(const double* block) {
  return Pose3(BlockRotation(block), BlockPosition(block));
}
inline void WritePoseBlock(const Pose3& T, double* block) {
  BlockPosition(block) = T.p;
  BlockRotation(block) = T.q;
}

}  // namespace vinsm
