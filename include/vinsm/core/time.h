#pragma once

#include <cstdint>

namespace vinsm {

/// Timestamps enter the system as int64 nanoseconds; math uses seconds as double.
inline double NsToSec(std::int64_t t_ns) { return static_cast<double>(t_ns) * 1e-9; }
/// Rounds to the nearest nanosecond.
inline std::int64_t SecToNs(double t_s) {
  const double ns = t_s * 1e9;
  return static_cast<std::int64_t>(ns >= 0.0 ? ns + 0.5 : ns - 0.5);
}

}  // namespace vinsm
