#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval_test_util.h"
#include "vinsm/core/error.h"
#include "vinsm/eval/metrics.h"

namespace vinsm {
namespace {

using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;

/// Poses along the x axis at the given positions, identity orientation, 10 Hz.
Trajectory Line(const std::vector<double>& xs) {
  Trajectory t;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    t.push_back(StampedPose{0.1 * static_cast<double>(i),
                            Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(xs[i], 0, 0))});
  }
  return t;
}

TEST(ErrorStats, MatchNumpyDefinitions) {
  const ErrorStats even = ComputeErrorStats({4.0, 1.0, 3.0, 2.0});
  EXPECT_EQ(even.count, 4u);
  EXPECT_DOUBLE_EQ(even.mean, 2.5);
  EXPECT_DOUBLE_EQ(even.median, 2.5);           // mean of the two middle values
  EXPECT_DOUBLE_EQ(even.std, std::sqrt(1.25));  // population (ddof = 0)
  EXPECT_DOUBLE_EQ(even.sse, 30.0);
  EXPECT_DOUBLE_EQ(even.rmse, std::sqrt(7.5));
  EXPECT_EQ(even.min, 1.0);
  EXPECT_EQ(even.max, 4.0);
  const ErrorStats odd = ComputeErrorStats({5.0, 1.0, 2.0});
  EXPECT_EQ(odd.median, 2.0);
  const ErrorStats none = ComputeErrorStats({});
  EXPECT_EQ(none.count, 0u);
  EXPECT_TRUE(std::isnan(none.rmse));
  EXPECT_TRUE(std::isnan(none.median));
}

TEST(Ape, IsThePositionDistance) {
  const Trajectory ref = Line({0, 1, 2});
  Trajectory est = ref;
  est[1].T_w_b.p += Eigen::Vector3d(0, 3, 4);
  est[2].T_w_b.q = ExpSO3(Eigen::Vector3d(0, 0, 1));  // rotation does not enter the translation APE
  const ApeResult ape = ComputeApe(ref, est);
  ASSERT_EQ(ape.errors.size(), 3u);
  EXPECT_EQ(ape.errors[0], 0.0);
  EXPECT_DOUBLE_EQ(ape.errors[1], 5.0);
  EXPECT_EQ(ape.errors[2], 0.0);
  EXPECT_DOUBLE_EQ(ape.stats.sse, 25.0);
}

TEST(RpePairs, FramesConsecutiveAndAllPairs) {
  const Trajectory t = Line(std::vector<double>(7, 0.0));
  RpeOptions o;
  o.unit = DeltaUnit::kFrames;
  o.delta = 3;
  EXPECT_EQ(SelectRpePairs(t, o), (Pairs{{0, 3}, {3, 6}}));
  o.all_pairs = true;
  EXPECT_EQ(SelectRpePairs(t, o), (Pairs{{0, 3}, {1, 4}, {2, 5}, {3, 6}}));
  o.delta = 7;
  EXPECT_TRUE(SelectRpePairs(t, o).empty());
  o.delta = 1.5;
  EXPECT_THROW(SelectRpePairs(t, o), Error);
  o.delta = 0.0;
  EXPECT_THROW(SelectRpePairs(t, o), Error);
}

TEST(RpePairs, PathConsecutiveFollowsEvo) {
  // Steps of 0.4 m. evo counts the path from pose 0 but pose 0 is not an id: ids are where the
  // path since the previous id reaches 1 m: poses 3 (1.2 m), 6, 9.
  std::vector<double> xs;
  for (int i = 0; i < 10; ++i) xs.push_back(0.4 * i);
  RpeOptions o;
  o.unit = DeltaUnit::kMeters;
  o.delta = 1.0;
  EXPECT_EQ(SelectRpePairs(Line(xs), o), (Pairs{{3, 6}, {6, 9}}));
}

TEST(RpePairs, SecondsConsecutiveStartAtPoseZero) {
  RpeOptions o;
  o.unit = DeltaUnit::kSeconds;
  o.delta = 0.25;  // 10 Hz: t_j - t_i >= 0.25 first at j = i + 3
  EXPECT_EQ(SelectRpePairs(Line(std::vector<double>(8, 0.0)), o), (Pairs{{0, 3}, {3, 6}}));
}

/// O(n^2) transcription of evo's all-pairs path rule (np.argmin over all j > i).
Pairs BruteForceNearest(const std::vector<double>& value, double delta, double tol) {
  Pairs pairs;
  for (std::size_t i = 0; i + 1 < value.size(); ++i) {
    std::size_t best = i + 1;
    for (std::size_t j = i + 1; j < value.size(); ++j) {
      if (std::abs((value[j] - value[i]) - delta) < std::abs((value[best] - value[i]) - delta)) {
        best = j;
      }
    }
    if (std::abs((value[best] - value[i]) - delta) <= tol) pairs.emplace_back(i, best);
  }
  return pairs;
}

TEST(RpePairs, AllPairsMatchBruteForce) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    Trajectory t = testing::RandomTrajectory(300, 0.05, seed);
    // Stationary stretches create runs of equal distances (ties).
    for (std::size_t i = 100; i < 130; ++i) t[i].T_w_b.p = t[99].T_w_b.p;
    std::vector<double> distance(t.size(), 0.0);
    std::vector<double> stamps(t.size(), t[0].t);
    for (std::size_t i = 1; i < t.size(); ++i) {
      distance[i] = distance[i - 1] + (t[i].T_w_b.p - t[i - 1].T_w_b.p).norm();
      stamps[i] = t[i].t;
    }
    RpeOptions o;
    o.all_pairs = true;
    o.unit = DeltaUnit::kMeters;
    o.delta = 0.8;
    const Pairs by_path = SelectRpePairs(t, o);
    EXPECT_FALSE(by_path.empty());
    EXPECT_EQ(by_path, BruteForceNearest(distance, 0.8, 0.08)) << seed;
    o.unit = DeltaUnit::kSeconds;
    o.delta = 1.0;
    EXPECT_EQ(SelectRpePairs(t, o), BruteForceNearest(stamps, 1.0, 0.1)) << seed;
  }
}

