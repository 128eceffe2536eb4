#include "vinsm/io/image_decode.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace vinsm {
namespace {

cv::Mat RandomImage(int rows, int cols, int type, std::uint64_t seed) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  if (CV_MAT_DEPTH(type) == CV_32F) {
    rng.fill(m, cv::RNG::UNIFORM, 0.1, 10.0);
  } else {
    rng.fill(m, cv::RNG::UNIFORM, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  }
  return m;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int r = 0; r < a.rows; ++r) {
    if (std::memcmp(a.ptr(r), b.ptr(r), static_cast<std::size_t>(a.cols) * a.elemSize()) != 0) {
      return false;
    }
  }
  return true;
}

// Lays an image out as a sensor_msgs/Image payload with `pad` extra bytes per row (filled with
// 0xAB so a reader that ignores the step would see them) and optional byte swapping.
std::vector<std::uint8_t> Serialize(const cv::Mat& m, std::uint32_t pad, bool swap = false) {
  const std::size_t row = static_cast<std::size_t>(m.cols) * m.elemSize();
  const std::size_t step = row + pad;
  std::vector<std::uint8_t> data(step * static_cast<std::size_t>(m.rows), 0xAB);
  for (int r = 0; r < m.rows; ++r) {
    std::uint8_t* dst = data.data() + static_cast<std::size_t>(r) * step;
    std::memcpy(dst, m.ptr(r), row);
    if (swap) {
      const std::size_t e = m.elemSize1();
      for (std::size_t i = 0; i < row; i += e) std::reverse(dst + i, dst + i + e);
    }
  }
  return data;
}

ImageDecodeResult Decode(const std::string& encoding, const cv::Mat& m, std::uint32_t pad,
                         ImageTarget target, bool big_endian = false) {
  const auto data = Serialize(m, pad, big_endian);
  const auto step = static_cast<std::uint32_t>(m.cols * m.elemSize() + pad);
  return DecodeImage(encoding, static_cast<std::uint32_t>(m.cols),
                     static_cast<std::uint32_t>(m.rows), step, big_endian, data.data(), data.size(),
                     target);
}

TEST(DecodeImage, Mono8WithPaddedStepIsCopiedExactly) {
  const cv::Mat grey = RandomImage(5, 7, CV_8UC1, 1);
  for (const char* enc : {"mono8", "8UC1"}) {
    auto data = Serialize(grey, 3);
    const auto r = DecodeImage(enc, 7, 5, 10, false, data.data(), data.size(), ImageTarget::kGrey);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_TRUE(Equal(r.image, grey));
    // The result owns its pixels: the message buffer may be reused afterwards.
    std::fill(data.begin(), data.end(), 0);
    EXPECT_TRUE(Equal(r.image, grey));
  }
}

TEST(DecodeImage, ColourEncodingsConvertToTheSameGrey) {
  const cv::Mat bgr = RandomImage(6, 9, CV_8UC3, 2);
  cv::Mat rgb, bgra, rgba, expected;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  cv::cvtColor(bgr, rgba, cv::COLOR_BGR2RGBA);
  cv::cvtColor(bgr, expected, cv::COLOR_BGR2GRAY);
  const std::pair<const char*, cv::Mat> cases[] = {
      {"bgr8", bgr}, {"rgb8", rgb}, {"bgra8", bgra}, {"rgba8", rgba}};
  for (const auto& [enc, img] : cases) {
    const auto grey = Decode(enc, img, 1, ImageTarget::kGrey);
    ASSERT_TRUE(grey.ok()) << enc << ": " << grey.message;
    EXPECT_TRUE(Equal(grey.image, expected)) << enc;
    const auto colour = Decode(enc, img, 2, ImageTarget::kColour);
    ASSERT_TRUE(colour.ok()) << enc << ": " << colour.message;
    EXPECT_TRUE(Equal(colour.image, bgr)) << enc;
  }
}

TEST(DecodeImage, GreyAsColourReplicatesChannels) {
  const cv::Mat grey = RandomImage(4, 5, CV_8UC1, 3);
  const auto r = Decode("mono8", grey, 0, ImageTarget::kColour);
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_EQ(r.image.type(), CV_8UC3);
  for (int y = 0; y < grey.rows; ++y) {
    for (int x = 0; x < grey.cols; ++x) {
      const auto px = r.image.at<cv::Vec3b>(y, x);
      const auto g = grey.at<std::uint8_t>(y, x);
      EXPECT_EQ(px[0], g);
      EXPECT_EQ(px[1], g);
      EXPECT_EQ(px[2], g);
    }
  }
}

