#include "vinsm/io_rosbag/rosbag_reader.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <tuple>
#include <utility>

#include <ros/exception.h>
#include <ros/serialization.h>
#include <rosbag/query.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>

#include "bag_common.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/image_decode.h"
#include "vinsm/io/stamp_match.h"

namespace vinsm {
namespace {

using rosbag_detail::ReadRaw;
using rosbag_detail::ToNs;

constexpr std::size_t kNone = kNoMatch;

enum class Role { kImu, kImage, kImageRight, kDepth };

// What one rig topic is for.
struct TopicRole {
  Role role = Role::kImu;
  int module = -1;
  std::string key;  // rig key naming it, for messages
};

// An image message in the index. MessageInstance is a small handle (bag, chunk, offset).
struct ImageRef {
  rosbag::MessageInstance msg;
  std::int64_t t_ns;
  std::uint32_t index;  // 0-based on its topic, in bag order
  bool compressed;
};

// One item of the time-sorted stream: an IMU sample or a module's frame.
struct Item {
  std::int64_t t_ns;
  int module;     // -1: IMU
  std::size_t a;  // IMU sample, or main image ref
  std::size_t b;  // right / depth image ref, or kNone
};

template <class Msg>
bool HasType(const rosbag::ConnectionInfo& c) {
  return c.datatype == ros::message_traits::DataType<Msg>::value() &&
         c.md5sum == ros::message_traits::MD5Sum<Msg>::value();
}

template <class Msg>
void Deserialize(std::vector<std::uint8_t>* buffer, Msg* msg) {
  ros::serialization::IStream stream(buffer->data(), static_cast<std::uint32_t>(buffer->size()));
  ros::serialization::deserialize(stream, *msg);
}

// Header stamp of a serialized message whose first field is std_msgs/Header
// (uint32 seq, uint32 sec, uint32 nsec, ...). False if the data is too short.
bool HeaderStamp(const std::vector<std::uint8_t>& raw, std::int64_t* t_ns) {
  if (raw.size() < 12) return false;
  ros::Time t;
  std::memcpy(&t.sec, raw.data() + 4, 4);
  std::memcpy(&t.nsec, raw.data() + 8, 4);
  *t_ns = ToNs(t);
  return true;
}

// For each element of `a` (sorted by stamp) the index of its partner in `b`, or kNone.
std::vector<std::size_t> MatchNearest(const std::vector<ImageRef>& a,
                                      const std::vector<ImageRef>& b, std::int64_t tol_ns) {
  const auto stamps = [](const std::vector<ImageRef>& refs) {
    std::vector<std::int64_t> t(refs.size());
    for (std::size_t i = 0; i < refs.size(); ++i) t[i] = refs[i].t_ns;
    return t;
  };
  return MatchNearestStamps(stamps(a), stamps(b), tol_ns);
}

class RosbagSource : public MeasurementSource {
 public:
  RosbagSource(const std::string& bag_path, const RigConfig& rig,
               const RosbagReaderOptions& options);

  std::optional<Measurement> Next() override;
  std::size_t SizeHint() const override { return items_.size(); }

 private:
  void CheckOptions() const;
  void AssignRoles();
  void CheckConnections(rosbag::View& view);
  void Index(rosbag::View& view);
  // Sorts one topic's refs by stamp and drops repeated stamps (warned).
  void SortUnique(const std::string& topic, std::vector<ImageRef>* refs);
  void BuildItems();
  std::string Where(const std::string& topic, std::uint32_t index, std::int64_t t_ns) const;
  bool Decode(const ImageRef& ref, ImageTarget target, cv::Mat* out);
  bool CheckSize(const ImageRef& ref, const cv::Mat& image, int width, int height,
                 const char* expected);

  std::string path_;
  RigConfig rig_;
  RosbagReaderOptions options_;
  std::unique_ptr<rosbag::Bag> bag_;
  std::map<std::string, TopicRole> roles_;

  std::vector<ImuSample> imu_;
  // Per module: main (left / colour) and partner (right / depth) image refs.
  std::vector<std::vector<ImageRef>> main_refs_;
  std::vector<std::vector<ImageRef>> partner_refs_;
  std::vector<Item> items_;
  std::size_t next_ = 0;

