// SolverLogCapture (apps/vinsm/solver_log.h): Ceres' glog warnings counted per capture, not
// printed, from any thread; glog's own stderr output comes back when the capture ends.
#include <fcntl.h>
#include <unistd.h>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <glog/logging.h>
#include <gtest/gtest.h>

#include "solver_log.h"
#include "test_data.h"

namespace vinsm::cli {
namespace {

// Runs `body` with file descriptor 2 redirected to a file; returns what was written to it.
template <typename Body>
std::string CaptureStderr(const std::string& path, Body body) {
  std::fflush(stderr);
  const int saved = ::dup(2);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ::dup2(fd, 2);
  ::close(fd);
  body();
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The text Ceres 2.1's Levenberg-Marquardt strategy logs when a step cannot be factored.
constexpr const char* kFailure =
    "Linear solver failure. Failed to compute a step: Eigen failure. Unable to perform dense "
    "Cholesky factorization.";

TEST(SolverLogCapture, CountsWarningsFromSeveralThreadsAndPrintsNone) {
  InitSolverLogging("test_solver_log");
  const std::string dir = testing::MakeTempDir("solver_log");
  constexpr int kThreads = 4;
  constexpr int kPerThread = 50;
  std::vector<std::string> echoed;
  SolverLogCounts counts;
  const std::string err = CaptureStderr(dir + "/err", [&] {
    SolverLogCapture capture([&](const std::string& line) { echoed.push_back(line); });
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([t] {
        for (int i = 0; i < kPerThread; ++i) {
          LOG(WARNING) << kFailure;
          if (i % 10 == 0) LOG(ERROR) << "thread " << t << " other " << i;
        }
      });
    }
    for (std::thread& thread : threads) thread.join();
    counts = capture.counts();
  });
  EXPECT_TRUE(err.empty()) << err;
  EXPECT_EQ(counts.linear_failures, static_cast<std::size_t>(kThreads * kPerThread));
  EXPECT_EQ(counts.other, static_cast<std::size_t>(kThreads * kPerThread / 10));
  EXPECT_EQ(counts.total(), counts.linear_failures + counts.other);
  EXPECT_NE(counts.first_linear_failure.find("test_solver_log.cpp:"), std::string::npos)
      << counts.first_linear_failure;
  EXPECT_NE(counts.first_linear_failure.find(std::string("] ") + kFailure), std::string::npos)
      << counts.first_linear_failure;
  EXPECT_NE(counts.first_other.find(" other 0"), std::string::npos) << counts.first_other;
  // The echo (glog serialises its sinks' calls) got every message as one line.
  ASSERT_EQ(echoed.size(), counts.total());
  std::size_t warnings = 0;
  for (const std::string& line : echoed) {
    warnings += line.rfind("warning: ceres: test_solver_log.cpp:", 0) == 0;
    EXPECT_EQ(line.find('\n'), std::string::npos) << line;
  }
  EXPECT_EQ(warnings, counts.linear_failures);
}

// Each capture counts only its own run; outside one, warnings reach stderr as glog lines again
// (from WARNING up, InitSolverLogging's threshold), without glog's "before InitGoogleLogging".
TEST(SolverLogCapture, CountsArePerCaptureAndStderrReturnsAfterIt) {
  InitSolverLogging("test_solver_log");
  const std::string dir = testing::MakeTempDir("solver_log_scope");
  std::size_t first = 0;
  std::size_t second = 0;
  const std::string err = CaptureStderr(dir + "/err", [&] {
    {
      SolverLogCapture capture;
      LOG(WARNING) << kFailure;
      LOG(WARNING) << kFailure;
      first = capture.counts().linear_failures;
    }
    {
      SolverLogCapture capture;
      LOG(WARNING) << kFailure;
      LOG(INFO) << "below the capture's severity";
      second = capture.counts().total();
    }
    LOG(WARNING) << "outside any capture";
  });
  EXPECT_EQ(first, 2u);
  EXPECT_EQ(second, 1u);
  EXPECT_NE(err.find("] outside any capture"), std::string::npos) << err;
  EXPECT_EQ(err.find("Linear solver failure"), std::string::npos) << err;
  EXPECT_EQ(err.find("InitGoogleLogging"), std::string::npos) << err;
}

}  // namespace
}  // namespace vinsm::cli
