#include "vinsm/io_ros2/ros1_msg.h"

#include <cstring>
#include <limits>

#include "message_layout.h"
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

  void SkipDoubles(std::size_t count, const char* field) {
    Need(count * sizeof(double), field);
    pos_ += count * sizeof(double);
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
  return msg_layout::ReadImu(r);
}

cdr::ImageMsg DecodeImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return msg_layout::ReadImage(r);
}

cdr::CompressedImageMsg DecodeCompressedImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return msg_layout::ReadCompressedImage(r);
}

cdr::PoseMsg DecodePose(const std::string& type, const std::uint8_t* data, std::size_t size) {
  using msg_layout::PoseLayout;
  PoseLayout layout;
  if (type == "geometry_msgs/PoseStamped" || type == "geometry_msgs/PoseWithCovarianceStamped") {
    layout = PoseLayout::kPose;
  } else if (type == "nav_msgs/Odometry") {
    layout = PoseLayout::kOdometry;
  } else if (type == "geometry_msgs/TransformStamped") {
    layout = PoseLayout::kTransform;
  } else {
    throw Error("ROS 1: " + type + " is not a pose type");
  }
  Reader r(data, size);
  return msg_layout::ReadPose(r, layout);
}

std::string DecodeString(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return r.String("data");
}

}  // namespace vinsm::ros1
