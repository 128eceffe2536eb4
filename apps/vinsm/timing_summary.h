#pragma once

#include <algorithm>
#include <numeric>
#include <vector>

namespace vinsm::cli {

/// Mean, 95th percentile (nearest rank below) and maximum of per-frame times; zeros if empty.
struct TimingSummary {
  double mean = 0.0;
  double p95 = 0.0;
  double max = 0.0;
};

inline TimingSummary SummarizeTimes(std::vector<double> ms) {
  TimingSummary q;
  if (ms.empty()) return q;
  std::sort(ms.begin(), ms.end());
  q.mean = std::accumulate(ms.begin(), ms.end(), 0.0) / static_cast<double>(ms.size());
  q.p95 = ms[static_cast<std::size_t>(0.95 * static_cast<double>(ms.size() - 1))];
  q.max = ms.back();
  return q;
}

}  // namespace vinsm::cli
