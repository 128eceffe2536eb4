#include "vinsm/sim/trajectory.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <utility>

#include <fmt/format.h>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm::sim {
namespace {

// Segment index i with t_[i] <= t < t_[i+1], for t inside the knot range.
std::size_t FindSegment(const std::vector<double>& knots, double t) {
  const auto it = std::upper_bound(knots.begin(), knots.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - knots.begin());
  return std::min(std::max<std::size_t>(i, 1), knots.size() - 1) - 1;
}

}  // namespace

QuinticHermiteSpline::QuinticHermiteSpline(std::vector<double> t, std::vector<double> y)
    : t_(std::move(t)) {
  assert(t_.size() == y.size() && t_.size() >= 2);
  const std::size_t n = t_.size();
  std::vector<double> slope(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) slope[i] = (y[i + 1] - y[i]) / (t_[i + 1] - t_[i]);

  std::vector<double> dy(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double d0 = slope[i - 1];
    const double d1 = slope[i];
    // A flat neighbour (hover) or a sign change (extremum) stops the channel at the knot, which
    // keeps every segment monotone between its knots.
    if (d0 * d1 <= 0.0) continue;
    const double h0 = t_[i] - t_[i - 1];
    const double h1 = t_[i + 1] - t_[i];
    dy[i] = (h1 * d0 + h0 * d1) / (h0 + h1);
  }
  std::vector<double> ddy(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (dy[i] == 0.0) continue;
    ddy[i] = (dy[i + 1] - dy[i - 1]) / (t_[i + 1] - t_[i - 1]);
  }

  coeffs_.resize(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = t_[i + 1] - t_[i];
    Eigen::Matrix<double, 6, 1>& c = coeffs_[i];
    c[0] = y[i];
    c[1] = dy[i] * h;
    c[2] = 0.5 * ddy[i] * h * h;
    // Remaining end conditions P(1), P'(1), P''(1) in the normalised variable s.
    const double A = y[i + 1] - (c[0] + c[1] + c[2]);
    const double B = dy[i + 1] * h - (c[1] + 2.0 * c[2]);
    const double C = ddy[i + 1] * h * h - 2.0 * c[2];
    c[3] = 10.0 * A - 4.0 * B + 0.5 * C;
    c[4] = -15.0 * A + 7.0 * B - C;
    c[5] = 6.0 * A - 3.0 * B + 0.5 * C;
  }
}

void QuinticHermiteSpline::Evaluate(double t, double* y, double* dy, double* ddy) const {
  assert(!coeffs_.empty());
  if (t <= t_.front() || t >= t_.back()) {
    const bool front = t <= t_.front();
    const Eigen::Matrix<double, 6, 1>& c = front ? coeffs_.front() : coeffs_.back();
    *y = front ? c[0] : c.sum();
    // End knots have zero slope and curvature by construction.
    *dy = 0.0;
    *ddy = 0.0;
    return;
  }
  const std::size_t i = FindSegment(t_, t);
  const double h = t_[i + 1] - t_[i];
  const double s = (t - t_[i]) / h;
  const Eigen::Matrix<double, 6, 1>& c = coeffs_[i];
  *y = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
  const double ds = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
  const double dds = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
  *dy = ds / h;
  *ddy = dds / (h * h);
}

Eigen::Quaterniond EulerZyxToQuaternion(double yaw, double pitch, double roll) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .normalized();
}

Eigen::Vector3d EulerZyxRatesToBodyRate(double yaw, double pitch, double roll, double dyaw,
                                        double dpitch, double droll) {
  (void)yaw;  // the body rate does not depend on the heading
  const double sr = std::sin(roll), cr = std::cos(roll);
  const double sp = std::sin(pitch), cp = std::cos(pitch);
  // omega_b = Rx^T Ry^T [0 0 dyaw] + Rx^T [0 dpitch 0] + [droll 0 0].
  return Eigen::Vector3d(droll - dyaw * sp, dpitch * cr + dyaw * sr * cp,
                         -dpitch * sr + dyaw * cr * cp);
}

WaypointTrajectory::WaypointTrajectory(const std::vector<Waypoint>& waypoints,
                                       const std::string& where) {
  if (waypoints.size() < 2) {
    throw Error(fmt::format("{}: expected at least 2 waypoints, got {}", where, waypoints.size()));
  }
  std::vector<double> t, x, y, z, yaw, pitch, roll;
  for (std::size_t i = 0; i < waypoints.size(); ++i) {
    const Waypoint& w = waypoints[i];
    if (i > 0 && !(w.t > waypoints[i - 1].t)) {
      throw Error(fmt::format("{}: waypoints[{}].t = {} is not after the previous waypoint ({})",
                              where, i, w.t, waypoints[i - 1].t));
    }
    if (!w.p_w.allFinite() || !std::isfinite(w.yaw + w.pitch + w.roll)) {
      throw Error(fmt::format("{}: waypoints[{}] has a non-finite value", where, i));
    }
    if (std::abs(w.pitch) > 1.4) {
      throw Error(fmt::format("{}: waypoints[{}].pitch must be within +-80 deg (Euler singularity)",
                              where, i));
    }
    t.push_back(w.t);
    x.push_back(w.p_w.x());
    y.push_back(w.p_w.y());
    z.push_back(w.p_w.z());
    yaw.push_back(w.yaw);
    pitch.push_back(w.pitch);
    roll.push_back(w.roll);
  }
  t0_ = t.front();
  duration_ = t.back() - t.front();
  x_ = QuinticHermiteSpline(t, x);
  y_ = QuinticHermiteSpline(t, y);
  z_ = QuinticHermiteSpline(t, z);
  yaw_ = QuinticHermiteSpline(t, yaw);
  pitch_ = QuinticHermiteSpline(t, pitch);
  roll_ = QuinticHermiteSpline(t, roll);
}

