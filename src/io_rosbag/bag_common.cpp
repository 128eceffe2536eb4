#include "bag_common.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <utility>

#include <rosbag/exceptions.h>
#include <rosbag/query.h>
#include <rosbag/view.h>

#include "vinsm/core/error.h"

namespace vinsm {
namespace rosbag_detail {

std::unique_ptr<rosbag::Bag> OpenBag(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw Error(path + ": no such bag file");
  }
  auto bag = std::make_unique<rosbag::Bag>();
  try {
    bag->open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw Error(path + ": not a readable ROS 1 bag (" + e.what() + ")");
  }
  return bag;
}

std::vector<RosbagTopic> ListTopics(const rosbag::Bag& bag) {
  rosbag::View all(bag);
  std::map<std::string, std::set<std::string>> types;
  for (const rosbag::ConnectionInfo* c : all.getConnections()) types[c->topic].insert(c->datatype);
  std::vector<RosbagTopic> topics;
  for (const auto& [name, datatypes] : types) {
    std::string type;  // one topic may have been recorded with several types
    for (const auto& d : datatypes) type += (type.empty() ? "" : "|") + d;
    rosbag::View one(bag, rosbag::TopicQuery(name));
    topics.push_back({name, type, one.size()});
  }
  return topics;
}

std::string DescribeTopics(const std::vector<RosbagTopic>& topics) {
  if (topics.empty()) return "no topics";
  std::string s;
  for (const auto& t : topics) {
    if (!s.empty()) s += ", ";
    s += t.topic + " (" + t.datatype + ", " + std::to_string(t.messages) + " messages)";
  }
  return s;
}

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

}  // namespace rosbag_detail

std::vector<RosbagTopic> ListRosbagTopics(const std::string& bag_path) {
  const auto bag = rosbag_detail::OpenBag(bag_path);
  return rosbag_detail::ListTopics(*bag);
}

}  // namespace vinsm