TEST(DecodeImage, Depth16InBothByteOrders) {
  const cv::Mat depth = RandomImage(5, 6, CV_16UC1, 4);
  for (const char* enc : {"16UC1", "mono16"}) {
    for (const bool big : {false, true}) {
      // Odd padding: rows start at odd addresses, which must not matter.
      const auto r = Decode(enc, depth, 3, ImageTarget::kDepth, big);
      ASSERT_TRUE(r.ok()) << r.message;
      EXPECT_TRUE(Equal(r.image, depth)) << enc << " big_endian=" << big;
    }
  }
  // Bytes written big-endian but flagged little-endian must come out swapped.
  const auto data = Serialize(depth, 0, true);
  const auto wrong =
      DecodeImage("16UC1", 6, 5, 12, false, data.data(), data.size(), ImageTarget::kDepth);
  ASSERT_TRUE(wrong.ok());
  EXPECT_FALSE(Equal(wrong.image, depth));
}

TEST(DecodeImage, Float32DepthKeepsEveryBit) {
  cv::Mat depth = RandomImage(3, 4, CV_32FC1, 5);
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  for (const bool big : {false, true}) {
    const auto r = Decode("32FC1", depth, 4, ImageTarget::kDepth, big);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_TRUE(Equal(r.image, depth));  // bytewise, so the NaN counts too
  }
}

TEST(DecodeImage, Mono16ForTheFrontEndKeepsTheHighByte) {
  const cv::Mat wide = RandomImage(4, 4, CV_16UC1, 6);
  const auto grey = Decode("mono16", wide, 0, ImageTarget::kGrey);
  const auto colour = Decode("mono16", wide, 0, ImageTarget::kColour);
  ASSERT_TRUE(grey.ok()) << grey.message;
  ASSERT_TRUE(colour.ok()) << colour.message;
  ASSERT_EQ(grey.image.type(), CV_8UC1);
  ASSERT_EQ(colour.image.type(), CV_8UC3);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 4; ++x) {
      const int expected = wide.at<std::uint16_t>(y, x) / 256;
      EXPECT_EQ(grey.image.at<std::uint8_t>(y, x), expected);
      EXPECT_EQ(colour.image.at<cv::Vec3b>(y, x)[1], expected);
    }
  }
}

TEST(DecodeImage, RejectsBadInputWithTheRightError) {
  const std::vector<std::uint8_t> buf(64, 7);
  const auto dec = [&](const std::string& enc, std::uint32_t w, std::uint32_t h, std::uint32_t step,
                       std::size_t size, ImageTarget t) {
    return DecodeImage(enc, w, h, step, false, buf.data(), size, t);
  };
  const auto unknown = dec("yuv422", 4, 4, 8, 32, ImageTarget::kGrey);
  EXPECT_EQ(unknown.error, ImageDecodeError::kUnknownEncoding);
  EXPECT_NE(unknown.message.find("yuv422"), std::string::npos);
  EXPECT_TRUE(unknown.image.empty());

  const auto short_data = dec("mono8", 4, 4, 4, 15, ImageTarget::kGrey);
  EXPECT_EQ(short_data.error, ImageDecodeError::kBadSize);
  EXPECT_NE(short_data.message.find("15 bytes"), std::string::npos) << short_data.message;
  EXPECT_EQ(dec("mono8", 4, 4, 4, 16, ImageTarget::kGrey).error, ImageDecodeError::kNone);

  EXPECT_EQ(dec("bgr8", 4, 2, 11, 64, ImageTarget::kGrey).error, ImageDecodeError::kBadSize);
  EXPECT_EQ(dec("bgr8", 4, 2, 12, 64, ImageTarget::kGrey).error, ImageDecodeError::kNone);
  EXPECT_EQ(dec("mono8", 0, 4, 4, 64, ImageTarget::kGrey).error, ImageDecodeError::kBadSize);
  EXPECT_EQ(dec("mono8", 4, 0, 4, 64, ImageTarget::kGrey).error, ImageDecodeError::kBadSize);
  EXPECT_EQ(dec("mono8", 1u << 21, 1, 1u << 21, 64, ImageTarget::kGrey).error,
            ImageDecodeError::kBadSize);
  // step * height overflows 32 bits: must be computed without wrapping.
  EXPECT_EQ(dec("mono8", 1u << 20, 1u << 20, 0xFFFFFFFFu, 64, ImageTarget::kGrey).error,
            ImageDecodeError::kBadSize);
  EXPECT_EQ(DecodeImage("mono8", 2, 2, 2, false, nullptr, 4, ImageTarget::kGrey).error,
            ImageDecodeError::kBadSize);

  EXPECT_EQ(dec("16UC1", 2, 2, 4, 64, ImageTarget::kGrey).error, ImageDecodeError::kWrongType);
  EXPECT_EQ(dec("32FC1", 2, 2, 8, 64, ImageTarget::kColour).error, ImageDecodeError::kWrongType);
  EXPECT_EQ(dec("bgr8", 2, 2, 6, 64, ImageTarget::kDepth).error, ImageDecodeError::kWrongType);
  EXPECT_EQ(dec("mono8", 2, 2, 2, 64, ImageTarget::kDepth).error, ImageDecodeError::kWrongType);
}

