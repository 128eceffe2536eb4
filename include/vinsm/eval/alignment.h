#pragma once

#include <string>

#include <Eigen/Core>

#include "vinsm/io/trajectory.h"

namespace vinsm {

/// Which transform maps the estimate onto the reference before computing errors.
enum class AlignmentType {
  kNone,    ///< identity
  kSe3,     ///< rotation + translation (Umeyama 1991 without scale; evo --align)
  kSim3,    ///< rotation + translation + scale (Umeyama 1991; evo --align --correct_scale)
  kPosYaw,  ///< translation + rotation about world z only: the 4 DoF a VIO cannot observe
};
/// Parses "none", "se3", "sim3", "posyaw"; throws vinsm::Error otherwise.
AlignmentType ParseAlignmentType(const std::string& name);
const char* AlignmentTypeName(AlignmentType type);

/// Similarity p' = scale * R * p + t (scale = 1 for rigid alignments).
struct Sim3Transform {
  double scale = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return scale * (R * p) + t; }
};

/// Least-squares transform minimising sum_i ||ref_i - T * est_i||^2 over the column pairs.
/// se3/sim3: Umeyama, "Least-squares estimation of transformation parameters between two point
/// patterns", PAMI 1991, eqs. 38-42 (reflection fixed by S = diag(1, 1, -1)). posyaw: closed form
/// yaw = atan2(sum (x_i y'_i - y_i x'_i), sum (x_i x'_i + y_i y'_i)) over centred estimate (x, y)
/// and reference (x', y') coordinates, t = mean_ref - R_z mean_est (docs/EVALUATION.md).
/// Throws vinsm::Error when there are no points, or for sim3 when the estimate points coincide.
Sim3Transform ComputeAlignment(AlignmentType type, const Eigen::Matrix3Xd& est,
                               const Eigen::Matrix3Xd& ref);

/// Applies T to a trajectory: p' = s R p + t, q' = R q (as evo's align: scale, then transform).
void TransformTrajectory(const Sim3Transform& T, Trajectory* trajectory);

}  // namespace vinsm
