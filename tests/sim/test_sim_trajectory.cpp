#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/sim/imu_synth.h"
#include "vinsm/sim/trajectory.h"

namespace vinsm::sim {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A flight with take-off, hover, a fast yaw turn, roll/pitch swings and a loop.
std::vector<Waypoint> TestFlight() {
  const auto wp = [](double t, double x, double y, double z, double yaw_deg, double pitch_deg,
                     double roll_deg) {
    Waypoint w;
    w.t = t;
    w.p_w = Eigen::Vector3d(x, y, z);
    w.yaw = yaw_deg * kDeg;
    w.pitch = pitch_deg * kDeg;
    w.roll = roll_deg * kDeg;
    return w;
  };
  return {wp(0.0, 0.0, 0.0, 0.2, 0, 0, 0),       wp(2.0, 0.0, 0.0, 1.2, 10, 0, 0),
          wp(3.0, 0.0, 0.0, 1.2, 10, 0, 0),      wp(4.5, 1.5, 0.5, 1.4, 100, 15, -10),
          wp(5.5, 2.0, 1.5, 1.0, 280, -20, 20),  wp(7.0, 0.5, 2.0, 1.5, 300, 5, -15),
          wp(8.5, -1.0, 1.0, 1.1, 200, -10, 10), wp(10.0, 0.0, 0.0, 1.0, 180, 0, 0)};
}

TEST(QuinticHermiteSpline, InterpolatesKnotsAndIsC2) {
  const std::vector<double> t = {0.0, 0.7, 1.5, 2.0, 3.2};
  const std::vector<double> y = {1.0, 2.0, 2.0, -1.0, 0.5};
  const QuinticHermiteSpline s(t, y);
  for (std::size_t i = 0; i < t.size(); ++i) {
    double v, dv, ddv;
    s.Evaluate(t[i], &v, &dv, &ddv);
    EXPECT_NEAR(v, y[i], 1e-12) << "knot " << i;
  }
  // Value, slope and curvature are continuous across interior knots.
  for (std::size_t i = 1; i + 1 < t.size(); ++i) {
    double a[3], b[3];
    s.Evaluate(t[i] - 1e-9, &a[0], &a[1], &a[2]);
    s.Evaluate(t[i] + 1e-9, &b[0], &b[1], &b[2]);
    EXPECT_NEAR(a[0], b[0], 1e-7);
    EXPECT_NEAR(a[1], b[1], 1e-6);
    EXPECT_NEAR(a[2], b[2], 1e-5);
  }
  // A repeated value hovers: the spline stays exactly there between the two knots.
  for (double tt = 0.7; tt <= 1.5; tt += 0.05) {
    double v, dv, ddv;
    s.Evaluate(tt, &v, &dv, &ddv);
    EXPECT_NEAR(v, 2.0, 1e-12);
    EXPECT_NEAR(dv, 0.0, 1e-12);
  }
}

TEST(QuinticHermiteSpline, DerivativesMatchNumericDifferentiation) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> value(-3.0, 3.0), gap(0.3, 1.5);
  std::vector<double> t = {0.0}, y = {value(rng)};
  for (int i = 0; i < 12; ++i) {
    t.push_back(t.back() + gap(rng));
    y.push_back(value(rng));
  }
  const QuinticHermiteSpline s(t, y);
  const double h = 1e-5;
  for (double tt = 0.01; tt < t.back() - 0.01; tt += 0.0371) {
    double v, dv, ddv, vp, dvp, ddvp, vm, dvm, ddvm;
    s.Evaluate(tt, &v, &dv, &ddv);
    s.Evaluate(tt + h, &vp, &dvp, &ddvp);
    s.Evaluate(tt - h, &vm, &dvm, &ddvm);
    EXPECT_NEAR(dv, (vp - vm) / (2 * h), 1e-6 * (1 + std::abs(dv))) << "t=" << tt;
    EXPECT_NEAR(ddv, (dvp - dvm) / (2 * h), 1e-5 * (1 + std::abs(ddv))) << "t=" << tt;
  }
}

