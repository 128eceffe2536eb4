#include "vinsm/io_ros2/ros1_msg.h"

#include <cstring>
#include <limits>

#include "vinsm/core/error.h"

namespace vinsm::ros1 {
namespace {

// Bounds-checked reader of one ROS 1 serialized message (little endian, packed).
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  template <class T>
  T Get(const char* field) {
    Need(sizeof(T), field);
    T v;
    std::memcpy(&v, data_ + pos_, sizeof(T));  // little-endian hosts only (see the ROS 1 writer)
    pos_ += sizeof(T);
    return v;
  }

  std::string String(const char* field) {
    const auto n = Get<std::uint32_t>(field);
    Need(n, field);
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return s;
  }

  void Bytes(const char* field, const std::uint8_t** out, std::size_t* size) {
    const auto n = Get<std::uint32_t>(field);
    Need(n, field);
    *out = data_ + pos_;
    *size = n;
    pos_ += n;
  }

  void Skip(std::size_t n, const char* field) {
    Need(n, field);
    pos_ += n;
  }

  cdr::Header ReadHeader() {
    cdr::Header h = ReadStamp();
    h.frame_id = String("header.frame_id");
    return h;
  }

  cdr::Header ReadStamp() {
    Get<std::uint32_t>("header.seq");
    const auto sec = Get<std::uint32_t>("header.stamp.sec");
    if (sec > static_cast<std::uint32_t>(std::numeric_limits<std::int32_t>::max())) {
      throw Error("ROS 1: header.stamp.sec " + std::to_string(sec) + " is past 2038");
    }
    cdr::Header h;
    h.stamp.sec = static_cast<std::int32_t>(sec);
    h.stamp.nanosec = Get<std::uint32_t>("header.stamp.nsec");
    return h;
  }

  Eigen::Vector3d Vector3(const char* field) {
    const double x = Get<double>(field);
    const double y = Get<double>(field);
    return Eigen::Vector3d(x, y, Get<double>(field));
  }

  // geometry_msgs/Quaternion is x, y, z, w.
  Eigen::Quaterniond Quaternion(const char* field) {
    const Eigen::Vector3d xyz = Vector3(field);
    const double w = Get<double>(field);
    return Eigen::Quaterniond(w, xyz.x(), xyz.y(), xyz.z());
  }

 private:
  void Need(std::size_t n, const char* field) const {
    if (n > size_ - pos_) {
      throw Error(std::string("ROS 1: ") + field + " runs past the end of the " +
                  std::to_string(size_) + "-byte message");
    }
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace

const char* Md5Sum(const std::string& type) {
  // The MD5 of each type's full message text, fixed since ROS 1 Indigo; tests/io_rosbag checks
  // them against ros::message_traits::MD5Sum where ROS 1 is installed.
  static const std::pair<const char*, const char*> kSums[] = {
      {kImuType, "6a62c6daae103f4ff57a132d6f95cec2"},
      {kImageType, "060021388200f6f0f447d0fcd9c64743"},
      {kCompressedImageType, "8f7a12909da2c9d3332d540a0977563f"},
      {kStringType, "992ce8a1687cec8c8bd883ec73ca41d1"},
      {"geometry_msgs/PoseStamped", "d3812c3cbc69362b77dc0b19b345f8f5"},
      {"geometry_msgs/PoseWithCovarianceStamped", "953b798c0f514ff060a53a3498ce6246"},
      {"geometry_msgs/TransformStamped", "b5764a33bfeb3588febc2682852579b0"},
      {"nav_msgs/Odometry", "cd5e73d190d741a2f92e81eda573aca7"},
  };
  for (const auto& [name, sum] : kSums) {
    if (type == name) return sum;
  }
  return "";
}

const std::vector<std::string>& PoseTypes() {
  static const std::vector<std::string> kTypes = {
      "geometry_msgs/PoseStamped", "geometry_msgs/PoseWithCovarianceStamped",
      "geometry_msgs/TransformStamped", "nav_msgs/Odometry"};
  return kTypes;
}

cdr::Header DecodeStamp(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return r.ReadStamp();
}

cdr::ImuMsg DecodeImu(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  cdr::ImuMsg m;
  m.header = r.ReadHeader();
  m.orientation = r.Quaternion("orientation");
  r.Skip(9 * 8, "orientation_covariance");
  m.angular_velocity = r.Vector3("angular_velocity");
  r.Skip(9 * 8, "angular_velocity_covariance");
  m.linear_acceleration = r.Vector3("linear_acceleration");
  r.Skip(9 * 8, "linear_acceleration_covariance");
  return m;
}

cdr::ImageMsg DecodeImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  cdr::ImageMsg m;
  m.header = r.ReadHeader();
  m.height = r.Get<std::uint32_t>("height");
  m.width = r.Get<std::uint32_t>("width");
  m.encoding = r.String("encoding");
  m.is_bigendian = r.Get<std::uint8_t>("is_bigendian") != 0;
  m.step = r.Get<std::uint32_t>("step");
  r.Bytes("data", &m.data, &m.size);
  return m;
}

cdr::CompressedImageMsg DecodeCompressedImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  cdr::CompressedImageMsg m;
  m.header = r.ReadHeader();
  m.format = r.String("format");
  r.Bytes("data", &m.data, &m.size);
  return m;
}

cdr::PoseMsg DecodePose(const std::string& type, const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  cdr::PoseMsg m;
  m.header = r.ReadHeader();
  if (type == "geometry_msgs/PoseStamped" || type == "geometry_msgs/PoseWithCovarianceStamped") {
    m.position = r.Vector3("pose.position");
    m.orientation = r.Quaternion("pose.orientation");
  } else if (type == "nav_msgs/Odometry") {
    r.String("child_frame_id");
    m.position = r.Vector3("pose.pose.position");
    m.orientation = r.Quaternion("pose.pose.orientation");
  } else if (type == "geometry_msgs/TransformStamped") {
    r.String("child_frame_id");
    m.position = r.Vector3("transform.translation");
    m.orientation = r.Quaternion("transform.rotation");
  } else {
    throw Error("ROS 1: " + type + " is not a pose type");
  }
  return m;
}

std::string DecodeString(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return r.String("data");
}

}  // namespace vinsm::ros1
