#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <std_msgs/String.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_data.h"
#include "test_errors.h"
#include "vinsm/core/error.h"
#include "vinsm/io_ros2/ros1_msg.h"
#include "vinsm/io_rosbag/rosbag_reader.h"
#include "vinsm/io_rosbag/rosbag_writer.h"

// A message that claims to be a sensor_msgs/Image but carries arbitrary bytes: how a corrupt or
// truncated record looks to a reader.
struct FakeImage {
  std::vector<std::uint8_t> bytes;
};

namespace ros {
namespace message_traits {
template <>
struct MD5Sum<FakeImage> {
  static const char* value() { return MD5Sum<sensor_msgs::Image>::value(); }
  static const char* value(const FakeImage&) { return value(); }
};
template <>
struct DataType<FakeImage> {
  static const char* value() { return DataType<sensor_msgs::Image>::value(); }
  static const char* value(const FakeImage&) { return value(); }
};
template <>
struct Definition<FakeImage> {
  static const char* value() { return Definition<sensor_msgs::Image>::value(); }
  static const char* value(const FakeImage&) { return value(); }
};
}  // namespace message_traits
namespace serialization {
template <>
struct Serializer<FakeImage> {
  template <typename Stream>
  static void write(Stream& stream, const FakeImage& m) {
    std::memcpy(stream.advance(static_cast<std::uint32_t>(m.bytes.size())), m.bytes.data(),
                m.bytes.size());
  }
  static std::uint32_t serializedLength(const FakeImage& m) {
    return static_cast<std::uint32_t>(m.bytes.size());
  }
};
}  // namespace serialization
}  // namespace ros