TEST(EulerZyx, BodyRateMatchesNumericRotationDerivative) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-1.2, 1.2), rate(-3.0, 3.0);
  for (int trial = 0; trial < 50; ++trial) {
    const double yaw = 3 * angle(rng), pitch = angle(rng), roll = angle(rng);
    const double dyaw = rate(rng), dpitch = rate(rng), droll = rate(rng);
    const double h = 1e-6;
    const Eigen::Quaterniond q0 =
        EulerZyxToQuaternion(yaw - h * dyaw, pitch - h * dpitch, roll - h * droll);
    const Eigen::Quaterniond q1 =
        EulerZyxToQuaternion(yaw + h * dyaw, pitch + h * dpitch, roll + h * droll);
    const Eigen::Vector3d numeric = LogSO3(q0.conjugate() * q1) / (2 * h);
    const Eigen::Vector3d analytic = EulerZyxRatesToBodyRate(yaw, pitch, roll, dyaw, dpitch, droll);
    EXPECT_LT((numeric - analytic).norm(), 1e-6) << "trial " << trial;
  }
}

TEST(WaypointTrajectory, AnalyticDerivativesMatchNumericDifferentiation) {
  const WaypointTrajectory traj(TestFlight());
  ASSERT_DOUBLE_EQ(traj.Duration(), 10.0);
  const double h = 1e-5;
  for (double t = 0.013; t < traj.Duration() - 0.01; t += 0.0917) {
    const KinematicState s = traj.Evaluate(t);
    const KinematicState sp = traj.Evaluate(t + h);
    const KinematicState sm = traj.Evaluate(t - h);
    const Eigen::Vector3d v_num = (sp.T_w_b.p - sm.T_w_b.p) / (2 * h);
    const Eigen::Vector3d a_num = (sp.v_w - sm.v_w) / (2 * h);
    const Eigen::Vector3d w_num = LogSO3(sm.T_w_b.q.conjugate() * sp.T_w_b.q) / (2 * h);
    EXPECT_LT((v_num - s.v_w).norm(), 1e-6) << "t=" << t;
    EXPECT_LT((a_num - s.a_w).norm(), 1e-5) << "t=" << t;
    EXPECT_LT((w_num - s.omega_b).norm(), 1e-6) << "t=" << t;
  }
}

TEST(WaypointTrajectory, PassesThroughWaypointsAndIsC2AtKnots) {
  const std::vector<Waypoint> wps = TestFlight();
  const WaypointTrajectory traj(wps);
  for (const Waypoint& w : wps) {
    const KinematicState s = traj.Evaluate(w.t);
    EXPECT_LT((s.T_w_b.p - w.p_w).norm(), 1e-12);
    EXPECT_LT(LogSO3(s.T_w_b.q.conjugate() * EulerZyxToQuaternion(w.yaw, w.pitch, w.roll)).norm(),
              1e-12);
  }
  // Acceleration and angular rate (what the IMU sees) are continuous across every knot.
  for (std::size_t i = 1; i + 1 < wps.size(); ++i) {
    const KinematicState a = traj.Evaluate(wps[i].t - 1e-9);
    const KinematicState b = traj.Evaluate(wps[i].t + 1e-9);
    EXPECT_LT((a.a_w - b.a_w).norm(), 1e-5) << "knot " << i;
    EXPECT_LT((a.omega_b - b.omega_b).norm(), 1e-6) << "knot " << i;
  }
  // Starts and ends at rest.
  EXPECT_LT(traj.Evaluate(0.0).v_w.norm(), 1e-12);
  EXPECT_LT(traj.Evaluate(traj.Duration()).omega_b.norm(), 1e-12);
}

TEST(WaypointTrajectory, RejectsBadWaypoints) {
  std::vector<Waypoint> wps = TestFlight();
  wps[3].t = wps[2].t;
  EXPECT_THROW(WaypointTrajectory{wps}, Error);
  EXPECT_THROW(WaypointTrajectory{std::vector<Waypoint>(1)}, Error);
}

// Integrates gyro and accelerometer with RK4 (inputs linearly interpolated between samples).
struct NavState {
  Eigen::Quaterniond q;
  Eigen::Vector3d p, v;
};

