#include "vinsm/imu/imu_factor.h"

#include <algorithm>
#include <array>
#include <memory>
#include <random>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <gtest/gtest.h>

#include "imu_test_utils.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm {
namespace {

using testing::MatrixNear;
using testing::RandomVector;
using testing::SmoothTrajectory;

ImuNoise TestNoise() {
  ImuNoise n;
  n.gyro_noise_density = 1.7e-4;
  n.accel_noise_density = 2.0e-3;
  n.gyro_random_walk = 2.0e-5;
  n.accel_random_walk = 3.0e-3;
  return n;
}

// Tangent perturbation of a state: [dp, dtheta] on the pose, [dv, dba, dbg] on speed-bias.
ImuState PerturbPose(ImuState s, const Eigen::Matrix<double, 6, 1>& d) {
  s.p += d.head<3>();
  s.q = (s.q * ExpSO3(d.tail<3>())).normalized();
  return s;
}
ImuState PerturbSpeedBias(ImuState s, const Eigen::Matrix<double, 9, 1>& d) {
  s.v += d.head<3>();
  s.ba += d.segment<3>(3);
  s.bg += d.tail<3>();
  return s;
}

// Central differences of `f(state_i, state_j)` through the manifold plus of one block.
template <int N, typename Residual>
Eigen::Matrix<double, 15, N> NumericBlock(const Residual& f, const ImuState& si, const ImuState& sj,
                                          int block) {
  const double h = 1e-6;
  Eigen::Matrix<double, 15, N> J;
  for (int c = 0; c < N; ++c) {
    Eigen::Matrix<double, N, 1> d = Eigen::Matrix<double, N, 1>::Zero();
    d[c] = h;
    auto perturb = [&](const ImuState& s, double sign) {
      if constexpr (N == 6) {
        return PerturbPose(s, sign * d);
      } else {
        return PerturbSpeedBias(s, sign * d);
      }
    };
    const bool on_i = block < 2;
    const ImuState ip = on_i ? perturb(si, 1.0) : si;
    const ImuState im = on_i ? perturb(si, -1.0) : si;
    const ImuState jp = on_i ? sj : perturb(sj, 1.0);
    const ImuState jm = on_i ? sj : perturb(sj, -1.0);
    J.col(c) = (f(ip, jp) - f(im, jm)) / (2 * h);
  }
  return J;
}

struct Fixture {
  SmoothTrajectory traj;
  Eigen::Vector3d ba{0.05, -0.02, 0.03};
  Eigen::Vector3d bg{0.004, -0.006, 0.002};
  std::vector<ImuSample> samples = traj.Samples(0, SecToNs(2.0), SecToNs(0.005), ba, bg);
  Preintegration pre =
      Preintegration::FromSamples(samples, SecToNs(0.7003), SecToNs(1.1987), ba, bg, TestNoise());
  ImuState si;
  ImuState sj;

