// The ROS 1 entry points of rosbag_reader.h over the one bag reader (ros2_reader.cpp) and the
// ROS 1 storage (ros1_file.cpp).

#include "storage.h"
#include "vinsm/core/error.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm {
namespace {

using ros2_detail::Bag;

// The storage options of a ROS 1 bag (only the chunk bound applies to it).
Ros2ReaderOptions BagOptions(std::size_t max_chunk_bytes = Ros2ReaderOptions{}.max_chunk_bytes) {
  Ros2ReaderOptions o;
  o.max_chunk_bytes = max_chunk_bytes;
  return o;
}

}  // namespace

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
  Bag bag(bag_path, BagOptions());
  return bag.Info();
}

std::map<std::string, std::string> ReadRosbagMetadata(const std::string& bag_path) {
  ros2_detail::RequireRos1Bag(bag_path);
  Bag bag(bag_path, BagOptions());
  return bag.Metadata();
}

std::unique_ptr<MeasurementSource> OpenRosbagDataset(const std::string& bag_path,
                                                     const RigConfig& rig,
                                                     const RosbagReaderOptions& options) {
  ros2_detail::RequireRos1Bag(bag_path);
  Ros2ReaderOptions o = BagOptions(options.max_chunk_bytes);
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
