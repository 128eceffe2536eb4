#include "initializer.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "pnp.h"
#include "rest_detector.h"
#include "vinsm/backend/factors/bias_prior_factor.h"
#include "vinsm/backend/factors/triangulation.h"
#include "vinsm/backend/sfm_initialization.h"
#include "vinsm/core/time.h"

namespace vinsm::backend {
namespace {

std::pair<int, double> SharedParallax(const Frame& a_frame, const Frame& b_frame) {
  // Mean parallax of the features two frames share (as IsKeyframe measures it), in degrees.
  double sum = 0.0;
  int common = 0;
  ForEachSharedFeature(a_frame, b_frame, [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    sum += (a - b).norm();
    ++common;
  });
  return {common, common > 0 ? std::atan(sum / common) * 180.0 / M_PI : 0.0};
}

std::string DescribeRest(const RestCheck& r) {
  if (!r.imu_covered) return "the IMU does not cover the rest window yet";
  if (!r.imu_still) {
    return fmt::format(
        "IMU not at rest (specific force deviation {:.3f} m/s^2, rate deviation {:.4f} rad/s, mean "
        "rate "
        "{:.4f} rad/s, |mean specific force| {:.3f} m/s^2)",
        r.accel_deviation, r.gyro_deviation, r.mean_gyro.norm(), r.mean_accel.norm());
  }
  if (r.voting_cameras == 0) return "no camera tracks enough features across the rest window";
  return fmt::format("{} of {} camera(s) see the features move (median up to {:.2f} px)",
                     r.moving_cameras, r.voting_cameras, r.max_disparity_px);
}

}  // namespace

bool Initializer::TryInitialize() {
  const BackendOptions& opt = s_.config.backend;
  if (opt.static_init && TryStaticInitialize()) return true;
  // The initializing camera: among the stereo / RGB-D modules (or the monocular ones when the
  // rig has no metric depth), the one whose first and last window frames share the most
  // features, or for monocular cameras with enough of them, the one with the most parallax.
  // The count of frames alone would keep choosing a camera that sees nothing (a black wall).
  const bool any_metric = std::any_of(s_.modules.begin(), s_.modules.end(),
                                      [](const auto& m) { return m->stereo || m->rgbd; });
  int primary = -1;
  int best = 0;
  double best_score = -1.0;
  for (std::size_t m = 0; m < s_.modules.size(); ++m) {
    if (any_metric && !s_.modules[m]->stereo && !s_.modules[m]->rgbd) continue;
    const Frame* first = nullptr;
    const Frame* last = nullptr;
    int n = 0;
    for (const auto& f : s_.window) {
      if (f->module != static_cast<int>(m)) continue;
      if (!first) first = f.get();
      last = f.get();
      ++n;
    }
    if (n == 0) continue;
    const auto [common, parallax] = SharedParallax(*first, *last);
    // Features shared first to last rank the cameras; past init_min_features a monocular
    // camera ranks by parallax (the SfM's need), offset so it always beats a smaller count.
    const double score = !any_metric && common >= opt.init_min_features
                             ? 1e6 + parallax
                             : static_cast<double>(common) + 1e-3 * n;
    if (score > best_score) {
      best_score = score;
      best = n;
      primary = static_cast<int>(m);
    }
  }
  // A camera slower than the others may never have init_min_frames frames in a full window.
  const bool full = static_cast<int>(s_.window.size()) >= opt.window_size;
  const int needed = full ? std::min(opt.init_min_frames, 4) : opt.init_min_frames;
  if (primary < 0) return false;
  if (best < needed) {
    return Reject(primary, 0, "frames",
                  fmt::format("{} frames in the window, {} needed", best, needed));
  }
  std::vector<Frame*> frames;
  for (const auto& f : s_.window) {
    if (f->module == primary) frames.push_back(f.get());
  }
  // A metric camera needs few frames; a monocular one needs all the parallax and acceleration
  // the window holds for the scale.
  if (any_metric && static_cast<int>(frames.size()) > opt.init_min_frames) {
    frames.erase(frames.begin(), frames.end() - opt.init_min_frames);
  }
  RecordAttempt(primary, frames);
  std::vector<Pose3> T_c0_c;
  std::string why;
  if (!(any_metric ? MetricCameraPoses(primary, frames, &T_c0_c, &why)
                   : MonocularCameraPoses(frames, &T_c0_c, &why))) {
    return Reject(primary, 1, any_metric ? "pnp" : "sfm", why);
  }

  // Preintegrations between consecutive frames of the initializing camera, then gyro bias from
  // the (scale-free) rotations, then velocities, gravity and, for a monocular camera, the scale.
  const ModuleState& mod = *s_.modules[primary];
  std::vector<Preintegration> pre;
  for (std::size_t k = 0; k + 1 < frames.size(); ++k) {
    pre.push_back(Preintegration::FromSamples(s_.imu, frames[k]->t_ns, frames[k + 1]->t_ns,
                                              Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                              s_.noise, s_.gravity_w));
  }
  const Pose3 T_b_c = ReadPoseBlock(mod.ext0);
  const Pose3 T_c_b = T_b_c.Inverse();
  std::vector<AlignmentFrame> align(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const Pose3 T_r_b = T_b_c * T_c0_c[k] * T_c_b;
    align[k] = {T_r_b.q, T_r_b.p, k + 1 < frames.size() ? &pre[k] : nullptr};
  }
  const Eigen::Vector3d bg = SolveGyroBias(align);
  // The HealthMonitor would reset such a state at once, after the bias had corrupted the
  // velocities and gravity of the alignment; wait for better frames instead.
  if (!(bg.norm() <= opt.init_max_gyro_bias)) {
    return Reject(primary, 2, "gyro bias",
                  fmt::format("gyroscope bias fit {:.3f} rad/s, at most {} allowed", bg.norm(),
                              opt.init_max_gyro_bias));
  }
  for (Preintegration& p : pre) p.Repropagate(Eigen::Vector3d::Zero(), bg);
  AlignmentOptions align_options;
  align_options.gravity_magnitude = s_.rig.imu.gravity_magnitude;
  std::vector<Eigen::Vector3d> v_r;
  Eigen::Vector3d g_r;
  if (any_metric) {
    const AlignmentResult result = VisualInertialAlignment(align, bg, align_options);
    if (!result.ok) {
      spdlog::debug("initialization: {}", result.failure);
      return Reject(primary, 2, "alignment", result.failure);
    }
    v_r = result.v_r;
    g_r = result.g_r;
  } else if (!MonocularAlignment(T_c0_c, T_b_c, pre, bg, &align, &v_r, &g_r, &why)) {
    return Reject(primary, 2, "alignment", why);
  } else if (!ConsistentWithPreviousAlignment(frames, align, g_r, &why)) {
    return Reject(primary, 3, "consistency", why);
  }
  ApplyInitialization(frames, align, v_r, g_r, bg);
  spdlog::info(
      "initialized (dynamic) at t = {:.3f} s from {} frames of '{}' (bg = [{:.4f} {:.4f} {:.4f}])",
      NsToSec(s_.window.back()->t_ns), frames.size(), mod.calib.id, bg.x(), bg.y(), bg.z());
  RecordSuccess(false, primary < 32 ? 1u << primary : 0u);
  sliding_.TriangulateFeatures();
  builder_.Solve();
  health_.RejectOutliers();
  return true;
}

// At rest the IMU alone gives the state (OpenVINS' StaticInitializer): the mean specific force
// is -g in the body frame (roll and pitch), the mean rate is the gyro bias, the velocity is
// zero, and every frame of the rest window has the newest frame's pose. Landmarks with a
// stereo / depth measurement triangulate at once; monocular ones when motion brings parallax,
// while zero-velocity factors hold the window still.
bool Initializer::TryStaticInitialize() {
  const BackendOptions& opt = s_.config.backend;
  const std::int64_t t_ns = s_.window.back()->t_ns;
  const RestCheck rest = CheckRest(s_, t_ns);
  ++report_.static_attempts;
  if (!rest.at_rest()) {
    report_.static_reason = DescribeRest(rest);
    spdlog::debug("static initialization at t = {:.3f} s: {}", NsToSec(t_ns),
                  report_.static_reason);
    return false;
  }
  std::vector<Frame*> frames;
  for (const auto& f : s_.window) {
    if (f->t_ns >= t_ns - SecToNs(opt.rest_window_s)) frames.push_back(f.get());
  }
  const Eigen::Vector3d g_b = -rest.mean_accel.normalized() * s_.rig.imu.gravity_magnitude;
  const std::vector<AlignmentFrame> align(
      frames.size(), {Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), nullptr});
  const std::vector<Eigen::Vector3d> v_r(frames.size(), Eigen::Vector3d::Zero());
  ApplyInitialization(frames, align, v_r, g_b, rest.mean_gyro);
  ++s_.rest_period;
  for (const auto& f : s_.window) {
    f->at_rest = true;
    f->rest_period = s_.rest_period;
  }
  ++s_.stats.rest_periods;
  s_.last_state_at_rest = true;
  const Eigen::Vector3d& bg = rest.mean_gyro;
  spdlog::info(
      "initialized (static) at t = {:.3f} s: at rest over {} IMU samples (specific force deviation "
      "{:.3f} m/s^2, median feature motion {:.2f} px over {} camera(s)), bg = [{:.4f} {:.4f} "
      "{:.4f}]",
      NsToSec(t_ns), rest.samples, rest.accel_deviation, rest.max_disparity_px, rest.voting_cameras,
      bg.x(), bg.y(), bg.z());
  RecordSuccess(true, rest.still_modules);
  sliding_.TriangulateFeatures();
  builder_.Solve();
  health_.RejectOutliers();
  return true;
}

