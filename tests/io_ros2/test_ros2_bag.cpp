// The ROS 2 reader against bags written by other tools (../shared/data/ros2bags, SOURCES.md):
// every folder's topics, types and counts as its expected.json, the values SOURCES.md gives, and
// the malformed messages reported, not decoded.

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <map>
#include <string>

#include "storage.h"
#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io_ros2/cdr.h"
#include "vinsm/io_ros2/ros2_bag.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

#define VINSM_REQUIRE_ROS2BAGS(dir_var)                       \
  VINSM_REQUIRE_SHARED_DATA(shared_##dir_var);                \
  const std::string dir_var = shared_##dir_var + "/ros2bags"; \
  if (!fs::is_directory(dir_var)) GTEST_SKIP() << dir_var << " not found: skipped"

// A rig that reads only an IMU topic (and optionally one mono image topic of w x h).
RigConfig TopicRig(const std::string& imu_topic, const std::string& image_topic = "", int w = 0,
                   int h = 0) {
  RigConfig rig;
  rig.source = "test rig";
  rig.imu.topic = imu_topic;
  if (!image_topic.empty()) {
    ModuleCalib m;
    m.id = "cam";
    m.image_topic = image_topic;
    m.cam0.width = w;
    m.cam0.height = h;
    rig.modules.push_back(m);
  }
  return rig;
}

bool Contains(const std::vector<std::string>& messages, const std::string& a,
              const std::string& b) {
  for (const auto& m : messages) {
    if (m.find(a) != std::string::npos && m.find(b) != std::string::npos) return true;
  }
  return false;
}

TEST(Ros2Bag, EveryFolderListsTheTopicsTypesAndCountsOfExpectedJson) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  const YAML::Node expected = YAML::LoadFile(dir + "/expected.json");  // JSON is YAML
  ASSERT_GE(expected.size(), 17u);
  for (const auto& folder : expected) {
    const std::string name = folder.first.as<std::string>();
    SCOPED_TRACE(name);
    EXPECT_TRUE(IsRos2Bag(dir + "/" + name));
    const BagInfo info = ReadRos2BagInfo(dir + "/" + name);
    EXPECT_EQ(info.storage, name.find("mcap") != std::string::npos ? "mcap" : "sqlite3");
    std::vector<std::string> files;
    for (const auto& f : folder.second["files"]) files.push_back(f.as<std::string>());
    EXPECT_EQ(info.files, files);
    std::map<std::string, std::pair<std::string, std::uint64_t>> want;
    std::uint64_t total = 0;
    for (const auto& t : folder.second["topics"]) {
      const auto n = t.second["count"].as<std::uint64_t>();
      want[t.first.as<std::string>()] = {t.second["type"].as<std::string>(), n};
      total += n;
    }
    std::map<std::string, std::pair<std::string, std::uint64_t>> got;
    for (const auto& t : info.topics) got[t.name] = {t.type, t.count};
    EXPECT_EQ(got, want);
    EXPECT_EQ(info.messages, total);
    if (total == 0) {
      EXPECT_EQ(info.start_ns, 0);
    } else {
      EXPECT_LE(info.start_ns, info.end_ns);
      EXPECT_GT(info.end_ns, 0);
    }
    if (const YAML::Node chunks = folder.second["chunks"]) {
      // expected.json writes e.g. "{'zstd': 1}" per file.
      const std::string c = chunks[0].as<std::string>();
      EXPECT_EQ(info.compression, c.find("zstd") != std::string::npos ? "zstd" : "none");
    }
  }
}

TEST(Ros2Bag, PerMessageZstdIsReportedAndDecompressed) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  const std::string path = dir + "/rosbag2_hist_message_compression_zstd_nometa";
  EXPECT_EQ(ReadRos2BagInfo(path).compression, "zstd (message)");
  ros2_detail::Bag bag(path, Ros2ReaderOptions{});
  std::size_t n = 0;
  const std::set<std::string> topics{"/topic"};
  bag.Scan(
      &topics,
      [&](const ros2_detail::MessageView& m) {
        ASSERT_GE(m.size, 4u);
        EXPECT_EQ(m.data[0], 0);  // CDR encapsulation after decompression
        EXPECT_EQ(m.data[1], 1);
        ++n;
      },
      nullptr);
  EXPECT_EQ(n, 369u);
}

