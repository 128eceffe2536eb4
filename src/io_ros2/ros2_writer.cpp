// Ros2BagWriter: CDR messages (cdr.h) into MCAP (mcap_spec/index.md) or rosbag2 SQLite3.

#include "vinsm/io_ros2/ros2_writer.h"

#include <lz4frame.h>
#include <sqlite3.h>
#include <zstd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <utility>

#include <yaml-cpp/yaml.h>
#include <opencv2/imgcodecs.hpp>

#include "vinsm/core/error.h"
#include "vinsm/io_ros2/cdr.h"

namespace vinsm {
namespace {

// Message definitions (ros2msg schema encoding: the type's .msg text, then each dependency after
// a line of 80 '=' and "MSG: <type>"), so that tools without the ROS packages can decode them.
constexpr char kSep[] =
    "================================================================================\nMSG: ";
const std::string kHeaderDef = std::string(kSep) +
                               "std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" +
                               kSep + "builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const std::string kPoseDef = std::string(kSep) +
                             "geometry_msgs/Pose\nPoint position\nQuaternion orientation\n" + kSep +
                             "geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n" + kSep +
                             "geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\n"
                             "float64 w 1\n";
const std::string kVector3Def =
    std::string(kSep) + "geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

std::string Definition(const std::string& type) {
  if (type == "sensor_msgs/msg/Imu") {
    return "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
           "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
           "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
           "float64[9] linear_acceleration_covariance\n" +
           kHeaderDef + std::string(kSep) +
           "geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n" +
           kVector3Def;
  }
  if (type == "sensor_msgs/msg/Image") {
    return "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
           "uint8 is_bigendian\nuint32 step\nuint8[] data\n" +
           kHeaderDef;
  }
  if (type == "sensor_msgs/msg/CompressedImage") {
    return "std_msgs/Header header\nstring format\nuint8[] data\n" + kHeaderDef;
  }
  if (type == "geometry_msgs/msg/PoseStamped") {
    return "std_msgs/Header header\ngeometry_msgs/Pose pose\n" + kHeaderDef + kPoseDef;
  }
  // nav_msgs/msg/Odometry
  return "std_msgs/Header header\nstring child_frame_id\n"
         "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n" +
         kHeaderDef + kSep +
         "geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n" + kPoseDef + kSep +
         "geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n" + kSep +
         "geometry_msgs/Twist\nVector3 linear\nVector3 angular\n" + kVector3Def;
}

cdr::Header MakeHeader(std::int64_t t_ns, const std::string& frame_id, const std::string& where) {
  constexpr std::int64_t kMaxNs = (std::int64_t{1} << 31) * 1000000000;
  if (t_ns < 0 || t_ns >= kMaxNs) {
    throw Error(where + ": time " + std::to_string(t_ns) +
                " ns is outside builtin_interfaces/Time's range [0, 2^31) s");
  }
  cdr::Header h;
  h.stamp.sec = static_cast<std::int32_t>(t_ns / 1000000000);
  h.stamp.nanosec = static_cast<std::uint32_t>(t_ns % 1000000000);
  h.frame_id = frame_id;
  return h;
}

// Little-endian MCAP record builder.
class Record {
 public:
  explicit Record(std::uint8_t op) : bytes_(9, 0) { bytes_[0] = op; }
  template <class T>
  Record& Put(T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i) {
      bytes_.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i)));
    }
    return *this;
  }
  Record& Str(const std::string& s) {
    Put(static_cast<std::uint32_t>(s.size()));
    bytes_.insert(bytes_.end(), s.begin(), s.end());
    return *this;
  }
  Record& Raw(const std::uint8_t* d, std::size_t n) {
    bytes_.insert(bytes_.end(), d, d + n);
    return *this;
  }
  Record& StrMap(const std::map<std::string, std::string>& m) {
    Record inner(0);
    for (const auto& [k, v] : m) inner.Str(k).Str(v);
    Put(static_cast<std::uint32_t>(inner.bytes_.size() - 9));
    return Raw(inner.bytes_.data() + 9, inner.bytes_.size() - 9);
  }
  Record& IdMap(const std::map<std::uint16_t, std::uint64_t>& m) {
    Put(static_cast<std::uint32_t>(m.size() * 10));
    for (const auto& [k, v] : m) Put(k).Put(v);
    return *this;
  }
  // The finished record: opcode, content length, content.
  const std::vector<std::uint8_t>& Done() {
    const std::uint64_t len = bytes_.size() - 9;
    for (int i = 0; i < 8; ++i) bytes_[1 + i] = static_cast<std::uint8_t>(len >> (8 * i));
    return bytes_;
  }

 private:
  std::vector<std::uint8_t> bytes_;
};

}  // namespace

