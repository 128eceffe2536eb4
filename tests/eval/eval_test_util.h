#pragma once

#include <cmath>
#include <random>

#include "vinsm/core/geometry.h"
#include "vinsm/io/trajectory.h"

namespace vinsm::testing {

/// A smooth random 3D trajectory (random-walk velocity and angular rate), `n` poses at `dt`.
inline Trajectory RandomTrajectory(std::size_t n, double dt, unsigned seed, double t0 = 100.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  Trajectory trajectory;
  Pose3 pose(ExpSO3(Eigen::Vector3d(noise(rng), noise(rng), noise(rng))),
             Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  Eigen::Vector3d v(1.0, 0.3, 0.1);
  Eigen::Vector3d w(0.1, -0.2, 0.3);
  for (std::size_t i = 0; i < n; ++i) {
    trajectory.push_back(StampedPose{t0 + static_cast<double>(i) * dt, pose});
    v += 0.3 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    w += 0.1 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    pose = Pose3(pose.q * ExpSO3(w * dt), pose.p + v * dt);
  }
  return trajectory;
}

}  // namespace vinsm::testing
