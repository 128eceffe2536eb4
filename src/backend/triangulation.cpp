#include "vinsm/backend/factors/triangulation.h"

#include <cmath>

#include <Eigen/Eigenvalues>

namespace vinsm::backend {
namespace {

// Relative size below which an eigenvalue counts as zero (geometry is degenerate).
constexpr double kDegenerate = 1e-12;

bool InFrontOfAll(const std::vector<BearingObservation>& observations, const Eigen::Vector3d& p_w,
                  double min_depth) {
  for (const BearingObservation& o : observations) {
    if (!((o.T_w_c.Inverse() * p_w).z() > min_depth)) return false;
  }
  return true;
}

}  // namespace

std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<BearingObservation>& observations,
                                              double min_depth) {
  if (observations.size() < 2) return std::nullopt;
  // A^T A of the stacked 2n x 4 system, accumulated without storing A.
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  for (const BearingObservation& o : observations) {
    const Pose3 T_c_w = o.T_w_c.Inverse();
    Eigen::Matrix<double, 3, 4> P;
    P.leftCols<3>() = T_c_w.R();
    P.col(3) = T_c_w.p;
    const Eigen::Matrix<double, 1, 4> row_x = o.xy.x() * P.row(2) - P.row(0);
    const Eigen::Matrix<double, 1, 4> row_y = o.xy.y() * P.row(2) - P.row(1);
    AtA.noalias() += row_x.transpose() * row_x + row_y.transpose() * row_y;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(AtA);
  const Eigen::Vector4d& ev = eig.eigenvalues();  // ascending
  if (!(ev[1] > kDegenerate * ev[3])) return std::nullopt;
  const Eigen::Vector4d X = eig.eigenvectors().col(0);
  if (!(std::abs(X[3]) > kDegenerate * X.head<3>().norm())) return std::nullopt;
  const Eigen::Vector3d p_w = X.head<3>() / X[3];
  if (!InFrontOfAll(observations, p_w, min_depth)) return std::nullopt;
  return p_w;
}

std::optional<Eigen::Vector3d> TriangulateMidpoint(
    const std::vector<BearingObservation>& observations, double min_depth) {
  if (observations.size() < 2) return std::nullopt;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const BearingObservation& o : observations) {
    const Eigen::Vector3d d = (o.T_w_c.q * Eigen::Vector3d(o.xy.x(), o.xy.y(), 1.0)).normalized();
    const Eigen::Matrix3d Ak = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += Ak;
    b += Ak * o.T_w_c.p;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  const Eigen::Vector3d& ev = eig.eigenvalues();  // ascending, in [0, n]
  if (!(ev[0] > kDegenerate * ev[2])) return std::nullopt;
  const Eigen::Vector3d p_w =
      eig.eigenvectors() * (eig.eigenvectors().transpose() * b).cwiseQuotient(ev);
  if (!InFrontOfAll(observations, p_w, min_depth)) return std::nullopt;
  return p_w;
}

std::optional<Eigen::Vector3d> TriangulateStereo(const Pose3& T_left_right,
                                                 const Eigen::Vector2d& xy_left,
                                                 const Eigen::Vector2d& xy_right,
                                                 double min_depth) {
  return TriangulateDlt({{Pose3::Identity(), xy_left}, {T_left_right, xy_right}}, min_depth);
}

}  // namespace vinsm::backend