class Ros2BagWriter::Backend {
 public:
  virtual ~Backend() = default;
  virtual void Write(const std::string& topic, const std::string& type, std::int64_t log_time_ns,
                     const std::vector<std::uint8_t>& data) = 0;
  virtual void Close() = 0;
  std::map<std::string, std::string> metadata;
  bool closed = false;
};

namespace {

class McapBackend : public Ros2BagWriter::Backend {
 public:
  McapBackend(const std::string& path, const Ros2WriterOptions& options)
      : path_(path), options_(options), out_(path, std::ios::binary | std::ios::trunc) {
    if (!out_) throw Error(path + ": cannot create MCAP file");
    Emit(kMagic, 8);
    Emit(Record(0x01).Str("ros2").Str("vinsm").Done());
  }

  void Write(const std::string& topic, const std::string& type, std::int64_t log_time_ns,
             const std::vector<std::uint8_t>& data) override {
    const std::uint16_t channel = Channel(topic, type);
    const auto t = static_cast<std::uint64_t>(log_time_ns);
    Record r(0x05);
    r.Put(channel).Put(sequence_[channel]++).Put(t).Put(t).Raw(data.data(), data.size());
    const auto& bytes = r.Done();
    ++counts_[channel];
    start_ = messages_ == 0 ? t : std::min(start_, t);
    end_ = messages_ == 0 ? t : std::max(end_, t);
    ++messages_;
    if (!options_.chunked) {
      Emit(bytes);
      return;
    }
    if (chunk_.empty()) chunk_start_ = chunk_end_ = t;
    chunk_start_ = std::min(chunk_start_, t);
    chunk_end_ = std::max(chunk_end_, t);
    index_[channel].push_back({t, chunk_.size()});
    chunk_.insert(chunk_.end(), bytes.begin(), bytes.end());
    if (chunk_.size() >= options_.chunk_bytes) Flush();
  }

  void Close() override {
    Flush();
    const std::uint64_t metadata_at = pos_;
    Record meta(0x0C);
    meta.Str("vinsm").StrMap(metadata);
    const auto& meta_bytes = meta.Done();
    const std::uint64_t metadata_len = meta_bytes.size();
    Emit(meta_bytes);
    Emit(Record(0x0F).Put(std::uint32_t{0}).Done());  // data end, CRC not computed
    std::uint64_t summary_start = 0;
    std::uint64_t offsets_start = 0;
    if (options_.summary) {
      summary_start = pos_;
      std::vector<std::pair<std::uint8_t, std::pair<std::uint64_t, std::uint64_t>>> groups;
      const auto group = [&](std::uint8_t op, const std::vector<std::vector<std::uint8_t>>& recs) {
        if (recs.empty()) return;
        const std::uint64_t at = pos_;
        for (const auto& r : recs) Emit(r);
        groups.push_back({op, {at, pos_ - at}});
      };
      group(0x03, schema_records_);
      group(0x04, channel_records_);
      Record stats(0x0B);
      stats.Put(messages_)
          .Put(static_cast<std::uint16_t>(schemas_.size()))
          .Put(static_cast<std::uint32_t>(channels_.size()))
          .Put(std::uint32_t{0})
          .Put(std::uint32_t{1})
          .Put(static_cast<std::uint32_t>(chunk_indexes_.size()))
          .Put(messages_ ? start_ : 0)
          .Put(messages_ ? end_ : 0)
          .IdMap(counts_);
      group(0x0B, {stats.Done()});
      group(0x08, chunk_indexes_);
      Record meta_index(0x0D);
      meta_index.Put(metadata_at).Put(metadata_len).Str("vinsm");
      group(0x0D, {meta_index.Done()});
      offsets_start = pos_;
      for (const auto& [op, range] : groups) {
        Emit(Record(0x0E).Put(op).Put(range.first).Put(range.second).Done());
      }
    }
    Emit(Record(0x02).Put(summary_start).Put(offsets_start).Put(std::uint32_t{0}).Done());
    Emit(kMagic, 8);
    out_.close();
    if (!out_) throw Error(path_ + ": writing the MCAP file failed");
  }