TEST(Rpe, ConstantScaleDriftGivesConstantError) {
  // Straight line, 0.1 m per step; the estimate drifts 2 % per metre travelled.
  const double drift = 0.02;
  std::vector<double> ref_x, est_x;
  for (int i = 0; i <= 100; ++i) {
    ref_x.push_back(0.1 * i);
    est_x.push_back((1.0 + drift) * 0.1 * i);
  }
  RpeOptions o;
  o.unit = DeltaUnit::kMeters;
  o.delta = 1.0;
  const RpeResult rpe = ComputeRpe(Line(ref_x), Line(est_x), o);
  // Pairs are chosen on the (longer) estimate path: every 10 steps = 1.02 m.
  ASSERT_EQ(rpe.pairs.size(), 9u);
  EXPECT_EQ(rpe.pairs.front(), std::make_pair(std::size_t{10}, std::size_t{20}));
  for (std::size_t k = 0; k < rpe.pairs.size(); ++k) {
    EXPECT_NEAR(rpe.trans_errors[k], drift * 1.0, 1e-12);
    EXPECT_NEAR(rpe.rot_errors_deg[k], 0.0, 1e-12);
  }
  EXPECT_NEAR(rpe.trans.rmse, drift, 1e-12);
  // Pairs from the reference path: the error is still 2 % of the reference distance of each pair.
  o.pairs_from_reference = true;
  const Trajectory ref = Line(ref_x);
  const RpeResult from_ref = ComputeRpe(ref, Line(est_x), o);
  ASSERT_FALSE(from_ref.pairs.empty());
  for (std::size_t k = 0; k < from_ref.pairs.size(); ++k) {
    const auto [i, j] = from_ref.pairs[k];
    const double d = (ref[j].T_w_b.p - ref[i].T_w_b.p).norm();
    EXPECT_GE(d, 1.0 - 1e-9);
    EXPECT_NEAR(from_ref.trans_errors[k], drift * d, 1e-12);
  }
}

TEST(Rpe, ConstantYawRateDriftGivesKnownErrors) {
  // The reference moves along x at 1 m/s without rotating; the estimate has the same positions
  // but its yaw drifts at c rad/s. Over a pair (i, j): rotation error c (t_j - t_i); translation
  // error |R_z(-c t_i) d - d| = 2 |d| sin(c t_i / 2) with d = p_j - p_i.
  const double c = 0.05;
  Trajectory ref, est;
  for (int i = 0; i <= 160; ++i) {
    const double t = 0.0625 * i;  // exact binary stamps: every pair spans exactly 16 steps
    const Eigen::Vector3d p(t, 0, 0);
    ref.push_back(StampedPose{t, Pose3(Eigen::Quaterniond::Identity(), p)});
    est.push_back(StampedPose{t, Pose3(ExpSO3(Eigen::Vector3d(0, 0, c * t)), p)});
  }
  RpeOptions o;
  o.unit = DeltaUnit::kSeconds;
  o.delta = 1.0;
  const RpeResult rpe = ComputeRpe(ref, est, o);
  ASSERT_EQ(rpe.pairs.size(), 10u);
  for (std::size_t k = 0; k < rpe.pairs.size(); ++k) {
    const auto [i, j] = rpe.pairs[k];
    const double dt = ref[j].t - ref[i].t;
    EXPECT_NEAR(rpe.rot_errors_deg[k], c * dt * 180.0 / M_PI, 1e-9);
    const double expected =
        2.0 * (ref[j].T_w_b.p - ref[i].T_w_b.p).norm() * std::sin(c * ref[i].t / 2);
    EXPECT_NEAR(rpe.trans_errors[k], expected, 1e-9);
  }
}

TEST(Rpe, ErrorIsRelativeReferenceInverseTimesRelativeEstimate) {
  // Q_rel = pure 1 m translation along x; P_rel = the same translation then a 90 degree yaw.
  // E = Q_rel^-1 P_rel has zero translation; the other order (P_rel Q_rel^-1) would give sqrt(2).
  Trajectory ref = Line({0.0, 1.0});
  Trajectory est = ref;
  est[1].T_w_b.q = ExpSO3(Eigen::Vector3d(0, 0, M_PI / 2));
  RpeOptions o;
  const RpeResult rpe = ComputeRpe(ref, est, o);
  ASSERT_EQ(rpe.pairs.size(), 1u);
  EXPECT_NEAR(rpe.trans_errors[0], 0.0, 1e-12);
  EXPECT_NEAR(rpe.rot_errors_deg[0], 90.0, 1e-9);
}

TEST(Rpe, NoPairsGivesEmptyStats) {
  RpeOptions o;
  o.unit = DeltaUnit::kMeters;
  o.delta = 100.0;
  const RpeResult rpe = ComputeRpe(Line({0, 1, 2}), Line({0, 1, 2}), o);
  EXPECT_TRUE(rpe.pairs.empty());
  EXPECT_EQ(rpe.trans.count, 0u);
  EXPECT_THROW(ParseDeltaUnit("km"), Error);
  for (auto u : {DeltaUnit::kMeters, DeltaUnit::kFrames, DeltaUnit::kSeconds}) {
    EXPECT_EQ(ParseDeltaUnit(DeltaUnitName(u)), u);
  }
}

}  // namespace
}  // namespace vinsm
