#pragma once

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "vinsm/camera/camera_model.h"

namespace vinsm::testing {

constexpr double kPi = 3.14159265358979323846;

/// Central-difference d(uv)/d(p_c); the step scales with |p_c| so it is relative.
inline Eigen::Matrix<double, 2, 3> NumericProjectJacobian(const CameraModel& camera,
                                                          const Eigen::Vector3d& p) {
  const double h = 1e-6 * std::max(1e-3, p.norm());
  Eigen::Matrix<double, 2, 3> J;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = p, b = p;
    a[k] += h;
    b[k] -= h;
    Eigen::Vector2d ua, ub;
    camera.Project(a, &ua);
    camera.Project(b, &ub);
    J.col(k) = (ua - ub) / (2.0 * h);
  }
  return J;
}

/// ||analytic - numeric|| <= rel_tol * ||numeric|| (Frobenius), with a readable failure.
template <typename A, typename B>
::testing::AssertionResult JacobianNear(const Eigen::MatrixBase<A>& analytic,
                                        const Eigen::MatrixBase<B>& numeric, double rel_tol) {
  if (!analytic.allFinite() || !numeric.allFinite()) {
    return ::testing::AssertionFailure() << "non-finite Jacobian\nanalytic:\n"
                                         << analytic << "\nnumeric:\n"
                                         << numeric;
  }
  const double err = (analytic - numeric).norm();
  const double scale = numeric.norm();
  if (err <= rel_tol * scale) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "relative error " << err / scale << " > " << rel_tol << "\nanalytic:\n"
         << analytic << "\nnumeric:\n"
         << numeric;
}

/// Random unit vector at angle `theta` from +z, uniform azimuth.
inline Eigen::Vector3d RayAtAngle(double theta, std::mt19937& rng) {
  std::uniform_real_distribution<double> azimuth(-kPi, kPi);
  const double phi = azimuth(rng);
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

inline bool IsProjected(ProjectionStatus s) {
  return s == ProjectionStatus::kOk || s == ProjectionStatus::kOutsideImage;
}

}  // namespace vinsm::testing