 private:
  static constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

  void Emit(const std::uint8_t* d, std::size_t n) {
    out_.write(reinterpret_cast<const char*>(d), static_cast<std::streamsize>(n));
    pos_ += n;
  }
  void Emit(const std::vector<std::uint8_t>& v) { Emit(v.data(), v.size()); }

  std::uint16_t Channel(const std::string& topic, const std::string& type) {
    const auto it = channels_.find(topic);
    if (it != channels_.end()) return it->second;
    auto [schema, added] = schemas_.emplace(type, static_cast<std::uint16_t>(schemas_.size() + 1));
    if (added) {
      const std::string def = Definition(type);
      Record r(0x03);
      r.Put(schema->second).Str(type).Str("ros2msg").Str(def);
      schema_records_.push_back(r.Done());
      Emit(schema_records_.back());
    }
    const auto id = static_cast<std::uint16_t>(channels_.size() + 1);
    channels_[topic] = id;
    Record r(0x04);
    r.Put(id).Put(schema->second).Str(topic).Str("cdr").StrMap({{"offered_qos_profiles", ""}});
    channel_records_.push_back(r.Done());
    Emit(channel_records_.back());
    return id;
  }

  void Flush() {
    if (chunk_.empty()) return;
    std::string name;
    const std::vector<std::uint8_t>* records = &chunk_;
    if (options_.compression == McapCompression::kZstd) {
      name = "zstd";
      compressed_.resize(ZSTD_compressBound(chunk_.size()));
      const std::size_t n = ZSTD_compress(compressed_.data(), compressed_.size(), chunk_.data(),
                                          chunk_.size(), ZSTD_CLEVEL_DEFAULT);
      if (ZSTD_isError(n)) throw Error(path_ + ": zstd: " + ZSTD_getErrorName(n));
      compressed_.resize(n);
      records = &compressed_;
    } else if (options_.compression == McapCompression::kLz4) {
      name = "lz4";
      compressed_.resize(LZ4F_compressFrameBound(chunk_.size(), nullptr));
      const std::size_t n = LZ4F_compressFrame(compressed_.data(), compressed_.size(),
                                               chunk_.data(), chunk_.size(), nullptr);
      if (LZ4F_isError(n)) throw Error(path_ + ": lz4: " + LZ4F_getErrorName(n));
      compressed_.resize(n);
      records = &compressed_;
    }
    const std::uint64_t chunk_at = pos_;
    Record chunk(0x06);
    chunk.Put(chunk_start_)
        .Put(chunk_end_)
        .Put(static_cast<std::uint64_t>(chunk_.size()))
        .Put(std::uint32_t{0})  // CRC not computed
        .Str(name)
        .Put(static_cast<std::uint64_t>(records->size()))
        .Raw(records->data(), records->size());
    Emit(chunk.Done());
    const std::uint64_t chunk_len = pos_ - chunk_at;
    std::map<std::uint16_t, std::uint64_t> index_offsets;
    const std::uint64_t indexes_at = pos_;
    if (options_.summary) {
      for (const auto& [channel, entries] : index_) {
        index_offsets[channel] = pos_;
        Record r(0x07);
        r.Put(channel).Put(static_cast<std::uint32_t>(entries.size() * 16));
        for (const auto& [t, offset] : entries) r.Put(t).Put(static_cast<std::uint64_t>(offset));
        Emit(r.Done());
      }
      Record ci(0x08);
      ci.Put(chunk_start_)
          .Put(chunk_end_)
          .Put(chunk_at)
          .Put(chunk_len)
          .IdMap(index_offsets)
          .Put(pos_ - indexes_at)
          .Str(name)
          .Put(static_cast<std::uint64_t>(records->size()))
          .Put(static_cast<std::uint64_t>(chunk_.size()));
      chunk_indexes_.push_back(ci.Done());
    }
    chunk_.clear();
    index_.clear();
  }