namespace vinsm {
namespace {

constexpr std::int64_t kT0 = 1'000'000'000'000;  // 1000 s
constexpr std::int64_t kMs = 1'000'000;

cv::Mat RandomImage(int rows, int cols, int type, std::uint64_t seed) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  return m;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  return cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

cv::Mat Grey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

std::int64_t TimeOf(const Measurement& m) {
  if (const auto* imu = std::get_if<ImuSample>(&m)) return imu->t_ns;
  return std::get<CameraFrame>(m).t_ns;
}

std::vector<Measurement> Drain(MeasurementSource& source) {
  std::vector<Measurement> out;
  while (auto m = source.Next()) out.push_back(std::move(*m));
  return out;
}

ModuleCalib Module(const std::string& id, ModuleType type, int w, int h) {
  ModuleCalib m;
  m.id = id;
  m.type = type;
  m.cam0.width = w;
  m.cam0.height = h;
  if (type == ModuleType::kStereo) m.cam1 = m.cam0;
  return m;
}

// Stereo + RGB-D + compressed mono + IMU, the rig of the round-trip test.
RigConfig MixedRig() {
  RigConfig rig;
  rig.source = "mixed-rig.yaml";
  rig.imu.topic = "/imu0";
  ModuleCalib front = Module("front", ModuleType::kStereo, 40, 30);
  front.image_topic = "/front/left/image_raw";
  front.image_topic_right = "/front/right/image_raw";
  ModuleCalib rgbd = Module("rgbd", ModuleType::kRgbd, 32, 24);
  rgbd.image_topic = "/rgbd/color/image_raw";
  rgbd.depth_topic = "/rgbd/depth/image_raw";
  ModuleCalib down = Module("down", ModuleType::kMono, 20, 16);
  down.image_topic = "/down/image_raw/compressed";
  rig.modules = {front, rgbd, down};
  return rig;
}

// What was written, to compare the reader's output against.
struct Written {
  std::vector<ImuSample> imu;
  std::map<std::pair<int, std::int64_t>, CameraFrame> frames;  // images as written (BGR colour)
  std::map<std::string, std::size_t> counts;                   // messages per topic
};

// Writes the mixed rig's data with driver latencies that make the bag (receive-time) order differ
// from the header-stamp order, across topics and within the mono topic.
Written WriteMixedBag(const std::string& path, RosbagCompression compression) {
  const RigConfig rig = MixedRig();
  Written w;
  RosbagWriter writer(path, compression);
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    ImuSample s;
    s.t_ns = kT0 + k * 5 * kMs;
    s.gyro = Eigen::Vector3d(noise(rng), noise(rng), noise(rng)) * 0.1;
    s.accel = Eigen::Vector3d(noise(rng), noise(rng), 9.81 + noise(rng));
    writer.WriteImu(rig.imu.topic, s, "imu", s.t_ns + kMs);
    w.imu.push_back(s);
  }
  w.counts[rig.imu.topic] = 200;
  for (int k = 0; k < 20; ++k) {
    CameraFrame f;
    f.module = 0;
    f.t_ns = kT0 + k * 50 * kMs;  // coincides with IMU stamps: IMU must come first
    f.image = RandomImage(30, 40, CV_8UC1, 100 + k);
    f.image_right = RandomImage(30, 40, CV_8UC1, 200 + k);
    writer.WriteImage(rig.modules[0].image_topic, f.t_ns, f.image, "cam0", f.t_ns + 40 * kMs);
    writer.WriteImage(rig.modules[0].image_topic_right, f.t_ns, f.image_right, "cam1",
                      f.t_ns + 45 * kMs);
    w.frames[{0, f.t_ns}] = f;
  }
  w.counts[rig.modules[0].image_topic] = 20;
  w.counts[rig.modules[0].image_topic_right] = 20;
  for (int k = 0; k < 15; ++k) {
    CameraFrame f;
    f.module = 1;
    f.t_ns = kT0 + 2 * kMs + k * 66 * kMs;
    f.image = RandomImage(24, 32, CV_8UC3, 300 + k);
    f.depth = RandomImage(24, 32, CV_16UC1, 400 + k);
    writer.WriteImage(rig.modules[1].image_topic, f.t_ns, f.image, "rgb", f.t_ns + 30 * kMs);
    // Depth stamped 3 ms after colour, as drivers that stamp both streams separately do.
    writer.WriteImage(rig.modules[1].depth_topic, f.t_ns + 3 * kMs, f.depth, "depth",
                      f.t_ns + 33 * kMs);
    w.frames[{1, f.t_ns}] = f;
  }
  w.counts[rig.modules[1].image_topic] = 15;
  w.counts[rig.modules[1].depth_topic] = 15;
  for (int k = 0; k < 10; ++k) {
    CameraFrame f;
    f.module = 2;
    f.t_ns = kT0 + kMs + k * 100 * kMs;
    f.image = RandomImage(16, 20, CV_8UC1, 500 + k);
    // Alternating latency 150 ms / 10 ms: consecutive frames arrive swapped.
    const std::int64_t latency = (k % 2 == 0 ? 150 : 10) * kMs;
    writer.WriteCompressedImage(rig.modules[2].image_topic, f.t_ns, f.image, "png", "down",
                                f.t_ns + latency);
    w.frames[{2, f.t_ns}] = f;
  }
  w.counts[rig.modules[2].image_topic] = 10;
  writer.Close();
  return w;
}

// Header stamps in bag order, read with the ROS API directly.
std::vector<std::int64_t> BagOrderStamps(const std::string& path, const std::string& topic = "") {
  rosbag::Bag bag(path);
  rosbag::View view;
  if (topic.empty()) {
    view.addQuery(bag);
  } else {
    view.addQuery(bag, rosbag::TopicQuery(topic));
  }
  std::vector<std::int64_t> stamps;
  for (const rosbag::MessageInstance& m : view) {
    if (auto imu = m.instantiate<sensor_msgs::Imu>()) {
      stamps.push_back(static_cast<std::int64_t>(imu->header.stamp.toNSec()));
    } else if (auto im = m.instantiate<sensor_msgs::Image>()) {
      stamps.push_back(static_cast<std::int64_t>(im->header.stamp.toNSec()));
    } else if (auto c = m.instantiate<sensor_msgs::CompressedImage>()) {
      stamps.push_back(static_cast<std::int64_t>(c->header.stamp.toNSec()));
    }
  }
  return stamps;
}

void ExpectSameStream(const Written& w, const std::vector<Measurement>& got, bool colour) {
  // Expected order: by stamp, IMU first at equal stamps, then modules by index.
  std::vector<std::tuple<std::int64_t, int>> expected;
  for (const auto& s : w.imu) expected.emplace_back(s.t_ns, -1);
  for (const auto& [key, f] : w.frames) expected.emplace_back(key.second, key.first);
  std::sort(expected.begin(), expected.end());
  ASSERT_EQ(got.size(), expected.size());
  std::size_t imu_i = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const auto [t, module] = expected[i];
    ASSERT_EQ(TimeOf(got[i]), t) << "item " << i;
    if (module < 0) {
      const auto* s = std::get_if<ImuSample>(&got[i]);
      ASSERT_NE(s, nullptr) << "item " << i << " should be IMU";
      const ImuSample& ref = w.imu[imu_i++];
      EXPECT_EQ(s->gyro, ref.gyro);
      EXPECT_EQ(s->accel, ref.accel);
      continue;
    }
    const auto* f = std::get_if<CameraFrame>(&got[i]);
    ASSERT_NE(f, nullptr) << "item " << i << " should be a frame";
    ASSERT_EQ(f->module, module);
    const CameraFrame& ref = w.frames.at({module, t});
    cv::Mat want = ref.image;
    if (colour && want.channels() == 1) cv::cvtColor(want, want, cv::COLOR_GRAY2BGR);
    if (!colour && want.channels() == 3) want = Grey(want);
    EXPECT_TRUE(Equal(f->image, want)) << "module " << module << " t " << t;
    if (module == 0) {
      cv::Mat right = ref.image_right;
      if (colour) cv::cvtColor(right, right, cv::COLOR_GRAY2BGR);
      EXPECT_TRUE(Equal(f->image_right, right)) << "t " << t;
    } else {
      EXPECT_TRUE(f->image_right.empty());
    }
    if (module == 1) {
      EXPECT_TRUE(Equal(f->depth, ref.depth)) << "t " << t;
    } else {
      EXPECT_TRUE(f->depth.empty());
    }
  }
}

TEST(RosbagReader, MixedRigRoundTripsInStampOrder) {
  const std::string dir = testing::MakeTempDir("rosbag_roundtrip");
  const std::pair<RosbagCompression, const char*> cases[] = {{RosbagCompression::kNone, "none"},
                                                             {RosbagCompression::kLz4, "lz4"},
                                                             {RosbagCompression::kBz2, "bz2"}};
  for (const auto& [compression, name] : cases) {
    SCOPED_TRACE(name);
    const std::string path = dir + "/mixed_" + name + ".bag";
    const Written w = WriteMixedBag(path, compression);

    // The bag really is out of stamp order, across topics and within the mono topic.
    const auto all = BagOrderStamps(path);
    EXPECT_FALSE(std::is_sorted(all.begin(), all.end()));
    const auto mono = BagOrderStamps(path, "/down/image_raw/compressed");
    EXPECT_FALSE(std::is_sorted(mono.begin(), mono.end()));

    auto source = OpenRosbagDataset(path, MixedRig());
    EXPECT_EQ(source->SizeHint(), w.imu.size() + w.frames.size());
    const auto got = Drain(*source);
    ExpectSameStream(w, got, false);
    EXPECT_EQ(source->diagnostics().Total(), 0u);
    for (const auto& m : source->diagnostics().Messages()) ADD_FAILURE() << m;
  }
}

