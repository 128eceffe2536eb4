// Rest, move, rest, move (issue 19) on the rest_move preset with its monocular front camera
// alone: no landmark has a depth while the platform rests, so the static initialization and
// the zero-velocity and no-motion factors must hold the window still, twice, without a reset.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int SummaryInt(const std::string& summary, const std::string& key) {
  const std::size_t k = summary.find("\"" + key + "\": ");
  return k == std::string::npos ? -1 : std::stoi(summary.substr(k + key.size() + 4));
}

TEST(RestMove, MonocularCameraInitializesAtRestAndHoldsStillAtEachRest) {
  const std::string dir = testing::MakeTempDir("rest_move");
  const std::string vinsm = std::string(VINSM_BINARY_DIR) + "/bin/vinsm ";
  const std::string sim =
      vinsm + "sim --scenario rest_move --out " + dir + "/data > " + dir + "/sim.log 2>&1";
  ASSERT_EQ(std::system(sim.c_str()), 0) << sim;
  const std::string run = vinsm + "run --quiet --cameras front --dataset " + dir + "/data --out " +
                          dir + "/out > " + dir + "/run.log 2>&1";
  ASSERT_EQ(std::system(run.c_str()), 0) << ReadFile(dir + "/run.log");

  const std::string summary = ReadFile(dir + "/out/summary.json");
  EXPECT_EQ(SummaryInt(summary, "initializations"), 1) << summary;
  EXPECT_EQ(SummaryInt(summary, "resets"), 0) << summary;
  EXPECT_NE(summary.find("\"path\": \"static\""), std::string::npos) << summary;
  // The pad (0-5 s) and the hover (9-12 s), each a rest period with zero-velocity factors.
  EXPECT_EQ(SummaryInt(summary, "rest_periods"), 2) << summary;
  EXPECT_GT(SummaryInt(summary, "states"), 60) << summary;

  Diagnostics diag;
  const Trajectory est = ReadTrajectory(dir + "/out/trajectory.tum", TrajectoryFormat::kTum, &diag);
  const Trajectory truth = ReadTrajectory(dir + "/data/mav0/state_groundtruth_estimate0/data.csv",
                                          TrajectoryFormat::kEuroc, &diag);
  ASSERT_GT(est.size(), 250u);
  EvalOptions eval;
  eval.alignment = AlignmentType::kPosYaw;
  const Evaluation e = EvaluateTrajectories(truth, est, eval);
  EXPECT_LT(e.start.FirstPoseFromStart(), 1.0);
  EXPECT_LT(e.start.FirstPoseFromMotion(), -4.0);  // the motion starts at 5 s
  EXPECT_LT(e.ape.stats.rmse, 0.05);
  // On the pad: the estimate stays within 2 mm of its first pose (6.7 mm with zero velocity
  // alone, 2026-12-25: the IMU interval left at rest spans seconds).
  const double t0 = truth.front().t;
  double pad_drift = 0.0;
  for (const StampedPose& p : est) {
    if (p.t - t0 < 4.9) pad_drift = std::max(pad_drift, (p.T_w_b.p - est.front().T_w_b.p).norm());
  }
  EXPECT_LT(pad_drift, 0.002);
  std::cout << "rest_move, front camera alone: " << est.size() << " poses, ATE " << e.ape.stats.rmse
            << " m, first pose " << e.start.FirstPoseFromStart()
            << " s after the start, drift on the pad " << pad_drift * 1000.0 << " mm\n";
}

}  // namespace
}  // namespace vinsm
