#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "backend_test_utils.h"
#include "vinsm/backend/factors/bias_prior_factor.h"
#include "vinsm/core/error.h"

namespace vinsm::backend {
namespace {

using testing::ComputeTangentJacobians;
using testing::JacobiansMatchNumeric;
using testing::MatricesClose;
using testing::RandomVec;

using SpeedBias = std::array<double, 9>;

SpeedBias RandomSpeedBias(std::mt19937& rng) {
  SpeedBias sb{};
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

// A bias prior whose Jacobian has one deliberate defect; the numeric check must reject it.
class DefectiveBiasPrior : public ceres::SizedCostFunction<6, 9> {
 public:
  enum class Defect { kGyroBlockOnAccelColumns, kMissingScale, kVelocityCoupling };
  DefectiveBiasPrior(const BiasPriorFactor& inner, Defect defect, double sigma_ba)
      : inner_(inner), defect_(defect), sigma_ba_(sigma_ba) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!inner_.Evaluate(parameters, residuals, jacobians)) return false;
    if (!jacobians || !jacobians[0]) return true;
    Eigen::Map<Eigen::Matrix<double, 6, 9, Eigen::RowMajor>> J(jacobians[0]);
    switch (defect_) {
      case Defect::kGyroBlockOnAccelColumns:
        // The gyro rows differentiated w.r.t. b_a instead of b_g.
        J.block<3, 3>(3, 3) = J.block<3, 3>(3, 6);
        J.block<3, 3>(3, 6).setZero();
        break;
      case Defect::kMissingScale:
        // Forgetting the 1 / sigma weighting of the accelerometer rows.
        J.block<3, 3>(0, 3) *= sigma_ba_;
        break;
      case Defect::kVelocityCoupling:
        J(0, 0) = 1.0;
        break;
    }
    return true;
  }

 private:
  const BiasPriorFactor& inner_;
  Defect defect_;
  double sigma_ba_;
};

TEST(BiasPriorFactor, ResidualIsWhitenedBiasDifference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> sigma(0.01, 0.5);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d ba0 = RandomVec(rng, 0.2);
    const Eigen::Vector3d bg0 = RandomVec(rng, 0.02);
    const double sa = sigma(rng);
    const double sg = 0.1 * sigma(rng);
    const BiasPriorFactor f(ba0, bg0, sa, sg);
    SpeedBias sb = RandomSpeedBias(rng);
    const double* params[] = {sb.data()};
    Eigen::Matrix<double, 6, 1> r;
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    const Eigen::Map<const Eigen::Matrix<double, 9, 1>> x(sb.data());
    Eigen::Matrix<double, 6, 1> expected;
    expected << (x.segment<3>(3) - ba0) / sa, (x.segment<3>(6) - bg0) / sg;
    EXPECT_TRUE(MatricesClose(r, expected, 1e-12)) << "trial " << trial;

    // At its mean the prior vanishes whatever the velocity.
    for (int i = 0; i < 3; ++i) {
      sb[3 + i] = ba0[i];
      sb[6 + i] = bg0[i];
    }
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    EXPECT_LT(r.norm(), 1e-12) << "trial " << trial;
  }
}

TEST(BiasPriorFactor, JacobianMatchesNumeric) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> sigma(0.01, 0.5);
  for (int trial = 0; trial < 20; ++trial) {
    const BiasPriorFactor f(RandomVec(rng, 0.2), RandomVec(rng, 0.02), sigma(rng),
                            0.1 * sigma(rng));
    SpeedBias sb = RandomSpeedBias(rng);
    EXPECT_TRUE(JacobiansMatchNumeric(f, {sb.data()}, {nullptr})) << "trial " << trial;
    // The velocity columns are exactly zero: the prior says nothing about v.
    const testing::TangentJacobians J = ComputeTangentJacobians(f, {sb.data()}, {nullptr});
    EXPECT_EQ(J.analytic[0].leftCols<3>().cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(BiasPriorFactor, NumericCheckRejectsWrongJacobians) {
  std::mt19937 rng(13);
  const double sa = 0.3;
  const BiasPriorFactor f(RandomVec(rng, 0.2), RandomVec(rng, 0.02), sa, 0.02);
  SpeedBias sb = RandomSpeedBias(rng);
  ASSERT_TRUE(JacobiansMatchNumeric(f, {sb.data()}, {nullptr}));
  using Defect = DefectiveBiasPrior::Defect;
  for (const Defect d :
       {Defect::kGyroBlockOnAccelColumns, Defect::kMissingScale, Defect::kVelocityCoupling}) {
    const DefectiveBiasPrior wrong(f, d, sa);
    EXPECT_FALSE(JacobiansMatchNumeric(wrong, {sb.data()}, {nullptr}))
        << "defect " << static_cast<int>(d);
  }
}

TEST(BiasPriorFactor, ConstructorRejectsNonPositiveSigmas) {
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const double bad : {0.0, -0.1, nan}) {
    EXPECT_THROW(BiasPriorFactor(z, z, bad, 0.02), Error) << "sigma_ba " << bad;
    EXPECT_THROW(BiasPriorFactor(z, z, 0.3, bad), Error) << "sigma_bg " << bad;
  }
  EXPECT_NO_THROW(BiasPriorFactor(z, z, 0.3, 0.02));
}

}  // namespace
}  // namespace vinsm::backend