TEST(RosbagReader, ColourOptionDeliversBgr) {
  const std::string path = testing::MakeTempDir("rosbag_colour") + "/mixed.bag";
  const Written w = WriteMixedBag(path, RosbagCompression::kNone);
  RosbagReaderOptions options;
  options.colour = true;
  auto source = OpenRosbagDataset(path, MixedRig(), options);
  ExpectSameStream(w, Drain(*source), true);
}

TEST(RosbagTopics, ListsTopicsWithTypesAndCounts) {
  const std::string path = testing::MakeTempDir("rosbag_topics") + "/mixed.bag";
  const Written w = WriteMixedBag(path, RosbagCompression::kNone);
  const auto topics = ListRosbagTopics(path);
  ASSERT_EQ(topics.size(), w.counts.size());
  for (std::size_t i = 0; i < topics.size(); ++i) {
    if (i > 0) {
      EXPECT_LT(topics[i - 1].topic, topics[i].topic);
    }
    ASSERT_EQ(w.counts.count(topics[i].topic), 1u) << topics[i].topic;
    EXPECT_EQ(topics[i].messages, w.counts.at(topics[i].topic));
    const bool compressed = topics[i].topic == "/down/image_raw/compressed";
    const char* type = topics[i].topic == "/imu0" ? "sensor_msgs/Imu"
                       : compressed               ? "sensor_msgs/CompressedImage"
                                                  : "sensor_msgs/Image";
    EXPECT_EQ(topics[i].datatype, type);
  }
}

sensor_msgs::Image RawImage(std::int64_t t_ns, const std::string& encoding, std::uint32_t width,
                            std::uint32_t height, std::uint32_t step, std::size_t bytes) {
  sensor_msgs::Image m;
  m.header.stamp.fromNSec(static_cast<std::uint64_t>(t_ns));
  m.encoding = encoding;
  m.width = width;
  m.height = height;
  m.step = step;
  m.data.assign(bytes, 77);
  return m;
}

ros::Time At(std::int64_t t_ns) {
  ros::Time t;
  t.fromNSec(static_cast<std::uint64_t>(t_ns));
  return t;
}

std::size_t CountContaining(const Diagnostics& d, const std::string& a, const std::string& b) {
  std::size_t n = 0;
  for (const auto& m : d.Messages()) {
    if (m.find(a) != std::string::npos && m.find(b) != std::string::npos) ++n;
  }
  return n;
}

