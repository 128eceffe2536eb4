#pragma once

#include <algorithm>
#include <cstdint>
#include <iterator>

#include <Eigen/Core>

#include "vinsm/core/types.h"
#include "vinsm/imu/imu_types.h"

namespace vinsm {

/// IMU-rate dead reckoning from the latest estimated state: the same midpoint rule as the
/// preintegration (docs/IMU.md eq. 3), in the world frame, without covariance. Biases are held
/// constant.
class ImuPropagator {
 public:
  explicit ImuPropagator(const Eigen::Vector3d& gravity_w = GravityW()) : gravity_w_(gravity_w) {}

  /// Restarts from `state`, valid at `sample.t_ns`, where `sample` is the measurement at that
  /// time (interpolated if the state time is not an IMU stamp).
  void Reset(const ImuState& state, const ImuSample& sample);

  /// Advances to `sample.t_ns` and returns the state there. Samples not after the current time
  /// are ignored (the state is returned unchanged).
  const ImuState& Propagate(const ImuSample& sample);

  /// Restarts from `state`, valid at `t_ns`, and replays the buffered samples after it:
  /// `recent` is a time-ordered container of ImuSample (the measurement at t_ns is
  /// interpolated between its neighbours). This is how the IMU-rate output takes a new estimate
  /// that is older than the newest sample. Returns false, changing nothing, when no sample of
  /// `recent` reaches t_ns, or when t_ns precedes the first sample: the samples between t_ns and
  /// the first are gone, and one midpoint step across the hole would integrate all its motion
  /// with two samples (metres of error after a hole of seconds).
  template <typename Samples>
  bool Rebase(const ImuState& state, std::int64_t t_ns, const Samples& recent) {
    const auto after = std::find_if(recent.begin(), recent.end(),
                                    [&](const ImuSample& s) { return s.t_ns >= t_ns; });
    if (after == recent.end()) return false;
    if (after->t_ns > t_ns && after == recent.begin()) return false;
    ImuSample at = *after;
    if (after->t_ns > t_ns) at = InterpolateImu(*std::prev(after), *after, t_ns);
    at.t_ns = t_ns;
    Reset(state, at);
    for (auto it = after; it != recent.end(); ++it) Propagate(*it);
    return true;
  }

  const ImuState& State() const { return state_; }
  std::int64_t TimeNs() const { return last_.t_ns; }

 private:
  Eigen::Vector3d gravity_w_;
  ImuState state_;
  ImuSample last_;
};

}  // namespace vinsm
