#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "vinsm/core/geometry.h"
#include "vinsm/core/types.h"

namespace vinsm {

/// The connection on which RosbagWriter::SetMetadata stores its entries.
constexpr char kRosbagMetadataTopic[] = "/vinsm/metadata";

/// Chunk compression of a written bag (rosbag record's default is none).
enum class RosbagCompression { kNone, kLz4, kBz2 };

/// Writes a ROS 1 bag (format 2.0) readable by rosbag, rqt_bag, evo and OpenRosbagDataset.
/// Every message gets header.stamp = t_ns, the given frame_id and a per-topic header.seq from 0.
/// The receive time recorded in the bag defaults to the stamp; pass `receive_t_ns` to record a
/// driver latency (bags are ordered by receive time, so this gives bags whose message order
/// differs from stamp order, as recorded ones do). Stamps must lie in ROS time's range
/// [0, 2^32) s, else vinsm::Error.
class RosbagWriter {
 public:
  /// Creates (truncates) the bag. Throws vinsm::Error naming the path if it cannot.
  explicit RosbagWriter(const std::string& bag_path,
                        RosbagCompression compression = RosbagCompression::kNone);
  ~RosbagWriter();
  RosbagWriter(const RosbagWriter&) = delete;
  RosbagWriter& operator=(const RosbagWriter&) = delete;

  /// sensor_msgs/Image with encoding by type: CV_8UC1 mono8, CV_8UC3 bgr8, CV_16UC1 16UC1,
  /// CV_32FC1 32FC1 (little-endian, step = width * pixel bytes). Throws vinsm::Error otherwise.
  void WriteImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                  const std::string& frame_id, std::optional<std::int64_t> receive_t_ns = {});
  /// sensor_msgs/CompressedImage; `format` is "png" or "jpeg" (cv::imencode; CV_16UC1 only as
  /// png). Throws vinsm::Error for another format or when encoding fails.
  void WriteCompressedImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                            const std::string& format, const std::string& frame_id,
                            std::optional<std::int64_t> receive_t_ns = {});
  /// sensor_msgs/Imu: angular_velocity = gyro, linear_acceleration = accel. Orientation is not
  /// estimated (orientation_covariance[0] = -1, REP 145); other covariances are 0 (unknown).
  void WriteImu(const std::string& topic, const ImuSample& sample, const std::string& frame_id,
                std::optional<std::int64_t> receive_t_ns = {});
  /// geometry_msgs/PoseStamped holding T_w_b (frame_id names the world frame).
  void WritePose(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                 const std::string& frame_id, std::optional<std::int64_t> receive_t_ns = {});
  /// nav_msgs/Odometry: pose T_w_b in frame_id, twist.linear = R_w_b^T v_w in child_frame_id
  /// (ROS convention: twist in the child frame); angular velocity 0 (not known here).
  void WriteOdometry(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                     const Eigen::Vector3d& v_w, const std::string& frame_id,
                     const std::string& child_frame_id,
                     std::optional<std::int64_t> receive_t_ns = {});
  /// Text entries stored with the bag (e.g. "rig.yaml" -> text), written on Close as
  /// std_msgs/String messages "NAME\nTEXT" on kRosbagMetadataTopic at the bag's start time, and
  /// read back by ReadRosbagMetadata.
  void SetMetadata(const std::map<std::string, std::string>& entries);
  /// Writes the index and closes the file (also done by the destructor, which swallows errors).
  /// Throws vinsm::Error naming the path if closing fails. No writes may follow.
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vinsm