TEST(RosbagReader, BadMessagesAreSkippedWithCountedWarnings) {
  const std::string path = testing::MakeTempDir("rosbag_bad") + "/bad.bag";
  const std::string cam = "/cam/image_raw";
  const std::string zip = "/zip/image_raw/compressed";
  {
    rosbag::Bag bag(path, rosbag::bagmode::Write);
    // cam: messages #0..#8 in bag order (receive time = stamp unless said otherwise).
    bag.write(cam, At(kT0), RawImage(kT0, "mono8", 4, 3, 4, 12));                         // #0 ok
    bag.write(cam, At(kT0 + 10 * kMs), RawImage(kT0 + 10 * kMs, "yuv422", 4, 3, 8, 24));  // #1
    bag.write(cam, At(kT0 + 20 * kMs), RawImage(kT0 + 20 * kMs, "mono8", 4, 3, 4, 11));   // #2
    bag.write(cam, At(kT0 + 30 * kMs), RawImage(kT0 + 30 * kMs, "mono8", 5, 3, 5, 15));   // #3
    bag.write(cam, At(kT0 + 31 * kMs), RawImage(kT0, "mono8", 4, 3, 4, 12));              // #4 dup
    bag.write(cam, At(kT0 + 50 * kMs), RawImage(0, "mono8", 4, 3, 4, 12));                // #5 zero
    bag.write(cam, At(kT0 + 60 * kMs), RawImage(kT0 + 60 * kMs, "16UC1", 4, 3, 8, 24));   // #6
    FakeImage tiny;  // #7: too short for a header
    tiny.bytes.assign(6, 0);
    bag.write(cam, At(kT0 + 70 * kMs), tiny);
    FakeImage truncated;  // #8: a header, then a frame_id length far past the end
    truncated.bytes.assign(16, 0);
    const std::uint32_t sec = static_cast<std::uint32_t>((kT0 + 80 * kMs) / 1000000000);
    const std::uint32_t nsec = static_cast<std::uint32_t>((kT0 + 80 * kMs) % 1000000000);
    const std::uint32_t len = 100000;
    std::memcpy(truncated.bytes.data() + 4, &sec, 4);
    std::memcpy(truncated.bytes.data() + 8, &nsec, 4);
    std::memcpy(truncated.bytes.data() + 12, &len, 4);
    bag.write(cam, At(kT0 + 80 * kMs), truncated);

    sensor_msgs::CompressedImage good;
    good.header.stamp = At(kT0 + 5 * kMs);
    good.format = "png";
    cv::imencode(".png", RandomImage(3, 4, CV_8UC1, 1), good.data);
    bag.write(zip, good.header.stamp, good);  // zip #0 ok
    sensor_msgs::CompressedImage corrupt = good;
    corrupt.header.stamp = At(kT0 + 15 * kMs);
    corrupt.data.assign(good.data.begin(), good.data.begin() + 30);
    bag.write(zip, corrupt.header.stamp, corrupt);  // zip #1 truncated PNG

    for (int k = 0; k < 5; ++k) {
      sensor_msgs::Imu imu;
      imu.header.stamp = At(kT0 + k * 5 * kMs);
      imu.linear_acceleration.z = 9.81;
      if (k == 2) imu.angular_velocity.y = std::nan("");
      bag.write("/imu0", imu.header.stamp, imu);
    }
  }
  RigConfig rig;
  rig.imu.topic = "/imu0";
  rig.modules = {Module("cam", ModuleType::kMono, 4, 3), Module("zip", ModuleType::kMono, 4, 3)};
  rig.modules[0].image_topic = cam;
  rig.modules[1].image_topic = zip;
  auto source = OpenRosbagDataset(path, rig);
  const auto got = Drain(*source);

  std::vector<std::pair<std::int64_t, int>> seen;
  for (const auto& m : got) {
    const auto* f = std::get_if<CameraFrame>(&m);
    seen.emplace_back(TimeOf(m), f ? f->module : -1);
  }
  const std::vector<std::pair<std::int64_t, int>> expected = {{kT0, -1},
                                                              {kT0, 0},
                                                              {kT0 + 5 * kMs, -1},
                                                              {kT0 + 5 * kMs, 1},
                                                              {kT0 + 15 * kMs, -1},
                                                              {kT0 + 20 * kMs, -1},
                                                              {kT0 + 50 * kMs, 0}};
  EXPECT_EQ(seen, expected);

  const Diagnostics& d = source->diagnostics();
  EXPECT_EQ(d.Count("unknown_encoding"), 1u);
  EXPECT_EQ(d.Count("bad_image_size"), 1u);
  EXPECT_EQ(d.Count("wrong_image_size"), 1u);
  EXPECT_EQ(d.Count("duplicate_stamp"), 1u);
  EXPECT_EQ(d.Count("zero_stamp"), 1u);
  EXPECT_EQ(d.Count("wrong_image_type"), 1u);
  EXPECT_EQ(d.Count("bad_message"), 2u);
  EXPECT_EQ(d.Count("corrupt_image"), 1u);
  EXPECT_EQ(d.Count("non_finite"), 1u);
  EXPECT_EQ(d.Total(), 10u);
  // Each warning names the bag, the topic and the message index.
  EXPECT_EQ(CountContaining(d, cam + " message #1 ", "yuv422"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #2 ", "11 bytes"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #3 ", "wrong_image_size"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #4 ", "duplicate_stamp"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #5", "zero_stamp"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #6 ", "wrong_image_type"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #7", "bad_message"), 1u);
  EXPECT_EQ(CountContaining(d, cam + " message #8 ", "bad_message"), 1u);
  EXPECT_EQ(CountContaining(d, zip + " message #1 ", "corrupt_image"), 1u);
  EXPECT_EQ(CountContaining(d, "/imu0 message #2 ", "non_finite"), 1u);
  EXPECT_EQ(CountContaining(d, path, ""), d.Total());
}

TEST(RosbagReader, StereoAndDepthPartnersArePairedOneToOne) {
  const std::string path = testing::MakeTempDir("rosbag_pairing") + "/pairs.bag";
  const auto img = [](std::uint64_t seed) { return RandomImage(2, 3, CV_8UC1, seed); };
  const auto dep = [](std::uint64_t seed) { return RandomImage(2, 3, CV_16UC1, seed); };
  {
    RosbagWriter w(path);
    w.WriteImage("/l", kT0, img(1), "l");
    w.WriteImage("/r", kT0 + kMs / 2, img(2), "r");  // 0.5 ms: a partner by default
    w.WriteImage("/l", kT0 + 100 * kMs, img(3), "l");
    w.WriteImage("/r", kT0 + 102 * kMs, img(4), "r");  // 2 ms: only with a wider tolerance
    w.WriteImage("/l", kT0 + 200 * kMs, img(5), "l");
    w.WriteImage("/r", kT0 + 200 * kMs, img(6), "r");
    w.WriteImage("/r", kT0 + 300 * kMs, img(7), "r");  // right without left
    // Two colour frames want the depth at +14 ms: the nearer (+15 ms) gets it.
    w.WriteImage("/c", kT0 + 10 * kMs, img(8), "c");
    w.WriteImage("/c", kT0 + 15 * kMs, img(9), "c");
    w.WriteImage("/d", kT0 + 14 * kMs, dep(10), "d");
    w.WriteImage("/c", kT0 + 110 * kMs, img(11), "c");
    w.WriteImage("/d", kT0 + 140 * kMs, dep(12), "d");  // 30 ms: beyond the 20 ms default
  }
  RigConfig rig;
  rig.imu.topic = "/imu_absent";
  rig.modules = {Module("st", ModuleType::kStereo, 3, 2), Module("rg", ModuleType::kRgbd, 3, 2)};
  rig.modules[0].image_topic = "/l";
  rig.modules[0].image_topic_right = "/r";
  rig.modules[1].image_topic = "/c";
  rig.modules[1].depth_topic = "/d";

  auto source = OpenRosbagDataset(path, rig);
  const auto got = Drain(*source);
  std::map<std::pair<int, std::int64_t>, CameraFrame> frames;
  for (const auto& m : got) {
    const auto& f = std::get<CameraFrame>(m);
    frames[{f.module, f.t_ns}] = f;
  }
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_TRUE(Equal(frames.at({0, kT0}).image_right, img(2)));
  EXPECT_TRUE(Equal(frames.at({0, kT0 + 200 * kMs}).image_right, img(6)));
  EXPECT_TRUE(Equal(frames.at({1, kT0 + 15 * kMs}).image, img(9)));
  EXPECT_TRUE(Equal(frames.at({1, kT0 + 15 * kMs}).depth, dep(10)));
  const Diagnostics& d = source->diagnostics();
  EXPECT_EQ(d.Count("unmatched_stereo"), 3u);  // left +100, right +102, right +300
  EXPECT_EQ(d.Count("unmatched_depth"), 3u);   // colour +10, colour +110, depth +140
  EXPECT_EQ(d.Count("missing_topic"), 1u);     // the IMU topic
  EXPECT_EQ(CountContaining(d, "/imu_absent", "missing_topic"), 1u);

  RosbagReaderOptions wide;
  wide.stereo_tolerance_s = 0.003;
  wide.depth_tolerance_s = 0.05;
  auto wider = OpenRosbagDataset(path, rig, wide);
  std::map<std::pair<int, std::int64_t>, CameraFrame> frames2;
  for (const auto& m : Drain(*wider)) {
    const auto& f = std::get<CameraFrame>(m);
    frames2[{f.module, f.t_ns}] = f;
  }
  ASSERT_EQ(frames2.size(), 5u);
  EXPECT_TRUE(Equal(frames2.at({0, kT0 + 100 * kMs}).image_right, img(4)));
  EXPECT_TRUE(Equal(frames2.at({1, kT0 + 110 * kMs}).depth, dep(12)));
  EXPECT_EQ(wider->diagnostics().Count("unmatched_stereo"), 1u);
  EXPECT_EQ(wider->diagnostics().Count("unmatched_depth"), 1u);  // colour +10 loses to +15
}

TEST(RosbagReader, AbsentRigTopicsAreWarnedAndTheRestStreams) {
  const std::string path = testing::MakeTempDir("rosbag_absent") + "/partial.bag";
  {
    RosbagWriter w(path);
    ImuSample s;
    s.t_ns = kT0;
    w.WriteImu("/imu0", s, "imu");
    w.WriteImage("/front/left/image_raw", kT0 + kMs, RandomImage(30, 40, CV_8UC1, 1), "l");
    w.WriteImage("/front/right/image_raw", kT0 + kMs, RandomImage(30, 40, CV_8UC1, 2), "r");
  }
  auto source = OpenRosbagDataset(path, MixedRig());
  const auto got = Drain(*source);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_TRUE(std::holds_alternative<ImuSample>(got[0]));
  EXPECT_EQ(std::get<CameraFrame>(got[1]).module, 0);
  const Diagnostics& d = source->diagnostics();
  EXPECT_EQ(d.Count("missing_topic"), 3u);
  EXPECT_EQ(d.Total(), 3u);
  EXPECT_EQ(CountContaining(d, "/rgbd/depth/image_raw", "modules[1].depth_topic"), 1u);
}

using testing::ErrorOf;

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(RosbagReader, OpenErrorsNameThePathAndTheProblem) {
  const std::string dir = testing::MakeTempDir("rosbag_errors");
  const RigConfig rig = MixedRig();

  const std::string missing = dir + "/missing.bag";
  const std::string e1 = ErrorOf([&] { OpenRosbagDataset(missing, rig); });
  EXPECT_TRUE(Has(e1, missing)) << e1;

  const std::string text = dir + "/text.bag";
  std::ofstream(text) << "this is not a bag\n";
  const std::string e2 = ErrorOf([&] { OpenRosbagDataset(text, rig); });
  EXPECT_TRUE(Has(e2, text) && Has(e2, "not a readable ROS 1 bag")) << e2;
  EXPECT_TRUE(Has(ErrorOf([&] { ListRosbagTopics(text); }), text));

  const std::string wrong = dir + "/wrong_type.bag";
  {
    RosbagWriter w(wrong);
    w.WriteImage("/imu0", kT0, RandomImage(2, 2, CV_8UC1, 1), "imu");
  }
  const std::string e3 = ErrorOf([&] { OpenRosbagDataset(wrong, rig); });
  EXPECT_TRUE(Has(e3, wrong) && Has(e3, "/imu0") && Has(e3, "sensor_msgs/Image") &&
              Has(e3, "expected sensor_msgs/Imu"))
      << e3;

  RigConfig no_topic = rig;
  no_topic.modules[2].image_topic.clear();
  const std::string e4 = ErrorOf([&] { OpenRosbagDataset(wrong, no_topic); });
  EXPECT_TRUE(Has(e4, "mixed-rig.yaml") && Has(e4, "modules[2].image_topic is empty")) << e4;

  RigConfig shared = rig;
  shared.modules[2].image_topic = shared.modules[0].image_topic;
  const std::string e5 = ErrorOf([&] { OpenRosbagDataset(wrong, shared); });
  EXPECT_TRUE(Has(e5, "modules[2].image_topic") && Has(e5, "modules[0].image_topic")) << e5;

  RosbagReaderOptions bad;
  bad.stereo_tolerance_s = -1.0;
  EXPECT_TRUE(Has(ErrorOf([&] { OpenRosbagDataset(wrong, rig, bad); }), "stereo_tolerance_s"));

  const std::string other = dir + "/other_topics.bag";
  {
    RosbagWriter w(other);
    w.WritePose("/pose", kT0, Pose3::Identity(), "world");
  }
  const std::string e6 = ErrorOf([&] { OpenRosbagDataset(other, rig); });
  EXPECT_TRUE(Has(e6, other) && Has(e6, "none of the rig's topics") && Has(e6, "/imu0") &&
              Has(e6, "/pose (geometry_msgs/PoseStamped, 1 messages)"))
      << e6;
}

std::string EvoBag() {
  const std::string dir = testing::SharedDataDir();
  if (dir.empty()) return "";
  const std::string path = dir + "/rosbag/evo_ROS_example.bag";
  return std::filesystem::exists(path) ? path : "";
}

TEST(RosbagRealData, EvoBagWithoutRigTopicsListsTheBagTopics) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string bag = EvoBag();
  if (bag.empty()) GTEST_SKIP() << "rosbag/evo_ROS_example.bag absent from " << data;
  const std::string e = ErrorOf([&] { OpenRosbagDataset(bag, MixedRig()); });
  EXPECT_TRUE(Has(e, bag) && Has(e, "/imu0") && Has(e, "/front/left/image_raw")) << e;
  for (const auto& t : ListRosbagTopics(bag)) {
    EXPECT_TRUE(Has(e, t.topic + " (geometry_msgs/PoseStamped, " + std::to_string(t.messages)))
        << e;
  }
}

TEST(RosbagRealData, EvoBagPosesMatchTheMessages) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string bag = EvoBag();
  if (bag.empty()) GTEST_SKIP() << "rosbag/evo_ROS_example.bag absent from " << data;
  const auto topics = ListRosbagTopics(bag);
  ASSERT_FALSE(topics.empty());
  for (const auto& topic : topics) {
    SCOPED_TRACE(topic.topic);
    Diagnostics diag;
    const Trajectory traj = ReadRosbagPoses(bag, topic.topic, &diag);
    ASSERT_GT(traj.size(), 0u);
    EXPECT_EQ(traj.size(), topic.messages);
    EXPECT_EQ(diag.Total(), 0u);
    for (std::size_t i = 1; i < traj.size(); ++i) ASSERT_GT(traj[i].t, traj[i - 1].t) << i;

    // Reference: the messages as the ROS API reads them (this bag is in stamp order).
    rosbag::Bag b(bag);
    std::size_t i = 0;
    for (const rosbag::MessageInstance& m : rosbag::View(b, rosbag::TopicQuery(topic.topic))) {
      const auto msg = m.instantiate<geometry_msgs::PoseStamped>();
      ASSERT_TRUE(msg);
      ASSERT_LT(i, traj.size());
      const StampedPose& p = traj[i++];
      EXPECT_DOUBLE_EQ(p.t, msg->header.stamp.sec + msg->header.stamp.nsec / 1e9);
      EXPECT_EQ(p.T_w_b.p,
                Eigen::Vector3d(msg->pose.position.x, msg->pose.position.y, msg->pose.position.z));
      const auto& q = msg->pose.orientation;
      const Eigen::Quaterniond expected = Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized();
      EXPECT_NEAR(p.T_w_b.q.angularDistance(expected), 0.0, 1e-9);
    }
    EXPECT_EQ(i, traj.size());
  }
}

