#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/types.h"

namespace vinsm {

/// World gravity g_w = (0, 0, -magnitude) in the z-up world frame. The accelerometer measures
/// the specific force R_w_b^T (a_w - g_w), so a resting IMU reads +magnitude along body z.
inline Eigen::Vector3d GravityW(double magnitude = 9.81) {
  return Eigen::Vector3d(0.0, 0.0, -magnitude);
}

/// Continuous-time IMU noise model (Forster et al., Sec. IV; Kalibr's IMU noise model):
/// measurement white noise densities and bias random-walk densities. Discretised by the
/// preintegration: a measurement averaged over dt has variance density^2 / dt, a bias drifts by
/// variance random_walk^2 * dt.
struct ImuNoise {
  double gyro_noise_density = 0.0;   ///< rad/s/sqrt(Hz)
  double accel_noise_density = 0.0;  ///< m/s^2/sqrt(Hz)
  double gyro_random_walk = 0.0;     ///< rad/s^2/sqrt(Hz)
  double accel_random_walk = 0.0;    ///< m/s^3/sqrt(Hz)

  /// The rig's IMU densities, all four multiplied by `scale` (BackendOptions::imu_noise_scale).
  /// Throws vinsm::Error if scale is not positive or a density is negative or not finite.
  static ImuNoise FromCalib(const ImuCalib& calib, double scale = 1.0);
};

/// Navigation state of the body (IMU) frame: pose T_w_b = (q, p), world velocity, and the
/// accelerometer / gyroscope biases.
struct ImuState {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d ba = Eigen::Vector3d::Zero();
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();
};

/// The measurement linearly interpolated at t_ns between two stamped samples
/// (s0.t_ns < s1.t_ns), stamped t_ns: frames need not fall on IMU stamps.
inline ImuSample InterpolateImu(const ImuSample& s0, const ImuSample& s1, std::int64_t t_ns) {
  const double alpha = static_cast<double>(t_ns - s0.t_ns) / static_cast<double>(s1.t_ns - s0.t_ns);
  ImuSample out;
  out.t_ns = t_ns;
  out.accel = s0.accel + alpha * (s1.accel - s0.accel);
  out.gyro = s0.gyro + alpha * (s1.gyro - s0.gyro);
  return out;
}

}  // namespace vinsm
