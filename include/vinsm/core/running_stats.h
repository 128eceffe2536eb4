#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace vinsm {

/// Summary statistics of a stream of values in a fixed size, so that a process running for
/// hours keeps the same few kilobytes (issue 23): count, sum, mean, population standard
/// deviation (Welford's running moments; Chan et al.'s pairwise update for Merge), exact min and
/// max, and nearest-rank percentiles from a fixed log-spaced histogram. No heap memory: the bins
/// are a std::array, the type is trivially copyable.
///
/// Histogram: kBins bins of equal ratio rho = (kHighest / kLowest)^(1 / kBins) = 1.0200 between
/// kLowest and kHighest (for milliseconds: 1 us to 100 s), plus one underflow bin (values below
/// kLowest, zero included) and one overflow bin (kHighest and above).
///
/// Percentile(p) is the nearest-rank percentile: the value of rank ceil(p n) (1-based, clamped
/// to [1, n]) among the n values sorted ascending. It returns a representative of the bin that
/// holds that value, clamped to [min, max]: the bin's geometric centre for a regular bin, min
/// for the underflow bin, max for the overflow bin. Error bound, v the exact nearest-rank value:
/// - kLowest <= v < kHighest: |Percentile(p) - v| <= RelativeError() * v, where
///   RelativeError() = sqrt(rho) - 1 = 0.995 %;
/// - v < kLowest: |Percentile(p) - v| < kLowest - min (0 <= min: below 1 us for ms);
/// - v >= kHighest: |Percentile(p) - v| <= max - kHighest.
/// Values that are all equal give that value exactly (the clamp to [min, max]).
class RunningStats {
 public:
  static constexpr double kLowest = 1e-3;  ///< lower edge of the first regular bin
  static constexpr double kHighest = 1e5;  ///< upper edge of the last regular bin
  static constexpr int kBins = 930;        ///< regular bins: ratio 10^(8 / 930) = 1.0200

  /// The percentile error bound for values in [kLowest, kHighest): sqrt(rho) - 1.
  static double RelativeError();

  /// One value; it must be finite (an internal measurement such as a duration or a count).
  void Add(double x);
  /// Adds every value `other` saw, as if they had been added to this one.
  void Merge(const RunningStats& other);

  std::uint64_t count() const { return count_; }
  bool empty() const { return count_ == 0; }
  double sum() const { return sum_; }
  /// sum / count (0 when empty).
  double mean() const { return count_ ? sum_ / static_cast<double>(count_) : 0.0; }
  /// Population standard deviation (divides by count; 0 when empty).
  double stddev() const;
  double min() const { return count_ ? min_ : 0.0; }  ///< exact; 0 when empty
  double max() const { return count_ ? max_ : 0.0; }  ///< exact; 0 when empty
  /// Nearest-rank percentile, p in (0, 1] (see the class comment for the bound); 0 when empty.
  double Percentile(double p) const;

 private:
  std::uint64_t count_ = 0;
  double sum_ = 0.0;
  double mean_ = 0.0;  // Welford's running mean, for m2_ (mean() is sum_ / count_)
  double m2_ = 0.0;    // sum of squared deviations from mean_
  double min_ = 0.0;
  double max_ = 0.0;
  std::array<std::uint64_t, kBins + 2> bins_{};  // [0] underflow, [1..kBins], [kBins + 1] overflow
};

}  // namespace vinsm
