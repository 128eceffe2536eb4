#include "vinsm/imu/preintegration.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imu_test_utils.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

using testing::MatrixNear;
using testing::RandomVector;
using testing::SmoothTrajectory;

constexpr double kRadToDeg = 180.0 / testing::kPi;

ImuNoise TestNoise() {
  ImuNoise n;
  n.gyro_noise_density = 1.7e-4;
  n.accel_noise_density = 2.0e-3;
  n.gyro_random_walk = 2.0e-5;
  n.accel_random_walk = 3.0e-3;
  return n;
}

// Relative motion between t_i and t_j from the analytic trajectory, as preintegrated deltas.
struct TrueDeltas {
  Eigen::Vector3d dp;
  Eigen::Quaterniond dq;
  Eigen::Vector3d dv;
};

TrueDeltas GroundTruthDeltas(const SmoothTrajectory& traj, double ti, double tj) {
  const ImuState si = traj.State(ti);
  const ImuState sj = traj.State(tj);
  const double T = tj - ti;
  const Eigen::Vector3d g = GravityW();
  TrueDeltas d;
  d.dp = si.q.conjugate() * (sj.p - si.p - si.v * T - 0.5 * T * T * g);
  d.dv = si.q.conjugate() * (sj.v - si.v - T * g);
  d.dq = si.q.conjugate() * sj.q;
  return d;
}

struct DeltaErrors {
  double pos_m;
  double rot_deg;
  double vel_mps;
};

DeltaErrors CompareToTruth(const Preintegration& pre, const TrueDeltas& truth) {
  return {(pre.DeltaP() - truth.dp).norm(),
          LogSO3(pre.DeltaQ().conjugate() * truth.dq).norm() * kRadToDeg,
          (pre.DeltaV() - truth.dv).norm()};
}

std::string FormatVector(const Eigen::Vector3d& v) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "(%.3g, %.3g, %.3g)", v[0], v[1], v[2]);
  return buf;
}

std::int64_t PeriodNs(double rate_hz) { return SecToNs(1.0 / rate_hz); }

TEST(SmoothTrajectory, DerivativesMatchFiniteDifferences) {
  const SmoothTrajectory traj;
  const double h = 1e-5;
  for (double t : {0.0, 0.37, 1.2, 2.9}) {
    EXPECT_TRUE(MatrixNear(traj.Velocity(t),
                           (traj.Position(t + h) - traj.Position(t - h)) / (2 * h), 1e-8));
    EXPECT_TRUE(MatrixNear(traj.Acceleration(t),
                           (traj.Velocity(t + h) - traj.Velocity(t - h)) / (2 * h), 1e-8));
    const Eigen::Vector3d w_num =
        LogSO3(traj.Rotation(t - h).conjugate() * traj.Rotation(t + h)) / (2 * h);
    EXPECT_TRUE(MatrixNear(traj.BodyRate(t), w_num, 1e-8));
  }
}

TEST(ImuNoise, FromCalibScalesAllDensities) {
  ImuCalib calib;
  const ImuNoise n = ImuNoise::FromCalib(calib, 2.0);
  EXPECT_DOUBLE_EQ(n.gyro_noise_density, 2.0 * calib.gyro_noise_density);
  EXPECT_DOUBLE_EQ(n.accel_noise_density, 2.0 * calib.accel_noise_density);
  EXPECT_DOUBLE_EQ(n.gyro_random_walk, 2.0 * calib.gyro_random_walk);
  EXPECT_DOUBLE_EQ(n.accel_random_walk, 2.0 * calib.accel_random_walk);
  EXPECT_THROW(ImuNoise::FromCalib(calib, 0.0), Error);
  calib.accel_random_walk = -1.0;
  EXPECT_THROW(ImuNoise::FromCalib(calib, 1.0), Error);
}

