#include "vinsm/imu/imu_factor.h"

#include "vinsm/core/pose_block.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm {

ImuFactor::ImuFactor(const Preintegration& preintegration)
    : preintegration_(preintegration), sqrt_information_(preintegration.SqrtInformation()) {}

ImuState ImuFactor::StateFromBlocks(const double* pose, const double* speed_bias) {
  ImuState s;
  s.p = BlockPosition(pose);
  s.q = BlockRotation(pose).normalized();
  s.v = Eigen::Map<const Eigen::Vector3d>(speed_bias);
  s.ba = Eigen::Map<const Eigen::Vector3d>(speed_bias + 3);
  s.bg = Eigen::Map<const Eigen::Vector3d>(speed_bias + 6);
  return s;
}

bool ImuFactor::Evaluate(double const* const* parameters, double* residuals,
                         double** jacobians) const {
  const ImuState si = StateFromBlocks(parameters[0], parameters[1]);
  const ImuState sj = StateFromBlocks(parameters[2], parameters[3]);
  Eigen::Map<Vector15d> r(residuals);
  if (jacobians == nullptr) {
    r = sqrt_information_ * preintegration_.Evaluate(si, sj);
    return true;
  }
  ImuResidualJacobians J;
  r = sqrt_information_ * preintegration_.Evaluate(si, sj, &J);
  if (jacobians[0] != nullptr) {
    const Eigen::Matrix<double, 15, 6> weighted = sqrt_information_ * J.pose_i;
    PoseManifold::AmbientFromTangentJacobian<15>(weighted, si.q, jacobians[0]);
  }
  if (jacobians[1] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 15, 9, Eigen::RowMajor>> out(jacobians[1]);
    out = sqrt_information_ * J.speed_bias_i;
  }
  if (jacobians[2] != nullptr) {
    const Eigen::Matrix<double, 15, 6> weighted = sqrt_information_ * J.pose_j;
    PoseManifold::AmbientFromTangentJacobian<15>(weighted, sj.q, jacobians[2]);
  }
  if (jacobians[3] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 15, 9, Eigen::RowMajor>> out(jacobians[3]);
    out = sqrt_information_ * J.speed_bias_j;
  }
  return true;
}

}  // namespace vinsm
