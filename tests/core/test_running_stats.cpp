#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <type_traits>
#include <vector>

#include "vinsm/core/running_stats.h"

namespace vinsm {
namespace {

// The exact nearest-rank percentile: rank ceil(p n), 1-based, of the sorted values.
double NearestRank(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto n = static_cast<double>(v.size());
  const auto rank = static_cast<std::size_t>(std::clamp(std::ceil(p * n), 1.0, n));
  return v[rank - 1];
}

constexpr double kPercentiles[] = {0.01, 0.25, 0.5, 0.9, 0.95, 0.99, 1.0};

// Every percentile within the documented bound of the exact value; the moments exact up to
// rounding. Returns the largest relative error seen.
double CheckAgainstExact(const std::vector<double>& values) {
  RunningStats s;
  for (double x : values) s.Add(x);
  EXPECT_EQ(s.count(), values.size());
  double sum = 0.0;
  for (double x : values) sum += x;
  const double mean = sum / static_cast<double>(values.size());
  double m2 = 0.0;
  for (double x : values) m2 += (x - mean) * (x - mean);
  EXPECT_DOUBLE_EQ(s.sum(), sum);
  EXPECT_DOUBLE_EQ(s.mean(), mean);
  EXPECT_NEAR(s.stddev(), std::sqrt(m2 / static_cast<double>(values.size())), 1e-9 * mean);
  EXPECT_EQ(s.min(), *std::min_element(values.begin(), values.end()));
  EXPECT_EQ(s.max(), *std::max_element(values.begin(), values.end()));
  double worst = 0.0;
  for (double p : kPercentiles) {
    const double exact = NearestRank(values, p);
    const double error = std::abs(s.Percentile(p) - exact) / exact;
    // 1e-12: the bin edges are computed in floating point.
    EXPECT_LE(error, RunningStats::RelativeError() + 1e-12) << "p = " << p << ", exact " << exact;
    worst = std::max(worst, error);
  }
  return worst;
}

TEST(RunningStats, ResolutionIsAboutOnePercent) {
  EXPECT_NEAR(RunningStats::RelativeError(), 0.00995, 1e-5);
  // No heap memory: copying the stats is copying its bytes.
  EXPECT_TRUE(std::is_trivially_copyable<RunningStats>::value);
}

TEST(RunningStats, LognormalPercentilesWithinTheBound) {
  std::mt19937 rng(23);
  std::lognormal_distribution<double> times(std::log(5.0), 1.0);  // ms: median 5, long tail
  std::vector<double> values(20000);
  for (double& x : values) x = times(rng);
  const double worst = CheckAgainstExact(values);
  // The bound is reached, not just loosely respected: the bins really are ~2 % wide.
  EXPECT_GT(worst, 0.2 * RunningStats::RelativeError());
}

TEST(RunningStats, UniformPercentilesWithinTheBound) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> times(0.01, 40.0);
  std::vector<double> values(5001);
  for (double& x : values) x = times(rng);
  CheckAgainstExact(values);
}

// A histogram that put values into the wrong bins (or counted ranks wrongly) would be caught:
// the percentiles of values spread over six decades follow the sorted values one by one.
TEST(RunningStats, PercentilesFollowTheSortedValuesOverDecades) {
  std::vector<double> values;
  for (int i = 0; i < 600; ++i) values.push_back(2e-3 * std::pow(10.0, i / 100.0));
  std::mt19937 rng(3);
  std::shuffle(values.begin(), values.end(), rng);
  RunningStats s;
  for (double x : values) s.Add(x);
  std::sort(values.begin(), values.end());
  for (std::size_t k = 1; k <= values.size(); ++k) {
    // (k - 0.5) / n: ceil(p n) = k without rounding doubts.
    const double p = (static_cast<double>(k) - 0.5) / static_cast<double>(values.size());
    EXPECT_NEAR(s.Percentile(p), values[k - 1], RunningStats::RelativeError() * values[k - 1])
        << "rank " << k;
  }
}

TEST(RunningStats, AllEqualValuesAreExact) {
  for (double v : {0.0, 4e-4, 1e-3, 3.7, 12.0, 5e5}) {
    RunningStats s;
    for (int i = 0; i < 100; ++i) s.Add(v);
    for (double p : kPercentiles) EXPECT_EQ(s.Percentile(p), v) << v << " at p = " << p;
    EXPECT_NEAR(s.mean(), v, 1e-12 * v);  // sum / count: the sum rounds
    EXPECT_EQ(s.min(), v);
    EXPECT_EQ(s.max(), v);
    EXPECT_NEAR(s.stddev(), 0.0, 1e-12 * v);
  }
}

TEST(RunningStats, EmptyIsAllZeros) {
  const RunningStats s;
  EXPECT_TRUE(s.empty());
  EXPECT_EQ(s.count(), 0u);
  EXPECT_EQ(s.sum(), 0.0);
  EXPECT_EQ(s.mean(), 0.0);
  EXPECT_EQ(s.stddev(), 0.0);
  EXPECT_EQ(s.min(), 0.0);
  EXPECT_EQ(s.max(), 0.0);
  EXPECT_EQ(s.Percentile(0.5), 0.0);
  RunningStats t;
  t.Add(2.0);
  t.Merge(s);  // merging nothing changes nothing
  EXPECT_EQ(t.count(), 1u);
  EXPECT_EQ(t.Percentile(0.99), 2.0);
}

// Under- and overflow bins: min and max represent them, ranks still count them.
TEST(RunningStats, OutOfRangeValuesUseMinAndMax) {
  RunningStats s;
  s.Add(0.0);
  s.Add(0.0);
  s.Add(1.0);
  s.Add(2e5);
  EXPECT_EQ(s.Percentile(0.25), 0.0);
  EXPECT_EQ(s.Percentile(0.5), 0.0);
  EXPECT_NEAR(s.Percentile(0.75), 1.0, RunningStats::RelativeError());
  EXPECT_EQ(s.Percentile(1.0), 2e5);
}

TEST(RunningStats, MergeEqualsOneStatsOverBoth) {
  std::mt19937 rng(11);
  std::lognormal_distribution<double> a_times(std::log(2.0), 0.5);
  std::uniform_real_distribution<double> b_times(10.0, 30.0);
  RunningStats a;
  RunningStats b;
  RunningStats both;
  for (int i = 0; i < 3000; ++i) {
    const double x = a_times(rng);
    a.Add(x);
    both.Add(x);
  }
  for (int i = 0; i < 1000; ++i) {
    const double x = b_times(rng);
    b.Add(x);
    both.Add(x);
  }
  RunningStats merged = a;
  merged.Merge(b);
  EXPECT_EQ(merged.count(), both.count());
  EXPECT_NEAR(merged.sum(), both.sum(), 1e-9 * both.sum());
  EXPECT_NEAR(merged.mean(), both.mean(), 1e-12 * both.mean());
  EXPECT_NEAR(merged.stddev(), both.stddev(), 1e-9 * both.stddev());
  EXPECT_EQ(merged.min(), both.min());
  EXPECT_EQ(merged.max(), both.max());
  for (double p : kPercentiles) EXPECT_EQ(merged.Percentile(p), both.Percentile(p)) << p;
  // The merged p50 lies in a's range, its p95 in b's: both halves are really in there.
  EXPECT_LT(merged.Percentile(0.5), 10.0);
  EXPECT_GE(merged.Percentile(0.95), 10.0);
  RunningStats empty;
  empty.Merge(a);
  EXPECT_EQ(empty.count(), a.count());
  EXPECT_EQ(empty.Percentile(0.5), a.Percentile(0.5));
}

}  // namespace
}  // namespace vinsm