  // Reused between messages so that delivering a frame does not allocate message buffers.
  std::vector<std::uint8_t> raw_;
  sensor_msgs::Image image_msg_;
  sensor_msgs::CompressedImage compressed_msg_;
};

RosbagSource::RosbagSource(const std::string& bag_path, const RigConfig& rig,
                           const RosbagReaderOptions& options)
    : path_(bag_path), rig_(rig), options_(options) {
  CheckOptions();
  AssignRoles();
  bag_ = rosbag_detail::OpenBag(path_);

  std::vector<std::string> topics;
  for (const auto& [topic, role] : roles_) topics.push_back(topic);
  rosbag::View view(*bag_, rosbag::TopicQuery(topics));
  CheckConnections(view);
  Index(view);
  BuildItems();
}

void RosbagSource::CheckOptions() const {
  const auto check = [](double v, const char* name) {
    if (!std::isfinite(v) || v < 0.0) {
      throw Error(std::string("RosbagReaderOptions.") + name +
                  ": expected a finite value >= 0, got " + std::to_string(v));
    }
  };
  check(options_.stereo_tolerance_s, "stereo_tolerance_s");
  check(options_.depth_tolerance_s, "depth_tolerance_s");
}

void RosbagSource::AssignRoles() {
  const std::string where = rig_.source.empty() ? std::string("rig") : rig_.source;
  const auto add = [&](const std::string& topic, Role role, int module, const std::string& key) {
    if (topic.empty()) {
      throw Error(where + ": " + key + " is empty: reading a bag needs the topic (" + path_ + ")");
    }
    const auto [it, inserted] = roles_.emplace(topic, TopicRole{role, module, key});
    if (!inserted) {
      throw Error(where + ": " + key + " and " + it->second.key + " both name topic '" + topic +
                  "'");
    }
  };
  add(rig_.imu.topic, Role::kImu, -1, "imu.topic");
  main_refs_.resize(rig_.modules.size());
  partner_refs_.resize(rig_.modules.size());
  for (std::size_t i = 0; i < rig_.modules.size(); ++i) {
    const ModuleCalib& m = rig_.modules[i];
    const int mi = static_cast<int>(i);
    const std::string key = "modules[" + std::to_string(i) + "]";
    add(m.image_topic, Role::kImage, mi, key + ".image_topic");
    if (m.type == ModuleType::kStereo) {
      add(m.image_topic_right, Role::kImageRight, mi, key + ".image_topic_right");
    } else if (m.type == ModuleType::kRgbd) {
      add(m.depth_topic, Role::kDepth, mi, key + ".depth_topic");
    }
  }
}

void RosbagSource::CheckConnections(rosbag::View& view) {
  std::map<std::string, bool> present;
  for (const rosbag::ConnectionInfo* c : view.getConnections()) {
    const TopicRole& role = roles_.at(c->topic);
    present[c->topic] = true;
    const bool ok = role.role == Role::kImu ? HasType<sensor_msgs::Imu>(*c)
                                            : HasType<sensor_msgs::Image>(*c) ||
                                                  HasType<sensor_msgs::CompressedImage>(*c);
    if (!ok) {
      const std::string expected = role.role == Role::kImu
                                       ? "sensor_msgs/Imu"
                                       : "sensor_msgs/Image or sensor_msgs/CompressedImage";
      throw Error(path_ + ": topic '" + c->topic + "' (" + role.key + ") has type " + c->datatype +
                  " (md5 " + c->md5sum + "), expected " + expected +
                  " as defined by this build's sensor_msgs");
    }
  }
  if (present.empty()) {
    std::string wanted;
    for (const auto& [topic, role] : roles_) wanted += (wanted.empty() ? "" : ", ") + topic;
    throw Error(path_ + ": none of the rig's topics (" + wanted + ") is in the bag; it has " +
                rosbag_detail::DescribeTopics(rosbag_detail::ListTopics(*bag_)));
  }
  for (const auto& [topic, role] : roles_) {
    if (present.count(topic) == 0) {
      diagnostics_.Warn("missing_topic", path_ + ": rig topic '" + topic + "' (" + role.key +
                                             ") is not in the bag; its data is missing");
    }
  }
}

std::string RosbagSource::Where(const std::string& topic, std::uint32_t index,
                                std::int64_t t_ns) const {
  return path_ + ": topic " + topic + " message #" + std::to_string(index) + " (stamp " +
         std::to_string(t_ns) + " ns)";
}

void RosbagSource::Index(rosbag::View& view) {
  std::map<std::string, std::uint32_t> counters;
  std::vector<std::uint32_t> imu_index;
  sensor_msgs::Imu imu_msg;
  for (const rosbag::MessageInstance& m : view) {
    const std::string& topic = m.getTopic();
    const TopicRole& role = roles_.at(topic);
    const std::uint32_t index = counters[topic]++;
    const auto at = [&] {
      return path_ + ": topic " + topic + " message #" + std::to_string(index);
    };
    std::int64_t t_ns = 0;
    try {
      ReadRaw(m, &raw_);
      if (!HeaderStamp(raw_, &t_ns)) {
        diagnostics_.Warn("bad_message", at() + ": " + std::to_string(raw_.size()) +
                                             " bytes, too short for a header");
        continue;
      }
      if (role.role == Role::kImu) Deserialize(&raw_, &imu_msg);
    } catch (const ros::Exception& e) {  // also rosbag::BagException (read errors)
      diagnostics_.Warn("bad_message", at() + ": cannot read (" + e.what() + ")");
      continue;
    }
    if (t_ns == 0) {
      t_ns = ToNs(m.getTime());
      diagnostics_.Warn("zero_stamp", at() + ": header stamp is 0, using the bag receive time " +
                                          std::to_string(t_ns) + " ns");
    }
    if (role.role == Role::kImu) {
      ImuSample s;
      s.t_ns = t_ns;
      const auto& w = imu_msg.angular_velocity;
      const auto& a = imu_msg.linear_acceleration;
      s.gyro = Eigen::Vector3d(w.x, w.y, w.z);
      s.accel = Eigen::Vector3d(a.x, a.y, a.z);
      if (!s.gyro.allFinite() || !s.accel.allFinite()) {
        diagnostics_.Warn("non_finite", Where(topic, index, t_ns) +
                                            ": non-finite angular_velocity or linear_acceleration");
        continue;
      }
      imu_.push_back(s);
      imu_index.push_back(index);
      continue;
    }
    const bool compressed = m.getDataType() == std::string("sensor_msgs/CompressedImage");
    auto& refs = role.role == Role::kImage ? main_refs_[static_cast<std::size_t>(role.module)]
                                           : partner_refs_[static_cast<std::size_t>(role.module)];
    refs.push_back(ImageRef{m, t_ns, index, compressed});
  }

  // IMU: sort by stamp (stable: bag order among equal stamps), keep the first of equal stamps.
  std::vector<std::size_t> order(imu_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return imu_[x].t_ns < imu_[y].t_ns; });
  std::vector<ImuSample> sorted;
  sorted.reserve(imu_.size());
  for (const std::size_t i : order) {
    if (!sorted.empty() && sorted.back().t_ns == imu_[i].t_ns) {
      diagnostics_.Warn("duplicate_stamp", Where(rig_.imu.topic, imu_index[i], imu_[i].t_ns) +
                                               ": same stamp as an earlier message, skipped");
      continue;
    }
    sorted.push_back(imu_[i]);
  }
  imu_ = std::move(sorted);

