#include "vinsm/backend/estimator.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cstdlib>
#include <deque>
#include <string>
#include <unordered_set>

#include <spdlog/spdlog.h>

#include "estimator_internals.h"
#include "estimator_state.h"
#include "health_monitor.h"
#include "initializer.h"
#include "marginalizer.h"
#include "problem_builder.h"
#include "rest_detector.h"
#include "sliding_window.h"
#include "vinsm/backend/factors/reprojection_factor.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm::backend {

EstimatorState::EstimatorState(const RigConfig& rig_in, const EstimatorConfig& config_in)
    : rig(rig_in), config(config_in) {
  ValidateRigConfig(rig);
  ValidateEstimatorConfig(config);
  noise = ImuNoise::FromCalib(rig.imu, config.backend.imu_noise_scale);
  gravity_w = GravityW(rig.imu.gravity_magnitude);
  const double sigma_px = config.backend.feature_sigma_px;
  const double huber = config.backend.reprojection_huber_px / sigma_px;
  for (const ModuleCalib& calib : rig.modules) {
    auto m = std::make_unique<ModuleState>();
    m->calib = calib;
    m->stereo = calib.type == ModuleType::kStereo;
    m->rgbd = calib.type == ModuleType::kRgbd;
    WritePoseBlock(calib.T_imu_cam, m->ext0);
    if (m->stereo) WritePoseBlock(*calib.T_imu_cam1, m->ext1);
    m->td[0] = calib.t_d;
    m->focal0 = 0.5 * (calib.cam0.fx + calib.cam0.fy);
    m->sqrt_info0 = ReprojectionSqrtInformation(m->focal0, sigma_px);
    m->sqrt_info1 =
        m->stereo ? ReprojectionSqrtInformation(0.5 * (calib.cam1->fx + calib.cam1->fy), sigma_px)
                  : m->sqrt_info0;
    m->reprojection_loss = std::make_unique<ceres::HuberLoss>(huber);
    m->depth_loss = std::make_unique<ceres::HuberLoss>(1.0);
    modules.push_back(std::move(m));
  }
  stats.modules.resize(rig.modules.size());
}

// The orchestrator's own state: the input buffer, the output, and the components that share
// one EstimatorState (docs/BACKEND.md, "Structure").
struct Estimator::Impl {
  Impl(const RigConfig& rig, const EstimatorConfig& config)
      : s(rig, config),
        sliding(&s),
        builder(&s),
        health(&s),
        marginalizer(&s, &sliding),
        initializer(&s, &sliding, &builder, &health) {}

  void ProcessFrame(const FrameMeasurement& m, WindowSolve solve);
  void Reset();

  struct PendingFrame {
    FrameMeasurement measurement;
    WindowSolve solve;
  };

  EstimatorState s;
  SlidingWindow sliding;
  ProblemBuilder builder;
  HealthMonitor health;
  Marginalizer marginalizer;
  Initializer initializer;
  std::deque<PendingFrame> pending;  ///< frames waiting for IMU data
  std::int64_t last_output_t_ns = 0;
  OutputCallback output;
};

Estimator::Estimator(const RigConfig& rig, const EstimatorConfig& config)
    : impl_(std::make_unique<Impl>(rig, config)) {}

Estimator::~Estimator() = default;

void Estimator::SetOutputCallback(OutputCallback callback) { impl_->output = std::move(callback); }
bool Estimator::initialized() const { return impl_->s.initialized; }
const EstimatorStats& Estimator::stats() const { return impl_->s.stats; }
int Estimator::active_features() const { return impl_->s.last_active_features; }
std::vector<Landmark> Estimator::Landmarks() const { return impl_->sliding.Landmarks(); }
InitializationReport Estimator::initialization_report() const {
  return impl_->initializer.report();
}

Estimator::BufferSizes Estimator::buffer_sizes() const {
  return {impl_->s.imu.size(), impl_->pending.size(), impl_->s.window.size(),
          impl_->s.features.size()};
}

void Estimator::AddImu(const ImuSample& sample) {
  if (!impl_->s.imu.empty() && sample.t_ns <= impl_->s.imu.back().t_ns) return;
  if (!impl_->s.imu.empty() &&
      NsToSec(sample.t_ns - impl_->s.imu.back().t_ns) > impl_->s.config.backend.imu_gap_restart_s) {
    // An interval across the gap would integrate made-up motion (samples interpolated over
    // it), and the frames inside it have no IMU: they are dropped, and a running estimator
    // resets (counted as a failure) to re-initialize after the gap, placed in the old world
    // frame by dead reckoning across it (ContinueWorldFrame) while that is short enough.
    spdlog::warn("no IMU data for {:.3f} s before t = {:.3f} s: restarting",
                 NsToSec(sample.t_ns - impl_->s.imu.back().t_ns), NsToSec(sample.t_ns));
    if (impl_->s.initialized) ++impl_->s.stats.resets;
    impl_->Reset();
    while (!impl_->pending.empty()) {
      const FrameMeasurement& m = impl_->pending.front().measurement;
      if (m.t_ns + SecToNs(impl_->s.modules[m.module]->td[0]) >= sample.t_ns) break;
      impl_->pending.pop_front();
    }
  }
  impl_->s.imu.push_back(sample);
  while (!impl_->pending.empty()) {
    const FrameMeasurement& m = impl_->pending.front().measurement;
    if (impl_->s.imu.back().t_ns < m.t_ns + SecToNs(impl_->s.modules[m.module]->td[0])) break;
    const Impl::PendingFrame item = std::move(impl_->pending.front());
    impl_->pending.pop_front();
    impl_->ProcessFrame(item.measurement, item.solve);
  }
}

