#include "vinsm/eval/association.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace vinsm {

std::vector<AssociatedPair> AssociateStamps(const std::vector<double>& ref_stamps,
                                            const std::vector<double>& est_stamps, double max_diff,
                                            double est_offset) {
  // evo: the second (estimate) trajectory is the longer one only when strictly longer.
  const bool est_longer = est_stamps.size() > ref_stamps.size();
  const std::vector<double>& query = est_longer ? ref_stamps : est_stamps;
  const std::vector<double>& target = est_longer ? est_stamps : ref_stamps;
  // evo shifts the longer side: by +offset when it is the estimate, by -offset otherwise.
  const double target_offset = est_longer ? est_offset : -est_offset;

  std::vector<AssociatedPair> pairs;
  if (query.empty() || target.empty()) return pairs;
  pairs.reserve(query.size());

  // Target stamps (shifted exactly as evo does: stamp + offset) in ascending order; ties keep
  // file order so that the first of equal stamps is the lowest index.
  std::vector<std::size_t> order(target.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::vector<double> shifted(target.size());
  for (std::size_t k = 0; k < target.size(); ++k) shifted[k] = target[k] + target_offset;
  std::stable_sort(order.begin(), order.end(),
                   [&shifted](std::size_t a, std::size_t b) { return shifted[a] < shifted[b]; });
  std::vector<double> sorted(target.size());
  for (std::size_t k = 0; k < order.size(); ++k) sorted[k] = shifted[order[k]];

  const auto diff_at = [&sorted](std::size_t k, double stamp) {
    return std::abs(sorted[k] - stamp);
  };
  const std::size_t n = sorted.size();
  for (std::size_t qi = 0; qi < query.size(); ++qi) {
    const double stamp = query[qi];
    const std::size_t upper = static_cast<std::size_t>(
        std::lower_bound(sorted.begin(), sorted.end(), stamp) - sorted.begin());
    // |fl(s - stamp)| is monotone on either side of `upper`, so every stamp at the minimum
    // difference is in one contiguous run around it.
    double best = HUGE_VAL;
    if (upper < n) best = diff_at(upper, stamp);
    if (upper > 0) best = std::min(best, diff_at(upper - 1, stamp));
    if (!(best <= max_diff)) continue;
    std::size_t first = upper;
    while (first > 0 && diff_at(first - 1, stamp) == best) --first;
    std::size_t best_index = target.size();
    for (std::size_t k = first; k < n && diff_at(k, stamp) <= best; ++k) {
      if (diff_at(k, stamp) == best) best_index = std::min(best_index, order[k]);
    }
    pairs.push_back(est_longer ? AssociatedPair{qi, best_index} : AssociatedPair{best_index, qi});
  }
  return pairs;
}

std::vector<AssociatedPair> AssociateTrajectories(const Trajectory& ref, const Trajectory& est,
                                                  double max_diff, double est_offset) {
  std::vector<double> ref_stamps(ref.size());
  std::vector<double> est_stamps(est.size());
  for (std::size_t i = 0; i < ref.size(); ++i) ref_stamps[i] = ref[i].t;
  for (std::size_t i = 0; i < est.size(); ++i) est_stamps[i] = est[i].t;
  return AssociateStamps(ref_stamps, est_stamps, max_diff, est_offset);
}

}  // namespace vinsm
