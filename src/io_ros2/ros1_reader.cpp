// The ROS 1 entry points of rosbag_reader.h over the one bag reader (ros2_reader.cpp) and the
// ROS 1 storage (ros1_file.cpp).

#include "storage.h"
#include "vinsm/core/error.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm {

using ros2_detail::Bag;

std::vector<RosbagTopic> ListRosbagTopics(const std::string& bag_path) {
  const BagInfo info = ReadRosbagInfo(bag_path);
  std::vector<RosbagTopic> topics;
  for (const BagTopicInfo& t : info.topics) {
    topics.push_back({t.name, t.type, static_cast<std::size_t>(t.count)});
  }
  return topics;
}

BagInfo ReadRosbagInfo(const std::string& bag_path) {
  ros2_detail::RequireRos1Bag(bag_path);
  Bag bag(bag_path, Ros2ReaderOptions{});
  return bag.Info();
}

std::map<std::string, std::string> ReadRosbagMetadata(const std::string& bag_path) {
  ros2_detail::RequireRos1Bag(bag_path);
  Bag bag(bag_path, Ros2ReaderOptions{});
  return bag.Metadata();
}

std::unique_ptr<MeasurementSource> OpenRosbagDataset(const std::string& bag_path,
                                                     const RigConfig& rig,
                                                     const RosbagReaderOptions& options) {
  ros2_detail::RequireRos1Bag(bag_path);
  Ros2ReaderOptions o;
  o.max_chunk_bytes = options.max_chunk_bytes;
  o.colour = options.colour;
  o.stereo_tolerance_s = options.stereo_tolerance_s;
  o.depth_tolerance_s = options.depth_tolerance_s;
  return ros2_detail::OpenBagSource(bag_path, rig, o, "RosbagReaderOptions");
}

Trajectory ReadRosbagPoses(const std::string& bag_path, const std::string& topic,
                           Diagnostics* diag) {
  ros2_detail::RequireRos1Bag(bag_path);
  return ros2_detail::ReadBagPoses(bag_path, topic, diag);
}

}  // namespace vinsm
