// Ros2BagWriter -> reader round trips over every MCAP layout (chunked or not, none / zstd / lz4,
// with or without summary) and SQLite3, and damaged files read with warnings, never a crash.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "test_data.h"
#include "vinsm/core/error.h"
#include "vinsm/io_ros2/ros2_bag.h"
#include "vinsm/io_ros2/ros2_writer.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

constexpr int kImu = 50;
constexpr int kFrames = 10;
constexpr std::int64_t kT0 = 1403715273000000000;

RigConfig StereoRig() {
  RigConfig rig;
  rig.imu.topic = "/imu0";
  ModuleCalib m;
  m.id = "front";
  m.type = ModuleType::kStereo;
  m.image_topic = "/cam0/image_raw";
  m.image_topic_right = "/cam1/image_raw";
  m.cam0.width = 16;
  m.cam0.height = 8;
  m.cam1 = m.cam0;
  rig.modules.push_back(m);
  return rig;
}

ImuSample Imu(int i) {
  ImuSample s;
  s.t_ns = kT0 + i * 5000000;
  s.gyro = Eigen::Vector3d(0.01 * i, -0.02, 0.3 + 1e-9 * i);
  s.accel = Eigen::Vector3d(0.1, 9.81, -0.5 * i);
  return s;
}

cv::Mat Image(int i, int seed) {
  cv::Mat m(8, 16, CV_8UC1);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(i * 7 + r * 16 + c + seed);
  return m;
}

// Writes kImu IMU samples, kFrames stereo pairs (right ones received 3 ms late, so bag order
// differs from stamp order) and kFrames ground-truth poses.
void WriteBag(const std::string& path, const Ros2WriterOptions& options) {
  Ros2BagWriter w(path, options);
  w.SetMetadata({{"rig.yaml", "imu:\n  topic: /imu0\n"}, {"estimator.yaml", "x: 1\n"}});
  for (int i = 0; i < kImu; ++i) {
    w.WriteImu("/imu0", Imu(i), "imu");
    if (i % 5 == 0) {
      const int f = i / 5;
      const std::int64_t t = Imu(i).t_ns;
      w.WriteImage("/cam0/image_raw", t, Image(f, 0), "cam0");
      w.WriteImage("/cam1/image_raw", t, Image(f, 1), "cam1", t + 3000000);
      w.WriteOdometry("/gt", t, Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(f, 0, 1)),
                      Eigen::Vector3d(1, 0, 0), "world", "body");
    }
  }
  w.Close();
}

