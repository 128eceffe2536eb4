#include <random>

#include <gtest/gtest.h>

#include "vinsm/core/geometry.h"

namespace vinsm {
namespace {

Eigen::Vector3d RandomVec(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return {u(rng), u(rng), u(rng)};
}

TEST(Geometry, ExpLogRoundTrip) {
  std::mt19937 rng(42);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d w = RandomVec(rng, 1.7);
    EXPECT_LT((LogSO3(ExpSO3(w)) - w).norm(), 1e-12);
  }
  const Eigen::Vector3d tiny(1e-12, -2e-12, 3e-12);
  EXPECT_LT((LogSO3(ExpSO3(tiny)) - tiny).norm(), 1e-20);
  EXPECT_TRUE(ExpSO3(Eigen::Vector3d(0, 0, 0.3))
                  .isApprox(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()))));
}

TEST(Geometry, RightJacobianMatchesNumeric) {
  // Exp(phi + d) ~= Exp(phi) Exp(Jr(phi) d)
  std::mt19937 rng(7);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d phi = RandomVec(rng, 1.5);
    const Eigen::Matrix3d Jr = RightJacobianSO3(phi);
    Eigen::Matrix3d Jnum;
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[k] = h;
      Jnum.col(k) = LogSO3(ExpSO3(phi).conjugate() * ExpSO3(phi + d)) / h;
    }
    EXPECT_LT((Jr - Jnum).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LT((RightJacobianInvSO3(phi) * Jr - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  }
}

TEST(Geometry, PoseComposeInverse) {
  std::mt19937 rng(3);
  const Pose3 a(ExpSO3(RandomVec(rng, 2.0)), RandomVec(rng, 5.0));
  const Pose3 b(ExpSO3(RandomVec(rng, 2.0)), RandomVec(rng, 5.0));
  const Eigen::Vector3d x = RandomVec(rng, 3.0);
  EXPECT_LT(((a * b) * x - a * (b * x)).norm(), 1e-12);
  EXPECT_LT((a.Inverse() * (a * x) - x).norm(), 1e-12);
  EXPECT_LT((Pose3::FromMatrix(a.Matrix()).Matrix() - a.Matrix()).norm(), 1e-12);
  EXPECT_TRUE(IsRotationMatrix(a.R()));
  Eigen::Matrix3d bad = a.R();
  bad(0, 0) += 0.01;
  EXPECT_FALSE(IsRotationMatrix(bad));
  EXPECT_FALSE(IsRotationMatrix(-Eigen::Matrix3d::Identity()));
}

}  // namespace
}  // namespace vinsm
