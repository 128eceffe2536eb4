#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "vinsm/io/trajectory.h"

namespace vinsm {

/// Summary statistics of an error array, defined as evo's PE.get_all_statistics (numpy):
/// rmse = sqrt(mean(e^2)), std = population standard deviation (numpy.std, ddof = 0), median =
/// mean of the two middle values for an even count, sse = sum(e^2). All NaN when count == 0.
struct ErrorStats {
  double rmse = 0.0;
  double mean = 0.0;
  double median = 0.0;
  double std = 0.0;
  double min = 0.0;
  double max = 0.0;
  double sse = 0.0;
  std::size_t count = 0;
};
ErrorStats ComputeErrorStats(const std::vector<double>& errors);

/// Absolute pose error, translation part: e_i = ||p_est_i - p_ref_i|| (metres) for associated,
/// already aligned trajectories of equal length (evo_ape -r trans_part).
struct ApeResult {
  std::vector<double> errors;
  ErrorStats stats;
};
ApeResult ComputeApe(const Trajectory& ref, const Trajectory& est);

/// Unit of the RPE pair distance (evo_rpe --delta_unit m|f; seconds is a vinsm extension).
enum class DeltaUnit { kMeters, kFrames, kSeconds };
/// Parses "m", "f", "s"; throws vinsm::Error otherwise.
DeltaUnit ParseDeltaUnit(const std::string& name);
const char* DeltaUnitName(DeltaUnit unit);

struct RpeOptions {
  double delta = 1.0;
  DeltaUnit unit = DeltaUnit::kFrames;
  bool all_pairs = false;
  /// all_pairs with m/s: accept a pair when |distance - delta| <= rel_delta_tol * delta.
  double rel_delta_tol = 0.1;
  /// Select pairs on the reference instead of the (aligned) estimate (evo default: estimate).
  bool pairs_from_reference = false;
};

/// Index pairs (i, j), i < j, following evo's filters (docs/EVALUATION.md):
///  f: consecutive (0, d), (d, 2d), ...; all_pairs: every (i, i + d).
///  m: consecutive: ids are the poses where the path accumulated since the previous id (starting
///     at pose 0, which itself is not an id) reaches >= delta; pairs of consecutive ids.
///     all_pairs: for every i the j > i whose path distance from i is nearest to delta, kept if
///     within the tolerance.
///  s: as m with elapsed time t_j - t_i instead of path length, but the first id is pose 0.
/// Throws vinsm::Error for delta <= 0 or a non-integer frame delta.
std::vector<std::pair<std::size_t, std::size_t>> SelectRpePairs(const Trajectory& trajectory,
                                                                const RpeOptions& options);

/// Relative pose error E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) (Sturm et al., IROS 2012, eq. 1;
/// Q reference, P estimate): trans = ||t(E)|| metres, rot = angle(E) degrees.
struct RpeResult {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  std::vector<double> trans_errors;
  std::vector<double> rot_errors_deg;
  ErrorStats trans;
  ErrorStats rot_deg;
};
/// RPE of associated, aligned trajectories of equal length. An empty result (count 0) when the
/// delta selects no pair.
RpeResult ComputeRpe(const Trajectory& ref, const Trajectory& est, const RpeOptions& options);

}  // namespace vinsm
