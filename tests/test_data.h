#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

namespace vinsm::testing {

/// The shared data folder (../shared/data beside the source tree, or $VINSM_SHARED_DIR/data).
/// Empty when absent: a user's fresh clone has no ../shared.
inline std::string SharedDataDir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("VINSM_SHARED_DIR")) {
    const fs::path p = fs::path(env) / "data";
    if (fs::is_directory(p)) return p.string();
  }
  const fs::path p = fs::path(VINSM_SOURCE_DIR) / ".." / "shared" / "data";
  if (fs::is_directory(p)) return fs::canonical(p).string();
  return "";
}

/// A fresh, empty temporary directory for one test. The process id is part of the name: ctest
/// runs each test case in its own process, possibly in parallel (`ctest -j`).
inline std::string MakeTempDir(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path p =
      fs::temp_directory_path() / ("vinsm_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

}  // namespace vinsm::testing

/// Skips the current test with a clear message when the shared data is absent.
#define VINSM_REQUIRE_SHARED_DATA(dir_var)                                                     \
  const std::string dir_var = ::vinsm::testing::SharedDataDir();                               \
  if (dir_var.empty()) {                                                                       \
    GTEST_SKIP() << "../shared/data not found (set VINSM_SHARED_DIR): real-data test skipped"; \
  }
