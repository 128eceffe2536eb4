#include "vinsm/io/image_decode.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <limits>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace vinsm {
namespace {

// Larger sides are certainly corrupt headers; the limit also keeps sizes inside int for cv::Mat.
constexpr std::uint32_t kMaxSide = 1u << 20;

// Bytes of the compressed_depth_image_transport ConfigHeader (int32 format, float quant[2]).
constexpr std::size_t kCompressedDepthHeaderBytes = 12;

enum class PixelKind { kGrey8, kBgr8, kRgb8, kBgra8, kRgba8, kMono16, kDepth16, kDepth32F };

struct EncodingInfo {
  const char* name;
  PixelKind kind;
  int cv_type;
};

constexpr EncodingInfo kEncodings[] = {
    {"mono8", PixelKind::kGrey8, CV_8UC1},     {"8UC1", PixelKind::kGrey8, CV_8UC1},
    {"bgr8", PixelKind::kBgr8, CV_8UC3},       {"rgb8", PixelKind::kRgb8, CV_8UC3},
    {"bgra8", PixelKind::kBgra8, CV_8UC4},     {"rgba8", PixelKind::kRgba8, CV_8UC4},
    {"mono16", PixelKind::kMono16, CV_16UC1},  {"16UC1", PixelKind::kDepth16, CV_16UC1},
    {"32FC1", PixelKind::kDepth32F, CV_32FC1},
};

const EncodingInfo* FindEncoding(const std::string& encoding) {
  for (const auto& e : kEncodings) {
    if (encoding == e.name) return &e;
  }
  return nullptr;
}

constexpr bool HostIsBigEndian() {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  return true;
#else
  return false;
#endif
}

ImageDecodeResult Fail(ImageDecodeError error, std::string message) {
  ImageDecodeResult r;
  r.error = error;
  r.message = std::move(message);
  return r;
}

const char* TargetName(ImageTarget target) {
  switch (target) {
    case ImageTarget::kGrey:
      return "a grey image";
    case ImageTarget::kColour:
      return "a colour image";
    case ImageTarget::kDepth:
      return "a depth image";
  }
  return "?";
}

// Copies `height` rows of `row_bytes` from a buffer with stride `step` into a continuous Mat,
// swapping the bytes of each `elem_bytes`-sized value when asked. Works for any step alignment.
cv::Mat CopyRows(const std::uint8_t* data, int width, int height, std::size_t step, int cv_type,
                 bool swap_bytes) {
  cv::Mat out(height, width, cv_type);
  const std::size_t row_bytes = static_cast<std::size_t>(width) * out.elemSize();
  for (int r = 0; r < height; ++r) {
    std::memcpy(out.ptr(r), data + static_cast<std::size_t>(r) * step, row_bytes);
  }
  if (swap_bytes) {
    const std::size_t elem = out.elemSize1();
    std::uint8_t* p = out.data;
    const std::size_t total = out.total() * out.elemSize();
    for (std::size_t i = 0; i + elem <= total; i += elem) std::reverse(p + i, p + i + elem);
  }
  return out;
}

ImageDecodeResult Success(cv::Mat image) {
  ImageDecodeResult r;
  r.image = std::move(image);
  return r;
}

// Converts an 8-bit image with `channels` channels (BGR order unless `rgb`) to the target.
ImageDecodeResult ConvertIntensity8(const cv::Mat& src, bool rgb, ImageTarget target) {
  cv::Mat out;
  const int channels = src.channels();
  if (target == ImageTarget::kGrey) {
    if (channels == 1) {
      src.copyTo(out);
    } else if (channels == 3) {
      cv::cvtColor(src, out, rgb ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
    } else {
      cv::cvtColor(src, out, rgb ? cv::COLOR_RGBA2GRAY : cv::COLOR_BGRA2GRAY);
    }
  } else {
    if (channels == 1) {
      cv::cvtColor(src, out, cv::COLOR_GRAY2BGR);
    } else if (channels == 3) {
      if (rgb) {
        cv::cvtColor(src, out, cv::COLOR_RGB2BGR);
      } else {
        src.copyTo(out);
      }
    } else {
      cv::cvtColor(src, out, rgb ? cv::COLOR_RGBA2BGR : cv::COLOR_BGRA2BGR);
    }
  }
  return Success(std::move(out));
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

const char* DecodeErrorKind(ImageDecodeError error) {
  switch (error) {
    case ImageDecodeError::kNone:
      return "";
    case ImageDecodeError::kUnknownEncoding:
      return "unknown_encoding";
    case ImageDecodeError::kWrongType:
      return "wrong_image_type";
    case ImageDecodeError::kBadSize:
      return "bad_image_size";
    case ImageDecodeError::kCorrupt:
      return "corrupt_image";
  }
  return "";
}

ImageDecodeResult DecodeImage(const std::string& encoding, std::uint32_t width,
                              std::uint32_t height, std::uint32_t step, bool big_endian,
                              const std::uint8_t* data, std::size_t size, ImageTarget target) {
  const EncodingInfo* info = FindEncoding(encoding);
  if (info == nullptr) {
    return Fail(ImageDecodeError::kUnknownEncoding,
                "unknown encoding '" + encoding +
                    "' (expected mono8, 8UC1, bgr8, rgb8, bgra8, rgba8, mono16, 16UC1 or 32FC1)");
  }
  const bool depth_encoding =
      info->kind == PixelKind::kDepth16 || info->kind == PixelKind::kDepth32F;
  const bool depth_usable = depth_encoding || info->kind == PixelKind::kMono16;
  if ((target == ImageTarget::kDepth && !depth_usable) ||
      (target != ImageTarget::kDepth && depth_encoding)) {
    return Fail(ImageDecodeError::kWrongType,
                "encoding '" + encoding + "' cannot be used as " + TargetName(target));
  }
  const std::string dims = std::to_string(width) + "x" + std::to_string(height);
  if (width == 0 || height == 0 || width > kMaxSide || height > kMaxSide) {
    return Fail(ImageDecodeError::kBadSize, "image size " + dims + " (expected each side in 1.." +
                                                std::to_string(kMaxSide) + ")");
  }
  const std::size_t elem_bytes = CV_ELEM_SIZE(info->cv_type);
  const std::uint64_t row_bytes = static_cast<std::uint64_t>(width) * elem_bytes;
  if (step < row_bytes) {
    return Fail(ImageDecodeError::kBadSize, "step " + std::to_string(step) + " < " +
                                                std::to_string(row_bytes) + " bytes of a " + dims +
                                                " " + encoding + " row");
  }
  const std::uint64_t needed = static_cast<std::uint64_t>(step) * height;
  if (data == nullptr || size < needed) {
    return Fail(ImageDecodeError::kBadSize,
                "data has " + std::to_string(size) + " bytes, expected step * height = " +
                    std::to_string(needed) + " for " + dims + " " + encoding);
  }
  const int w = static_cast<int>(width);
  const int h = static_cast<int>(height);

  if (CV_MAT_DEPTH(info->cv_type) == CV_8U) {
    // 8-bit rows can be read in place at any stride; the conversion allocates the output.
    const cv::Mat view(h, w, info->cv_type, const_cast<std::uint8_t*>(data), step);
    const bool rgb = info->kind == PixelKind::kRgb8 || info->kind == PixelKind::kRgba8;
    return ConvertIntensity8(view, rgb, target);
  }

  cv::Mat wide = CopyRows(data, w, h, step, info->cv_type, big_endian != HostIsBigEndian());
  if (target == ImageTarget::kDepth) return Success(std::move(wide));
  // mono16 for the front end: keep the 8 most significant bits (truncation, not rounding, so
  // that 0xFFFF stays 255 and equal high bytes give equal grey levels).
  cv::Mat grey(h, w, CV_8UC1);
  for (int r = 0; r < h; ++r) {
    const std::uint16_t* in = wide.ptr<std::uint16_t>(r);
    std::uint8_t* out = grey.ptr<std::uint8_t>(r);
    for (int c = 0; c < w; ++c) out[c] = static_cast<std::uint8_t>(in[c] >> 8);
  }
  if (target == ImageTarget::kGrey) return Success(std::move(grey));
  return ConvertIntensity8(grey, false, target);
}

ImageDecodeResult DecodeCompressedImage(const std::string& format, const std::uint8_t* data,
                                        std::size_t size, ImageTarget target) {
  const std::string fmt = Lower(format);
  std::size_t offset = 0;
  if (fmt.find("compresseddepth") != std::string::npos) {
    if (target != ImageTarget::kDepth) {
      return Fail(ImageDecodeError::kWrongType,
                  "format '" + format + "' cannot be used as " + TargetName(target));
    }
    if (fmt.rfind("16uc1", 0) != 0 && fmt.rfind("mono16", 0) != 0) {
      return Fail(ImageDecodeError::kUnknownEncoding,
                  "format '" + format +
                      "': only 16UC1 compressedDepth is supported (not quantised inverse depth)");
    }
    offset = kCompressedDepthHeaderBytes;
  }
  if (data == nullptr || size <= offset) {
    return Fail(ImageDecodeError::kCorrupt,
                "compressed data has " + std::to_string(size) + " bytes (format '" + format + "')");
  }
  if (size - offset > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    return Fail(ImageDecodeError::kBadSize,
                "compressed data has " + std::to_string(size) + " bytes (more than 2 GiB)");
  }
  // cv::imdecode picks its codec by content, and some of Debian's (GDCM for DICOM) abort on
  // malformed input (found by fuzz_image_decode): only the two codecs image_transport's
  // compressed plugins write reach it.
  static constexpr std::uint8_t kPng[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static constexpr std::uint8_t kJpeg[] = {0xff, 0xd8, 0xff};
  const auto starts_with = [&](const std::uint8_t* magic, std::size_t n) {
    return size - offset >= n && std::equal(magic, magic + n, data + offset);
  };
  if (!starts_with(kPng, sizeof(kPng)) && !starts_with(kJpeg, sizeof(kJpeg))) {
    return Fail(ImageDecodeError::kCorrupt,
                "compressed data of format '" + format + "' is neither PNG nor JPEG data");
  }
  const cv::Mat buffer(1, static_cast<int>(size - offset), CV_8UC1,
                       const_cast<std::uint8_t*>(data + offset));
  int flags = cv::IMREAD_GRAYSCALE;
  if (target == ImageTarget::kColour) flags = cv::IMREAD_COLOR;
  if (target == ImageTarget::kDepth) flags = cv::IMREAD_UNCHANGED;
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(buffer, flags);
  } catch (const cv::Exception& e) {
    return Fail(ImageDecodeError::kCorrupt, "cannot decode " + std::to_string(size) +
                                                " bytes of format '" + format + "': " + e.what());
  }
  if (decoded.empty()) {
    return Fail(ImageDecodeError::kCorrupt,
                "cannot decode " + std::to_string(size) + " bytes of format '" + format + "'");
  }
  if (target == ImageTarget::kDepth && decoded.type() != CV_16UC1) {
    return Fail(ImageDecodeError::kWrongType,
                "format '" + format + "' decoded to " + cv::typeToString(decoded.type()) +
                    ", expected 16-bit single-channel depth (CV_16UC1)");
  }
  return Success(std::move(decoded));
}

}  // namespace vinsm