void Estimator::AddFrame(const FrameMeasurement& measurement, const FrameDecision& decision,
                         WindowSolve solve) {
  if (measurement.module < 0 || measurement.module >= static_cast<int>(impl_->s.modules.size())) {
    throw Error("Estimator::AddFrame: module index " + std::to_string(measurement.module) +
                " is not in the rig (" + std::to_string(impl_->s.modules.size()) + " modules)");
  }
  if (decision.action == FrameAction::kDrop) return;
  const std::int64_t t = measurement.t_ns + SecToNs(impl_->s.modules[measurement.module]->td[0]);
  if (impl_->pending.empty() && !impl_->s.imu.empty() && impl_->s.imu.back().t_ns >= t) {
    impl_->ProcessFrame(measurement, solve);
  } else {
    impl_->pending.push_back({measurement, solve});
  }
}

void Estimator::Finish() { impl_->pending.clear(); }

std::vector<WindowFrameInfo> Estimator::Window() const {
  std::unordered_set<const double*> in_prior;
  if (impl_->s.prior) {
    for (const auto& b : impl_->s.prior->kept_blocks()) in_prior.insert(b.address);
  }
  std::vector<WindowFrameInfo> out;
  for (const auto& f : impl_->s.window) {
    out.push_back({f->module, f->t_ns, impl_->sliding.IsKeyframe(*f), in_prior.count(f->pose) > 0});
  }
  return out;
}

std::pair<double, double> Estimator::WindowSpan() const {
  if (impl_->s.window.empty()) return {0.0, 0.0};
  return {NsToSec(impl_->s.window.front()->t_ns), NsToSec(impl_->s.window.back()->t_ns)};
}

ModuleCalib Estimator::Calibration(int module) const {
  assert(module >= 0 && module < static_cast<int>(impl_->s.modules.size()));
  const ModuleState& mod = *impl_->s.modules[module];
  ModuleCalib calib = mod.calib;
  calib.T_imu_cam = ReadPoseBlock(mod.ext0);
  if (mod.stereo) calib.T_imu_cam1 = ReadPoseBlock(mod.ext1);
  calib.t_d = mod.td[0];
  return calib;
}