  for (std::size_t i = 0; i < rig_.modules.size(); ++i) {
    const ModuleCalib& m = rig_.modules[i];
    SortUnique(m.image_topic, &main_refs_[i]);
    if (m.type == ModuleType::kStereo) SortUnique(m.image_topic_right, &partner_refs_[i]);
    if (m.type == ModuleType::kRgbd) SortUnique(m.depth_topic, &partner_refs_[i]);
  }
}

void RosbagSource::SortUnique(const std::string& topic, std::vector<ImageRef>* refs) {
  // MessageInstance cannot be assigned, so sort positions and rebuild.
  std::vector<std::size_t> order(refs->size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return (*refs)[x].t_ns < (*refs)[y].t_ns; });
  std::vector<ImageRef> sorted;
  sorted.reserve(refs->size());
  for (const std::size_t i : order) {
    const ImageRef& r = (*refs)[i];
    if (!sorted.empty() && sorted.back().t_ns == r.t_ns) {
      diagnostics_.Warn("duplicate_stamp", Where(topic, r.index, r.t_ns) +
                                               ": same stamp as message #" +
                                               std::to_string(sorted.back().index) + ", skipped");
      continue;
    }
    sorted.push_back(r);
  }
  refs->clear();
  for (auto& r : sorted) refs->push_back(std::move(r));
}

void RosbagSource::BuildItems() {
  items_.reserve(imu_.size() + [&] {
    std::size_t n = 0;
    for (const auto& refs : main_refs_) n += refs.size();
    return n;
  }());
  for (std::size_t i = 0; i < imu_.size(); ++i) items_.push_back({imu_[i].t_ns, -1, i, kNone});

  for (std::size_t mi = 0; mi < rig_.modules.size(); ++mi) {
    const ModuleCalib& m = rig_.modules[mi];
    const auto& main = main_refs_[mi];
    const int module = static_cast<int>(mi);
    if (m.type == ModuleType::kMono) {
      for (std::size_t k = 0; k < main.size(); ++k)
        items_.push_back({main[k].t_ns, module, k, kNone});
      continue;
    }
    const bool stereo = m.type == ModuleType::kStereo;
    const auto& partner = partner_refs_[mi];
    const std::string& partner_topic = stereo ? m.image_topic_right : m.depth_topic;
    const char* kind = stereo ? "unmatched_stereo" : "unmatched_depth";
    const double tol_s = stereo ? options_.stereo_tolerance_s : options_.depth_tolerance_s;
    const std::string tol = std::to_string(tol_s) + " s";
    const std::vector<std::size_t> match = MatchNearest(main, partner, SecToNs(tol_s));
    std::vector<bool> used(partner.size(), false);
    for (std::size_t k = 0; k < main.size(); ++k) {
      if (match[k] == kNone) {
        diagnostics_.Warn(kind, Where(m.image_topic, main[k].index, main[k].t_ns) + ": no " +
                                    (stereo ? "right image" : "depth image") + " on " +
                                    partner_topic + " within " + tol + ", frame skipped");
        continue;
      }
      used[match[k]] = true;
      items_.push_back({main[k].t_ns, module, k, match[k]});
    }
    for (std::size_t k = 0; k < partner.size(); ++k) {
      if (used[k]) continue;
      diagnostics_.Warn(kind, Where(partner_topic, partner[k].index, partner[k].t_ns) + ": no " +
                                  (stereo ? "left image" : "colour image") + " on " +
                                  m.image_topic + " within " + tol + ", skipped");
    }
  }
  std::sort(items_.begin(), items_.end(), [](const Item& x, const Item& y) {
    return std::tie(x.t_ns, x.module) < std::tie(y.t_ns, y.module);
  });
}

