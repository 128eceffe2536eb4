#include "rest_detector.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "vinsm/core/time.h"

namespace vinsm::backend {
namespace {

/// Median displacement (normalized plane) of the features two frames of one camera share;
/// -1 with fewer than `min_features` shared.
double MedianDisplacement(const Frame& a, const Frame& b, int min_features,
                          std::vector<double>* scratch) {
  scratch->clear();
  ForEachSharedFeature(a, b, [&](const Eigen::Vector2d& x, const Eigen::Vector2d& y) {
    scratch->push_back((x - y).norm());
  });
  if (static_cast<int>(scratch->size()) < min_features || scratch->empty()) return -1.0;
  const auto mid = scratch->begin() + static_cast<std::ptrdiff_t>(scratch->size() / 2);
  std::nth_element(scratch->begin(), mid, scratch->end());
  return *mid;
}

}  // namespace

RestCheck CheckRest(const EstimatorState& s, std::int64_t t_ns) {
  const BackendOptions& opt = s.config.backend;
  RestCheck r;
  const std::int64_t window_ns = SecToNs(opt.rest_window_s);
  const std::int64_t from_ns = t_ns - window_ns;
  const auto first =
      std::lower_bound(s.imu.begin(), s.imu.end(), from_ns,
                       [](const ImuSample& x, std::int64_t t) { return x.t_ns < t; });
  // The first sample must be near the window's start: within one typical sample interval.
  if (first == s.imu.end()) return r;
  const std::int64_t step_ns = s.imu.size() > 1 ? (s.imu.back().t_ns - s.imu.front().t_ns) /
                                                      static_cast<std::int64_t>(s.imu.size() - 1)
                                                : window_ns;
  r.imu_covered = first != s.imu.begin() || first->t_ns - from_ns <= 2 * step_ns;
  // Means over rest_filter_s blocks: rotor vibration (EuRoC's pad: per-sample standard
  // deviations up to 1.4 m/s^2 at rest) averages out, motion does not.
  const std::int64_t block_ns = std::max<std::int64_t>(1, SecToNs(opt.rest_filter_s));
  struct Block {
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    int n = 0;
  };
  std::vector<Block> blocks(
      static_cast<std::size_t>(std::max<std::int64_t>(1, window_ns / block_ns)));
  for (auto it = first; it != s.imu.end() && it->t_ns <= t_ns; ++it) {
    Block& b = blocks[std::min<std::size_t>(
        blocks.size() - 1, static_cast<std::size_t>((it->t_ns - from_ns) / block_ns))];
    b.a += it->accel;
    b.w += it->gyro;
    ++b.n;
    r.mean_accel += it->accel;
    r.mean_gyro += it->gyro;
    ++r.samples;
  }
  if (r.samples < 2) {
    r.imu_covered = false;
    return r;
  }
  r.mean_accel /= r.samples;
  r.mean_gyro /= r.samples;
  // The largest deviation of a block mean from the window mean: motion that just began shows
  // in the newest block long before it moves a standard deviation over the whole window.
  for (const Block& b : blocks) {
    if (b.n == 0) continue;
    r.accel_deviation = std::max(r.accel_deviation, (b.a / b.n - r.mean_accel).norm());
    r.gyro_deviation = std::max(r.gyro_deviation, (b.w / b.n - r.mean_gyro).norm());
  }
  r.imu_still =
      r.imu_covered && r.accel_deviation <= opt.rest_max_accel_deviation &&
      r.gyro_deviation <= opt.rest_max_gyro_deviation &&
      r.mean_gyro.norm() <= opt.init_max_gyro_bias &&
      std::abs(r.mean_accel.norm() - s.rig.imu.gravity_magnitude) <= opt.rest_max_gravity_error;

  // Cameras: the newest frame at or before t_ns against the latest one at least half the rest
  // window older (after initialization, frames dropped at rest may leave only an older one).
  std::vector<double> scratch;
  for (std::size_t m = 0; m < s.modules.size(); ++m) {
    const Frame* newest = nullptr;
    for (const auto& f : s.window) {
      if (f->module == static_cast<int>(m) && f->t_ns <= t_ns) newest = f.get();
    }
    if (!newest) continue;
    const Frame* reference = nullptr;
    for (const auto& f : s.window) {
      if (f->module == static_cast<int>(m) && f->t_ns <= newest->t_ns - window_ns / 2) {
        reference = f.get();
      }
    }
    if (!reference) continue;
    const double d = MedianDisplacement(*newest, *reference, opt.rest_min_features, &scratch);
    if (d < 0.0) continue;
    // A span longer than the rest window (frames dropped at rest) is scaled down to one
    // window: it would otherwise add up the tracker's slow drift.
    const double px = d * s.modules[m]->focal0 *
                      std::min(1.0, static_cast<double>(window_ns) /
                                        static_cast<double>(newest->t_ns - reference->t_ns));
    ++r.voting_cameras;
    r.max_disparity_px = std::max(r.max_disparity_px, px);
    if (px > opt.rest_max_disparity_px) {
      ++r.moving_cameras;
    } else if (m < 32) {
      r.still_modules |= 1u << m;
    }
  }
  return r;
}

}  // namespace vinsm::backend