// Noise-free midpoint integration over 0.5 s against the analytic relative motion.
DeltaErrors NoiseFreeErrors(double rate_hz, const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) {
  const SmoothTrajectory traj;
  const std::int64_t t0 = SecToNs(1.0);
  const std::int64_t t1 = SecToNs(1.5);
  const auto samples = traj.Samples(t0, t1, PeriodNs(rate_hz), ba, bg);
  const Preintegration pre = Preintegration::FromSamples(samples, t0, t1, ba, bg, TestNoise());
  EXPECT_NEAR(pre.SumDt(), 0.5, 1e-12);
  return CompareToTruth(pre, GroundTruthDeltas(traj, 1.0, 1.5));
}

TEST(Preintegration, NoiseFreeMatchesGroundTruth) {
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const DeltaErrors e200 = NoiseFreeErrors(200.0, zero, zero);
  const DeltaErrors e1000 = NoiseFreeErrors(1000.0, zero, zero);
  std::printf("200 Hz: dp %.3g m, dq %.3g deg, dv %.3g m/s; 1000 Hz: %.3g m, %.3g deg, %.3g m/s\n",
              e200.pos_m, e200.rot_deg, e200.vel_mps, e1000.pos_m, e1000.rot_deg, e1000.vel_mps);
  EXPECT_LT(e200.pos_m, 1e-3);
  EXPECT_LT(e200.rot_deg, 1e-2);
  EXPECT_LT(e200.vel_mps, 2e-3);
  // Second-order scheme: 5x the rate gives ~25x smaller errors.
  EXPECT_LT(e1000.pos_m, e200.pos_m / 10.0);
  EXPECT_LT(e1000.rot_deg, e200.rot_deg / 10.0);
  EXPECT_LT(e1000.vel_mps, e200.vel_mps / 10.0);
}

TEST(Preintegration, NoiseFreeWithKnownBiasesMatchesGroundTruth) {
  const Eigen::Vector3d ba(0.2, -0.1, 0.15);
  const Eigen::Vector3d bg(0.01, 0.02, -0.015);
  const DeltaErrors e = NoiseFreeErrors(200.0, ba, bg);
  EXPECT_LT(e.pos_m, 1e-3);
  EXPECT_LT(e.rot_deg, 1e-2);
}

TEST(Preintegration, EvaluateOfTrueStatesIsNearZero) {
  const SmoothTrajectory traj;
  const Eigen::Vector3d ba(0.2, -0.1, 0.15);
  const Eigen::Vector3d bg(0.01, 0.02, -0.015);
  const std::int64_t t0 = SecToNs(2.0);
  const std::int64_t t1 = SecToNs(2.5);
  for (double rate : {200.0, 1000.0}) {
    const auto samples = traj.Samples(t0, t1, PeriodNs(rate), ba, bg);
    const Preintegration pre = Preintegration::FromSamples(samples, t0, t1, ba, bg, TestNoise());
    const Vector15d r = pre.Evaluate(traj.State(2.0, ba, bg), traj.State(2.5, ba, bg));
    EXPECT_LT(r.segment<3>(Preintegration::kP).norm(), 1e-3) << rate;
    EXPECT_LT(r.segment<3>(Preintegration::kR).norm() * kRadToDeg, 1e-2) << rate;
    EXPECT_LT(r.segment<3>(Preintegration::kV).norm(), 2e-3) << rate;
    EXPECT_EQ(r.tail<6>().norm(), 0.0);
    // Predict is the inverse of Evaluate: zero residual to rounding.
    const ImuState pred = pre.Predict(traj.State(2.0, ba, bg));
    EXPECT_LT(pre.Evaluate(traj.State(2.0, ba, bg), pred).norm(), 1e-12);
    EXPECT_LT((pred.p - traj.Position(2.5)).norm(), 1e-3);
  }
}

