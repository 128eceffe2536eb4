#include "vinsm/eval/alignment.h"

#include <cassert>
#include <cmath>

#include <Eigen/SVD>

#include "vinsm/core/error.h"

namespace vinsm {
namespace {

/// Umeyama 1991: centre both point sets, SVD of the cross-covariance Sigma = U D V^T, then
/// R = U S V^T with S = diag(1, 1, -1) when det(U) det(V) < 0, c = tr(D S) / sigma_x^2,
/// t = mu_y - c R mu_x (eqs. 38-42; x = estimate, y = reference).
Sim3Transform Umeyama(const Eigen::Matrix3Xd& est, const Eigen::Matrix3Xd& ref, bool with_scale) {
  const double n = static_cast<double>(est.cols());
  const Eigen::Vector3d mean_est = est.rowwise().mean();
  const Eigen::Vector3d mean_ref = ref.rowwise().mean();
  const Eigen::Matrix3Xd est_c = est.colwise() - mean_est;
  const Eigen::Matrix3Xd ref_c = ref.colwise() - mean_ref;
  const Eigen::Matrix3d sigma = ref_c * est_c.transpose() / n;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d s = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) s.z() = -1.0;
  Sim3Transform T;
  T.R = svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
  if (with_scale) {
    const double var_est = est_c.squaredNorm() / n;
    if (!(var_est > 0.0)) {
      throw Error(
          "sim3 alignment: the associated estimate positions all coincide, scale is "
          "undefined");
    }
    T.scale = svd.singularValues().dot(s) / var_est;
  }
  T.t = mean_ref - T.scale * (T.R * mean_est);
  return T;
}

/// Rotation about z and translation minimising sum ||y_i - (R_z(yaw) x_i + t)||^2. With centred
/// points the cost is const - 2 (cos(yaw) A + sin(yaw) B), A = sum (x x' + y y'),
/// B = sum (x y' - y x'), maximised at yaw = atan2(B, A) (docs/EVALUATION.md).
Sim3Transform PosYaw(const Eigen::Matrix3Xd& est, const Eigen::Matrix3Xd& ref) {
  const Eigen::Vector3d mean_est = est.rowwise().mean();
  const Eigen::Vector3d mean_ref = ref.rowwise().mean();
  double a = 0.0;
  double b = 0.0;
  for (Eigen::Index i = 0; i < est.cols(); ++i) {
    const double x = est(0, i) - mean_est.x();
    const double y = est(1, i) - mean_est.y();
    const double xr = ref(0, i) - mean_ref.x();
    const double yr = ref(1, i) - mean_ref.y();
    a += x * xr + y * yr;
    b += x * yr - y * xr;
  }
  const double yaw = std::atan2(b, a);
  Sim3Transform T;
  T.R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.t = mean_ref - T.R * mean_est;
  return T;
}

}  // namespace

AlignmentType ParseAlignmentType(const std::string& name) {
  if (name == "none") return AlignmentType::kNone;
  if (name == "se3") return AlignmentType::kSe3;
  if (name == "sim3") return AlignmentType::kSim3;
  if (name == "posyaw") return AlignmentType::kPosYaw;
  throw Error("unknown alignment '" + name + "': expected se3, sim3, posyaw or none");
}

const char* AlignmentTypeName(AlignmentType type) {
  switch (type) {
    case AlignmentType::kNone:
      return "none";
    case AlignmentType::kSe3:
      return "se3";
    case AlignmentType::kSim3:
      return "sim3";
    case AlignmentType::kPosYaw:
      return "posyaw";
  }
  return "unknown";
}

Sim3Transform ComputeAlignment(AlignmentType type, const Eigen::Matrix3Xd& est,
                               const Eigen::Matrix3Xd& ref) {
  assert(est.cols() == ref.cols());
  if (type == AlignmentType::kNone) return Sim3Transform{};
  if (est.cols() == 0) throw Error("alignment: no associated positions to align");
  switch (type) {
    case AlignmentType::kSe3:
      return Umeyama(est, ref, false);
    case AlignmentType::kSim3:
      return Umeyama(est, ref, true);
    case AlignmentType::kPosYaw:
      return PosYaw(est, ref);
    case AlignmentType::kNone:
      break;
  }
  return Sim3Transform{};
}

void TransformTrajectory(const Sim3Transform& T, Trajectory* trajectory) {
  const Eigen::Quaterniond q_align(T.R);
  for (StampedPose& pose : *trajectory) {
    pose.T_w_b = Pose3(q_align * pose.T_w_b.q, T * pose.T_w_b.p);
  }
}

}  // namespace vinsm
