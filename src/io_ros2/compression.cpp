// zstd and lz4 (frame format) decompression for MCAP chunks and rosbag2 per-message compression;
// bz2 and lz4 for ROS 1 bag chunks.

#include <bzlib.h>
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>

#include "storage.h"
#include "vinsm/core/error.h"

namespace vinsm::ros2_detail {

bool IsZstdFrame(const std::uint8_t* data, std::size_t size) {
  static constexpr std::uint8_t kMagic[4] = {0x28, 0xb5, 0x2f, 0xfd};
  return size >= 4 && std::memcmp(data, kMagic, 4) == 0;
}

void ZstdDecompress(const std::uint8_t* data, std::size_t size, std::size_t limit,
                    std::vector<std::uint8_t>* out) {
  // Streaming, so that a frame without its content size (or lying about it) still cannot make
  // the output exceed `limit`.
  const std::unique_ptr<ZSTD_DStream, decltype(&ZSTD_freeDStream)> stream(ZSTD_createDStream(),
                                                                          &ZSTD_freeDStream);
  if (!stream) throw Error("zstd: out of memory");
  const unsigned long long declared = ZSTD_getFrameContentSize(data, size);
  out->clear();
  if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != ZSTD_CONTENTSIZE_ERROR &&
      declared <= limit) {
    out->reserve(static_cast<std::size_t>(declared));
  }
  ZSTD_inBuffer in{data, size, 0};
  std::size_t produced = 0;
  std::size_t ret = 1;
  while (ret != 0) {
    if (out->size() - produced < ZSTD_DStreamOutSize()) {
      if (out->size() >= limit) throw Error("zstd: more than " + std::to_string(limit) + " bytes");
      out->resize(std::min(limit, out->size() + std::max(ZSTD_DStreamOutSize(), out->size())));
    }
    ZSTD_outBuffer o{out->data() + produced, out->size() - produced, 0};
    ret = ZSTD_decompressStream(stream.get(), &o, &in);
    if (ZSTD_isError(ret)) throw Error(std::string("zstd: ") + ZSTD_getErrorName(ret));
    produced += o.pos;
    if (ret != 0 && in.pos == in.size && o.pos < o.size) throw Error("zstd: truncated frame");
  }
  out->resize(produced);
}

void Lz4Decompress(const std::uint8_t* data, std::size_t size, std::size_t expected,
                   std::vector<std::uint8_t>* out) {
  LZ4F_dctx* raw = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION))) {
    throw Error("lz4: out of memory");
  }
  const std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> ctx(
      raw, &LZ4F_freeDecompressionContext);
  out->resize(expected);
  std::size_t in_pos = 0;
  std::size_t out_pos = 0;
  std::size_t ret = 1;
  while (ret != 0) {
    std::size_t in_size = size - in_pos;
    std::size_t out_size = expected - out_pos;
    ret = LZ4F_decompress(ctx.get(), out->data() + out_pos, &out_size, data + in_pos, &in_size,
                          nullptr);
    if (LZ4F_isError(ret)) throw Error(std::string("lz4: ") + LZ4F_getErrorName(ret));
    in_pos += in_size;
    out_pos += out_size;
    if (ret != 0 && (in_pos == size || (out_pos == expected && in_size == 0 && out_size == 0))) {
      throw Error("lz4: truncated frame or wrong uncompressed size");
    }
  }
  if (out_pos != expected) {
    throw Error("lz4: " + std::to_string(out_pos) + " bytes, expected " + std::to_string(expected));
  }
}

void Bz2Decompress(const std::uint8_t* data, std::size_t size, std::size_t expected,
                   std::vector<std::uint8_t>* out) {
  if (size > std::numeric_limits<unsigned int>::max()) throw Error("bz2: input too large");
  bz_stream stream{};
  if (BZ2_bzDecompressInit(&stream, 0, 0) != BZ_OK) throw Error("bz2: out of memory");
  const std::unique_ptr<bz_stream, int (*)(bz_stream*)> end(&stream, &BZ2_bzDecompressEnd);
  // bzlib's API takes non-const pointers but does not write the input.
  stream.next_in = const_cast<char*>(reinterpret_cast<const char*>(data));
  stream.avail_in = static_cast<unsigned int>(size);
  // The output grows as it is produced (a small file cannot make it allocate its claimed size),
  // up to one byte more than expected, to see a stream that is too long.
  out->clear();
  std::size_t produced = 0;
  for (;;) {
    if (produced == out->size()) {
      if (out->size() > expected) throw Error("bz2: more bytes than the chunk's size");
      out->resize(std::min(expected + 1, std::max<std::size_t>(1 << 16, 2 * out->size())));
    }
    const std::size_t room =
        std::min<std::size_t>(out->size() - produced, std::numeric_limits<unsigned int>::max());
    stream.next_out = reinterpret_cast<char*>(out->data() + produced);
    stream.avail_out = static_cast<unsigned int>(room);
    const int ret = BZ2_bzDecompress(&stream);
    produced += room - stream.avail_out;
    if (ret == BZ_STREAM_END) break;
    if (ret != BZ_OK) throw Error("bz2: corrupt stream (code " + std::to_string(ret) + ")");
    if (stream.avail_in == 0 && stream.avail_out > 0) throw Error("bz2: truncated stream");
  }
  if (produced > expected) throw Error("bz2: more bytes than the chunk's size");
  out->resize(produced);
}

}  // namespace vinsm::ros2_detail