void Initializer::RecordSuccess(bool at_rest, std::uint32_t modules) {
  report_.path = at_rest ? "static" : "dynamic";
  report_.t_ns = s_.window.back()->t_ns;
  report_.initialized_by.clear();
  for (std::size_t m = 0; m < s_.modules.size() && m < 32; ++m) {
    if (modules & (1u << m)) report_.initialized_by.push_back(s_.modules[m]->calib.id);
  }
  InitializationEvent e;
  e.done = true;
  e.at_rest = at_rest;
  e.t_ns = report_.t_ns;
  e.modules = modules;
  if (!s_.stats.first_initialization.done) s_.stats.first_initialization = e;
  s_.stats.last_initialization = e;
  if (at_rest) ++s_.stats.static_initializations;
}

bool Initializer::MetricCameraPoses(int module, const std::vector<Frame*>& frames,
                                    std::vector<Pose3>* T_c0_c, std::string* why) const {
  // PnP of each frame against the previous frame's stereo / depth points, chained.
  const ModuleState& mod = *s_.modules[module];
  const int min_inliers = s_.config.backend.init_min_inliers;
  T_c0_c->assign(frames.size(), Pose3());
  PnpOptions pnp;
  pnp.iterations = 100;
  pnp.threshold = static_cast<float>(2.0 / mod.focal0);
  pnp.confidence = 0.99;
  for (std::size_t k = 1; k < frames.size(); ++k) {
    std::vector<cv::Point3d> points;
    std::vector<cv::Point2d> pixels;
    for (const auto& key : frames[k]->keys) {
      const auto it = s_.features.find(key);
      if (it == s_.features.end() || key.first != module) continue;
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
        p = TriangulateStereo(mod.TLeftRight(), prev->f.xy, prev->f.xy_right,
                              s_.config.backend.min_depth_m);
      }
      if (!p || p->z() > s_.config.backend.max_depth_m) continue;
      const Eigen::Vector3d p0 = (*T_c0_c)[k - 1] * *p;
      points.emplace_back(p0.x(), p0.y(), p0.z());
      pixels.emplace_back(cur->f.xy.x(), cur->f.xy.y());
    }
    if (static_cast<int>(points.size()) < min_inliers) {
      *why = fmt::format(
          "frame {} of {}: {} points with stereo / depth shared with the previous "
          "frame, PnP needs {}",
          k, frames.size(), points.size(), min_inliers);
      return false;
    }
    std::vector<int> inliers;
    const bool ok = SolvePnpRansac(points, pixels, nullptr, pnp, &(*T_c0_c)[k], &inliers);
    if (!ok || static_cast<int>(inliers.size()) < min_inliers) {
      *why = fmt::format("frame {} of {}: PnP found {} inliers of {} points, needs {}", k,
                         frames.size(), ok ? inliers.size() : std::size_t{0}, points.size(),
                         min_inliers);
      return false;
    }
  }
  return true;
}

