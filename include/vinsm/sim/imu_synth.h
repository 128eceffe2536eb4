#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/types.h"
#include "vinsm/io/asl.h"
#include "vinsm/sim/trajectory.h"

namespace vinsm::sim {

/// How synthetic IMU readings are corrupted. Noise densities come from the rig (ImuCalib).
struct ImuSynthOptions {
  bool white_noise = true;   ///< add white noise, per-sample sigma = density * sqrt(rate)
  bool bias_walk = true;     ///< random-walk biases, per-sample step sigma = walk * sqrt(dt)
  double noise_scale = 1.0;  ///< multiplies all four densities
  Eigen::Vector3d initial_gyro_bias = Eigen::Vector3d::Zero();   ///< rad/s
  Eigen::Vector3d initial_accel_bias = Eigen::Vector3d::Zero();  ///< m/s^2
};

/// Noise-free IMU reading of a kinematic state: gyro = omega_b, accel = R_w_b^T (a_w - g_w)
/// with g_w = (0, 0, -gravity).
ImuSample IdealImu(const KinematicState& state, double gravity);

/// Samples `motion` at `imu.rate_hz` (sample k at start_ns + round(k * 1e9 / rate)) over
/// [0, duration_s] (duration_s <= motion.Duration()): the measured IMU rows (ideal + bias + white
/// noise) and, for each, the ground truth (pose, velocity and the TRUE biases used for that row).
/// Deterministic in `seed`. Output vectors are cleared and refilled.
void SynthesizeImu(const MotionModel& motion, std::int64_t start_ns, double duration_s,
                   const ImuCalib& imu, const ImuSynthOptions& options, std::uint64_t seed,
                   std::vector<ImuSample>* measurements, std::vector<GroundTruthState>* truth);

}  // namespace vinsm::sim