bool RosbagSource::Decode(const ImageRef& ref, ImageTarget target, cv::Mat* out) {
  const std::string& topic = ref.msg.getTopic();
  ImageDecodeResult result;
  try {
    ReadRaw(ref.msg, &raw_);
    if (ref.compressed) {
      Deserialize(&raw_, &compressed_msg_);
      result = DecodeCompressedImage(compressed_msg_.format, compressed_msg_.data.data(),
                                     compressed_msg_.data.size(), target);
    } else {
      Deserialize(&raw_, &image_msg_);
      const sensor_msgs::Image& im = image_msg_;
      result = DecodeImage(im.encoding, im.width, im.height, im.step, im.is_bigendian != 0,
                           im.data.data(), im.data.size(), target);
    }
  } catch (const ros::Exception& e) {  // also rosbag::BagException (read errors)
    diagnostics_.Warn("bad_message",
                      Where(topic, ref.index, ref.t_ns) + ": cannot read (" + e.what() + ")");
    return false;
  }
  if (!result.ok()) {
    diagnostics_.Warn(DecodeErrorKind(result.error),
                      Where(topic, ref.index, ref.t_ns) + ": " + result.message);
    return false;
  }
  *out = std::move(result.image);
  return true;
}

bool RosbagSource::CheckSize(const ImageRef& ref, const cv::Mat& image, int width, int height,
                             const char* expected) {
  if (width <= 0 || height <= 0 || (image.cols == width && image.rows == height)) return true;
  diagnostics_.Warn("wrong_image_size", Where(ref.msg.getTopic(), ref.index, ref.t_ns) + ": " +
                                            std::to_string(image.cols) + "x" +
                                            std::to_string(image.rows) + ", expected " +
                                            std::to_string(width) + "x" + std::to_string(height) +
                                            " (" + expected + "), frame skipped");
  return false;
}

std::optional<Measurement> RosbagSource::Next() {
  const ImageTarget intensity = options_.colour ? ImageTarget::kColour : ImageTarget::kGrey;
  while (next_ < items_.size()) {
    const Item& item = items_[next_++];
    if (item.module < 0) return Measurement(imu_[item.a]);

    const auto mi = static_cast<std::size_t>(item.module);
    const ModuleCalib& m = rig_.modules[mi];
    const ImageRef& main = main_refs_[mi][item.a];
    CameraFrame frame;
    frame.module = item.module;
    frame.t_ns = item.t_ns;
    if (!Decode(main, intensity, &frame.image) ||
        !CheckSize(main, frame.image, m.cam0.width, m.cam0.height, "rig cam0 intrinsics")) {
      continue;
    }
    if (item.b != kNone) {
      const ImageRef& partner = partner_refs_[mi][item.b];
      if (m.type == ModuleType::kStereo) {
        const int w = m.cam1 ? m.cam1->width : 0;
        const int h = m.cam1 ? m.cam1->height : 0;
        if (!Decode(partner, intensity, &frame.image_right) ||
            !CheckSize(partner, frame.image_right, w, h, "rig cam1 intrinsics")) {
          continue;
        }
      } else {
        if (!Decode(partner, ImageTarget::kDepth, &frame.depth) ||
            !CheckSize(partner, frame.depth, frame.image.cols, frame.image.rows,
                       "the size of its colour image")) {
          continue;
        }
      }
    }
    return Measurement(std::move(frame));
  }
  return std::nullopt;
}

}  // namespace

std::unique_ptr<MeasurementSource> OpenRosbagDataset(const std::string& bag_path,
                                                     const RigConfig& rig,
                                                     const RosbagReaderOptions& options) {
  return std::make_unique<RosbagSource>(bag_path, rig, options);
}

}  // namespace vinsm
