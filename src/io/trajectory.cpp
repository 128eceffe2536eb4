#include "vinsm/io/trajectory.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string_view>

#include <fmt/format.h>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

constexpr const char* kBadLine = "trajectory_bad_line";
constexpr const char* kUnsorted = "trajectory_unsorted";

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

/// A text file read line by line through one reused 64 KiB buffer: no whole-file copy, so a
/// large ground truth costs no page faults beyond the output trajectory itself.
class LineFile {
 public:
  explicit LineFile(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw Error(path + ": cannot open trajectory file");
  }

  const std::string& path() const { return path_; }

  /// Number of lines (an upper bound on the poses, for an exact reserve); rewinds the file.
  std::size_t CountLines() {
    std::size_t lines = 1;
    ForEachRawLine([&lines](std::size_t, std::string_view) { ++lines; });
    return lines;
  }

  /// Calls fn(line_number, trimmed_line) for every non-empty line that is not a '#' comment.
  template <typename Fn>
  void ForEachContentLine(Fn&& fn) {
    ForEachRawLine([&fn](std::size_t line_number, std::string_view raw) {
      const std::string_view line = Trim(raw);
      if (!line.empty() && line.front() != '#') fn(line_number, line);
    });
  }

 private:
  template <typename Fn>
  void ForEachRawLine(Fn&& fn) {
    constexpr std::size_t kChunk = std::size_t{1} << 16;
    buffer_.resize(kChunk);
    carry_.clear();
    in_.clear();
    in_.seekg(0);
    std::size_t line_number = 0;
    while (in_) {
      in_.read(buffer_.data(), static_cast<std::streamsize>(kChunk));
      const auto got = static_cast<std::size_t>(in_.gcount());
      if (got == 0) break;
      const std::string_view chunk(buffer_.data(), got);
      std::size_t start = 0;
      while (true) {
        const std::size_t nl = chunk.find('\n', start);
        if (nl == std::string_view::npos) {
          carry_.append(chunk.substr(start));  // a line continued in the next chunk
          break;
        }
        const std::string_view piece = chunk.substr(start, nl - start);
        if (carry_.empty()) {
          fn(++line_number, piece);
        } else {
          carry_.append(piece);
          fn(++line_number, std::string_view(carry_));
          carry_.clear();
        }
        start = nl + 1;
      }
    }
    if (in_.bad()) throw Error(path_ + ": read error");
    if (!carry_.empty()) fn(++line_number, std::string_view(carry_));
  }

  std::string path_;
  std::ifstream in_;
  std::string buffer_;
  std::string carry_;
};

/// Strict number parse: the whole token must be a finite number.
bool ParseDouble(std::string_view token, double* value) {
  token = Trim(token);
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* last = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), last, *value);
  return ec == std::errc() && ptr == last && std::isfinite(*value);
}

bool ParseInt64(std::string_view token, std::int64_t* value) {
  token = Trim(token);
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* last = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), last, *value);
  return ec == std::errc() && ptr == last;
}

/// Splits on runs of whitespace (sep == 0) or on a single separator character; returns the number
/// of fields, storing at most out.size() of them.
template <std::size_t N>
std::size_t Split(std::string_view line, char sep, std::array<std::string_view, N>* out) {
  std::size_t count = 0;
  if (sep == 0) {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && IsSpace(line[i])) ++i;
      if (i >= line.size()) break;
      const std::size_t start = i;
      while (i < line.size() && !IsSpace(line[i])) ++i;
      if (count < N) (*out)[count] = line.substr(start, i - start);
      ++count;
    }
    return count;
  }
  std::size_t start = 0;
  while (true) {
    const std::size_t pos = line.find(sep, start);
    const std::size_t stop = pos == std::string_view::npos ? line.size() : pos;
    if (count < N) (*out)[count] = line.substr(start, stop - start);
    ++count;
    if (pos == std::string_view::npos) break;
    start = pos + 1;
  }
  return count;
}

void WarnLine(Diagnostics* diag, const std::string& path, std::size_t line,
              const std::string& what) {
  if (diag != nullptr) diag->Warn(kBadLine, fmt::format("{}:{}: {}", path, line, what));
}

/// Quaternion from components; false for a (near-)zero norm. The components are scaled by the
/// largest one first: squaring finite values such as 1e200 overflows to inf (and 1e-200
/// underflows to 0), which would give a zero or NaN quaternion.
bool MakeQuaternion(double w, double x, double y, double z, Eigen::Quaterniond* q) {
  const double scale = std::max({std::abs(w), std::abs(x), std::abs(y), std::abs(z)});
  if (!(scale > 0.0)) return false;
  const Eigen::Vector4d v = Eigen::Vector4d(w, x, y, z) / scale;
  if (!(scale * v.norm() > 1e-9)) return false;
  const Eigen::Vector4d u = v.normalized();
  *q = Eigen::Quaterniond(u[0], u[1], u[2], u[3]);
  return true;
}

