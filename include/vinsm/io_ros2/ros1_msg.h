#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "vinsm/io_ros2/cdr.h"

// ROS 1 serialization (wiki.ros.org/roscpp/Overview/MessagesSerializationAndAdaptingTypes) of the
// few messages vinsm reads, without ROS headers: little endian, no alignment, no encapsulation
// header; strings and arrays are uint32 length + bytes (no NUL); std_msgs/Header is uint32 seq,
// time stamp (uint32 sec, uint32 nsec), string frame_id. The decoded messages are the structs of
// cdr.h, so one reader serves ROS 1 and ROS 2 bags.

namespace vinsm::ros1 {

/// The ROS 1 message types vinsm reads, as a bag's connection records name them.
constexpr char kImuType[] = "sensor_msgs/Imu";
constexpr char kImageType[] = "sensor_msgs/Image";
constexpr char kCompressedImageType[] = "sensor_msgs/CompressedImage";
constexpr char kStringType[] = "std_msgs/String";

/// The MD5 sum of the message definition of `type` (one of the types above or of PoseTypes()),
/// as ros::message_traits::MD5Sum gives it; "" for another type. A connection whose md5sum
/// differs carries another definition of the type, which these decoders cannot read.
const char* Md5Sum(const std::string& type);

// Each Decode* throws vinsm::Error saying which field runs past the end for malformed data; it
// never reads outside [data, data + size). Trailing bytes are allowed. A header stamp sec beyond
// INT32_MAX (year 2038) is an error, since cdr::Stamp holds ROS 2's int32 sec.
/// Only seq and stamp of the leading std_msgs/Header (frame_id is left empty and unchecked), as
/// indexing a bag needs: a message damaged past its stamp is found when it is delivered.
cdr::Header DecodeStamp(const std::uint8_t* data, std::size_t size);
cdr::ImuMsg DecodeImu(const std::uint8_t* data, std::size_t size);
/// `data` of the result points into [data, data + size).
cdr::ImageMsg DecodeImage(const std::uint8_t* data, std::size_t size);
cdr::CompressedImageMsg DecodeCompressedImage(const std::uint8_t* data, std::size_t size);
/// `type` is one of PoseTypes(); throws vinsm::Error for another.
cdr::PoseMsg DecodePose(const std::string& type, const std::uint8_t* data, std::size_t size);
/// std_msgs/String.
std::string DecodeString(const std::uint8_t* data, std::size_t size);

/// The ROS 1 types DecodePose reads ("geometry_msgs/PoseStamped", ...).
const std::vector<std::string>& PoseTypes();

}  // namespace vinsm::ros1
