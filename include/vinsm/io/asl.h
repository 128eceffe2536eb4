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
};

/// Reads mav0/<folder>/data.csv (IMU rows: t_ns, w_xyz, a_xyz). Truncated rows, NaN/inf values
/// and non-increasing timestamps are skipped with a counted warning naming file and line.
/// Throws vinsm::Error if the file is missing.
std::vector<ImuSample> ReadAslImu(const std::string& csv_path, Diagnostics* diag);
/// Reads a camN/data.csv (t_ns, filename). Same bad-row rules as ReadAslImu.
std::vector<ImageEntry> ReadAslImageList(const std::string& csv_path, Diagnostics* diag);
/// Reads state_groundtruth_estimate0/data.csv (t_ns, p, q_wxyz, v, b_w, b_a).
std::vector<GroundTruthState> ReadAslGroundTruth(const std::string& csv_path, Diagnostics* diag);

/// Options of the ASL/EuRoC folder reader.
struct AslReaderOptions {
  bool load_images = true;    ///< false: frames carry timestamps only (for tests / tracks input)
  bool colour = false;        ///< keep BGR images (default: load as 8-bit grey)
};

/// Streams an ASL/EuRoC folder (DIR/mav0/...) with any number of camera modules as given by the
/// rig: each module's frames come from its `folder` (plus `folder_right` for stereo, matched by
/// timestamp, and `depth_folder` for RGB-D as 16-bit PNG). Images are loaded lazily in Next().
/// Listed-but-missing or corrupt images, unmatched stereo/depth partners, non-monotonic stamps
/// are skipped with counted warnings. Throws vinsm::Error for a missing folder (naming it).
std::unique_ptr<MeasurementSource> OpenAslDataset(const std::string& dataset_dir,
                                                  const RigConfig& rig,
                                                  const AslReaderOptions& options = {});

/// Writes an ASL/EuRoC folder: DIR/mav0/<folder>/data.csv + data/<t_ns>.png per camera folder,
/// imu0/data.csv, state_groundtruth_estimate0/data.csv. Used by the simulator and tests.
class AslWriter {
 public:
  /// Creates DIR/mav0 (and parents). Throws vinsm::Error if it cannot.
  explicit AslWriter(const std::string& dataset_dir);
  ~AslWriter();
  AslWriter(const AslWriter&) = delete;
  AslWriter& operator=(const AslWriter&) = delete;

  /// Writes `image` (8-bit grey/BGR or 16-bit depth) as mav0/<folder>/data/<t_ns>.png and
  /// appends the data.csv row.
  void WriteImage(const std::string& folder, std::int64_t t_ns, const cv::Mat& image);
  /// Appends a data.csv row without writing an image (for listed-but-missing tests).
  void ListImage(const std::string& folder, std::int64_t t_ns);
  void WriteImu(const ImuSample& sample);
  void WriteGroundTruth(const GroundTruthState& state);
  /// Flushes and closes all files (also done by the destructor).
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vinsm
