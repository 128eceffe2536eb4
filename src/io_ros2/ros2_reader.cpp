// The one bag reader: OpenRos2Dataset / ReadRos2Poses (and, through ros1_reader.cpp,
// OpenRosbagDataset / ReadRosbagPoses) over the storage layer of storage.h, with the message
// decoders chosen by the bag's serialization: CDR (cdr.h) for ROS 2 bags, ROS 1 (ros1_msg.h) for
// ROS 1 bags.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <tuple>
#include <utility>

#include "storage.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/image_decode.h"
#include "vinsm/io/stamp_match.h"
#include "vinsm/io_ros2/cdr.h"
#include "vinsm/io_ros2/ros1_msg.h"
#include "vinsm/io_ros2/ros2_bag.h"

namespace vinsm {
namespace {

using ros2_detail::Bag;
using ros2_detail::MessageRef;
using ros2_detail::MessageView;
using ros2_detail::TopicDecl;

// Type names, type checks and decoders of one serialization: CDR (ROS 2) or ROS 1.
class Codec {
 public:
  explicit Codec(const Bag& bag) : ros1_(bag.storage() == "ros1") {}
  bool ros1() const { return ros1_; }

  const char* imu() const { return ros1_ ? ros1::kImuType : "sensor_msgs/msg/Imu"; }
  const char* image() const { return ros1_ ? ros1::kImageType : "sensor_msgs/msg/Image"; }
  const char* compressed() const {
    return ros1_ ? ros1::kCompressedImageType : "sensor_msgs/msg/CompressedImage";
  }
  const std::vector<std::string>& pose_types() const {
    return ros1_ ? ros1::PoseTypes() : cdr::PoseTypes();
  }
  const char* pose_types_text() const {
    return ros1_ ? "geometry_msgs/PoseStamped, PoseWithCovarianceStamped, TransformStamped or "
                   "nav_msgs/Odometry"
                 : "geometry_msgs/msg/PoseStamped, PoseWithCovarianceStamped, TransformStamped "
                   "or nav_msgs/msg/Odometry";
  }

  /// ROS 2: the type in either spelling (cdr::SameType). ROS 1: the name and the md5sum of its
  /// definition, as librosbag's MessageInstance::instantiate checks them.
  bool Is(const TopicDecl& decl, const std::string& type) const {
    return ros1_ ? decl.type == type && decl.md5sum == ros1::Md5Sum(type)
                 : cdr::SameType(decl.type, type);
  }
  std::string Describe(const TopicDecl& decl) const {
    return ros1_ ? decl.type + " (md5 " + decl.md5sum + ")" : decl.type;
  }

  /// The header of an image when indexing (ROS 1: the stamp only, as librosbag-based vinsm read
  /// it; a frame_id damaged past it is a "bad_message" when the image is delivered).
  cdr::Header IndexHeader(const std::uint8_t* data, std::size_t size) const {
    return ros1_ ? ros1::DecodeStamp(data, size) : cdr::DecodeHeader(data, size);
  }
  cdr::ImuMsg Imu(const std::uint8_t* data, std::size_t size) const {
    return ros1_ ? ros1::DecodeImu(data, size) : cdr::DecodeImu(data, size);
  }
  cdr::ImageMsg Image(const std::uint8_t* data, std::size_t size) const {
    return ros1_ ? ros1::DecodeImage(data, size) : cdr::DecodeImage(data, size);
  }
  cdr::CompressedImageMsg CompressedImage(const std::uint8_t* data, std::size_t size) const {
    return ros1_ ? ros1::DecodeCompressedImage(data, size) : cdr::DecodeCompressedImage(data, size);
  }
  cdr::PoseMsg Pose(const std::string& type, const std::uint8_t* data, std::size_t size) const {
    return ros1_ ? ros1::DecodePose(type, data, size) : cdr::DecodePose(type, data, size);
  }

