#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace vinsm {

/// No partner (see MatchNearestStamps).
constexpr std::size_t kNoMatch = std::numeric_limits<std::size_t>::max();

/// Pairs two stamp-sorted streams (stereo left/right, RGB-D colour/depth) one-to-one: for each
/// stamp of `a` the index of its partner in `b`, or kNoMatch. The partner is the nearest stamp
/// within tol_ns; a `b` wanted by several `a` goes to the nearest (the earlier at equal distance).
/// Used by the bag readers, which must pair messages recorded separately.
std::vector<std::size_t> MatchNearestStamps(const std::vector<std::int64_t>& a,
                                            const std::vector<std::int64_t>& b,
                                            std::int64_t tol_ns);

}  // namespace vinsm