// Central differences of the re-integrated deltas w.r.t. each bias component.
TEST(Preintegration, BiasJacobiansMatchReintegration) {
  const SmoothTrajectory traj;
  const Eigen::Vector3d ba(0.05, -0.02, 0.03);
  const Eigen::Vector3d bg(0.004, -0.006, 0.002);
  const std::int64_t t0 = SecToNs(0.3);
  const std::int64_t t1 = SecToNs(0.8);
  const auto samples = traj.Samples(t0 - PeriodNs(200), t1 + PeriodNs(200), PeriodNs(200));
  const Preintegration pre =
      Preintegration::FromSamples(samples, t0 + 1234567, t1 - 765432, ba, bg, TestNoise());

  const double h = 1e-6;
  Eigen::Matrix<double, 9, 6> numeric;  // rows [dp, dtheta, dv], columns [ba, bg]
  for (int c = 0; c < 6; ++c) {
    Eigen::Matrix<double, 6, 1> db = Eigen::Matrix<double, 6, 1>::Zero();
    db[c] = h;
    Preintegration plus = pre;
    Preintegration minus = pre;
    plus.Repropagate(ba + db.head<3>(), bg + db.tail<3>());
    minus.Repropagate(ba - db.head<3>(), bg - db.tail<3>());
    numeric.block<3, 1>(0, c) = (plus.DeltaP() - minus.DeltaP()) / (2 * h);
    numeric.block<3, 1>(3, c) = (LogSO3(pre.DeltaQ().conjugate() * plus.DeltaQ()) -
                                 LogSO3(pre.DeltaQ().conjugate() * minus.DeltaQ())) /
                                (2 * h);
    numeric.block<3, 1>(6, c) = (plus.DeltaV() - minus.DeltaV()) / (2 * h);
  }
  const Eigen::Matrix<double, 9, 6> analytic = pre.Jacobian().block<9, 6>(0, Preintegration::kBa);
  EXPECT_TRUE(MatrixNear(analytic, numeric, 1e-6));
  // The helper is strict enough to reject a 1e-4 relative error in one entry.
  Eigen::Matrix<double, 9, 6> wrong = analytic;
  wrong(6, 0) *= 1.0001;
  EXPECT_FALSE(MatrixNear(wrong, numeric, 1e-6));
  // Rotation does not depend on the accelerometer bias; biases map to themselves.
  EXPECT_EQ((analytic.block<3, 3>(3, 0).norm()), 0.0);
  EXPECT_TRUE((pre.Jacobian().bottomRightCorner<6, 6>().isIdentity(0.0)));
}

// Deltas re-integrated with biases (ba + s * dba, bg + s * dbg) minus the first-order corrected
// deltas of the original: [dp error, dtheta error, dv error] norms.
Eigen::Vector3d CorrectionErrors(const Preintegration& pre, double s) {
  const Eigen::Vector3d ba = pre.LinearizedBa() + s * Eigen::Vector3d(0.2, 0.1, -0.3);
  const Eigen::Vector3d bg = pre.LinearizedBg() + s * Eigen::Vector3d(-0.02, 0.03, 0.01);
  Preintegration moved = pre;
  moved.Repropagate(ba, bg);
  return Eigen::Vector3d((moved.DeltaP() - pre.CorrectedDeltaP(ba, bg)).norm(),
                         LogSO3(moved.DeltaQ().conjugate() * pre.CorrectedDeltaQ(bg)).norm(),
                         (moved.DeltaV() - pre.CorrectedDeltaV(ba, bg)).norm());
}

