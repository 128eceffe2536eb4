// Fuzzes the rosbag2 SQLite3 path: an input starting with the SQLite header is a .db3 file read
// as fuzz_mcap reads an MCAP file (SQLite itself checks the database structure; this fuzzes what
// vinsm does with what the tables hold: topic declarations, per-message zstd, CDR); any other
// input is one CDR message given to every decoder of cdr.h, which must throw vinsm::Error or
// return without reading outside the message.

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "ros2_fuzz_common.h"
#include "vinsm/io_ros2/cdr.h"
#include "vinsm/io_ros2/ros2_bag.h"

namespace {

template <class F>
void Decode(F&& f) {
  try {
    f();
  } catch (const vinsm::Error&) {  // malformed: the reader counts it as a warning
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 16 || std::memcmp(data, "SQLite format 3", 16) != 0) {
    using namespace vinsm::cdr;
    Decode([&] { DecodeImu(data, size); });
    Decode([&] {
      const ImageMsg m = DecodeImage(data, size);
      FUZZ_CHECK(m.data >= data && m.data + m.size <= data + size, "image data outside input");
    });
    Decode([&] {
      const CompressedImageMsg m = DecodeCompressedImage(data, size);
      FUZZ_CHECK(m.data >= data && m.data + m.size <= data + size, "data outside input");
    });
    for (const std::string& type : PoseTypes()) Decode([&] { DecodePose(type, data, size); });
    return 0;
  }
  static const vinsm::fuzz::InputFile file("fuzz_ros2_sqlite", ".db3");
  const std::string& path = file.Write(vinsm::fuzz::AsText(data, size));
  vinsm::Ros2ReaderOptions options;
  options.max_chunk_bytes = 1 << 24;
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
