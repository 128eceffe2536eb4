// The bag path end to end: `vinsm sim --bag` writes the simulator output as a ROS 1 bag, and
// `vinsm run` on that bag gives exactly the trajectory of `vinsm run` on the ASL folder.
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

const std::string kVinsm = std::string(VINSM_BINARY_DIR) + "/bin/vinsm";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int RunVinsm(const std::string& args, const std::string& log) {
  const int status = std::system((kVinsm + " " + args + " > " + log + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(BagPath, RunOnSimBagEqualsRunOnAslFolder) {
  const std::string dir = testing::MakeTempDir("vinsm_ros_bag_path");
  // ci_flight has one module of each type (mono, stereo, RGB-D): every image topic kind.
  ASSERT_EQ(RunVinsm("sim --scenario ci_flight --duration 10 --overwrite --out " + dir +
                         "/data --bag " + dir + "/sim.bag",
                     dir + "/sim.log"),
            0)
      << ReadFile(dir + "/sim.log");
  ASSERT_EQ(
      RunVinsm("run --quiet --dataset " + dir + "/data --out " + dir + "/asl", dir + "/asl.log"), 0)
      << ReadFile(dir + "/asl.log");
  ASSERT_EQ(
      RunVinsm("run --quiet --dataset " + dir + "/sim.bag --rig " + dir +
                   "/data/rig.yaml --config " + dir + "/data/estimator.yaml --out " + dir + "/bag",
               dir + "/bag.log"),
      0)
      << ReadFile(dir + "/bag.log");
  // No reader warnings on either path (the bag reader would name skipped messages).
  EXPECT_EQ(ReadFile(dir + "/bag.log").find("warning"), std::string::npos)
      << ReadFile(dir + "/bag.log");

  Diagnostics diag;
  const Trajectory asl = ReadTrajectory(dir + "/asl/trajectory.tum", TrajectoryFormat::kTum, &diag);
  ASSERT_GT(asl.size(), 200u);
  // Same input stream (stamps, IMU doubles, lossless pixels, order) through the deterministic
  // sequential pipeline: the files are byte-identical, not merely close.
  for (const char* file : {"trajectory.tum", "imu_rate.tum", "states.csv"}) {
    const std::string a = ReadFile(dir + "/asl/" + file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_TRUE(a == ReadFile(dir + "/bag/" + file)) << file << " differs";
  }
}

}  // namespace
}  // namespace vinsm