  std::string path_;
  Ros2WriterOptions options_;
  std::ofstream out_;
  std::uint64_t pos_ = 0;
  std::map<std::string, std::uint16_t> schemas_;
  std::map<std::string, std::uint16_t> channels_;
  std::map<std::uint16_t, std::uint32_t> sequence_;
  std::map<std::uint16_t, std::uint64_t> counts_;
  std::vector<std::vector<std::uint8_t>> schema_records_;
  std::vector<std::vector<std::uint8_t>> channel_records_;
  std::vector<std::vector<std::uint8_t>> chunk_indexes_;
  std::uint64_t messages_ = 0;
  std::uint64_t start_ = 0;
  std::uint64_t end_ = 0;
  std::vector<std::uint8_t> chunk_;  // uncompressed records of the open chunk
  std::vector<std::uint8_t> compressed_;
  std::uint64_t chunk_start_ = 0;
  std::uint64_t chunk_end_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::size_t>>> index_;
};

class SqliteBackend : public Ros2BagWriter::Backend {
 public:
  SqliteBackend(const std::string& dir, const Ros2WriterOptions&) : dir_(dir) {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::create_directories(dir, ec);
    name_ = fs::path(dir).filename().string();
    if (name_.empty()) name_ = fs::path(dir).parent_path().filename().string();
    file_ = name_ + "_0.db3";
    const std::string db_path = (fs::path(dir) / file_).string();
    fs::remove(db_path, ec);
    if (sqlite3_open_v2(db_path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                        nullptr) != SQLITE_OK) {
      const std::string msg = db_ ? sqlite3_errmsg(db_) : "cannot open";
      sqlite3_close(db_);
      db_ = nullptr;
      throw Error(db_path + ": cannot create SQLite3 file (" + msg + ")");
    }
    // The schema of rosbag2's sqlite3 plugin (schema version 3, as Humble writes it).
    Exec(
        "PRAGMA journal_mode=MEMORY; PRAGMA synchronous=OFF;"
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
        "INSERT INTO schema VALUES (3, 'humble');"
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,"
        " serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,"
        " timestamp INTEGER NOT NULL, data BLOB NOT NULL);"
        "CREATE INDEX timestamp_idx ON messages (timestamp ASC);"
        "BEGIN TRANSACTION;");
    Prepare("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", &insert_);
    Prepare(
        "INSERT INTO topics (id, name, type, serialization_format, offered_qos_profiles) "
        "VALUES (?, ?, ?, 'cdr', '')",
        &topic_);
  }
  ~SqliteBackend() override {
    sqlite3_finalize(insert_);
    sqlite3_finalize(topic_);
    sqlite3_close(db_);
  }
  SqliteBackend(const SqliteBackend&) = delete;
  SqliteBackend& operator=(const SqliteBackend&) = delete;

