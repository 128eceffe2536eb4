#pragma once

#include <cstddef>
#include <vector>

#include "vinsm/io/trajectory.h"

namespace vinsm {

/// One associated pose pair: index into the reference and into the estimate.
struct AssociatedPair {
  std::size_t ref = 0;
  std::size_t est = 0;
};

/// Timestamp association with the semantics of current evo sync.associate_trajectories
/// (nearest_time): the trajectory with FEWER poses is the query side (on equal counts the estimate
/// is); for each of its stamps, in its order, the nearest stamp of the other trajectory is taken
/// (on exactly equal |difference| the lowest index in file order wins, like np.argmin) and the pair
/// is kept when |difference| <= max_diff. Poses of the longer side may be used by several pairs.
/// Estimate stamps are shifted by `est_offset` seconds (evo's --t_offset), the arithmetic done as
/// evo does it. Pairs are returned in the order of the query side. O((n + m) log m); stamps need
/// not be sorted.
std::vector<AssociatedPair> AssociateStamps(const std::vector<double>& ref_stamps,
                                            const std::vector<double>& est_stamps, double max_diff,
                                            double est_offset = 0.0);
/// AssociateStamps on the stamps of two trajectories.
std::vector<AssociatedPair> AssociateTrajectories(const Trajectory& ref, const Trajectory& est,
                                                  double max_diff, double est_offset = 0.0);

}  // namespace vinsm
