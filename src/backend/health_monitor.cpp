#include "health_monitor.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <spdlog/spdlog.h>

#include "vinsm/core/time.h"
#include "vinsm/imu/imu_propagator.h"

namespace vinsm::backend {

void HealthMonitor::RejectOutliers() {
  const double threshold = s_.config.backend.outlier_reprojection_px;
  for (auto it = s_.features.begin(); it != s_.features.end();) {
    Feature& feature = it->second;
    const ModuleState& mod = *s_.modules[feature.module];
    if (feature.has_depth && (feature.rho[0] <= 1.0 / s_.config.backend.max_depth_m ||
                              feature.rho[0] > 1.0 / s_.config.backend.min_depth_m)) {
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
      it = s_.features.erase(it);
      continue;
    }
    if (bad > 0) feature.has_depth = false;
    ++it;
  }
}

bool HealthMonitor::DetectFailure() {
  const BackendOptions& b = s_.config.backend;
  if (s_.last_solve_failed) {
    spdlog::warn("failure: the solver returned no usable solution");
    return true;
  }
  for (const auto& f : s_.window) {
    const ImuState s = f->State();
    if (!s.p.allFinite() || !s.v.allFinite() || s.v.norm() > b.failure_max_speed_m_s ||
        s.ba.norm() > b.failure_max_accel_bias || s.bg.norm() > b.failure_max_gyro_bias) {
      spdlog::warn("failure: implausible state (|v| {:.1f} m/s, |b_a| {:.2f}, |b_g| {:.3f})",
                   s.v.norm(), s.ba.norm(), s.bg.norm());
      return true;
    }
  }
  // A jump of the newest state from the last output beyond what the vehicle can move.
  const Frame& newest = *s_.window.back();
  if (s_.last_output && newest.t_ns > s_.last_output->t_ns) {
    const ImuState s = newest.State();
    const double dt = NsToSec(newest.t_ns - s_.last_output->t_ns);
    const double jump = (s.p - s_.last_output->state.p).norm();
    const double turn = LogSO3(s_.last_output->state.q.conjugate() * s.q).norm();
    if (jump > b.failure_max_jump_m + b.failure_max_speed_m_s * dt ||
        turn > b.failure_max_turn_deg * M_PI / 180.0 + b.failure_max_turn_rate_rad_s * dt) {
      spdlog::warn("failure: pose jump of {:.2f} m / {:.1f} deg in {:.3f} s", jump,
                   turn * 180.0 / M_PI, dt);
      return true;
    }
  }
  // Too few landmarks constrain the window for too long: it is IMU dead reckoning.
  // (At rest the zero-velocity factors hold the window: a monocular rig has no landmark yet.)
  if (s_.last_active_features < b.failure_min_features && !(b.zupt && newest.at_rest)) {
    if (few_features_since_ns_ < 0) few_features_since_ns_ = newest.t_ns;
    if (NsToSec(newest.t_ns - few_features_since_ns_) > b.failure_max_starved_s) {
      spdlog::warn("failure: fewer than {} landmarks for {:.1f} s", b.failure_min_features,
                   b.failure_max_starved_s);
      return true;
    }
  } else {
    few_features_since_ns_ = -1;
  }
  return false;
}

void HealthMonitor::OnReset() {
  StartDeadReckoningAnchor();
  few_features_since_ns_ = -1;
}

// Re-initialization builds a new gravity-aligned world frame whose yaw and origin are
// arbitrary. To continue the output in the old one, keep the last output state (it passed the
// failure checks) and the IMU since; when the window re-initializes, the IMU carries that
// state to the new window and fixes the new frame's yaw and origin (ContinueWorldFrame).
void HealthMonitor::StartDeadReckoningAnchor() { s_.reset_anchor = s_.last_output; }

void HealthMonitor::ContinueWorldFrame(const std::vector<Frame*>& frames) {
  if (!s_.reset_anchor) return;
  const FrameEstimate anchor = *s_.reset_anchor;
  s_.reset_anchor.reset();
  Frame& target = *frames.back();
  if (target.t_ns <= anchor.t_ns ||
      NsToSec(target.t_ns - anchor.t_ns) > s_.config.backend.max_dead_reckoning_s ||
      s_.imu.empty() || s_.imu.front().t_ns > anchor.t_ns) {
    spdlog::warn("re-initialized in a new world frame (no IMU bridge to the last estimate)");
    return;
  }
  auto it = std::lower_bound(s_.imu.begin(), s_.imu.end(), anchor.t_ns,
                             [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; });
  ImuSample start = *it;
  if (it != s_.imu.begin() && it->t_ns > anchor.t_ns)
    start = InterpolateImu(*(it - 1), *it, anchor.t_ns);
  start.t_ns = anchor.t_ns;
  ImuPropagator propagator(s_.gravity_w);
  propagator.Reset(anchor.state, start);
  for (; it != s_.imu.end() && it->t_ns < target.t_ns; ++it) propagator.Propagate(*it);
  if (it != s_.imu.end()) {
    propagator.Propagate(it == s_.imu.begin() ? *it : InterpolateImu(*(it - 1), *it, target.t_ns));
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
  for (const auto& f : s_.window) {
    ImuState s = f->State();
    s.p = R_old_new * s.p + t_old_new;
    s.q = (R_old_new * s.q).normalized();
    s.v = R_old_new * s.v;
    f->SetState(s);
  }
  spdlog::info("re-initialized in the previous world frame after {:.2f} s of dead reckoning",
               NsToSec(target.t_ns - anchor.t_ns));
}

}  // namespace vinsm::backend