NavState IntegrateImu(const std::vector<ImuSample>& imu, const NavState& start, double gravity) {
  const Eigen::Vector3d g(0.0, 0.0, -gravity);
  NavState x = start;
  for (std::size_t k = 0; k + 1 < imu.size(); ++k) {
    const double dt = (imu[k + 1].t_ns - imu[k].t_ns) * 1e-9;
    const auto input = [&](double alpha, Eigen::Vector3d* w, Eigen::Vector3d* a) {
      *w = (1 - alpha) * imu[k].gyro + alpha * imu[k + 1].gyro;
      *a = (1 - alpha) * imu[k].accel + alpha * imu[k + 1].accel;
    };
    // State derivative: q' = q * (0, w/2), v' = R a + g, p' = v.
    struct Deriv {
      Eigen::Vector4d dq;
      Eigen::Vector3d dv, dp;
    };
    const auto f = [&](const Eigen::Vector4d& qc, const Eigen::Vector3d& v, double alpha) {
      Eigen::Vector3d w, a;
      input(alpha, &w, &a);
      const Eigen::Quaterniond q(qc[3], qc[0], qc[1], qc[2]);
      const Eigen::Quaterniond qn = q.normalized();
      const Eigen::Quaterniond dq =
          q * Eigen::Quaterniond(0.0, 0.5 * w.x(), 0.5 * w.y(), 0.5 * w.z());
      return Deriv{dq.coeffs(), qn * a + g, v};
    };
    const Eigen::Vector4d q0 = x.q.coeffs();
    const Deriv k1 = f(q0, x.v, 0.0);
    const Deriv k2 = f(q0 + 0.5 * dt * k1.dq, x.v + 0.5 * dt * k1.dv, 0.5);
    const Deriv k3 = f(q0 + 0.5 * dt * k2.dq, x.v + 0.5 * dt * k2.dv, 0.5);
    const Deriv k4 = f(q0 + dt * k3.dq, x.v + dt * k3.dv, 1.0);
    const Eigen::Vector4d q1 = q0 + dt / 6 * (k1.dq + 2 * k2.dq + 2 * k3.dq + k4.dq);
    x.v += dt / 6 * (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv);
    x.p += dt / 6 * (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp);
    x.q = Eigen::Quaterniond(q1[3], q1[0], q1[1], q1[2]).normalized();
  }
  return x;
}