 private:
  bool ros1_;
};

enum class Role { kImu, kImage, kImageRight, kDepth };

struct TopicRole {
  Role role = Role::kImu;
  int module = -1;
  std::string key;  // rig key naming it, for messages
};

struct ImageRef {
  MessageRef ref;
  const std::string* topic;
  std::int64_t t_ns;
  std::uint32_t index;  // 0-based on its topic, in bag order
  bool compressed;
};

struct Item {
  std::int64_t t_ns;
  int module;     // -1: IMU
  std::size_t a;  // IMU sample, or main image ref
  std::size_t b;  // right / depth image ref, or kNoMatch
};

// Header stamp in ns; false (with the reason in *why) when nanosec is out of range.
bool StampNs(const cdr::Stamp& s, std::int64_t* t_ns, std::string* why) {
  if (s.nanosec >= 1000000000u) {
    *why = "header stamp nanosec " + std::to_string(s.nanosec) + " >= 1e9";
    return false;
  }
  if (s.sec < 0) {
    *why = "header stamp sec " + std::to_string(s.sec) + " < 0";
    return false;
  }
  *t_ns = std::int64_t{s.sec} * 1000000000 + s.nanosec;
  return true;
}

// For errors about absent topics: ROS 2 "a (T), b (T1|T2)" (declared types); ROS 1, as
// librosbag-based vinsm said it, "a (T, N messages)". "no topics" for an empty bag.
std::string DescribeTopics(Bag* bag, const Codec& codec) {
  std::string s;
  if (codec.ros1()) {
    for (const BagTopicInfo& t : bag->Info().topics) {
      s += (s.empty() ? "" : ", ") + t.name + " (" + t.type + ", " + std::to_string(t.count) +
           " messages)";
    }
  } else {
    for (const auto& [name, decls] : bag->Declared()) {
      s += (s.empty() ? "" : ", ") + name + " (";
      for (std::size_t i = 0; i < decls.size(); ++i) s += (i ? "|" : "") + decls[i].type;
      s += ")";
    }
  }
  return s.empty() ? "no topics" : s;
}

class Ros2Source : public MeasurementSource {
 public:
  Ros2Source(const std::string& path, const RigConfig& rig, const Ros2ReaderOptions& options,
             const char* options_name)
      : path_(path),
        rig_(rig),
        options_(options),
        options_name_(options_name),
        bag_(path, options),
        codec_(bag_) {
    CheckOptions();
    AssignRoles();
    Index();
    CheckDeclared();
    SortAll();
    BuildItems();
  }

  std::optional<Measurement> Next() override;
  std::size_t SizeHint() const override { return items_.size(); }

 private:
  void CheckOptions() const {
    const auto check = [&](double v, const char* name) {
      if (!std::isfinite(v) || v < 0.0) {
        throw Error(std::string(options_name_) + "." + name +
                    ": expected a finite value >= 0, got " + std::to_string(v));
      }
    };
    check(options_.stereo_tolerance_s, "stereo_tolerance_s");
    check(options_.depth_tolerance_s, "depth_tolerance_s");
  }

