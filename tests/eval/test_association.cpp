#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "vinsm/eval/association.h"

namespace vinsm {
namespace {

/// Direct transcription of the documented semantics (linear argmin per query), O(n m).
std::vector<AssociatedPair> BruteForce(const std::vector<double>& ref,
                                       const std::vector<double>& est, double max_diff,
                                       double offset) {
  const bool est_longer = est.size() > ref.size();
  const auto& query = est_longer ? ref : est;
  const auto& target = est_longer ? est : ref;
  const double off = est_longer ? offset : -offset;
  std::vector<AssociatedPair> pairs;
  for (std::size_t q = 0; q < query.size(); ++q) {
    std::size_t best = 0;
    double best_diff = HUGE_VAL;
    for (std::size_t k = 0; k < target.size(); ++k) {
      const double d = std::abs((target[k] + off) - query[q]);
      if (d < best_diff) {
        best_diff = d;
        best = k;
      }
    }
    if (best_diff <= max_diff) {
      pairs.push_back(est_longer ? AssociatedPair{q, best} : AssociatedPair{best, q});
    }
  }
  return pairs;
}

void ExpectSame(const std::vector<AssociatedPair>& a, const std::vector<AssociatedPair>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].ref, b[k].ref) << k;
    EXPECT_EQ(a[k].est, b[k].est) << k;
  }
}

TEST(Association, MatchesBruteForceOnRandomStamps) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    std::uniform_int_distribution<int> size(0, 60);
    const int n_ref = size(rng);
    const int n_est = trial % 3 == 0 ? n_ref : size(rng);
    // Coarse grid (quarter seconds, exactly representable) produces duplicates and exact ties.
    std::uniform_int_distribution<int> tick(0, 80);
    std::uniform_real_distribution<double> jitter(-0.02, 0.02);
    const bool grid = trial % 2 == 0;
    std::vector<double> ref, est;
    for (int i = 0; i < n_ref; ++i)
      ref.push_back(1e3 + tick(rng) * 0.25 + (grid ? 0 : jitter(rng)));
    for (int i = 0; i < n_est; ++i)
      est.push_back(1e3 + tick(rng) * 0.25 + (grid ? 0 : jitter(rng)));
    if (trial % 5 == 0) std::sort(ref.begin(), ref.end());  // both sorted and unsorted inputs
    const double max_diff = grid ? 0.25 : 0.01 + 0.1 * (trial % 4);
    const double offset = trial % 7 == 0 ? 0.125 : 0.0;
    ExpectSame(AssociateStamps(ref, est, max_diff, offset), BruteForce(ref, est, max_diff, offset));
  }
}

TEST(Association, TiesGoToTheFirstIndexInFileOrder) {
  // 10.5 is exactly 0.25 from both 10.25 and 10.75.
  auto pairs = AssociateStamps({10.25, 10.75}, {10.5}, 0.3);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].ref, 0u);
  // Unsorted: the first in file order is 10.75.
  pairs = AssociateStamps({10.75, 10.25}, {10.5}, 0.3);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].ref, 0u);
  // Duplicate stamps: the first copy.
  pairs = AssociateStamps({9.0, 10.5, 10.5, 11.0}, {10.5}, 0.01);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].ref, 1u);
}

TEST(Association, GapsBeyondMaxDiffAreDroppedAndTheBoundIsInclusive) {
  const std::vector<double> ref = {0.0, 0.5, 1.0, 3.0, 3.5};
  const std::vector<double> est = {0.25, 2.0, 3.25};
  // 2.0 is 1.0 from its nearest neighbour: dropped; 0.25 and 3.25 are exactly 0.25 away: kept.
  auto pairs = AssociateStamps(ref, est, 0.25);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].est, 0u);
  EXPECT_EQ(pairs[0].ref, 0u);
  EXPECT_EQ(pairs[1].est, 2u);
  EXPECT_EQ(pairs[1].ref, 3u);
  EXPECT_TRUE(AssociateStamps(ref, est, 0.2).empty());
}

TEST(Association, ShorterTrajectoryIsTheQuerySide) {
  // Reference shorter: each reference stamp picks its nearest estimate stamp; an estimate pose may
  // be reused, pairs come in reference order.
  const std::vector<double> ref = {1.0, 1.004};
  const std::vector<double> est = {0.9, 1.001, 1.2};
  auto pairs = AssociateStamps(ref, est, 0.01);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].ref, 0u);
  EXPECT_EQ(pairs[0].est, 1u);
  EXPECT_EQ(pairs[1].ref, 1u);
  EXPECT_EQ(pairs[1].est, 1u);
}

TEST(Association, EqualLengthsQueryTheEstimate) {
  // Equal sizes: evo queries the second (estimate) trajectory. Both estimate stamps near 0 pair
  // with reference 0; querying the reference instead would give 2 pairs, not 3.
  const std::vector<double> ref = {0.0, 1.0, 2.0};
  const std::vector<double> est = {0.004, 0.006, 2.0};
  auto pairs = AssociateStamps(ref, est, 0.01);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0].ref, 0u);
  EXPECT_EQ(pairs[1].ref, 0u);
  EXPECT_EQ(pairs[2].ref, 2u);
  EXPECT_EQ(pairs[1].est, 1u);
}

TEST(Association, OffsetShiftsTheEstimate) {
  const std::vector<double> ref = {10.0, 11.0, 12.0, 13.0};
  const std::vector<double> est = {0.0, 1.0, 2.0};
  EXPECT_TRUE(AssociateStamps(ref, est, 0.01).empty());
  auto pairs = AssociateStamps(ref, est, 0.01, 11.0);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0].ref, 1u);
  EXPECT_EQ(pairs[2].ref, 3u);
}

TEST(Association, EmptyInputsGiveNoPairs) {
  EXPECT_TRUE(AssociateStamps({}, {1.0}, 1.0).empty());
  EXPECT_TRUE(AssociateStamps({1.0}, {}, 1.0).empty());
}

}  // namespace
}  // namespace vinsm