TEST(DecodeImage, ErrorKindsAreDistinctDiagnosticsKeys) {
  EXPECT_STREQ(DecodeErrorKind(ImageDecodeError::kNone), "");
  EXPECT_STREQ(DecodeErrorKind(ImageDecodeError::kUnknownEncoding), "unknown_encoding");
  EXPECT_STREQ(DecodeErrorKind(ImageDecodeError::kWrongType), "wrong_image_type");
  EXPECT_STREQ(DecodeErrorKind(ImageDecodeError::kBadSize), "bad_image_size");
  EXPECT_STREQ(DecodeErrorKind(ImageDecodeError::kCorrupt), "corrupt_image");
}

// Random headers over a random buffer: decoding must never crash, and succeed exactly when the
// header is consistent with the buffer (checked against the sensor_msgs/Image layout rules).
TEST(DecodeImage, RandomHeadersNeverCrashAndFailExactlyWhenInconsistent) {
  std::mt19937 rng(123);
  const char* encodings[] = {"mono8", "bgr8", "rgba8", "16UC1", "32FC1", "mono16", "bayer_rggb8"};
  const int bytes[] = {1, 3, 4, 2, 4, 2, 1};
  std::vector<std::uint8_t> buf(4096);
  for (auto& b : buf) b = static_cast<std::uint8_t>(rng());
  int successes = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int e = static_cast<int>(rng() % 7);
    const auto w = static_cast<std::uint32_t>(rng() % 40);
    const auto h = static_cast<std::uint32_t>(rng() % 40);
    const auto step = static_cast<std::uint32_t>(rng() % 200);
    const std::size_t size = rng() % buf.size();
    const bool big = rng() % 2 == 0;
    const auto target = static_cast<ImageTarget>(rng() % 3);
    const auto r = DecodeImage(encodings[e], w, h, step, big, buf.data(), size, target);
    const bool depth_enc = e == 3 || e == 4;
    const bool type_ok =
        e != 6 && (target == ImageTarget::kDepth ? (depth_enc || e == 5) : !depth_enc);
    const bool size_ok = w > 0 && h > 0 && step >= w * static_cast<std::uint32_t>(bytes[e]) &&
                         static_cast<std::size_t>(step) * h <= size;
    EXPECT_EQ(r.ok(), type_ok && size_ok) << encodings[e] << " " << w << "x" << h << " step "
                                          << step << " size " << size << ": " << r.message;
    if (r.ok()) {
      ++successes;
      EXPECT_EQ(r.image.cols, static_cast<int>(w));
      EXPECT_EQ(r.image.rows, static_cast<int>(h));
      EXPECT_TRUE(r.image.isContinuous() || r.image.rows == 1);
    } else {
      EXPECT_FALSE(r.message.empty());
    }
  }
  EXPECT_GT(successes, 50);  // the property was exercised on both sides
}

std::vector<std::uint8_t> Encode(const std::string& ext, const cv::Mat& m) {
  std::vector<std::uint8_t> out;
  EXPECT_TRUE(cv::imencode(ext, m, out));
  return out;
}

TEST(DecodeCompressedImage, PngRoundTripsExactly) {
  const cv::Mat grey = RandomImage(12, 10, CV_8UC1, 7);
  const cv::Mat bgr = RandomImage(12, 10, CV_8UC3, 8);
  const auto g = Encode(".png", grey);
  const auto c = Encode(".png", bgr);
  for (const char* fmt : {"png", "mono8; png compressed "}) {
    const auto r = DecodeCompressedImage(fmt, g.data(), g.size(), ImageTarget::kGrey);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_TRUE(Equal(r.image, grey));
  }
  const auto colour =
      DecodeCompressedImage("bgr8; png compressed bgr8", c.data(), c.size(), ImageTarget::kColour);
  ASSERT_TRUE(colour.ok()) << colour.message;
  EXPECT_TRUE(Equal(colour.image, bgr));
  const auto grey_of_colour = DecodeCompressedImage("png", c.data(), c.size(), ImageTarget::kGrey);
  ASSERT_TRUE(grey_of_colour.ok());
  EXPECT_EQ(grey_of_colour.image.type(), CV_8UC1);
  EXPECT_EQ(grey_of_colour.image.size(), bgr.size());
}

