#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "estimator_state.h"
#include "health_monitor.h"
#include "problem_builder.h"
#include "sliding_window.h"
#include "vinsm/backend/initialization.h"

namespace vinsm::backend {

/// Initialization of the window (OpenVINS' ov_init; VINS-Mono sec. V): camera poses of the
/// initializing module (PnP on stereo / depth points, or monocular SfM), gyro bias, velocities,
/// gravity and, for a monocular camera, the scale; then the states of every window frame and
/// the first prior. docs/BACKEND.md, "Initialization".
class Initializer {
 public:
  Initializer(EstimatorState* state, SlidingWindow* window, ProblemBuilder* builder,
              HealthMonitor* health)
      : s_(*state), sliding_(*window), builder_(*builder), health_(*health) {}

  /// One attempt on the current window; on success the window is initialized and solved.
  bool TryInitialize();
  /// Forgets the last monocular alignment (a reset).
  void Clear() { last_alignment_.clear(); }
  /// Estimator::initialization_report().
  const InitializationReport& report() const { return report_; }

 private:
  // Each returns false with the reason in *why.
  /// The static path: at rest, the state from the IMU alone (docs/BACKEND.md, "Rest").
  bool TryStaticInitialize();
  /// Fills the report's path and cameras and the estimator's initialization statistics.
  void RecordSuccess(bool at_rest, std::uint32_t modules);
  bool MetricCameraPoses(int module, const std::vector<Frame*>& frames, std::vector<Pose3>* T_c0_c,
                         std::string* why) const;
  bool MonocularCameraPoses(const std::vector<Frame*>& frames, std::vector<Pose3>* T_c0_c,
                            std::string* why) const;
  bool ConsistentWithPreviousAlignment(const std::vector<Frame*>& frames,
                                       const std::vector<AlignmentFrame>& align,
                                       const Eigen::Vector3d& g_r, std::string* why);
  bool MonocularAlignment(const std::vector<Pose3>& T_c0_c, const Pose3& T_b_c,
                          const std::vector<Preintegration>& pre, const Eigen::Vector3d& bg,
                          std::vector<AlignmentFrame>* align, std::vector<Eigen::Vector3d>* v_r,
                          Eigen::Vector3d* g_r, std::string* why) const;
  /// The report's entry of `module` (created on first use).
  InitializationReport::Camera& ReportOf(int module);
  /// Counts an attempt on `frames` and its parallax, features and IMU excitation.
  void RecordAttempt(int module, const std::vector<Frame*>& frames);
  /// Records that `check` rejected an attempt that reached check number `stage`; returns false.
  bool Reject(int module, int stage, const char* check, const std::string& why);
  void ApplyInitialization(const std::vector<Frame*>& frames,
                           const std::vector<AlignmentFrame>& align,
                           const std::vector<Eigen::Vector3d>& v_r, const Eigen::Vector3d& g_r,
                           const Eigen::Vector3d& bg);

  EstimatorState& s_;
  SlidingWindow& sliding_;
  ProblemBuilder& builder_;
  HealthMonitor& health_;
  /// The last monocular alignment that passed, per frame id: metric position in its reference
  /// frame and gravity in the body frame (both independent of the SfM's arbitrary gauge).
  struct AlignedFrame {
    std::int64_t id;
    Eigen::Vector3d p_r_b;
    Eigen::Vector3d g_b;
  };
  std::vector<AlignedFrame> last_alignment_;
  InitializationReport report_;
  std::vector<int> best_stage_;  ///< per module: the furthest check an attempt reached
};

}  // namespace vinsm::backend
