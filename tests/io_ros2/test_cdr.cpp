// CDR decoding: round trips through the encoders, big-endian input, and every truncation of a
// message is an Error (never a read past the end; ASan checks this stage too).

#include <gtest/gtest.h>

#include <random>

#include "vinsm/core/error.h"
#include "vinsm/io_ros2/cdr.h"

namespace vinsm::cdr {
namespace {

Header MakeHeader() {
  Header h;
  h.stamp.sec = 1403715273;
  h.stamp.nanosec = 262142976;
  h.frame_id = "imu4";
  return h;
}

TEST(Cdr, ImuRoundTrip) {
  ImuMsg m;
  m.header = MakeHeader();
  m.orientation = Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5);
  m.angular_velocity = Eigen::Vector3d(0.1, -0.2, 0.3);
  m.linear_acceleration = Eigen::Vector3d(1.5, 2.5, -9.81);
  std::vector<std::uint8_t> bytes;
  EncodeImu(m, &bytes);
  // Encapsulation 4, stamp 8, frame_id 4 + 5, padding to a multiple of 8 after the
  // encapsulation (7), then 4 + 9 + 3 + 9 + 3 + 9 doubles.
  EXPECT_EQ(bytes.size(), 4u + 8u + 9u + 7u + 37u * 8u);
  const ImuMsg d = DecodeImu(bytes.data(), bytes.size());
  EXPECT_EQ(d.header.stamp.sec, m.header.stamp.sec);
  EXPECT_EQ(d.header.stamp.nanosec, m.header.stamp.nanosec);
  EXPECT_EQ(d.header.frame_id, "imu4");
  EXPECT_EQ(d.orientation.coeffs(), m.orientation.coeffs());
  EXPECT_EQ(d.angular_velocity, m.angular_velocity);
  EXPECT_EQ(d.linear_acceleration, m.linear_acceleration);
}

TEST(Cdr, ImageCompressedAndPoseRoundTrip) {
  const std::vector<std::uint8_t> pixels = {1, 2, 3, 4, 5, 6};
  ImageMsg im;
  im.header = MakeHeader();
  im.height = 2;
  im.width = 3;
  im.encoding = "mono8";
  im.step = 3;
  im.data = pixels.data();
  im.size = pixels.size();
  std::vector<std::uint8_t> bytes;
  EncodeImage(im, &bytes);
  const ImageMsg di = DecodeImage(bytes.data(), bytes.size());
  EXPECT_EQ(di.height, 2u);
  EXPECT_EQ(di.width, 3u);
  EXPECT_EQ(di.encoding, "mono8");
  EXPECT_FALSE(di.is_bigendian);
  EXPECT_EQ(di.step, 3u);
  EXPECT_EQ(std::vector<std::uint8_t>(di.data, di.data + di.size), pixels);

  CompressedImageMsg c;
  c.header = MakeHeader();
  c.format = "png";
  c.data = pixels.data();
  c.size = pixels.size();
  EncodeCompressedImage(c, &bytes);
  const CompressedImageMsg dc = DecodeCompressedImage(bytes.data(), bytes.size());
  EXPECT_EQ(dc.format, "png");
  EXPECT_EQ(std::vector<std::uint8_t>(dc.data, dc.data + dc.size), pixels);

  PoseMsg p;
  p.header = MakeHeader();
  p.position = Eigen::Vector3d(1, 2, 3);
  p.orientation = Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0);
  EncodePoseStamped(p, &bytes);
  PoseMsg dp = DecodePose("geometry_msgs/msg/PoseStamped", bytes.data(), bytes.size());
  EXPECT_EQ(dp.position, p.position);
  EXPECT_EQ(dp.orientation.coeffs(), p.orientation.coeffs());
  EncodeOdometry(p, "base_link", Eigen::Vector3d(0.5, 0, 0), &bytes);
  dp = DecodePose("nav_msgs/Odometry", bytes.data(), bytes.size());  // old spelling too
  EXPECT_EQ(dp.position, p.position);
  EXPECT_EQ(dp.orientation.coeffs(), p.orientation.coeffs());
  EXPECT_THROW(DecodePose("std_msgs/msg/String", bytes.data(), bytes.size()), Error);
}

// A big-endian PoseStamped built by hand: alignment counts from after the 4-byte header.
TEST(Cdr, BigEndianPoseStamped) {
  std::vector<std::uint8_t> b = {0, 0, 0, 0};
  const auto put32 = [&](std::uint32_t v) {
    for (int i = 3; i >= 0; --i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  };
  const auto putd = [&](double d) {
    while ((b.size() - 4) % 8 != 0) b.push_back(0xee);  // padding bytes are ignored
    std::uint64_t v;
    std::memcpy(&v, &d, 8);
    for (int i = 7; i >= 0; --i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  };
  put32(7);    // sec
  put32(500);  // nanosec
  put32(2);    // "w\0"
  b.push_back('w');
  b.push_back(0);
  for (double d : {1.0, -2.0, 3.5, 0.0, 0.0, 0.0, 1.0}) putd(d);
  const PoseMsg p = DecodePose("geometry_msgs/msg/PoseStamped", b.data(), b.size());
  EXPECT_EQ(p.header.stamp.sec, 7);
  EXPECT_EQ(p.header.stamp.nanosec, 500u);
  EXPECT_EQ(p.header.frame_id, "w");
  EXPECT_EQ(p.position, Eigen::Vector3d(1.0, -2.0, 3.5));
  EXPECT_EQ(p.orientation.w(), 1.0);
}

TEST(Cdr, EveryTruncationAndBadHeaderIsAnError) {
  ImuMsg m;
  m.header = MakeHeader();
  std::vector<std::uint8_t> bytes;
  EncodeImu(m, &bytes);
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    // A copy of exactly n bytes, so ASan catches any read past it.
    const std::vector<std::uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<long>(n));
    EXPECT_THROW(DecodeImu(cut.data(), cut.size()), Error) << n;
  }
  std::vector<std::uint8_t> xcdr2 = bytes;
  xcdr2[1] = 0x07;  // XCDR2 little endian (DHEADER'd types) is not plain CDR
  EXPECT_THROW(DecodeImu(xcdr2.data(), xcdr2.size()), Error);
  std::vector<std::uint8_t> huge_string = bytes;
  huge_string[12] = 0xff;  // frame_id length 0x...ff: past the end
  EXPECT_THROW(DecodeImu(huge_string.data(), huge_string.size()), Error);
}

TEST(Cdr, SameTypeAcceptsTheSpellingWithoutMsg) {
  EXPECT_TRUE(SameType("sensor_msgs/msg/Imu", "sensor_msgs/msg/Imu"));
  EXPECT_TRUE(SameType("sensor_msgs/Imu", "sensor_msgs/msg/Imu"));
  EXPECT_FALSE(SameType("sensor_msgs/msg/Image", "sensor_msgs/msg/Imu"));
  EXPECT_FALSE(SameType("sensor_msgs/Imu", "sensor_msgs/msg/Image"));
}

}  // namespace
}  // namespace vinsm::cdr
