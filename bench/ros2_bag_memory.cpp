// Peak memory of the ROS 2 reader on a large MCAP (docs/BENCHMARKS.md, "ROS 2 bag memory").
//
//   ros2_bag_memory write DATASET OUT.mcap REPEATS   the simulator dataset (ASL folder) as MCAP,
//                                                    REPEATS times back to back (stamps shifted)
//   ros2_bag_memory read BAG RIG.yaml                OpenRos2Dataset + every measurement
//
// Each prints the file size, the counts and the peak resident set size (getrusage ru_maxrss) of
// the process, so that `read` on files of different sizes shows whether memory follows the file.
// The simulator renders slowly (a multi-GB flight takes hours on two cores); repeating its output
// gives a multi-GB file of its real images in seconds.

#include <sys/resource.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <variant>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"
#include "vinsm/io_ros2/ros2_bag.h"
#include "vinsm/io_ros2/ros2_writer.h"

namespace {

long PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024;  // kilobytes on Linux
}

int Write(const std::string& dataset, const std::string& out, int repeats) {
  const vinsm::RigConfig rig = vinsm::LoadRigConfig(dataset + "/rig.yaml");
  // Decoded once (PNG decoding is the slow part), written REPEATS times.
  std::vector<vinsm::Measurement> all;
  auto source = vinsm::OpenAslDataset(dataset, rig);
  while (auto m = source->Next()) all.push_back(std::move(*m));
  if (all.empty()) throw vinsm::Error(dataset + ": no measurements");
  const std::int64_t span =
      vinsm::MeasurementTime(all.back()) - vinsm::MeasurementTime(all.front()) + 5000000;
  vinsm::Ros2BagWriter writer(out);
  std::size_t messages = 0;
  for (int r = 0; r < repeats; ++r) {
    const std::int64_t shift = r * span;  // the next copy starts 5 ms after this one ends
    for (const vinsm::Measurement& m : all) {
      if (const auto* s = std::get_if<vinsm::ImuSample>(&m)) {
        vinsm::ImuSample shifted = *s;
        shifted.t_ns += shift;
        writer.WriteImu(rig.imu.topic, shifted, "imu");
        ++messages;
        continue;
      }
      const auto& f = std::get<vinsm::CameraFrame>(m);
      const vinsm::ModuleCalib& mod = rig.modules[static_cast<std::size_t>(f.module)];
      writer.WriteImage(mod.image_topic, f.t_ns + shift, f.image, mod.id + "_cam0");
      if (!f.image_right.empty()) {
        writer.WriteImage(mod.image_topic_right, f.t_ns + shift, f.image_right, mod.id + "_cam1");
      }
      if (!f.depth.empty()) {
        writer.WriteImage(mod.depth_topic, f.t_ns + shift, f.depth, mod.id + "_cam0");
      }
      messages += 1 + !f.image_right.empty() + !f.depth.empty();
    }
  }
  writer.Close();
  std::printf("wrote %s: %.2f GB, %zu messages, peak RSS %ld MB\n", out.c_str(),
              static_cast<double>(std::filesystem::file_size(out)) / 1e9, messages, PeakRssMb());
  return 0;
}

int Read(const std::string& bag, const std::string& rig_path) {
  const vinsm::RigConfig rig = vinsm::LoadRigConfig(rig_path);
  const auto source = vinsm::OpenRos2Dataset(bag, rig);
  const long after_index = PeakRssMb();
  std::size_t imu = 0;
  std::size_t frames = 0;
  while (const auto m = source->Next())
    (std::holds_alternative<vinsm::ImuSample>(*m) ? imu : frames)++;
  std::printf(
      "read %s: %.2f GB, %zu IMU samples, %zu frames, %zu warnings, peak RSS %ld MB after "
      "indexing, %ld MB at the end\n",
      bag.c_str(), static_cast<double>(std::filesystem::file_size(bag)) / 1e9, imu, frames,
      source->diagnostics().Total(), after_index, PeakRssMb());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "write" && argc == 5) return Write(argv[2], argv[3], std::stoi(argv[4]));
    if (mode == "read" && argc == 4) return Read(argv[2], argv[3]);
    std::fprintf(stderr,
                 "usage: ros2_bag_memory write DATASET OUT.mcap REPEATS | read BAG RIG.yaml\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ros2_bag_memory: %s\n", e.what());
    return 1;
  }
}
