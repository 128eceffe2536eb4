#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"

namespace vinsm::testing {

inline void WriteText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Number of warning messages of `kind` that contain every string of `parts`.
inline int CountMessages(const Diagnostics& diag, const std::string& kind,
                         const std::vector<std::string>& parts) {
  int n = 0;
  for (const std::string& m : diag.Messages()) {
    if (m.rfind(kind + ": ", 0) != 0) continue;
    bool all = true;
    for (const std::string& p : parts) all = all && m.find(p) != std::string::npos;
    n += all ? 1 : 0;
  }
  return n;
}

inline std::string DumpMessages(const Diagnostics& diag) {
  std::string s;
  for (const std::string& m : diag.Messages()) s += m + "\n";
  return s;
}

inline ModuleCalib MonoModule(const std::string& id, const std::string& folder) {
  ModuleCalib m;
  m.id = id;
  m.type = ModuleType::kMono;
  m.folder = folder;
  return m;
}

inline ModuleCalib StereoModule(const std::string& id, const std::string& left,
                                const std::string& right) {
  ModuleCalib m;
  m.id = id;
  m.type = ModuleType::kStereo;
  m.folder = left;
  m.folder_right = right;
  return m;
}

inline ModuleCalib RgbdModule(const std::string& id, const std::string& colour,
                              const std::string& depth) {
  ModuleCalib m;
  m.id = id;
  m.type = ModuleType::kRgbd;
  m.folder = colour;
  m.depth_folder = depth;
  return m;
}

}  // namespace vinsm::testing
