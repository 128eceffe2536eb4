// Time to the first pose and motion onset (issue 19, docs/EVALUATION.md "Time to the first pose")
// on constructed reference / estimate pairs whose onset is known in closed form.

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/json_writer.h"

namespace vinsm {
namespace {

constexpr double kT0 = 1000.0;  // s, first reference stamp
constexpr double kDt = 0.01;    // s, 100 Hz reference

/// Reference at rest until `move_s` (after kT0), then along x at `speed` m/s; from `turn_s` it
/// yaws at `yaw_rate_deg` deg/s. A 1 mm / 0.5 deg wobble on every other sample (not the first)
/// stays below the thresholds.
Trajectory Reference(double duration_s, double move_s, double speed, double turn_s,
                     double yaw_rate_deg) {
  Trajectory ref;
  const int n = static_cast<int>(std::lround(duration_s / kDt));
  for (int i = 0; i <= n; ++i) {
    const double s = i * kDt;
    const double wobble = i % 2;
    const double x = s > move_s ? speed * (s - move_s) : 0.001 * wobble;
    const double yaw_deg = s > turn_s ? yaw_rate_deg * (s - turn_s) : 0.5 * wobble;
    ref.push_back(StampedPose{kT0 + s, Pose3(ExpSO3(Eigen::Vector3d(0, 0, yaw_deg * M_PI / 180)),
                                             Eigen::Vector3d(x, 0.2, 1.0))});
  }
  return ref;
}

/// The reference's poses from `first_s` on, as an estimate (exact copy, so the APE is zero).
Trajectory EstimateFrom(const Trajectory& ref, double first_s) {
  Trajectory est;
  for (const StampedPose& pose : ref) {
    if (pose.t >= kT0 + first_s - 1e-9) est.push_back(pose);
  }
  return est;
}

TEST(StartTimes, PositionOnsetIsTheFirstSampleBeyondTheThreshold) {
  // x = 0.4 (s - 3): 0.048 m at 3.12 s, 0.052 m at 3.13 s; no turn within the flight.
  const Trajectory ref = Reference(8.0, 3.0, 0.4, 100.0, 0.0);
  const Trajectory est = EstimateFrom(ref, 1.2);
  EvalOptions options;
  const StartTimes start = ComputeStartTimes(ref, est, options);
  EXPECT_DOUBLE_EQ(start.data_start, kT0);
  EXPECT_NEAR(start.FirstPoseFromStart(), 1.2, 1e-9);
  EXPECT_NEAR(start.MotionOnsetFromStart(), 3.13, 1e-9);
  EXPECT_NEAR(start.FirstPoseFromMotion(), 1.2 - 3.13, 1e-9);

  // A larger threshold moves the onset: 0.99 m is passed at 5.48 s (0.992 m).
  options.motion_onset_m = 0.99;
  EXPECT_NEAR(ComputeStartTimes(ref, est, options).MotionOnsetFromStart(), 5.48, 1e-9);

  // The estimate offset shifts the first pose as it shifts the association.
  options.est_offset = 0.5;
  EXPECT_NEAR(ComputeStartTimes(ref, est, options).FirstPoseFromStart(), 1.7, 1e-9);
}

TEST(StartTimes, RotationOnsetWinsWhenItComesFirst) {
  // Yaw 8 deg/s from 2 s: 4.96 deg at 2.62 s, 5.04 deg at 2.63 s; translation only from 3 s.
  const Trajectory ref = Reference(8.0, 3.0, 0.4, 2.0, 8.0);
  const Trajectory est = EstimateFrom(ref, 4.0);
  EvalOptions options;
  StartTimes start = ComputeStartTimes(ref, est, options);
  EXPECT_NEAR(start.MotionOnsetFromStart(), 2.63, 1e-9);
  EXPECT_NEAR(start.FirstPoseFromMotion(), 4.0 - 2.63, 1e-9);

  // With a 10 deg threshold the rotation passes it only after 3.25 s: the translation (3.13 s)
  // wins.
  options.motion_onset_deg = 10.0;
  start = ComputeStartTimes(ref, est, options);
  EXPECT_NEAR(start.MotionOnsetFromStart(), 3.13, 1e-9);
}

TEST(StartTimes, NoOnsetAtRestAndInTheJson) {
  const Trajectory ref = Reference(5.0, 100.0, 0.0, 100.0, 0.0);  // wobbles, never moves
  const Trajectory est = EstimateFrom(ref, 0.3);
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  const Evaluation ev = EvaluateTrajectories(ref, est, options);
  EXPECT_TRUE(std::isnan(ev.start.motion_onset));
  EXPECT_TRUE(std::isnan(ev.start.FirstPoseFromMotion()));
  EXPECT_NEAR(ev.start.FirstPoseFromStart(), 0.3, 1e-9);

  JsonWriter json;
  WriteEvaluationJson(ev, options, &json);
  const std::string& s = json.str();
  const auto value = [&s](const std::string& key) {
    const std::size_t at = s.find("\"" + key + "\": ");
    return at == std::string::npos ? std::string("missing") : s.substr(at + key.size() + 4, 20);
  };
  EXPECT_EQ(value("motion_onset_s").substr(0, 4), "null");
  EXPECT_EQ(value("first_pose_from_motion_s").substr(0, 4), "null");
  EXPECT_NEAR(std::stod(value("first_pose_from_start_s")), 0.3, 1e-9);
  EXPECT_DOUBLE_EQ(std::stod(value("motion_onset_m")), 0.05);
  EXPECT_DOUBLE_EQ(std::stod(value("data_start_s")), kT0);
}

TEST(StartTimes, EmptyTrajectoryIsAnError) {
  const Trajectory ref = Reference(1.0, 0.5, 1.0, 100.0, 0.0);
  EXPECT_THROW(ComputeStartTimes(ref, Trajectory(), EvalOptions()), Error);
  EXPECT_THROW(ComputeStartTimes(Trajectory(), ref, EvalOptions()), Error);
}

}  // namespace
}  // namespace vinsm
