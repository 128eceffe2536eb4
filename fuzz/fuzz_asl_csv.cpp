// Fuzzes the ASL/EuRoC CSV readers. The first byte picks the reader (value % 3: '0' IMU
// data.csv, '1' camera data.csv, '2' state_groundtruth_estimate0/data.csv, so seed files start
// with that digit); the rest is the file. Readers never throw on content: bad rows are skipped
// with counted warnings, and what they return keeps the documented invariants (strictly
// increasing stamps, finite values, unit quaternions, non-empty file names).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/asl.h"

namespace {

template <typename Rows, typename Stamp>
void CheckIncreasing(const Rows& rows, Stamp stamp) {
  for (std::size_t i = 1; i < rows.size(); ++i) {
    FUZZ_CHECK(stamp(rows[i]) > stamp(rows[i - 1]), "stamps not strictly increasing");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const vinsm::fuzz::InputFile file("asl", ".csv");
  const std::string& path = file.Write(vinsm::fuzz::AsText(data + 1, size - 1));
  vinsm::Diagnostics diag;
  switch (data[0] % 3) {
    case 0: {
      const auto samples = vinsm::ReadAslImu(path, &diag);
      CheckIncreasing(samples, [](const vinsm::ImuSample& s) { return s.t_ns; });
      for (const auto& s : samples) {
        FUZZ_CHECK(s.gyro.allFinite() && s.accel.allFinite(), "non-finite IMU sample");
      }
      break;
    }
    case 1: {
      const auto entries = vinsm::ReadAslImageList(path, &diag);
      CheckIncreasing(entries, [](const vinsm::ImageEntry& e) { return e.t_ns; });
      for (const auto& e : entries) {
        FUZZ_CHECK(!e.filename.empty() && e.line >= 1, "empty image entry");
      }
      break;
    }
    default: {
      const auto states = vinsm::ReadAslGroundTruth(path, &diag);
      CheckIncreasing(states, [](const vinsm::GroundTruthState& s) { return s.t_ns; });
      for (const auto& s : states) {
        FUZZ_CHECK(s.T_w_b.p.allFinite() && s.v_w.allFinite() && s.b_g.allFinite() &&
                       s.b_a.allFinite() && std::abs(s.T_w_b.q.norm() - 1.0) < 1e-9,
                   "bad ground-truth state");
      }
      break;
    }
  }
  for (const std::string& message : diag.Messages()) {
    FUZZ_CHECK(message.find(path) != std::string::npos, message);
  }
  return 0;
}
