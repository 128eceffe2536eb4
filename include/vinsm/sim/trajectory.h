#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "vinsm/core/geometry.h"
#include "vinsm/io/asl.h"

namespace vinsm::sim {

/// Kinematic state of the body (IMU) frame at one instant, everything analytic.
struct KinematicState {
  Pose3 T_w_b;
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();      ///< velocity, world frame
  Eigen::Vector3d a_w = Eigen::Vector3d::Zero();      ///< acceleration, world frame
  Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();  ///< angular rate, body frame (gyro truth)
};

/// A continuous-time body trajectory on [0, Duration()] seconds (time relative to its start).
class MotionModel {
 public:
  virtual ~MotionModel() = default;
  virtual double Duration() const = 0;
  /// State at t (clamped to [0, Duration()]).
  virtual KinematicState Evaluate(double t) const = 0;
};

/// One waypoint of a synthetic flight. Angles are the ZYX Euler angles of R_w_b
/// (R = Rz(yaw) Ry(pitch) Rx(roll)), unwrapped: a yaw of 360 deg is a full turn.
struct Waypoint {
  double t = 0.0;                                 ///< seconds from the start, increasing
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();  ///< metres
  double yaw = 0.0, pitch = 0.0, roll = 0.0;      ///< radians
};

/// A scalar C2 spline through knots: piecewise quintic Hermite with position, first and second
/// derivative matched at every knot. Knot slopes are the 3-point (non-uniform) derivative
/// estimate, zero at the ends and at local extrema or where a neighbouring segment is flat (so
/// repeated values hover without overshoot); knot curvatures are the central difference of the
/// neighbouring slopes, zero where the slope is zero.
class QuinticHermiteSpline {
 public:
  QuinticHermiteSpline() = default;
  /// `t` strictly increasing, same size as `y`, at least 2 knots.
  QuinticHermiteSpline(std::vector<double> t, std::vector<double> y);
  /// Value and first two derivatives at t (clamped to the knot range; outside, derivatives 0).
  void Evaluate(double t, double* y, double* dy, double* ddy) const;

 private:
  std::vector<double> t_;
  std::vector<Eigen::Matrix<double, 6, 1>> coeffs_;  ///< per segment, in s = (t - t_i) / h_i
};

/// Smooth synthetic flight through waypoints: C2 position (analytic velocity and acceleration)
/// and C2 Euler angles (analytic, continuous body angular rate). This is quadrotor-like motion:
/// take-off, hover (repeated waypoints), yaw turns, roll/pitch swings.
class WaypointTrajectory : public MotionModel {
 public:
  /// Throws vinsm::Error (prefixed by `where`) for fewer than 2 waypoints or non-increasing t.
  explicit WaypointTrajectory(const std::vector<Waypoint>& waypoints,
                              const std::string& where = "trajectory");
  double Duration() const override { return duration_; }
  KinematicState Evaluate(double t) const override;

 private:
  double t0_ = 0.0;
  double duration_ = 0.0;
  QuinticHermiteSpline x_, y_, z_, yaw_, pitch_, roll_;
};

/// Body angular rate of R = Rz(yaw) Ry(pitch) Rx(roll) given the Euler angle rates.
Eigen::Vector3d EulerZyxRatesToBodyRate(double yaw, double pitch, double roll, double dyaw,
                                        double dpitch, double droll);
/// R_w_b of the ZYX Euler angles.
Eigen::Quaterniond EulerZyxToQuaternion(double yaw, double pitch, double roll);

/// A real recorded trajectory (EuRoC ground truth, body = IMU) made continuous: positions by
/// cubic Hermite interpolation of the recorded positions and velocities (C1), rotations by slerp
/// between consecutive samples (angular rate piecewise constant). Used to render cameras along
/// real flights; the IMU of such a run is the recorded one.
class RecordedTrajectory : public MotionModel {
 public:
  /// `states` ordered by strictly increasing t_ns, at least 2. Time 0 is states.front().t_ns.
  /// Throws vinsm::Error (prefixed by `where`) otherwise.
  RecordedTrajectory(std::vector<GroundTruthState> states, const std::string& where);
  double Duration() const override { return duration_; }
  KinematicState Evaluate(double t) const override;
  std::int64_t start_ns() const { return states_.front().t_ns; }
  const std::vector<GroundTruthState>& states() const { return states_; }

 private:
  std::vector<GroundTruthState> states_;
  double duration_ = 0.0;
};

/// Axis-aligned bounds of the positions visited by `motion`, sampled every `step_s` seconds.
void TrajectoryBounds(const MotionModel& motion, double step_s, Eigen::Vector3d* min_p,
                      Eigen::Vector3d* max_p);

}  // namespace vinsm::sim
