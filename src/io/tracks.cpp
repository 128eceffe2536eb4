// Reader and writer of feature-tracks files (docs/TRACKS.md).

#include "vinsm/io/tracks.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <string_view>
#include <unordered_map>

#include <fmt/format.h>

#include "csv.h"
#include "vinsm/camera/camera_model.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

constexpr std::size_t kColumns = 8;
enum Column { kT, kModule, kId, kU, kV, kURight, kVRight, kDepth };
constexpr const char* kColumnNames[kColumns] = {"t_ns", "module",  "feature_id", "u",
                                                "v",    "u_right", "v_right",    "depth_m"};

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

// The previous observation of a feature id.
struct LastSeen {
  int module = 0;
  std::size_t frame = 0;  // index of its frame in the output
  std::int64_t t_ns = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  int length = 0;
};

// Per module: the frame being filled and the one before it.
struct ModuleCursor {
  bool has_frame = false;
  std::size_t frame = 0;
  bool has_prev = false;
  std::size_t prev = 0;
};

// A bad row: its Diagnostics kind and what is wrong.
struct RowError {
  RowError(const char* kind_in, std::string what_in) : kind(kind_in), what(std::move(what_in)) {}
  const char* kind;
  std::string what;
};

// Parses an optional number column: false when empty; throws RowError when bad or non-finite.
bool ParseOptional(const std::vector<std::string_view>& f, int column, double* value) {
  if (f[column].empty()) return false;
  if (!csv::ParseDouble(f[column], value)) {
    throw RowError("bad_number", fmt::format("column {}: cannot parse '{}' as a number",
                                             kColumnNames[column], f[column]));
  }
  if (!std::isfinite(*value)) {
    throw RowError("non_finite", fmt::format("column {}: non-finite value '{}'",
                                             kColumnNames[column], f[column]));
  }
  return true;
}

