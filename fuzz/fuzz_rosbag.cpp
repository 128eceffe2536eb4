// Fuzzes the ROS 1 bag reader (src/io_ros2/ros1_file.cpp and ros1_msg.cpp under the bag reader,
// pose reader, info and metadata; no librosbag): the input is a .bag file. Seeds: small bags
// written by RosbagWriter (uncompressed, lz4, bz2).

#include <cstddef>
#include <cstdint>
#include <exception>

#include "ros2_fuzz_common.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const vinsm::fuzz::InputFile file("fuzz_rosbag", ".bag");
  const std::string& path = file.Write(vinsm::fuzz::AsText(data, size));
  const vinsm::RigConfig rig = vinsm::fuzz::SeedRig();
  const auto guarded = [&](auto&& read) {
    try {
      read();
    } catch (const vinsm::Error& e) {
      FUZZ_CHECK(vinsm::fuzz::NamesSource(e.what(), path), e.what());
    }
  };
  guarded([&] { vinsm::ReadRosbagInfo(path); });
  guarded([&] {
    const auto source = vinsm::OpenRosbagDataset(path, rig);
    vinsm::fuzz::Drain(source.get(), rig);
  });
  guarded([&] { vinsm::ReadRosbagPoses(path, "/gt"); });
  guarded([&] { vinsm::ReadRosbagMetadata(path); });
  return 0;
}
