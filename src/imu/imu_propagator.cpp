#include "vinsm/imu/imu_propagator.h"

#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"

namespace vinsm {

void ImuPropagator::Reset(const ImuState& state, const ImuSample& sample) {
  state_ = state;
  last_ = sample;
}

const ImuState& ImuPropagator::Propagate(const ImuSample& sample) {
  if (sample.t_ns <= last_.t_ns) return state_;
  const double dt = NsToSec(sample.t_ns - last_.t_ns);
  const Eigen::Vector3d w = 0.5 * (last_.gyro + sample.gyro) - state_.bg;
  const Eigen::Quaterniond q1 = (state_.q * ExpSO3(w * dt)).normalized();
  const Eigen::Vector3d a =
      0.5 * (state_.q * (last_.accel - state_.ba) + q1 * (sample.accel - state_.ba)) + gravity_w_;
  state_.p += state_.v * dt + 0.5 * dt * dt * a;
  state_.v += dt * a;
  state_.q = q1;
  last_ = sample;
  return state_;
}

}  // namespace vinsm
