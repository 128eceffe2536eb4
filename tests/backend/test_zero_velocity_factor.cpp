#include <array>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "backend_test_utils.h"
#include "vinsm/backend/factors/zero_velocity_factor.h"
#include "vinsm/core/error.h"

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

}  // namespace
}  // namespace vinsm::backend