  void Write(const std::string& topic, const std::string& type, std::int64_t log_time_ns,
             const std::vector<std::uint8_t>& data) override {
    auto it = topics_.find(topic);
    if (it == topics_.end()) {
      const auto id = static_cast<std::int64_t>(topics_.size() + 1);
      it = topics_.emplace(topic, TopicRow{id, type, 0}).first;
      sqlite3_bind_int64(topic_, 1, id);
      sqlite3_bind_text(topic_, 2, topic.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_text(topic_, 3, type.c_str(), -1, SQLITE_TRANSIENT);
      Step(topic_);
    }
    sqlite3_bind_int64(insert_, 1, it->second.id);
    sqlite3_bind_int64(insert_, 2, log_time_ns);
    sqlite3_bind_blob(insert_, 3, data.data(), static_cast<int>(data.size()), SQLITE_STATIC);
    Step(insert_);
    ++it->second.count;
    start_ = messages_ == 0 ? log_time_ns : std::min(start_, log_time_ns);
    end_ = messages_ == 0 ? log_time_ns : std::max(end_, log_time_ns);
    ++messages_;
  }

  void Close() override {
    Exec("COMMIT;");
    YAML::Emitter y;
    y << YAML::BeginMap << YAML::Key << "rosbag2_bagfile_information" << YAML::Value
      << YAML::BeginMap;
    y << YAML::Key << "version" << YAML::Value << 6;
    y << YAML::Key << "storage_identifier" << YAML::Value << "sqlite3";
    y << YAML::Key << "duration" << YAML::Value << YAML::BeginMap << YAML::Key << "nanoseconds"
      << YAML::Value << (end_ - start_) << YAML::EndMap;
    y << YAML::Key << "starting_time" << YAML::Value << YAML::BeginMap << YAML::Key
      << "nanoseconds_since_epoch" << YAML::Value << start_ << YAML::EndMap;
    y << YAML::Key << "message_count" << YAML::Value << messages_;
    y << YAML::Key << "topics_with_message_count" << YAML::Value << YAML::BeginSeq;
    for (const auto& [name, t] : topics_) {
      y << YAML::BeginMap << YAML::Key << "topic_metadata" << YAML::Value << YAML::BeginMap;
      y << YAML::Key << "name" << YAML::Value << name << YAML::Key << "type" << YAML::Value
        << t.type << YAML::Key << "serialization_format" << YAML::Value << "cdr" << YAML::Key
        << "offered_qos_profiles" << YAML::Value << "";
      y << YAML::EndMap << YAML::Key << "message_count" << YAML::Value << t.count << YAML::EndMap;
    }
    y << YAML::EndSeq;
    y << YAML::Key << "compression_format" << YAML::Value << "" << YAML::Key << "compression_mode"
      << YAML::Value << "";
    y << YAML::Key << "relative_file_paths" << YAML::Value << YAML::BeginSeq << file_
      << YAML::EndSeq;
    y << YAML::Key << "files" << YAML::Value << YAML::BeginSeq << YAML::BeginMap << YAML::Key
      << "path" << YAML::Value << file_ << YAML::Key << "starting_time" << YAML::Value
      << YAML::BeginMap << YAML::Key << "nanoseconds_since_epoch" << YAML::Value << start_
      << YAML::EndMap << YAML::Key << "duration" << YAML::Value << YAML::BeginMap << YAML::Key
      << "nanoseconds" << YAML::Value << (end_ - start_) << YAML::EndMap << YAML::Key
      << "message_count" << YAML::Value << messages_ << YAML::EndMap << YAML::EndSeq;
    y << YAML::Key << "custom_data" << YAML::Value << YAML::BeginMap;
    for (const auto& [k, v] : metadata) {
      y << YAML::Key << k << YAML::Value << YAML::Literal << v;
    }
    y << YAML::EndMap << YAML::EndMap << YAML::EndMap;
    // Also inside the file (the metadata table of rosbag2 since Iron), so that a bare .db3
    // still carries its rig.
    Exec(
        "CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,"
        " metadata TEXT NOT NULL);");
    sqlite3_stmt* stmt = nullptr;
    Prepare("INSERT INTO metadata (metadata_version, metadata) VALUES (6, ?)", &stmt);
    sqlite3_bind_text(stmt, 1, y.c_str(), -1, SQLITE_TRANSIENT);
    const int rc = sqlite3_step(stmt);
    sqlite3_finalize(stmt);
    if (rc != SQLITE_DONE) throw Error(dir_ + ": SQLite3: " + sqlite3_errmsg(db_));
    const std::string meta = (std::filesystem::path(dir_) / "metadata.yaml").string();
    std::ofstream out(meta, std::ios::trunc);
    out << y.c_str() << "\n";
    if (!out) throw Error(meta + ": cannot write");
  }

 private:
  struct TopicRow {
    std::int64_t id;
    std::string type;
    std::uint64_t count;
  };
  void Exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err ? err : "error";
      sqlite3_free(err);
      throw Error(dir_ + ": SQLite3: " + msg);
    }
  }
  void Prepare(const char* sql, sqlite3_stmt** stmt) {
    if (sqlite3_prepare_v2(db_, sql, -1, stmt, nullptr) != SQLITE_OK) {
      throw Error(dir_ + ": SQLite3: " + sqlite3_errmsg(db_));
    }
  }
  void Step(sqlite3_stmt* stmt) {
    const int rc = sqlite3_step(stmt);
    sqlite3_reset(stmt);
    sqlite3_clear_bindings(stmt);
    if (rc != SQLITE_DONE) throw Error(dir_ + ": SQLite3: " + sqlite3_errmsg(db_));
  }

  std::string dir_;
  std::string name_;
  std::string file_;
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
  sqlite3_stmt* topic_ = nullptr;
  std::map<std::string, TopicRow> topics_;
  std::uint64_t messages_ = 0;
  std::int64_t start_ = 0;
  std::int64_t end_ = 0;
};

const char* EncodingOf(const cv::Mat& image, const std::string& where) {
  switch (image.type()) {
    case CV_8UC1:
      return "mono8";
    case CV_8UC3:
      return "bgr8";
    case CV_16UC1:
      return "16UC1";
    case CV_32FC1:
      return "32FC1";
    default:
      throw Error(where + ": image type " + std::to_string(image.type()) +
                  " has no sensor_msgs encoding here (mono8, bgr8, 16UC1, 32FC1)");
  }
}

}  // namespace

