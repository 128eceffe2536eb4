// Fuzzes the MCAP reader (src/io_ros2/mcap_file.cpp) and the CDR decoding behind it: the input is
// an .mcap file, read as `vinsm info --bag`, `vinsm run` (measurement stream), `vinsm eval`
// (poses) and the rig lookup (metadata) read it. Seeds: small MCAP files written by
// Ros2BagWriter (chunked / unchunked, none / zstd / lz4, with / without summary).

#include <cstddef>
#include <cstdint>

#include "ros2_fuzz_common.h"
#include "vinsm/io_ros2/ros2_bag.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const vinsm::fuzz::InputFile file("fuzz_mcap", ".mcap");
  const std::string& path = file.Write(vinsm::fuzz::AsText(data, size));
  vinsm::Ros2ReaderOptions options;
  options.max_chunk_bytes = 1 << 24;  // a 16 MiB chunk claim is already damage for these inputs
  const vinsm::RigConfig rig = vinsm::fuzz::SeedRig();
  const auto guarded = [&](auto&& read) {
    try {
      read();
    } catch (const vinsm::Error& e) {
      FUZZ_CHECK(vinsm::fuzz::NamesSource(e.what(), path), e.what());
    }
  };
  guarded([&] { vinsm::ReadRos2BagInfo(path, options); });
  guarded([&] {
    const auto source = vinsm::OpenRos2Dataset(path, rig, options);
    vinsm::fuzz::Drain(source.get(), rig);
  });
  guarded([&] { vinsm::ReadRos2Poses(path, "/gt"); });
  guarded([&] { vinsm::ReadRos2BagMetadata(path); });
  return 0;
}
