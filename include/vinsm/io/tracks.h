#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/frontend/frame_measurement.h"

namespace vinsm {

/// First line of a feature-tracks file (docs/TRACKS.md); the number is the format version.
inline constexpr const char* kTracksMagic = "# vinsm-tracks 1";
/// Column header, the first non-comment line.
inline constexpr const char* kTracksHeader = "t_ns,module,feature_id,u,v,u_right,v_right,depth_m";

/// The feature id a module-local front-end id gets in a tracks file: local_id * num_modules +
/// module. Unique across modules (the file format requires it) and increasing with local_id
/// within a module, so the back end orders a module's features as it would the front end's.
std::int64_t TracksFileFeatureId(std::int64_t local_id, int module, int num_modules);

/// Writes front-end output as a tracks file (docs/TRACKS.md): one row per observation with the
/// normalized-plane coordinates of the left (and right) camera and the depth, or one row with an
/// empty feature_id for a frame without features, so every processed frame keeps its stamp.
/// Numbers use the shortest text that reads back to the same double: ReadTracks gives back the
/// exact coordinates, hence the same back-end input.
class TracksWriter {
 public:
  /// Creates (truncates) `path` and writes the two header lines. Throws vinsm::Error if it
  /// cannot, or if a module id of `rig` contains a comma.
  TracksWriter(const std::string& path, const RigConfig& rig);
  ~TracksWriter();
  TracksWriter(const TracksWriter&) = delete;
  TracksWriter& operator=(const TracksWriter&) = delete;

  /// Appends the rows of one frame. `m.module` indexes the rig's modules; feature ids are
  /// module-local (as FeatureTracker numbers them) and written as TracksFileFeatureId. Right
  /// coordinates are written for observations with has_right, depth when it is positive.
  void Write(const FrameMeasurement& m);
  /// Flushes and closes; throws vinsm::Error naming the file if a write failed.
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Reads a tracks file into per-frame measurements for the modules of `rig` (matched by id),
/// ordered by stamp, then module index (the order of an ASL folder's frames). Rows of one module
/// and stamp form one frame, whether or not they are contiguous. What the file does not hold is
/// rebuilt as the front end computes it: `uv` (and `uv_right`) are the camera model's
/// projection of the normalized point, `velocity` is (xy - xy_prev) / dt from the previous
/// observation of the same id, `track_length` counts the id's observations, `tracked` counts
/// features already seen in the module's previous frame, `rejected` those of the previous frame
/// not seen again, plus `stereo_matched` and `with_depth`. `budget`, `spare` and `ms` are 0.
///
/// Bad rows are skipped with a warning "<path>:<line>: ..." of kind "truncated_row" /
/// "extra_fields" (not 8 fields), "bad_number" (unparsable or negative id, half a stereo pair,
/// non-positive depth), "non_finite" (NaN / inf), "unknown_module" (id not in the rig),
/// "non_monotonic_time" (stamp before the module's previous frame), "feature_id_reused" (id
/// already used by another module), "duplicate_feature" (id twice in one frame),
/// "wrong_module_type" (right coordinates for a non-stereo module, depth for a non-RGB-D one) or
/// "bad_projection" (the camera model cannot project the point). `diag` may be null.
/// Throws vinsm::Error naming the file for a missing file, a wrong first line (not a version 1
/// tracks file) or a wrong column header.
std::vector<FrameMeasurement> ReadTracks(const std::string& path, const RigConfig& rig,
                                         Diagnostics* diag);

}  // namespace vinsm
