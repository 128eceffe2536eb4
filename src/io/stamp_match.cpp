#include "vinsm/io/stamp_match.h"

#include <algorithm>
#include <cstdlib>

namespace vinsm {

std::vector<std::size_t> MatchNearestStamps(const std::vector<std::int64_t>& a,
                                            const std::vector<std::int64_t>& b,
                                            std::int64_t tol_ns) {
  std::vector<std::size_t> partner(a.size(), kNoMatch);
  std::size_t j = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    while (j + 1 < b.size() && b[j + 1] <= a[i]) ++j;
    std::size_t best = kNoMatch;
    std::int64_t best_dt = tol_ns;
    for (std::size_t k = j; k < std::min(j + 2, b.size()); ++k) {
      const std::int64_t dt = std::abs(b[k] - a[i]);
      if (dt <= best_dt && (best == kNoMatch || dt < best_dt)) {
        best = k;
        best_dt = dt;
      }
    }
    partner[i] = best;
  }
  std::vector<std::size_t> winner(b.size(), kNoMatch);
  const auto dt = [&](std::size_t ai) { return std::abs(b[partner[ai]] - a[ai]); };
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (partner[i] == kNoMatch) continue;
    std::size_t& w = winner[partner[i]];
    if (w == kNoMatch || dt(i) < dt(w)) w = i;
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (partner[i] != kNoMatch && winner[partner[i]] != i) partner[i] = kNoMatch;
  }
  return partner;
}

}  // namespace vinsm