bool Initializer::MonocularCameraPoses(const std::vector<Frame*>& frames,
                                       std::vector<Pose3>* T_c0_c, std::string* why) const {
  // Visual SfM up to scale over the camera's frames (VINS-Mono sec. V-A).
  std::vector<SfmFrame> sfm(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) sfm[k].features = frames[k]->own;
  SfmOptions options;
  options.ransac_threshold = 1.0 / s_.modules[frames.front()->module]->focal0;
  options.min_correspondences = s_.config.backend.init_min_features;
  const SfmResult result = SolveMonocularSfm(sfm, options);
  if (!result.ok) {
    spdlog::debug("monocular initialization: {}", result.failure);
    *why = result.failure;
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
bool Initializer::ConsistentWithPreviousAlignment(const std::vector<Frame*>& frames,
                                                  const std::vector<AlignmentFrame>& align,
                                                  const Eigen::Vector3d& g_r, std::string* why) {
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
  *why = "first alignment of these frames: waiting for the next one to confirm it";
  if (first_new && first_new != last_new) {
    const double d_old = (last_old->p_r_b - first_old->p_r_b).norm();
    const double d_new = (last_new->p_r_b - first_new->p_r_b).norm();
    const double gravity_angle = std::acos(
        std::clamp(last_old->g_b.normalized().dot(last_new->g_b.normalized()), -1.0, 1.0));
    consistent = d_old >= s_.config.backend.init_min_alignment_baseline_m &&
                 std::abs(d_new - d_old) <= s_.config.backend.init_max_scale_change * d_old &&
                 gravity_angle <= s_.config.backend.init_max_gravity_change_deg * M_PI / 180.0;
    spdlog::debug("monocular alignment check: baseline {:.3f} -> {:.3f} m, gravity {:.2f} deg",
                  d_old, d_new, gravity_angle * 180.0 / M_PI);
    *why = fmt::format(
        "two successive alignments disagree: baseline {:.3f} -> {:.3f} m ({:.1f} %, at most "
        "{:.1f} %; at least {:.3f} m), gravity direction {:.2f} deg apart (at most {:.2f})",
        d_old, d_new, d_old > 0.0 ? 100.0 * std::abs(d_new - d_old) / d_old : 0.0,
        100.0 * s_.config.backend.init_max_scale_change,
        s_.config.backend.init_min_alignment_baseline_m, gravity_angle * 180.0 / M_PI,
        s_.config.backend.init_max_gravity_change_deg);
  }
  last_alignment_ = std::move(current);
  return consistent;
}

bool Initializer::MonocularAlignment(const std::vector<Pose3>& T_c0_c, const Pose3& T_b_c,
                                     const std::vector<Preintegration>& pre,
                                     const Eigen::Vector3d& bg, std::vector<AlignmentFrame>* align,
                                     std::vector<Eigen::Vector3d>* v_r, Eigen::Vector3d* g_r,
                                     std::string* why) const {
  std::vector<const Preintegration*> intervals;
  for (const Preintegration& p : pre) intervals.push_back(&p);
  AlignmentOptions options;
  options.gravity_magnitude = s_.rig.imu.gravity_magnitude;
  const ScaledAlignmentResult result =
      ScaledVisualInertialAlignment(T_c0_c, T_b_c, intervals, bg, options);
  if (!result.ok) {
    spdlog::debug("monocular alignment: {}", result.failure);
    *why = result.failure;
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

void Initializer::ApplyInitialization(const std::vector<Frame*>& frames,
                                      const std::vector<AlignmentFrame>& align,
                                      const std::vector<Eigen::Vector3d>& v_r,
                                      const Eigen::Vector3d& g_r, const Eigen::Vector3d& bg) {
  const BackendOptions& opt = s_.config.backend;
  const Eigen::Quaterniond R_w_r = GravityAlignedRotation(g_r);
  // States of the initializing frames; frames older than the first are left out, frames of
  // other cameras in between are predicted by the IMU from their predecessor.
  while (s_.window.front().get() != frames.front()) {
    sliding_.RemoveObservationsOf(s_.window.front().get(), false);
    s_.window.erase(s_.window.begin());
  }
  for (const auto& f : s_.window) {
    f->has_state = false;
    Eigen::Map<Eigen::Vector3d> ba_f(f->speed_bias + 3), bg_f(f->speed_bias + 6);
    ba_f.setZero();
    bg_f = bg;
    f->to_next.reset();
  }
  sliding_.EnsureImuIntervals();
  for (std::size_t k = 0; k < frames.size(); ++k) {
    ImuState s;
    s.q = (R_w_r * align[k].q_r_b).normalized();
    s.p = R_w_r * align[k].p_r_b;
    s.v = R_w_r * v_r[k];
    s.bg = bg;
    frames[k]->SetState(s);
  }
  for (const auto& f : s_.window) {
    if (!f->has_state) sliding_.PredictState(f.get());
  }
  health_.ContinueWorldFrame(frames);
  for (auto& [key, feature] : s_.features) feature.has_depth = false;
  // The window's first prior: the biases of its oldest frame.
  const BiasPriorFactor bias_prior(Eigen::Vector3d::Zero(), bg, opt.init_accel_bias_sigma,
                                   opt.init_gyro_bias_sigma);
  s_.prior = MarginalizationPrior::Build(
      {{&bias_prior, nullptr, {s_.window.front()->speed_bias}, {nullptr}}}, {},
      PriorOptions(s_.config));
  s_.initialized = true;
}

InitializationReport::Camera& Initializer::ReportOf(int module) {
  for (InitializationReport::Camera& c : report_.cameras) {
    if (c.module == module) return c;
  }
  InitializationReport::Camera c;
  c.module = module;
  c.id = s_.modules[module]->calib.id;
  const auto pos = std::find_if(report_.cameras.begin(), report_.cameras.end(),
                                [&](const auto& other) { return other.module > module; });
  return *report_.cameras.insert(pos, c);
}

void Initializer::RecordAttempt(int module, const std::vector<Frame*>& frames) {
  InitializationReport::Camera& c = ReportOf(module);
  ++c.attempts;
  const auto [common, parallax] = SharedParallax(*frames.front(), *frames.back());
  c.best_features = std::max(c.best_features, common);
  c.best_parallax_deg = std::max(c.best_parallax_deg, parallax);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_sq = Eigen::Vector3d::Zero();
  int n = 0;
  for (const ImuSample& sample : s_.imu) {
    if (sample.t_ns < frames.front()->t_ns || sample.t_ns > frames.back()->t_ns) continue;
    mean += sample.accel;
    mean_sq += sample.accel.cwiseAbs2();
    ++n;
  }
  if (n > 1) {
    mean /= n;
    const double var = std::max(0.0, (mean_sq / n - mean.cwiseAbs2()).sum());
    c.best_accel_excitation = std::max(c.best_accel_excitation, std::sqrt(var));
  }
}

bool Initializer::Reject(int module, int stage, const char* check, const std::string& why) {
  InitializationReport::Camera& c = ReportOf(module);
  if (best_stage_.size() <= static_cast<std::size_t>(module)) best_stage_.resize(module + 1, -1);
  if (stage >= best_stage_[module]) {
    best_stage_[module] = stage;
    c.rejected_by = check;
    c.reason = why;
  }
  return false;
}

std::string InitializationReport::Describe() const {
  std::ostringstream os;
  for (const Camera& c : cameras) {
    os << fmt::format(
        "camera '{}': {} attempt(s), best parallax {:.2f} deg over {} features, IMU "
        "excitation {:.3f} m/s^2; {}{}{}\n",
        c.id, c.attempts, c.best_parallax_deg, c.best_features, c.best_accel_excitation,
        c.rejected_by.empty() ? "no check failed" : "rejected by the " + c.rejected_by + " check",
        c.reason.empty() ? "" : ": ", c.reason);
  }
  if (static_attempts > 0) {
    os << fmt::format("static initialization: {} attempt(s); the latest: {}\n", static_attempts,
                      static_reason);
  }
  return os.str();
}

}  // namespace vinsm::backend