Ros2BagWriter::Ros2BagWriter(const std::string& path, const Ros2WriterOptions& options) {
  if (options.storage == Ros2Storage::kMcap) {
    backend_ = std::make_unique<McapBackend>(path, options);
  } else {
    backend_ = std::make_unique<SqliteBackend>(path, options);
  }
}

Ros2BagWriter::~Ros2BagWriter() {
  try {
    Close();
  } catch (const std::exception&) {  // the destructor must not throw; Close() reports errors
  }
}

void Ros2BagWriter::SetMetadata(const std::map<std::string, std::string>& entries) {
  for (const auto& [k, v] : entries) backend_->metadata[k] = v;
}

void Ros2BagWriter::WriteImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                               const std::string& frame_id, std::optional<std::int64_t> receive) {
  cdr::ImageMsg m;
  m.header = MakeHeader(t_ns, frame_id, topic);
  m.encoding = EncodingOf(image, topic);
  const cv::Mat dense = image.isContinuous() ? image : image.clone();
  m.height = static_cast<std::uint32_t>(dense.rows);
  m.width = static_cast<std::uint32_t>(dense.cols);
  m.step = static_cast<std::uint32_t>(dense.cols * dense.elemSize());
  m.data = dense.data;
  m.size = dense.total() * dense.elemSize();
  cdr::EncodeImage(m, &buffer_);
  backend_->Write(topic, "sensor_msgs/msg/Image", receive.value_or(t_ns), buffer_);
}

void Ros2BagWriter::WriteCompressedImage(const std::string& topic, std::int64_t t_ns,
                                         const cv::Mat& image, const std::string& format,
                                         const std::string& frame_id,
                                         std::optional<std::int64_t> receive) {
  if (format != "png" && format != "jpeg") {
    throw Error(topic + ": compressed format '" + format + "': expected png or jpeg");
  }
  std::vector<std::uint8_t> encoded;
  if (!cv::imencode(format == "png" ? ".png" : ".jpg", image, encoded)) {
    throw Error(topic + ": cannot encode the image as " + format);
  }
  cdr::CompressedImageMsg m;
  m.header = MakeHeader(t_ns, frame_id, topic);
  m.format = format;
  m.data = encoded.data();
  m.size = encoded.size();
  cdr::EncodeCompressedImage(m, &buffer_);
  backend_->Write(topic, "sensor_msgs/msg/CompressedImage", receive.value_or(t_ns), buffer_);
}

void Ros2BagWriter::WriteImu(const std::string& topic, const ImuSample& sample,
                             const std::string& frame_id, std::optional<std::int64_t> receive) {
  cdr::ImuMsg m;
  m.header = MakeHeader(sample.t_ns, frame_id, topic);
  m.angular_velocity = sample.gyro;
  m.linear_acceleration = sample.accel;
  cdr::EncodeImu(m, &buffer_);
  backend_->Write(topic, "sensor_msgs/msg/Imu", receive.value_or(sample.t_ns), buffer_);
}

void Ros2BagWriter::WritePose(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                              const std::string& frame_id, std::optional<std::int64_t> receive) {
  cdr::PoseMsg m;
  m.header = MakeHeader(t_ns, frame_id, topic);
  m.position = T_w_b.p;
  m.orientation = T_w_b.q;
  cdr::EncodePoseStamped(m, &buffer_);
  backend_->Write(topic, "geometry_msgs/msg/PoseStamped", receive.value_or(t_ns), buffer_);
}

void Ros2BagWriter::WriteOdometry(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                                  const Eigen::Vector3d& v_w, const std::string& frame_id,
                                  const std::string& child_frame_id,
                                  std::optional<std::int64_t> receive) {
  cdr::PoseMsg m;
  m.header = MakeHeader(t_ns, frame_id, topic);
  m.position = T_w_b.p;
  m.orientation = T_w_b.q;
  cdr::EncodeOdometry(m, child_frame_id, T_w_b.q.conjugate() * v_w, &buffer_);
  backend_->Write(topic, "nav_msgs/msg/Odometry", receive.value_or(t_ns), buffer_);
}

void Ros2BagWriter::Close() {
  if (backend_->closed) return;
  backend_->closed = true;
  backend_->Close();
}

}  // namespace vinsm