TEST(Preintegration, FirstOrderBiasCorrectionIsSecondOrderAccurate) {
  const SmoothTrajectory traj;
  const Eigen::Vector3d ba(0.05, -0.02, 0.03);
  const Eigen::Vector3d bg(0.004, -0.006, 0.002);
  const auto samples = traj.Samples(0, SecToNs(0.5), PeriodNs(200));
  Preintegration pre = Preintegration::FromSamples(samples, 0, SecToNs(0.5), ba, bg, TestNoise());
  Preintegration moved = pre;
  moved.Repropagate(ba + Eigen::Vector3d(0.2, 0.1, -0.3), bg + Eigen::Vector3d(-0.02, 0.03, 0.01));
  const Eigen::Vector3d change((moved.DeltaP() - pre.DeltaP()).norm(),
                               LogSO3(pre.DeltaQ().conjugate() * moved.DeltaQ()).norm(),
                               (moved.DeltaV() - pre.DeltaV()).norm());
  // The correction removes most of the change, and what is left is quadratic in the bias
  // change: 10x smaller change, ~100x smaller error.
  const Eigen::Vector3d e1 = CorrectionErrors(pre, 1.0);
  const Eigen::Vector3d e01 = CorrectionErrors(pre, 0.1);
  std::printf("bias correction: change %s, error %s, error at 0.1x %s\n",
              FormatVector(change).c_str(), FormatVector(e1).c_str(), FormatVector(e01).c_str());
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(change[i], 1e-2) << i;
    EXPECT_LT(e1[i], 0.05 * change[i]) << i;
    EXPECT_LT(e01[i], e1[i] / 50.0) << i;
    EXPECT_GT(e01[i], e1[i] / 200.0) << i;
  }
  // Repropagate is exactly a fresh integration.
  const Preintegration fresh =
      Preintegration::FromSamples(samples, 0, SecToNs(0.5), ba * 2.0, bg * 2.0, TestNoise());
  pre.Repropagate(ba * 2.0, bg * 2.0);
  EXPECT_EQ((pre.DeltaP() - fresh.DeltaP()).norm(), 0.0);
  EXPECT_EQ((pre.Covariance() - fresh.Covariance()).norm(), 0.0);
  EXPECT_EQ((pre.Jacobian() - fresh.Jacobian()).norm(), 0.0);
}

// Monte Carlo: noisy sample streams (white noise density^2 / dt per sample, random-walk
// biases) versus the propagated covariance of the residual at the true states.
struct MonteCarloResult {
  Matrix15d sample_cov;
  Matrix15d propagated_cov;
};

MonteCarloResult RunMonteCarlo(const ImuNoise& noise, int runs) {
  const SmoothTrajectory traj;
  const std::int64_t period = PeriodNs(200);
  const double dt = NsToSec(period);
  const std::int64_t t0 = SecToNs(0.5);
  const std::int64_t t1 = SecToNs(1.0);
  const Eigen::Vector3d ba0(0.1, -0.05, 0.08);
  const Eigen::Vector3d bg0(0.01, 0.005, -0.01);
  const auto clean = traj.Samples(t0, t1, period);
  std::mt19937 rng(20240611);
  std::vector<Vector15d> residuals;
  residuals.reserve(static_cast<std::size_t>(runs));
  std::vector<ImuSample> noisy = clean;
  const Preintegration nominal = Preintegration::FromSamples(clean, t0, t1, ba0, bg0, noise);
  for (int run = 0; run < runs; ++run) {
    Eigen::Vector3d ba = ba0;
    Eigen::Vector3d bg = bg0;
    for (std::size_t k = 0; k < clean.size(); ++k) {
      if (k > 0) {
        ba += RandomVector(rng, noise.accel_random_walk * std::sqrt(dt));
        bg += RandomVector(rng, noise.gyro_random_walk * std::sqrt(dt));
      }
      noisy[k].accel =
          clean[k].accel + ba + RandomVector(rng, noise.accel_noise_density / std::sqrt(dt));
      noisy[k].gyro =
          clean[k].gyro + bg + RandomVector(rng, noise.gyro_noise_density / std::sqrt(dt));
    }
    const Preintegration pre = Preintegration::FromSamples(noisy, t0, t1, ba0, bg0, noise);
    residuals.push_back(pre.Evaluate(traj.State(0.5, ba0, bg0), traj.State(1.0, ba, bg)));
  }
  Vector15d mean = Vector15d::Zero();
  for (const auto& r : residuals) mean += r;
  mean /= runs;
  Matrix15d cov = Matrix15d::Zero();
  for (const auto& r : residuals) cov += (r - mean) * (r - mean).transpose();
  cov /= (runs - 1);
  return {cov, nominal.Covariance()};
}

