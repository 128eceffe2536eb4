#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "vinsm/backend/initialization_report.h"
#include "vinsm/backend/landmark.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/coordinator/coordinator.h"
#include "vinsm/core/running_stats.h"
#include "vinsm/frontend/frame_measurement.h"
#include "vinsm/imu/imu_types.h"

namespace vinsm::backend {

/// The estimate of one window state right after the solve that followed its frame (causal).
struct FrameEstimate {
  int module = -1;
  std::int64_t stamp_ns = 0;  ///< camera stamp of the frame
  std::int64_t t_ns = 0;      ///< state time on the IMU clock (stamp + t_d)
  ImuState state;
};

/// A frame in the window, for inspection (tests, progress).
struct WindowFrameInfo {
  int module = -1;
  std::int64_t t_ns = 0;
  bool keyframe = false;
  bool in_prior = false;
};

/// Back-end counters per module (summary.json `cameras`).
struct ModuleBackendStats {
  int frames_inserted = 0;        ///< new window states
  int frames_attached = 0;        ///< measurements joined to another camera's state
  int frames_marginalized = 0;    ///< left the window as its oldest frame (Schur complement)
  int frames_discarded = 0;       ///< dropped as a non-keyframe (visual data discarded)
  int frames_retimed = 0;         ///< states moved to stamp + the new t_d estimate
  int solves_extrinsic_free = 0;  ///< solves with T_imu_cam free (excitation gate open)
  int solves_td_free = 0;         ///< solves with t_d free
};

/// One initialization (summary.json `initialization`): its path and the cameras it used.
struct InitializationEvent {
  bool done = false;
  bool at_rest = false;       ///< static (IMU at rest), else dynamic (visual motion)
  std::int64_t t_ns = 0;      ///< state time of the newest window frame
  std::uint32_t modules = 0;  ///< bit m: module m's frames initialized it (static: still voters)
};

struct EstimatorStats {
  int initializations = 0;
  int static_initializations = 0;  ///< of which at rest (docs/BACKEND.md, "Rest")
  InitializationEvent first_initialization;
  InitializationEvent last_initialization;
  int zupt_states = 0;   ///< window states inserted at rest (each gets a zero-velocity factor)
  /// ... of which lost it again: motion seen within rest_window_s after them.
  int zupt_revoked = 0;
  int rest_periods = 0;  ///< runs of consecutive inserted states at rest
  int resets = 0;
  std::vector<ModuleBackendStats> modules;
  RunningStats solver_ms;       ///< wall time (ms) of every solve (incl. marginalization)
  double last_solver_ms = 0.0;  ///< the latest of them (progress lines)
  /// Wall time (ms) of every window slide (Schur complement of the oldest frame, or a dropped
  /// frame taken out of the prior); part of solver_ms.
  RunningStats marginalization_ms;
  RunningStats ceres_ms;           ///< time (ms) inside ceres::Solve, per solve
  RunningStats solver_iterations;  ///< Ceres iterations per solve (without iteration 0)
  /// Frames inserted with WindowSolve::kDeferred while initialized (no solve, no output).
  int deferred_solves = 0;
  /// Heap bytes these statistics own: `modules` only, so constant over a run (issue 23).
  std::size_t HeapBytes() const { return modules.capacity() * sizeof(ModuleBackendStats); }
};

/// Whether Estimator::AddFrame optimizes the window for the frame (kNow), or only inserts it,
/// predicted by the IMU, triangulates and slides the window (kDeferred): the next solve then
/// covers it. A back end behind its input defers frames while others wait for it (at most
/// RealtimeOptions::max_deferred_solves in a row), so their measurements are used instead of
/// dropped (docs/REALTIME.md).
enum class WindowSolve { kNow, kDeferred };

/// Asynchronous multi-camera sliding-window VIO back end (VINS-Multi, Wang et al., sec. II-C;
/// factors of VINS-Mono / VINS-Fusion). See docs/BACKEND.md.
///
/// The window holds frames of ALL camera modules ordered by state time t = stamp + t_d. Each
/// frame has a pose [p, q] (PoseManifold) and [v, b_a, b_g]; consecutive frames are joined by an
/// IMU factor whose preintegration is rebuilt from the raw IMU buffer whenever the neighbours
/// change. Features are keyed by (module, track id), anchored at their first observation in the
/// window, parameterized by inverse depth. On a new frame of camera i with the window full:
/// if camera i's last frame is a keyframe (parallax angle to camera i's previous frame at least
/// keyframe_parallax_deg, or few tracked features), the OLDEST frame is marginalized into the
/// prior (whichever camera it came from); otherwise camera i's last frame is dropped (its visual
/// measurements discarded, its IMU interval merged, and, if the prior holds it, marginalized out
/// of the prior).
///
/// Not thread-safe: one thread feeds it. Deterministic in sequential mode
/// (EstimatorConfig::sequential: one Ceres thread, no wall-clock solver budget).
class Estimator {
 public:
  using OutputCallback = std::function<void(const FrameEstimate&)>;

