#include "vinsm/backend/estimator.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include <ceres/loss_function.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <spdlog/spdlog.h>
#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "vinsm/backend/factors/bias_prior_factor.h"
#include "vinsm/backend/factors/depth_factor.h"
#include "vinsm/backend/factors/reprojection_factor.h"
#include "vinsm/backend/factors/triangulation.h"
#include "vinsm/backend/initialization.h"
#include "vinsm/backend/sfm_initialization.h"
#include "vinsm/backend/structured_solver.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_factor.h"
#include "vinsm/imu/imu_propagator.h"

namespace vinsm::backend {
namespace {

// Pixel standard deviation of a feature observation (VINS-Mono's focal / 1.5 weighting).
constexpr double kSigmaPx = 1.5;
// Depth range accepted for a triangulated / measured feature (m).
constexpr double kMinDepth = 0.1;
constexpr double kMaxDepth = 60.0;
// Minimum angle between the first and last ray of a multi-view triangulation.
constexpr double kMinTriangulationAngleRad = 1.0 * M_PI / 180.0;
// Bias drift from the linearization point that triggers re-integration of an interval.
constexpr double kRepropagateBa = 0.10;
constexpr double kRepropagateBg = 0.01;
// States closer than this always share one state (an IMU interval needs a positive length).
constexpr std::int64_t kMinStateIntervalNs = 1000000;
// An interval longer than this carries no useful IMU constraint (a camera gap after a reset).
constexpr double kMaxImuIntervalS = 10.0;
// A state is moved to stamp + t_d once the t_d estimate has moved it by more than this; below
// it the observations' velocity compensation (eq. 1) absorbs the difference.
constexpr std::int64_t kRetimeNs = 500000;
// Failure detection: a pose jump beyond this (plus the maximum speed / turn rate over the
// interval), and fewer active landmarks than this for longer than kMaxStarvedS.
constexpr double kMaxJumpM = 1.0;
constexpr double kMaxTurnRad = 50.0 * M_PI / 180.0;
constexpr double kMaxTurnRate = 10.0;  // rad/s
constexpr int kMinActiveFeatures = 5;
constexpr double kMaxStarvedS = 2.0;
// After a reset the new window is placed in the old world frame only if the IMU bridges the
// gap within this long (dead reckoning drifts quadratically).
constexpr double kMaxDeadReckoningS = 5.0;
// No IMU sample for longer than this: the estimator restarts after the gap (AddImu). Shorter
// gaps are interpolated (measured on ci_flight: 0.1 s gaps leave the ATE unchanged).
constexpr double kMaxImuGapS = 0.2;
// Monocular initialization: two successive alignments must agree this well on the metric
// distance between shared frames (relative) and on the gravity direction, over at least
// the given baseline.
constexpr double kMaxAlignmentScaleChange = 0.03;
constexpr double kMaxAlignmentGravityChangeRad = 1.0 * M_PI / 180.0;
constexpr double kMinAlignmentBaseline = 0.05;
// Failure detection thresholds (VINS-Mono's failureDetection, relaxed for fast drones).
constexpr double kMaxSpeed = 30.0;
constexpr double kMaxAccelBias = 2.5;
constexpr double kMaxGyroBias = 1.0;

void WritePose(const Pose3& T, double* block) {
  Eigen::Map<Eigen::Vector3d> p(block);
  Eigen::Map<Eigen::Quaterniond> q(block + 3);
  p = T.p;
  q = T.q;
}

Pose3 ReadPose(const double* block) {
  return Pose3(Eigen::Map<const Eigen::Quaterniond>(block + 3),
               Eigen::Map<const Eigen::Vector3d>(block));
}

// One residual block with its parameter blocks, owned until the problem / prior is done.
struct FactorSpec {
  std::unique_ptr<ceres::CostFunction> cost;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> blocks;
  std::vector<const ceres::Manifold*> manifolds;
};

}  // namespace

struct Estimator::Observation {
  Frame* frame = nullptr;
  FeatureObservation f;
  double td_at_obs = 0.0;
  double dt_to_state = 0.0;

  TimedObservation Left() const { return TimedObservation::Left(f, td_at_obs, dt_to_state); }
  TimedObservation Right() const { return TimedObservation::Right(f, td_at_obs, dt_to_state); }
};

struct Estimator::Feature {
  int module = -1;
  std::vector<Observation> obs;  ///< ordered by frame time; obs[0] is the anchor
  double rho[1] = {0.0};
  bool has_depth = false;
  bool active = false;  ///< in the last solve (and in its marginalization, if anchored there)
};

struct Estimator::Frame {
  std::int64_t id = 0;
  int module = -1;
  std::int64_t stamp_ns = 0;
  std::int64_t t_ns = 0;  ///< state time on the IMU clock
  double pose[7] = {0, 0, 0, 0, 0, 0, 1};
  double speed_bias[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  bool has_state = false;
  std::unique_ptr<Preintegration> to_next;
  std::int64_t to_next_t_ns = 0;                   ///< end of to_next
  std::vector<std::pair<int, std::int64_t>> keys;  ///< features observed in this state
  /// The frame's own features (its module, not attached ones): id and xy, sorted by id.
  std::vector<std::pair<std::int64_t, Eigen::Vector2d>> own;
  int tracked = 0;

  ImuState State() const { return ImuFactor::StateFromBlocks(pose, speed_bias); }
  void SetState(const ImuState& s) {
    WritePose(Pose3(s.q, s.p), pose);
    Eigen::Map<Eigen::Matrix<double, 9, 1>> sb(speed_bias);
    sb << s.v, s.ba, s.bg;
    has_state = true;
  }
};

struct Estimator::ModuleState {
  ModuleCalib calib;
  bool stereo = false;
  bool rgbd = false;
  double ext0[7] = {0, 0, 0, 0, 0, 0, 1};
  double ext1[7] = {0, 0, 0, 0, 0, 0, 1};
  double td[1] = {0.0};
  double sqrt_info0 = 1.0;
  double sqrt_info1 = 1.0;
  double focal0 = 1.0;
  std::unique_ptr<ceres::LossFunction> reprojection_loss;
  std::unique_ptr<ceres::LossFunction> depth_loss;