// Entries compared relative to the propagated standard deviations (correlation scale), where
// the sampling error of 2000 runs is ~0.02-0.03.
::testing::AssertionResult CovarianceConsistent(const Matrix15d& sample, const Matrix15d& model,
                                                double tol) {
  const Vector15d sd = model.diagonal().cwiseSqrt();
  const Matrix15d normalized =
      sd.cwiseInverse().asDiagonal() * (sample - model) * sd.cwiseInverse().asDiagonal();
  Eigen::Index r = 0;
  Eigen::Index c = 0;
  const double worst = normalized.cwiseAbs().maxCoeff(&r, &c);
  if (worst <= tol) return ::testing::AssertionSuccess() << "worst " << worst;
  return ::testing::AssertionFailure()
         << "normalized difference " << worst << " at (" << r << ", " << c << "): sample "
         << sample(r, c) << " vs model " << model(r, c);
}

TEST(Preintegration, CovarianceMatchesMonteCarlo) {
  // Densities large enough that the bias random walk visibly couples into dp and dv.
  ImuNoise noise;
  noise.accel_noise_density = 0.02;
  noise.gyro_noise_density = 0.005;
  noise.accel_random_walk = 0.1;
  noise.gyro_random_walk = 0.01;
  const MonteCarloResult mc = RunMonteCarlo(noise, 2000);
  const auto ok = CovarianceConsistent(mc.sample_cov, mc.propagated_cov, 0.12);
  EXPECT_TRUE(ok);
  std::printf("Monte Carlo: %s\n", ok.message());
  for (int i = 0; i < 15; ++i) {
    EXPECT_NEAR(mc.sample_cov(i, i) / mc.propagated_cov(i, i), 1.0, 0.15) << "state " << i;
  }
  // The comparison rejects a model that halves the white noise or drops the bias random walk.
  EXPECT_FALSE(CovarianceConsistent(mc.sample_cov, 0.5 * mc.propagated_cov, 0.12));
  ImuNoise no_walk = noise;
  no_walk.accel_random_walk = 1e-9;
  no_walk.gyro_random_walk = 1e-9;
  const SmoothTrajectory traj;
  const auto clean = traj.Samples(SecToNs(0.5), SecToNs(1.0), PeriodNs(200));
  const Preintegration wrong = Preintegration::FromSamples(
      clean, SecToNs(0.5), SecToNs(1.0), Eigen::Vector3d(0.1, -0.05, 0.08),
      Eigen::Vector3d(0.01, 0.005, -0.01), no_walk);
  Matrix15d wrong_cov = wrong.Covariance();
  wrong_cov.bottomRightCorner<6, 6>() = mc.propagated_cov.bottomRightCorner<6, 6>();
  EXPECT_FALSE(CovarianceConsistent(mc.sample_cov, wrong_cov, 0.12));
}

