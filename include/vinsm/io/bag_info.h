#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vinsm {

/// One topic of a bag (ROS 1 or ROS 2).
struct BagTopicInfo {
  std::string name;
  std::string type;  ///< as recorded, e.g. "sensor_msgs/msg/Imu" (ROS 2), "sensor_msgs/Imu"
  std::uint64_t count = 0;
};

/// What `vinsm info --bag` prints (ReadRos2BagInfo, ReadRosbagInfo).
struct BagInfo {
  std::string storage;             ///< "sqlite3", "mcap" or "ros1"
  std::vector<std::string> files;  ///< file names, in reading order
  std::string compression;         ///< "none", "zstd", "lz4", "zstd (message)", "bz2", ...
  std::int64_t start_ns = 0;       ///< earliest receive (log) time; 0 for an empty bag
  std::int64_t end_ns = 0;         ///< latest receive time
  std::uint64_t messages = 0;
  std::vector<BagTopicInfo> topics;  ///< sorted by name
};

}  // namespace vinsm