TEST(SynthesizeImu, NoiseFreeImuIntegratesToTheGroundTruth) {
  const WaypointTrajectory traj(TestFlight());
  ImuCalib calib;
  calib.rate_hz = 1000.0;
  ImuSynthOptions options;
  options.white_noise = false;
  options.bias_walk = false;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> gt;
  SynthesizeImu(traj, 5'000'000'000, traj.Duration(), calib, options, 3, &imu, &gt);
  ASSERT_EQ(imu.size(), 10001u);
  ASSERT_EQ(gt.size(), imu.size());
  EXPECT_EQ(imu.front().t_ns, 5'000'000'000);
  EXPECT_EQ(imu.back().t_ns, 15'000'000'000);

  const NavState start{gt.front().T_w_b.q, gt.front().T_w_b.p, gt.front().v_w};
  const NavState end = IntegrateImu(imu, start, calib.gravity_magnitude);
  EXPECT_LT((end.p - gt.back().T_w_b.p).norm(), 0.01);
  EXPECT_LT((end.v - gt.back().v_w).norm(), 0.005);
  EXPECT_LT(LogSO3(end.q.conjugate() * gt.back().T_w_b.q).norm(), 1e-4);
  // The flight really moved: a wrong sign or frame in the IMU model could not pass.
  EXPECT_GT((gt.back().T_w_b.p - gt.front().T_w_b.p).norm(), 0.5);
}

TEST(SynthesizeImu, NoiseAndBiasStatisticsFollowTheDensities) {
  // Hovering in place: the measured minus ideal values are pure noise + bias.
  Waypoint a, b;
  a.p_w = b.p_w = Eigen::Vector3d(0, 0, 1);
  b.t = 200.0;
  const WaypointTrajectory hover({a, b});
  ImuCalib calib;
  calib.rate_hz = 400.0;
  ImuSynthOptions options;
  options.bias_walk = false;
  options.initial_gyro_bias = Eigen::Vector3d(0.01, -0.02, 0.03);
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> gt;
  SynthesizeImu(hover, 0, hover.Duration(), calib, options, 5, &imu, &gt);
  Eigen::Vector3d mean_g = Eigen::Vector3d::Zero(), var_a = Eigen::Vector3d::Zero();
  for (const ImuSample& s : imu) {
    mean_g += s.gyro;
    var_a += (s.accel - Eigen::Vector3d(0, 0, calib.gravity_magnitude)).cwiseAbs2();
  }
  mean_g /= imu.size();
  var_a /= imu.size();
  EXPECT_LT((mean_g - options.initial_gyro_bias).norm(), 1e-4);
  const double sigma_a = calib.accel_noise_density * std::sqrt(calib.rate_hz);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(var_a[i]), sigma_a, 0.02 * sigma_a);

  // Bias random walk: the per-sample increments of the true bias have sigma walk * sqrt(dt).
  options.white_noise = false;
  options.bias_walk = true;
  SynthesizeImu(hover, 0, hover.Duration(), calib, options, 6, &imu, &gt);
  double sum2 = 0.0;
  for (std::size_t k = 1; k < gt.size(); ++k) sum2 += (gt[k].b_a - gt[k - 1].b_a).squaredNorm();
  const double step_sigma = std::sqrt(sum2 / (3.0 * (gt.size() - 1)));
  const double expected = calib.accel_random_walk * std::sqrt(1.0 / calib.rate_hz);
  EXPECT_NEAR(step_sigma, expected, 0.02 * expected);
  // Rows carry the bias that corrupted them.
  const ImuSample ideal =
      IdealImu(hover.Evaluate(NsToSec(imu[1000].t_ns)), calib.gravity_magnitude);
  EXPECT_LT((imu[1000].accel - ideal.accel - gt[1000].b_a).norm(), 1e-12);
}

TEST(SynthesizeImu, SameSeedSameSamples) {
  const WaypointTrajectory traj(TestFlight());
  ImuCalib calib;
  std::vector<ImuSample> a, b, c;
  std::vector<GroundTruthState> ga, gb, gc;
  SynthesizeImu(traj, 0, 2.0, calib, ImuSynthOptions{}, 42, &a, &ga);
  SynthesizeImu(traj, 0, 2.0, calib, ImuSynthOptions{}, 42, &b, &gb);
  SynthesizeImu(traj, 0, 2.0, calib, ImuSynthOptions{}, 43, &c, &gc);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].accel, b[k].accel);
    EXPECT_EQ(a[k].gyro, b[k].gyro);
  }
  EXPECT_NE(a[10].accel, c[10].accel);
}

TEST(RecordedTrajectory, InterpolatesSamplesAndVelocities) {
  // Samples of a known smooth motion: positions and velocities are reproduced between them.
  std::vector<GroundTruthState> states;
  const auto pos = [](double t) {
    return Eigen::Vector3d(std::sin(t), 0.5 * t * t, std::cos(2 * t));
  };
  const auto vel = [](double t) { return Eigen::Vector3d(std::cos(t), t, -2 * std::sin(2 * t)); };
  for (int k = 0; k <= 400; ++k) {
    const double t = k * 0.005;
    GroundTruthState s;
    s.t_ns = 1'000'000'000 + std::int64_t{5'000'000} * k;
    s.T_w_b = Pose3(ExpSO3(Eigen::Vector3d(0.3 * t, -0.2 * t, 0.5 * t)), pos(t));
    s.v_w = vel(t);
    states.push_back(s);
  }
  const RecordedTrajectory traj(states, "test");
  EXPECT_NEAR(traj.Duration(), 2.0, 1e-12);
  for (double t = 0.0013; t < 1.99; t += 0.0371) {
    const KinematicState s = traj.Evaluate(t);
    EXPECT_LT((s.T_w_b.p - pos(t)).norm(), 1e-8) << t;
    EXPECT_LT((s.v_w - vel(t)).norm(), 1e-5) << t;
    EXPECT_LT((s.omega_b - Eigen::Vector3d(0.3, -0.2, 0.5)).norm(), 1e-9) << t;
    EXPECT_LT(
        LogSO3(s.T_w_b.q.conjugate() * ExpSO3(Eigen::Vector3d(0.3 * t, -0.2 * t, 0.5 * t))).norm(),
        1e-9);
  }
  states[5].t_ns = states[4].t_ns;
  EXPECT_THROW(RecordedTrajectory(states, "test"), Error);
}

}  // namespace
}  // namespace vinsm::sim
