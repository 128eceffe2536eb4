#pragma once

// Helpers shared by the libFuzzer targets: the parsers under test read files, so each input is
// written to one per-process file on tmpfs, and the targets check the parsers' documented
// guarantees (a vinsm::Error naming the source, finite outputs, ...) with FUZZ_CHECK, which
// aborts so that libFuzzer records the input as a crash.

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#define FUZZ_CHECK(cond, what)                                                                 \
  do {                                                                                         \
    if (!(cond)) {                                                                             \
      std::fprintf(stderr, "FUZZ_CHECK failed at %s:%d: %s (%s)\n", __FILE__, __LINE__, #cond, \
                   std::string(what).c_str());                                                 \
      std::abort();                                                                            \
    }                                                                                          \
  } while (false)

namespace vinsm::fuzz {

/// A file that holds the current input: /dev/shm when present (no disk writes per input),
/// else the system temporary folder. Named after the target and the process id, so parallel
/// fuzzing jobs (-jobs=N) do not share it; removed when the process exits normally.
class InputFile {
 public:
  explicit InputFile(const std::string& name, const std::string& extension = "") {
    const std::filesystem::path dir = std::filesystem::is_directory("/dev/shm")
                                          ? std::filesystem::path("/dev/shm")
                                          : std::filesystem::temp_directory_path();
    path_ = (dir / ("vinsm_" + name + "_" + std::to_string(::getpid()) + extension)).string();
  }
  ~InputFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  /// Replaces the file's contents with `bytes`; returns the path.
  const std::string& Write(std::string_view bytes) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    FUZZ_CHECK(out.good(), "cannot write " + path_);
    return path_;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return std::string_view(reinterpret_cast<const char*>(data), size);
}

/// True when `message` begins with `source` (every vinsm::Error names its file first).
inline bool NamesSource(const std::string& message, const std::string& source) {
  return message.rfind(source, 0) == 0;
}

}  // namespace vinsm::fuzz
