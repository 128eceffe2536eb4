// Regressions of the input readers found by the fuzz targets' checks (docs/RELIABILITY.md).

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "test_data.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

// Quaternion components such as 1e200 are finite, but their squares overflow: the reader
// normalized by an infinite norm and returned a zero quaternion (the fuzz_trajectory check
// "quaternion norm 0"). Components are now scaled before the norm is taken.
TEST(ReaderRegressions, TrajectoryQuaternionWithHugeComponentsIsNormalized) {
  const std::string dir = testing::MakeTempDir("reader_regressions_q");
  testing::WriteText(dir + "/huge.tum", "1.0 1 2 3 1e200 0 0 1e200\n2.0 0 0 0 0 -1e308 0 1e308\n");
  testing::WriteText(dir + "/huge.csv", "1000000000,1,2,3,1e200,0,0,1e200\n");
  testing::WriteText(dir + "/tiny.tum", "1.0 1 2 3 1e-200 0 0 1e-200\n");
  Diagnostics diag;
  const Trajectory tum = ReadTrajectory(dir + "/huge.tum", TrajectoryFormat::kTum, &diag);
  const Trajectory euroc = ReadTrajectory(dir + "/huge.csv", TrajectoryFormat::kEuroc, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_EQ(tum.size(), 2u);
  ASSERT_EQ(euroc.size(), 1u);
  const double h = std::sqrt(0.5);
  // TUM is qx qy qz qw, EuRoC qw qx qy qz.
  EXPECT_NEAR(tum[0].T_w_b.q.x(), h, 1e-15);
  EXPECT_NEAR(tum[0].T_w_b.q.w(), h, 1e-15);
  EXPECT_NEAR(tum[1].T_w_b.q.y(), -h, 1e-15);
  EXPECT_NEAR(tum[1].T_w_b.q.w(), h, 1e-15);
  EXPECT_NEAR(euroc[0].T_w_b.q.w(), h, 1e-15);
  EXPECT_NEAR(euroc[0].T_w_b.q.z(), h, 1e-15);
  for (const Trajectory* t : {&tum, &euroc}) {
    for (const StampedPose& s : *t) EXPECT_NEAR(s.T_w_b.q.norm(), 1.0, 1e-15);
  }
  // Components below the zero-norm threshold (1e-9) are still a zero quaternion.
  const Trajectory tiny = ReadTrajectory(dir + "/tiny.tum", TrajectoryFormat::kTum, &diag);
  EXPECT_TRUE(tiny.empty());
  EXPECT_EQ(testing::CountMessages(diag, "trajectory_bad_line", {"tiny.tum:1:", "zero norm"}), 1);
}

}  // namespace
}  // namespace vinsm