TEST(RosbagPoses, AllSupportedTypesRoundTripSortedByStamp) {
  const std::string dir = testing::MakeTempDir("rosbag_poses");
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<std::pair<std::int64_t, Pose3>> poses;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    poses.emplace_back(kT0 + k * 100 * kMs + 123,
                       Pose3(q, Eigen::Vector3d(u(rng), u(rng), u(rng))));
  }
  const std::string path = dir + "/poses.bag";
  {
    RosbagWriter w(path);
    // Written in reverse stamp order: the reader must sort.
    for (auto it = poses.rbegin(); it != poses.rend(); ++it) {
      const std::int64_t receive = kT0 + 1000 * kMs + (it - poses.rbegin()) * kMs;
      w.WritePose("/pose", it->first, it->second, "world", receive);
      w.WriteOdometry("/odom", it->first, it->second, Eigen::Vector3d(1, 2, 3), "world", "body",
                      receive);
    }
  }
  {
    rosbag::Bag bag(path, rosbag::bagmode::Append);
    for (const auto& [t, T] : poses) {
      geometry_msgs::TransformStamped tf;
      tf.header.stamp = At(t);
      tf.transform.translation.x = T.p.x();
      tf.transform.translation.y = T.p.y();
      tf.transform.translation.z = T.p.z();
      tf.transform.rotation.w = T.q.w();
      tf.transform.rotation.x = T.q.x();
      tf.transform.rotation.y = T.q.y();
      tf.transform.rotation.z = T.q.z();
      bag.write("/tf_pose", At(t), tf);
      geometry_msgs::PoseWithCovarianceStamped cov;
      cov.header = tf.header;
      cov.pose.pose.position.x = T.p.x();
      cov.pose.pose.position.y = T.p.y();
      cov.pose.pose.position.z = T.p.z();
      cov.pose.pose.orientation = tf.transform.rotation;
      bag.write("/cov_pose", At(t), cov);
    }
    geometry_msgs::PoseStamped bad;  // zero quaternion and a repeated stamp
    bad.header.stamp = At(poses[0].first + 1);
    bag.write("/pose", At(kT0 + 5000 * kMs), bad);
    geometry_msgs::PoseStamped again;
    again.header.stamp = At(poses[1].first);
    again.pose.orientation.w = 1.0;
    bag.write("/pose", At(kT0 + 5001 * kMs), again);
  }
  for (const char* topic : {"/pose", "/odom", "/tf_pose", "/cov_pose"}) {
    SCOPED_TRACE(topic);
    Diagnostics diag;
    const Trajectory traj = ReadRosbagPoses(path, topic, &diag);
    ASSERT_EQ(traj.size(), poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) {
      const std::int64_t t = poses[i].first;
      EXPECT_DOUBLE_EQ(traj[i].t, static_cast<double>(t / 1000000000) +
                                      static_cast<double>(t % 1000000000) / 1e9);
      EXPECT_EQ(traj[i].T_w_b.p, poses[i].second.p);
      EXPECT_NEAR(traj[i].T_w_b.q.angularDistance(poses[i].second.q), 0.0, 1e-12);
    }
    const bool extra = std::string(topic) == "/pose";
    EXPECT_EQ(diag.Count("bad_quaternion"), extra ? 1u : 0u);
    EXPECT_EQ(diag.Count("duplicate_stamp"), extra ? 1u : 0u);
  }
  EXPECT_EQ(ReadRosbagPoses(path, "/pose", nullptr).size(), poses.size());

  const std::string e1 = ErrorOf([&] { ReadRosbagPoses(path, "/nope", nullptr); });
  EXPECT_TRUE(Has(e1, path) && Has(e1, "'/nope' is not in the bag") && Has(e1, "/odom")) << e1;
  const std::string img = dir + "/image.bag";
  {
    RosbagWriter w(img);
    w.WriteImage("/cam", kT0, RandomImage(2, 2, CV_8UC1, 1), "cam");
  }
  const std::string e2 = ErrorOf([&] { ReadRosbagPoses(img, "/cam", nullptr); });
  EXPECT_TRUE(Has(e2, img) && Has(e2, "sensor_msgs/Image")) << e2;
}

