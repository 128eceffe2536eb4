#include "vinsm/io_rosbag/rosbag_writer.h"

#include <cstring>
#include <map>
#include <utility>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <std_msgs/String.h>
#include <opencv2/imgcodecs.hpp>

#include "vinsm/core/error.h"

namespace vinsm {
namespace {

// ros::Time of t_ns; throws vinsm::Error (prefixed by `where`) outside [0, 2^32) s.
ros::Time ToRosTime(std::int64_t t_ns, const std::string& where) {
  constexpr std::int64_t kMaxNs = (std::int64_t{1} << 32) * 1000000000;
  if (t_ns < 0 || t_ns >= kMaxNs) {
    throw Error(where + ": time " + std::to_string(t_ns) +
                " ns is outside ROS time's range [0, 2^32) s");
  }
  ros::Time t;
  t.sec = static_cast<std::uint32_t>(t_ns / 1000000000);
  t.nsec = static_cast<std::uint32_t>(t_ns % 1000000000);
  return t;
}

}  // namespace

struct RosbagWriter::Impl {
  std::string path;
  rosbag::Bag bag;
  std::map<std::string, std::uint32_t> seq;  // next header.seq per topic
  bool open = false;
  std::map<std::string, std::string> metadata;  // SetMetadata entries, written by Close()
  ros::Time first;                              // earliest receive time written
  bool any = false;
  // Reused between messages: images are the bulk of a bag.
  sensor_msgs::Image image;
  sensor_msgs::CompressedImage compressed;

  std::string Where(const std::string& topic) const { return path + ": topic " + topic; }

  void Stamp(const std::string& topic, std::int64_t t_ns, const std::string& frame_id,
             std_msgs::Header* header) {
    if (!open) throw Error(path + ": write after Close()");
    header->seq = seq[topic]++;
    header->stamp = ToRosTime(t_ns, Where(topic));
    header->frame_id = frame_id;
  }

