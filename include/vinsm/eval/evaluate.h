#pragma once

#include <limits>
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
  /// Motion onset (issue 19, docs/EVALUATION.md "Time to the first pose"): the first reference
  /// pose farther than this from the first reference position ...
  double motion_onset_m = 0.05;  ///< m
  /// ... or rotated more than this from the first reference orientation, whichever comes first.
  double motion_onset_deg = 5.0;  ///< deg
};

/// When the estimate starts, relative to the data and to the reference's motion (issue 19).
/// Stamps are the files' first rows (file order), the estimate's shifted by est_offset.
struct StartTimes {
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double data_start = kNone;  ///< s, stamp of the first reference pose
  double first_pose = kNone;  ///< s, stamp of the first estimate pose
  /// s, first reference stamp beyond either onset threshold; NaN if the reference never moves.
  double motion_onset = kNone;
  double FirstPoseFromStart() const { return first_pose - data_start; }
  double MotionOnsetFromStart() const { return motion_onset - data_start; }
  /// Negative when the estimate starts before the motion (the goal of a static start); NaN
  /// without an onset.
  double FirstPoseFromMotion() const { return first_pose - motion_onset; }
};

/// Start times of non-empty `ref` and `est` (throws vinsm::Error on an empty one).
StartTimes ComputeStartTimes(const Trajectory& ref, const Trajectory& est,
                             const EvalOptions& options);

struct Evaluation {
  std::size_t ref_poses = 0;  ///< input sizes before association
  std::size_t est_poses = 0;
  std::vector<AssociatedPair> pairs;
  Trajectory ref;          ///< associated reference poses
  Trajectory est_aligned;  ///< associated estimate poses after alignment
  Sim3Transform alignment;
  ApeResult ape;
  RpeResult rpe;
  StartTimes start;
};

/// Runs the pipeline. Throws vinsm::Error when no pose pair is associated (naming max_diff).
Evaluation EvaluateTrajectories(const Trajectory& ref, const Trajectory& est,
                                const EvalOptions& options);

/// Writes the evaluation as one JSON object:
/// {"ape": {stats}, "rpe": {"trans": {stats}, "rot_deg": {stats}, "delta", "unit", "all_pairs",
///  "pairs"}, "alignment": {"type", "scale", "R" (row-major 3x3), "t"}, "association": {...},
///  "start": {"data_start_s", "first_pose_s", "motion_onset_m", "motion_onset_deg",
///  "first_pose_from_start_s", "motion_onset_s", "first_pose_from_motion_s"},
///  "poses": {"t", "ref_xyz", "est_xyz", "ape"}, "rpe_pairs": {"i", "j", "t", "trans", "rot_deg"}}
/// where stats = {"rmse", "mean", "median", "std", "min", "max", "sse", "pairs"}; "poses" and
/// "rpe_pairs" hold the per-pose / per-pair detail read by scripts/plot_trajectory.py.
void WriteEvaluationJson(const Evaluation& evaluation, const EvalOptions& options,
                         JsonWriter* json);

}  // namespace vinsm