  /// Throws vinsm::Error for an invalid rig or configuration.
  Estimator(const RigConfig& rig, const EstimatorConfig& config);
  ~Estimator();
  Estimator(const Estimator&) = delete;
  Estimator& operator=(const Estimator&) = delete;

  /// Called once per processed frame with its state after the solve (only once initialized).
  void SetOutputCallback(OutputCallback callback);

  /// IMU samples in time order. Frames wait until the IMU covers their state time.
  void AddImu(const ImuSample& sample);
  /// A front-end frame with the coordinator's decision: kDrop frames are ignored; the others
  /// become a new state, or join a window state of another camera closer than
  /// CoordinatorOptions::near_simultaneous_s (the back end decides, as the state the coordinator
  /// meant may have left the window).
  /// A deferred frame gives no output; outlier rejection and failure detection wait for the
  /// next solve. Before initialization every frame is handled as kNow.
  void AddFrame(const FrameMeasurement& measurement, const FrameDecision& decision,
                WindowSolve solve = WindowSolve::kNow);
  /// Processes frames still waiting for IMU data that will never come (end of stream): they
  /// are discarded, as no IMU factor can reach them.
  void Finish();

  bool initialized() const;
  const EstimatorStats& stats() const;
  /// Module `module`'s calibration as currently estimated: T_imu_cam (and T_imu_cam1) and t_d
  /// move only when online calibration is on (BackendOptions::estimate_extrinsic / estimate_td).
  ModuleCalib Calibration(int module) const;
  /// The frames of the window in order.
  std::vector<WindowFrameInfo> Window() const;
  /// State time (s) of the oldest and newest window frame ({0, 0} when empty).
  std::pair<double, double> WindowSpan() const;
  /// Number of features with a depth estimate that entered the last solve.
  int active_features() const;
  /// What the initializer measured so far (attempts, best parallax / features / IMU
  /// excitation, the check that rejected the furthest attempt): the reason a run that never
  /// initializes did not. Kept after initialization; reset by nothing.
  InitializationReport initialization_report() const;
  /// The landmarks with a depth estimate that entered the last solve (and still have one), in
  /// (module, track id) order; positions from the current window states (docs/BACKEND.md).
  std::vector<Landmark> Landmarks() const;
  /// Sizes of the internal buffers (soak runs check that none grows with the run length).
  struct BufferSizes {
    std::size_t imu_samples = 0;     ///< raw IMU buffer
    std::size_t pending_frames = 0;  ///< frames waiting for IMU data
    std::size_t window_frames = 0;
    std::size_t features = 0;  ///< landmarks observed in the window
  };
  BufferSizes buffer_sizes() const;

 private:
  // The back-end benchmarks' access to the state and components (src/backend/
  // estimator_internals.h); not part of the library's interface.
  friend class EstimatorInternals;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vinsm::backend
