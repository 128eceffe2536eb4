#include "vinsm/io_ros2/cdr.h"

#include <cstring>
#include <utility>

#include "message_layout.h"
#include "vinsm/core/error.h"

namespace vinsm::cdr {
namespace {

constexpr std::size_t kEncapsulation = 4;

// Bounds-checked XCDR1 reader over one serialized message.
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {
    if (size < kEncapsulation) throw Error("CDR: " + std::to_string(size) + " bytes, no header");
    if (data[0] != 0 || data[1] > 1) {
      throw Error("CDR: encapsulation " + std::to_string(data[0]) + "," + std::to_string(data[1]) +
                  " is not plain CDR (XCDR1 big or little endian)");
    }
    little_ = data[1] == 1;
    pos_ = kEncapsulation;
  }

  template <class T>
  T Get(const char* field) {
    Align(sizeof(T));
    Need(sizeof(T), field);
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, data_ + pos_, sizeof(T));
    if (little_ != HostLittle()) {
      for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
    }
    pos_ += sizeof(T);
    T v;
    std::memcpy(&v, bytes, sizeof(T));
    return v;
  }

  std::string String(const char* field) {
    const auto n = Get<std::uint32_t>(field);
    if (n == 0) return {};  // some writers emit length 0 for an empty string
    Need(n, field);
    if (data_[pos_ + n - 1] != 0) throw Error(std::string("CDR: ") + field + " lacks its NUL");
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n - 1);
    pos_ += n;
    return s;
  }

  // A uint8[] sequence, returned as a view into the buffer.
  void Bytes(const char* field, const std::uint8_t** out, std::size_t* size) {
    const auto n = Get<std::uint32_t>(field);
    Need(n, field);
    *out = data_ + pos_;
    *size = n;
    pos_ += n;
  }

  void SkipDoubles(std::size_t count, const char* field) {
    Align(sizeof(double));
    Need(count * sizeof(double), field);
    pos_ += count * sizeof(double);
  }

  Header ReadHeader() {
    Header h;
    h.stamp.sec = Get<std::int32_t>("header.stamp.sec");
    h.stamp.nanosec = Get<std::uint32_t>("header.stamp.nanosec");
    h.frame_id = String("header.frame_id");
    return h;
  }

 private:
  static bool HostLittle() {
    const std::uint16_t one = 1;
    unsigned char b;
    std::memcpy(&b, &one, 1);
    return b == 1;
  }
  void Align(std::size_t n) {
    const std::size_t rel = pos_ - kEncapsulation;
    const std::size_t pad = (n - rel % n) % n;
    Need(pad, "padding");
    pos_ += pad;
  }
  void Need(std::size_t n, const char* field) const {
    if (n > size_ - pos_) {
      throw Error(std::string("CDR: ") + field + " runs past the end of the " +
                  std::to_string(size_) + "-byte message");
    }
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  bool little_ = true;
};

// Little-endian XCDR1 writer (x86 and ARM hosts are little endian, as the check below asserts).
class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>* out) : out_(out) {
    const std::uint16_t one = 1;
    unsigned char b;
    std::memcpy(&b, &one, 1);
    if (b != 1) throw Error("CDR writer: big-endian hosts are not supported");
    out_->assign({0, 1, 0, 0});
  }
  template <class T>
  void Put(T v) {
    while ((out_->size() - kEncapsulation) % sizeof(T) != 0) out_->push_back(0);
    const std::size_t old = out_->size();
    out_->resize(old + sizeof(T));
    std::memcpy(out_->data() + old, &v, sizeof(T));
  }
  void String(const std::string& s) {
    Put(static_cast<std::uint32_t>(s.size() + 1));
    out_->insert(out_->end(), s.begin(), s.end());
    out_->push_back(0);
  }
  void Bytes(const std::uint8_t* data, std::size_t size) {
    Put(static_cast<std::uint32_t>(size));
    out_->insert(out_->end(), data, data + size);
  }
  void Header(const cdr::Header& h) {
    Put(h.stamp.sec);
    Put(h.stamp.nanosec);
    String(h.frame_id);
  }
  void Vector3(const Eigen::Vector3d& v) {
    Put(v.x());
    Put(v.y());
    Put(v.z());
  }
  void Quaternion(const Eigen::Quaterniond& q) {
    Put(q.x());
    Put(q.y());
    Put(q.z());
    Put(q.w());
  }
  void Zeros(int n) {
    for (int i = 0; i < n; ++i) Put(0.0);
  }

 private:
  std::vector<std::uint8_t>* out_;
};

