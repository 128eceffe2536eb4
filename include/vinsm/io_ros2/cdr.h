#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

// CDR (OMG DDS-XTypes XCDR1, "plain CDR") decoding and encoding of the few ROS 2 messages vinsm
// reads and writes, without ROS headers. A serialized ROS 2 message starts with a 4-byte
// encapsulation header (0x00 0x00 big endian, 0x00 0x01 little endian, then two option bytes);
// primitives are aligned to their size (8 for float64) counted from the end of that header;
// strings are uint32 length (including the terminating NUL) + bytes; sequences uint32 count +
// elements (DDS-XTypes 1.3, section 7.4.3.5 "XCDR1 encoding").

namespace vinsm::cdr {

/// builtin_interfaces/msg/Time.
struct Stamp {
  std::int32_t sec = 0;
  std::uint32_t nanosec = 0;
};

/// std_msgs/msg/Header.
struct Header {
  Stamp stamp;
  std::string frame_id;
};

/// sensor_msgs/msg/Imu (covariances are not kept).
struct ImuMsg {
  Header header;
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d linear_acceleration = Eigen::Vector3d::Zero();
};

/// sensor_msgs/msg/Image; `data` points into the serialized buffer (valid while it lives).
struct ImageMsg {
  Header header;
  std::uint32_t height = 0;
  std::uint32_t width = 0;
  std::string encoding;
  bool is_bigendian = false;
  std::uint32_t step = 0;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

/// sensor_msgs/msg/CompressedImage; `data` points into the serialized buffer.
struct CompressedImageMsg {
  Header header;
  std::string format;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

/// The stamped pose of a geometry_msgs/msg/PoseStamped, PoseWithCovarianceStamped,
/// TransformStamped (translation, rotation) or nav_msgs/msg/Odometry (pose.pose).
struct PoseMsg {
  Header header;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

// Each Decode* throws vinsm::Error saying what is wrong (bad encapsulation header, a field
// running past the end, a string without NUL) for malformed data; it never reads outside
// [data, data + size). Trailing bytes are allowed (CDR pads to 4 bytes).
Header DecodeHeader(const std::uint8_t* data, std::size_t size);
ImuMsg DecodeImu(const std::uint8_t* data, std::size_t size);
ImageMsg DecodeImage(const std::uint8_t* data, std::size_t size);
CompressedImageMsg DecodeCompressedImage(const std::uint8_t* data, std::size_t size);
/// `type` is one of PoseTypes(); throws vinsm::Error for another.
PoseMsg DecodePose(const std::string& type, const std::uint8_t* data, std::size_t size);

/// The ROS 2 types DecodePose reads ("geometry_msgs/msg/PoseStamped", ...).
const std::vector<std::string>& PoseTypes();

/// True if `type` names `expected` ("sensor_msgs/msg/Imu"), also in the older spelling without
/// "/msg/" ("sensor_msgs/Imu") that early rosbag2 versions recorded.
bool SameType(const std::string& type, const std::string& expected);

// Encoders (little endian, as rmw_fastrtps / cyclonedds write) for the bag writers; `out` is
// replaced. Round-trip: Decode*(Encode*(m)) == m.
void EncodeImu(const ImuMsg& m, std::vector<std::uint8_t>* out);
/// `data` / `size` of `m` are the pixels to copy.
void EncodeImage(const ImageMsg& m, std::vector<std::uint8_t>* out);
void EncodeCompressedImage(const CompressedImageMsg& m, std::vector<std::uint8_t>* out);
void EncodePoseStamped(const PoseMsg& m, std::vector<std::uint8_t>* out);
/// nav_msgs/msg/Odometry with the pose of `m`, child frame and linear twist (child frame).
void EncodeOdometry(const PoseMsg& m, const std::string& child_frame_id,
                    const Eigen::Vector3d& twist_linear, std::vector<std::uint8_t>* out);

}  // namespace vinsm::cdr
