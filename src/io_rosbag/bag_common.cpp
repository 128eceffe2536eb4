#include "bag_common.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <utility>

#include <ros/exception.h>
#include <rosbag/exceptions.h>
#include <rosbag/query.h>
#include <rosbag/view.h>
#include <std_msgs/String.h>

#include "vinsm/core/error.h"
#include "vinsm/io_rosbag/rosbag_writer.h"

namespace vinsm {
namespace rosbag_detail {
namespace {

// rosbag allocates what a record's length fields claim before reading (fuzz_rosbag found a 2 GB
// allocation from a 20 KB file). Walks the top-level records (format 2.0: <u32 header length>
// <header><u32 data length><data>) and refuses lengths past the end of the file first.
void CheckRecordLengths(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  const auto size = static_cast<std::uint64_t>(in.tellg());
  char magic[13];
  in.seekg(0);
  if (!in.read(magic, 13) || std::string(magic, 13) != "#ROSBAG V2.0\n") return;  // rosbag says
  std::uint64_t pos = 13;
  const auto u32 = [&](std::uint32_t* v) {
    unsigned char b[4];
    if (!in.read(reinterpret_cast<char*>(b), 4)) return false;
    *v = b[0] | (b[1] << 8) | (b[2] << 16) | (std::uint32_t{b[3]} << 24);
    return true;
  };
  while (pos + 4 <= size) {
    std::uint32_t header_len = 0;
    std::uint32_t data_len = 0;
    in.seekg(static_cast<std::streamoff>(pos));
    if (!u32(&header_len) || header_len > size - pos - 4) {
      throw Error(path + ": not a readable ROS 1 bag (record at byte " + std::to_string(pos) +
                  " claims a header past the end of the file)");
    }
    in.seekg(header_len, std::ios::cur);
    if (!u32(&data_len) || data_len > size - pos - 8 - header_len) {
      throw Error(path + ": not a readable ROS 1 bag (record at byte " + std::to_string(pos) +
                  " claims data past the end of the file)");
    }
    pos += 8 + std::uint64_t{header_len} + data_len;
  }
}

}  // namespace

std::unique_ptr<rosbag::Bag> OpenBag(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw Error(path + ": no such bag file");
  }
  CheckRecordLengths(path);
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

namespace {

// Chunk compressions of a ROS 1 bag (format 2.0: records of <u32 header length><header fields
// "name=value", each u32-length-prefixed><u32 data length><data>; chunk records have op=0x05 and
// a "compression" field). Only record headers are read; data is skipped by seeking.
std::set<std::string> ChunkCompressions(const std::string& path) {
  std::set<std::string> found;
  std::ifstream in(path, std::ios::binary);
  char magic[13];
  if (!in.read(magic, 13) || std::string(magic, 13) != "#ROSBAG V2.0\n") return found;
  const auto u32 = [&](std::uint32_t* v) {
    unsigned char b[4];
    if (!in.read(reinterpret_cast<char*>(b), 4)) return false;
    *v = b[0] | (b[1] << 8) | (b[2] << 16) | (std::uint32_t{b[3]} << 24);
    return true;
  };
  std::uint32_t header_len = 0;
  std::string header;
  while (u32(&header_len) && header_len < (1u << 20)) {
    header.resize(header_len);
    if (!in.read(header.data(), header_len)) break;
    std::string op;
    std::string compression;
    for (std::size_t pos = 0; pos + 4 <= header.size();) {
      std::uint32_t n = 0;
      std::memcpy(&n, header.data() + pos, 4);
      pos += 4;
      if (n > header.size() - pos) break;
      const std::string field = header.substr(pos, n);
      pos += n;
      const auto eq = field.find('=');
      if (eq == std::string::npos) continue;
      if (field.compare(0, eq, "op") == 0) op = field.substr(eq + 1);
      if (field.compare(0, eq, "compression") == 0) compression = field.substr(eq + 1);
    }
    if (op == "\x05") found.insert(compression);
    std::uint32_t data_len = 0;
    if (!u32(&data_len) || !in.seekg(data_len, std::ios::cur)) break;
  }
  return found;
}

}  // namespace

BagInfo ReadRosbagInfo(const std::string& bag_path) try {
  const auto bag = rosbag_detail::OpenBag(bag_path);
  BagInfo info;
  info.storage = "ros1";
  info.files = {std::filesystem::path(bag_path).filename().string()};
  for (const auto& c : ChunkCompressions(bag_path)) {
    info.compression += (info.compression.empty() ? "" : ", ") + c;
  }
  if (info.compression.empty()) info.compression = "none";
  for (const RosbagTopic& t : rosbag_detail::ListTopics(*bag)) {
    info.topics.push_back({t.topic, t.datatype, t.messages});
    info.messages += t.messages;
  }
  if (info.messages > 0) {
    rosbag::View all(*bag);
    info.start_ns = rosbag_detail::ToNs(all.getBeginTime());
    info.end_ns = rosbag_detail::ToNs(all.getEndTime());
  }
  return info;
} catch (const ros::Exception& e) {
  throw Error(bag_path + ": not a readable ROS 1 bag (" + e.what() + ")");
}

std::map<std::string, std::string> ReadRosbagMetadata(const std::string& bag_path) try {
  const auto bag = rosbag_detail::OpenBag(bag_path);
  rosbag::View view(*bag, rosbag::TopicQuery(kRosbagMetadataTopic));
  std::map<std::string, std::string> entries;
  for (const rosbag::MessageInstance& m : view) {
    const auto msg = m.instantiate<std_msgs::String>();
    if (!msg) continue;  // another type on that topic is not ours
    const auto nl = msg->data.find('\n');
    if (nl != std::string::npos) entries[msg->data.substr(0, nl)] = msg->data.substr(nl + 1);
  }
  return entries;
} catch (const ros::Exception& e) {  // also rosbag::BagException (damaged chunks)
  throw Error(bag_path + ": cannot read " + kRosbagMetadataTopic + " (" + e.what() + ")");
}

std::vector<RosbagTopic> ListRosbagTopics(const std::string& bag_path) {
  const auto bag = rosbag_detail::OpenBag(bag_path);
  return rosbag_detail::ListTopics(*bag);
}

}  // namespace vinsm