bool TypeIs(const std::string& type, const char* pkg, const char* name) {
  return SameType(type, std::string(pkg) + "/msg/" + name);
}

}  // namespace

bool SameType(const std::string& type, const std::string& expected) {
  if (type == expected) return true;
  const auto slash = expected.find("/msg/");
  return slash != std::string::npos &&
         type == expected.substr(0, slash) + "/" + expected.substr(slash + 5);
}

const std::vector<std::string>& PoseTypes() {
  static const std::vector<std::string> kTypes = {
      "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped",
      "geometry_msgs/msg/TransformStamped", "nav_msgs/msg/Odometry"};
  return kTypes;
}

Header DecodeHeader(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return r.ReadHeader();
}

ImuMsg DecodeImu(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return msg_layout::ReadImu(r);
}

ImageMsg DecodeImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return msg_layout::ReadImage(r);
}

CompressedImageMsg DecodeCompressedImage(const std::uint8_t* data, std::size_t size) {
  Reader r(data, size);
  return msg_layout::ReadCompressedImage(r);
}

PoseMsg DecodePose(const std::string& type, const std::uint8_t* data, std::size_t size) {
  using msg_layout::PoseLayout;
  PoseLayout layout;
  if (TypeIs(type, "geometry_msgs", "PoseStamped") ||
      TypeIs(type, "geometry_msgs", "PoseWithCovarianceStamped")) {
    layout = PoseLayout::kPose;
  } else if (TypeIs(type, "nav_msgs", "Odometry")) {
    layout = PoseLayout::kOdometry;
  } else if (TypeIs(type, "geometry_msgs", "TransformStamped")) {
    layout = PoseLayout::kTransform;
  } else {
    throw Error("CDR: " + type + " is not a pose type");
  }
  Reader r(data, size);
  return msg_layout::ReadPose(r, layout);
}

void EncodeImu(const ImuMsg& m, std::vector<std::uint8_t>* out) {
  Writer w(out);
  w.Header(m.header);
  w.Quaternion(m.orientation);
  w.Put(-1.0);  // orientation_covariance[0] = -1: orientation not estimated (REP 145)
  w.Zeros(8);
  w.Vector3(m.angular_velocity);
  w.Zeros(9);
  w.Vector3(m.linear_acceleration);
  w.Zeros(9);
}

void EncodeImage(const ImageMsg& m, std::vector<std::uint8_t>* out) {
  Writer w(out);
  w.Header(m.header);
  w.Put(m.height);
  w.Put(m.width);
  w.String(m.encoding);
  w.Put(static_cast<std::uint8_t>(m.is_bigendian ? 1 : 0));
  w.Put(m.step);
  w.Bytes(m.data, m.size);
}

void EncodeCompressedImage(const CompressedImageMsg& m, std::vector<std::uint8_t>* out) {
  Writer w(out);
  w.Header(m.header);
  w.String(m.format);
  w.Bytes(m.data, m.size);
}

void EncodePoseStamped(const PoseMsg& m, std::vector<std::uint8_t>* out) {
  Writer w(out);
  w.Header(m.header);
  w.Vector3(m.position);
  w.Quaternion(m.orientation);
}

void EncodeOdometry(const PoseMsg& m, const std::string& child_frame_id,
                    const Eigen::Vector3d& twist_linear, std::vector<std::uint8_t>* out) {
  Writer w(out);
  w.Header(m.header);
  w.String(child_frame_id);
  w.Vector3(m.position);
  w.Quaternion(m.orientation);
  w.Zeros(36);  // pose covariance unknown
  w.Vector3(twist_linear);
  w.Vector3(Eigen::Vector3d::Zero());  // angular velocity not known here
  w.Zeros(36);
}

}  // namespace vinsm::cdr
