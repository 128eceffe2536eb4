#include "sliding_window.h"

#include <algorithm>
#include <cstdlib>
#include <optional>
#include <unordered_set>

#include "vinsm/backend/factors/triangulation.h"
#include "vinsm/core/time.h"

namespace vinsm::backend {

Frame* SlidingWindow::InsertFrame(const FrameMeasurement& m) {
  auto frame = std::make_unique<Frame>();
  frame->id = s_.next_frame_id++;
  frame->module = m.module;
  frame->stamp_ns = m.t_ns;
  frame->t_ns = m.t_ns + SecToNs(s_.modules[m.module]->td[0]);
  frame->tracked = m.tracked;
  frame->own.reserve(m.features.size());
  for (const FeatureObservation& f : m.features) frame->own.emplace_back(f.id, f.xy);
  std::sort(frame->own.begin(), frame->own.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  const auto pos =
      std::upper_bound(s_.window.begin(), s_.window.end(), frame->t_ns,
                       [](std::int64_t t, const std::unique_ptr<Frame>& f) { return t < f->t_ns; });
  Frame* raw = frame.get();
  s_.window.insert(pos, std::move(frame));
  return raw;
}

void SlidingWindow::AddObservations(const FrameMeasurement& m, Frame* frame, double dt_to_state) {
  const double td = s_.modules[m.module]->td[0];
  for (const FeatureObservation& f : m.features) {
    const std::pair<int, std::int64_t> key(m.module, f.id);
    Feature& feature = s_.features[key];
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

void SlidingWindow::EnsureImuIntervals() {
  for (std::size_t i = 0; i + 1 < s_.window.size(); ++i) {
    Frame& a = *s_.window[i];
    const Frame& b = *s_.window[i + 1];
    if (a.to_next && a.to_next_t_ns == b.t_ns) continue;
    const Eigen::Map<const Eigen::Vector3d> ba(a.speed_bias + 3), bg(a.speed_bias + 6);
    a.to_next = std::make_unique<Preintegration>(
        Preintegration::FromSamples(s_.imu, a.t_ns, b.t_ns, ba, bg, s_.noise, s_.gravity_w));
    a.to_next_t_ns = b.t_ns;
  }
  if (!s_.window.empty()) s_.window.back()->to_next.reset();
}

void SlidingWindow::PredictState(Frame* frame) {
  const int i = FrameIndex(frame);
  if (i > 0) {
    const Frame& prev = *s_.window[i - 1];
    frame->SetState(prev.to_next->Predict(prev.State()));
  } else if (s_.window.size() > 1) {
    // Inserted before every other state (late frame): start from its successor.
    frame->SetState(s_.window[1]->State());
  }
}

bool SlidingWindow::IsKeyframe(const Frame& frame) const {
  const Frame* prev = nullptr;
  for (const auto& f : s_.window) {
    if (f.get() == &frame) break;
    if (f->module == frame.module) prev = f.get();
  }
  if (!prev) return true;
  // Mean parallax angle of the features both frames tracked; normalized-plane distances are
  // angles to first order and comparable between cameras of different focal lengths.
  double sum = 0.0;
  int common = 0;
  ForEachSharedFeature(frame, *prev, [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    sum += (a - b).norm();
    ++common;
  });
  if (common < s_.config.backend.keyframe_min_tracked) return true;
  return std::atan(sum / common) >= s_.config.backend.keyframe_parallax_deg * M_PI / 180.0;
}

void SlidingWindow::RemoveObservationsOf(const Frame* frame, bool transfer_depth) {
  for (const auto& key : frame->keys) {
    auto it = s_.features.find(key);
    if (it == s_.features.end()) continue;
    Feature& feature = it->second;
    auto& obs = feature.obs;
    const auto pos = std::find_if(obs.begin(), obs.end(),
                                  [&](const Observation& o) { return o.frame == frame; });
    if (pos == obs.end()) continue;
    if (pos == obs.begin()) {
      // The anchor leaves: move the depth into the next observation's camera (same module).
      if (transfer_depth && feature.has_depth && obs.size() >= 2) {
        const ModuleState& mod = *s_.modules[feature.module];
        PointTransfer t;
        TransferPoint(obs[0].frame->pose, obs[1].frame->pose, mod.ext0, mod.ext0, feature.rho[0],
                      mod.td[0], obs[0].Left(), false, &t);
        if (t.p_target.z() >= s_.config.backend.min_depth_m &&
            t.p_target.z() <= s_.config.backend.max_depth_m) {
          feature.rho[0] = 1.0 / t.p_target.z();
        } else {
          feature.has_depth = false;
        }
      } else {
        feature.has_depth = false;
      }
    }
    obs.erase(pos);
    if (obs.empty()) s_.features.erase(it);
  }
}

void SlidingWindow::TriangulateFeatures() {
  for (auto& [key, feature] : s_.features) {
    if (feature.has_depth || feature.obs.empty()) continue;
    const ModuleState& mod = *s_.modules[feature.module];
    const Observation& a = feature.obs.front();
    std::optional<double> z;
    if (mod.rgbd && a.f.depth > 0.0) {
      z = a.f.depth;
    } else if (mod.stereo && a.f.has_right) {
      if (auto p = TriangulateStereo(mod.TLeftRight(), a.f.xy, a.f.xy_right,
                                     s_.config.backend.min_depth_m)) {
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
      if (angle >= s_.config.backend.min_triangulation_angle_deg * M_PI / 180.0) {
        if (auto p = TriangulateDlt(rays, s_.config.backend.min_depth_m))
          z = (rays.front().T_w_c.Inverse() * *p).z();
      }
    }
    if (z && *z >= s_.config.backend.min_depth_m && *z <= s_.config.backend.max_depth_m) {
      feature.rho[0] = 1.0 / *z;
      feature.has_depth = true;
    }
  }
}

// A frame's state lives at stamp + t_d. When the t_d estimate has moved, the camera's states
// that the prior does not hold (their values are fixed in it) move to the new time: the state
// is shifted along the IMU motion, each observation's time compensation is re-based, and the
// window and every feature's observations are re-sorted, the IMU intervals around moved states
// re-integrated. The oldest state stays: the gauge and the IMU buffer start there.
void SlidingWindow::RetimeFrames() {
  if (!s_.config.backend.estimate_td || s_.window.size() < 2 || s_.imu.empty()) return;
  std::unordered_set<const double*> in_prior;
  if (s_.prior) {
    for (const auto& b : s_.prior->kept_blocks()) in_prior.insert(b.address);
  }
  bool moved = false;
  for (std::size_t i = 1; i < s_.window.size(); ++i) {
    Frame& f = *s_.window[i];
    if (in_prior.count(f.pose)) continue;
    const std::int64_t target = f.stamp_ns + SecToNs(s_.modules[f.module]->td[0]);
    if (std::llabs(target - f.t_ns) < SecToNs(s_.config.backend.retime_threshold_s)) continue;
    // Keep states apart (an IMU interval needs a positive length) and inside the IMU data.
    bool clear =
        target > s_.window.front()->t_ns + SecToNs(s_.config.backend.min_state_interval_s) &&
        target <= s_.imu.back().t_ns;
    for (const auto& g : s_.window) {
      if (g.get() != &f &&
          std::llabs(g->t_ns - target) < SecToNs(s_.config.backend.min_state_interval_s))
        clear = false;
    }
    if (!clear) continue;
    const auto at = std::lower_bound(s_.imu.begin(), s_.imu.end(), f.t_ns,
                                     [](const ImuSample& a, std::int64_t t) { return a.t_ns < t; });
    const ImuSample& sample = at == s_.imu.end() ? s_.imu.back() : *at;
    const double dt = NsToSec(target - f.t_ns);
    ImuState state = f.State();
    const Eigen::Vector3d a_w = state.q * (sample.accel - state.ba) + s_.gravity_w;
    state.p += state.v * dt + 0.5 * a_w * dt * dt;
    state.v += a_w * dt;
    state.q = (state.q * ExpSO3((sample.gyro - state.bg) * dt)).normalized();
    f.SetState(state);
    for (const auto& key : f.keys) {
      const auto it = s_.features.find(key);  // keys of removed features (outliers) stay behind
      if (it == s_.features.end()) continue;
      for (Observation& o : it->second.obs) {
        if (o.frame == &f) o.dt_to_state -= dt;
      }
    }
    f.t_ns = target;
    f.to_next.reset();
    ++s_.stats.modules[f.module].frames_retimed;
    moved = true;
  }
  if (!moved) return;
  std::stable_sort(s_.window.begin(), s_.window.end(),
                   [](const auto& a, const auto& b) { return a->t_ns < b->t_ns; });
  for (auto& [key, feature] : s_.features) {
    if (feature.obs.empty()) continue;
    const Frame* anchor = feature.obs.front().frame;
    std::stable_sort(
        feature.obs.begin(), feature.obs.end(),
        [](const Observation& a, const Observation& b) { return a.frame->t_ns < b.frame->t_ns; });
    if (feature.obs.front().frame != anchor) feature.has_depth = false;  // new anchor
  }
  EnsureImuIntervals();
}

void SlidingWindow::UpdateLinearization() {
  for (const auto& f : s_.window) {
    if (!f->to_next) continue;
    const Eigen::Map<const Eigen::Vector3d> ba(f->speed_bias + 3), bg(f->speed_bias + 6);
    if ((ba - f->to_next->LinearizedBa()).norm() > s_.config.backend.repropagate_accel_bias ||
        (bg - f->to_next->LinearizedBg()).norm() > s_.config.backend.repropagate_gyro_bias) {
      f->to_next->Repropagate(ba, bg);
    }
  }
}

void SlidingWindow::TrimImuBuffer() {
  // Keep the samples needed to rebuild any interval of the window (and one before it).
  std::int64_t keep_from = s_.window.empty() ? s_.imu.back().t_ns - SecToNs(1.0)
                                             : s_.window.front()->t_ns - SecToNs(0.1);
  // ... and the rest window before the newest sample (RestCheck).
  keep_from =
      std::min(keep_from, s_.imu.back().t_ns - SecToNs(s_.config.backend.rest_window_s + 0.1));
  // ... and, after a reset, the samples since the last estimate while they can still bridge it.
  if (s_.reset_anchor) {
    if (NsToSec(s_.imu.back().t_ns - s_.reset_anchor->t_ns) >
        s_.config.backend.max_dead_reckoning_s) {
      s_.reset_anchor.reset();
    } else {
      keep_from = std::min(keep_from, s_.reset_anchor->t_ns - SecToNs(0.1));
    }
  }
  const auto first =
      std::lower_bound(s_.imu.begin(), s_.imu.end(), keep_from,
                       [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; });
  // Erase in chunks so the buffer is not shifted on every frame.
  if (first - s_.imu.begin() > 400) s_.imu.erase(s_.imu.begin(), first);
}

int SlidingWindow::FrameIndex(const Frame* frame) const {
  for (std::size_t i = 0; i < s_.window.size(); ++i) {
    if (s_.window[i].get() == frame) return static_cast<int>(i);
  }
  return -1;
}

Pose3 SlidingWindow::CameraPose(const Frame& frame, int module) const {
  return ReadPoseBlock(frame.pose) * ReadPoseBlock(s_.modules[module]->ext0);
}

std::vector<Landmark> SlidingWindow::Landmarks() const {
  std::vector<Landmark> out;
  for (const auto& [key, feature] : s_.features) {
    if (!feature.active || !feature.has_depth || feature.obs.empty()) continue;
    const ModuleState& mod = *s_.modules[feature.module];
    const Observation& anchor = feature.obs.front();
    // The anchor ray at the state time (eq. 1) through the anchor camera into the world frame.
    PointTransfer t;
    TransferPoint(anchor.frame->pose, kIdentityPoseBlock, mod.ext0, kIdentityPoseBlock,
                  feature.rho[0], mod.td[0], anchor.Left(), false, &t);
    out.push_back({key.first, key.second, t.p_target, anchor.frame->t_ns,
                   static_cast<int>(feature.obs.size())});
  }
  return out;
}

}  // namespace vinsm::backend