void Append(Trajectory* trajectory, double t, const Pose3& pose, const std::string& path,
            std::size_t line, Diagnostics* diag) {
  if (!trajectory->empty() && t <= trajectory->back().t && diag != nullptr) {
    diag->Warn(kUnsorted, fmt::format("{}:{}: stamp {:.9f} not after previous stamp {:.9f}", path,
                                      line, t, trajectory->back().t));
  }
  trajectory->push_back(StampedPose{t, pose});
}

Trajectory ParseTum(LineFile& file, Diagnostics* diag) {
  const std::string& path = file.path();
  Trajectory trajectory;
  trajectory.reserve(file.CountLines());
  std::array<std::string_view, 8> fields;
  file.ForEachContentLine([&](std::size_t line_number, std::string_view line) {
    const std::size_t n = Split(line, 0, &fields);
    if (n != 8) {
      WarnLine(diag, path, line_number,
               fmt::format("expected 8 numbers 't x y z qx qy qz qw', got {} fields", n));
      return;
    }
    std::array<double, 8> v{};
    for (std::size_t i = 0; i < 8; ++i) {
      if (!ParseDouble(fields[i], &v[i])) {
        WarnLine(diag, path, line_number,
                 fmt::format("field {} '{}' is not a finite number", i + 1, fields[i]));
        return;
      }
    }
    Eigen::Quaterniond q;
    if (!MakeQuaternion(v[7], v[4], v[5], v[6], &q)) {
      WarnLine(diag, path, line_number, "quaternion has zero norm");
      return;
    }
    Append(&trajectory, v[0], Pose3(q, Eigen::Vector3d(v[1], v[2], v[3])), path, line_number, diag);
  });
  return trajectory;
}

Trajectory ParseEuroc(LineFile& file, Diagnostics* diag) {
  const std::string& path = file.path();
  Trajectory trajectory;
  trajectory.reserve(file.CountLines());
  std::array<std::string_view, 8> fields;
  bool first_content_line = true;
  file.ForEachContentLine([&](std::size_t line_number, std::string_view line) {
    const bool is_first = first_content_line;
    first_content_line = false;
    const std::size_t n = Split(line, ',', &fields);
    std::int64_t t_ns = 0;
    if (!ParseInt64(fields[0], &t_ns)) {
      // A header without '#' (e.g. "timestamp,p_x,...") is accepted on the first line only.
      if (is_first && n >= 8) return;
      WarnLine(diag, path, line_number,
               fmt::format("first field '{}' is not an integer nanosecond stamp", Trim(fields[0])));
      return;
    }
    if (n < 8) {
      WarnLine(diag, path, line_number,
               fmt::format("expected at least 8 fields 't_ns,px,py,pz,qw,qx,qy,qz', got {}", n));
      return;
    }
    std::array<double, 7> v{};
    for (std::size_t i = 0; i < 7; ++i) {
      if (!ParseDouble(fields[i + 1], &v[i])) {
        WarnLine(diag, path, line_number,
                 fmt::format("field {} '{}' is not a finite number", i + 2, Trim(fields[i + 1])));
        return;
      }
    }
    Eigen::Quaterniond q;
    if (!MakeQuaternion(v[3], v[4], v[5], v[6], &q)) {
      WarnLine(diag, path, line_number, "quaternion has zero norm");
      return;
    }
    // Division (not multiplication by 1e-9) reproduces evo's stamps bit for bit.
    const double t = static_cast<double>(t_ns) / 1e9;
    Append(&trajectory, t, Pose3(q, Eigen::Vector3d(v[0], v[1], v[2])), path, line_number, diag);
  });
  return trajectory;
}

/// Parses KITTI rows; `stamps` (if not null) gives the stamp of pose line k, else t = k.
Trajectory ParseKitti(LineFile& file, const std::vector<double>* stamps, Diagnostics* diag) {
  const std::string& path = file.path();
  Trajectory trajectory;
  trajectory.reserve(file.CountLines());
  std::array<std::string_view, 12> fields;
  std::size_t pose_index = 0;
  file.ForEachContentLine([&](std::size_t line_number, std::string_view line) {
    const std::size_t index = pose_index++;
    const std::size_t n = Split(line, 0, &fields);
    if (n != 12) {
      WarnLine(diag, path, line_number,
               fmt::format("expected 12 numbers (3x4 row-major pose), got {} fields", n));
      return;
    }
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    for (std::size_t i = 0; i < 12; ++i) {
      double value = 0.0;
      if (!ParseDouble(fields[i], &value)) {
        WarnLine(diag, path, line_number,
                 fmt::format("field {} '{}' is not a finite number", i + 1, fields[i]));
        return;
      }
      T(static_cast<Eigen::Index>(i / 4), static_cast<Eigen::Index>(i % 4)) = value;
    }
    // Text files carry ~1e-6 precision; anything further off is not a rotation.
    if (!IsRotationMatrix(T.topLeftCorner<3, 3>(), 1e-4)) {
      WarnLine(diag, path, line_number, "3x3 block is not a rotation matrix");
      return;
    }
    double t = static_cast<double>(index);
    if (stamps != nullptr) {
      t = (*stamps)[index];
      if (!std::isfinite(t)) {
        WarnLine(diag, path, line_number, "its stamp in the times file is malformed");
        return;
      }
    }
    Append(&trajectory, t, Pose3::FromMatrix(T), path, line_number, diag);
  });
  return trajectory;
}