std::string FirstLine(const std::string& text) {
  std::string line = text.substr(0, text.find('\n'));
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

class TracksReader {
 public:
  TracksReader(const std::string& path, const RigConfig& rig, Diagnostics* diag)
      : path_(path), rig_(rig), diag_(diag), cursors_(rig.modules.size()) {
    for (std::size_t m = 0; m < rig.modules.size(); ++m) {
      const ModuleCalib& calib = rig.modules[m];
      const std::string where = fmt::format("{}: modules[{}]", rig.source, m);
      cam0_.push_back(MakeCameraModel(calib.cam0, where + ".cam0"));
      cam1_.push_back(calib.type == ModuleType::kStereo && calib.cam1
                          ? MakeCameraModel(*calib.cam1, where + ".cam1")
                          : nullptr);
    }
  }

  std::vector<FrameMeasurement> Read() {
    const std::string text = csv::ReadFile(path_, "tracks");
    if (FirstLine(text) != kTracksMagic) {
      throw Error(fmt::format("{}:1: expected '{}' (a version 1 vinsm tracks file, docs/TRACKS.md)",
                              path_, kTracksMagic));
    }
    csv::LineReader reader(text);
    std::vector<std::string_view> fields;
    std::string_view line;
    if (!reader.Next(&line)) throw Error(path_ + ": no column header '" + kTracksHeader + "'");
    csv::Split(line, ',', &fields);
    std::string header;
    for (std::size_t i = 0; i < fields.size(); ++i) {
      header += (i ? "," : "") + std::string(fields[i]);
    }
    if (header != kTracksHeader) {
      throw Error(fmt::format("{}:{}: expected the column header '{}', got '{}'", path_,
                              reader.line_number(), kTracksHeader, line));
    }
    frames_.reserve(csv::CountLines(text) / 16);
    while (reader.Next(&line)) {
      csv::Split(line, ',', &fields);
      try {
        Row(fields);
      } catch (const RowError& e) {
        if (diag_) {
          diag_->Warn(e.kind, csv::Where(path_, reader.line_number()) + e.what + "; row skipped");
        }
      }
    }
    Finish();
    return std::move(frames_);
  }

 private:
  void Row(const std::vector<std::string_view>& f) {
    if (f.size() != kColumns) {
      throw RowError(f.size() < kColumns ? "truncated_row" : "extra_fields",
                     fmt::format("expected {} fields, got {}", kColumns, f.size()));
    }
    std::int64_t t_ns = 0;
    if (!csv::ParseInt64(f[kT], &t_ns)) {
      throw RowError("bad_number", fmt::format("column t_ns: cannot parse '{}' as an integer "
                                               "nanosecond stamp",
                                               f[kT]));
    }
    const int module = ModuleIndex(f[kModule]);
    if (module < 0) {
      throw RowError("unknown_module",
                     fmt::format("module '{}' is not in the rig {}", f[kModule], rig_.source));
    }
    const ModuleCalib& calib = rig_.modules[static_cast<std::size_t>(module)];
    ModuleCursor& cursor = cursors_[static_cast<std::size_t>(module)];
    if (cursor.has_frame && t_ns < frames_[cursor.frame].t_ns) {
      throw RowError("non_monotonic_time",
                     fmt::format("stamp {} ns of module {} is before its previous frame's {} ns",
                                 t_ns, calib.id, frames_[cursor.frame].t_ns));
    }

    FeatureObservation obs;
    const bool has_id = !f[kId].empty();
    if (has_id && (!csv::ParseInt64(f[kId], &obs.id) || obs.id < 0)) {
      throw RowError("bad_number", fmt::format("column feature_id: expected a non-negative "
                                               "integer, got '{}'",
                                               f[kId]));
    }
    double u = 0.0, v = 0.0, ur = 0.0, vr = 0.0, depth = 0.0;
    const bool has_u = ParseOptional(f, kU, &u);
    const bool has_v = ParseOptional(f, kV, &v);
    const bool has_ur = ParseOptional(f, kURight, &ur);
    const bool has_vr = ParseOptional(f, kVRight, &vr);
    const bool has_depth = ParseOptional(f, kDepth, &depth);
    if (!has_id) {
      if (has_u || has_v || has_ur || has_vr || has_depth) {
        throw RowError("bad_number",
                       "coordinates without a feature_id (a frame-only row has all of "
                       "feature_id,u,v,u_right,v_right,depth_m empty)");
      }
      OpenFrame(module, t_ns);
      return;
    }
    if (!has_u || !has_v) throw RowError("bad_number", "u and v are required with a feature_id");
    if (has_ur != has_vr) throw RowError("bad_number", "u_right and v_right go together");
    if (has_ur && calib.type != ModuleType::kStereo) {
      throw RowError("wrong_module_type", fmt::format("u_right/v_right given for {} module {}",
                                                      ToString(calib.type), calib.id));
    }
    if (has_depth && calib.type != ModuleType::kRgbd) {
      throw RowError("wrong_module_type",
                     fmt::format("depth_m given for {} module {}", ToString(calib.type), calib.id));
    }
    if (has_depth && !(depth > 0.0)) {
      throw RowError("bad_number", "depth_m must be positive (leave it empty when unknown)");
    }
    obs.xy = Eigen::Vector2d(u, v);
    Project(*cam0_[static_cast<std::size_t>(module)], obs.xy, &obs.uv, "u,v");
    if (has_ur) {
      obs.has_right = true;
      obs.xy_right = Eigen::Vector2d(ur, vr);
      Project(*cam1_[static_cast<std::size_t>(module)], obs.xy_right, &obs.uv_right,
              "u_right,v_right");
    }
    if (has_depth) obs.depth = depth;

    auto seen = last_.find(obs.id);
    if (seen != last_.end() && seen->second.module != module) {
      throw RowError("feature_id_reused",
                     fmt::format("feature_id {} of module {} already belongs to module {}", obs.id,
                                 calib.id, rig_.modules[seen->second.module].id));
    }
    const std::size_t frame = OpenFrame(module, t_ns);
    if (seen != last_.end() && seen->second.frame == frame) {
      throw RowError("duplicate_feature",
                     fmt::format("feature_id {} appears twice in the frame of module {} at {} ns",
                                 obs.id, calib.id, t_ns));
    }
    FrameMeasurement& m = frames_[frame];
    if (seen == last_.end()) {
      seen = last_.emplace(obs.id, LastSeen{module, frame, t_ns, obs.xy, 0}).first;
    } else {
      LastSeen& last = seen->second;
      // The front end's velocity: displacement on the normalized plane since the previous
      // observation over the time between the two frames.
      const double dt = NsToSec(t_ns - last.t_ns);
      obs.velocity = (obs.xy - last.xy) / dt;
      if (cursor.has_prev && last.frame == cursor.prev) ++m.tracked;
    }
    LastSeen& last = seen->second;
    obs.track_length = ++last.length;
    last.frame = frame;
    last.t_ns = t_ns;
    last.xy = obs.xy;
    m.stereo_matched += obs.has_right ? 1 : 0;
    m.with_depth += obs.depth > 0.0 ? 1 : 0;
    m.features.push_back(obs);
  }

  int ModuleIndex(std::string_view id) const {
    for (std::size_t m = 0; m < rig_.modules.size(); ++m) {
      if (rig_.modules[m].id == id) return static_cast<int>(m);
    }
    return -1;
  }

  void Project(const CameraModel& camera, const Eigen::Vector2d& xy, Eigen::Vector2d* uv,
               const char* columns) const {
    const ProjectionStatus st = camera.Project(xy.homogeneous(), uv);
    if (st != ProjectionStatus::kOk && st != ProjectionStatus::kOutsideImage) {
      throw RowError("bad_projection",
                     fmt::format("columns {}: ({}, {}) cannot be projected by the camera model "
                                 "({})",
                                 columns, xy.x(), xy.y(), ToString(st)));
    }
  }

  // The frame of `module` at `t_ns` (not before its current one), created if new.
  std::size_t OpenFrame(int module, std::int64_t t_ns) {
    ModuleCursor& cursor = cursors_[static_cast<std::size_t>(module)];
    if (cursor.has_frame && frames_[cursor.frame].t_ns == t_ns) return cursor.frame;
    if (cursor.has_frame) {
      cursor.has_prev = true;
      cursor.prev = cursor.frame;
    }
    cursor.has_frame = true;
    cursor.frame = frames_.size();
    FrameMeasurement m;
    m.module = module;
    m.t_ns = t_ns;
    frames_.push_back(std::move(m));
    previous_.push_back(cursor.has_prev ? static_cast<std::int64_t>(cursor.prev) : -1);
    return cursor.frame;
  }

  void Finish() {
    // rejected: features of the module's previous frame that this frame does not have.
    for (std::size_t k = 0; k < frames_.size(); ++k) {
      if (previous_[k] < 0) continue;
      const FrameMeasurement& prev = frames_[static_cast<std::size_t>(previous_[k])];
      frames_[k].rejected = static_cast<int>(prev.features.size()) - frames_[k].tracked;
    }
    std::stable_sort(frames_.begin(), frames_.end(),
                     [](const FrameMeasurement& a, const FrameMeasurement& b) {
                       return a.t_ns != b.t_ns ? a.t_ns < b.t_ns : a.module < b.module;
                     });
  }

  const std::string& path_;
  const RigConfig& rig_;
  Diagnostics* diag_;
  std::vector<std::unique_ptr<CameraModel>> cam0_, cam1_;
  std::vector<ModuleCursor> cursors_;
  std::vector<FrameMeasurement> frames_;
  std::vector<std::int64_t> previous_;  // per frame: index of its module's previous frame
  std::unordered_map<std::int64_t, LastSeen> last_;
};

}  // namespace

