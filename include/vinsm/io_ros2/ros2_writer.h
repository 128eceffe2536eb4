#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "vinsm/core/geometry.h"
#include "vinsm/core/types.h"

namespace vinsm {

/// Storage of a written ROS 2 bag.
enum class Ros2Storage {
  kMcap,     ///< one .mcap file (the default of `ros2 bag record` since Iron)
  kSqlite3,  ///< a rosbag2 folder: metadata.yaml + <name>_0.db3 (the default up to Humble)
};

/// MCAP chunk compression.
enum class McapCompression { kNone, kZstd, kLz4 };

/// Options of Ros2BagWriter. The defaults write what `ros2 bag record -s mcap` writes: zstd
/// chunks, message indexes after each chunk, and a summary section (schemas, channels,
/// statistics, chunk and metadata indexes). The other settings exist to test readers.
struct Ros2WriterOptions {
  Ros2Storage storage = Ros2Storage::kMcap;
  McapCompression compression = McapCompression::kZstd;
  bool chunked = true;                   ///< MCAP: messages in chunks (else top-level records)
  std::size_t chunk_bytes = 768 * 1024;  ///< MCAP: a chunk is closed at this size [bytes]
  bool summary = true;                   ///< MCAP: summary section and message indexes
};

/// Writes a ROS 2 bag (CDR messages) that `ros2 bag`, Foxglove and OpenRos2Dataset read: the
/// same messages and conventions as RosbagWriter (header.stamp = t_ns, frame ids, receive time
/// defaults to the stamp). Stamps must lie in builtin_interfaces/Time's range [0, 2^31) s, else
/// vinsm::Error. For kSqlite3 `path` is the bag folder (created; metadata.yaml written on Close).
class Ros2BagWriter {
 public:
  /// Creates (truncates) the bag. Throws vinsm::Error naming the path if it cannot.
  Ros2BagWriter(const std::string& path, const Ros2WriterOptions& options = {});
  ~Ros2BagWriter();
  Ros2BagWriter(const Ros2BagWriter&) = delete;
  Ros2BagWriter& operator=(const Ros2BagWriter&) = delete;

  /// Text entries stored with the bag (MCAP: a metadata record named "vinsm"; SQLite3:
  /// metadata.yaml custom_data), read back by ReadRos2BagMetadata. Any time before Close.
  void SetMetadata(const std::map<std::string, std::string>& entries);

  /// sensor_msgs/msg/Image: CV_8UC1 mono8, CV_8UC3 bgr8, CV_16UC1 16UC1, CV_32FC1 32FC1.
  void WriteImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                  const std::string& frame_id, std::optional<std::int64_t> receive_t_ns = {});
  /// sensor_msgs/msg/CompressedImage; `format` "png" or "jpeg" (cv::imencode).
  void WriteCompressedImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                            const std::string& format, const std::string& frame_id,
                            std::optional<std::int64_t> receive_t_ns = {});
  /// sensor_msgs/msg/Imu (orientation_covariance[0] = -1: not estimated, REP 145).
  void WriteImu(const std::string& topic, const ImuSample& sample, const std::string& frame_id,
                std::optional<std::int64_t> receive_t_ns = {});
  /// geometry_msgs/msg/PoseStamped holding T_w_b.
  void WritePose(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                 const std::string& frame_id, std::optional<std::int64_t> receive_t_ns = {});
  /// nav_msgs/msg/Odometry: pose T_w_b, twist.linear = R_w_b^T v_w (child frame).
  void WriteOdometry(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                     const Eigen::Vector3d& v_w, const std::string& frame_id,
                     const std::string& child_frame_id,
                     std::optional<std::int64_t> receive_t_ns = {});
  /// Finishes the file(s). Throws vinsm::Error naming the path if writing fails. The destructor
  /// closes too (swallowing errors).
  void Close();

  /// The storage backend (MCAP or SQLite3 file format); implementation detail.
  class Backend;

 private:
  std::unique_ptr<Backend> backend_;
  std::vector<std::uint8_t> buffer_;  // reused serialization buffer
};

}  // namespace vinsm