/// Seconds to nanoseconds without SecToNs's loss (t * 1e9 near 1.4e18 has 256 ns resolution):
/// the whole seconds and the exact fractional part are converted separately.
std::int64_t StampToNs(double t) {
  const double whole = std::floor(t);
  return static_cast<std::int64_t>(whole) * 1000000000 + SecToNs(t - whole);
}

std::size_t CountContentLines(LineFile& file) {
  std::size_t n = 0;
  file.ForEachContentLine([&n](std::size_t, std::string_view) { ++n; });
  return n;
}

}  // namespace

TrajectoryFormat ParseTrajectoryFormat(const std::string& name) {
  if (name == "tum") return TrajectoryFormat::kTum;
  if (name == "euroc") return TrajectoryFormat::kEuroc;
  if (name == "kitti") return TrajectoryFormat::kKitti;
  throw Error("unknown trajectory format '" + name + "': expected tum, euroc or kitti");
}

const char* TrajectoryFormatName(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::kTum:
      return "tum";
    case TrajectoryFormat::kEuroc:
      return "euroc";
    case TrajectoryFormat::kKitti:
      return "kitti";
  }
  return "unknown";
}

TrajectoryFormat GuessTrajectoryFormat(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".tum" || ext == ".txt") return TrajectoryFormat::kTum;
  if (ext == ".csv") return TrajectoryFormat::kEuroc;
  if (ext == ".kitti") return TrajectoryFormat::kKitti;
  throw Error(path + ": cannot tell the trajectory format from extension '" + ext +
              "' (expected .tum/.txt, .csv or .kitti); give the format explicitly");
}

Trajectory ReadTrajectory(const std::string& path, TrajectoryFormat format, Diagnostics* diag) {
  LineFile file(path);
  switch (format) {
    case TrajectoryFormat::kTum:
      return ParseTum(file, diag);
    case TrajectoryFormat::kEuroc:
      return ParseEuroc(file, diag);
    case TrajectoryFormat::kKitti:
      return ParseKitti(file, nullptr, diag);
  }
  throw Error(path + ": unsupported trajectory format");
}

Trajectory ReadKittiTrajectory(const std::string& poses_path, const std::string& times_path,
                               Diagnostics* diag) {
  LineFile poses(poses_path);
  LineFile times(times_path);
  std::vector<double> stamps;
  stamps.reserve(times.CountLines());
  times.ForEachContentLine([&](std::size_t line_number, std::string_view line) {
    double t = 0.0;
    if (!ParseDouble(line, &t)) {
      WarnLine(diag, times_path, line_number,
               fmt::format("'{}' is not a stamp in seconds; its pose is skipped", line));
      t = std::nan("");
    }
    stamps.push_back(t);
  });
  const std::size_t n_poses = CountContentLines(poses);
  if (n_poses != stamps.size()) {
    throw Error(fmt::format("{}: has {} stamps but {} has {} pose lines", times_path, stamps.size(),
                            poses_path, n_poses));
  }
  return ParseKitti(poses, &stamps, diag);
}

void WriteTrajectory(const std::string& path, const Trajectory& trajectory,
                     TrajectoryFormat format) {
  fmt::memory_buffer buf;
  if (format == TrajectoryFormat::kEuroc) {
    fmt::format_to(std::back_inserter(buf),
                   "#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w [],q_x [],q_y [],q_z []\n");
  }
  for (const StampedPose& s : trajectory) {
    const Eigen::Quaterniond& q = s.T_w_b.q;
    const Eigen::Vector3d& p = s.T_w_b.p;
    switch (format) {
      case TrajectoryFormat::kTum:
        fmt::format_to(std::back_inserter(buf),
                       "{:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", s.t, p.x(),
                       p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
        break;
      case TrajectoryFormat::kEuroc:
        fmt::format_to(std::back_inserter(buf),
                       "{},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f}\n", StampToNs(s.t),
                       p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z());
        break;
      case TrajectoryFormat::kKitti: {
        const Eigen::Matrix3d R = s.T_w_b.R();
        for (int r = 0; r < 3; ++r) {
          fmt::format_to(std::back_inserter(buf), "{:.9e} {:.9e} {:.9e} {:.9e}{}", R(r, 0), R(r, 1),
                         R(r, 2), p(r), r == 2 ? "\n" : " ");
        }
        break;
      }
    }
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path + ": cannot open for writing");
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  out.close();
  if (!out) throw Error(path + ": write failed");
}

}  // namespace vinsm
