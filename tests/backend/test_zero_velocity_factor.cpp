#include <array>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "backend_test_utils.h"
#include "vinsm/backend/factors/zero_velocity_factor.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

using testing::JacobiansMatchNumeric;
using testing::RandomVec;

std::array<double, 9> RandomSpeedBias(std::mt19937& rng) {
  std::array<double, 9> sb{};
  const Eigen::Vector3d v = RandomVec(rng, 2.0);
  const Eigen::Vector3d ba = RandomVec(rng, 0.2);
  const Eigen::Vector3d bg = RandomVec(rng, 0.02);
  for (int i = 0; i < 3; ++i) {
    sb[i] = v[i];
    sb[3 + i] = ba[i];
    sb[6 + i] = bg[i];
  }
  return sb;
}

// The same residual with a Jacobian that also couples the biases: the numeric check must fail.
class BiasCoupledZupt : public ceres::SizedCostFunction<3, 9> {
 public:
  explicit BiasCoupledZupt(const ZeroVelocityFactor& inner) : inner_(inner) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!inner_.Evaluate(parameters, residuals, jacobians)) return false;
    if (jacobians && jacobians[0]) jacobians[0][3] += 1.0;  // row 0, column b_a.x
    return true;
  }

 private:
  const ZeroVelocityFactor& inner_;
};

TEST(ZeroVelocityFactor, ResidualIsWhitenedVelocityOnly) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const double sigma = 0.001 + 0.05 * (trial + 1) / 20.0;
    const ZeroVelocityFactor f(sigma);
    std::array<double, 9> sb = RandomSpeedBias(rng);
    const double* params[] = {sb.data()};
    Eigen::Vector3d r;
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    EXPECT_LT((r - Eigen::Vector3d(sb[0], sb[1], sb[2]) / sigma).norm(), 1e-9) << trial;
    for (int i = 0; i < 3; ++i) sb[i] = 0.0;  // at rest it vanishes whatever the biases
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    EXPECT_EQ(r.norm(), 0.0) << trial;
  }
}

TEST(ZeroVelocityFactor, JacobianMatchesNumericAndTheCheckRejectsAWrongOne) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const ZeroVelocityFactor f(0.01 + 0.01 * trial);
    std::array<double, 9> sb = RandomSpeedBias(rng);
    EXPECT_TRUE(JacobiansMatchNumeric(f, {sb.data()}, {nullptr})) << trial;
    EXPECT_FALSE(JacobiansMatchNumeric(BiasCoupledZupt(f), {sb.data()}, {nullptr})) << trial;
  }
}

TEST(ZeroVelocityFactor, ConstructorRejectsNonPositiveSigma) {
  for (const double bad : {0.0, -0.01, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(ZeroVelocityFactor{bad}, Error) << bad;
  }
}

// NoMotionFactor with the rotation rows of one Jacobian transposed: the check must fail.
class TransposedNoMotion : public ceres::SizedCostFunction<6, 7, 7> {
 public:
  explicit TransposedNoMotion(const NoMotionFactor& inner) : inner_(inner) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!inner_.Evaluate(parameters, residuals, jacobians)) return false;
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobians[0]);
      const Eigen::Matrix<double, 3, 4> rot = J.block<3, 4>(3, 3);
      J.block<3, 4>(3, 3) = -rot;
    }
    return true;
  }

 private:
  const NoMotionFactor& inner_;
};

TEST(NoMotionFactor, ResidualIsWhitenedRelativePose) {
  std::mt19937 rng(23);
  const NoMotionFactor f(0.002, 0.004);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose3 Ti(ExpSO3(testing::RandomVec(rng, 1.0)), testing::RandomVec(rng, 2.0));
    const Pose3 Tj = testing::Perturb(Ti, rng, 0.01, 0.02);
    testing::PoseBlock bi = testing::ToBlock(Ti), bj = testing::ToBlock(Tj);
    const double* params[] = {bi.data(), bj.data()};
    Eigen::Matrix<double, 6, 1> r;
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    EXPECT_LT((r.head<3>() - (Tj.p - Ti.p) / 0.002).norm(), 1e-9) << trial;
    EXPECT_LT((r.tail<3>() - LogSO3(Ti.q.conjugate() * Tj.q) / 0.004).norm(), 1e-9) << trial;
    const double* same[] = {bi.data(), bi.data()};
    ASSERT_TRUE(f.Evaluate(same, r.data(), nullptr));
    EXPECT_LT(r.norm(), 1e-12) << trial;
  }
}

TEST(NoMotionFactor, JacobiansMatchNumericAndTheCheckRejectsAWrongOne) {
  std::mt19937 rng(29);
  const PoseManifold manifold;
  for (int trial = 0; trial < 20; ++trial) {
    const NoMotionFactor f(0.001 * (trial + 1), 0.002 * (trial + 1));
    const Pose3 Ti(ExpSO3(testing::RandomVec(rng, 1.0)), testing::RandomVec(rng, 2.0));
    // Near each other (the use at rest) and, for the exact Jr^-1 terms, far apart.
    const Pose3 Tj = testing::Perturb(Ti, rng, trial < 10 ? 0.005 : 0.5, trial < 10 ? 0.01 : 0.8);
    testing::PoseBlock bi = testing::ToBlock(Ti), bj = testing::ToBlock(Tj);
    EXPECT_TRUE(JacobiansMatchNumeric(f, {bi.data(), bj.data()}, {&manifold, &manifold}, 1e-5))
        << trial;
    EXPECT_FALSE(JacobiansMatchNumeric(TransposedNoMotion(f), {bi.data(), bj.data()},
                                       {&manifold, &manifold}, 1e-5))
        << trial;
  }
}

TEST(NoMotionFactor, ConstructorRejectsNonPositiveSigmas) {
  for (const double bad : {0.0, -0.01, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(NoMotionFactor(bad, 0.002), Error) << bad;
    EXPECT_THROW(NoMotionFactor(0.002, bad), Error) << bad;
  }
}

}  // namespace
}  // namespace vinsm::backend
