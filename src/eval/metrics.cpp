#include "vinsm/eval/metrics.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "vinsm/core/error.h"

namespace vinsm {
namespace {

using IndexPairs = std::vector<std::pair<std::size_t, std::size_t>>;

/// Consecutive pairs of an id list.
IndexPairs ChainPairs(const std::vector<std::size_t>& ids) {
  IndexPairs pairs;
  for (std::size_t k = 1; k < ids.size(); ++k) pairs.emplace_back(ids[k - 1], ids[k]);
  return pairs;
}

/// For every i, the j > i whose `value[j] - value[i]` (non-decreasing in j) is nearest to delta,
/// the lowest such j on ties (np.argmin), kept when within tol. O(n log n).
IndexPairs NearestDeltaPairs(const std::vector<double>& value, double delta, double tol) {
  IndexPairs pairs;
  const std::size_t n = value.size();
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double base = value[i];
    const auto residual = [&](std::size_t j) { return std::abs((value[j] - base) - delta); };
    // First j > i with (value[j] - base) - delta >= 0, found on the monotone float expression.
    std::size_t lo = i + 1;
    std::size_t hi = n;
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if ((value[mid] - base) - delta < 0.0) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    std::size_t best = lo;
    if (lo > i + 1 && (lo == n || residual(lo - 1) <= residual(lo))) {
      best = lo - 1;
      while (best > i + 1 && residual(best - 1) == residual(best)) --best;
    }
    if (residual(best) > tol) continue;
    pairs.emplace_back(i, best);
  }
  return pairs;
}

double RotationAngleDeg(const Eigen::Quaterniond& q) {
  const double angle = 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
  return angle * 180.0 / M_PI;
}

}  // namespace

ErrorStats ComputeErrorStats(const std::vector<double>& errors) {
  ErrorStats s;
  s.count = errors.size();
  if (errors.empty()) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.rmse = s.mean = s.median = s.std = s.min = s.max = s.sse = nan;
    return s;
  }
  const double n = static_cast<double>(errors.size());
  double sum = 0.0;
  s.sse = 0.0;
  s.min = errors.front();
  s.max = errors.front();
  for (const double e : errors) {
    sum += e;
    s.sse += e * e;
    s.min = std::min(s.min, e);
    s.max = std::max(s.max, e);
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(s.sse / n);
  double var = 0.0;
  for (const double e : errors) var += (e - s.mean) * (e - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> sorted = errors;
  const std::size_t mid = sorted.size() / 2;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(mid), sorted.end());
  s.median = sorted[mid];
  if (sorted.size() % 2 == 0) {
    const double lower =
        *std::max_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(mid));
    s.median = (lower + s.median) / 2.0;
  }
  return s;
}

ApeResult ComputeApe(const Trajectory& ref, const Trajectory& est) {
  assert(ref.size() == est.size());
  ApeResult result;
  result.errors.resize(ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) {
    result.errors[i] = (est[i].T_w_b.p - ref[i].T_w_b.p).norm();
  }
  result.stats = ComputeErrorStats(result.errors);
  return result;
}

DeltaUnit ParseDeltaUnit(const std::string& name) {
  if (name == "m") return DeltaUnit::kMeters;
  if (name == "f") return DeltaUnit::kFrames;
  if (name == "s") return DeltaUnit::kSeconds;
  throw Error("unknown RPE delta unit '" + name + "': expected m, f or s");
}

const char* DeltaUnitName(DeltaUnit unit) {
  switch (unit) {
    case DeltaUnit::kMeters:
      return "m";
    case DeltaUnit::kFrames:
      return "f";
    case DeltaUnit::kSeconds:
      return "s";
  }
  return "unknown";
}

std::vector<std::pair<std::size_t, std::size_t>> SelectRpePairs(const Trajectory& trajectory,
                                                                const RpeOptions& options) {
  const double delta = options.delta;
  if (!(delta > 0.0) || !std::isfinite(delta)) {
    throw Error(fmt::format("RPE delta must be a positive number, got {}", delta));
  }
  const std::size_t n = trajectory.size();
  IndexPairs pairs;
  if (n < 2) return pairs;
  const double tol = options.rel_delta_tol * delta;

  switch (options.unit) {
    case DeltaUnit::kFrames: {
      if (delta != std::floor(delta)) {
        throw Error(fmt::format("RPE delta in frames must be an integer, got {}", delta));
      }
      // A delta beyond the trajectory selects nothing; clamping keeps the cast defined.
      const auto d = static_cast<std::size_t>(std::min(delta, static_cast<double>(n)));
      if (options.all_pairs) {
        for (std::size_t i = 0; i + d < n; ++i) pairs.emplace_back(i, i + d);
        return pairs;
      }
      std::vector<std::size_t> ids;
      for (std::size_t i = 0; i < n; i += d) ids.push_back(i);
      return ChainPairs(ids);
    }
    case DeltaUnit::kMeters: {
      if (options.all_pairs) {
        std::vector<double> distance(n, 0.0);
        for (std::size_t i = 1; i < n; ++i) {
          distance[i] =
              distance[i - 1] + (trajectory[i].T_w_b.p - trajectory[i - 1].T_w_b.p).norm();
        }
        return NearestDeltaPairs(distance, delta, tol);
      }
      // evo's filter_pairs_by_path: pose 0 only starts the path count, it is not an id itself.
      std::vector<std::size_t> ids;
      double path = 0.0;
      for (std::size_t i = 1; i < n; ++i) {
        path += (trajectory[i].T_w_b.p - trajectory[i - 1].T_w_b.p).norm();
        if (path >= delta) {
          ids.push_back(i);
          path = 0.0;
        }
      }
      return ChainPairs(ids);
    }
    case DeltaUnit::kSeconds: {
      if (options.all_pairs) {
        std::vector<double> stamps(n);
        for (std::size_t i = 0; i < n; ++i) stamps[i] = trajectory[i].t;
        return NearestDeltaPairs(stamps, delta, tol);
      }
      std::vector<std::size_t> ids{0};
      for (std::size_t i = 1; i < n; ++i) {
        if (trajectory[i].t - trajectory[ids.back()].t >= delta) ids.push_back(i);
      }
      return ChainPairs(ids);
    }
  }
  return pairs;
}

RpeResult ComputeRpe(const Trajectory& ref, const Trajectory& est, const RpeOptions& options) {
  assert(ref.size() == est.size());
  RpeResult result;
  result.pairs = SelectRpePairs(options.pairs_from_reference ? ref : est, options);
  result.trans_errors.reserve(result.pairs.size());
  result.rot_errors_deg.reserve(result.pairs.size());
  for (const auto& [i, j] : result.pairs) {
    const Pose3 Q_rel = ref[i].T_w_b.Inverse() * ref[j].T_w_b;
    const Pose3 P_rel = est[i].T_w_b.Inverse() * est[j].T_w_b;
    const Pose3 E = Q_rel.Inverse() * P_rel;
    result.trans_errors.push_back(E.p.norm());
    result.rot_errors_deg.push_back(RotationAngleDeg(E.q));
  }
  result.trans = ComputeErrorStats(result.trans_errors);
  result.rot_deg = ComputeErrorStats(result.rot_errors_deg);
  return result;
}

}  // namespace vinsm
