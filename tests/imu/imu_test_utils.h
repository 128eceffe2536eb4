#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/core/time.h"
#include "vinsm/core/types.h"
#include "vinsm/imu/imu_types.h"

namespace vinsm::testing {

inline constexpr double kPi = 3.14159265358979323846;

/// Smooth analytic motion with exact derivatives: each position axis is a sum of two
/// sinusoids, the attitude is R = Rz(yaw) Ry(pitch) Rx(roll) with sinusoidal angles (yaw also
/// drifts linearly). Peak speed ~1 m/s, peak rate ~1 rad/s.
class SmoothTrajectory {
 public:
  Eigen::Vector3d Position(double t) const {
    Eigen::Vector3d p;
    for (int i = 0; i < 3; ++i)
      p[i] = kA1[i] * std::sin(kW1[i] * t + kP1[i]) + kA2[i] * std::sin(kW2[i] * t + kP2[i]);
    return p;
  }
  Eigen::Vector3d Velocity(double t) const {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i)
      v[i] = kA1[i] * kW1[i] * std::cos(kW1[i] * t + kP1[i]) +
             kA2[i] * kW2[i] * std::cos(kW2[i] * t + kP2[i]);
    return v;
  }
  Eigen::Vector3d Acceleration(double t) const {
    Eigen::Vector3d a;
    for (int i = 0; i < 3; ++i)
      a[i] = -kA1[i] * kW1[i] * kW1[i] * std::sin(kW1[i] * t + kP1[i]) -
             kA2[i] * kW2[i] * kW2[i] * std::sin(kW2[i] * t + kP2[i]);
    return a;
  }
  /// (roll, pitch, yaw) and their rates.
  Eigen::Vector3d Angles(double t) const {
    Eigen::Vector3d e;
    for (int i = 0; i < 3; ++i) e[i] = kE0[i] + kER[i] * t + kEA[i] * std::sin(kEW[i] * t + kEP[i]);
    return e;
  }
  Eigen::Vector3d AngleRates(double t) const {
    Eigen::Vector3d e;
    for (int i = 0; i < 3; ++i) e[i] = kER[i] + kEA[i] * kEW[i] * std::cos(kEW[i] * t + kEP[i]);
    return e;
  }
  Eigen::Quaterniond Rotation(double t) const {
    const Eigen::Vector3d e = Angles(t);
    return Eigen::Quaterniond(Eigen::AngleAxisd(e[2], Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(e[1], Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(e[0], Eigen::Vector3d::UnitX()));
  }
  /// omega_b = R^T dR/dt for ZYX Euler angles.
  Eigen::Vector3d BodyRate(double t) const {
    const Eigen::Vector3d e = Angles(t);
    const Eigen::Vector3d de = AngleRates(t);
    const Eigen::Matrix3d Rx = Eigen::AngleAxisd(e[0], Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d Ry = Eigen::AngleAxisd(e[1], Eigen::Vector3d::UnitY()).toRotationMatrix();
    return Rx.transpose() * Ry.transpose() * Eigen::Vector3d(0, 0, de[2]) +
           Rx.transpose() * Eigen::Vector3d(0, de[1], 0) + Eigen::Vector3d(de[0], 0, 0);
  }
  /// Exact IMU reading at t_ns, plus constant biases.
  ImuSample Measure(std::int64_t t_ns, const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                    const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    const double t = NsToSec(t_ns);
    ImuSample s;
    s.t_ns = t_ns;
    s.accel = Rotation(t).conjugate() * (Acceleration(t) - GravityW()) + ba;
    s.gyro = BodyRate(t) + bg;
    return s;
  }
  ImuState State(double t, const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                 const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    ImuState s;
    s.p = Position(t);
    s.q = Rotation(t);
    s.v = Velocity(t);
    s.ba = ba;
    s.bg = bg;
    return s;
  }
  /// Exact samples every period_ns over [t0_ns, t1_ns] (both ends included if on the grid).
  std::vector<ImuSample> Samples(std::int64_t t0_ns, std::int64_t t1_ns, std::int64_t period_ns,
                                 const Eigen::Vector3d& ba = Eigen::Vector3d::Zero(),
                                 const Eigen::Vector3d& bg = Eigen::Vector3d::Zero()) const {
    std::vector<ImuSample> out;
    for (std::int64_t t = t0_ns; t <= t1_ns; t += period_ns) out.push_back(Measure(t, ba, bg));
    return out;
  }

 private:
  static constexpr double kA1[3] = {0.5, 0.4, 0.2};
  static constexpr double kW1[3] = {1.3, 1.7, 2.1};
  static constexpr double kP1[3] = {0.1, 0.7, 1.3};
  static constexpr double kA2[3] = {0.1, 0.15, 0.05};
  static constexpr double kW2[3] = {3.1, 2.3, 4.3};
  static constexpr double kP2[3] = {0.4, 0.2, 2.0};
  static constexpr double kE0[3] = {0.1, -0.05, 0.3};
  static constexpr double kER[3] = {0.0, 0.0, 0.4};
  static constexpr double kEA[3] = {0.3, 0.25, 0.5};
  static constexpr double kEW[3] = {1.9, 1.4, 1.1};
  static constexpr double kEP[3] = {0.3, 1.1, 0.6};
};

/// Passes when max |analytic - numeric| <= tol * max(1, max |numeric|).
inline ::testing::AssertionResult MatrixNear(const Eigen::MatrixXd& analytic,
                                             const Eigen::MatrixXd& numeric, double tol) {
  if (analytic.rows() != numeric.rows() || analytic.cols() != numeric.cols()) {
    return ::testing::AssertionFailure() << "size mismatch";
  }
  const double scale = std::max(1.0, numeric.cwiseAbs().maxCoeff());
  Eigen::Index r = 0;
  Eigen::Index c = 0;
  const double err = (analytic - numeric).cwiseAbs().maxCoeff(&r, &c);
  if (!(err <= tol * scale)) {
    return ::testing::AssertionFailure()
           << "max error " << err << " at (" << r << ", " << c << "): analytic " << analytic(r, c)
           << " vs numeric " << numeric(r, c) << " (tolerance " << tol * scale << ")\nanalytic:\n"
           << analytic << "\nnumeric:\n"
           << numeric;
  }
  return ::testing::AssertionSuccess();
}

/// Gaussian vector with independent components of standard deviation sigma.
inline Eigen::Vector3d RandomVector(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

}  // namespace vinsm::testing
