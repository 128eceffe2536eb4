#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vinsm/config/estimator_config.h"
#include "vinsm/frontend/frame_measurement.h"

namespace vinsm {

/// What the coordinator does with one front-end frame (docs/COORDINATOR.md).
enum class FrameAction {
  kInsert,  ///< becomes a new state in the back-end window
  kAttach,  ///< within near_simultaneous_s of a forwarded frame of another camera: its
            ///< measurements join that state (feature-velocity compensated), no new state
  kDrop,    ///< not forwarded
};
const char* ToString(FrameAction a);

struct FrameDecision {
  FrameAction action = FrameAction::kInsert;
  std::string reason;        ///< "ok", "near_simultaneous", "dominated", "older_than_window", ...
  double p_f = 0.0;          ///< feature priority fn_i / FN (paper eq. 2)
  double p_t = 0.0;          ///< time priority exp(-k dt_i) (paper eq. 3)
  int dominated_by = -1;     ///< module that beat this frame on both priorities (kDrop)
  double attach_to_t = 0.0;  ///< kAttach: time (s, stamp + t_d) of the state it joins
  double t_d = 0.0;          ///< the module's time offset (s) this decision used
};

/// The front-end coordinator (paper section II-B): the only component that sees all cameras.
///
/// Feature allocation (eq. 1), with a floor and a bounded exploration term:
///   demand_i = tfn_i + min(spare_i, E)       (spare_i: corners camera i could still add)
///   fn_i = max(floor, lambda * demand_i),    lambda such that sum_i fn_i = FN,
/// rounded to integers by largest remainder so the sum is exactly FN. Cameras silent for longer
/// than the silence limit (the window span, at least 1 s) get the floor. With E = 0 this is eq. 1
/// with a floor (ablation `exploration_features: 0`); with allocation disabled every camera
/// gets FN / N.
///
/// Frame priority (eqs. 2-3): P_f,i = fn_i / FN, P_t,i = exp(-k dt_i) with dt_i the interval
/// between camera i's current and previous frames. A frame is dropped when another live camera
/// beats it on both (P_t compared with a tolerance of priority_dt_tolerance_s in dt), unless
/// its camera has had no frame forwarded for max_starvation_s.
///
/// Not thread-safe; the pipeline calls it from one thread. Deterministic.
class Coordinator {
 public:
  /// `t_d` holds each module's time offset (s): frame time = stamp + t_d.
  Coordinator(const CoordinatorOptions& options, std::vector<double> t_d);

  /// The budget fn_i to give camera `module` for its next frame.
  int Budget(int module) const { return budgets_[module]; }
  const std::vector<int>& Budgets() const { return budgets_; }
  /// Extra corners the front end should look for beyond its budget (the exploration probe E).
  int ProbeCount() const;

  /// Takes one front-end result: updates the allocation, decides what happens to the frame.
  FrameDecision OnFrame(const FrameMeasurement& m);

  /// Back-end feedback: time (s) of the oldest frame in the window; frames older are dropped
  /// and the silence limit follows the window span.
  void SetWindowSpan(double t_oldest, double t_newest);

  /// Updates a module's time offset (online t_d estimation: the estimator's current value,
  /// VioPipeline's feedback after every back-end frame).
  void SetTimeOffset(int module, double t_d) { t_d_[module] = t_d; }

 private:
  struct CameraState {
    bool seen = false;
    double last_t = 0.0;   ///< time of its latest frame
    double last_dt = 0.0;  ///< interval between its two latest frames (0: one frame)
    double last_forwarded_t = -1e300;
    int tracked = 0;
    int spare = 0;
  };

  void Reallocate(double now);
  bool Alive(const CameraState& c, double now) const;
  double TimePriority(const CameraState& c) const;

  CoordinatorOptions options_;
  std::vector<double> t_d_;
  std::vector<CameraState> cams_;
  std::vector<int> budgets_;
  double window_oldest_ = -1e300;
  double window_span_ = 0.0;
  double last_forwarded_t_ = -1e300;
  int last_forwarded_module_ = -1;
};

}  // namespace vinsm