TEST(DecodeCompressedImage, JpegDecodesCloseToTheOriginal) {
  cv::Mat smooth(32, 48, CV_8UC1);
  for (int y = 0; y < smooth.rows; ++y) {
    for (int x = 0; x < smooth.cols; ++x)
      smooth.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(4 * x + y);
  }
  const auto j = Encode(".jpg", smooth);
  const auto r = DecodeCompressedImage("jpeg", j.data(), j.size(), ImageTarget::kGrey);
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_EQ(r.image.size(), smooth.size());
  cv::Mat diff;
  cv::absdiff(r.image, smooth, diff);
  EXPECT_LT(cv::mean(diff)[0], 3.0);
}

TEST(DecodeCompressedImage, DepthPngAndCompressedDepth) {
  const cv::Mat depth = RandomImage(8, 6, CV_16UC1, 9);
  const auto png = Encode(".png", depth);
  const auto plain = DecodeCompressedImage("png", png.data(), png.size(), ImageTarget::kDepth);
  ASSERT_TRUE(plain.ok()) << plain.message;
  EXPECT_TRUE(Equal(plain.image, depth));

  // compressed_depth_image_transport: 12-byte config header, then the 16-bit PNG.
  std::vector<std::uint8_t> cd(12, 0);
  cd.insert(cd.end(), png.begin(), png.end());
  const auto r = DecodeCompressedImage("16UC1; compressedDepth png", cd.data(), cd.size(),
                                       ImageTarget::kDepth);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_TRUE(Equal(r.image, depth));
  // Without skipping the header the PNG signature is not found: proves the header is skipped.
  EXPECT_FALSE(DecodeCompressedImage("png", cd.data(), cd.size(), ImageTarget::kDepth).ok());

  EXPECT_EQ(
      DecodeCompressedImage("32FC1; compressedDepth", cd.data(), cd.size(), ImageTarget::kDepth)
          .error,
      ImageDecodeError::kUnknownEncoding);
  EXPECT_EQ(
      DecodeCompressedImage("16UC1; compressedDepth", cd.data(), cd.size(), ImageTarget::kGrey)
          .error,
      ImageDecodeError::kWrongType);
  const auto grey8 = Encode(".png", RandomImage(4, 4, CV_8UC1, 10));
  EXPECT_EQ(DecodeCompressedImage("png", grey8.data(), grey8.size(), ImageTarget::kDepth).error,
            ImageDecodeError::kWrongType);
}

TEST(DecodeCompressedImage, CorruptDataIsReportedNotThrown) {
  const auto png = Encode(".png", RandomImage(16, 16, CV_8UC1, 11));
  std::mt19937 rng(5);
  std::vector<std::uint8_t> garbage(300);
  for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
  EXPECT_EQ(DecodeCompressedImage("png", garbage.data(), garbage.size(), ImageTarget::kGrey).error,
            ImageDecodeError::kCorrupt);
  EXPECT_EQ(DecodeCompressedImage("png", png.data(), 40, ImageTarget::kGrey).error,
            ImageDecodeError::kCorrupt);
  EXPECT_EQ(DecodeCompressedImage("png", png.data(), 0, ImageTarget::kGrey).error,
            ImageDecodeError::kCorrupt);
  EXPECT_EQ(DecodeCompressedImage("png", nullptr, 10, ImageTarget::kGrey).error,
            ImageDecodeError::kCorrupt);
  // fuzz_image_decode found it: DICOM's magic ("DICM" after a 128-byte preamble) sent
  // cv::imdecode to GDCM, which aborted on the malformed rest. Only PNG and JPEG are decoded.
  std::vector<std::uint8_t> dicom(128, 0xff);
  for (const char c : std::string("DICM\0M\0")) dicom.push_back(static_cast<std::uint8_t>(c));
  EXPECT_EQ(DecodeCompressedImage("png", dicom.data(), dicom.size(), ImageTarget::kGrey).error,
            ImageDecodeError::kCorrupt);
  std::vector<std::uint8_t> short_cd(12, 0);
  EXPECT_EQ(DecodeCompressedImage("16UC1; compressedDepth", short_cd.data(), short_cd.size(),
                                  ImageTarget::kDepth)
                .error,
            ImageDecodeError::kCorrupt);
}

}  // namespace
}  // namespace vinsm
