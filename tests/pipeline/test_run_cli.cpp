// `vinsm run` as a user calls it: output files, summary keys, camera subsets, bad arguments.
#include <sys/wait.h>
#include <algorithm>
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

class RunCli : public ::testing::Test {
 protected:
  // One simulated dataset for the suite: 8 s of the demo (rest, take-off, the first turn).
  static void SetUpTestSuite() {
    Dir() = testing::MakeTempDir("run_cli");
    ASSERT_EQ(RunVinsm("sim --scenario demo --duration 8 --overwrite --out " + Dir() + "/data",
                       Dir() + "/sim.log"),
              0)
        << ReadFile(Dir() + "/sim.log");
  }
  static std::string& Dir() {
    static std::string dir;
    return dir;
  }
};

TEST_F(RunCli, WritesTrajectoryStatesAndSummary) {
  const std::string out = Dir() + "/all";
  ASSERT_EQ(RunVinsm("run --quiet --dataset " + Dir() + "/data --out " + out, out + ".log"), 0)
      << ReadFile(out + ".log");
  Diagnostics diag;
  const Trajectory trajectory =
      ReadTrajectory(out + "/trajectory.tum", TrajectoryFormat::kTum, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_GT(trajectory.size(), 100u);
  const std::string summary = ReadFile(out + "/summary.json");
  for (const char* key : {"\"initializations\": 1", "\"resets\": 0", "\"cameras\"", "\"front\"",
                          "\"top\"", "\"down\"", "\"frames_received\"", "\"frames_forwarded\"",
                          "\"frames_dropped\"", "\"frames_marginalized\"", "\"mean_features\"",
                          "\"solver_ms\"", "\"mean\"", "\"p95\"", "\"max\""}) {
    EXPECT_NE(summary.find(key), std::string::npos) << key << " missing in\n" << summary;
  }
  // One states.csv row per trajectory row, plus the header.
  const std::string states = ReadFile(out + "/states.csv");
  EXPECT_EQ(static_cast<std::size_t>(std::count(states.begin(), states.end(), '\n')),
            trajectory.size() + 1);
}

// Sequential mode is deterministic across processes too (heap addresses differ between them).
TEST_F(RunCli, TwoRunsWriteIdenticalFiles) {
  std::string trajectory[2], states[2];
  for (int k = 0; k < 2; ++k) {
    const std::string out = Dir() + "/repeat" + std::to_string(k);
    ASSERT_EQ(RunVinsm("run --quiet --dataset " + Dir() + "/data --out " + out, out + ".log"), 0)
        << ReadFile(out + ".log");
    trajectory[k] = ReadFile(out + "/trajectory.tum");
    states[k] = ReadFile(out + "/states.csv");
  }
  EXPECT_FALSE(trajectory[0].empty());
  EXPECT_TRUE(trajectory[0] == trajectory[1]);
  EXPECT_TRUE(states[0] == states[1]);
}

TEST_F(RunCli, CamerasSelectsModulesByIdOrIndex) {
  for (const std::string& cameras : {std::string("top,down"), std::string("1,2")}) {
    const std::string out = Dir() + "/sub_" + cameras;
    ASSERT_EQ(
        RunVinsm("run --quiet --cameras " + cameras + " --dataset " + Dir() + "/data --out " + out,
                 out + ".log"),
        0)
        << ReadFile(out + ".log");
    const std::string summary = ReadFile(out + "/summary.json");
    EXPECT_EQ(summary.find("\"front\""), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"top\""), std::string::npos);
    EXPECT_NE(summary.find("\"down\""), std::string::npos);
  }
}

TEST_F(RunCli, BadArgumentsNameTheProblem) {
  const std::string log = Dir() + "/bad.log";
  EXPECT_EQ(
      RunVinsm("run --cameras rear --dataset " + Dir() + "/data --out " + Dir() + "/bad", log), 2);
  EXPECT_NE(ReadFile(log).find("'rear'"), std::string::npos) << ReadFile(log);
  EXPECT_EQ(RunVinsm("run --cameras 7 --dataset " + Dir() + "/data --out " + Dir() + "/bad", log),
            2);
  EXPECT_NE(ReadFile(log).find("camera index 7"), std::string::npos) << ReadFile(log);
  EXPECT_EQ(RunVinsm("run --dataset " + Dir() + "/nothing.bag --out " + Dir() + "/bad", log), 2);
  EXPECT_NE(ReadFile(log).find("--rig"), std::string::npos) << ReadFile(log);
}

}  // namespace
}  // namespace vinsm
