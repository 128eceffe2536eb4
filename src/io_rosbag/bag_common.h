#pragma once

// Helpers shared by the bag reader, pose reader and writer. Private to vinsm_rosbag.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <ros/time.h>
#include <rosbag/bag.h>
#include <rosbag/message_instance.h>

#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm::rosbag_detail {

/// Opens a bag for reading. Throws vinsm::Error naming the path for a missing file or one that
/// rosbag cannot read as a bag.
std::unique_ptr<rosbag::Bag> OpenBag(const std::string& path);

/// Topics of an open bag, sorted by name.
std::vector<RosbagTopic> ListTopics(const rosbag::Bag& bag);

/// "a (T, N messages), b (T, N messages)" or "no topics".
std::string DescribeTopics(const std::vector<RosbagTopic>& topics);

inline std::int64_t ToNs(const ros::Time& t) {
  return static_cast<std::int64_t>(t.sec) * 1000000000 + static_cast<std::int64_t>(t.nsec);
}

/// ros::Time of t_ns; throws vinsm::Error (prefixed by `where`) outside [0, 2^32) s.
ros::Time ToRosTime(std::int64_t t_ns, const std::string& where);

/// Stream for MessageInstance::write: appends into a caller-owned buffer, so reading a message
/// reuses the buffer's capacity instead of allocating.
class AppendStream {
 public:
  explicit AppendStream(std::vector<std::uint8_t>* buffer) : buffer_(buffer) {}
  std::uint8_t* advance(std::uint32_t len) {
    const std::size_t old = buffer_->size();
    buffer_->resize(old + len);
    return buffer_->data() + old;
  }

 private:
  std::vector<std::uint8_t>* buffer_;
};

/// Copies the serialized bytes of `m` into `buffer` (replacing its contents).
inline void ReadRaw(const rosbag::MessageInstance& m, std::vector<std::uint8_t>* buffer) {
  buffer->clear();
  AppendStream stream(buffer);
  m.write(stream);
}

}  // namespace vinsm::rosbag_detail