  template <class Msg>
  void Write(const std::string& topic, const Msg& msg, std::optional<std::int64_t> receive_t_ns) {
    const ros::Time receive =
        receive_t_ns ? ToRosTime(*receive_t_ns, Where(topic)) : msg.header.stamp;
    if (!any || receive < first) first = receive;
    any = true;
    try {
      bag.write(topic, receive, msg);
    } catch (const rosbag::BagException& e) {
      throw Error(Where(topic) + ": cannot write (" + e.what() + ")");
    }
  }
};

namespace {

void SetPose(const Pose3& T, geometry_msgs::Pose* pose) {
  pose->position.x = T.p.x();
  pose->position.y = T.p.y();
  pose->position.z = T.p.z();
  pose->orientation.w = T.q.w();
  pose->orientation.x = T.q.x();
  pose->orientation.y = T.q.y();
  pose->orientation.z = T.q.z();
}

}  // namespace

RosbagWriter::RosbagWriter(const std::string& bag_path, RosbagCompression compression)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = bag_path;
  try {
    impl_->bag.open(bag_path, rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    throw Error(bag_path + ": cannot create bag (" + e.what() + ")");
  }
  impl_->open = true;
  switch (compression) {
    case RosbagCompression::kNone:
      impl_->bag.setCompression(rosbag::compression::Uncompressed);
      break;
    case RosbagCompression::kLz4:
      impl_->bag.setCompression(rosbag::compression::LZ4);
      break;
    case RosbagCompression::kBz2:
      impl_->bag.setCompression(rosbag::compression::BZ2);
      break;
  }
}

RosbagWriter::~RosbagWriter() {
  try {
    Close();
  } catch (const Error&) {
    // A destructor cannot report; callers who care call Close() themselves.
  }
}

void RosbagWriter::SetMetadata(const std::map<std::string, std::string>& entries) {
  for (const auto& [k, v] : entries) impl_->metadata[k] = v;
}

void RosbagWriter::Close() {
  if (!impl_->open) return;
  impl_->open = false;
  try {
    // At the bag's start time, so that it does not extend the bag's time span.
    const ros::Time t = impl_->any ? impl_->first : ros::Time(0, 1);
    for (const auto& [name, text] : impl_->metadata) {
      std_msgs::String msg;
      msg.data = name + "\n" + text;
      impl_->bag.write(kRosbagMetadataTopic, t, msg);
    }
    impl_->bag.close();
  } catch (const rosbag::BagException& e) {
    throw Error(impl_->path + ": cannot close bag (" + e.what() + ")");
  }
}

void RosbagWriter::WriteImage(const std::string& topic, std::int64_t t_ns, const cv::Mat& image,
                              const std::string& frame_id,
                              std::optional<std::int64_t> receive_t_ns) {
  sensor_msgs::Image& msg = impl_->image;
  switch (image.type()) {
    case CV_8UC1:
      msg.encoding = "mono8";
      break;
    case CV_8UC3:
      msg.encoding = "bgr8";
      break;
    case CV_16UC1:
      msg.encoding = "16UC1";
      break;
    case CV_32FC1:
      msg.encoding = "32FC1";
      break;
    default:
      throw Error(impl_->Where(topic) + ": cannot write image of type " +
                  cv::typeToString(image.type()) + " (expected CV_8UC1, CV_8UC3, CV_16UC1 or " +
                  "CV_32FC1)");
  }
  if (image.empty()) throw Error(impl_->Where(topic) + ": cannot write an empty image");
  impl_->Stamp(topic, t_ns, frame_id, &msg.header);
  msg.width = static_cast<std::uint32_t>(image.cols);
  msg.height = static_cast<std::uint32_t>(image.rows);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  msg.is_bigendian = 1;  // pixels are copied in host order
#else
  msg.is_bigendian = 0;
#endif
  const std::size_t row_bytes = static_cast<std::size_t>(image.cols) * image.elemSize();
  msg.step = static_cast<std::uint32_t>(row_bytes);
  msg.data.resize(row_bytes * static_cast<std::size_t>(image.rows));
  for (int r = 0; r < image.rows; ++r) {
    std::memcpy(msg.data.data() + static_cast<std::size_t>(r) * row_bytes, image.ptr(r), row_bytes);
  }
  impl_->Write(topic, msg, receive_t_ns);
}

void RosbagWriter::WriteCompressedImage(const std::string& topic, std::int64_t t_ns,
                                        const cv::Mat& image, const std::string& format,
                                        const std::string& frame_id,
                                        std::optional<std::int64_t> receive_t_ns) {
  if (format != "png" && format != "jpeg") {
    throw Error(impl_->Where(topic) + ": compressed format '" + format +
                "' (expected png or jpeg)");
  }
  sensor_msgs::CompressedImage& msg = impl_->compressed;
  bool encoded = false;
  try {
    encoded = cv::imencode(format == "png" ? ".png" : ".jpg", image, msg.data);
  } catch (const cv::Exception& e) {
    throw Error(impl_->Where(topic) + ": cannot encode " + cv::typeToString(image.type()) +
                " image as " + format + " (" + e.what() + ")");
  }
  if (!encoded) {
    throw Error(impl_->Where(topic) + ": cannot encode " + cv::typeToString(image.type()) +
                " image as " + format);
  }
  impl_->Stamp(topic, t_ns, frame_id, &msg.header);
  msg.format = format;
  impl_->Write(topic, msg, receive_t_ns);
}

void RosbagWriter::WriteImu(const std::string& topic, const ImuSample& sample,
                            const std::string& frame_id, std::optional<std::int64_t> receive_t_ns) {
  sensor_msgs::Imu msg;
  impl_->Stamp(topic, sample.t_ns, frame_id, &msg.header);
  msg.orientation_covariance[0] = -1.0;
  msg.angular_velocity.x = sample.gyro.x();
  msg.angular_velocity.y = sample.gyro.y();
  msg.angular_velocity.z = sample.gyro.z();
  msg.linear_acceleration.x = sample.accel.x();
  msg.linear_acceleration.y = sample.accel.y();
  msg.linear_acceleration.z = sample.accel.z();
  impl_->Write(topic, msg, receive_t_ns);
}

void RosbagWriter::WritePose(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                             const std::string& frame_id,
                             std::optional<std::int64_t> receive_t_ns) {
  geometry_msgs::PoseStamped msg;
  impl_->Stamp(topic, t_ns, frame_id, &msg.header);
  SetPose(T_w_b, &msg.pose);
  impl_->Write(topic, msg, receive_t_ns);
}

void RosbagWriter::WriteOdometry(const std::string& topic, std::int64_t t_ns, const Pose3& T_w_b,
                                 const Eigen::Vector3d& v_w, const std::string& frame_id,
                                 const std::string& child_frame_id,
                                 std::optional<std::int64_t> receive_t_ns) {
  nav_msgs::Odometry msg;
  impl_->Stamp(topic, t_ns, frame_id, &msg.header);
  msg.child_frame_id = child_frame_id;
  SetPose(T_w_b, &msg.pose.pose);
  const Eigen::Vector3d v_b = T_w_b.q.conjugate() * v_w;
  msg.twist.twist.linear.x = v_b.x();
  msg.twist.twist.linear.y = v_b.y();
  msg.twist.twist.linear.z = v_b.z();
  impl_->Write(topic, msg, receive_t_ns);
}

}  // namespace vinsm