  Pose3 TLeftRight() const { return ReadPose(ext0).Inverse() * ReadPose(ext1); }
};

Estimator::Estimator(const RigConfig& rig, const EstimatorConfig& config)
    : rig_(rig), config_(config) {
  ValidateRigConfig(rig_);
  ValidateEstimatorConfig(config_);
  noise_ = ImuNoise::FromCalib(rig_.imu, config_.backend.imu_noise_scale);
  gravity_w_ = GravityW(rig_.imu.gravity_magnitude);
  const double huber = config_.backend.reprojection_huber_px / kSigmaPx;
  for (const ModuleCalib& calib : rig_.modules) {
    auto m = std::make_unique<ModuleState>();
    m->calib = calib;
    m->stereo = calib.type == ModuleType::kStereo;
    m->rgbd = calib.type == ModuleType::kRgbd;
    WritePose(calib.T_imu_cam, m->ext0);
    if (m->stereo) WritePose(*calib.T_imu_cam1, m->ext1);
    m->td[0] = calib.t_d;
    m->focal0 = 0.5 * (calib.cam0.fx + calib.cam0.fy);
    m->sqrt_info0 = ReprojectionSqrtInformation(m->focal0, kSigmaPx);
    m->sqrt_info1 =
        m->stereo ? ReprojectionSqrtInformation(0.5 * (calib.cam1->fx + calib.cam1->fy), kSigmaPx)
                  : m->sqrt_info0;
    m->reprojection_loss = std::make_unique<ceres::HuberLoss>(huber);
    m->depth_loss = std::make_unique<ceres::HuberLoss>(1.0);
    modules_.push_back(std::move(m));
  }
  stats_.modules.resize(rig_.modules.size());
}

Estimator::~Estimator() = default;

void Estimator::AddImu(const ImuSample& sample) {
  if (!imu_.empty() && sample.t_ns <= imu_.back().t_ns) return;
  if (!imu_.empty() && NsToSec(sample.t_ns - imu_.back().t_ns) > kMaxImuGapS) {
    // An interval across the gap would integrate made-up motion (samples interpolated over
    // it), and the frames inside it have no IMU: they are dropped, and a running estimator
    // resets (counted as a failure) to re-initialize after the gap, placed in the old world
    // frame by dead reckoning across it (ContinueWorldFrame) while that is short enough.
    spdlog::warn("no IMU data for {:.3f} s before t = {:.3f} s: restarting",
                 NsToSec(sample.t_ns - imu_.back().t_ns), NsToSec(sample.t_ns));
    if (initialized_) ++stats_.resets;
    Reset();
    while (!pending_.empty()) {
      const FrameMeasurement& m = pending_.front().measurement;
      if (m.t_ns + SecToNs(modules_[m.module]->td[0]) >= sample.t_ns) break;
      pending_.pop_front();
    }
  }
  imu_.push_back(sample);
  while (!pending_.empty()) {
    const FrameMeasurement& m = pending_.front().measurement;
    if (imu_.back().t_ns < m.t_ns + SecToNs(modules_[m.module]->td[0])) break;
    const PendingFrame item = std::move(pending_.front());
    pending_.pop_front();
    ProcessFrame(item.measurement, item.solve);
  }
}

void Estimator::AddFrame(const FrameMeasurement& measurement, const FrameDecision& decision,
                         WindowSolve solve) {
  if (measurement.module < 0 || measurement.module >= static_cast<int>(modules_.size())) {
    throw Error("Estimator::AddFrame: module index " + std::to_string(measurement.module) +
                " is not in the rig (" + std::to_string(modules_.size()) + " modules)");
  }
  if (decision.action == FrameAction::kDrop) return;
  const std::int64_t t = measurement.t_ns + SecToNs(modules_[measurement.module]->td[0]);
  if (pending_.empty() && !imu_.empty() && imu_.back().t_ns >= t) {
    ProcessFrame(measurement, solve);
  } else {
    pending_.push_back({measurement, solve});
  }
}

void Estimator::Finish() { pending_.clear(); }

std::vector<WindowFrameInfo> Estimator::Window() const {
  std::unordered_set<const double*> in_prior;
  if (prior_) {
    for (const auto& b : prior_->kept_blocks()) in_prior.insert(b.address);
  }
  std::vector<WindowFrameInfo> out;
  for (const auto& f : window_) {
    out.push_back({f->module, f->t_ns, IsKeyframe(*f), in_prior.count(f->pose) > 0});
  }
  return out;
}

std::pair<double, double> Estimator::WindowSpan() const {
  if (window_.empty()) return {0.0, 0.0};
  return {NsToSec(window_.front()->t_ns), NsToSec(window_.back()->t_ns)};
}

ModuleCalib Estimator::Calibration(int module) const {
  assert(module >= 0 && module < static_cast<int>(modules_.size()));
  const ModuleState& mod = *modules_[module];
  ModuleCalib calib = mod.calib;
  calib.T_imu_cam = ReadPose(mod.ext0);
  if (mod.stereo) calib.T_imu_cam1 = ReadPose(mod.ext1);
  calib.t_d = mod.td[0];
  return calib;
}

MarginalizationOptions Estimator::PriorOptions() const {
  MarginalizationOptions options;
  // Only the Ceres path evaluates the prior as a residual (MarginalizationFactor); the
  // structured path keeps it in information form and builds it exploiting the landmarks.
  options.square_root = config_.backend.solver != "structured";
  options.eliminate_scalar_blocks = !options.square_root;
  return options;
}

int Estimator::FrameIndex(const Frame* frame) const {
  for (std::size_t i = 0; i < window_.size(); ++i) {
    if (window_[i].get() == frame) return static_cast<int>(i);
  }
  return -1;
}

Pose3 Estimator::CameraPose(const Frame& frame, int module) const {
  return ReadPose(frame.pose) * ReadPose(modules_[module]->ext0);
}

void Estimator::ProcessFrame(const FrameMeasurement& m, WindowSolve solve) {
  const auto start = std::chrono::steady_clock::now();
  const ModuleState& mod = *modules_[m.module];
  const std::int64_t t_ns = m.t_ns + SecToNs(mod.td[0]);
  if (imu_.empty() || imu_.front().t_ns > t_ns) return;  // before the IMU stream began

  // A frame (nearly) simultaneous with a window state of another camera joins that state: a
  // separate state a few milliseconds away would only add an IMU factor of one or two IMU
  // steps, whose covariance is nearly singular and whose stiffness stalls the solver.
  Frame* nearest = nullptr;
  for (const auto& f : window_) {
    if (!nearest || std::llabs(f->t_ns - t_ns) < std::llabs(nearest->t_ns - t_ns)) {
      nearest = f.get();
    }
  }
  const std::int64_t attach_ns = SecToNs(config_.coordinator.near_simultaneous_s);
  if (nearest && (std::llabs(nearest->t_ns - t_ns) <= attach_ns ||
                  std::llabs(nearest->t_ns - t_ns) < kMinStateIntervalNs)) {
    if (nearest->module == m.module) return;  // duplicate stamp of one camera
    AddObservations(m, nearest, NsToSec(t_ns - nearest->t_ns));
    ++stats_.modules[m.module].frames_attached;
    return;
  }

  const bool deferred = initialized_ && solve == WindowSolve::kDeferred;
  Frame* frame = InsertFrame(m);
  ++stats_.modules[m.module].frames_inserted;
  EnsureImuIntervals();
  if (initialized_) PredictState(frame);
  AddObservations(m, frame, 0.0);

  if (!initialized_) {
    if (static_cast<int>(window_.size()) > config_.backend.window_size) {
      RemoveObservationsOf(window_.front().get(), false);
      window_.erase(window_.begin());
    }
    if (!TryInitialize()) {
      TrimImuBuffer();
      return;
    }
    ++stats_.initializations;
  } else if (deferred) {
    ++stats_.deferred_solves;
    TriangulateFeatures();
  } else {
    RetimeFrames();
    TriangulateFeatures();
    Solve();
    RejectOutliers();
    if (DetectFailure()) {
      spdlog::warn("estimator failure at t = {:.3f} s: resetting", NsToSec(t_ns));
      ++stats_.resets;
      Reset();
      return;
    }
  }
  if (FrameIndex(frame) < 0) return;  // initialization started after this (late) frame
  // A deferred frame's state is the IMU prediction: the camera-rate output is solved states.
  if (!deferred) {
    if (frame->t_ns > last_output_t_ns_) {
      last_output_ = FrameEstimate{frame->module, frame->stamp_ns, frame->t_ns, frame->State()};
      if (output_) output_(*last_output_);
    }
    last_output_t_ns_ = std::max(last_output_t_ns_, frame->t_ns);
  }
  SlideWindow(m.module, frame);
  UpdateLinearization();
  TrimImuBuffer();
  stats_.solver_ms.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

Estimator::Frame* Estimator::InsertFrame(const FrameMeasurement& m) {
  auto frame = std::make_unique<Frame>();
  frame->id = next_frame_id_++;
  frame->module = m.module;
  frame->stamp_ns = m.t_ns;
  frame->t_ns = m.t_ns + SecToNs(modules_[m.module]->td[0]);
  frame->tracked = m.tracked;
  frame->own.reserve(m.features.size());
  for (const FeatureObservation& f : m.features) frame->own.emplace_back(f.id, f.xy);
  std::sort(frame->own.begin(), frame->own.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  const auto pos =
      std::upper_bound(window_.begin(), window_.end(), frame->t_ns,
                       [](std::int64_t t, const std::unique_ptr<Frame>& f) { return t < f->t_ns; });
  Frame* raw = frame.get();
  window_.insert(pos, std::move(frame));
  return raw;
}

void Estimator::AddObservations(const FrameMeasurement& m, Frame* frame, double dt_to_state) {
  const double td = modules_[m.module]->td[0];
  for (const FeatureObservation& f : m.features) {
    const std::pair<int, std::int64_t> key(m.module, f.id);
    Feature& feature = features_[key];
    feature.module = m.module;
    auto& obs = feature.obs;
    if (std::any_of(obs.begin(), obs.end(), [&](const Observation& o) { return o.frame == frame; }))
      continue;
    const auto pos =
        std::upper_bound(obs.begin(), obs.end(), frame->t_ns,
                         [](std::int64_t t, const Observation& o) { return t < o.frame->t_ns; });
    if (pos == obs.begin() && !obs.empty()) feature.has_depth = false;  // new anchor
    obs.insert(pos, Observation{frame, f, td, dt_to_state});
    frame->keys.push_back(key);
  }
}

void Estimator::EnsureImuIntervals() {
  for (std::size_t i = 0; i + 1 < window_.size(); ++i) {
    Frame& a = *window_[i];
    const Frame& b = *window_[i + 1];
    if (a.to_next && a.to_next_t_ns == b.t_ns) continue;
    const Eigen::Map<const Eigen::Vector3d> ba(a.speed_bias + 3), bg(a.speed_bias + 6);
    a.to_next = std::make_unique<Preintegration>(
        Preintegration::FromSamples(imu_, a.t_ns, b.t_ns, ba, bg, noise_, gravity_w_));
    a.to_next_t_ns = b.t_ns;
  }
  if (!window_.empty()) window_.back()->to_next.reset();
}

void Estimator::PredictState(Frame* frame) {
  const int i = FrameIndex(frame);
  if (i > 0) {
    const Frame& prev = *window_[i - 1];
    frame->SetState(prev.to_next->Predict(prev.State()));
  } else if (window_.size() > 1) {
    // Inserted before every other state (late frame): start from its successor.
    frame->SetState(window_[1]->State());
  }
}

bool Estimator::IsKeyframe(const Frame& frame) const {
  const Frame* prev = nullptr;
  for (const auto& f : window_) {
    if (f.get() == &frame) break;
    if (f->module == frame.module) prev = f.get();
  }
  if (!prev) return true;
  // Mean parallax angle of the features both frames tracked; normalized-plane distances are
  // angles to first order and comparable between cameras of different focal lengths.
  double sum = 0.0;
  int common = 0;
  auto a = frame.own.begin();
  auto b = prev->own.begin();
  while (a != frame.own.end() && b != prev->own.end()) {
    if (a->first < b->first) {
      ++a;
    } else if (b->first < a->first) {
      ++b;
    } else {
      sum += (a->second - b->second).norm();
      ++common;
      ++a;
      ++b;
    }
  }
  if (common < config_.backend.keyframe_min_tracked) return true;
  return std::atan(sum / common) >= config_.backend.keyframe_parallax_deg * M_PI / 180.0;
}

void Estimator::SlideWindow(int module, Frame* newest) {
  if (static_cast<int>(window_.size()) <= config_.backend.window_size) return;
  Frame* last = nullptr;
  for (const auto& f : window_) {
    if (f.get() != newest && f->module == module) last = f.get();
  }
  const auto start = std::chrono::steady_clock::now();
  if (!last || last == window_.front().get() || IsKeyframe(*last)) {
    MarginalizeOldest();
  } else {
    DropFrame(last);
  }
  stats_.marginalization_ms.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

namespace {

// Builds every factor of one feature: reprojections into the other observing frames, stereo
// (right eye at the anchor and at other frames) and depth (gated by disagreement).
template <class ModuleT, class FeatureT>
void FeatureFactors(const FeatureT& feature, ModuleT& mod, const PoseManifold* pose_manifold,
                    double depth_gate_m, std::vector<FactorSpec>* out) {
  const auto& anchor = feature.obs.front();
  const TimedObservation a = anchor.Left();
  double* rho = const_cast<double*>(feature.rho);
  if (anchor.f.has_right && mod.stereo) {
    out->push_back({std::make_unique<StereoAnchorFactor>(a, anchor.Right(), mod.sqrt_info1),
                    mod.reprojection_loss.get(),
                    {mod.ext0, mod.ext1, rho, mod.td},
                    {pose_manifold, pose_manifold, nullptr, nullptr}});
  }
  if (anchor.f.depth > 0.0 && mod.rgbd &&
      std::abs(1.0 / feature.rho[0] - anchor.f.depth) < depth_gate_m) {
    out->push_back(
        {std::make_unique<DepthAnchorFactor>(anchor.f.depth, mod.calib.depth.noise_sigma_m),
         mod.depth_loss.get(),
         {rho},
         {nullptr}});
  }
  double* pose_i = anchor.frame->pose;
  for (std::size_t k = 1; k < feature.obs.size(); ++k) {
    const auto& o = feature.obs[k];
    double* pose_j = o.frame->pose;
    out->push_back({std::make_unique<ReprojectionFactor>(a, o.Left(), mod.sqrt_info0),
                    mod.reprojection_loss.get(),
                    {pose_i, pose_j, mod.ext0, rho, mod.td},
                    {pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
    if (o.f.has_right && mod.stereo) {
      out->push_back(
          {std::make_unique<StereoReprojectionFactor>(a, o.Right(), mod.sqrt_info1),
           mod.reprojection_loss.get(),
           {pose_i, pose_j, mod.ext0, mod.ext1, rho, mod.td},
           {pose_manifold, pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
    }
    if (o.f.depth > 0.0 && mod.rgbd) {
      PointTransfer t;
      TransferPoint(pose_i, pose_j, mod.ext0, mod.ext0, feature.rho[0], mod.td[0], a, false, &t);
      if (std::abs(t.p_target.z() - o.f.depth) < depth_gate_m) {
        out->push_back({std::make_unique<DepthFactor>(a, o.f.depth, mod.calib.depth.noise_sigma_m),
                        mod.depth_loss.get(),
                        {pose_i, pose_j, mod.ext0, rho, mod.td},
                        {pose_manifold, pose_manifold, pose_manifold, nullptr, nullptr}});
      }
    }
  }
}

}  // namespace

void Estimator::TriangulateFeatures() {
  for (auto& [key, feature] : features_) {
    if (feature.has_depth || feature.obs.empty()) continue;
    const ModuleState& mod = *modules_[feature.module];
    const Observation& a = feature.obs.front();
    std::optional<double> z;
    if (mod.rgbd && a.f.depth > 0.0) {
      z = a.f.depth;
    } else if (mod.stereo && a.f.has_right) {
      if (auto p = TriangulateStereo(mod.TLeftRight(), a.f.xy, a.f.xy_right, kMinDepth)) {
        z = p->z();
      }
    }
    if (!z && feature.obs.size() >= 2) {
      std::vector<BearingObservation> rays;
      for (const Observation& o : feature.obs) {
        rays.push_back({CameraPose(*o.frame, feature.module), o.f.xy});
      }
      const Eigen::Vector3d d0 = rays.front().T_w_c.q * rays.front().xy.homogeneous();
      const Eigen::Vector3d d1 = rays.back().T_w_c.q * rays.back().xy.homogeneous();
      const double angle = std::acos(std::clamp(d0.normalized().dot(d1.normalized()), -1.0, 1.0));
      if (angle >= kMinTriangulationAngleRad) {
        if (auto p = TriangulateDlt(rays, kMinDepth)) z = (rays.front().T_w_c.Inverse() * *p).z();
      }
    }
    if (z && *z >= kMinDepth && *z <= kMaxDepth) {
      feature.rho[0] = 1.0 / *z;
      feature.has_depth = true;
    }
  }
}

void Estimator::Solve() {
  std::vector<FactorSpec> specs;
  for (std::size_t i = 0; i + 1 < window_.size(); ++i) {
    Frame& a = *window_[i];
    Frame& b = *window_[i + 1];
    if (a.to_next->SumDt() > kMaxImuIntervalS) continue;
    specs.push_back({std::make_unique<ImuFactor>(*a.to_next),
                     nullptr,
                     {a.pose, a.speed_bias, b.pose, b.speed_bias},
                     {}});
  }
  last_active_features_ = 0;
  for (auto& [key, feature] : features_) {
    feature.active = feature.has_depth &&
                     static_cast<int>(feature.obs.size()) >= config_.backend.min_observations;
    if (!feature.active) continue;
    ++last_active_features_;
    FeatureFactors(feature, *modules_[feature.module], &pose_manifold_,
                   config_.backend.depth_gate_m, &specs);
  }
  const bool structured = config_.backend.solver == "structured";
  if (prior_ && !structured) {
    specs.push_back(
        {std::make_unique<MarginalizationFactor>(prior_), nullptr, prior_->KeptAddresses(), {}});
  }

  // The solve runs on a copy of the states in one contiguous buffer, laid out in a fixed order
  // (frames in window order, then modules, then inverse depths in feature order). Ceres orders
  // the blocks of an elimination group by address; with heap addresses that order, and so the
  // rounding of the result, would change from process to process.
  struct Slot {
    double* state;
    int size;
    bool pose;
  };
  std::vector<Slot> slots;
  for (const auto& f : window_) {
    slots.push_back({f->pose, 7, true});
    slots.push_back({f->speed_bias, 9, false});
  }
  for (const auto& mod : modules_) {
    slots.push_back({mod->ext0, 7, true});
    if (mod->stereo) slots.push_back({mod->ext1, 7, true});
    slots.push_back({mod->td, 1, false});
  }
  const std::size_t first_depth = slots.size();
  for (auto& [key, feature] : features_) {
    if (feature.active) slots.push_back({feature.rho, 1, false});
  }
  std::size_t total = 0;
  for (const Slot& slot : slots) total += static_cast<std::size_t>(slot.size);
  std::vector<double> arena(total);
  std::unordered_map<const double*, double*> in_arena;
  std::size_t offset = 0;
  for (const Slot& slot : slots) {
    std::copy(slot.state, slot.state + slot.size, arena.data() + offset);
    in_arena.emplace(slot.state, arena.data() + offset);
    offset += static_cast<std::size_t>(slot.size);
  }

  // Both solvers take the same blocks, factors, constant blocks and bounds: Ceres (the
  // reference) or the structured solver, which eliminates the inverse depths per landmark and
  // takes the prior in information form.
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  std::optional<ceres::Problem> ceres_problem;
  ceres::Solver::Options options;
  if (structured) {
    if (!structured_problem_) structured_problem_ = std::make_unique<StructuredProblem>();
    structured_problem_->Clear();
  } else {
    ceres_problem.emplace(problem_options);
    options.linear_solver_ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  }
  for (std::size_t k = 0; k < slots.size(); ++k) {
    double* block = in_arena.at(slots[k].state);
    const bool landmark = k >= first_depth;
    if (structured) {
      structured_problem_->AddParameterBlock(block, slots[k].size,
                                             slots[k].pose ? &pose_manifold_ : nullptr, landmark);
    } else {
      ceres_problem->AddParameterBlock(block, slots[k].size,
                                       slots[k].pose ? &pose_manifold_ : nullptr);
      options.linear_solver_ordering->AddElementToGroup(block, landmark ? 0 : 1);
    }
  }
  for (FactorSpec& spec : specs) {
    for (double*& block : spec.blocks) block = in_arena.at(block);
    if (structured) {
      structured_problem_->AddResidualBlock(spec.cost.get(), spec.loss, spec.blocks);
    } else {
      ceres_problem->AddResidualBlock(spec.cost.get(), const_cast<ceres::LossFunction*>(spec.loss),
                                      spec.blocks);
    }
  }
  if (prior_ && structured) {
    std::vector<double*> prior_blocks = prior_->KeptAddresses();
    for (double*& block : prior_blocks) block = in_arena.at(block);
    structured_problem_->AddPrior(prior_.get(), prior_blocks);
  }
  const auto set_constant = [&](double* block) {
    if (structured) {
      structured_problem_->SetParameterBlockConstant(block);
    } else {
      ceres_problem->SetParameterBlockConstant(block);
    }
  };
  const double second_axis_rate =
      config_.backend.estimate_extrinsic ? SecondAxisRotationRateDegS() : 0.0;
  for (std::size_t i = 0; i < modules_.size(); ++i) {
    const ModuleState& mod = *modules_[i];
    const int module = static_cast<int>(i);
    const bool ext_free =
        config_.backend.estimate_extrinsic && ExtrinsicExcited(module, second_axis_rate);
    const bool td_free = config_.backend.estimate_td && TimeOffsetExcited(module);
    for (const double* ext : {mod.ext0, mod.ext1}) {
      const auto it = in_arena.find(ext);
      if (it == in_arena.end()) continue;
      if (ext_free) {
        ++stats_.modules[i].solves_extrinsic_free;
      } else {
        set_constant(it->second);
      }
    }
    double* td = in_arena.at(mod.td);
    if (td_free) {
      ++stats_.modules[i].solves_td_free;
      const double bound = config_.backend.td_max_offset_s;
      if (structured) {
        structured_problem_->SetParameterBounds(td, 0, mod.calib.t_d - bound,
                                                mod.calib.t_d + bound);
      } else {
        ceres_problem->SetParameterLowerBound(td, 0, mod.calib.t_d - bound);
        ceres_problem->SetParameterUpperBound(td, 0, mod.calib.t_d + bound);
      }
    } else {
      set_constant(td);
    }
  }

  const Pose3 oldest_before = ReadPose(window_.front()->pose);
  if (structured) {
    StructuredSolverOptions structured_options;
    structured_options.max_iterations = config_.backend.max_solver_iterations;
    if (!config_.sequential) structured_options.max_time_s = config_.backend.max_solver_time_s;
    const StructuredSolverSummary summary = structured_problem_->Solve(structured_options);
    last_solve_failed_ = !summary.usable;
    stats_.ceres_ms.push_back(summary.total_time_s * 1e3);
    stats_.solver_iterations.push_back(summary.iterations);
  } else {
    options.linear_solver_type = ceres::DENSE_SCHUR;
    options.trust_region_strategy_type = ceres::DOGLEG;
    options.max_num_iterations = config_.backend.max_solver_iterations;
    // A wall-clock budget makes the result depend on machine load: the deterministic
    // (sequential) mode bounds the solve by iterations only.
    if (!config_.sequential) options.max_solver_time_in_seconds = config_.backend.max_solver_time_s;
    options.num_threads = config_.backend.num_threads;
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &*ceres_problem, &summary);
    last_solve_failed_ = !summary.IsSolutionUsable();
    stats_.ceres_ms.push_back(summary.total_time_in_seconds * 1e3);
    // Ceres records the initial evaluation as iteration 0; the others are the steps.
    stats_.solver_iterations.push_back(
        summary.iterations.empty() ? 0 : static_cast<int>(summary.iterations.size()) - 1);
  }
  for (const Slot& slot : slots) {
    const double* solved = in_arena.at(slot.state);
    std::copy(solved, solved + slot.size, slot.state);
  }
  RestoreGauge(oldest_before);
}

// RMS angular rate over the window about its second principal rotation axis (from the
// gyro, bias-corrected): near zero for yaw-only motion, which leaves the extrinsic
// unobservable along the yaw axis (Yang and Shen, "Monocular visual-inertial state estimation
// with online initialization and camera-IMU extrinsic calibration", 2017).
double Estimator::SecondAxisRotationRateDegS() const {
  if (window_.size() < 2) return 0.0;
  const Eigen::Map<const Eigen::Vector3d> bg(window_.back()->speed_bias + 6);
  Eigen::Matrix3d second_moment = Eigen::Matrix3d::Zero();
  int n = 0;
  for (auto it = std::lower_bound(imu_.begin(), imu_.end(), window_.front()->t_ns,
                                  [](const ImuSample&s, std::int64_t t) { return s.t_ns < t; });
       it != imu_.end() && it->t_ns <= window_.back()->t_ns; ++it, ++n) {
    const Eigen::Vector3d w = it->gyro - bg;
    second_moment += w * w.transpose();
  }
  if (n == 0) return 0.0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(second_moment / n);
  return std::sqrt(std::max(eig.eigenvalues()(1), 0.0)) * 180.0 / M_PI;
}

bool Estimator::ExtrinsicExcited(int module, double second_axis_rate) const {
  if (second_axis_rate < config_.backend.calib_min_rotation_rate_deg_s) return false;
  int long_tracks = 0;
  for (const auto& [key, feature] : features_) {
    if (feature.module == module && feature.active &&
        static_cast<int>(feature.obs.size()) >= config_.backend.calib_min_track_length) {
      ++long_tracks;
    }
  }
  return long_tracks >= config_.backend.calib_min_long_tracks;
}

// t_d moves an observation by velocity * t_d (eq. 1), so it is observable only while the
// image moves: the median speed of the module's tracked features (new ones have no velocity
// yet) over the window must reach the gate. Observations attached to another camera's state
// count too: they are compensated by t_d in the same way.
bool Estimator::TimeOffsetExcited(int module) const {
  std::vector<double> speeds;
  for (const auto& [key, feature] : features_) {
    if (feature.module != module) continue;
    for (const Observation& o : feature.obs) {
      if (!o.f.velocity.isZero()) {
        speeds.push_back(o.f.velocity.norm());
      }
    }
  }
  if (speeds.empty()) return false;
  const auto mid = speeds.begin() + static_cast<std::ptrdiff_t>(speeds.size() / 2);
  std::nth_element(speeds.begin(), mid, speeds.end());
  return *mid * modules_[module]->focal0 >= config_.backend.td_min_feature_speed_px_s;
}

// A frame's state lives at stamp + t_d. When the t_d estimate has moved, the camera's states
// that the prior does not hold (their values are fixed in it) move to the new time: the state
// is shifted along the IMU motion, each observation's time compensation is re-based, and the
// window and every feature's observations are re-sorted, the IMU intervals around moved states
// re-integrated. The oldest state stays: the gauge and the IMU buffer start there.
void Estimator::RetimeFrames() {
  if (!config_.backend.estimate_td || window_.size() < 2 || imu_.empty()) return;
  std::unordered_set<const double*> in_prior;
  if (prior_) {
    for (const auto& b : prior_->kept_blocks()) in_prior.insert(b.address);
  }
  bool moved = false;
  for (std::size_t i = 1; i < window_.size(); ++i) {
    Frame& f = *window_[i];
    if (in_prior.count(f.pose)) continue;
    const std::int64_t target = f.stamp_ns + SecToNs(modules_[f.module]->td[0]);
    if (std::llabs(target - f.t_ns) < kRetimeNs) continue;
    // Keep states apart (an IMU interval needs a positive length) and inside the IMU data.
    bool clear = target > window_.front()->t_ns + kMinStateIntervalNs && target <= imu_.back().t_ns;
    for (const auto& g : window_) {
      if (g.get() != &f && std::llabs(g->t_ns - target) < kMinStateIntervalNs) clear = false;
    }
    if (!clear) continue;
    const auto at = std::lower_bound(imu_.begin(), imu_.end(), f.t_ns,
                                     [](const ImuSample& a, std::int64_t t) { return a.t_ns < t; });
    const ImuSample& sample = at == imu_.end() ? imu_.back() : *at;
    const double dt = NsToSec(target - f.t_ns);
    ImuState state = f.State();
    const Eigen::Vector3d a_w = state.q * (sample.accel - state.ba) + gravity_w_;
    state.p += state.v * dt + 0.5 * a_w * dt * dt;
    state.v += a_w * dt;
    state.q = (state.q * ExpSO3((sample.gyro - state.bg) * dt)).normalized();
    f.SetState(state);
    for (const auto& key : f.keys) {
      const auto it = features_.find(key);  // keys of removed features (outliers) stay behind
      if (it == features_.end()) continue;
      for (Observation& o : it->second.obs) {
        if (o.frame == &f) o.dt_to_state -= dt;
      }
    }
    f.t_ns = target;
    f.to_next.reset();
    ++stats_.modules[f.module].frames_retimed;
    moved = true;
  }
  if (!moved) return;
  std::stable_sort(window_.begin(), window_.end(),
                   [](const auto& a, const auto& b) { return a->t_ns < b->t_ns; });
  for (auto& [key, feature] : features_) {
    if (feature.obs.empty()) continue;
    const Frame* anchor = feature.obs.front().frame;
    std::stable_sort(
        feature.obs.begin(), feature.obs.end(),
        [](const Observation& a, const Observation& b) { return a.frame->t_ns < b.frame->t_ns; });
    if (feature.obs.front().frame != anchor) feature.has_depth = false;  // new anchor
  }
  EnsureImuIntervals();
}

void Estimator::RestoreGauge(const Pose3& oldest_before) {
  // Position and yaw are unobservable in VIO (the cost is invariant to them), so the solver
  // may move the whole window along them: weak, numerically noisy prior directions are then
  // the only thing deciding where it goes. Undo that motion (as VINS-Mono does after each
  // solve) so consecutive outputs share one world frame: a rotation about gravity and a
  // translation that put the oldest frame back where it was.
  const Pose3 oldest_after = ReadPose(window_.front()->pose);
  const Eigen::Vector3d x_before = oldest_before.q * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x_after = oldest_after.q * Eigen::Vector3d::UnitX();
  const double yaw = std::atan2(x_before.y(), x_before.x()) - std::atan2(x_after.y(), x_after.x());
  const Eigen::Quaterniond R(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  for (const auto& f : window_) {
    ImuState s = f->State();
    s.p = R * (s.p - oldest_after.p) + oldest_before.p;
    s.q = (R * s.q).normalized();
    s.v = R * s.v;
    f->SetState(s);
  }
}

void Estimator::RejectOutliers() {
  const double threshold = config_.backend.outlier_reprojection_px;
  for (auto it = features_.begin(); it != features_.end();) {
    Feature& feature = it->second;
    const ModuleState& mod = *modules_[feature.module];
    if (feature.has_depth &&
        (feature.rho[0] <= 1.0 / kMaxDepth || feature.rho[0] > 1.0 / kMinDepth)) {
      feature.has_depth = false;
    }
    if (!feature.active || !feature.has_depth) {
      ++it;
      continue;
    }
    const TimedObservation a = feature.obs.front().Left();
    const double* pose_i = feature.obs.front().frame->pose;
    int bad = 0;
    for (std::size_t k = 1; k < feature.obs.size(); ++k) {
      const Observation& o = feature.obs[k];
      PointTransfer t;
      TransferPoint(pose_i, o.frame->pose, mod.ext0, mod.ext0, feature.rho[0], mod.td[0], a, false,
                    &t);
      const double err =
          t.p_target.z() <= 0.0
              ? std::numeric_limits<double>::infinity()
              : (t.p_target.head<2>() / t.p_target.z() - o.Left().AtStateTime(mod.td[0])).norm() *
                    mod.focal0;
      if (err > threshold) ++bad;
    }
    // A feature whose reprojection fails in several frames is a wrong track or a wrong depth:
    // forget its depth so the next solve re-triangulates it from its observations, or removes
    // it when it keeps failing.
    if (bad > 0 && 2 * bad >= static_cast<int>(feature.obs.size()) - 1) {
      it = features_.erase(it);
      continue;
    }
    if (bad > 0) feature.has_depth = false;
    ++it;
  }
}

bool Estimator::DetectFailure() {
  if (last_solve_failed_) {
    spdlog::warn("failure: the solver returned no usable solution");
    return true;
  }
  for (const auto& f : window_) {
    const ImuState s = f->State();
    if (!s.p.allFinite() || !s.v.allFinite() || s.v.norm() > kMaxSpeed ||
        s.ba.norm() > kMaxAccelBias || s.bg.norm() > kMaxGyroBias) {
      spdlog::warn("failure: implausible state (|v| {:.1f} m/s, |b_a| {:.2f}, |b_g| {:.3f})",
                   s.v.norm(), s.ba.norm(), s.bg.norm());
      return true;
    }
  }
  // A jump of the newest state from the last output beyond what the vehicle can move.
  const Frame& newest = *window_.back();
  if (last_output_ && newest.t_ns > last_output_->t_ns) {
    const ImuState s = newest.State();
    const double dt = NsToSec(newest.t_ns - last_output_->t_ns);
    const double jump = (s.p - last_output_->state.p).norm();
    const double turn = LogSO3(last_output_->state.q.conjugate() * s.q).norm();
    if (jump > kMaxJumpM + kMaxSpeed * dt || turn > kMaxTurnRad + kMaxTurnRate * dt) {
      spdlog::warn("failure: pose jump of {:.2f} m / {:.1f} deg in {:.3f} s", jump,
                   turn * 180.0 / M_PI, dt);
      return true;
    }
  }
  // Too few landmarks constrain the window for too long: it is IMU dead reckoning.
  if (last_active_features_ < kMinActiveFeatures) {
    if (few_features_since_ns_ < 0) few_features_since_ns_ = newest.t_ns;
    if (NsToSec(newest.t_ns - few_features_since_ns_) > kMaxStarvedS) {
      spdlog::warn("failure: fewer than {} landmarks for {:.1f} s", kMinActiveFeatures,
                   kMaxStarvedS);
      return true;
    }
  } else {
    few_features_since_ns_ = -1;
  }
  return false;
}

void Estimator::Reset() {
  StartDeadReckoningAnchor();
  window_.clear();
  features_.clear();
  prior_.reset();
  initialized_ = false;
  last_alignment_.clear();
  few_features_since_ns_ = -1;
  last_solve_failed_ = false;
}

// Re-initialization builds a new gravity-aligned world frame whose yaw and origin are
// arbitrary. To continue the output in the old one, keep the last output state (it passed the
// failure checks) and the IMU since; when the window re-initializes, the IMU carries that
// state to the new window and fixes the new frame's yaw and origin (ContinueWorldFrame).
void Estimator::StartDeadReckoningAnchor() { reset_anchor_ = last_output_; }

void Estimator::ContinueWorldFrame(const std::vector<Frame*>& frames) {
  if (!reset_anchor_) return;
  const FrameEstimate anchor = *reset_anchor_;
  reset_anchor_.reset();
  Frame& target = *frames.back();
  if (target.t_ns <= anchor.t_ns || NsToSec(target.t_ns - anchor.t_ns) > kMaxDeadReckoningS ||
      imu_.empty() || imu_.front().t_ns > anchor.t_ns) {
    spdlog::warn("re-initialized in a new world frame (no IMU bridge to the last estimate)");
    return;
  }
  auto it = std::lower_bound(imu_.begin(), imu_.end(), anchor.t_ns,
                             [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; });
  ImuSample start = *it;
  if (it != imu_.begin() && it->t_ns > anchor.t_ns)
    start = InterpolateImu(*(it - 1), *it, anchor.t_ns);
  start.t_ns = anchor.t_ns;
  ImuPropagator propagator(gravity_w_);
  propagator.Reset(anchor.state, start);
  for (; it != imu_.end() && it->t_ns < target.t_ns; ++it) propagator.Propagate(*it);
  if (it != imu_.end()) {
    propagator.Propagate(it == imu_.begin() ? *it : InterpolateImu(*(it - 1), *it, target.t_ns));
  }
  const ImuState& bridged = propagator.State();
  const ImuState now = target.State();
  const auto yaw = [](const Eigen::Quaterniond& q) {
    const Eigen::Matrix3d R = q.toRotationMatrix();
    return std::atan2(R(1, 0), R(0, 0));
  };
  const Eigen::Quaterniond R_old_new(
      Eigen::AngleAxisd(yaw(bridged.q) - yaw(now.q), Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d t_old_new = bridged.p - R_old_new * now.p;
  for (const auto& f : window_) {
    ImuState s = f->State();
    s.p = R_old_new * s.p + t_old_new;
    s.q = (R_old_new * s.q).normalized();
    s.v = R_old_new * s.v;
    f->SetState(s);
  }
  spdlog::info("re-initialized in the previous world frame after {:.2f} s of dead reckoning",
               NsToSec(target.t_ns - anchor.t_ns));
}

void Estimator::UpdateLinearization() {
  for (const auto& f : window_) {
    if (!f->to_next) continue;
    const Eigen::Map<const Eigen::Vector3d> ba(f->speed_bias + 3), bg(f->speed_bias + 6);
    if ((ba - f->to_next->LinearizedBa()).norm() > kRepropagateBa ||
        (bg - f->to_next->LinearizedBg()).norm() > kRepropagateBg) {
      f->to_next->Repropagate(ba, bg);
    }
  }
}

void Estimator::TrimImuBuffer() {
  // Keep the samples needed to rebuild any interval of the window (and one before it).
  std::int64_t keep_from =
      window_.empty() ? imu_.back().t_ns - SecToNs(1.0) : window_.front()->t_ns - SecToNs(0.1);
  // ... and, after a reset, the samples since the last estimate while they can still bridge it.
  if (reset_anchor_) {
    if (NsToSec(imu_.back().t_ns - reset_anchor_->t_ns) > kMaxDeadReckoningS) {
      reset_anchor_.reset();
    } else {
      keep_from = std::min(keep_from, reset_anchor_->t_ns - SecToNs(0.1));
    }
  }
  const auto first =
      std::lower_bound(imu_.begin(), imu_.end(), keep_from,
                       [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; });
  // Erase in chunks so the buffer is not shifted on every frame.
  if (first - imu_.begin() > 400) imu_.erase(imu_.begin(), first);
}

void Estimator::RemoveObservationsOf(const Frame* frame, bool transfer_depth) {
  for (const auto& key : frame->keys) {
    auto it = features_.find(key);
    if (it == features_.end()) continue;
    Feature& feature = it->second;
    auto& obs = feature.obs;
    const auto pos = std::find_if(obs.begin(), obs.end(),
                                  [&](const Observation& o) { return o.frame == frame; });
    if (pos == obs.end()) continue;
    if (pos == obs.begin()) {
      // The anchor leaves: move the depth into the next observation's camera (same module).
      if (transfer_depth && feature.has_depth && obs.size() >= 2) {
        const ModuleState& mod = *modules_[feature.module];
        PointTransfer t;
        TransferPoint(obs[0].frame->pose, obs[1].frame->pose, mod.ext0, mod.ext0, feature.rho[0],
                      mod.td[0], obs[0].Left(), false, &t);
        if (t.p_target.z() >= kMinDepth && t.p_target.z() <= kMaxDepth) {
          feature.rho[0] = 1.0 / t.p_target.z();
        } else {
          feature.has_depth = false;
        }
      } else {
        feature.has_depth = false;
      }
    }
    obs.erase(pos);
    if (obs.empty()) features_.erase(it);
  }
}

void Estimator::MarginalizeOldest() {
  Frame* oldest = window_.front().get();
  Frame* next = window_[1].get();
  std::vector<FactorSpec> specs;
  std::vector<const double*> marginalize = {oldest->pose, oldest->speed_bias};
  const MarginalizationOptions options = PriorOptions();
  if (prior_ && options.square_root) {
    specs.push_back({std::make_unique<MarginalizationFactor>(prior_), nullptr, {}, {}});
  }
  if (oldest->to_next->SumDt() <= kMaxImuIntervalS) {
    specs.push_back({std::make_unique<ImuFactor>(*oldest->to_next),
                     nullptr,
                     {oldest->pose, oldest->speed_bias, next->pose, next->speed_bias},
                     {&pose_manifold_, nullptr, &pose_manifold_, nullptr}});
  }
  for (const auto& key : oldest->keys) {
    const auto it = features_.find(key);
    if (it == features_.end()) continue;
    const Feature& feature = it->second;
    if (!feature.active || !feature.has_depth || feature.obs.front().frame != oldest) continue;
    const std::size_t before = specs.size();
    FeatureFactors(feature, *modules_[feature.module], &pose_manifold_,
                   config_.backend.depth_gate_m, &specs);
    // A landmark that lost its other observations since the last solve (a dropped frame) has
    // no factor left: the Schur complement needs every marginalized block constrained.
    if (specs.size() > before) marginalize.push_back(feature.rho);
  }
  std::vector<MarginalizationResidual> residuals;
  if (prior_ && !options.square_root) {
    residuals.push_back(MarginalizationFactor::InformationResidual(*prior_));
  }
  for (FactorSpec& s : specs) {
    if (auto* prior_factor = dynamic_cast<MarginalizationFactor*>(s.cost.get())) {
      residuals.push_back(prior_factor->AsResidual());
    } else {
      residuals.push_back({s.cost.get(), s.loss, s.blocks, s.manifolds});
    }
  }
  try {
    prior_ = MarginalizationPrior::Build(residuals, marginalize, options);
  } catch (const Error& e) {
    spdlog::warn("marginalization failed ({}); continuing without a prior", e.what());
    prior_.reset();
  }
  ++stats_.modules[oldest->module].frames_marginalized;
  RemoveObservationsOf(oldest, true);
  window_.erase(window_.begin());
}

void Estimator::DropFrame(Frame* frame) {
  if (prior_) {
    std::vector<const double*> marginalize;
    for (const auto& b : prior_->kept_blocks()) {
      if (b.address == frame->pose || b.address == frame->speed_bias)
        marginalize.push_back(b.address);
    }
    if (!marginalize.empty()) {
      // The frame is already part of the prior: Schur-complement it out of the prior rather
      // than deleting information the prior holds about its neighbours.
      const MarginalizationOptions options = PriorOptions();
      std::optional<MarginalizationFactor> factor;
      if (options.square_root) factor.emplace(prior_);
      const MarginalizationResidual input =
          factor ? factor->AsResidual() : MarginalizationFactor::InformationResidual(*prior_);
      const bool everything = marginalize.size() == prior_->kept_blocks().size();
      try {
        prior_ = everything ? nullptr : MarginalizationPrior::Build({input}, marginalize, options);
      } catch (const Error& e) {
        spdlog::warn("marginalizing a dropped frame out of the prior failed ({})", e.what());
        prior_.reset();
      }
    }
  }
  ++stats_.modules[frame->module].frames_discarded;
  RemoveObservationsOf(frame, true);
  const int i = FrameIndex(frame);
  window_.erase(window_.begin() + i);
  EnsureImuIntervals();
}

bool Estimator::TryInitialize() {
  const BackendOptions& opt = config_.backend;
  // The initializing camera: the stereo / RGB-D module with the most frames in the window, or
  // the monocular one with the most frames when the rig has no metric depth.
  const bool any_metric = std::any_of(modules_.begin(), modules_.end(),
                                      [](const auto& m) { return m->stereo || m->rgbd; });
  int primary = -1;
  int best = 0;
  for (std::size_t m = 0; m < modules_.size(); ++m) {
    if (any_metric && !modules_[m]->stereo && !modules_[m]->rgbd) continue;
    const int n =
        static_cast<int>(std::count_if(window_.begin(), window_.end(), [&](const auto& f) {
          return f->module == static_cast<int>(m);
        }));
    if (n > best) {
      best = n;
      primary = static_cast<int>(m);
    }
  }
  // A camera slower than the others may never have init_min_frames frames in a full window.
  const bool full = static_cast<int>(window_.size()) >= opt.window_size;
  if (primary < 0 || best < (full ? std::min(opt.init_min_frames, 4) : opt.init_min_frames)) {
    return false;
  }
  std::vector<Frame*> frames;
  for (const auto& f : window_) {
    if (f->module == primary) frames.push_back(f.get());
  }
  // A metric camera needs few frames; a monocular one needs all the parallax and acceleration
  // the window holds for the scale.
  if (any_metric && static_cast<int>(frames.size()) > opt.init_min_frames) {
    frames.erase(frames.begin(), frames.end() - opt.init_min_frames);
  }
  std::vector<Pose3> T_c0_c;
  if (!(any_metric ? MetricCameraPoses(primary, frames, &T_c0_c)
                   : MonocularCameraPoses(frames, &T_c0_c))) {
    return false;
  }

  // Preintegrations between consecutive frames of the initializing camera, then gyro bias from
  // the (scale-free) rotations, then velocities, gravity and, for a monocular camera, the scale.
  const ModuleState& mod = *modules_[primary];
  std::vector<Preintegration> pre;
  for (std::size_t k = 0; k + 1 < frames.size(); ++k) {
    pre.push_back(Preintegration::FromSamples(imu_, frames[k]->t_ns, frames[k + 1]->t_ns,
                                              Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                              noise_, gravity_w_));
  }
  const Pose3 T_b_c = ReadPose(mod.ext0);
  const Pose3 T_c_b = T_b_c.Inverse();
  std::vector<AlignmentFrame> align(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const Pose3 T_r_b = T_b_c * T_c0_c[k] * T_c_b;
    align[k] = {T_r_b.q, T_r_b.p, k + 1 < frames.size() ? &pre[k] : nullptr};
  }
  const Eigen::Vector3d bg = SolveGyroBias(align);
  for (Preintegration& p : pre) p.Repropagate(Eigen::Vector3d::Zero(), bg);
  AlignmentOptions align_options;
  align_options.gravity_magnitude = rig_.imu.gravity_magnitude;
  std::vector<Eigen::Vector3d> v_r;
  Eigen::Vector3d g_r;
  if (any_metric) {
    const AlignmentResult result = VisualInertialAlignment(align, bg, align_options);
    if (!result.ok) {
      spdlog::debug("initialization: {}", result.failure);
      return false;
    }
    v_r = result.v_r;
    g_r = result.g_r;
  } else if (!MonocularAlignment(T_c0_c, T_b_c, pre, bg, &align, &v_r, &g_r) ||
             !ConsistentWithPreviousAlignment(frames, align, g_r)) {
    return false;
  }
  ApplyInitialization(frames, align, v_r, g_r, bg);
  spdlog::info("initialized at t = {:.3f} s from {} frames of '{}' (bg = [{:.4f} {:.4f} {:.4f}])",
               NsToSec(window_.back()->t_ns), frames.size(), mod.calib.id, bg.x(), bg.y(), bg.z());
  TriangulateFeatures();
  Solve();
  RejectOutliers();
  return true;
}

bool Estimator::MetricCameraPoses(int module, const std::vector<Frame*>& frames,
                                  std::vector<Pose3>* T_c0_c) const {
  // PnP of each frame against the previous frame's stereo / depth points, chained.
  const ModuleState& mod = *modules_[module];
  const int min_inliers = config_.backend.init_min_inliers;
  T_c0_c->assign(frames.size(), Pose3());
  const double pnp_threshold = 2.0 / mod.focal0;
  for (std::size_t k = 1; k < frames.size(); ++k) {
    std::vector<cv::Point3d> points;
    std::vector<cv::Point2d> pixels;
    for (const auto& key : frames[k]->keys) {
      const auto it = features_.find(key);
      if (it == features_.end() || key.first != module) continue;
      const Observation* prev = nullptr;
      const Observation* cur = nullptr;
      for (const Observation& o : it->second.obs) {
        if (o.frame == frames[k - 1]) prev = &o;
        if (o.frame == frames[k]) cur = &o;
      }
      if (!prev || !cur) continue;
      std::optional<Eigen::Vector3d> p;
      if (mod.rgbd && prev->f.depth > 0.0) {
        p = Eigen::Vector3d(prev->f.xy.homogeneous()) * prev->f.depth;
      } else if (mod.stereo && prev->f.has_right) {
        p = TriangulateStereo(mod.TLeftRight(), prev->f.xy, prev->f.xy_right, kMinDepth);
      }
      if (!p || p->z() > kMaxDepth) continue;
      const Eigen::Vector3d p0 = (*T_c0_c)[k - 1] * *p;
      points.emplace_back(p0.x(), p0.y(), p0.z());
      pixels.emplace_back(cur->f.xy.x(), cur->f.xy.y());
    }
    if (static_cast<int>(points.size()) < min_inliers) return false;
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    const bool ok = cv::solvePnPRansac(points, pixels, cv::Mat::eye(3, 3, CV_64F), cv::Mat(), rvec,
                                       tvec, false, 100, pnp_threshold, 0.99, inliers);
    if (!ok || static_cast<int>(inliers.size()) < min_inliers) return false;
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix3d R_c_c0;
    Eigen::Vector3d t_c_c0;
    cv::cv2eigen(R, R_c_c0);
    cv::cv2eigen(tvec, t_c_c0);
    (*T_c0_c)[k] = Pose3(Eigen::Quaterniond(R_c_c0), t_c_c0).Inverse();
  }
  return true;
}

bool Estimator::MonocularCameraPoses(const std::vector<Frame*>& frames,
                                     std::vector<Pose3>* T_c0_c) const {
  // Visual SfM up to scale over the camera's frames (VINS-Mono sec. V-A).
  std::vector<SfmFrame> sfm(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) sfm[k].features = frames[k]->own;
  SfmOptions options;
  options.ransac_threshold = 1.0 / modules_[frames.front()->module]->focal0;
  const SfmResult result = SolveMonocularSfm(sfm, options);
  if (!result.ok) {
    spdlog::debug("monocular initialization: {}", result.failure);
    return false;
  }
  *T_c0_c = result.T_c0_c;
  return true;
}

// A monocular alignment is accepted only when the next attempt, over a window shifted by at
// least one frame, agrees with it: the metric distance between the frames both windows share
// and the gravity direction in the body frame. One window's alignment can pass every check
// and still carry a scale error of a few percent (weak excitation, a bad SfM); the estimator
// then starts from it and keeps part of that error.
bool Estimator::ConsistentWithPreviousAlignment(const std::vector<Frame*>& frames,
                                                const std::vector<AlignmentFrame>& align,
                                                const Eigen::Vector3d& g_r) {
  std::vector<AlignedFrame> current;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    current.push_back({frames[k]->id, align[k].p_r_b, align[k].q_r_b.conjugate() * g_r});
  }
  const AlignedFrame* first_old = nullptr;
  const AlignedFrame* first_new = nullptr;
  const AlignedFrame* last_old = nullptr;
  const AlignedFrame* last_new = nullptr;
  for (const AlignedFrame& a : current) {
    for (const AlignedFrame& b : last_alignment_) {
      if (a.id != b.id) continue;
      if (!first_new) {
        first_new = &a;
        first_old = &b;
      }
      last_new = &a;
      last_old = &b;
    }
  }
  bool consistent = false;
  if (first_new && first_new != last_new) {
    const double d_old = (last_old->p_r_b - first_old->p_r_b).norm();
    const double d_new = (last_new->p_r_b - first_new->p_r_b).norm();
    const double gravity_angle = std::acos(
        std::clamp(last_old->g_b.normalized().dot(last_new->g_b.normalized()), -1.0, 1.0));
    consistent = d_old >= kMinAlignmentBaseline &&
                 std::abs(d_new - d_old) <= kMaxAlignmentScaleChange * d_old &&
                 gravity_angle <= kMaxAlignmentGravityChangeRad;
    spdlog::debug("monocular alignment check: baseline {:.3f} -> {:.3f} m, gravity {:.2f} deg",
                  d_old, d_new, gravity_angle * 180.0 / M_PI);
  }
  last_alignment_ = std::move(current);
  return consistent;
}

bool Estimator::MonocularAlignment(const std::vector<Pose3>& T_c0_c, const Pose3& T_b_c,
                                   const std::vector<Preintegration>& pre,
                                   const Eigen::Vector3d& bg, std::vector<AlignmentFrame>* align,
                                   std::vector<Eigen::Vector3d>* v_r, Eigen::Vector3d* g_r) const {
  std::vector<const Preintegration*> intervals;
  for (const Preintegration& p : pre) intervals.push_back(&p);
  AlignmentOptions options;
  options.gravity_magnitude = rig_.imu.gravity_magnitude;
  const ScaledAlignmentResult result =
      ScaledVisualInertialAlignment(T_c0_c, T_b_c, intervals, bg, options);
  if (!result.ok) {
    spdlog::debug("monocular alignment: {}", result.failure);
    return false;
  }
  // Metric body positions: p_r_bk = s R_b_c p_c0_ck + p_b_c - R_r_bk p_b_c.
  for (std::size_t k = 0; k < align->size(); ++k) {
    AlignmentFrame& a = (*align)[k];
    a.p_r_b = result.scale * (T_b_c.q * T_c0_c[k].p) + T_b_c.p - a.q_r_b * T_b_c.p;
  }
  *v_r = result.v_r;
  *g_r = result.g_r;
  return true;
}

void Estimator::ApplyInitialization(const std::vector<Frame*>& frames,
                                    const std::vector<AlignmentFrame>& align,
                                    const std::vector<Eigen::Vector3d>& v_r,
                                    const Eigen::Vector3d& g_r, const Eigen::Vector3d& bg) {
  const BackendOptions& opt = config_.backend;
  const Eigen::Quaterniond R_w_r = GravityAlignedRotation(g_r);
  // States of the initializing frames; frames older than the first are left out, frames of
  // other cameras in between are predicted by the IMU from their predecessor.
  while (window_.front().get() != frames.front()) {
    RemoveObservationsOf(window_.front().get(), false);
    window_.erase(window_.begin());
  }
  for (const auto& f : window_) {
    f->has_state = false;
    Eigen::Map<Eigen::Vector3d> ba_f(f->speed_bias + 3), bg_f(f->speed_bias + 6);
    ba_f.setZero();
    bg_f = bg;
    f->to_next.reset();
  }
  EnsureImuIntervals();
  for (std::size_t k = 0; k < frames.size(); ++k) {
    ImuState s;
    s.q = (R_w_r * align[k].q_r_b).normalized();
    s.p = R_w_r * align[k].p_r_b;
    s.v = R_w_r * v_r[k];
    s.bg = bg;
    frames[k]->SetState(s);
  }
  for (const auto& f : window_) {
    if (!f->has_state) PredictState(f.get());
  }
  ContinueWorldFrame(frames);
  for (auto& [key, feature] : features_) feature.has_depth = false;
  // The window's first prior: the biases of its oldest frame.
  const BiasPriorFactor bias_prior(Eigen::Vector3d::Zero(), bg, opt.init_accel_bias_sigma,
                                   opt.init_gyro_bias_sigma);
  prior_ = MarginalizationPrior::Build(
      {{&bias_prior, nullptr, {window_.front()->speed_bias}, {nullptr}}}, {}, PriorOptions());
  initialized_ = true;
}

}  // namespace vinsm::backend