  void AssignRoles() {
    const std::string where = rig_.source.empty() ? std::string("rig") : rig_.source;
    const auto add = [&](const std::string& topic, Role role, int module, const std::string& key) {
      if (topic.empty()) {
        throw Error(where + ": " + key + " is empty: reading a bag needs the topic (" + path_ +
                    ")");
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

  // Throws unless `decl` fits the role of `topic` and is CDR (ROS 2 bags).
  void CheckType(const std::string& topic, const TopicRole& role, const TopicDecl& decl) const {
    ros2_detail::RequireCdr(bag_, topic, decl);
    const bool ok = role.role == Role::kImu
                        ? codec_.Is(decl, codec_.imu())
                        : codec_.Is(decl, codec_.image()) || codec_.Is(decl, codec_.compressed());
    if (!ok) {
      throw Error(path_ + ": topic '" + topic + "' (" + role.key + ") has type " +
                  codec_.Describe(decl) + ", expected " +
                  (role.role == Role::kImu
                       ? std::string(codec_.imu())
                       : std::string(codec_.image()) + " or " + codec_.compressed()));
    }
  }

  std::string Where(const std::string& topic, std::uint32_t index, std::int64_t t_ns) const {
    return path_ + ": topic " + topic + " message #" + std::to_string(index) + " (stamp " +
           std::to_string(t_ns) + " ns)";
  }

  void Index() {
    std::set<std::string> topics;
    for (const auto& [topic, role] : roles_) topics.insert(topic);
    std::map<std::string, std::uint32_t> counters;
    std::set<const TopicDecl*> checked;
    bag_.Scan(
        &topics,
        [&](const MessageView& m) {
          const auto role_it = roles_.find(*m.topic);
          const std::string& topic = role_it->first;  // stable key, outlives the view
          const TopicRole& role = role_it->second;
          if (checked.insert(m.decl).second) CheckType(topic, role, *m.decl);
          const std::uint32_t index = counters[topic]++;
          const auto at = [&] {
            return path_ + ": topic " + topic + " message #" + std::to_string(index);
          };
          std::int64_t t_ns = 0;
          cdr::ImuMsg imu;
          cdr::Header header;
          try {
            if (role.role == Role::kImu) {
              imu = codec_.Imu(m.data, m.size);
              header = imu.header;
            } else {
              header = codec_.IndexHeader(m.data, m.size);
            }
          } catch (const Error& e) {
            diagnostics_.Warn("bad_message", at() + ": cannot read (" + e.what() + ")");
            return;
          }
          std::string why;
          if (!StampNs(header.stamp, &t_ns, &why)) {
            diagnostics_.Warn("bad_stamp", at() + ": " + why + ", skipped");
            return;
          }
          if (t_ns == 0) {
            t_ns = m.log_time_ns;
            diagnostics_.Warn("zero_stamp", at() + ": header stamp is 0, using the receive time " +
                                                std::to_string(t_ns) + " ns");
          }
          if (role.role == Role::kImu) {
            ImuSample s;
            s.t_ns = t_ns;
            s.gyro = imu.angular_velocity;
            s.accel = imu.linear_acceleration;
            if (!s.gyro.allFinite() || !s.accel.allFinite()) {
              diagnostics_.Warn("non_finite",
                                Where(topic, index, t_ns) +
                                    ": non-finite angular_velocity or linear_acceleration");
              return;
            }
            imu_.push_back(s);
            imu_index_.push_back(index);
            return;
          }
          const bool compressed = codec_.Is(*m.decl, codec_.compressed());
          auto& refs = role.role == Role::kImage
                           ? main_refs_[static_cast<std::size_t>(role.module)]
                           : partner_refs_[static_cast<std::size_t>(role.module)];
          refs.push_back(ImageRef{m.ref, &topic, t_ns, index, compressed});
        },
        &diagnostics_);
  }

  // Rig topics declared without messages are checked too; absent ones are warned.
  void CheckDeclared() {
    const auto declared = bag_.Declared();
    bool any = false;
    for (const auto& [topic, role] : roles_) {
      const auto it = declared.find(topic);
      if (it == declared.end()) {
        diagnostics_.Warn("missing_topic", path_ + ": rig topic '" + topic + "' (" + role.key +
                                               ") is not in the bag; its data is missing");
        continue;
      }
      any = true;
      for (const TopicDecl& d : it->second) CheckType(topic, role, d);
    }
    if (!any) {
      std::string wanted;
      for (const auto& [topic, role] : roles_) wanted += (wanted.empty() ? "" : ", ") + topic;
      throw Error(path_ + ": none of the rig's topics (" + wanted + ") is in the bag; it has " +
                  DescribeTopics(&bag_, codec_));
    }
  }

  void SortAll() {
    std::vector<std::size_t> order(imu_.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t x, std::size_t y) { return imu_[x].t_ns < imu_[y].t_ns; });
    std::vector<ImuSample> sorted;
    sorted.reserve(imu_.size());
    for (const std::size_t i : order) {
      if (!sorted.empty() && sorted.back().t_ns == imu_[i].t_ns) {
        diagnostics_.Warn("duplicate_stamp", Where(rig_.imu.topic, imu_index_[i], imu_[i].t_ns) +
                                                 ": same stamp as an earlier message, skipped");
        continue;
      }
      sorted.push_back(imu_[i]);
    }
    imu_ = std::move(sorted);
    for (std::size_t i = 0; i < rig_.modules.size(); ++i) {
      SortUnique(&main_refs_[i]);
      SortUnique(&partner_refs_[i]);
    }
  }

  void SortUnique(std::vector<ImageRef>* refs) {
    std::stable_sort(refs->begin(), refs->end(),
                     [](const ImageRef& x, const ImageRef& y) { return x.t_ns < y.t_ns; });
    std::vector<ImageRef> unique;
    unique.reserve(refs->size());
    for (const ImageRef& r : *refs) {
      if (!unique.empty() && unique.back().t_ns == r.t_ns) {
        diagnostics_.Warn("duplicate_stamp", Where(*r.topic, r.index, r.t_ns) +
                                                 ": same stamp as message #" +
                                                 std::to_string(unique.back().index) + ", skipped");
        continue;
      }
      unique.push_back(r);
    }
    *refs = std::move(unique);
  }

  void BuildItems() {
    for (std::size_t i = 0; i < imu_.size(); ++i) items_.push_back({imu_[i].t_ns, -1, i, kNoMatch});
    for (std::size_t mi = 0; mi < rig_.modules.size(); ++mi) {
      const ModuleCalib& m = rig_.modules[mi];
      const auto& main = main_refs_[mi];
      const int module = static_cast<int>(mi);
      if (m.type == ModuleType::kMono) {
        for (std::size_t k = 0; k < main.size(); ++k)
          items_.push_back({main[k].t_ns, module, k, kNoMatch});
        continue;
      }
      const bool stereo = m.type == ModuleType::kStereo;
      const auto& partner = partner_refs_[mi];
      const std::string& partner_topic = stereo ? m.image_topic_right : m.depth_topic;
      const char* kind = stereo ? "unmatched_stereo" : "unmatched_depth";
      const double tol_s = stereo ? options_.stereo_tolerance_s : options_.depth_tolerance_s;
      const std::string tol = std::to_string(tol_s) + " s";
      const auto stamps = [](const std::vector<ImageRef>& refs) {
        std::vector<std::int64_t> t(refs.size());
        for (std::size_t i = 0; i < refs.size(); ++i) t[i] = refs[i].t_ns;
        return t;
      };
      const std::vector<std::size_t> match =
          MatchNearestStamps(stamps(main), stamps(partner), SecToNs(tol_s));
      std::vector<bool> used(partner.size(), false);
      for (std::size_t k = 0; k < main.size(); ++k) {
        if (match[k] == kNoMatch) {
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

  bool Decode(const ImageRef& ref, ImageTarget target, cv::Mat* out) {
    ImageDecodeResult result;
    try {
      bag_.Read(ref.ref, &raw_);
      if (ref.compressed) {
        const cdr::CompressedImageMsg m = codec_.CompressedImage(raw_.data(), raw_.size());
        result = DecodeCompressedImage(m.format, m.data, m.size, target);
      } else {
        const cdr::ImageMsg m = codec_.Image(raw_.data(), raw_.size());
        result = vinsm::DecodeImage(m.encoding, m.width, m.height, m.step, m.is_bigendian, m.data,
                                    m.size, target);
      }
    } catch (const Error& e) {
      diagnostics_.Warn("bad_message", Where(*ref.topic, ref.index, ref.t_ns) + ": cannot read (" +
                                           e.what() + ")");
      return false;
    }
    if (!result.ok()) {
      diagnostics_.Warn(DecodeErrorKind(result.error),
                        Where(*ref.topic, ref.index, ref.t_ns) + ": " + result.message);
      return false;
    }
    *out = std::move(result.image);
    return true;
  }

  bool CheckSize(const ImageRef& ref, const cv::Mat& image, int width, int height,
                 const char* expected) {
    if (width <= 0 || height <= 0 || (image.cols == width && image.rows == height)) return true;
    diagnostics_.Warn("wrong_image_size",
                      Where(*ref.topic, ref.index, ref.t_ns) + ": " + std::to_string(image.cols) +
                          "x" + std::to_string(image.rows) + ", expected " + std::to_string(width) +
                          "x" + std::to_string(height) + " (" + expected + "), frame skipped");
    return false;
  }

  std::string path_;
  RigConfig rig_;
  Ros2ReaderOptions options_;
  const char* options_name_;  // for errors: "Ros2ReaderOptions" or "RosbagReaderOptions"
  Bag bag_;
  Codec codec_;
  std::map<std::string, TopicRole> roles_;
  std::vector<ImuSample> imu_;
  std::vector<std::uint32_t> imu_index_;
  std::vector<std::vector<ImageRef>> main_refs_;
  std::vector<std::vector<ImageRef>> partner_refs_;
  std::vector<Item> items_;
  std::size_t next_ = 0;
  std::vector<std::uint8_t> raw_;  // reused: delivering a frame does not allocate its buffer
};

std::optional<Measurement> Ros2Source::Next() {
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
    if (item.b != kNoMatch) {
      const ImageRef& partner = partner_refs_[mi][item.b];
      if (m.type == ModuleType::kStereo) {
        const int w = m.cam1 ? m.cam1->width : 0;
        const int h = m.cam1 ? m.cam1->height : 0;
        if (!Decode(partner, intensity, &frame.image_right) ||
            !CheckSize(partner, frame.image_right, w, h, "rig cam1 intrinsics")) {
          continue;
        }
      } else if (!Decode(partner, ImageTarget::kDepth, &frame.depth) ||
                 !CheckSize(partner, frame.depth, frame.image.cols, frame.image.rows,
                            "the size of its colour image")) {
        continue;
      }
    }
    return Measurement(std::move(frame));
  }
  return std::nullopt;
}

struct RawPose {
  std::int64_t t_ns = 0;
  double t = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  std::uint32_t index = 0;
};

}  // namespace

namespace ros2_detail {

std::unique_ptr<MeasurementSource> OpenBagSource(const std::string& path, const RigConfig& rig,
                                                 const Ros2ReaderOptions& options,
                                                 const char* options_name) {
  return std::make_unique<Ros2Source>(path, rig, options, options_name);
}

Trajectory ReadBagPoses(const std::string& path, const std::string& topic, Diagnostics* diag) {
  Bag bag(path, Ros2ReaderOptions{});
  const Codec codec(bag);
  const auto warn = [&](const char* kind, std::uint32_t index, std::int64_t t_ns,
                        const std::string& what) {
    if (diag == nullptr) return;
    diag->Warn(kind, path + ": topic " + topic + " message #" + std::to_string(index) + " (stamp " +
                         std::to_string(t_ns) + " ns): " + what);
  };
  const auto check = [&](const TopicDecl& d) {
    ros2_detail::RequireCdr(bag, topic, d);
    const auto& types = codec.pose_types();
    if (std::none_of(types.begin(), types.end(),
                     [&](const std::string& t) { return codec.Is(d, t); })) {
      throw Error(path + ": topic '" + topic + "' has type " + codec.Describe(d) + ", expected " +
                  codec.pose_types_text());
    }
  };
  std::vector<RawPose> raw;
  std::uint32_t index = 0;
  std::set<const TopicDecl*> checked;
  const std::set<std::string> topics{topic};
  bag.Scan(
      &topics,
      [&](const MessageView& m) {
        if (checked.insert(m.decl).second) check(*m.decl);
        RawPose r;
        r.index = index++;
        cdr::PoseMsg pose;
        try {
          pose = codec.Pose(m.decl->type, m.data, m.size);
        } catch (const Error& e) {
          warn("bad_message", r.index, 0, std::string("cannot deserialize (") + e.what() + ")");
          return;
        }
        std::string why;
        if (!StampNs(pose.header.stamp, &r.t_ns, &why)) {
          warn("bad_stamp", r.index, 0, why + ", skipped");
          return;
        }
        r.t = static_cast<double>(pose.header.stamp.sec) +
              static_cast<double>(pose.header.stamp.nanosec) / 1e9;
        r.p = pose.position;
        r.q = pose.orientation;
        if (!r.p.allFinite() || !r.q.coeffs().allFinite()) {
          warn("non_finite", r.index, r.t_ns, "non-finite position or orientation, skipped");
          return;
        }
        if (r.q.norm() < 1e-9) {
          warn("bad_quaternion", r.index, r.t_ns, "zero quaternion, skipped");
          return;
        }
        raw.push_back(r);
      },
      diag);
  const auto declared = bag.Declared();
  const auto it = declared.find(topic);
  if (it == declared.end()) {
    throw Error(path + ": topic '" + topic + "' is not in the bag; it has " +
                DescribeTopics(&bag, codec));
  }
  for (const TopicDecl& d : it->second) check(d);
  std::stable_sort(raw.begin(), raw.end(),
                   [](const RawPose& a, const RawPose& b) { return a.t_ns < b.t_ns; });
  Trajectory trajectory;
  trajectory.reserve(raw.size());
  std::int64_t last_ns = 0;
  for (const RawPose& r : raw) {
    if (!trajectory.empty() && r.t_ns == last_ns) {
      warn("duplicate_stamp", r.index, r.t_ns, "same stamp as an earlier pose, skipped");
      continue;
    }
    last_ns = r.t_ns;
    trajectory.push_back({r.t, Pose3(r.q, r.p)});
  }
  return trajectory;
}

}  // namespace ros2_detail

bool IsRos2Bag(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path p(path);
  if (fs::is_regular_file(p, ec)) return p.extension() == ".mcap" || p.extension() == ".db3";
  if (!fs::is_directory(p, ec)) return false;
  if (fs::exists(p / "metadata.yaml", ec)) {
    std::ifstream in(p / "metadata.yaml");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("rosbag2_bagfile_information:", 0) == 0) return true;
    }
  }
  for (const auto& e : fs::directory_iterator(p, ec)) {
    if (e.path().extension() == ".mcap" || e.path().extension() == ".db3") return true;
  }
  return false;
}

BagInfo ReadRos2BagInfo(const std::string& path, const Ros2ReaderOptions& options) {
  Bag bag(path, options);
  return bag.Info();
}

std::unique_ptr<MeasurementSource> OpenRos2Dataset(const std::string& path, const RigConfig& rig,
                                                   const Ros2ReaderOptions& options) {
  return ros2_detail::OpenBagSource(path, rig, options, "Ros2ReaderOptions");
}

std::map<std::string, std::string> ReadRos2BagMetadata(const std::string& path) {
  Bag bag(path, Ros2ReaderOptions{});
  return bag.Metadata();
}

Trajectory ReadRos2Poses(const std::string& path, const std::string& topic, Diagnostics* diag) {
  return ros2_detail::ReadBagPoses(path, topic, diag);
}

}  // namespace vinsm
