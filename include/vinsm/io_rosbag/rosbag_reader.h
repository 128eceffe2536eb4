#pragma once

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/bag_info.h"
#include "vinsm/io/measurement_source.h"
#include "vinsm/io/trajectory.h"

// ROS 1 bag input (format 2.0: uncompressed, bz2 and lz4 chunks), part of the core library and
// read without ROS or librosbag (src/io_ros2/ros1_file.cpp: librosbag crashes on malformed
// files). Damage is a vinsm::Error naming the file and byte offset, or a counted "damaged_file"
// warning (a record whose lengths run past the end of the file ends the reading of the file; a
// chunk that cannot be decompressed or parsed, or an index record pointing outside its chunk, is
// skipped). The writer (rosbag_writer.h) still needs ROS (target vinsm_rosbag).

namespace vinsm {

/// One topic of a bag, as listed by `rosbag info`.
struct RosbagTopic {
  std::string topic;
  std::string datatype;  ///< e.g. "sensor_msgs/Image"
  std::size_t messages = 0;
};

/// Lists the topics of a bag, sorted by name. Throws vinsm::Error naming the path when the file
/// is missing or is not a ROS 1 bag.
std::vector<RosbagTopic> ListRosbagTopics(const std::string& bag_path);

/// Storage "ros1", the bag file, chunk compression(s) ("none", "lz4", "bz2"; read from the chunk
/// record headers), receive-time span and topics, for `vinsm info --bag`. Throws vinsm::Error as
/// ListRosbagTopics.
BagInfo ReadRosbagInfo(const std::string& bag_path);

/// The entries a RosbagWriter stored with SetMetadata (std_msgs/String "NAME\nTEXT" messages on
/// /vinsm/metadata); empty when the bag has none. Throws vinsm::Error as ListRosbagTopics.
std::map<std::string, std::string> ReadRosbagMetadata(const std::string& bag_path);

/// Options of the bag reader.
struct RosbagReaderOptions {
  bool colour = false;  ///< deliver BGR images (default: 8-bit grey for the front end)
  /// Stereo left/right images are partners when their header stamps differ by at most this.
  double stereo_tolerance_s = 0.001;
  /// RGB-D colour and depth images are paired by nearest header stamp within this (0.02 s, as
  /// TUM RGB-D's associate.py, since many RGB-D drivers stamp depth and colour separately).
  double depth_tolerance_s = 0.02;
  /// Largest decompressed chunk accepted [bytes]: a chunk header claiming more is damage (its
  /// chunk is skipped), so a malformed file cannot make the reader allocate more.
  std::size_t max_chunk_bytes = std::size_t{1} << 30;
};

/// Streams a ROS 1 bag with the rig's topics: rig.imu.topic (sensor_msgs/Imu) and, per module,
/// image_topic, image_topic_right (stereo) and depth_topic (RGB-D), each sensor_msgs/Image or
/// sensor_msgs/CompressedImage (see DecodeImage / DecodeCompressedImage in io/image_decode.h).
/// Times are header stamps (bag receive times only when a stamp is zero, warned "zero_stamp").
///
/// Ordering: bags are ordered by receive time, which differs from the header stamps by each
/// driver's latency. Opening therefore indexes the rig topics in one pass (the header stamp of
/// every message, the values of every IMU message; images are read but not kept), sorts the index
/// by stamp (IMU first at equal stamps, then modules by index) and pairs stereo / depth partners
/// one-to-one by nearest stamp. Images stay in the bag: Next() reads and decodes only the frame
/// it delivers, so memory grows with the message count, not with the image data.
///
/// Messages are indexed in file order (rosbag's order for bags recorded by ROS). Damage of the
/// file is warned "damaged_file" (see above).
///
/// Skipped with counted warnings naming bag, topic and 0-based message index on that topic
/// (kinds): header stamp nsec >= 1e9 ("bad_stamp"); NaN/inf IMU values ("non_finite"); a second
/// message with the same stamp on a topic ("duplicate_stamp"); frames without stereo / depth
/// partner ("unmatched_stereo" / "unmatched_depth"); messages that cannot be deserialized
/// ("bad_message"); images that fail to decode ("unknown_encoding", "wrong_image_type",
/// "bad_image_size", "corrupt_image", found in Next()); images whose size differs from the rig
/// intrinsics, or depth whose size differs from its colour image ("wrong_image_size", in
/// Next()). A rig topic absent from the bag is warned "missing_topic". All warnings are in the
/// source's diagnostics(). SizeHint() is the number of indexed items (an upper bound when images
/// fail to decode later).
///
/// Throws vinsm::Error naming the path when the file is missing or not a bag, when a module lacks
/// a topic its type needs, when two rig roles share a topic, when a rig topic carries another
/// message type (or another definition of it), and when none of the rig's topics is in the bag
/// (the message lists the bag's topics).
std::unique_ptr<MeasurementSource> OpenRosbagDataset(const std::string& bag_path,
                                                     const RigConfig& rig,
                                                     const RosbagReaderOptions& options = {});

/// Reads a trajectory from one topic of geometry_msgs/PoseStamped, PoseWithCovarianceStamped,
/// TransformStamped or nav_msgs/Odometry, as evo's bag reader does: t = header.stamp in seconds
/// (sec + nsec / 1e9), the pose as stored (T_frame_child). The result is sorted by stamp (evo keeps
/// bag order, which is the same for bags recorded by ROS); repeated stamps ("duplicate_stamp"),
/// non-finite values ("non_finite") and zero quaternions ("bad_quaternion") are skipped with
/// warnings into `diag` (may be null). Throws vinsm::Error naming the bag when it cannot be
/// opened, the topic is absent (listing the bag's topics) or has another type.
Trajectory ReadRosbagPoses(const std::string& bag_path, const std::string& topic,
                           Diagnostics* diag = nullptr);

}  // namespace vinsm
