#pragma once

// The field order of the messages vinsm reads from bags, shared by the two serializations: ROS 2
// CDR (cdr.cpp) and ROS 1 (ros1_msg.cpp) lay the fields of sensor_msgs/Imu, Image,
// CompressedImage and the pose types out in the same order and differ only in how a primitive is
// encoded (alignment, byte order, the string's NUL, the ROS 1 header's seq). The Reader supplies
// that: ReadHeader(), Get<T>(field), String(field), Bytes(field, &data, &size) and
// SkipDoubles(count, field), each bounds-checked and throwing vinsm::Error naming the field.

#include <cstdint>

#include "vinsm/io_ros2/cdr.h"

namespace vinsm::msg_layout {

template <class Reader>
Eigen::Vector3d ReadVector3(Reader& r, const char* field) {
  const double x = r.template Get<double>(field);
  const double y = r.template Get<double>(field);
  return Eigen::Vector3d(x, y, r.template Get<double>(field));
}

// geometry_msgs/Quaternion is x, y, z, w.
template <class Reader>
Eigen::Quaterniond ReadQuaternion(Reader& r, const char* field) {
  const Eigen::Vector3d xyz = ReadVector3(r, field);
  const double w = r.template Get<double>(field);
  return Eigen::Quaterniond(w, xyz.x(), xyz.y(), xyz.z());
}

template <class Reader>
cdr::ImuMsg ReadImu(Reader& r) {
  cdr::ImuMsg m;
  m.header = r.ReadHeader();
  m.orientation = ReadQuaternion(r, "orientation");
  r.SkipDoubles(9, "orientation_covariance");
  m.angular_velocity = ReadVector3(r, "angular_velocity");
  r.SkipDoubles(9, "angular_velocity_covariance");
  m.linear_acceleration = ReadVector3(r, "linear_acceleration");
  r.SkipDoubles(9, "linear_acceleration_covariance");
  return m;
}

/// `data` of the result points into the reader's buffer.
template <class Reader>
cdr::ImageMsg ReadImage(Reader& r) {
  cdr::ImageMsg m;
  m.header = r.ReadHeader();
  m.height = r.template Get<std::uint32_t>("height");
  m.width = r.template Get<std::uint32_t>("width");
  m.encoding = r.String("encoding");
  m.is_bigendian = r.template Get<std::uint8_t>("is_bigendian") != 0;
  m.step = r.template Get<std::uint32_t>("step");
  r.Bytes("data", &m.data, &m.size);
  return m;
}

template <class Reader>
cdr::CompressedImageMsg ReadCompressedImage(Reader& r) {
  cdr::CompressedImageMsg m;
  m.header = r.ReadHeader();
  m.format = r.String("format");
  r.Bytes("data", &m.data, &m.size);
  return m;
}

/// The pose types' layouts after the header: PoseStamped and PoseWithCovarianceStamped start
/// with the pose (the covariance follows and is not read), Odometry and TransformStamped with
/// child_frame_id.
enum class PoseLayout { kPose, kOdometry, kTransform };

template <class Reader>
cdr::PoseMsg ReadPose(Reader& r, PoseLayout layout) {
  cdr::PoseMsg m;
  m.header = r.ReadHeader();
  switch (layout) {
    case PoseLayout::kPose:
      m.position = ReadVector3(r, "pose.position");
      m.orientation = ReadQuaternion(r, "pose.orientation");
      break;
    case PoseLayout::kOdometry:
      r.String("child_frame_id");
      m.position = ReadVector3(r, "pose.pose.position");
      m.orientation = ReadQuaternion(r, "pose.pose.orientation");
      break;
    case PoseLayout::kTransform:
      r.String("child_frame_id");
      m.position = ReadVector3(r, "transform.translation");
      m.orientation = ReadQuaternion(r, "transform.rotation");
      break;
  }
  return m;
}

}  // namespace vinsm::msg_layout
