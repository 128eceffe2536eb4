// The ROS 2 bag path end to end (as ros/vinsm_ros/test/test_bag_path.cpp does for ROS 1):
// `vinsm sim --bag` writes the simulator output as MCAP and as a rosbag2 SQLite3 folder with its
// rig.yaml and estimator.yaml, and `vinsm run` on each, WITHOUT --rig or --config, gives files
// byte-identical to `vinsm run` on the ASL folder.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "test_data.h"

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

TEST(Ros2BagRoundTrip, RunOnSimMcapAndSqliteEqualsRunOnAslFolder) {
  const std::string dir = testing::MakeTempDir("ros2_round_trip");
  // ci_flight has one module of each type (mono, stereo, RGB-D): every image topic kind. 3 s,
  // the shortest that initialises, keep the test at seconds; the simulator is deterministic, so both sims write the same.
  const std::string sim =
      "sim --scenario ci_flight --duration 3 --overwrite --out " + dir + "/data";
  ASSERT_EQ(RunVinsm(sim + " --bag " + dir + "/sim.mcap", dir + "/sim1.log"), 0)
      << ReadFile(dir + "/sim1.log");
  ASSERT_EQ(RunVinsm(sim + " --bag " + dir + "/sim_sqlite --bag-format sqlite3", dir + "/sim2.log"),
            0)
      << ReadFile(dir + "/sim2.log");
  ASSERT_EQ(RunVinsm("run --dataset " + dir + "/data --out " + dir + "/asl", dir + "/asl.log"), 0)
      << ReadFile(dir + "/asl.log");
  EXPECT_NE(ReadFile(dir + "/asl.log")
                .find("rig: " + dir + "/data/rig.yaml (found in the dataset folder)"),
            std::string::npos)
      << ReadFile(dir + "/asl.log");
  for (const std::string bag : {"sim.mcap", "sim_sqlite"}) {
    SCOPED_TRACE(bag);
    const std::string out = dir + "/out_" + bag;
    ASSERT_EQ(RunVinsm("run --dataset " + dir + "/" + bag + " --out " + out, out + ".log"), 0)
        << ReadFile(out + ".log");
    const std::string log = ReadFile(out + ".log");
    EXPECT_NE(log.find("rig: " + dir + "/" + bag + ":rig.yaml (stored in the bag); config: " + dir +
                       "/" + bag + ":estimator.yaml (stored in the bag)"),
              std::string::npos)
        << log;
    EXPECT_EQ(log.find("warning"), std::string::npos) << log;
    for (const char* file : {"trajectory.tum", "imu_rate.tum", "states.csv", "frames.csv"}) {
      const std::string a = ReadFile(dir + "/asl/" + file);
      EXPECT_FALSE(a.empty()) << file;
      EXPECT_TRUE(a == ReadFile(out + "/" + file)) << file << " differs";
    }
  }
  // Ground truth from the bag for `vinsm eval` (its only pose topic, /ground_truth).
  EXPECT_EQ(RunVinsm("eval --gt " + dir + "/sim.mcap --est " + dir + "/sim_sqlite:/ground_truth",
                     dir + "/eval.log"),
            0)
      << ReadFile(dir + "/eval.log");
}

}  // namespace
}  // namespace vinsm