  // States away from the truth and from the linearisation biases, so every term of the
  // Jacobians (including Jr^-1(r_q) and the bias-correction rotation) is exercised.
  Fixture() {
    std::mt19937 rng(7);
    si = traj.State(NsToSec(SecToNs(0.7003)), ba, bg);
    sj = traj.State(NsToSec(SecToNs(1.1987)), ba, bg);
    si.p += RandomVector(rng, 0.1);
    si.q = si.q * ExpSO3(RandomVector(rng, 0.1));
    si.v += RandomVector(rng, 0.1);
    si.ba += RandomVector(rng, 0.05);
    si.bg += RandomVector(rng, 0.02);
    sj.p += RandomVector(rng, 0.2);
    sj.q = sj.q * ExpSO3(RandomVector(rng, 0.2));
    sj.v += RandomVector(rng, 0.2);
    sj.ba += RandomVector(rng, 0.05);
    sj.bg += RandomVector(rng, 0.02);
  }
};

TEST(ImuResidual, JacobiansMatchNumericDifferentiation) {
  const Fixture fx;
  ImuResidualJacobians J;
  const Vector15d r = fx.pre.Evaluate(fx.si, fx.sj, &J);
  ASSERT_GT(r.segment<3>(Preintegration::kR).norm(), 0.1);  // far from the truth
  const auto f = [&](const ImuState& a, const ImuState& b) { return fx.pre.Evaluate(a, b); };
  const auto num_pi = NumericBlock<6>(f, fx.si, fx.sj, 0);
  const auto num_sbi = NumericBlock<9>(f, fx.si, fx.sj, 1);
  const auto num_pj = NumericBlock<6>(f, fx.si, fx.sj, 2);
  const auto num_sbj = NumericBlock<9>(f, fx.si, fx.sj, 3);
  EXPECT_TRUE(MatrixNear(J.pose_i, num_pi, 1e-6));
  EXPECT_TRUE(MatrixNear(J.speed_bias_i, num_sbi, 1e-6));
  EXPECT_TRUE(MatrixNear(J.pose_j, num_pj, 1e-6));
  EXPECT_TRUE(MatrixNear(J.speed_bias_j, num_sbj, 1e-6));

  // The comparison rejects the common small-angle shortcuts: Jr^-1(r_q) ~ I in d r_q / d theta_j
  // and Jr(phi) ~ I in d r_q / d bg_i.
  Eigen::Matrix<double, 15, 6> wrong_pj = J.pose_j;
  wrong_pj.block<3, 3>(Preintegration::kR, 3).setIdentity();
  EXPECT_FALSE(MatrixNear(wrong_pj, num_pj, 1e-6));
  Eigen::Matrix<double, 15, 9> wrong_sbi = J.speed_bias_i;
  const Eigen::Vector3d r_q = r.segment<3>(Preintegration::kR);
  const Eigen::Quaterniond err = ExpSO3(r_q);
  wrong_sbi.block<3, 3>(Preintegration::kR, 6) =
      -RightJacobianInvSO3(r_q) * err.toRotationMatrix().transpose() *
      fx.pre.Jacobian().block<3, 3>(Preintegration::kR, Preintegration::kBg);
  EXPECT_FALSE(MatrixNear(wrong_sbi, num_sbi, 1e-6));
}

TEST(PoseManifold, PlusMinusAndJacobians) {
  const PoseManifold m;
  std::mt19937 rng(3);
  const Eigen::Quaterniond q = ExpSO3(RandomVector(rng, 1.0));
  std::array<double, 7> x = {0.3, -1.0, 2.0, q.x(), q.y(), q.z(), q.w()};
  std::array<double, 6> d = {0.01, 0.02, -0.03, 0.2, -0.1, 0.05};
  std::array<double, 7> y{};
  std::array<double, 6> back{};
  ASSERT_TRUE(m.Plus(x.data(), d.data(), y.data()));
  ASSERT_TRUE(m.Minus(y.data(), x.data(), back.data()));
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(back[i], d[i], 1e-12);
  // Right perturbation: q_y = q_x * Exp(dtheta).
  const Eigen::Quaterniond qy(y[6], y[3], y[4], y[5]);
  EXPECT_LT(LogSO3((q * ExpSO3(Eigen::Vector3d(d[3], d[4], d[5]))).conjugate() * qy).norm(), 1e-12);

  Eigen::Matrix<double, 7, 6, Eigen::RowMajor> plus_j;
  Eigen::Matrix<double, 6, 7, Eigen::RowMajor> minus_j;
  ASSERT_TRUE(m.PlusJacobian(x.data(), plus_j.data()));
  ASSERT_TRUE(m.MinusJacobian(x.data(), minus_j.data()));
  const double h = 1e-6;
  Eigen::Matrix<double, 7, 6> plus_num;
  for (int c = 0; c < 6; ++c) {
    std::array<double, 6> dp{};
    std::array<double, 6> dm{};
    dp[c] = h;
    dm[c] = -h;
    std::array<double, 7> yp{};
    std::array<double, 7> ym{};
    m.Plus(x.data(), dp.data(), yp.data());
    m.Plus(x.data(), dm.data(), ym.data());
    for (int r = 0; r < 7; ++r) plus_num(r, c) = (yp[r] - ym[r]) / (2 * h);
  }
  EXPECT_TRUE(MatrixNear(plus_j, plus_num, 1e-8));
  // Minus(y, x) differentiated in y at y = x along the 7 ambient directions (tangent part).
  Eigen::Matrix<double, 6, 7> minus_num;
  for (int c = 0; c < 7; ++c) {
    std::array<double, 7> yp = x;
    std::array<double, 7> ym = x;
    yp[c] += h;
    ym[c] -= h;
    std::array<double, 6> mp{};
    std::array<double, 6> mm{};
    m.Minus(yp.data(), x.data(), mp.data());
    m.Minus(ym.data(), x.data(), mm.data());
    for (int r = 0; r < 6; ++r) minus_num(r, c) = (mp[r] - mm[r]) / (2 * h);
  }
  EXPECT_TRUE(MatrixNear(minus_j, minus_num, 1e-8));
  EXPECT_TRUE(MatrixNear(minus_j * plus_j, Eigen::Matrix<double, 6, 6>::Identity(), 1e-12));
}

struct Blocks {
  std::array<double, 7> pose_i;
  std::array<double, 9> sb_i;
  std::array<double, 7> pose_j;
  std::array<double, 9> sb_j;
};

void ToBlocks(const ImuState& s, double* pose, double* sb) {
  const Eigen::Quaterniond q = s.q.normalized();
  const double pose_values[7] = {s.p.x(), s.p.y(), s.p.z(), q.x(), q.y(), q.z(), q.w()};
  std::copy(pose_values, pose_values + 7, pose);
  for (int i = 0; i < 3; ++i) {
    sb[i] = s.v[i];
    sb[3 + i] = s.ba[i];
    sb[6 + i] = s.bg[i];
  }
}

TEST(ImuFactor, AmbientJacobiansMapToWeightedTangentJacobians) {
  const Fixture fx;
  const ImuFactor factor(fx.pre);
  Blocks b;
  ToBlocks(fx.si, b.pose_i.data(), b.sb_i.data());
  ToBlocks(fx.sj, b.pose_j.data(), b.sb_j.data());
  const double* params[4] = {b.pose_i.data(), b.sb_i.data(), b.pose_j.data(), b.sb_j.data()};
  Vector15d r;
  Eigen::Matrix<double, 15, 7, Eigen::RowMajor> j0;
  Eigen::Matrix<double, 15, 9, Eigen::RowMajor> j1;
  Eigen::Matrix<double, 15, 7, Eigen::RowMajor> j2;
  Eigen::Matrix<double, 15, 9, Eigen::RowMajor> j3;
  double* jacs[4] = {j0.data(), j1.data(), j2.data(), j3.data()};
  ASSERT_TRUE(factor.Evaluate(params, r.data(), jacs));

  const Matrix15d S = fx.pre.SqrtInformation();
  EXPECT_TRUE(MatrixNear(r, S * fx.pre.Evaluate(fx.si, fx.sj), 1e-12));
  const PoseManifold m;
  Eigen::Matrix<double, 7, 6, Eigen::RowMajor> plus_i;
  Eigen::Matrix<double, 7, 6, Eigen::RowMajor> plus_j;
  m.PlusJacobian(b.pose_i.data(), plus_i.data());
  m.PlusJacobian(b.pose_j.data(), plus_j.data());
  const auto f = [&](const ImuState& a, const ImuState& c) -> Vector15d {
    return S * fx.pre.Evaluate(a, c);
  };
  const Eigen::Matrix<double, 15, 6> t0 = j0 * plus_i;
  const Eigen::Matrix<double, 15, 6> t2 = j2 * plus_j;
  // Weighted residuals are large numbers; compare relative to each block's magnitude.
  EXPECT_TRUE(MatrixNear(t0, NumericBlock<6>(f, fx.si, fx.sj, 0), 1e-6));
  EXPECT_TRUE(MatrixNear(j1, NumericBlock<9>(f, fx.si, fx.sj, 1), 1e-6));
  EXPECT_TRUE(MatrixNear(t2, NumericBlock<6>(f, fx.si, fx.sj, 2), 1e-6));
  EXPECT_TRUE(MatrixNear(j3, NumericBlock<9>(f, fx.si, fx.sj, 3), 1e-6));

  // Ceres' own checker (numeric differentiation through the manifolds' Plus).
  const std::vector<const ceres::Manifold*> manifolds = {&m, nullptr, &m, nullptr};
  ceres::NumericDiffOptions options;
  const ceres::GradientChecker checker(&factor, &manifolds, options);
  ceres::GradientChecker::ProbeResults results;
  // Probe's per-entry relative test flags round-off in exactly-zero entries (1e-14 vs 1e-19),
  // so its tangent Jacobians are compared at the scale of each block instead.
  checker.Probe(params, 1e-6, &results);
  ASSERT_TRUE(results.return_value);
  ASSERT_EQ(results.local_jacobians.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_TRUE(MatrixNear(results.local_jacobians[k], results.local_numeric_jacobians[k], 1e-6))
        << "block " << k;
  }
}

// An IMU factor alone pins state j to the prediction from a fixed state i.
TEST(ImuFactor, SolveRecoversPredictedState) {
  const Fixture fx;
  const ImuState truth_i = fx.traj.State(NsToSec(SecToNs(0.7003)), fx.ba, fx.bg);
  const ImuState predicted = fx.pre.Predict(truth_i);
  Blocks b;
  ToBlocks(truth_i, b.pose_i.data(), b.sb_i.data());
  ToBlocks(fx.sj, b.pose_j.data(), b.sb_j.data());  // perturbed start for j

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  PoseManifold manifold;
  problem.AddResidualBlock(std::make_unique<ImuFactor>(fx.pre).release(), nullptr, b.pose_i.data(),
                           b.sb_i.data(), b.pose_j.data(), b.sb_j.data());
  problem.SetManifold(b.pose_i.data(), &manifold);
  problem.SetManifold(b.pose_j.data(), &manifold);
  problem.SetParameterBlockConstant(b.pose_i.data());
  problem.SetParameterBlockConstant(b.sb_i.data());
  ceres::Solver::Options options;
  options.max_num_iterations = 20;
  options.function_tolerance = 1e-16;
  options.gradient_tolerance = 1e-16;
  options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  ASSERT_TRUE(summary.IsSolutionUsable()) << summary.BriefReport();
  const ImuState sol = ImuFactor::StateFromBlocks(b.pose_j.data(), b.sb_j.data());
  EXPECT_LT((sol.p - predicted.p).norm(), 1e-8) << summary.BriefReport();
  EXPECT_LT(LogSO3(sol.q.conjugate() * predicted.q).norm(), 1e-8);
  EXPECT_LT((sol.v - predicted.v).norm(), 1e-8);
  EXPECT_LT((sol.ba - predicted.ba).norm(), 1e-8);
  EXPECT_LT((sol.bg - predicted.bg).norm(), 1e-8);
  EXPECT_LT(summary.final_cost, 1e-12);
}

}  // namespace
}  // namespace vinsm
