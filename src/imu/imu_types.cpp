#include "vinsm/imu/imu_types.h"

#include <cmath>
#include <string>

#include "vinsm/core/error.h"

namespace vinsm {

namespace {

void CheckDensity(const std::string& name, double value) {
  if (!std::isfinite(value) || value < 0.0) {
    throw Error("IMU noise: " + name + " = " + std::to_string(value) +
                ": expected a finite, non-negative density");
  }
}

}  // namespace

ImuNoise ImuNoise::FromCalib(const ImuCalib& calib, double scale) {
  if (!std::isfinite(scale) || scale <= 0.0) {
    throw Error("IMU noise: imu_noise_scale = " + std::to_string(scale) +
                ": expected a finite positive factor");
  }
  CheckDensity("gyro_noise_density", calib.gyro_noise_density);
  CheckDensity("accel_noise_density", calib.accel_noise_density);
  CheckDensity("gyro_random_walk", calib.gyro_random_walk);
  CheckDensity("accel_random_walk", calib.accel_random_walk);
  ImuNoise noise;
  noise.gyro_noise_density = scale * calib.gyro_noise_density;
  noise.accel_noise_density = scale * calib.accel_noise_density;
  noise.gyro_random_walk = scale * calib.gyro_random_walk;
  noise.accel_random_walk = scale * calib.accel_random_walk;
  return noise;
}

}  // namespace vinsm
