// Runs the built `vinsm info` on good and bad files and checks exit codes and output.

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "test_data.h"

namespace vinsm {
namespace {

struct RunResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string kBinary = std::string(VINSM_BINARY_DIR) + "/bin/vinsm";

RunResult RunInfo(const std::string& args, const std::string& tmp) {
  RunResult r;
  EXPECT_TRUE(std::filesystem::is_regular_file(kBinary)) << kBinary << " not built";
  const std::string out = tmp + "/stdout.txt";
  const std::string err = tmp + "/stderr.txt";
  const std::string cmd = kBinary + " info " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadAll(out);
  r.err = ReadAll(err);
  return r;
}

const std::string kSource = VINSM_SOURCE_DIR;

TEST(VinsmInfo, PrintsGoodRigAndEstimator) {
  const std::string tmp = testing::MakeTempDir("info_good");
  RunResult r = RunInfo(kSource + "/config/quadrotor_3cam/rig.yaml", tmp);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  for (const char* s : {"modules: 3", "front (mono)", "top (stereo)", "down (rgbd)", "380",
                        "equidistant", "top_right", "down_depth", "noise 0.01 m"}) {
    EXPECT_NE(r.out.find(s), std::string::npos) << s << " not in\n" << r.out;
  }
  // Detected as an estimator file by its keys, and with --estimator.
  for (const std::string& args : {kSource + "/config/euroc/estimator.yaml",
                                  "--estimator " + kSource + "/config/euroc/estimator.yaml"}) {
    r = RunInfo(args, tmp);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("window_size"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("total_features"), std::string::npos) << r.out;
  }
  r = RunInfo(
      kSource + "/config/euroc/estimator.yaml --rig " + kSource + "/config/quadrotor_3cam/rig.yaml",
      tmp);
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(VinsmInfo, BadFilesExitNonZeroWithOneLineError) {
  const std::string tmp = testing::MakeTempDir("info_bad");
  const std::string bad = tmp + "/bad_rig.yaml";
  std::ofstream(bad) << "imu:\n  rate_hz: -1\nmodules: []\n";
  RunResult r = RunInfo(bad, tmp);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(r.err.rfind("vinsm: error: " + bad + ":", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;

  r = RunInfo(tmp + "/does_not_exist.yaml", tmp);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(r.err.rfind("vinsm: error: ", 0), 0u) << r.err;

  // Not a rig nor an estimator file.
  const std::string other = tmp + "/other.yaml";
  std::ofstream(other) << "hello: world\n";
  r = RunInfo(other, tmp);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("cannot tell the file kind"), std::string::npos) << r.err;

  // The estimator has too small a feature budget for the 3-module rig.
  const std::string est = tmp + "/est.yaml";
  std::ofstream(est) << "coordinator:\n  total_features: 60\n";
  r = RunInfo(est + " --rig " + kSource + "/config/quadrotor_3cam/rig.yaml", tmp);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("coordinator.min_features_per_camera"), std::string::npos) << r.err;
}

TEST(VinsmInfo, ResolvesDatasetFolderRig) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string tmp = testing::MakeTempDir("info_dataset");
  const RunResult r = RunInfo(data + "/euroc_micro", tmp);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("cam0 (stereo)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("458.654"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace vinsm