KinematicState WaypointTrajectory::Evaluate(double t_rel) const {
  const double t = t0_ + std::clamp(t_rel, 0.0, duration_);
  KinematicState s;
  Eigen::Vector3d p;
  x_.Evaluate(t, &p.x(), &s.v_w.x(), &s.a_w.x());
  y_.Evaluate(t, &p.y(), &s.v_w.y(), &s.a_w.y());
  z_.Evaluate(t, &p.z(), &s.v_w.z(), &s.a_w.z());
  double yaw, dyaw, ddyaw, pitch, dpitch, ddpitch, roll, droll, ddroll;
  yaw_.Evaluate(t, &yaw, &dyaw, &ddyaw);
  pitch_.Evaluate(t, &pitch, &dpitch, &ddpitch);
  roll_.Evaluate(t, &roll, &droll, &ddroll);
  s.T_w_b = Pose3(EulerZyxToQuaternion(yaw, pitch, roll), p);
  s.omega_b = EulerZyxRatesToBodyRate(yaw, pitch, roll, dyaw, dpitch, droll);
  return s;
}

RecordedTrajectory::RecordedTrajectory(std::vector<GroundTruthState> states,
                                       const std::string& where)
    : states_(std::move(states)) {
  if (states_.size() < 2) {
    throw Error(
        fmt::format("{}: expected at least 2 ground-truth rows, got {}", where, states_.size()));
  }
  for (std::size_t i = 1; i < states_.size(); ++i) {
    if (states_[i].t_ns <= states_[i - 1].t_ns) {
      throw Error(fmt::format("{}: ground-truth row {} is not after the previous one", where, i));
    }
  }
  duration_ = NsToSec(states_.back().t_ns - states_.front().t_ns);
}

KinematicState RecordedTrajectory::Evaluate(double t_rel) const {
  const double t = std::clamp(t_rel, 0.0, duration_);
  const std::int64_t t0 = states_.front().t_ns;
  // Binary search on relative seconds; rows are ~5 ms apart, far above double resolution.
  const auto it = std::upper_bound(
      states_.begin(), states_.end(), t,
      [t0](double value, const GroundTruthState& s) { return value < NsToSec(s.t_ns - t0); });
  std::size_t i = static_cast<std::size_t>(it - states_.begin());
  i = std::min(std::max<std::size_t>(i, 1), states_.size() - 1) - 1;
  const GroundTruthState& a = states_[i];
  const GroundTruthState& b = states_[i + 1];
  const double ta = NsToSec(a.t_ns - t0);
  const double h = NsToSec(b.t_ns - a.t_ns);
  const double s = std::clamp((t - ta) / h, 0.0, 1.0);

  // Cubic Hermite in position with the recorded velocities as end tangents.
  const double s2 = s * s, s3 = s2 * s;
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2,
               h11 = s3 - s2;
  const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s,
               d11 = 3 * s2 - 2 * s;
  const double e00 = 12 * s - 6, e10 = 6 * s - 4, e01 = -12 * s + 6, e11 = 6 * s - 2;
  const Eigen::Vector3d& pa = a.T_w_b.p;
  const Eigen::Vector3d& pb = b.T_w_b.p;
  KinematicState out;
  const Eigen::Vector3d p = h00 * pa + h10 * h * a.v_w + h01 * pb + h11 * h * b.v_w;
  out.v_w = (d00 * pa + d10 * h * a.v_w + d01 * pb + d11 * h * b.v_w) / h;
  out.a_w = (e00 * pa + e10 * h * a.v_w + e01 * pb + e11 * h * b.v_w) / (h * h);

  const Eigen::Vector3d phi = LogSO3(a.T_w_b.q.conjugate() * b.T_w_b.q);
  out.T_w_b = Pose3(a.T_w_b.q * ExpSO3(s * phi), p);
  out.omega_b = phi / h;
  return out;
}

void TrajectoryBounds(const MotionModel& motion, double step_s, Eigen::Vector3d* min_p,
                      Eigen::Vector3d* max_p) {
  assert(step_s > 0.0);
  min_p->setConstant(std::numeric_limits<double>::infinity());
  max_p->setConstant(-std::numeric_limits<double>::infinity());
  const double duration = motion.Duration();
  const int n = static_cast<int>(std::ceil(duration / step_s));
  for (int k = 0; k <= n; ++k) {
    const Eigen::Vector3d p = motion.Evaluate(std::min(k * step_s, duration)).T_w_b.p;
    *min_p = min_p->cwiseMin(p);
    *max_p = max_p->cwiseMax(p);
  }
}

}  // namespace vinsm::sim
