#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "eval_test_util.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

bool AnyMessageContains(const Diagnostics& diag, const std::string& needle) {
  for (const auto& m : diag.Messages()) {
    if (m.find(needle) != std::string::npos) return true;
  }
  return false;
}

void ExpectSamePoses(const Trajectory& a, const Trajectory& b, double t_tol, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(a[i].t, b[i].t, t_tol) << i;
    EXPECT_LT((a[i].T_w_b.p - b[i].T_w_b.p).norm(), tol) << i;
    EXPECT_LT(a[i].T_w_b.q.angularDistance(b[i].T_w_b.q), 10 * tol) << i;
  }
}

TEST(TrajectoryIo, FormatNamesAndGuessing) {
  EXPECT_EQ(ParseTrajectoryFormat("tum"), TrajectoryFormat::kTum);
  EXPECT_EQ(ParseTrajectoryFormat("euroc"), TrajectoryFormat::kEuroc);
  EXPECT_EQ(ParseTrajectoryFormat("kitti"), TrajectoryFormat::kKitti);
  EXPECT_THROW(ParseTrajectoryFormat("csv"), Error);
  EXPECT_EQ(GuessTrajectoryFormat("/a/b/est.tum"), TrajectoryFormat::kTum);
  EXPECT_EQ(GuessTrajectoryFormat("groundtruth.txt"), TrajectoryFormat::kTum);
  EXPECT_EQ(GuessTrajectoryFormat("data.csv"), TrajectoryFormat::kEuroc);
  EXPECT_EQ(GuessTrajectoryFormat("00.kitti"), TrajectoryFormat::kKitti);
  EXPECT_THROW(GuessTrajectoryFormat("poses.bin"), Error);
  for (auto f : {TrajectoryFormat::kTum, TrajectoryFormat::kEuroc, TrajectoryFormat::kKitti}) {
    EXPECT_EQ(ParseTrajectoryFormat(TrajectoryFormatName(f)), f);
  }
}

TEST(TrajectoryIo, MissingFileThrowsNamingIt) {
  Diagnostics diag;
  try {
    ReadTrajectory("/nonexistent/traj.txt", TrajectoryFormat::kTum, &diag);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/traj.txt"), std::string::npos);
  }
}