TEST(RosbagWriter, WritesHeadersEncodingsAndReceiveTimes) {
  const std::string path = testing::MakeTempDir("rosbag_writer") + "/w.bag";
  const cv::Mat mono = RandomImage(3, 5, CV_8UC1, 1);
  const cv::Mat bgr = RandomImage(3, 5, CV_8UC3, 2);
  const cv::Mat d16 = RandomImage(3, 5, CV_16UC1, 3);
  cv::Mat d32(3, 5, CV_32FC1, cv::Scalar(1.25f));
  const Pose3 T(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0, 0, 1))),
                Eigen::Vector3d(1, 2, 3));
  const Eigen::Vector3d v_w(0.5, -0.25, 2.0);
  ImuSample s;
  s.t_ns = kT0 + 4;
  s.gyro = Eigen::Vector3d(0.1, -0.2, 0.3);
  s.accel = Eigen::Vector3d(-1.0, 2.0, 9.5);
  {
    RosbagWriter w(path);
    w.WriteImage("/mono", kT0 + 1, mono, "cam_mono", kT0 + 100);
    w.WriteImage("/mono", kT0 + 2, mono, "cam_mono");
    w.WriteImage("/bgr", kT0 + 3, bgr(cv::Rect(1, 0, 3, 3)), "cam_bgr");  // non-continuous ROI
    w.WriteImage("/d16", kT0 + 3, d16, "depth");
    w.WriteImage("/d32", kT0 + 3, d32, "depth");
    w.WriteImu("/imu", s, "imu_link");
    w.WriteOdometry("/odom", kT0 + 5, T, v_w, "world", "body");
    w.WriteCompressedImage("/png", kT0 + 6, mono, "png", "cam_mono");
    w.Close();
    w.Close();  // idempotent
  }
  rosbag::Bag bag(path);
  std::map<std::string, int> seen;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    const std::string& topic = m.getTopic();
    const int n = seen[topic]++;
    if (auto im = m.instantiate<sensor_msgs::Image>()) {
      // The bag is ordered by receive time: the first /mono message (seq 0) was received later.
      const int seq = topic == "/mono" ? 1 - n : n;
      EXPECT_EQ(im->header.seq, static_cast<std::uint32_t>(seq)) << topic;
      EXPECT_EQ(im->is_bigendian, 0);
      EXPECT_EQ(im->step, im->width * (topic == "/bgr"    ? 3
                                       : topic == "/mono" ? 1
                                       : topic == "/d16"  ? 2
                                                          : 4));
      EXPECT_EQ(im->data.size(), static_cast<std::size_t>(im->step) * im->height);
      if (topic == "/mono") {
        EXPECT_EQ(im->encoding, "mono8");
        EXPECT_EQ(im->header.frame_id, "cam_mono");
        EXPECT_EQ(static_cast<std::int64_t>(im->header.stamp.toNSec()), kT0 + 1 + seq);
        EXPECT_EQ(static_cast<std::int64_t>(m.getTime().toNSec()), seq == 0 ? kT0 + 100 : kT0 + 2);
        EXPECT_EQ(std::memcmp(im->data.data(), mono.data, mono.total()), 0);
      } else if (topic == "/bgr") {
        EXPECT_EQ(im->encoding, "bgr8");
        EXPECT_EQ(im->width, 3u);
        const cv::Mat roi = bgr(cv::Rect(1, 0, 3, 3)).clone();
        EXPECT_EQ(std::memcmp(im->data.data(), roi.data, roi.total() * 3), 0);
      } else if (topic == "/d16") {
        EXPECT_EQ(im->encoding, "16UC1");
      } else {
        EXPECT_EQ(im->encoding, "32FC1");
      }
    } else if (auto imu = m.instantiate<sensor_msgs::Imu>()) {
      EXPECT_EQ(imu->header.frame_id, "imu_link");
      EXPECT_EQ(static_cast<std::int64_t>(imu->header.stamp.toNSec()), s.t_ns);
      EXPECT_EQ(imu->orientation_covariance[0], -1.0);
      EXPECT_EQ(imu->angular_velocity.y, s.gyro.y());
      EXPECT_EQ(imu->linear_acceleration.z, s.accel.z());
    } else if (auto odom = m.instantiate<nav_msgs::Odometry>()) {
      EXPECT_EQ(odom->header.frame_id, "world");
      EXPECT_EQ(odom->child_frame_id, "body");
      const Eigen::Vector3d v_b(odom->twist.twist.linear.x, odom->twist.twist.linear.y,
                                odom->twist.twist.linear.z);
      EXPECT_LT((T.R() * v_b - v_w).norm(), 1e-12);  // twist is in the child (body) frame
      EXPECT_EQ(odom->pose.pose.position.y, 2.0);
    } else if (auto c = m.instantiate<sensor_msgs::CompressedImage>()) {
      EXPECT_EQ(c->format, "png");
      const cv::Mat back = cv::imdecode(c->data, cv::IMREAD_UNCHANGED);
      EXPECT_TRUE(Equal(back, mono));
    } else {
      ADD_FAILURE() << "unexpected type " << m.getDataType();
    }
  }
  EXPECT_EQ(seen.size(), 7u);
  EXPECT_EQ(seen["/mono"], 2);
}