TEST(Preintegration, SqrtInformationWhitensCovariance) {
  const SmoothTrajectory traj;
  const auto samples = traj.Samples(0, SecToNs(0.1), PeriodNs(200));
  const Preintegration pre = Preintegration::FromSamples(
      samples, 0, SecToNs(0.1), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), TestNoise());
  const Matrix15d S = pre.SqrtInformation();
  EXPECT_TRUE(MatrixNear(S * pre.Covariance() * S.transpose(), Matrix15d::Identity(), 1e-5));
  EXPECT_TRUE(S.isUpperTriangular());
  // A 4 ms interval of one IMU step and an interpolated end (two cameras a few milliseconds
  // apart): variances spanning ~10 orders of magnitude must still give an exact whitening.
  const Preintegration shortest = Preintegration::FromSamples(
      samples, SecToNs(0.0123), SecToNs(0.0163), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
      TestNoise());
  const Matrix15d S_short = shortest.SqrtInformation();
  const Matrix15d whitened = S_short * shortest.Covariance() * S_short.transpose();
  EXPECT_TRUE(MatrixNear(whitened, Matrix15d::Identity(), 1e-4)) << whitened;
  // A single midpoint step shorter than the IMU period: dp and dv share their noise, the
  // covariance is singular to first order, and the information stays finite.
  const Preintegration one_step = Preintegration::FromSamples(
      samples, SecToNs(0.0101), SecToNs(0.0138), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
      TestNoise());
  const Matrix15d S_one = one_step.SqrtInformation();
  EXPECT_TRUE(S_one.allFinite());
  EXPECT_GT(S_one.diagonal().minCoeff(), 0.0);
  // No step integrated: no information.
  const Preintegration empty(samples[0].accel, samples[0].gyro, Eigen::Vector3d::Zero(),
                             Eigen::Vector3d::Zero(), TestNoise());
  EXPECT_THROW(empty.SqrtInformation(), Error);
}

void ExpectSamePreintegration(const Preintegration& a, const Preintegration& b, double tol,
                              double cov_tol) {
  EXPECT_NEAR(a.SumDt(), b.SumDt(), 1e-12);
  EXPECT_TRUE(MatrixNear(a.DeltaP(), b.DeltaP(), tol));
  EXPECT_TRUE(MatrixNear(a.DeltaV(), b.DeltaV(), tol));
  EXPECT_LT(LogSO3(a.DeltaQ().conjugate() * b.DeltaQ()).norm(), tol);
  EXPECT_TRUE(MatrixNear(a.Jacobian(), b.Jacobian(), tol));
  const Vector15d sd = b.Covariance().diagonal().cwiseSqrt();
  EXPECT_TRUE(MatrixNear(
      sd.cwiseInverse().asDiagonal() * a.Covariance() * sd.cwiseInverse().asDiagonal(),
      sd.cwiseInverse().asDiagonal() * b.Covariance() * sd.cwiseInverse().asDiagonal(), cov_tol));
}

TEST(Preintegration, MergeEqualsWholeInterval) {
  const SmoothTrajectory traj;
  const Eigen::Vector3d ba(0.05, -0.02, 0.03);
  const Eigen::Vector3d bg(0.004, -0.006, 0.002);
  const auto samples = traj.Samples(0, SecToNs(2.0), PeriodNs(200));
  const std::int64_t ti = SecToNs(0.5013);
  const std::int64_t tk = SecToNs(1.2071);
  const Preintegration whole = Preintegration::FromSamples(samples, ti, tk, ba, bg, TestNoise());
  {
    // Middle frame on an IMU stamp: identical steps, identical result.
    const std::int64_t tj = SecToNs(0.8);
    const Preintegration a = Preintegration::FromSamples(samples, ti, tj, ba, bg, TestNoise());
    const Preintegration b = Preintegration::FromSamples(samples, tj, tk, ba, bg, TestNoise());
    ExpectSamePreintegration(Preintegration::Merge(a, b), whole, 1e-12, 1e-12);
  }
  {
    // Middle frame between stamps: one step is split at the interpolated measurement, which
    // changes the deltas at O(dt^3) and the step's discretised noise slightly.
    const std::int64_t tj = SecToNs(0.8123);
    const Preintegration a = Preintegration::FromSamples(samples, ti, tj, ba, bg, TestNoise());
    Preintegration b = Preintegration::FromSamples(samples, tj, tk, ba, bg, TestNoise());
    b.Repropagate(ba + Eigen::Vector3d::Constant(0.1), bg);  // merged uses a's biases
    const Preintegration merged = Preintegration::Merge(a, b);
    EXPECT_EQ(merged.Samples().size(), a.Samples().size() + b.Samples().size() - 1);
    ExpectSamePreintegration(merged, whole, 1e-6, 1e-4);
  }
}

