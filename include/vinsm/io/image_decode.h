#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace vinsm {

/// What a decoded image is for; it decides the output type.
enum class ImageTarget {
  kGrey,    ///< CV_8UC1 for the front end (colour is converted, mono16 keeps its high byte)
  kColour,  ///< CV_8UC3 BGR (grey is replicated to three channels)
  kDepth,   ///< CV_16UC1 raw units or CV_32FC1 metres, unchanged
};

/// Why decoding failed; each maps to one Diagnostics kind (see DecodeErrorKind).
enum class ImageDecodeError {
  kNone,
  kUnknownEncoding,  ///< encoding not supported at all
  kWrongType,        ///< supported encoding, but not usable for the target (e.g. rgb8 as depth)
  kBadSize,          ///< zero/huge dimensions, step < row bytes, data shorter than step * height
  kCorrupt,          ///< compressed data that the codec cannot decode
};

/// Diagnostics kind of an error: "unknown_encoding", "wrong_image_type", "bad_image_size",
/// "corrupt_image" ("" for kNone).
const char* DecodeErrorKind(ImageDecodeError error);

/// Outcome of a decode: a freshly allocated image that owns its pixels, or an error with a
/// message saying what was expected.
struct ImageDecodeResult {
  cv::Mat image;
  ImageDecodeError error = ImageDecodeError::kNone;
  std::string message;
  bool ok() const { return error == ImageDecodeError::kNone; }
};

/// Decodes raw pixels laid out as in sensor_msgs/Image: `height` rows of `step` bytes, each row
/// starting with `width` pixels of the given encoding (REP 118 / sensor_msgs image_encodings:
/// mono8, 8UC1, bgr8, rgb8, bgra8, rgba8, mono16, 16UC1, 32FC1). Multi-byte pixels are
/// byte-swapped when `big_endian` differs from the host. Bytes past step * height are ignored.
/// Pure function without ROS types, safe on arbitrary input (meant to be fuzzed).
ImageDecodeResult DecodeImage(const std::string& encoding, std::uint32_t width,
                              std::uint32_t height, std::uint32_t step, bool big_endian,
                              const std::uint8_t* data, std::size_t size, ImageTarget target);

/// Decodes sensor_msgs/CompressedImage data (PNG, JPEG or anything cv::imdecode reads). `format`
/// follows image_transport: "png", "jpeg", "bgr8; jpeg compressed bgr8", ...; a format containing
/// "compressedDepth" (compressed_depth_image_transport) has a 12-byte configuration header before
/// the PNG, which is skipped; only its 16UC1 variant (raw PNG depth) is supported.
/// For kDepth the decoded image must be 16-bit single channel.
ImageDecodeResult DecodeCompressedImage(const std::string& format, const std::uint8_t* data,
                                        std::size_t size, ImageTarget target);

}  // namespace vinsm