TEST(RosbagWriter, RejectsWhatItCannotWrite) {
  const std::string dir = testing::MakeTempDir("rosbag_writer_errors");
  const std::string path = dir + "/w.bag";
  RosbagWriter w(path);
  const cv::Mat two(2, 2, CV_8UC2, cv::Scalar(1, 2));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteImage("/a", kT0, two, "f"); }), "CV_8UC2"));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteImage("/a", kT0, cv::Mat(), "f"); }), "/a"));
  const cv::Mat mono(2, 2, CV_8UC1, cv::Scalar(9));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteImage("/a", -1, mono, "f"); }), "outside ROS time"));
  EXPECT_TRUE(Has(
      ErrorOf([&] { w.WriteImage("/a", std::int64_t{5'000'000'000} * 1'000'000'000, mono, "f"); }),
      "outside ROS time"));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteImage("/a", kT0, mono, "f", -5); }), "outside ROS time"));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteCompressedImage("/a", kT0, mono, "bmp", "f"); }), "bmp"));
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteCompressedImage("/a", kT0, two, "jpeg", "f"); }), "jpeg"));
  w.Close();
  EXPECT_TRUE(Has(ErrorOf([&] { w.WriteImage("/a", kT0, mono, "f"); }), "after Close"));
  const std::string bad_dir = dir + "/no/such/dir/x.bag";
  EXPECT_TRUE(Has(ErrorOf([&] { RosbagWriter x(bad_dir); }), bad_dir));
}

