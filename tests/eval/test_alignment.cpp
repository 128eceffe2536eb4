#include <gtest/gtest.h>

#include <random>

#include "eval_test_util.h"
#include "vinsm/core/error.h"
#include "vinsm/eval/alignment.h"

namespace vinsm {
namespace {

Eigen::Matrix3Xd RandomPoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = Eigen::Vector3d(3 * g(rng), 2 * g(rng), 0.5 * g(rng));
  return p;
}

Eigen::Matrix3Xd Apply(const Sim3Transform& T, const Eigen::Matrix3Xd& p) {
  Eigen::Matrix3Xd out(3, p.cols());
  for (Eigen::Index i = 0; i < p.cols(); ++i) out.col(i) = T * Eigen::Vector3d(p.col(i));
  return out;
}

double Cost(const Sim3Transform& T, const Eigen::Matrix3Xd& est, const Eigen::Matrix3Xd& ref) {
  return (ref - Apply(T, est)).squaredNorm();
}

Sim3Transform Inverse(const Sim3Transform& T) {
  Sim3Transform inv;
  inv.scale = 1.0 / T.scale;
  inv.R = T.R.transpose();
  inv.t = -(inv.scale * (inv.R * T.t));
  return inv;
}

Sim3Transform Known(double scale, const Eigen::Vector3d& rotvec, const Eigen::Vector3d& t) {
  Sim3Transform T;
  T.scale = scale;
  T.R = ExpSO3(rotvec).toRotationMatrix();
  T.t = t;
  return T;
}

TEST(Alignment, NamesRoundTrip) {
  for (auto a :
       {AlignmentType::kNone, AlignmentType::kSe3, AlignmentType::kSim3, AlignmentType::kPosYaw}) {
    EXPECT_EQ(ParseAlignmentType(AlignmentTypeName(a)), a);
  }
  EXPECT_THROW(ParseAlignmentType("4dof"), Error);
}

TEST(Alignment, RecoversKnownSim3Se3AndYawTransforms) {
  const Eigen::Matrix3Xd ref = RandomPoints(200, 1);
  struct Case {
    AlignmentType type;
    Sim3Transform T;  // maps the estimate onto the reference
  };
  const Case cases[] = {
      {AlignmentType::kSim3, Known(2.7, Eigen::Vector3d(0.3, -1.2, 2.0), {4, -5, 6})},
      {AlignmentType::kSe3, Known(1.0, Eigen::Vector3d(-2.0, 0.4, 0.9), {-1, 2, 30})},
      {AlignmentType::kPosYaw, Known(1.0, Eigen::Vector3d(0, 0, 2.9), {7, 8, -9})},
      {AlignmentType::kPosYaw, Known(1.0, Eigen::Vector3d(0, 0, -1.1), {0, 0, 1})},
  };
  for (const Case& c : cases) {
    const Eigen::Matrix3Xd est = Apply(Inverse(c.T), ref);
    const Sim3Transform found = ComputeAlignment(c.type, est, ref);
    EXPECT_NEAR(found.scale, c.T.scale, 1e-9) << AlignmentTypeName(c.type);
    EXPECT_LT((found.R - c.T.R).norm(), 1e-9) << AlignmentTypeName(c.type);
    EXPECT_LT((found.t - c.T.t).norm(), 1e-8) << AlignmentTypeName(c.type);
    EXPECT_LT((Apply(found, est) - ref).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(Alignment, Se3DoesNotCorrectScaleAndNoneIsIdentity) {
  const Eigen::Matrix3Xd ref = RandomPoints(100, 2);
  const Eigen::Matrix3Xd est = 0.5 * ref;
  const Sim3Transform se3 = ComputeAlignment(AlignmentType::kSe3, est, ref);
  EXPECT_EQ(se3.scale, 1.0);
  EXPECT_GT(Cost(se3, est, ref), 1.0);
  EXPECT_NEAR(ComputeAlignment(AlignmentType::kSim3, est, ref).scale, 2.0, 1e-12);
  const Sim3Transform none = ComputeAlignment(AlignmentType::kNone, est, ref);
  EXPECT_EQ(none.scale, 1.0);
  EXPECT_EQ(none.R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(none.t, Eigen::Vector3d::Zero());
}

TEST(Alignment, PosYawDoesNotRemoveRoll) {
  const Eigen::Matrix3Xd ref = RandomPoints(300, 3);
  // Yaw + translation + a 0.2 rad roll: se3 removes all of it, posyaw must leave the roll.
  const Sim3Transform T = Known(1.0, Eigen::Vector3d(0.2, 0.0, 1.0), {1, 2, 3});
  const Eigen::Matrix3Xd est = Apply(Inverse(T), ref);
  const Sim3Transform se3 = ComputeAlignment(AlignmentType::kSe3, est, ref);
  const Sim3Transform posyaw = ComputeAlignment(AlignmentType::kPosYaw, est, ref);
  EXPECT_LT(Cost(se3, est, ref), 1e-12);
  const double rms_posyaw = std::sqrt(Cost(posyaw, est, ref) / 300.0);
  EXPECT_GT(rms_posyaw, 0.1);
  // The posyaw rotation is a pure z rotation.
  EXPECT_NEAR(posyaw.R(2, 2), 1.0, 1e-12);
  EXPECT_NEAR((posyaw.R * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
}

TEST(Alignment, ReflectionIsNeverReturned) {
  // A mirrored point set: the unconstrained optimum is a reflection; Umeyama's S fixes it.
  const Eigen::Matrix3Xd ref = RandomPoints(50, 4);
  Eigen::Matrix3Xd est = ref;
  est.row(0) *= -1.0;
  for (auto type : {AlignmentType::kSe3, AlignmentType::kSim3}) {
    const Sim3Transform T = ComputeAlignment(type, est, ref);
    EXPECT_TRUE(IsRotationMatrix(T.R, 1e-9));
    EXPECT_GT(T.scale, 0.0);
  }
}

/// The closed forms must be stationary points and minima of the least-squares cost: numeric
/// derivatives vanish and random perturbations never decrease the cost.
TEST(Alignment, ClosedFormsAreLeastSquaresOptima) {
  const Eigen::Matrix3Xd ref = RandomPoints(80, 5);
  std::mt19937 rng(6);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Matrix3Xd est =
      Apply(Inverse(Known(1.3, Eigen::Vector3d(0.5, -0.3, 1.7), {1, 1, 1})), ref);
  for (Eigen::Index i = 0; i < est.cols(); ++i) {
    est.col(i) += 0.2 * Eigen::Vector3d(g(rng), g(rng), g(rng));
  }
  // Parameters: rotation increment (rx, ry, rz), translation, log-scale; posyaw only uses rz and
  // t, se3 everything but the scale.
  const auto perturbed = [](const Sim3Transform& T, const Eigen::Matrix<double, 7, 1>& d) {
    Sim3Transform P = T;
    P.R = ExpSO3(d.head<3>()).toRotationMatrix() * T.R;
    P.t = T.t + d.segment<3>(3);
    P.scale = T.scale * std::exp(d(6));
    return P;
  };
  struct Case {
    AlignmentType type;
    std::vector<int> free;
  };
  const Case cases[] = {{AlignmentType::kSe3, {0, 1, 2, 3, 4, 5}},
                        {AlignmentType::kSim3, {0, 1, 2, 3, 4, 5, 6}},
                        {AlignmentType::kPosYaw, {2, 3, 4, 5}}};
  for (const Case& c : cases) {
    const Sim3Transform T = ComputeAlignment(c.type, est, ref);
    const double cost = Cost(T, est, ref);
    const double h = 1e-6;
    for (const int k : c.free) {
      Eigen::Matrix<double, 7, 1> d = Eigen::Matrix<double, 7, 1>::Zero();
      d(k) = h;
      const double plus = Cost(perturbed(T, d), est, ref);
      d(k) = -h;
      const double minus = Cost(perturbed(T, d), est, ref);
      const double gradient = (plus - minus) / (2 * h);
      EXPECT_LT(std::abs(gradient), 1e-4 * cost) << AlignmentTypeName(c.type) << " param " << k;
    }
    for (int trial = 0; trial < 50; ++trial) {
      Eigen::Matrix<double, 7, 1> d = Eigen::Matrix<double, 7, 1>::Zero();
      for (const int k : c.free) d(k) = 0.01 * g(rng);
      EXPECT_GE(Cost(perturbed(T, d), est, ref), cost) << AlignmentTypeName(c.type);
    }
  }
}

TEST(Alignment, DegenerateInputsThrow) {
  EXPECT_THROW(
      ComputeAlignment(AlignmentType::kSe3, Eigen::Matrix3Xd(3, 0), Eigen::Matrix3Xd(3, 0)), Error);
  Eigen::Matrix3Xd same(3, 4);
  same.colwise() = Eigen::Vector3d(1, 2, 3);
  EXPECT_THROW(ComputeAlignment(AlignmentType::kSim3, same, RandomPoints(4, 7)), Error);
}

TEST(Alignment, TransformTrajectoryMovesPositionsAndOrientations) {
  Trajectory traj = testing::RandomTrajectory(20, 0.1, 8);
  const Trajectory original = traj;
  const Sim3Transform T = Known(2.0, Eigen::Vector3d(0.1, 0.2, 0.3), {1, 2, 3});
  TransformTrajectory(T, &traj);
  for (std::size_t i = 0; i < traj.size(); ++i) {
    EXPECT_LT((traj[i].T_w_b.p - (2.0 * T.R * original[i].T_w_b.p + T.t)).norm(), 1e-12);
    EXPECT_LT((traj[i].T_w_b.R() - T.R * original[i].T_w_b.R()).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace vinsm
