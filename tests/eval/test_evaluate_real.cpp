#include <gtest/gtest.h>

#include <cmath>

#include "eval_test_util.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/eval/evaluate.h"

namespace vinsm {
namespace {

/// |ours - published| must be within half a unit of the 6th decimal (plus float slack), i.e.
/// our value rounds to the published figure.
void ExpectRoundsTo(double ours, double published, const char* name) {
  EXPECT_LE(std::abs(ours - published), 5e-7 + 1e-12) << name << ": ours " << ours;
}

TEST(EvaluateReal, Fr2DeskApeMatchesEvoPublishedFigures) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string dir = data + "/trajectories/tum_fr2_desk/";
  Diagnostics diag;
  const Trajectory gt = ReadTrajectory(dir + "groundtruth.txt", TrajectoryFormat::kTum, &diag);
  const Trajectory est = ReadTrajectory(dir + "estimate_orb.txt", TrajectoryFormat::kTum, &diag);
  EvalOptions options;
  options.max_diff = 0.01;
  options.alignment = AlignmentType::kSe3;
  const Evaluation ev = EvaluateTrajectories(gt, est, options);
  EXPECT_EQ(ev.pairs.size(), 2174u);
  EXPECT_EQ(ev.ape.stats.count, 2174u);
  ExpectRoundsTo(ev.ape.stats.rmse, 0.008119, "rmse");
  ExpectRoundsTo(ev.ape.stats.mean, 0.007492, "mean");
  ExpectRoundsTo(ev.ape.stats.median, 0.007415, "median");
  ExpectRoundsTo(ev.ape.stats.std, 0.003129, "std");
  ExpectRoundsTo(ev.ape.stats.min, 0.000350, "min");
  ExpectRoundsTo(ev.ape.stats.max, 0.024300, "max");
  ExpectRoundsTo(ev.ape.stats.sse, 0.143305, "sse");
  EXPECT_EQ(ev.alignment.scale, 1.0);
  EXPECT_TRUE(IsRotationMatrix(ev.alignment.R, 1e-12));

  // More freedom never fits worse: sim3 <= se3 <= posyaw (posyaw is a subset of se3) <= none.
  options.alignment = AlignmentType::kSim3;
  const double sim3 = EvaluateTrajectories(gt, est, options).ape.stats.rmse;
  options.alignment = AlignmentType::kPosYaw;
  const double posyaw = EvaluateTrajectories(gt, est, options).ape.stats.rmse;
  options.alignment = AlignmentType::kNone;
  const double none = EvaluateTrajectories(gt, est, options).ape.stats.rmse;
  EXPECT_LE(sim3, ev.ape.stats.rmse);
  EXPECT_LE(ev.ape.stats.rmse, posyaw);
  EXPECT_LE(posyaw, none);
}

TEST(Evaluate, KnownSim3TransformAlignsBackToZeroError) {
  const Trajectory ref = testing::RandomTrajectory(500, 0.02, 21);
  Trajectory est = ref;
  Sim3Transform T;
  T.scale = 0.37;
  T.R = ExpSO3(Eigen::Vector3d(0.4, -2.1, 0.7)).toRotationMatrix();
  T.t = Eigen::Vector3d(10, -3, 2);
  TransformTrajectory(T, &est);
  for (StampedPose& p : est) p.t += 0.003;  // within max_diff
  EvalOptions options;
  options.alignment = AlignmentType::kSim3;
  options.rpe.unit = DeltaUnit::kMeters;
  options.rpe.delta = 0.5;
  const Evaluation ev = EvaluateTrajectories(ref, est, options);
  EXPECT_EQ(ev.pairs.size(), 500u);
  EXPECT_LT(ev.ape.stats.max, 1e-9);
  EXPECT_NEAR(ev.alignment.scale, 1.0 / T.scale, 1e-9);
  EXPECT_GT(ev.rpe.pairs.size(), 0u);
  EXPECT_LT(ev.rpe.trans.max, 1e-9);
  EXPECT_LT(ev.rpe.rot_deg.max, 1e-6);
}

TEST(Evaluate, NoAssociatedPairsThrows) {
  const Trajectory ref = testing::RandomTrajectory(20, 0.1, 22, 0.0);
  const Trajectory est = testing::RandomTrajectory(20, 0.1, 23, 1000.0);
  try {
    EvaluateTrajectories(ref, est, EvalOptions{});
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no pose pairs associated"), std::string::npos);
  }
}

TEST(Evaluate, JsonHoldsSummaryAndDetail) {
  const Trajectory ref = testing::RandomTrajectory(30, 0.1, 24);
  const Trajectory est = ref;
  EvalOptions options;
  const Evaluation ev = EvaluateTrajectories(ref, est, options);
  JsonWriter json;
  WriteEvaluationJson(ev, options, &json);
  const std::string& s = json.str();
  for (const char* key : {"\"ape\"", "\"rpe\"", "\"trans\"", "\"rot_deg\"", "\"alignment\"",
                          "\"scale\"", "\"R\"", "\"poses\"", "\"est_xyz\"", "\"rpe_pairs\""}) {
    EXPECT_NE(s.find(key), std::string::npos) << key;
  }
  EXPECT_NE(s.find("\"pairs\": 30"), std::string::npos);
  EXPECT_NE(s.find("\"type\": \"se3\""), std::string::npos);
  EXPECT_EQ(s.back(), '}');
}

}  // namespace
}  // namespace vinsm
