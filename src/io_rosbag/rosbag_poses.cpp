#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <utility>

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/query.h>
#include <rosbag/view.h>

#include "bag_common.h"
#include "vinsm/core/error.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm {
namespace {

struct RawPose {
  std::int64_t t_ns = 0;
  double t = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  std::uint32_t index = 0;
};

template <class Msg>
bool Is(const rosbag::ConnectionInfo& c) {
  return c.datatype == ros::message_traits::DataType<Msg>::value() &&
         c.md5sum == ros::message_traits::MD5Sum<Msg>::value();
}

void SetPose(const std_msgs::Header& h, const geometry_msgs::Point& p,
             const geometry_msgs::Quaternion& q, RawPose* out) {
  out->t_ns = rosbag_detail::ToNs(h.stamp);
  // evo: t = secs + nsecs * 1e-9 (rospy Time.to_sec()).
  out->t = static_cast<double>(h.stamp.sec) + static_cast<double>(h.stamp.nsec) / 1e9;
  out->p = Eigen::Vector3d(p.x, p.y, p.z);
  out->q = Eigen::Quaterniond(q.w, q.x, q.y, q.z);
}

// Reads one message of a supported type (checked per connection before) into `out`.
void ReadPose(const rosbag::MessageInstance& m, RawPose* out) {
  if (const auto msg = m.instantiate<geometry_msgs::PoseStamped>()) {
    SetPose(msg->header, msg->pose.position, msg->pose.orientation, out);
  } else if (const auto cov = m.instantiate<geometry_msgs::PoseWithCovarianceStamped>()) {
    SetPose(cov->header, cov->pose.pose.position, cov->pose.pose.orientation, out);
  } else if (const auto odom = m.instantiate<nav_msgs::Odometry>()) {
    SetPose(odom->header, odom->pose.pose.position, odom->pose.pose.orientation, out);
  } else if (const auto tf = m.instantiate<geometry_msgs::TransformStamped>()) {
    const auto& t = tf->transform.translation;
    geometry_msgs::Point p;
    p.x = t.x;
    p.y = t.y;
    p.z = t.z;
    SetPose(tf->header, p, tf->transform.rotation, out);
  } else {
    assert(false && "connection types are checked before reading");
  }
}

}  // namespace

Trajectory ReadRosbagPoses(const std::string& bag_path, const std::string& topic,
                           Diagnostics* diag) {
  const auto bag = rosbag_detail::OpenBag(bag_path);
  rosbag::View view(*bag, rosbag::TopicQuery(topic));
  const auto connections = view.getConnections();
  if (connections.empty()) {
    throw Error(bag_path + ": topic '" + topic + "' is not in the bag; it has " +
                rosbag_detail::DescribeTopics(rosbag_detail::ListTopics(*bag)));
  }
  for (const rosbag::ConnectionInfo* c : connections) {
    if (!Is<geometry_msgs::PoseStamped>(*c) && !Is<geometry_msgs::PoseWithCovarianceStamped>(*c) &&
        !Is<geometry_msgs::TransformStamped>(*c) && !Is<nav_msgs::Odometry>(*c)) {
      throw Error(bag_path + ": topic '" + topic + "' has type " + c->datatype +
                  ", expected geometry_msgs/PoseStamped, PoseWithCovarianceStamped, "
                  "TransformStamped or nav_msgs/Odometry");
    }
  }
  const auto warn = [&](const char* kind, const RawPose& r, const std::string& what) {
    if (diag == nullptr) return;
    diag->Warn(kind, bag_path + ": topic " + topic + " message #" + std::to_string(r.index) +
                         " (stamp " + std::to_string(r.t_ns) + " ns): " + what);
  };

  std::vector<RawPose> raw;
  raw.reserve(view.size());
  std::uint32_t index = 0;
  for (const rosbag::MessageInstance& m : view) {
    RawPose r;
    r.index = index++;
    try {
      ReadPose(m, &r);
    } catch (const std::exception& e) {
      warn("bad_message", r, std::string("cannot deserialize (") + e.what() + ")");
      continue;
    }
    if (!r.p.allFinite() || !r.q.coeffs().allFinite()) {
      warn("non_finite", r, "non-finite position or orientation, skipped");
      continue;
    }
    if (r.q.norm() < 1e-9) {
      warn("bad_quaternion", r, "zero quaternion, skipped");
      continue;
    }
    raw.push_back(r);
  }
  std::stable_sort(raw.begin(), raw.end(),
                   [](const RawPose& a, const RawPose& b) { return a.t_ns < b.t_ns; });

  Trajectory trajectory;
  trajectory.reserve(raw.size());
  std::int64_t last_ns = 0;
  for (const RawPose& r : raw) {
    if (!trajectory.empty() && r.t_ns == last_ns) {
      warn("duplicate_stamp", r, "same stamp as an earlier pose, skipped");
      continue;
    }
    last_ns = r.t_ns;
    trajectory.push_back({r.t, Pose3(r.q, r.p)});
  }
  return trajectory;
}

}  // namespace vinsm