void Estimator::Impl::ProcessFrame(const FrameMeasurement& m, WindowSolve solve) {
  const auto start = std::chrono::steady_clock::now();
  const ModuleState& mod = *s.modules[m.module];
  const std::int64_t t_ns = m.t_ns + SecToNs(mod.td[0]);
  if (s.imu.empty() || s.imu.front().t_ns > t_ns) return;  // before the IMU stream began

  // A frame (nearly) simultaneous with a window state of another camera joins that state: a
  // separate state a few milliseconds away would only add an IMU factor of one or two IMU
  // steps, whose covariance is nearly singular and whose stiffness stalls the solver.
  Frame* nearest = nullptr;
  for (const auto& f : s.window) {
    if (!nearest || std::llabs(f->t_ns - t_ns) < std::llabs(nearest->t_ns - t_ns)) {
      nearest = f.get();
    }
  }
  const std::int64_t attach_ns = SecToNs(s.config.coordinator.near_simultaneous_s);
  if (nearest &&
      (std::llabs(nearest->t_ns - t_ns) <= attach_ns ||
       std::llabs(nearest->t_ns - t_ns) < SecToNs(s.config.backend.min_state_interval_s))) {
    if (nearest->module == m.module) return;  // duplicate stamp of one camera
    sliding.AddObservations(m, nearest, NsToSec(t_ns - nearest->t_ns));
    ++s.stats.modules[m.module].frames_attached;
    return;
  }

  const bool deferred = s.initialized && solve == WindowSolve::kDeferred;
  Frame* frame = sliding.InsertFrame(m);
  ++s.stats.modules[m.module].frames_inserted;
  sliding.EnsureImuIntervals();
  if (s.initialized) sliding.PredictState(frame);
  sliding.AddObservations(m, frame, 0.0);
  if (s.config.backend.zupt) {
    const RestCheck rest = CheckRest(s, frame->t_ns);
    frame->at_rest = rest.at_rest();
    if (frame->at_rest) {
      if (!s.last_state_at_rest) {
        ++s.rest_period;
        if (s.initialized) ++s.stats.rest_periods;
      }
      frame->rest_period = s.rest_period;
      if (s.initialized) ++s.stats.zupt_states;
    }
    s.last_state_at_rest = frame->at_rest;
    // Motion seen over the rest window may have begun anywhere in it: the states there lose
    // their zero-velocity factor. The check passes for ~0.1 s after a smooth start (the IMU
    // block means and the features take that long to show it), and a factor v = 0 on those
    // states pulled a noise-free estimate 11 mm off the truth. (The new frame is not at rest
    // when motion is seen, so last_state_at_rest stays right.)
    if (rest.MotionSeen()) {
      for (const auto& f : s.window) {
        if (f->at_rest && f->t_ns >= frame->t_ns - SecToNs(s.config.backend.rest_window_s)) {
          f->at_rest = false;
          f->rest_period = 0;
          if (s.initialized) ++s.stats.zupt_revoked;
        }
      }
    }
  }

  if (!s.initialized) {
    if (static_cast<int>(s.window.size()) > s.config.backend.window_size) {
      sliding.RemoveObservationsOf(s.window.front().get(), false);
      s.window.erase(s.window.begin());
    }
    if (!initializer.TryInitialize()) {
      sliding.TrimImuBuffer();
      return;
    }
    ++s.stats.initializations;
  } else if (deferred) {
    ++s.stats.deferred_solves;
    sliding.TriangulateFeatures();
  } else {
    sliding.RetimeFrames();
    sliding.TriangulateFeatures();
    builder.Solve();
    health.RejectOutliers();
    if (health.DetectFailure()) {
      spdlog::warn("estimator failure at t = {:.3f} s: resetting", NsToSec(t_ns));
      ++s.stats.resets;
      Reset();
      return;
    }
  }
  if (sliding.FrameIndex(frame) < 0) return;  // initialization started after this (late) frame
  // A deferred frame's state is the IMU prediction: the camera-rate output is solved states.
  if (!deferred) {
    if (frame->t_ns > last_output_t_ns) {
      s.last_output = FrameEstimate{frame->module, frame->stamp_ns, frame->t_ns, frame->State()};
      if (output) output(*s.last_output);
    }
    last_output_t_ns = std::max(last_output_t_ns, frame->t_ns);
  }
  marginalizer.SlideWindow(m.module, frame);
  sliding.UpdateLinearization();
  sliding.TrimImuBuffer();
  s.stats.last_solver_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  s.stats.solver_ms.Add(s.stats.last_solver_ms);
}

void Estimator::Impl::Reset() {
  health.OnReset();
  s.window.clear();
  s.features.clear();
  s.prior.reset();
  s.initialized = false;
  initializer.Clear();
  s.last_solve_failed = false;
  s.last_state_at_rest = false;
}

EstimatorState& EstimatorInternals::State(Estimator& estimator) { return estimator.impl_->s; }
ProblemBuilder& EstimatorInternals::Builder(Estimator& estimator) {
  return estimator.impl_->builder;
}
Marginalizer& EstimatorInternals::Slider(Estimator& estimator) {
  return estimator.impl_->marginalizer;
}

namespace {

// Visits every value WindowValues keeps, in one fixed order.
template <typename State, typename Fn>
void ForEachSolvedValue(State& s, Fn&& fn) {
  for (const auto& f : s.window) {
    fn(f->pose, 7);
    fn(f->speed_bias, 9);
  }
  for (const auto& mod : s.modules) {
    fn(mod->ext0, 7);
    fn(mod->ext1, 7);
    fn(mod->td, 1);
  }
  for (auto& entry : s.features) fn(entry.second.rho, 1);
}

}  // namespace

WindowValues::WindowValues(const EstimatorState& s)
    : last_solve_failed_(s.last_solve_failed),
      last_active_features_(s.last_active_features),
      ceres_ms_(s.stats.ceres_ms),
      solver_iterations_(s.stats.solver_iterations),
      module_stats_(s.stats.modules) {
  ForEachSolvedValue(s, [&](const double* x, int n) { values_.insert(values_.end(), x, x + n); });
  for (const auto& entry : s.features) flags_.push_back(entry.second.active ? 1 : 0);
}

void WindowValues::Restore(EstimatorState* s) const {
  std::size_t k = 0;
  ForEachSolvedValue(*s, [&](double* x, int n) {
    assert(k + static_cast<std::size_t>(n) <= values_.size());
    std::copy(values_.begin() + static_cast<std::ptrdiff_t>(k),
              values_.begin() + static_cast<std::ptrdiff_t>(k) + n, x);
    k += static_cast<std::size_t>(n);
  });
  assert(k == values_.size() && flags_.size() == s->features.size());
  std::size_t i = 0;
  for (auto& entry : s->features) entry.second.active = flags_[i++] != 0;
  s->last_solve_failed = last_solve_failed_;
  s->last_active_features = last_active_features_;
  s->stats.ceres_ms = ceres_ms_;
  s->stats.solver_iterations = solver_iterations_;
  s->stats.modules = module_stats_;
}

}  // namespace vinsm::backend
