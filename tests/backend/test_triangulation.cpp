#include "vinsm/backend/factors/triangulation.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "backend_test_utils.h"

namespace vinsm::backend {
namespace {

using testing::RandomVec;

// Cameras scattered (0.5 m) about 4 m below the target, each looking at it.
std::vector<Pose3> CamerasAround(const Eigen::Vector3d& target, int n, std::mt19937& rng) {
  std::vector<Pose3> cams;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d c = target + Eigen::Vector3d(0.0, 0.0, -4.0) + RandomVec(rng, 0.5);
    // Camera z towards the target, a random roll about it.
    const Eigen::Vector3d z = (target - c).normalized();
    const Eigen::Quaterniond look = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), z);
    cams.emplace_back(look * ExpSO3(Eigen::Vector3d(0.0, 0.0, RandomVec(rng, 1.0).x())) *
                          ExpSO3(RandomVec(rng, 0.05)),
                      c);
  }
  return cams;
}

std::vector<BearingObservation> Observe(const std::vector<Pose3>& cams, const Eigen::Vector3d& p_w,
                                        double sigma, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, sigma);
  std::vector<BearingObservation> obs;
  for (const Pose3& T : cams) {
    const Eigen::Vector3d P = T.Inverse() * p_w;
    obs.push_back({T, P.head<2>() / P.z() + Eigen::Vector2d(n(rng), n(rng))});
  }
  return obs;
}

TEST(Triangulation, ExactWithoutNoise) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d p_w = RandomVec(rng, 0.5);
    const std::vector<BearingObservation> obs =
        Observe(CamerasAround(p_w, 2 + trial % 4, rng), p_w, 0.0, rng);
    const auto dlt = TriangulateDlt(obs);
    const auto mid = TriangulateMidpoint(obs);
    ASSERT_TRUE(dlt.has_value());
    ASSERT_TRUE(mid.has_value());
    EXPECT_LT((*dlt - p_w).norm(), 1e-9);
    EXPECT_LT((*mid - p_w).norm(), 1e-9);
  }
}

TEST(Triangulation, NoisyErrorShrinksWithMoreViews) {
  std::mt19937 rng(2);
  const double sigma = 1.0 / 460.0;  // one pixel at f = 460
  double err2[2] = {0.0, 0.0};
  double err_mid = 0.0;
  const int trials = 200;
  for (int t = 0; t < trials; ++t) {
    const Eigen::Vector3d p_w = RandomVec(rng, 0.5);
    for (int v = 0; v < 2; ++v) {
      const auto obs = Observe(CamerasAround(p_w, v == 0 ? 2 : 10, rng), p_w, sigma, rng);
      const auto dlt = TriangulateDlt(obs);
      ASSERT_TRUE(dlt.has_value());
      err2[v] += (*dlt - p_w).squaredNorm();
      if (v == 1) {
        const auto mid = TriangulateMidpoint(obs);
        ASSERT_TRUE(mid.has_value());
        err_mid += (*mid - p_w).squaredNorm();
      }
    }
  }
  const double rms2 = std::sqrt(err2[0] / trials);
  const double rms10 = std::sqrt(err2[1] / trials);
  // Depth error ~ z^2 sigma / baseline: 16 * 0.0022 / ~0.7 m, a few centimetres.
  EXPECT_LT(rms2, 0.2);
  EXPECT_LT(rms10, 0.5 * rms2);
  EXPECT_LT(std::sqrt(err_mid / trials), 0.5 * rms2);
}

TEST(Triangulation, StereoPairInLeftFrame) {
  std::mt19937 rng(3);
  const Pose3 T_l_r(ExpSO3(RandomVec(rng, 0.01)), Eigen::Vector3d(0.11, 0.002, -0.001));
  for (int t = 0; t < 20; ++t) {
    const Eigen::Vector3d P_l(RandomVec(rng, 1.0).x(), RandomVec(rng, 0.5).y(),
                              1.0 + 9.0 * std::uniform_real_distribution<double>(0, 1)(rng));
    const Eigen::Vector3d P_r = T_l_r.Inverse() * P_l;
    const auto p = TriangulateStereo(T_l_r, P_l.head<2>() / P_l.z(), P_r.head<2>() / P_r.z());
    ASSERT_TRUE(p.has_value());
    EXPECT_LT((*p - P_l).norm(), 1e-9 * P_l.norm());
  }
}

TEST(Triangulation, RejectsDegenerateGeometry) {
  std::mt19937 rng(4);
  const Eigen::Vector3d p_w(0.1, -0.2, 0.3);
  const auto obs = Observe(CamerasAround(p_w, 3, rng), p_w, 0.0, rng);
  // One view.
  EXPECT_FALSE(TriangulateDlt({obs[0]}).has_value());
  EXPECT_FALSE(TriangulateMidpoint({obs[0]}).has_value());
  // Two views from the same centre: depth unobservable.
  const Pose3 rotated(obs[0].T_w_c.q * ExpSO3(Eigen::Vector3d(0.02, -0.01, 0.3)), obs[0].T_w_c.p);
  const Eigen::Vector3d P = rotated.Inverse() * p_w;
  const std::vector<BearingObservation> same_centre = {obs[0], {rotated, P.head<2>() / P.z()}};
  EXPECT_FALSE(TriangulateDlt(same_centre).has_value());
  EXPECT_FALSE(TriangulateMidpoint(same_centre).has_value());
  // Parallel rays from two centres: a point at infinity.
  const Pose3 shifted(obs[0].T_w_c.q, obs[0].T_w_c.p + obs[0].T_w_c.q * Eigen::Vector3d(0.5, 0, 0));
  const std::vector<BearingObservation> parallel = {obs[0], {shifted, obs[0].xy}};
  EXPECT_FALSE(TriangulateDlt(parallel).has_value());
  EXPECT_FALSE(TriangulateMidpoint(parallel).has_value());
  // A point behind the cameras, and one closer than min_depth.
  std::vector<BearingObservation> behind = obs;
  for (BearingObservation& o : behind) {
    o.T_w_c = Pose3(o.T_w_c.q * ExpSO3(Eigen::Vector3d(3.14159265358979, 0, 0)), o.T_w_c.p);
    const Eigen::Vector3d Pb = o.T_w_c.Inverse() * p_w;
    o.xy = Pb.head<2>() / Pb.z();
  }
  EXPECT_FALSE(TriangulateDlt(behind).has_value());
  EXPECT_FALSE(TriangulateMidpoint(behind).has_value());
  EXPECT_TRUE(TriangulateDlt(obs, 1.0).has_value());
  EXPECT_FALSE(TriangulateDlt(obs, 10.0).has_value());
}

}  // namespace
}  // namespace vinsm::backend