std::int64_t TracksFileFeatureId(std::int64_t local_id, int module, int num_modules) {
  return local_id * num_modules + module;
}

struct TracksWriter::Impl {
  std::string path;
  std::vector<std::string> module_ids;
  std::unique_ptr<std::FILE, FileCloser> file;
  fmt::memory_buffer buffer;  // reused for every frame
  bool failed = false;
};

TracksWriter::TracksWriter(const std::string& path, const RigConfig& rig)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  for (const ModuleCalib& m : rig.modules) {
    if (m.id.find_first_of(",\r\n") != std::string::npos || m.id.empty()) {
      throw Error(
          fmt::format("{}: module id '{}' cannot be written to a tracks file (empty, or "
                      "contains a comma or line break)",
                      path, m.id));
    }
    impl_->module_ids.push_back(m.id);
  }
  impl_->file.reset(std::fopen(path.c_str(), "wb"));
  if (!impl_->file) throw Error(path + ": cannot write the tracks file");
  const std::string header = fmt::format("{}\n{}\n", kTracksMagic, kTracksHeader);
  impl_->failed = std::fwrite(header.data(), 1, header.size(), impl_->file.get()) != header.size();
}

TracksWriter::~TracksWriter() = default;

void TracksWriter::Write(const FrameMeasurement& m) {
  assert(impl_->file && m.module >= 0 && m.module < static_cast<int>(impl_->module_ids.size()));
  const int n = static_cast<int>(impl_->module_ids.size());
  const std::string& id = impl_->module_ids[static_cast<std::size_t>(m.module)];
  auto& b = impl_->buffer;
  b.clear();
  if (m.features.empty()) fmt::format_to(std::back_inserter(b), "{},{},,,,,,\n", m.t_ns, id);
  for (const FeatureObservation& f : m.features) {
    fmt::format_to(std::back_inserter(b), "{},{},{},{},{},", m.t_ns, id,
                   TracksFileFeatureId(f.id, m.module, n), f.xy.x(), f.xy.y());
    if (f.has_right) {
      fmt::format_to(std::back_inserter(b), "{},{},", f.xy_right.x(), f.xy_right.y());
    } else {
      fmt::format_to(std::back_inserter(b), ",,");
    }
    if (f.depth > 0.0) {
      fmt::format_to(std::back_inserter(b), "{}\n", f.depth);
    } else {
      fmt::format_to(std::back_inserter(b), "\n");
    }
  }
  if (std::fwrite(b.data(), 1, b.size(), impl_->file.get()) != b.size()) impl_->failed = true;
}

void TracksWriter::Close() {
  if (!impl_->file) return;
  const bool flush_failed = std::fflush(impl_->file.get()) != 0;
  const bool close_failed = std::fclose(impl_->file.release()) != 0;
  if (impl_->failed || flush_failed || close_failed) {
    throw Error(impl_->path + ": writing the tracks file failed");
  }
}

std::vector<FrameMeasurement> ReadTracks(const std::string& path, const RigConfig& rig,
                                         Diagnostics* diag) {
  return TracksReader(path, rig, diag).Read();
}

}  // namespace vinsm