TEST(TrajectoryIo, RoundTripAllFormats) {
  const std::string dir = testing::MakeTempDir("traj_roundtrip");
  Trajectory traj = testing::RandomTrajectory(50, 0.05, 7, 1403636579.763555);
  for (auto format : {TrajectoryFormat::kTum, TrajectoryFormat::kEuroc}) {
    const std::string path = dir + "/t." + TrajectoryFormatName(format);
    WriteTrajectory(path, traj, format);
    Diagnostics diag;
    const Trajectory back = ReadTrajectory(path, format, &diag);
    EXPECT_EQ(diag.Total(), 0u);
    // %.9f values; a double stamp near 1.4e9 s itself resolves only 2.4e-7 s.
    ExpectSamePoses(traj, back, 5e-7, 1e-8);
  }
  // KITTI drops stamps: t becomes the line index.
  const std::string kitti = dir + "/t.kitti";
  WriteTrajectory(kitti, traj, TrajectoryFormat::kKitti);
  Diagnostics diag;
  Trajectory back = ReadTrajectory(kitti, TrajectoryFormat::kKitti, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_EQ(back.size(), traj.size());
  for (std::size_t i = 0; i < traj.size(); ++i) {
    EXPECT_EQ(back[i].t, static_cast<double>(i));
    back[i].t = traj[i].t;
  }
  ExpectSamePoses(traj, back, 0.0, 1e-8);
}

TEST(TrajectoryIo, LinesAcrossReadChunksAndNoFinalNewline) {
  // ~0.7 MB: many lines straddle the reader's 64 KiB chunks; the last line has no newline.
  const std::string path = testing::MakeTempDir("traj_large") + "/large.txt";
  const Trajectory traj = testing::RandomTrajectory(8000, 0.01, 9);
  WriteTrajectory(path, traj, TrajectoryFormat::kTum);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 1);  // drop final '\n'
  Diagnostics diag;
  const Trajectory back = ReadTrajectory(path, TrajectoryFormat::kTum, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ExpectSamePoses(traj, back, 1e-9, 1e-8);
}

TEST(TrajectoryIo, TumSkipsMalformedLinesWithFileAndLine) {
  const std::string path = testing::MakeTempDir("traj_tum_bad") + "/bad.txt";
  WriteText(path,
            "# timestamp tx ty tz qx qy qz qw\n"
            "1.0 0 0 0 0 0 0 1\r\n"                       // line 2: CRLF ok
            "\n"                                          // line 3: blank
            "2.0 1 2 3 0 0 0\n"                           // line 4: 7 fields
            "3.0 1 2 abc 0 0 0 1\n"                       // line 5: not a number
            "4.0 1 2 nan 0 0 0 1\n"                       // line 6: non-finite
            "5.0 1 2 3 0 0 0 0\n"                         // line 7: zero quaternion
            "  \t6.0\t1  2 3 0 0 0.7071068 0.7071068 \n"  // line 8: tabs / runs of spaces ok
            "6.5 1 2 3 0 0 0 1 9\n");                     // line 9: 9 fields
  Diagnostics diag;
  const Trajectory t = ReadTrajectory(path, TrajectoryFormat::kTum, &diag);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].t, 1.0);
  EXPECT_EQ(t[1].t, 6.0);
  EXPECT_NEAR(t[1].T_w_b.p.y(), 2.0, 0.0);
  // TUM order is qx qy qz qw: a 90 degree yaw.
  EXPECT_NEAR((t[1].T_w_b.R() * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0,
              1e-6);
  EXPECT_EQ(diag.Count("trajectory_bad_line"), 5u);
  for (int line : {4, 5, 6, 7, 9}) {
    EXPECT_TRUE(AnyMessageContains(diag, path + ":" + std::to_string(line) + ":")) << line;
  }
}

TEST(TrajectoryIo, UnsortedStampsAreKeptAndCounted) {
  const std::string path = testing::MakeTempDir("traj_unsorted") + "/u.txt";
  WriteText(path, "1 0 0 0 0 0 0 1\n3 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n");
  Diagnostics diag;
  const Trajectory t = ReadTrajectory(path, TrajectoryFormat::kTum, &diag);
  EXPECT_EQ(t.size(), 4u);
  EXPECT_EQ(diag.Count("trajectory_unsorted"), 2u);
  EXPECT_EQ(diag.Count("trajectory_bad_line"), 0u);
}

TEST(TrajectoryIo, EurocFullAndShortRowsWithHeaders) {
  const std::string dir = testing::MakeTempDir("traj_euroc");
  const std::string full = dir + "/full.csv";
  WriteText(full,
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y "
            "[], q_RS_z [], v_x, v_y, v_z, bw_x, bw_y, bw_z, ba_x, ba_y, ba_z\n"
            "1403715524907143168,0.515356,1.996773,0.971104,0.161996,0.789985,-0.205376,0.554528,"
            "-0.002276,-0.009616,-0.005214,-0.002153,0.020744,0.075806,-0.013337,0.103464,0.09\n"
            "1403715524912143104, 0.5, 1.9, 0.9, 1, 0, 0, 0\n"
            "1403715524917143040,0.5,1.9\n"            // line 4: too few fields
            "1.4037155249e18,0.5,1.9,0.9,1,0,0,0\n");  // line 5: not an integer stamp
  Diagnostics diag;
  const Trajectory t = ReadTrajectory(full, TrajectoryFormat::kEuroc, &diag);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].t, 1403715524907143168.0 / 1e9);
  EXPECT_EQ(t[0].T_w_b.p.x(), 0.515356);
  // EuRoC order is q_w q_x q_y q_z.
  EXPECT_NEAR(t[0].T_w_b.q.w(), 0.161996, 1e-5);
  EXPECT_NEAR(t[0].T_w_b.q.x(), 0.789985, 1e-5);
  EXPECT_EQ(diag.Count("trajectory_bad_line"), 2u);
  EXPECT_TRUE(AnyMessageContains(diag, full + ":4:"));
  EXPECT_TRUE(AnyMessageContains(diag, full + ":5:"));

  // A header without '#' on the first line only.
  const std::string plain = dir + "/plain.csv";
  WriteText(plain, "timestamp,px,py,pz,qw,qx,qy,qz\n10,1,2,3,1,0,0,0\n");
  Diagnostics diag2;
  const Trajectory t2 = ReadTrajectory(plain, TrajectoryFormat::kEuroc, &diag2);
  ASSERT_EQ(t2.size(), 1u);
  EXPECT_EQ(diag2.Total(), 0u);
  EXPECT_EQ(t2[0].t, 10.0 / 1e9);
}

