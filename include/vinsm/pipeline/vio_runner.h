#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "vinsm/backend/estimator.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/coordinator/coordinator.h"
#include "vinsm/core/running_stats.h"
#include "vinsm/frontend/frame_measurement.h"
#include "vinsm/io/measurement_source.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {

/// Front-end and coordinator counters of one module over a run (summary.json `cameras`).
struct ModuleRunStats {
  std::string id;
  int frames_received = 0;        ///< frames its front end processed
  int frames_forwarded = 0;       ///< insert or attach decisions of the coordinator
  int frames_dropped = 0;         ///< dropped by the coordinator's frame priority
  double features_sum = 0.0;      ///< features tracked, summed over received frames
  RunningStats frontend_ms{};     ///< front-end wall time (ms) of every received frame
  RunningStats coordinator_ms{};  ///< coordinator decision time (ms) of every received frame
  double MeanFeatures() const { return frames_received ? features_sum / frames_received : 0.0; }
  /// Heap bytes these statistics own: the id only, constant over a run (issue 23).
  std::size_t HeapBytes() const { return id.capacity() + 1; }
  /// Counts one received frame of this module and the coordinator's decision on it.
  void Count(const FrameMeasurement& m, FrameAction action);
};

/// One camera frame as the coordinator handled it (`vinsm run`'s frames.csv).
struct FrameRecord {
  std::int64_t t_ns = 0;  ///< camera stamp (without t_d)
  int module = -1;        ///< index into RunResult::rig.modules
  int budget = 0;         ///< fn_i the coordinator allocated to this frame
  int tracked = 0;        ///< tfn_i: features tracked from the module's previous frame
  int features = 0;       ///< features in the measurement (tracked + newly detected)
  FrameAction action = FrameAction::kInsert;
  double t_d = 0.0;  ///< the module's time offset (s) the coordinator used (FrameDecision::t_d)
  static FrameRecord Of(const FrameMeasurement& m, const FrameDecision& decision);
};

/// What a run reports as it goes and keeps; every mode (RunVio, RunVioOnTracks, RunVioRealtime,
/// vinsm_node) honours every field through VioPipeline (vinsm/pipeline/vio_pipeline.h).
struct RunOptions {
  /// Module indices (into the dataset's rig) to use; empty: all. The others' frames are skipped.
  std::vector<int> cameras;
  /// Called after every frame the back end processed, with the estimator (tests, progress).
  /// In real time it runs on the back-end thread.
  std::function<void(const backend::Estimator&)> after_frame;
  /// Called once per frame of a selected module, after the coordinator's decision, in decision
  /// order. In real time it runs on a front-end thread under the coordinator mutex: keep it quick.
  std::function<void(const FrameRecord&)> on_frame;
  /// Called with every camera-rate estimate (back-end side) and every IMU-rate row (IMU-rate
  /// side) as they are made, so a long or live run can stream its outputs. In real time they
  /// run on the back-end and the IMU-propagation thread: keep them quick.
  std::function<void(const backend::FrameEstimate&)> on_estimate;
  std::function<void(const StampedPose&)> on_imu_rate;
  /// false leaves RunResult's per-row outputs (trajectory, states, imu_rate) empty, so memory
  /// does not grow with the run length (docs/BENCHMARKS.md, "Soak"); counters, the timing
  /// statistics (fixed-size RunningStats) and calibration are still filled.
  bool keep_rows = true;
};

struct RunResult {
  RigConfig rig;  ///< the rig actually used (the selected modules)
  /// Camera-rate odometry T_w_b, one row per window update, written once (causal).
  Trajectory trajectory;
  /// The full state behind every trajectory row (velocity and biases too).
  std::vector<backend::FrameEstimate> states;
  /// IMU-rate odometry: one row per IMU sample after the first estimate, the latest estimate
  /// propagated through the samples that followed it (ImuPropagator); rows are written once.
  Trajectory imu_rate;
  std::vector<ModuleRunStats> modules;
  /// Each selected module's calibration at the end of the run (online estimates, if enabled).
  std::vector<ModuleCalib> calibration;
  backend::EstimatorStats backend;
  /// Counted warnings of the InputGuard where the stream entered (vinsm/pipeline/input_guard.h):
  /// items it dropped or flagged. The source's own warnings stay in the source.
  Diagnostics input;
  double wall_s = 0.0;
  /// Last minus first measurement stamp of the stream (s): data span / wall_s is the
  /// real-time factor. Set by the sequential drivers.
  double data_span_s = 0.0;
};

/// The rig restricted to `cameras` (indices into rig.modules, in the given order). Throws
/// vinsm::Error for an index out of range or a repeated index (ModuleSelection uses it).
RigConfig SelectModules(const RigConfig& rig, const std::vector<int>& cameras);

/// Runs the whole estimator over a measurement stream in the deterministic sequential mode:
/// feeds a VioPipeline (FrontendKind::kImages) in stream order: each frame goes through its
/// module's front end with the coordinator's budget, the coordinator decides, and the back end
/// takes the IMU and the forwarded frames.
RunResult RunVio(MeasurementSource* source, const RigConfig& rig, const EstimatorConfig& config,
                 const RunOptions& options = {});

/// RunVio on precomputed feature tracks (docs/TRACKS.md, `vinsm run --tracks`): the IMU
/// samples of `imu` (its camera frames, if any, are ignored) and the frames of `frames` (module
/// indices into `rig`, ordered by stamp then module, as ReadTracks gives them) are merged as an
/// ASL folder's stream is (IMU first at equal stamps). No image front end runs: each frame goes
/// to the coordinator, whose budget is recorded but not applied (every feature is kept) and
/// whose allocation and priorities follow the tracked counts, then to the back end, exactly as
/// in RunVio. Tracks exported from a sequential run therefore give the same trajectory when
/// the coordinator saw the same counts (docs/TRACKS.md: exploration_features 0 or one camera).
RunResult RunVioOnTracks(MeasurementSource* imu, const std::vector<FrameMeasurement>& frames,
                         const RigConfig& rig, const EstimatorConfig& config,
                         const RunOptions& options = {});

}  // namespace vinsm
