// The ROS 1 bag reader (src/io_ros2/ros1_file.cpp, ros1_msg.cpp) without ROS: bags written here
// byte by byte (wiki.ros.org/Bags/Format/2.0), sound and damaged on purpose, and the seed bags of
// fuzz_rosbag (written by RosbagWriter, i.e. librosbag, uncompressed, lz4 and bz2).

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "test_data.h"
#include "test_errors.h"
#include "vinsm/core/error.h"
#include "vinsm/io_ros2/ros1_msg.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm {
namespace {

constexpr std::int64_t kT0 = 1000000000;  // 1 s
constexpr std::int64_t kMs = 1000000;

std::string U32(std::uint32_t v) {
  std::string s(4, '\0');
  std::memcpy(s.data(), &v, 4);
  return s;
}
std::string U64(std::uint64_t v) {
  std::string s(8, '\0');
  std::memcpy(s.data(), &v, 8);
  return s;
}
std::string F64(double v) {
  std::string s(8, '\0');
  std::memcpy(s.data(), &v, 8);
  return s;
}
std::string Str(const std::string& s) { return U32(static_cast<std::uint32_t>(s.size())) + s; }
std::string Time(std::int64_t t_ns) {
  return U32(static_cast<std::uint32_t>(t_ns / 1000000000)) +
         U32(static_cast<std::uint32_t>(t_ns % 1000000000));
}
std::string Op(char op) { return std::string(1, op); }

// A record header from name=value fields.
std::string Header(const std::vector<std::pair<std::string, std::string>>& fields) {
  std::string h;
  for (const auto& [k, v] : fields) h += Str(k + "=" + v);
  return h;
}
std::string Record(const std::string& header, const std::string& data) {
  return Str(header) + Str(data);
}

// ROS 1 serialized messages.
std::string RosHeader(std::int64_t t_ns) { return U32(7) + Time(t_ns) + Str("frame"); }
std::string ImuMsg(std::int64_t t_ns, double gz) {
  std::string m = RosHeader(t_ns);
  for (double v : {0.0, 0.0, 0.0, 1.0}) m += F64(v);
  for (int i = 0; i < 9; ++i) m += F64(0.0);
  for (double v : {0.1, 0.2, gz}) m += F64(v);
  for (int i = 0; i < 9; ++i) m += F64(0.0);
  for (double v : {0.0, 0.0, 9.81}) m += F64(v);
  for (int i = 0; i < 9; ++i) m += F64(0.0);
  return m;
}
std::string ImageMsg(std::int64_t t_ns, std::uint8_t value) {
  return RosHeader(t_ns) + U32(3) + U32(4) + Str("mono8") + std::string(1, '\0') + U32(4) +
         Str(std::string(12, static_cast<char>(value)));
}
std::string PoseMsg(std::int64_t t_ns, double x) {
  std::string m = RosHeader(t_ns);
  for (double v : {x, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0}) m += F64(v);
  return m;
}

struct Conn {
  std::uint32_t id;
  std::string topic;
  std::string type;
  std::string md5 = "";  // "" for the type's own
};
const std::vector<Conn> kConns = {{0, "/imu0", ros1::kImuType},
                                  {1, "/cam0", ros1::kImageType},
                                  {2, "/gt", "geometry_msgs/PoseStamped"}};

std::string ConnRecord(const Conn& c) {
  return Record(Header({{"op", Op(0x07)}, {"conn", U32(c.id)}, {"topic", c.topic}}),
                Header({{"topic", c.topic},
                        {"type", c.type},
                        {"md5sum", c.md5.empty() ? ros1::Md5Sum(c.type) : c.md5}}));
}

struct Msg {
  std::uint32_t conn;
  std::int64_t t_ns;
  std::string data;
};

// A chunk's records and, per connection, (time, offset) of its messages for the index records.
struct Chunk {
  std::string records;
  std::map<std::uint32_t, std::vector<std::pair<std::int64_t, std::uint32_t>>> index;
};

Chunk MakeChunk(const std::vector<Conn>& conns, const std::vector<Msg>& msgs) {
  Chunk c;
  for (const Conn& conn : conns) c.records += ConnRecord(conn);
  for (const Msg& m : msgs) {
    c.index[m.conn].emplace_back(m.t_ns, static_cast<std::uint32_t>(c.records.size()));
    c.records +=
        Record(Header({{"op", Op(0x02)}, {"conn", U32(m.conn)}, {"time", Time(m.t_ns)}}), m.data);
  }
  return c;
}

// How to damage a chunk when writing it.
struct ChunkDamage {
  std::string compression = "none";
  std::int64_t size_delta = 0;           // added to the chunk header's size field
  const std::string* data = nullptr;     // the chunk's data instead of its records
  std::uint32_t index_offset_delta = 0;  // added to every index offset
};

std::string EmitChunk(const Chunk& c, const ChunkDamage& d = {}) {
  const auto size =
      static_cast<std::uint32_t>(static_cast<std::int64_t>(c.records.size()) + d.size_delta);
  std::string out =
      Record(Header({{"op", Op(0x05)}, {"compression", d.compression}, {"size", U32(size)}}),
             d.data != nullptr ? *d.data : c.records);
  for (const auto& [conn, entries] : c.index) {
    std::string data;
    for (const auto& [t, offset] : entries) data += Time(t) + U32(offset + d.index_offset_delta);
    out += Record(Header({{"op", Op(0x04)},
                          {"ver", U32(1)},
                          {"conn", U32(conn)},
                          {"count", U32(static_cast<std::uint32_t>(entries.size()))}}),
                  data);
  }
  return out;
}

// Magic, bag header, `body` (chunks and their indexes), then the connection records.
std::string MakeBag(const std::string& body, const std::vector<Conn>& conns = kConns) {
  const std::string magic = "#ROSBAG V2.0\n";
  std::string header_record = Record(Header({{"op", Op(0x03)},
                                             {"index_pos", U64(0)},
                                             {"conn_count", U32(3)},
                                             {"chunk_count", U32(1)}}),
                                     std::string(64, ' '));
  const std::uint64_t index_pos = magic.size() + header_record.size() + body.size();
  header_record = Record(Header({{"op", Op(0x03)},
                                 {"index_pos", U64(index_pos)},
                                 {"conn_count", U32(3)},
                                 {"chunk_count", U32(1)}}),
                         std::string(64, ' '));
  std::string bag = magic + header_record + body;
  for (const Conn& c : conns) bag += ConnRecord(c);
  return bag;
}

std::vector<Msg> SoundMessages() {
  return {{0, kT0, ImuMsg(kT0, 0.3)},
          {1, kT0 + 2 * kMs, ImageMsg(kT0 + 2 * kMs, 10)},
          {0, kT0 + 5 * kMs, ImuMsg(kT0 + 5 * kMs, 0.4)},
          {2, kT0 + 6 * kMs, PoseMsg(kT0 + 6 * kMs, 1.0)},
          {1, kT0 + 7 * kMs, ImageMsg(kT0 + 7 * kMs, 20)},
          {0, kT0 + 10 * kMs, ImuMsg(kT0 + 10 * kMs, 0.5)},
          {2, kT0 + 11 * kMs, PoseMsg(kT0 + 11 * kMs, 2.0)}};
}

std::string WriteFile(const std::string& name, const std::string& bytes) {
  const std::string path = testing::MakeTempDir("ros1_bag") + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

RigConfig ImuCamRig() {
  RigConfig rig;
  rig.source = "test rig";
  rig.imu.topic = "/imu0";
  ModuleCalib m;
  m.id = "cam";
  m.image_topic = "/cam0";
  m.cam0.width = 4;
  m.cam0.height = 3;
  rig.modules.push_back(m);
  return rig;
}

std::vector<Measurement> Drain(MeasurementSource* source) {
  std::vector<Measurement> out;
  while (auto m = source->Next()) out.push_back(std::move(*m));
  return out;
}

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// True if some warning of `kind` contains every one of `parts`.
bool Warned(const Diagnostics& d, const std::string& kind, const std::vector<std::string>& parts) {
  for (const std::string& m : d.Messages()) {
    if (!Has(m, kind)) continue;
    bool all = true;
    for (const auto& p : parts) all = all && Has(m, p);
    if (all) return true;
  }
  return false;
}

using testing::ErrorOf;

TEST(Ros1Bag, HandWrittenBagStreamsImuImagesAndPoses) {
  const std::vector<Msg> msgs = SoundMessages();
  // Two chunks: the second one declares no connection (they were declared in the first).
  const Chunk a = MakeChunk(kConns, {msgs.begin(), msgs.begin() + 4});
  const Chunk b = MakeChunk({}, {msgs.begin() + 4, msgs.end()});
  const std::string path = WriteFile("sound.bag", MakeBag(EmitChunk(a) + EmitChunk(b)));

  const auto source = OpenRosbagDataset(path, ImuCamRig());
  const auto got = Drain(source.get());
  ASSERT_EQ(got.size(), 5u);
  EXPECT_EQ(source->diagnostics().Total(), 0u);
  const auto& imu = std::get<ImuSample>(got[0]);
  EXPECT_EQ(imu.t_ns, kT0);
  EXPECT_EQ(imu.gyro, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(imu.accel, Eigen::Vector3d(0.0, 0.0, 9.81));
  const auto& frame = std::get<CameraFrame>(got[1]);
  EXPECT_EQ(frame.t_ns, kT0 + 2 * kMs);
  ASSERT_EQ(frame.image.cols, 4);
  ASSERT_EQ(frame.image.rows, 3);
  EXPECT_EQ(frame.image.at<std::uint8_t>(2, 3), 10);
  EXPECT_EQ(std::get<CameraFrame>(got[3]).image.at<std::uint8_t>(0, 0), 20);
  EXPECT_EQ(std::get<ImuSample>(got[4]).gyro.z(), 0.5);

  Diagnostics diag;
  const Trajectory poses = ReadRosbagPoses(path, "/gt", &diag);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(diag.Total(), 0u);
  EXPECT_DOUBLE_EQ(poses[1].t, 1.011);
  EXPECT_EQ(poses[1].T_w_b.p, Eigen::Vector3d(2.0, 2.0, 3.0));

  const BagInfo info = ReadRosbagInfo(path);
  EXPECT_EQ(info.storage, "ros1");
  EXPECT_EQ(info.compression, "none");
  EXPECT_EQ(info.messages, 7u);
  EXPECT_EQ(info.start_ns, kT0);
  EXPECT_EQ(info.end_ns, kT0 + 11 * kMs);
  ASSERT_EQ(info.topics.size(), 3u);
  EXPECT_EQ(info.topics[0].name, "/cam0");
  EXPECT_EQ(info.topics[0].type, "sensor_msgs/Image");
  EXPECT_EQ(info.topics[0].count, 2u);
  EXPECT_EQ(info.topics[2].name, "/imu0");
  EXPECT_EQ(info.topics[2].count, 3u);
}

// The seed bags of fuzz_rosbag, one per chunk compression, hold the same messages.
TEST(Ros1Bag, RosbagWriterBagsReadTheSameInEveryCompression) {
  const std::string dir = std::string(VINSM_SOURCE_DIR) + "/fuzz/corpus/fuzz_rosbag/";
  const std::string none = dir + "uncompressed.bag";
  const auto topics = ListRosbagTopics(none);
  const Trajectory gt = ReadRosbagPoses(none, "/gt");
  const auto metadata = ReadRosbagMetadata(none);
  ASSERT_EQ(gt.size(), 2u);
  ASSERT_FALSE(metadata.empty());
  for (const std::string name : {"lz4", "bz2"}) {
    SCOPED_TRACE(name);
    const std::string path = dir + name + ".bag";
    EXPECT_EQ(ReadRosbagInfo(path).compression, name);
    const auto t = ListRosbagTopics(path);
    ASSERT_EQ(t.size(), topics.size());
    for (std::size_t i = 0; i < t.size(); ++i) {
      EXPECT_EQ(t[i].topic, topics[i].topic);
      EXPECT_EQ(t[i].datatype, topics[i].datatype);
      EXPECT_EQ(t[i].messages, topics[i].messages);
    }
    const Trajectory p = ReadRosbagPoses(path, "/gt");
    ASSERT_EQ(p.size(), gt.size());
    for (std::size_t i = 0; i < p.size(); ++i) {
      EXPECT_EQ(p[i].t, gt[i].t);
      EXPECT_EQ(p[i].T_w_b.p, gt[i].T_w_b.p);
    }
    EXPECT_EQ(ReadRosbagMetadata(path), metadata);
  }
}

TEST(Ros1Bag, VersionLineVariantsAreNotBags) {
  const std::string rest = MakeBag(EmitChunk(MakeChunk(kConns, SoundMessages()))).substr(13);
  for (const std::string& start : {std::string("#ROSBSBAG V2.0\n"), std::string("#ROSBAG V1.2\n"),
                                   std::string("#ROSBAG V2.0 \n"), std::string("")}) {
    SCOPED_TRACE(start);
    const std::string path = WriteFile("version.bag", start + rest);
    const std::string e = ErrorOf([&] { ReadRosbagInfo(path); });
    EXPECT_TRUE(Has(e, path) && Has(e, "not a readable ROS 1 bag") && Has(e, "#ROSBAG V2.0")) << e;
    EXPECT_TRUE(Has(ErrorOf([&] { OpenRosbagDataset(path, ImuCamRig()); }), path));
  }
  // The magic alone, or a bag header whose length runs past the end of the file.
  for (const std::string& bytes :
       {std::string("#ROSBAG V2.0\n"), std::string("#ROSBAG V2.0\n") + U32(0xffffffffu) + "op"}) {
    const std::string path = WriteFile("header.bag", bytes);
    const std::string e = ErrorOf([&] { ReadRosbagMetadata(path); });
    EXPECT_TRUE(Has(e, path) && Has(e, "record at byte 13")) << e;
  }
}

// Damage after the bag header is warned "damaged_file" naming the file and the record's byte
// offset; the sound chunks before and after it are still read.
struct DamageCase {
  const char* name;
  std::function<std::string(const Chunk&)> damaged_chunk;  // replaces the middle chunk
  std::vector<std::string> warning;                        // parts of the expected warning
  bool ends_file = false;                                  // the damage hides the records after it
};

TEST(Ros1Bag, DamagedRecordsAreWarnedAndTheRestIsRead) {
  const std::vector<Msg> msgs = SoundMessages();
  const Chunk first = MakeChunk(kConns, {msgs[0]});                 // IMU at kT0
  const Chunk middle = MakeChunk({}, {msgs[1], msgs[2], msgs[3]});  // image, IMU, pose
  const Chunk last = MakeChunk({}, {msgs[5]});                      // IMU at kT0 + 10 ms
  const std::string garbage = "this is neither bz2 nor lz4 data";
  const std::vector<DamageCase> cases = {
      {"header length past EOF",
       [](const Chunk&) { return U32(1u << 30) + "op=x"; },
       {"past the end of the file", "the rest of the file is ignored"},
       true},
      {"data length past EOF",
       [](const Chunk& c) {
         return Str(Header({{"op", Op(0x05)}, {"compression", "none"}, {"size", U32(4)}})) +
                U32(1u << 30) + c.records;
       },
       {"its data of 1073741824 bytes runs past the end of the file"},
       true},
      {"field length past header",
       [](const Chunk& c) { return Record(U32(100) + "op=\x05", c.records); },
       {"runs past its 8-byte header"}},
      {"field without =",
       [](const Chunk& c) { return Record(Str("compression"), c.records); },
       {"without '='"}},
      {"chunk size lies",
       [](const Chunk& c) {
         ChunkDamage d;
         d.size_delta = 5;
         return EmitChunk(c, d);
       },
       {"its header says"}},
      {"chunk size over max_chunk_bytes",
       [](const Chunk& c) {
         ChunkDamage d;
         d.size_delta = 1 << 20;
         return EmitChunk(c, d);
       },
       {"max_chunk_bytes"}},
      {"bad bz2",
       [&](const Chunk& c) {
         ChunkDamage d;
         d.compression = "bz2";
         d.data = &garbage;
         return EmitChunk(c, d);
       },
       {"bz2: corrupt stream"}},
      {"bad lz4",
       [&](const Chunk& c) {
         ChunkDamage d;
         d.compression = "lz4";
         d.data = &garbage;
         return EmitChunk(c, d);
       },
       {"lz4: "}},
      {"unsupported compression",
       [](const Chunk& c) {
         ChunkDamage d;
         d.compression = "zstd";
         return EmitChunk(c, d);
       },
       {"unsupported compression 'zstd'"}},
      {"inner record past its chunk",
       [](const Chunk& c) {
         const std::string records = c.records + U32(1000);
         ChunkDamage d;
         d.data = &records;
         d.size_delta = 4;
         return EmitChunk(c, d);
       },
       {"runs past the end of its chunk"}},
      {"message on unknown connection",
       [](const Chunk&) {
         return EmitChunk(MakeChunk({}, {{9, kT0 + 3 * kMs, ImuMsg(kT0 + 3 * kMs, 0.0)}}));
       },
       {"unknown connection 9"}},
  };
  for (const DamageCase& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string bytes = MakeBag(EmitChunk(first) + c.damaged_chunk(middle) + EmitChunk(last));
    const std::string path = WriteFile("damaged.bag", bytes);
    RosbagReaderOptions options;
    options.max_chunk_bytes = 1 << 16;
    std::unique_ptr<MeasurementSource> source;
    ASSERT_NO_THROW(source = OpenRosbagDataset(path, ImuCamRig(), options));
    const auto got = Drain(source.get());
    const Diagnostics& d = source->diagnostics();
    EXPECT_TRUE(Warned(d, "damaged_file",
                       [&] {
                         auto parts = c.warning;
                         parts.push_back(path + ": record at byte ");
                         return parts;
                       }()))
        << (d.Messages().empty() ? "no warning" : d.Messages()[0]);
    // The IMU of the first chunk always; the last chunk unless the damage ends the file.
    ASSERT_FALSE(got.empty());
    EXPECT_EQ(std::get<ImuSample>(got.front()).t_ns, kT0);
    EXPECT_EQ(std::holds_alternative<ImuSample>(got.back()) &&
                  std::get<ImuSample>(got.back()).t_ns == kT0 + 10 * kMs,
              !c.ends_file);
    // info and poses do not throw on the same damage.
    EXPECT_NO_THROW(ReadRosbagInfo(path));
    EXPECT_NO_THROW(ReadRosbagPoses(path, "/gt"));
  }
}

// An index record pointing outside its chunk is warned; info then counts the messages by
// decompressing instead of trusting the index.
TEST(Ros1Bag, IndexOutsideItsChunkIsWarnedAndInfoCountsTheMessages) {
  ChunkDamage d;
  d.index_offset_delta = 1 << 20;
  const std::string path =
      WriteFile("index.bag", MakeBag(EmitChunk(MakeChunk(kConns, SoundMessages()), d)));
  const auto source = OpenRosbagDataset(path, ImuCamRig());
  EXPECT_EQ(Drain(source.get()).size(), 5u);
  EXPECT_TRUE(Warned(source->diagnostics(), "damaged_file",
                     {path, "record at byte ", "lies outside its chunk"}));
  const BagInfo info = ReadRosbagInfo(path);
  EXPECT_EQ(info.messages, 7u);
  EXPECT_EQ(info.start_ns, kT0);
  EXPECT_EQ(info.end_ns, kT0 + 11 * kMs);
}

// A rig topic recorded with another definition of its type (another md5sum) is refused.
TEST(Ros1Bag, AnotherDefinitionOfARigTypeIsAnError) {
  const std::vector<Conn> conns = {{0, "/imu0", ros1::kImuType, "0123"}};
  const std::string path =
      WriteFile("md5.bag", MakeBag(EmitChunk(MakeChunk(conns, {SoundMessages()[0]})), conns));
  const std::string e = ErrorOf([&] { OpenRosbagDataset(path, ImuCamRig()); });
  EXPECT_TRUE(Has(e, path) && Has(e, "(md5 0123), expected sensor_msgs/Imu")) << e;
}

TEST(Ros1Msg, DecodersRefuseFieldsPastTheEnd) {
  const std::string imu = ImuMsg(kT0, 0.25);
  const auto* p = reinterpret_cast<const std::uint8_t*>(imu.data());
  EXPECT_EQ(ros1::DecodeImu(p, imu.size()).angular_velocity.z(), 0.25);
  EXPECT_EQ(ros1::DecodeStamp(p, 12).stamp.sec, 1);
  for (const std::size_t n : {std::size_t{0}, std::size_t{11}, imu.size() - 1}) {
    EXPECT_THROW(ros1::DecodeImu(p, n), Error);
  }
  const std::string image = ImageMsg(kT0, 1);
  const auto* q = reinterpret_cast<const std::uint8_t*>(image.data());
  const cdr::ImageMsg m = ros1::DecodeImage(q, image.size());
  EXPECT_EQ(m.encoding, "mono8");
  EXPECT_EQ(m.size, 12u);
  EXPECT_THROW(ros1::DecodeImage(q, image.size() - 1), Error);
  const std::string late = U32(0) + U32(0x80000000u) + U32(0);
  EXPECT_THROW(ros1::DecodeStamp(reinterpret_cast<const std::uint8_t*>(late.data()), 12), Error);
  EXPECT_THROW(ros1::DecodePose("geometry_msgs/Point", q, image.size()), Error);
  EXPECT_STREQ(ros1::Md5Sum("std_msgs/Header"), "");
}

}  // namespace
}  // namespace vinsm
