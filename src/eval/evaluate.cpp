#include "vinsm/eval/evaluate.h"

#include <cmath>

#include <fmt/format.h>

#include "vinsm/core/error.h"

namespace vinsm {
namespace {

std::string Span(const Trajectory& trajectory) {
  if (trajectory.empty()) return "no poses";
  return fmt::format("{} poses, t {:.6f}..{:.6f} s", trajectory.size(), trajectory.front().t,
                     trajectory.back().t);
}

void WriteStats(const ErrorStats& s, JsonWriter* json) {
  json->BeginObject();
  json->Key("rmse");
  json->Double(s.rmse);
  json->Key("mean");
  json->Double(s.mean);
  json->Key("median");
  json->Double(s.median);
  json->Key("std");
  json->Double(s.std);
  json->Key("min");
  json->Double(s.min);
  json->Key("max");
  json->Double(s.max);
  json->Key("sse");
  json->Double(s.sse);
  json->Key("pairs");
  json->Int(static_cast<std::int64_t>(s.count));
  json->EndObject();
}

void WritePositions(const Trajectory& trajectory, JsonWriter* json) {
  json->BeginArray();
  for (const StampedPose& pose : trajectory) json->DoubleArray(pose.T_w_b.p.data(), 3);
  json->EndArray();
}

}  // namespace

StartTimes ComputeStartTimes(const Trajectory& ref, const Trajectory& est,
                             const EvalOptions& options) {
  if (ref.empty() || est.empty()) {
    throw Error(fmt::format("start times need poses: reference has {}, estimate has {}", Span(ref),
                            Span(est)));
  }
  StartTimes start;
  start.data_start = ref.front().t;
  start.first_pose = est.front().t + options.est_offset;
  const Pose3& first = ref.front().T_w_b;
  const double max_angle_rad = options.motion_onset_deg * M_PI / 180.0;
  for (const StampedPose& pose : ref) {
    if ((pose.T_w_b.p - first.p).norm() > options.motion_onset_m ||
        pose.T_w_b.q.angularDistance(first.q) > max_angle_rad) {
      start.motion_onset = pose.t;
      break;
    }
  }
  return start;
}

Evaluation EvaluateTrajectories(const Trajectory& ref, const Trajectory& est,
                                const EvalOptions& options) {
  Evaluation ev;
  ev.ref_poses = ref.size();
  ev.est_poses = est.size();
  ev.pairs = AssociateTrajectories(ref, est, options.max_diff, options.est_offset);
  if (ev.pairs.empty()) {
    throw Error(
        fmt::format("no pose pairs associated: reference has {}, estimate has {}; no stamps within "
                    "max_diff {} s (estimate offset {} s)",
                    Span(ref), Span(est), options.max_diff, options.est_offset));
  }
  const std::size_t n = ev.pairs.size();
  ev.ref.reserve(n);
  ev.est_aligned.reserve(n);
  Eigen::Matrix3Xd ref_xyz(3, static_cast<Eigen::Index>(n));
  Eigen::Matrix3Xd est_xyz(3, static_cast<Eigen::Index>(n));
  for (std::size_t k = 0; k < n; ++k) {
    ev.ref.push_back(ref[ev.pairs[k].ref]);
    ev.est_aligned.push_back(est[ev.pairs[k].est]);
    ref_xyz.col(static_cast<Eigen::Index>(k)) = ev.ref.back().T_w_b.p;
    est_xyz.col(static_cast<Eigen::Index>(k)) = ev.est_aligned.back().T_w_b.p;
  }
  ev.alignment = ComputeAlignment(options.alignment, est_xyz, ref_xyz);
  TransformTrajectory(ev.alignment, &ev.est_aligned);
  ev.ape = ComputeApe(ev.ref, ev.est_aligned);
  ev.rpe = ComputeRpe(ev.ref, ev.est_aligned, options.rpe);
  ev.start = ComputeStartTimes(ref, est, options);
  return ev;
}

void WriteEvaluationJson(const Evaluation& ev, const EvalOptions& options, JsonWriter* json) {
  json->BeginObject();
  json->Key("ape");
  WriteStats(ev.ape.stats, json);

  json->Key("rpe");
  json->BeginObject();
  json->Key("trans");
  WriteStats(ev.rpe.trans, json);
  json->Key("rot_deg");
  WriteStats(ev.rpe.rot_deg, json);
  json->Key("delta");
  json->Double(options.rpe.delta);
  json->Key("unit");
  json->String(DeltaUnitName(options.rpe.unit));
  json->Key("all_pairs");
  json->Bool(options.rpe.all_pairs);
  json->Key("pairs_from_reference");
  json->Bool(options.rpe.pairs_from_reference);
  json->Key("pairs");
  json->Int(static_cast<std::int64_t>(ev.rpe.pairs.size()));
  json->EndObject();

  json->Key("alignment");
  json->BeginObject();
  json->Key("type");
  json->String(AlignmentTypeName(options.alignment));
  json->Key("scale");
  json->Double(ev.alignment.scale);
  json->Key("R");
  json->BeginArray();
  for (int r = 0; r < 3; ++r) {
    const Eigen::Vector3d row = ev.alignment.R.row(r).transpose();
    json->DoubleArray(row.data(), 3);
  }
  json->EndArray();
  json->Key("t");
  json->DoubleArray(ev.alignment.t.data(), 3);
  json->EndObject();

  json->Key("association");
  json->BeginObject();
  json->Key("max_diff");
  json->Double(options.max_diff);
  json->Key("est_offset");
  json->Double(options.est_offset);
  json->Key("ref_poses");
  json->Int(static_cast<std::int64_t>(ev.ref_poses));
  json->Key("est_poses");
  json->Int(static_cast<std::int64_t>(ev.est_poses));
  json->Key("pairs");
  json->Int(static_cast<std::int64_t>(ev.pairs.size()));
  json->EndObject();

  json->Key("start");
  json->BeginObject();
  json->Key("data_start_s");
  json->Double(ev.start.data_start);
  json->Key("first_pose_s");
  json->Double(ev.start.first_pose);
  json->Key("motion_onset_m");
  json->Double(options.motion_onset_m);
  json->Key("motion_onset_deg");
  json->Double(options.motion_onset_deg);
  json->Key("first_pose_from_start_s");
  json->Double(ev.start.FirstPoseFromStart());
  json->Key("motion_onset_s");
  json->Double(ev.start.MotionOnsetFromStart());
  json->Key("first_pose_from_motion_s");
  json->Double(ev.start.FirstPoseFromMotion());
  json->EndObject();

  json->Key("poses");
  json->BeginObject();
  json->Key("t");
  std::vector<double> buffer(ev.ref.size());
  for (std::size_t k = 0; k < ev.ref.size(); ++k) buffer[k] = ev.ref[k].t;
  json->DoubleArray(buffer.data(), buffer.size());
  json->Key("ref_xyz");
  WritePositions(ev.ref, json);
  json->Key("est_xyz");
  WritePositions(ev.est_aligned, json);
  json->Key("ape");
  json->DoubleArray(ev.ape.errors.data(), ev.ape.errors.size());
  json->EndObject();

  json->Key("rpe_pairs");
  json->BeginObject();
  json->Key("i");
  json->BeginArray(true);
  for (const auto& pair : ev.rpe.pairs) json->Int(static_cast<std::int64_t>(pair.first));
  json->EndArray();
  json->Key("j");
  json->BeginArray(true);
  for (const auto& pair : ev.rpe.pairs) json->Int(static_cast<std::int64_t>(pair.second));
  json->EndArray();
  json->Key("t");
  buffer.resize(ev.rpe.pairs.size());
  for (std::size_t k = 0; k < ev.rpe.pairs.size(); ++k)
    buffer[k] = ev.ref[ev.rpe.pairs[k].second].t;
  json->DoubleArray(buffer.data(), buffer.size());
  json->Key("trans");
  json->DoubleArray(ev.rpe.trans_errors.data(), ev.rpe.trans_errors.size());
  json->Key("rot_deg");
  json->DoubleArray(ev.rpe.rot_errors_deg.data(), ev.rpe.rot_errors_deg.size());
  json->EndObject();
  json->EndObject();
}

}  // namespace vinsm