TEST(RosbagInfo, EvoBagInfoAgreesWithTheRosbagApi) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const std::string bag = EvoBag();
  if (bag.empty()) GTEST_SKIP() << "rosbag/evo_ROS_example.bag absent from " << data;
  const BagInfo info = ReadRosbagInfo(bag);
  EXPECT_EQ(info.storage, "ros1");
  EXPECT_EQ(info.files, std::vector<std::string>{"evo_ROS_example.bag"});
  EXPECT_EQ(info.compression, "none");
  rosbag::Bag b(bag);
  rosbag::View all(b);
  EXPECT_EQ(info.messages, all.size());
  EXPECT_EQ(info.start_ns, static_cast<std::int64_t>(all.getBeginTime().toNSec()));
  EXPECT_EQ(info.end_ns, static_cast<std::int64_t>(all.getEndTime().toNSec()));
  const auto topics = ListRosbagTopics(bag);
  ASSERT_EQ(info.topics.size(), topics.size());
  for (std::size_t i = 0; i < topics.size(); ++i) {
    EXPECT_EQ(info.topics[i].name, topics[i].topic);
    EXPECT_EQ(info.topics[i].type, topics[i].datatype);
    EXPECT_EQ(info.topics[i].count, topics[i].messages);
  }
}

// The bag carries its rig: entries written by SetMetadata come back, and the compression of the
// chunks is read from their record headers.
TEST(RosbagInfo, MetadataAndCompressionRoundTrip) {
  const std::string dir = testing::MakeTempDir("rosbag_metadata");
  const std::map<std::string, std::string> entries = {{"rig.yaml", "imu:\n  topic: /imu0\n"},
                                                      {"estimator.yaml", "sequential: true\n"}};
  for (const auto& [c, name] :
       std::vector<std::pair<RosbagCompression, std::string>>{{RosbagCompression::kNone, "none"},
                                                              {RosbagCompression::kLz4, "lz4"},
                                                              {RosbagCompression::kBz2, "bz2"}}) {
    SCOPED_TRACE(name);
    const std::string path = dir + "/" + name + ".bag";
    {
      RosbagWriter w(path, c);
      w.SetMetadata(entries);
      ImuSample s;
      s.t_ns = 5000000000;
      w.WriteImu("/imu0", s, "imu");
    }
    EXPECT_EQ(ReadRosbagMetadata(path), entries);
    const BagInfo info = ReadRosbagInfo(path);
    EXPECT_EQ(info.compression, name);
    EXPECT_EQ(info.messages, 3u);  // the IMU message and the two entries
    EXPECT_EQ(info.start_ns, 5000000000);
    EXPECT_EQ(info.end_ns, 5000000000);  // entries are stamped at the bag's start
  }
}

// The ROS-free reader checks connections against fixed type names and md5sums: they must be
// this ROS installation's.
template <class Msg>
void ExpectSameAsRos(const std::string& type) {
  SCOPED_TRACE(type);
  EXPECT_EQ(type, ros::message_traits::DataType<Msg>::value());
  EXPECT_STREQ(ros1::Md5Sum(type), ros::message_traits::MD5Sum<Msg>::value());
}

TEST(RosbagReader, Md5SumsOfTheRosFreeReaderAreRos1s) {
  ExpectSameAsRos<sensor_msgs::Imu>(ros1::kImuType);
  ExpectSameAsRos<sensor_msgs::Image>(ros1::kImageType);
  ExpectSameAsRos<sensor_msgs::CompressedImage>(ros1::kCompressedImageType);
  ExpectSameAsRos<std_msgs::String>(ros1::kStringType);
  const auto& poses = ros1::PoseTypes();
  ASSERT_EQ(poses.size(), 4u);
  ExpectSameAsRos<geometry_msgs::PoseStamped>(poses[0]);
  ExpectSameAsRos<geometry_msgs::PoseWithCovarianceStamped>(poses[1]);
  ExpectSameAsRos<geometry_msgs::TransformStamped>(poses[2]);
  ExpectSameAsRos<nav_msgs::Odometry>(poses[3]);
}

}  // namespace
}  // namespace vinsm
