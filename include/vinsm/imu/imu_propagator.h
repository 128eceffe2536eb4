#pragma once

#include <cstdint>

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

  const ImuState& State() const { return state_; }
  std::int64_t TimeNs() const { return last_.t_ns; }

 private:
  Eigen::Vector3d gravity_w_;
  ImuState state_;
  ImuSample last_;
};

}  // namespace vinsm
