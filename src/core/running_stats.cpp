#include "vinsm/core/running_stats.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace vinsm {
namespace {

// ln(rho): the width of one regular bin on the log axis.
double LogStep() {
  return std::log(RunningStats::kHighest / RunningStats::kLowest) / RunningStats::kBins;
}

// Index into the bins: 0 underflow, 1..kBins regular, kBins + 1 overflow.
std::size_t BinOf(double x) {
  if (x < RunningStats::kLowest) return 0;
  if (x >= RunningStats::kHighest) return RunningStats::kBins + 1;
  const double k = std::floor(std::log(x / RunningStats::kLowest) / LogStep());
  // Rounding at the top edge may give kBins; the value still belongs to the last bin.
  return 1 + static_cast<std::size_t>(std::clamp(k, 0.0, RunningStats::kBins - 1.0));
}

}  // namespace

double RunningStats::RelativeError() { return std::expm1(0.5 * LogStep()); }

void RunningStats::Add(double x) {
  assert(std::isfinite(x));
  ++count_;
  sum_ += x;
  // Welford: numerically stable running variance.
  const double delta = x - mean_;
  mean_ += delta / static_cast<double>(count_);
  m2_ += delta * (x - mean_);
  min_ = count_ == 1 ? x : std::min(min_, x);
  max_ = count_ == 1 ? x : std::max(max_, x);
  ++bins_[BinOf(x)];
}

void RunningStats::Merge(const RunningStats& other) {
  if (other.count_ == 0) return;
  if (count_ == 0) {
    *this = other;
    return;
  }
  const double n_a = static_cast<double>(count_);
  const double n_b = static_cast<double>(other.count_);
  const double n = n_a + n_b;
  const double delta = other.mean_ - mean_;
  mean_ += delta * n_b / n;
  m2_ += other.m2_ + delta * delta * n_a * n_b / n;
  count_ += other.count_;
  sum_ += other.sum_;
  min_ = std::min(min_, other.min_);
  max_ = std::max(max_, other.max_);
  for (std::size_t i = 0; i < bins_.size(); ++i) bins_[i] += other.bins_[i];
}

double RunningStats::stddev() const {
  return count_ ? std::sqrt(std::max(0.0, m2_ / static_cast<double>(count_))) : 0.0;
}

double RunningStats::Percentile(double p) const {
  if (count_ == 0) return 0.0;
  const double n = static_cast<double>(count_);
  const auto rank = static_cast<std::uint64_t>(std::clamp(std::ceil(p * n), 1.0, n));  // 1-based
  std::uint64_t seen = 0;
  std::size_t bin = 0;
  for (; bin + 1 < bins_.size(); ++bin) {
    seen += bins_[bin];
    if (seen >= rank) break;
  }
  if (bin == 0) return min_;
  if (bin == kBins + 1) return max_;
  const double centre = kLowest * std::exp((static_cast<double>(bin) - 0.5) * LogStep());
  return std::clamp(centre, min_, max_);
}

}  // namespace vinsm
