// Fuzzes the image decoding behind the bag reader (io/image_decode.h), which turns the bytes of
// sensor_msgs/Image and sensor_msgs/CompressedImage messages into cv::Mat.
//
// Input layout: byte 0 bit 0 selects raw (0) or compressed (1), bits 1-2 the target (grey,
// colour, depth); byte 1 picks the encoding / format from a list (an index past the list uses
// the remaining bytes up to the first NUL as the name). Raw: bytes 2-7 are width, height and
// step as little-endian uint16 and byte 8 bit 0 is is_bigendian; the pixel data follows.
// Compressed: the data follows byte 1. A result is either an error with a message, or an image
// of the target's type that owns its pixels (and, for raw input, has the message's size).

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "fuzz_util.h"
#include "vinsm/io/image_decode.h"

namespace {

constexpr const char* kEncodings[] = {"mono8", "8UC1",   "bgr8",  "rgb8",  "bgra8",
                                      "rgba8", "mono16", "16UC1", "32FC1", "yuv422"};
constexpr const char* kFormats[] = {"png",
                                    "jpeg",
                                    "bgr8; jpeg compressed bgr8",
                                    "16UC1; compressedDepth png",
                                    "32FC1; compressedDepth",
                                    "mono16; png compressed"};

std::uint32_t ReadU16(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8);
}

// Picks a name from `names` by `index`, or takes it from the data (consuming it up to a NUL).
template <std::size_t N>
std::string PickName(const char* const (&names)[N], std::uint8_t index, const std::uint8_t** data,
                     std::size_t* size) {
  if (index < N) return names[index];
  std::string name;
  while (*size > 0 && **data != 0) {
    name += static_cast<char>(**data);
    ++*data;
    --*size;
  }
  if (*size > 0) {  // the NUL
    ++*data;
    --*size;
  }
  return name;
}

void CheckResult(const vinsm::ImageDecodeResult& r, vinsm::ImageTarget target) {
  if (!r.ok()) {
    FUZZ_CHECK(r.image.empty(), "failed decode returned an image");
    FUZZ_CHECK(!r.message.empty() && *vinsm::DecodeErrorKind(r.error) != '\0', r.message);
    return;
  }
  FUZZ_CHECK(!r.image.empty() && r.image.u != nullptr, "image does not own its pixels");
  switch (target) {
    case vinsm::ImageTarget::kGrey:
      FUZZ_CHECK(r.image.type() == CV_8UC1, "grey target is not CV_8UC1");
      break;
    case vinsm::ImageTarget::kColour:
      FUZZ_CHECK(r.image.type() == CV_8UC3, "colour target is not CV_8UC3");
      break;
    case vinsm::ImageTarget::kDepth:
      FUZZ_CHECK(r.image.type() == CV_16UC1 || r.image.type() == CV_32FC1,
                 "depth target is not CV_16UC1 / CV_32FC1");
      break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const bool compressed = (data[0] & 1) != 0;
  const auto target = static_cast<vinsm::ImageTarget>(((data[0] >> 1) & 3) % 3);
  const std::uint8_t index = data[1];
  data += 2;
  size -= 2;
  if (compressed) {
    const std::string format = PickName(kFormats, index, &data, &size);
    CheckResult(vinsm::DecodeCompressedImage(format, data, size, target), target);
    return 0;
  }
  if (size < 7) return 0;
  const std::uint32_t width = ReadU16(data);
  const std::uint32_t height = ReadU16(data + 2);
  const std::uint32_t step = ReadU16(data + 4);
  const bool big_endian = (data[6] & 1) != 0;
  data += 7;
  size -= 7;
  const std::string encoding = PickName(kEncodings, index, &data, &size);
  const vinsm::ImageDecodeResult r =
      vinsm::DecodeImage(encoding, width, height, step, big_endian, data, size, target);
  CheckResult(r, target);
  if (r.ok()) {
    FUZZ_CHECK(r.image.cols == static_cast<int>(width) && r.image.rows == static_cast<int>(height),
               "decoded size differs from the message's");
  }
  return 0;
}
