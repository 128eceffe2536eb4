#include "vinsm/coordinator/coordinator.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>

#include "vinsm/core/time.h"

namespace vinsm {
namespace {

// Below this, the silence limit does not shrink even for a very short window span: a camera
// missing two or three frames is not "silent".
constexpr double kMinSilenceLimit = 1.0;

// Splits real-valued shares that sum to `total` into integers with the same sum (largest
// remainder; ties go to the lower index, so the result is deterministic).
std::vector<int> RoundPreservingSum(const std::vector<double>& x, int total) {
  std::vector<int> out(x.size());
  std::vector<std::pair<double, std::size_t>> frac;
  int sum = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    out[i] = static_cast<int>(std::floor(x[i] + 1e-9));
    sum += out[i];
    frac.emplace_back(x[i] - out[i], i);
  }
  std::stable_sort(frac.begin(), frac.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; sum < total && k < frac.size(); ++k, ++sum) ++out[frac[k].second];
  return out;
}

}  // namespace

const char* ToString(FrameAction a) {
  switch (a) {
    case FrameAction::kInsert:
      return "insert";
    case FrameAction::kAttach:
      return "attach";
    case FrameAction::kDrop:
      return "drop";
  }
  return "?";
}

Coordinator::Coordinator(const CoordinatorOptions& options, std::vector<double> t_d)
    : options_(options), t_d_(std::move(t_d)), cams_(t_d_.size()), budgets_(t_d_.size(), 0) {
  assert(!t_d_.empty());
  Reallocate(0.0);
}

int Coordinator::ProbeCount() const {
  return options_.allocation_enabled ? options_.exploration_features : 0;
}

void Coordinator::SetWindowSpan(double t_oldest, double t_newest) {
  window_oldest_ = t_oldest;
  window_span_ = std::max(0.0, t_newest - t_oldest);
}

bool Coordinator::Alive(const CameraState& c, double now) const {
  return c.seen && now - c.last_t <= std::max(kMinSilenceLimit, window_span_);
}

double Coordinator::TimePriority(const CameraState& c) const {
  // A camera with a single frame has no interval yet: it is as irregular as it gets.
  if (c.last_dt <= 0.0) return 0.0;
  return std::exp(-options_.priority_k * c.last_dt);
}

void Coordinator::Reallocate(double now) {
  const int n = static_cast<int>(cams_.size());
  const int fn = options_.total_features;
  auto even_split = [n, fn] {
    return RoundPreservingSum(std::vector<double>(n, static_cast<double>(fn) / n), fn);
  };
  if (!options_.allocation_enabled) {
    budgets_ = even_split();
    return;
  }
  const double floor_share = options_.min_features_per_camera;
  std::vector<double> share(n, floor_share);
  std::vector<int> active;
  std::vector<double> demand(n, 0.0);
  for (int i = 0; i < n; ++i) {
    if (!Alive(cams_[i], now)) continue;
    active.push_back(i);
    demand[i] = cams_[i].tracked + std::min(cams_[i].spare, options_.exploration_features);
  }
  if (active.empty()) {
    // Nothing is known about any camera (start, or all silent): an even split.
    budgets_ = even_split();
    return;
  }
  const double pool = fn - (n - static_cast<int>(active.size())) * floor_share;
  // Water-filling: fn_i = max(floor, lambda * demand_i) over the active cameras, sum = pool.
  std::vector<int> above;
  for (int i : active) {
    if (demand[i] > 0.0) above.push_back(i);
  }
  double lambda = 0.0;
  while (!above.empty()) {
    const double at_floor = static_cast<double>(active.size() - above.size()) * floor_share;
    double sum_demand = 0.0;
    for (int i : above) sum_demand += demand[i];
    lambda = (pool - at_floor) / sum_demand;
    const auto first_below = std::stable_partition(
        above.begin(), above.end(), [&](int i) { return lambda * demand[i] >= floor_share; });
    if (first_below == above.end()) break;
    above.erase(first_below, above.end());
  }
  if (above.empty()) {
    // Nothing tracked anywhere: split the pool evenly among the live cameras.
    for (int i : active) share[i] = pool / static_cast<double>(active.size());
  } else {
    for (int i : active) share[i] = std::max(floor_share, lambda * demand[i]);
  }
  budgets_ = RoundPreservingSum(share, fn);
}

FrameDecision Coordinator::OnFrame(const FrameMeasurement& m) {
  assert(m.module >= 0 && m.module < static_cast<int>(cams_.size()));
  const double t = NsToSec(m.t_ns) + t_d_[m.module];
  CameraState& cam = cams_[m.module];
  cam.last_dt = cam.seen ? t - cam.last_t : 0.0;
  cam.last_t = t;
  cam.seen = true;
  cam.tracked = m.tracked;
  cam.spare = m.spare;
  Reallocate(t);

  FrameDecision d;
  d.p_f = static_cast<double>(budgets_[m.module]) / options_.total_features;
  d.p_t = TimePriority(cam);
  d.reason = "ok";
  d.t_d = t_d_[m.module];

  if (t < window_oldest_) {
    d.action = FrameAction::kDrop;
    d.reason = "older_than_window";
    return d;
  }
  // A camera that delivers regularly but keeps losing to others is let through now and then:
  // a camera with no frame in the window contributes nothing. After a gap (irregular) it must
  // first deliver regularly again.
  const bool starved = cam.last_dt > 0.0 && cam.last_dt < options_.max_starvation_s &&
                       t - cam.last_forwarded_t >= options_.max_starvation_s;
  if (options_.priority_enabled && !starved) {
    // Another camera dominates when it is better on both priorities; P_t is compared on the
    // intervals with a tolerance so that timestamp jitter alone never decides.
    const double pt_margin = std::exp(options_.priority_k * options_.priority_dt_tolerance_s);
    for (int j = 0; j < static_cast<int>(cams_.size()); ++j) {
      if (j == m.module || !Alive(cams_[j], t)) continue;
      const double pf_j = static_cast<double>(budgets_[j]) / options_.total_features;
      const double pt_j = TimePriority(cams_[j]);
      if (pf_j > d.p_f && pt_j > d.p_t * pt_margin) {
        d.action = FrameAction::kDrop;
        d.reason = "dominated";
        d.dominated_by = j;
        return d;
      }
    }
  }
  cam.last_forwarded_t = t;
  if (last_forwarded_module_ >= 0 && last_forwarded_module_ != m.module &&
      std::abs(t - last_forwarded_t_) < options_.near_simultaneous_s) {
    d.action = FrameAction::kAttach;
    d.reason = "near_simultaneous";
    d.attach_to_t = last_forwarded_t_;
    return d;
  }
  d.action = FrameAction::kInsert;
  last_forwarded_t_ = t;
  last_forwarded_module_ = m.module;
  return d;
}

}  // namespace vinsm