TEST(TrajectoryIo, KittiGapsAndTimesFile) {
  const std::string dir = testing::MakeTempDir("traj_kitti");
  const std::string poses = dir + "/poses.txt";
  WriteText(poses,
            "1 0 0 0 0 1 0 0 0 0 1 0\n"
            "1 0 0 1 0 1 0 2\n"  // line 2: 8 fields
            "1 0 0 2 0 1 0 0 0 0 1 3\n"
            "2 0 0 0 0 1 0 0 0 0 1 0\n");  // line 4: not a rotation
  Diagnostics diag;
  const Trajectory t = ReadTrajectory(poses, TrajectoryFormat::kKitti, &diag);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].t, 0.0);
  EXPECT_EQ(t[1].t, 2.0);  // the skipped line leaves a gap
  EXPECT_EQ(t[1].T_w_b.p, Eigen::Vector3d(2, 0, 3));
  EXPECT_EQ(diag.Count("trajectory_bad_line"), 2u);
  EXPECT_TRUE(AnyMessageContains(diag, poses + ":4:"));

  const std::string times = dir + "/times.txt";
  WriteText(times, "0.0\n0.1\n0.2\n0.3\n");
  Diagnostics diag2;
  const Trajectory timed = ReadKittiTrajectory(poses, times, &diag2);
  ASSERT_EQ(timed.size(), 2u);
  EXPECT_EQ(timed[0].t, 0.0);
  EXPECT_EQ(timed[1].t, 0.2);

  WriteText(times, "0.0\n0.1\n0.2\n");
  Diagnostics diag3;
  EXPECT_THROW(ReadKittiTrajectory(poses, times, &diag3), Error);
}

TEST(TrajectoryIo, RealTumAndEurocFiles) {
  VINSM_REQUIRE_SHARED_DATA(data);
  Diagnostics diag;
  const std::string desk = data + "/trajectories/tum_fr2_desk/";
  EXPECT_EQ(ReadTrajectory(desk + "groundtruth.txt", TrajectoryFormat::kTum, &diag).size(), 20957u);
  EXPECT_EQ(ReadTrajectory(desk + "estimate_orb.txt", TrajectoryFormat::kTum, &diag).size(), 2893u);
  EXPECT_EQ(diag.Count("trajectory_bad_line"), 0u);
  // The TUM ground truth really repeats one stamp (line 10863): kept, and reported.
  EXPECT_EQ(diag.Count("trajectory_unsorted"), 1u);

  diag = Diagnostics();
  const std::string gt_csv =
      data + "/euroc_motion/V1_02_medium/mav0/state_groundtruth_estimate0/data.csv";
  std::ifstream in(gt_csv);
  std::size_t lines = 0;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line[0] != '#') ++lines;
  }
  const Trajectory gt = ReadTrajectory(gt_csv, TrajectoryFormat::kEuroc, &diag);
  EXPECT_EQ(gt.size(), lines);
  EXPECT_EQ(diag.Total(), 0u);
}

}  // namespace
}  // namespace vinsm