TEST(Preintegration, BoundaryInterpolationIntegratesExactInterval) {
  const SmoothTrajectory traj;
  const auto samples = traj.Samples(0, SecToNs(3.0), PeriodNs(200));
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  // Frame stamps 2.3 ms and 1.7 ms away from the nearest IMU stamps.
  const std::int64_t ti = SecToNs(1.0023);
  const std::int64_t tj = SecToNs(1.5017);
  const Preintegration pre = Preintegration::FromSamples(samples, ti, tj, zero, zero, TestNoise());
  EXPECT_NEAR(pre.SumDt(), NsToSec(tj - ti), 1e-12);
  const DeltaErrors e = CompareToTruth(pre, GroundTruthDeltas(traj, NsToSec(ti), NsToSec(tj)));
  std::printf("unaligned interval: dp %.3g m, dq %.3g deg, dv %.3g m/s\n", e.pos_m, e.rot_deg,
              e.vel_mps);
  // As accurate as an interval on the IMU grid (5e-6 m, 1.2e-4 deg, 1.1e-5 m/s at 200 Hz).
  EXPECT_LT(e.pos_m, 1e-5);
  EXPECT_LT(e.rot_deg, 2e-4);
  EXPECT_LT(e.vel_mps, 2e-5);
  // Snapping to the nearest IMU stamps instead would be visibly wrong.
  const Preintegration snapped =
      Preintegration::FromSamples(samples, SecToNs(1.0), SecToNs(1.5), zero, zero, TestNoise());
  const DeltaErrors e_snap =
      CompareToTruth(snapped, GroundTruthDeltas(traj, NsToSec(ti), NsToSec(tj)));
  EXPECT_GT(e_snap.pos_m, 10.0 * e.pos_m);
  // Both frames inside one IMU period.
  const std::int64_t ta = SecToNs(2.0011);
  const std::int64_t tb = SecToNs(2.0042);
  const Preintegration tiny = Preintegration::FromSamples(samples, ta, tb, zero, zero, TestNoise());
  EXPECT_EQ(tiny.Samples().size(), 2u);
  EXPECT_NEAR(tiny.SumDt(), NsToSec(tb - ta), 1e-15);
  const DeltaErrors e_tiny =
      CompareToTruth(tiny, GroundTruthDeltas(traj, NsToSec(ta), NsToSec(tb)));
  std::printf("interval inside one IMU period: dp %.3g m, dq %.3g deg, dv %.3g m/s\n", e_tiny.pos_m,
              e_tiny.rot_deg, e_tiny.vel_mps);
  EXPECT_LT(e_tiny.pos_m, 2e-8);
  EXPECT_LT(e_tiny.vel_mps, 5e-7);
}

TEST(Preintegration, RejectsBadIntervalsAndSteps) {
  const SmoothTrajectory traj;
  const auto samples = traj.Samples(0, SecToNs(1.0), PeriodNs(200));
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  EXPECT_THROW(
      Preintegration::FromSamples(samples, SecToNs(0.5), SecToNs(1.2), zero, zero, TestNoise()),
      Error);
  EXPECT_THROW(
      Preintegration::FromSamples(samples, SecToNs(0.5), SecToNs(0.5), zero, zero, TestNoise()),
      Error);
  EXPECT_THROW(Preintegration::FromSamples({}, 0, 1, zero, zero, TestNoise()), Error);
  auto unordered = samples;
  std::swap(unordered[50].t_ns, unordered[51].t_ns);
  EXPECT_THROW(
      Preintegration::FromSamples(unordered, SecToNs(0.1), SecToNs(0.9), zero, zero, TestNoise()),
      Error);
  Preintegration pre(samples[0].accel, samples[0].gyro, zero, zero, TestNoise());
  EXPECT_THROW(pre.Integrate(0.0, samples[1].accel, samples[1].gyro), Error);
  EXPECT_THROW(pre.Integrate(-0.005, samples[1].accel, samples[1].gyro), Error);
}

}  // namespace
}  // namespace vinsm
