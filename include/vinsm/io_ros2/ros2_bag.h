#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/bag_info.h"
#include "vinsm/io/measurement_source.h"
#include "vinsm/io/trajectory.h"

// ROS 2 recordings without ROS 2: rosbag2 folders (metadata.yaml + split .db3 / .mcap files) and
// bare .db3 / .mcap files, read with SQLite3, zstd and lz4 only. Messages must be CDR-serialized
// (see cdr.h). Part of the core library: no ROS headers.

namespace vinsm {

/// Options of the ROS 2 reader.
struct Ros2ReaderOptions {
  bool colour = false;  ///< deliver BGR images (default: 8-bit grey for the front end)
  /// Stereo left/right images are partners when their header stamps differ by at most this [s].
  double stereo_tolerance_s = 0.001;
  /// RGB-D colour and depth images are paired by nearest stamp within this [s] (as for ROS 1).
  double depth_tolerance_s = 0.02;
  /// Largest decompressed MCAP chunk or zstd-compressed message accepted [bytes]; larger ones
  /// are damage (a 10 GB recording is read chunk by chunk, so memory stays near this bound).
  std::size_t max_chunk_bytes = std::size_t{1} << 30;
};

/// True for paths the ROS 2 reader handles: an .mcap or .db3 file, or a folder holding a
/// metadata.yaml with rosbag2_bagfile_information or .mcap / .db3 files.
bool IsRos2Bag(const std::string& path);

/// Lists a ROS 2 bag (from the MCAP summary when present and sound, else by scanning; SQLite by
/// aggregate queries). Throws vinsm::Error naming the path for a missing or unreadable bag.
BagInfo ReadRos2BagInfo(const std::string& path, const Ros2ReaderOptions& options = {});

/// Streams a ROS 2 bag exactly as OpenRosbagDataset streams a ROS 1 bag (same rig topics, types
/// sensor_msgs/msg/Imu, Image, CompressedImage, same ordering, pairing and warning kinds; see
/// rosbag_reader.h). One pass indexes the rig topics (stamps, IMU values, where each image lives);
/// images are read again only when delivered, MCAP chunk by chunk and SQLite by row, so memory
/// grows with the message count, not the file size. Extra warning kinds: "bad_stamp" (nanosec
/// >= 1e9), "damaged_file" (a truncated MCAP record ends that file; an undecodable chunk is
/// skipped).
/// Throws vinsm::Error naming the path for an unreadable bag, a rig topic with another type or a
/// serialization other than CDR, and when none of the rig's topics is in the bag.
std::unique_ptr<MeasurementSource> OpenRos2Dataset(const std::string& path, const RigConfig& rig,
                                                   const Ros2ReaderOptions& options = {});

/// Reads a trajectory from one topic of geometry_msgs/msg/PoseStamped, PoseWithCovarianceStamped,
/// TransformStamped or nav_msgs/msg/Odometry, as ReadRosbagPoses does for ROS 1 (same warning
/// kinds, plus "bad_stamp"). Throws vinsm::Error naming the bag and topic.
Trajectory ReadRos2Poses(const std::string& path, const std::string& topic,
                         Diagnostics* diag = nullptr);

/// Text entries stored in the bag by its writer: MCAP metadata records (name "vinsm") and
/// metadata.yaml custom_data; Ros2BagWriter stores "rig.yaml" and "estimator.yaml" here.
std::map<std::string, std::string> ReadRos2BagMetadata(const std::string& path);

}  // namespace vinsm
