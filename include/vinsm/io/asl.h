#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/types.h"
#include "vinsm/io/measurement_source.h"

namespace vinsm {

/// One row of an EuRoC state_groundtruth_estimate0/data.csv (body = IMU frame).
struct GroundTruthState {
  std::int64_t t_ns = 0;
  Pose3 T_w_b;
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_g = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_a = Eigen::Vector3d::Zero();
};

/// One row of a camN/data.csv: stamp and image file name (relative to camN/data/).
struct ImageEntry {
  std::int64_t t_ns = 0;
  std::string filename;
  std::size_t line = 0;  ///< 1-based line in data.csv, for messages
};

/// Reads mav0/<folder>/data.csv (IMU rows: t_ns, w_xyz [rad/s], a_xyz [m/s^2]).
/// Lines starting with '#' are headers; spaces after commas and CRLF endings are accepted.
/// Bad rows are skipped with a warning "<path>:<line>: ..." of kind "truncated_row" (too few
/// fields), "extra_fields", "bad_number" (unparsable), "non_finite" (NaN/inf) or
/// "non_monotonic_time" (stamp not after the last accepted row). `diag` may be null (warnings
/// dropped). Throws vinsm::Error naming the path if the file cannot be opened.
std::vector<ImuSample> ReadAslImu(const std::string& csv_path, Diagnostics* diag);
/// Reads a camN/data.csv (t_ns, filename). Same bad-row rules as ReadAslImu.
std::vector<ImageEntry> ReadAslImageList(const std::string& csv_path, Diagnostics* diag);
/// Reads state_groundtruth_estimate0/data.csv (t_ns, p, q_wxyz, v, b_w, b_a). Same bad-row
/// rules as ReadAslImu, plus "bad_quaternion" for a quaternion whose norm is not 1 (to 0.01).
std::vector<GroundTruthState> ReadAslGroundTruth(const std::string& csv_path, Diagnostics* diag);

/// Options of the ASL/EuRoC folder reader.
struct AslReaderOptions {
  /// false: frames carry timestamps only (empty images). The set of frames is the same as with
  /// true except for corrupt files, since file existence comes from the data/ listing.
  bool load_images = true;
  bool colour = false;  ///< keep BGR images (default: load as 8-bit grey)
};

/// Streams an ASL/EuRoC folder (DIR/mav0/...) with any number of camera modules as given by the
/// rig: each module's frames come from its `folder` (plus `folder_right` for stereo, matched by
/// identical timestamp, and `depth_folder` for RGB-D as 16-bit PNG, IMREAD_UNCHANGED, CV_16UC1).
/// IMU samples come from mav0/<rig.imu.folder>/data.csv. The stream is non-decreasing in time;
/// at equal stamps IMU comes first, then modules by index.
///
/// Opening reads the CSVs and one directory listing per image folder; image files are decoded
/// lazily in Next(). Each dropped data.csv row gets one counted warning naming "csv:line" (kind):
/// bad CSV rows (see ReadAslImu), listed-but-missing files ("missing_image", at open), existing
/// images whose stereo / depth partner is missing or unlisted ("unmatched_stereo" /
/// "unmatched_depth", at open), undecodable files ("corrupt_image", in Next()), depth images that
/// are not CV_16UC1 ("wrong_image_type", in Next()). SizeHint() is the item count after the
/// open-time checks (an upper bound if corrupt files are found later).
/// Throws vinsm::Error naming the path for a missing mav0, module folder, data/ folder or
/// data.csv, and for a module lacking `folder_right` / `depth_folder` for its type.
std::unique_ptr<MeasurementSource> OpenAslDataset(const std::string& dataset_dir,
                                                  const RigConfig& rig,
                                                  const AslReaderOptions& options = {});

/// Options of AslWriter.
struct AslWriterOptions {
  int png_compression = 1;  ///< zlib level 0..9 (1: fast, the default; 9: smallest, slowest)
  std::string imu_folder = "imu0";  ///< IMU folder under mav0/
};

/// Writes an ASL/EuRoC folder. Files of a folder are created at its first write, with EuRoC's
/// header line. Numbers use the shortest text that reads back to the same double, so a round
/// trip through OpenAslDataset is exact, and the same input gives byte-identical files.
class AslWriter {
 public:
  /// Creates DIR/mav0 (and parents). Throws vinsm::Error if it cannot.
  explicit AslWriter(const std::string& dataset_dir, const AslWriterOptions& options = {});
  ~AslWriter();
  AslWriter(const AslWriter&) = delete;
  AslWriter& operator=(const AslWriter&) = delete;

  /// Writes `image` (CV_8UC1, CV_8UC3 BGR or CV_16UC1 depth) as mav0/<folder>/data/<t_ns>.png
  /// and appends the data.csv row. Throws vinsm::Error for another type or a failed write.
  void WriteImage(const std::string& folder, std::int64_t t_ns, const cv::Mat& image);
  /// Appends a data.csv row without writing an image (for listed-but-missing tests).
  void ListImage(const std::string& folder, std::int64_t t_ns);
  void WriteImu(const ImuSample& sample);
  void WriteGroundTruth(const GroundTruthState& state);
  /// Flushes and closes all files (also done by the destructor, which cannot report errors).
  /// Throws vinsm::Error naming the file if a write failed. No writes may follow.
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vinsm
