#include "vinsm/sim/imu_synth.h"

#include <cassert>
#include <cmath>

#include "sim_random.h"

namespace vinsm::sim {

ImuSample IdealImu(const KinematicState& state, double gravity) {
  ImuSample s;
  s.gyro = state.omega_b;
  s.accel = state.T_w_b.q.conjugate() * (state.a_w - Eigen::Vector3d(0.0, 0.0, -gravity));
  return s;
}

void SynthesizeImu(const MotionModel& motion, std::int64_t start_ns, double duration_s,
                   const ImuCalib& imu, const ImuSynthOptions& options, std::uint64_t seed,
                   std::vector<ImuSample>* measurements, std::vector<GroundTruthState>* truth) {
  assert(imu.rate_hz > 0.0);
  measurements->clear();
  truth->clear();
  assert(duration_s <= motion.Duration() + 1e-9);
  const double duration = duration_s;
  const double period_ns = 1e9 / imu.rate_hz;
  const auto n = static_cast<std::size_t>(std::floor(duration * 1e9 / period_ns + 1e-9)) + 1;
  measurements->reserve(n);
  truth->reserve(n);

  const double dt = 1.0 / imu.rate_hz;
  const double scale = options.noise_scale;
  const double sigma_g = options.white_noise ? scale * imu.gyro_noise_density / std::sqrt(dt) : 0.0;
  const double sigma_a =
      options.white_noise ? scale * imu.accel_noise_density / std::sqrt(dt) : 0.0;
  const double walk_g = options.bias_walk ? scale * imu.gyro_random_walk * std::sqrt(dt) : 0.0;
  const double walk_a = options.bias_walk ? scale * imu.accel_random_walk * std::sqrt(dt) : 0.0;

  SimRng rng(seed);
  const auto gaussian3 = [&rng]() {
    const double x = rng.Gaussian();
    const double y = rng.Gaussian();
    const double z = rng.Gaussian();
    return Eigen::Vector3d(x, y, z);
  };
  Eigen::Vector3d b_g = options.initial_gyro_bias;
  Eigen::Vector3d b_a = options.initial_accel_bias;
  for (std::size_t k = 0; k < n; ++k) {
    const auto offset_ns =
        static_cast<std::int64_t>(std::llround(static_cast<double>(k) * period_ns));
    const KinematicState state = motion.Evaluate(static_cast<double>(offset_ns) * 1e-9);
    ImuSample m = IdealImu(state, imu.gravity_magnitude);
    m.t_ns = start_ns + offset_ns;
    // Draw the noise unconditionally so the bias path does not depend on the noise switch.
    const Eigen::Vector3d n_g = gaussian3();
    const Eigen::Vector3d n_a = gaussian3();
    m.gyro += b_g + sigma_g * n_g;
    m.accel += b_a + sigma_a * n_a;
    measurements->push_back(m);

    GroundTruthState gt;
    gt.t_ns = m.t_ns;
    gt.T_w_b = state.T_w_b;
    gt.v_w = state.v_w;
    gt.b_g = b_g;
    gt.b_a = b_a;
    truth->push_back(gt);

    b_g += walk_g * gaussian3();
    b_a += walk_a * gaussian3();
  }
}

}  // namespace vinsm::sim
