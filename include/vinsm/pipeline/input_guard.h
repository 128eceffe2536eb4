#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "vinsm/config/rig_config.h"
#include "vinsm/io/measurement_source.h"

namespace vinsm {

/// Thresholds of the InputGuard.
struct InputGuardOptions {
  /// A frame stamped up to this much before the newest item so far passes ("frame_late"); an
  /// older one is dropped ("frame_out_of_order").
  double max_frame_lateness_s = 0.05;
  /// IMU samples further apart than this are a gap ("imu_gap"); shorter intervals over 1.5
  /// sample periods are missing samples ("imu_missing").
  double max_imu_gap_s = 0.05;
  /// A frame stamp off its camera's regular clock by more than this fraction of the frame
  /// period is jitter ("frame_jitter").
  double jitter_tolerance = 0.1;
  /// A camera silent for more than this many frame periods was lost ("camera_gap", counted
  /// when its frames resume).
  double camera_gap_periods = 2.5;
  /// An image with at least this fraction of its pixels at 0 (or at 255) is black (saturated)
  /// and dropped.
  double uniform_fraction = 0.98;
  /// A depth image with more invalid pixels (0 or not finite) than this fraction has holes.
  double max_depth_invalid_fraction = 0.1;
};

/// Where the measurement stream enters the pipeline (RunVio, RunVioOnTracks' IMU,
/// RunVioRealtime): a MeasurementSource over another one that enforces what the stages rely on
/// and counts in diagnostics() what it dropped or saw (kinds in docs/RELIABILITY.md, "Fault
/// injection"). Dropped: non-finite IMU samples ("imu_non_finite"), IMU samples not after the
/// previous one ("imu_duplicate" at the same stamp, "imu_out_of_order"), frames of a module
/// not in the rig ("frame_bad_module"), frames not after their module's previous frame or too
/// late ("frame_out_of_order"), images whose size is not the calibration's ("frame_bad_size"),
/// black or saturated images ("frame_black", "frame_saturated"). Counted but passed on:
/// "imu_missing", "imu_gap", "frame_late", "frame_jitter", "camera_gap", "depth_holes".
/// diagnostics() holds only the guard's own warnings (the source keeps its own).
class InputGuard : public MeasurementSource {
 public:
  /// `source` must outlive the guard; `rig` is the dataset's rig (all modules). A null source
  /// makes a guard for pushed input (Admit); its Next() returns nothing.
  InputGuard(MeasurementSource* source, const RigConfig& rig,
             const InputGuardOptions& options = {});

  std::optional<Measurement> Next() override;
  std::size_t SizeHint() const override { return source_ ? source_->SizeHint() : 0; }

  /// The checks of Next() on one measurement, for input that is pushed rather than pulled (the
  /// ROS node, after its reorder buffer); call in stream order. False: drop it (counted).
  bool Admit(Measurement* m);

 private:
  // A sensor's recent regular intervals: their median is its period (robust to drops and
  // jitter, independent of a possibly wrong rate in the rig).
  class PeriodEstimate {
   public:
    void Add(std::int64_t interval_ns);
    /// The median interval once enough are known, else nullopt.
    std::optional<double> PeriodNs() const;

   private:
    std::deque<std::int64_t> intervals_;
  };
  struct ModuleTrack {
    std::optional<std::int64_t> last_ns;       // last accepted frame
    std::optional<std::int64_t> seen_ns;       // last frame in time order, dropped or not
    std::optional<std::int64_t> reference_ns;  // last frame on the regular clock
    PeriodEstimate period;
  };

  bool AcceptImu(const ImuSample& s);
  bool AcceptFrame(CameraFrame* f);
  bool CheckImageSize(const CameraFrame& f, const cv::Mat& image, int width, int height,
                      const char* which);
  void CheckFrameTiming(const CameraFrame& f, std::optional<std::int64_t> previous_ns,
                        ModuleTrack* track);

  MeasurementSource* source_;
  RigConfig rig_;
  InputGuardOptions options_;
  std::optional<std::int64_t> last_imu_ns_;
  PeriodEstimate imu_period_;
  std::optional<std::int64_t> newest_ns_;
  std::vector<ModuleTrack> modules_;
};

}  // namespace vinsm