TEST(Ros2Bag, RosbagsImuDecodesToTheValuesOfSourcesMd) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  for (const char* folder : {"rosbags_rs_94types_sqlite3", "rosbags_rs_94types_mcap"}) {
    SCOPED_TRACE(folder);
    const std::string path = dir + "/" + folder;
    // Raw message: every field.
    ros2_detail::Bag bag(path, Ros2ReaderOptions{});
    const std::set<std::string> topics{"/test/sensor_msgs/imu"};
    int n = 0;
    bag.Scan(
        &topics,
        [&](const ros2_detail::MessageView& m) {
          const cdr::ImuMsg imu = cdr::DecodeImu(m.data, m.size);
          EXPECT_EQ(imu.header.frame_id, "test_frame");
          EXPECT_EQ(imu.orientation.coeffs(), Eigen::Vector4d(0, 0, 0, 1));  // x y z w
          EXPECT_EQ(imu.angular_velocity, Eigen::Vector3d(0.01, 0.02, 0.03));
          EXPECT_EQ(imu.linear_acceleration, Eigen::Vector3d(0.1, 0.2, 9.8));
          ++n;
        },
        nullptr);
    EXPECT_EQ(n, 2);
    // Through the measurement stream.
    const auto source = OpenRos2Dataset(path, TopicRig("/test/sensor_msgs/imu"));
    int imu = 0;
    while (const auto m = source->Next()) {
      ASSERT_TRUE(std::holds_alternative<ImuSample>(*m));
      const auto& s = std::get<ImuSample>(*m);
      EXPECT_EQ(s.gyro, Eigen::Vector3d(0.01, 0.02, 0.03));
      EXPECT_EQ(s.accel, Eigen::Vector3d(0.1, 0.2, 9.8));
      ++imu;
    }
    // Two messages; rosbags writes equal stamps for both, the second is a duplicate.
    EXPECT_EQ(imu + static_cast<int>(source->diagnostics().Count("duplicate_stamp")), 2);
  }
}

TEST(Ros2Bag, RosbagsCompressedImageAndMalformedImage) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  for (const char* folder : {"rosbags_rs_94types_sqlite3", "rosbags_rs_94types_mcap"}) {
    SCOPED_TRACE(folder);
    const std::string path = dir + "/" + folder;
    ros2_detail::Bag bag(path, Ros2ReaderOptions{});
    const std::set<std::string> topics{"/test/sensor_msgs/compressed_image",
                                       "/test/sensor_msgs/image"};
    int compressed = 0;
    int image = 0;
    bag.Scan(
        &topics,
        [&](const ros2_detail::MessageView& m) {
          if (*m.topic == "/test/sensor_msgs/compressed_image") {
            const auto c = cdr::DecodeCompressedImage(m.data, m.size);
            EXPECT_EQ(c.format, "jpeg");
            ASSERT_EQ(c.size, 10u);
            EXPECT_EQ(c.data[0], 0xff);
            EXPECT_EQ(c.data[1], 0xd8);
            EXPECT_EQ(c.data[2], 0xff);
            EXPECT_EQ(c.data[3], 0xe0);
            ++compressed;
          } else {
            const auto im = cdr::DecodeImage(m.data, m.size);
            EXPECT_EQ(im.width, 640u);
            EXPECT_EQ(im.height, 480u);
            EXPECT_EQ(im.encoding, "rgb8");
            EXPECT_EQ(im.step, 1920u);
            EXPECT_EQ(im.size, 30u);  // claims 1920 x 480 bytes
            ++image;
          }
        },
        nullptr);
    EXPECT_EQ(compressed, 2);
    EXPECT_EQ(image, 2);
    // The malformed image is a counted warning naming topic and index, not a frame.
    const auto source = OpenRos2Dataset(
        path, TopicRig("/test/sensor_msgs/imu", "/test/sensor_msgs/image", 640, 480));
    int frames = 0;
    while (const auto m = source->Next()) frames += std::holds_alternative<CameraFrame>(*m);
    EXPECT_EQ(frames, 0);
    const Diagnostics& d = source->diagnostics();
    EXPECT_GE(d.Count("bad_image_size"), 1u);
    EXPECT_TRUE(Contains(d.Messages(), "/test/sensor_msgs/image", "message #0"));
  }
}

