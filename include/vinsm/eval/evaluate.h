#pragma once

#include <string>

#include "vinsm/eval/alignment.h"
#include "vinsm/eval/association.h"
#include "vinsm/eval/metrics.h"
#include "vinsm/io/json_writer.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {

/// The evo_ape / evo_rpe pipeline: associate by time, align the estimate onto the reference,
/// compute APE (translation) and RPE.
struct EvalOptions {
  double max_diff = 0.01;   ///< s, association tolerance (evo --t_max_diff)
  double est_offset = 0.0;  ///< s, added to estimate stamps (evo --t_offset)
  AlignmentType alignment = AlignmentType::kSe3;
  RpeOptions rpe;
};

struct Evaluation {
  std::size_t ref_poses = 0;  ///< input sizes before association
  std::size_t est_poses = 0;
  std::vector<AssociatedPair> pairs;
  Trajectory ref;          ///< associated reference poses
  Trajectory est_aligned;  ///< associated estimate poses after alignment
  Sim3Transform alignment;
  ApeResult ape;
  RpeResult rpe;
};

/// Runs the pipeline. Throws vinsm::Error when no pose pair is associated (naming max_diff).
Evaluation EvaluateTrajectories(const Trajectory& ref, const Trajectory& est,
                                const EvalOptions& options);

/// Writes the evaluation as one JSON object:
/// {"ape": {stats}, "rpe": {"trans": {stats}, "rot_deg": {stats}, "delta", "unit", "all_pairs",
///  "pairs"}, "alignment": {"type", "scale", "R" (row-major 3x3), "t"}, "association": {...},
///  "poses": {"t", "ref_xyz", "est_xyz", "ape"}, "rpe_pairs": {"i", "j", "t", "trans", "rot_deg"}}
/// where stats = {"rmse", "mean", "median", "std", "min", "max", "sse", "pairs"}; "poses" and
/// "rpe_pairs" hold the per-pose / per-pair detail read by scripts/plot_trajectory.py.
void WriteEvaluationJson(const Evaluation& evaluation, const EvalOptions& options,
                         JsonWriter* json);

}  // namespace vinsm