void CheckBag(const std::string& path) {
  const auto source = OpenRos2Dataset(path, StereoRig());
  int imu = 0;
  int frames = 0;
  std::int64_t last = 0;
  while (const auto m = source->Next()) {
    EXPECT_GE(MeasurementTime(*m), last);
    last = MeasurementTime(*m);
    if (const auto* s = std::get_if<ImuSample>(&*m)) {
      const ImuSample want = Imu(imu++);
      EXPECT_EQ(s->t_ns, want.t_ns);
      EXPECT_EQ(s->gyro, want.gyro);
      EXPECT_EQ(s->accel, want.accel);
      continue;
    }
    const auto& f = std::get<CameraFrame>(*m);
    EXPECT_EQ(f.t_ns, Imu(frames * 5).t_ns);
    EXPECT_EQ(cv::norm(f.image, Image(frames, 0), cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(f.image_right, Image(frames, 1), cv::NORM_INF), 0.0);
    ++frames;
  }
  EXPECT_EQ(imu, kImu);
  EXPECT_EQ(frames, kFrames);
  EXPECT_EQ(source->diagnostics().Total(), 0u) << source->diagnostics().Messages().front();

  const BagInfo info = ReadRos2BagInfo(path);
  EXPECT_EQ(info.messages, static_cast<std::uint64_t>(kImu + 3 * kFrames));
  ASSERT_EQ(info.topics.size(), 4u);
  EXPECT_EQ(info.topics[0].name, "/cam0/image_raw");
  EXPECT_EQ(info.topics[0].type, "sensor_msgs/msg/Image");
  EXPECT_EQ(info.topics[0].count, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(info.topics[3].name, "/imu0");
  EXPECT_EQ(info.topics[3].count, static_cast<std::uint64_t>(kImu));
  EXPECT_EQ(info.start_ns, kT0);
  EXPECT_EQ(info.end_ns, Imu(kImu - 1).t_ns);

  Diagnostics diag;
  const Trajectory gt = ReadRos2Poses(path, "/gt", &diag);
  ASSERT_EQ(gt.size(), static_cast<std::size_t>(kFrames));
  EXPECT_EQ(gt[3].T_w_b.p, Eigen::Vector3d(3, 0, 1));
  EXPECT_EQ(diag.Total(), 0u);
  const auto meta = ReadRos2BagMetadata(path);
  EXPECT_EQ(meta.at("rig.yaml"), "imu:\n  topic: /imu0\n");
  EXPECT_EQ(meta.at("estimator.yaml"), "x: 1\n");
}

TEST(Ros2Writer, McapLayoutsRoundTrip) {
  const std::string dir = testing::MakeTempDir("ros2_mcap_layouts");
  for (const auto compression :
       {McapCompression::kNone, McapCompression::kZstd, McapCompression::kLz4}) {
    for (const bool chunked : {true, false}) {
      for (const bool summary : {true, false}) {
        Ros2WriterOptions o;
        o.compression = compression;
        o.chunked = chunked;
        o.summary = summary;
        o.chunk_bytes = 1500;  // several chunks, images split across them
        const std::string path = dir + "/b" + std::to_string(static_cast<int>(compression)) +
                                 std::to_string(chunked) + std::to_string(summary) + ".mcap";
        SCOPED_TRACE(path);
        WriteBag(path, o);
        CheckBag(path);
        const BagInfo info = ReadRos2BagInfo(path);
        const char* names[] = {"none", "zstd", "lz4"};
        EXPECT_EQ(info.compression, chunked ? names[static_cast<int>(compression)] : "none");
      }
    }
  }
}

TEST(Ros2Writer, Sqlite3FolderRoundTrip) {
  const std::string dir = testing::MakeTempDir("ros2_sqlite");
  Ros2WriterOptions o;
  o.storage = Ros2Storage::kSqlite3;
  WriteBag(dir + "/bag", o);
  EXPECT_TRUE(fs::exists(dir + "/bag/metadata.yaml"));
  EXPECT_TRUE(fs::exists(dir + "/bag/bag_0.db3"));
  EXPECT_TRUE(IsRos2Bag(dir + "/bag"));
  CheckBag(dir + "/bag");
  CheckBag(dir + "/bag/bag_0.db3");  // the bare file reads the same, without metadata
}

TEST(Ros2Writer, DamagedMcapIsReadWithWarnings) {
  const std::string dir = testing::MakeTempDir("ros2_damaged");
  Ros2WriterOptions o;
  o.chunk_bytes = 1500;
  const std::string path = dir + "/good.mcap";
  WriteBag(path, o);
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});

  // Cut in the middle: no summary, the last record truncated.
  const std::string cut = dir + "/cut.mcap";
  std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<long>(bytes.size() / 2));
  const BagInfo info = ReadRos2BagInfo(cut);
  EXPECT_GT(info.messages, 0u);
  EXPECT_LT(info.messages, static_cast<std::uint64_t>(kImu + 3 * kFrames));
  const auto source = OpenRos2Dataset(cut, StereoRig());
  int n = 0;
  while (source->Next()) ++n;
  EXPECT_GT(n, 0);
  EXPECT_GE(source->diagnostics().Count("damaged_file"), 1u);

  // Random byte flips (seeded): any outcome but a crash or an exception other than Error.
  std::mt19937 rng(21);
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<char> bad = bytes;
    for (int k = 0; k < 8; ++k) {
      bad[std::uniform_int_distribution<std::size_t>(8, bad.size() - 1)(rng)] =
          static_cast<char>(rng());
    }
    const std::string p = dir + "/flip.mcap";
    std::ofstream(p, std::ios::binary | std::ios::trunc)
        .write(bad.data(), static_cast<long>(bad.size()));
    try {
      ReadRos2BagInfo(p);
      const auto s = OpenRos2Dataset(p, StereoRig());
      while (s->Next()) {
      }
      ReadRos2Poses(p, "/gt");
    } catch (const Error&) {
    }
  }
}

TEST(Ros2Writer, StampsOutsideTimeRangeAreErrors) {
  const std::string dir = testing::MakeTempDir("ros2_range");
  Ros2BagWriter w(dir + "/r.mcap");
  ImuSample s;
  s.t_ns = -1;
  EXPECT_THROW(w.WriteImu("/imu0", s, "imu"), Error);
  s.t_ns = (std::int64_t{1} << 31) * 1000000000;
  EXPECT_THROW(w.WriteImu("/imu0", s, "imu"), Error);
}

}  // namespace
}  // namespace vinsm
