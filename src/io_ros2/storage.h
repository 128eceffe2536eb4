#pragma once

// The storage layer of the ROS 2 reader, private to src/io_ros2: one class per file format
// (MCAP, rosbag2 SQLite3) behind StorageFile, and Bag, which opens a rosbag2 folder (metadata.yaml
// + split files) or a bare file and reads its files in order.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "vinsm/core/diagnostics.h"
#include "vinsm/io_ros2/ros2_bag.h"

namespace vinsm::ros2_detail {

/// Where a message lives, to read it again later (images stay on disk until delivered).
struct MessageRef {
  static constexpr std::uint64_t kNoChunk = std::numeric_limits<std::uint64_t>::max();
  std::uint32_t file = 0;          ///< index into Bag::files()
  std::uint64_t chunk = kNoChunk;  ///< MCAP / ROS 1: file offset of the chunk record holding it
  std::uint64_t offset = 0;  ///< MCAP / ROS 1: record offset (in the chunk or file); SQLite: row id
};

/// A topic as a file declares it.
struct TopicDecl {
  std::string type;
  std::string serialization;  ///< "cdr" for ROS 2 messages, "ros1" in a ROS 1 bag
  std::string md5sum;         ///< ROS 1: MD5 of the message definition; "" for ROS 2
};

/// A message met by Scan; the pointers are valid only during the callback.
struct MessageView {
  const std::string* topic = nullptr;
  const TopicDecl* decl = nullptr;
  std::int64_t log_time_ns = 0;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  MessageRef ref;
};

/// What one file holds, for `vinsm info --bag`.
struct FileSummary {
  std::map<std::string, TopicDecl> topics;
  std::map<std::string, std::uint64_t> counts;  ///< per topic
  std::uint64_t messages = 0;
  std::int64_t start_ns = 0;  ///< 0 when there is no message
  std::int64_t end_ns = 0;
  std::set<std::string> compression;  ///< "none", "zstd", "lz4"
};

using ScanFn = std::function<void(const MessageView&)>;

class StorageFile {
 public:
  virtual ~StorageFile() = default;
  /// Calls fn for every message on one of `topics` (every message when null), in file order.
  /// Damage is warned in `diag` (may be null) as "damaged_file": an undecodable MCAP chunk is
  /// skipped, a truncated record ends the scan of this file.
  virtual void Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag) = 0;
  /// The serialized bytes of the message at `ref` (from a Scan of this file) into `out`.
  /// Throws vinsm::Error when it cannot be read.
  virtual void Read(const MessageRef& ref, std::vector<std::uint8_t>* out) = 0;
  virtual FileSummary Summarize() = 0;
  /// Topics declared so far (SQLite: all; MCAP: the channels met by the last Scan / Summarize).
  virtual std::map<std::string, TopicDecl> Declared() = 0;
  /// Text entries the writer stored (MCAP metadata records), name -> value.
  virtual std::map<std::string, std::string> Metadata() = 0;
};

std::unique_ptr<StorageFile> OpenMcapFile(const std::string& path, std::uint32_t index,
                                          const Ros2ReaderOptions& options);
std::unique_ptr<StorageFile> OpenSqliteFile(const std::string& path, std::uint32_t index,
                                            const Ros2ReaderOptions& options);
/// A ROS 1 bag (format 2.0, ros1_file.cpp); throws vinsm::Error "not a readable ROS 1 bag".
std::unique_ptr<StorageFile> OpenRos1File(const std::string& path, std::uint32_t index,
                                          const Ros2ReaderOptions& options);

/// Decompresses a zstd frame (at most `limit` bytes out) into `out`; throws vinsm::Error.
void ZstdDecompress(const std::uint8_t* data, std::size_t size, std::size_t limit,
                    std::vector<std::uint8_t>* out);
/// Decompresses an LZ4 frame that must give exactly `expected` bytes; throws vinsm::Error.
void Lz4Decompress(const std::uint8_t* data, std::size_t size, std::size_t expected,
                   std::vector<std::uint8_t>* out);
/// Decompresses a bzip2 stream giving at most `expected` bytes (the output grows as produced);
/// throws vinsm::Error.
void Bz2Decompress(const std::uint8_t* data, std::size_t size, std::size_t expected,
                   std::vector<std::uint8_t>* out);
/// True if `data` starts with the zstd frame magic 28 b5 2f fd.
bool IsZstdFrame(const std::uint8_t* data, std::size_t size);

/// A rosbag2 bag: folder with metadata.yaml and split files, folder of bare files, or one file;
/// or a ROS 1 .bag file (storage "ros1").
class Bag {
 public:
  /// Throws vinsm::Error naming the path when it is neither a rosbag2 folder nor an .mcap / .db3.
  Bag(const std::string& path, const Ros2ReaderOptions& options);
  const std::string& path() const { return path_; }
  const std::string& storage() const { return storage_; }  ///< "mcap", "sqlite3" or "ros1"
  const std::vector<std::string>& files() const { return files_; }
  StorageFile& file(std::uint32_t i) { return *files_open_[i]; }
  /// Topics, counts, times and compression of all files.
  BagInfo Info();
  /// Topics the files declare (after Scan for MCAP); a topic with several types lists them all.
  std::map<std::string, std::vector<TopicDecl>> Declared();
  /// Scans every file in order (see StorageFile::Scan).
  void Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag);
  void Read(const MessageRef& ref, std::vector<std::uint8_t>* out) {
    files_open_[ref.file]->Read(ref, out);
  }
  /// metadata.yaml's custom_data merged with the files' metadata entries.
  std::map<std::string, std::string> Metadata();
  /// Compression per metadata.yaml ("" when absent): e.g. "zstd (message)".
  const std::string& declared_compression() const { return declared_compression_; }
  /// Serialization format per topic as metadata.yaml lists it (empty without metadata.yaml).
  const std::map<std::string, std::string>& declared_serialization() const {
    return declared_serialization_;
  }

 private:
  std::string path_;
  std::string storage_;
  std::string declared_compression_;
  std::vector<std::string> files_;
  std::vector<std::unique_ptr<StorageFile>> files_open_;
  std::map<std::string, std::string> custom_data_;
  std::map<std::string, std::string> declared_serialization_;
};

/// Throws vinsm::Error naming `path` unless it is a ROS 1 bag file (a .bag, or a file starting
/// "#ROSBAG "), so that Bag opens it as one.
void RequireRos1Bag(const std::string& path);

/// The one bag source (ros2_reader.cpp) behind OpenRos2Dataset and OpenRosbagDataset; decoders
/// chosen by the bag's storage. `options_name` names the options struct in errors.
std::unique_ptr<MeasurementSource> OpenBagSource(const std::string& path, const RigConfig& rig,
                                                 const Ros2ReaderOptions& options,
                                                 const char* options_name);
/// The pose reader behind ReadRos2Poses and ReadRosbagPoses.
Trajectory ReadBagPoses(const std::string& path, const std::string& topic, Diagnostics* diag);

/// Throws vinsm::Error when `topic` is not CDR-serialized (per metadata.yaml, else per file);
/// a ROS 1 bag's topics are always ROS 1-serialized.
void RequireCdr(const Bag& bag, const std::string& topic, const TopicDecl& decl);

}  // namespace vinsm::ros2_detail