TEST(Ros2Bag, ImageWithOutOfRangeNanosecIsReportedOthersDecoded) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  const std::string path = dir + "/ros2bag_tools_images_sqlite3";
  const auto source = OpenRos2Dataset(path, TopicRig("/imu_absent", "/image", 2, 2));
  int frames = 0;
  while (const auto m = source->Next()) {
    ASSERT_TRUE(std::holds_alternative<CameraFrame>(*m));
    const auto& f = std::get<CameraFrame>(*m);
    EXPECT_EQ(f.image.cols, 2);
    EXPECT_EQ(f.image.rows, 2);
    ++frames;
  }
  // Stamps are (0 s, 0 ns), (0 s, 1e9 ns), (0 s, 2e9 ns): the first is zero (the receive time,
  // also 0, is used), the other two are out of range.
  const Diagnostics& d = source->diagnostics();
  EXPECT_EQ(d.Count("bad_stamp"), 2u);
  EXPECT_TRUE(Contains(d.Messages(), "topic /image message #1", "nanosec 1000000000"));
  EXPECT_TRUE(Contains(d.Messages(), "topic /image message #2", "nanosec 2000000000"));
  EXPECT_EQ(d.Count("zero_stamp"), 1u);
  EXPECT_EQ(d.Count("missing_topic"), 1u);  // /imu_absent
  EXPECT_EQ(frames, 1);
}

TEST(Ros2Bag, NonCdrSerializationIsRefused) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  for (const char* folder : {"rosbag2_wrong_rmw_sqlite3", "rosbag2_wrong_rmw_mcap"}) {
    SCOPED_TRACE(folder);
    const std::string path = dir + "/" + folder;
    try {
      OpenRos2Dataset(path, TopicRig("/test_topic"));
      FAIL() << "expected vinsm::Error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("'wrong_format'"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("/test_topic"), std::string::npos) << e.what();
    }
    EXPECT_THROW(ReadRos2Poses(path, "/array_topic"), Error);
  }
}

TEST(Ros2Bag, WrongTypeAbsentTopicsAndBadPathsAreClearErrors) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  const std::string seek = dir + "/rosbag2_seek_mcap";
  try {
    OpenRos2Dataset(seek, TopicRig("topic1"));
    FAIL() << "expected vinsm::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("test_msgs/BasicTypes"), std::string::npos) << e.what();
  }
  try {
    OpenRos2Dataset(seek, TopicRig("/imu0"));
    FAIL() << "expected vinsm::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("none of the rig's topics"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("topic1 (test_msgs/BasicTypes)"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReadRos2Poses(seek, "/nope"), Error);
  EXPECT_THROW(ReadRos2BagInfo(dir + "/no_such_bag"), Error);
  EXPECT_THROW(ReadRos2BagInfo(dir + "/SOURCES.md"), Error);
  EXPECT_FALSE(IsRos2Bag(dir + "/SOURCES.md"));
}

TEST(Ros2Bag, SplitBagReadsAllFilesInOrder) {
  VINSM_REQUIRE_ROS2BAGS(dir);
  ros2_detail::Bag bag(dir + "/rosbag2_wbag_split_sqlite3", Ros2ReaderOptions{});
  std::vector<std::uint32_t> seen(bag.files().size(), 0);
  std::size_t n = 0;
  bag.Scan(
      nullptr,
      [&](const ros2_detail::MessageView& m) {
        ++seen[m.ref.file];
        ++n;
        std::vector<std::uint8_t> again;
        if (n % 1000 == 0) {  // random access gives the same bytes
          bag.Read(m.ref, &again);
          EXPECT_EQ(again, std::vector<std::uint8_t>(m.data, m.data + m.size));
        }
      },
      nullptr);
  EXPECT_EQ(n, 6074u);
  for (const auto s : seen) EXPECT_GT(s, 0u);
}

}  // namespace
}  // namespace vinsm
