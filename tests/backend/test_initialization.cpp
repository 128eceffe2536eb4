#include "vinsm/backend/initialization.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "imu/imu_test_utils.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_types.h"
#include "vinsm/imu/preintegration.h"

namespace vinsm::backend {
namespace {

using Eigen::Vector3d;

constexpr double kRadToDeg = 180.0 / vinsm::testing::kPi;
constexpr std::int64_t kImuPeriodNs = 2'500'000;  // 400 Hz

/// A body at rest with a tilted attitude.
class StaticMotion {
 public:
  ImuState State(double /*t*/) const {
    ImuState s;
    s.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.2, Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-0.3, Vector3d::UnitX()));
    s.p = Vector3d(1.0, -2.0, 0.5);
    return s;
  }
  ImuSample Measure(std::int64_t t_ns, const Vector3d& ba, const Vector3d& bg) const {
    ImuSample m;
    m.t_ns = t_ns;
    m.accel = State(0.0).q.conjugate() * (-GravityW()) + ba;
    m.gyro = bg;
    return m;
  }
};

/// Frames every frame_period_ns (odd frames delayed by jitter_ns, so intervals differ) with
/// exact vision poses T_r_b = T_w_b0^-1 T_w_bk, and noise-free preintegrations between them
/// linearized at bg_lin[k % size] (accel bias zero).
struct SimulatedWindow {
  std::vector<Eigen::Quaterniond> q_r_b;
  std::vector<Vector3d> p_r_b;
  std::vector<Vector3d> v_r;  ///< true velocities, frame r
  Vector3d g_r;               ///< true gravity, frame r
  std::vector<Preintegration> preintegrations;

  std::vector<AlignmentFrame> Frames() const {
    std::vector<AlignmentFrame> frames(q_r_b.size());
    for (std::size_t k = 0; k < frames.size(); ++k) {
      frames[k].q_r_b = q_r_b[k];
      frames[k].p_r_b = p_r_b[k];
      if (k < preintegrations.size()) frames[k].to_next = &preintegrations[k];
    }
    return frames;
  }
};

template <class Motion>
SimulatedWindow Simulate(const Motion& motion, int n_frames, std::int64_t frame_period_ns,
                         const Vector3d& bg_true, const std::vector<Vector3d>& bg_lin,
                         std::int64_t jitter_ns = 0) {
  const std::int64_t t0_ns = 1'000'000'000;
  std::vector<std::int64_t> t_frames;
  for (int k = 0; k < n_frames; ++k)
    t_frames.push_back(t0_ns + k * frame_period_ns + (k % 2) * jitter_ns);
  std::vector<ImuSample> samples;
  for (std::int64_t t = t0_ns; t <= t_frames.back() + kImuPeriodNs; t += kImuPeriodNs) {
    samples.push_back(motion.Measure(t, Vector3d::Zero(), bg_true));
  }
  const ImuState s0 = motion.State(NsToSec(t0_ns));
  SimulatedWindow w;
  w.g_r = s0.q.conjugate() * GravityW();
  for (int k = 0; k < n_frames; ++k) {
    const std::int64_t t_ns = t_frames[static_cast<std::size_t>(k)];
    const ImuState s = motion.State(NsToSec(t_ns));
    w.q_r_b.push_back(s0.q.conjugate() * s.q);
    w.p_r_b.push_back(s0.q.conjugate() * (s.p - s0.p));
    w.v_r.push_back(s0.q.conjugate() * s.v);
    if (k + 1 < n_frames) {
      w.preintegrations.push_back(Preintegration::FromSamples(
          samples, t_ns, t_frames[static_cast<std::size_t>(k) + 1], Vector3d::Zero(),
          bg_lin[static_cast<std::size_t>(k) % bg_lin.size()], ImuNoise{}));
    }
  }
  return w;
}

/// Independent oracle: the cost of the documented (unweighted) alignment equations for a fixed
/// gravity g, minimised over the velocities, which are returned in *v.
double AlignmentCost(const std::vector<AlignmentFrame>& frames, const Vector3d& bg,
                     const Vector3d& g, std::vector<Vector3d>* v) {
  const Eigen::Index n = static_cast<Eigen::Index>(frames.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(6 * (n - 1), 3 * n);
  Eigen::VectorXd b(6 * (n - 1));
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    const AlignmentFrame& f = frames[static_cast<std::size_t>(k)];
    const AlignmentFrame& f1 = frames[static_cast<std::size_t>(k) + 1];
    const Preintegration& pre = *f.to_next;
    const double T = pre.SumDt();
    const Eigen::Matrix3d R = f.q_r_b.toRotationMatrix();
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    // R dp = p1 - p0 - v0 T - 0.5 g T^2  and  R dv = v1 - v0 - g T.
    A.block<3, 3>(6 * k, 3 * k) = T * I;
    b.segment<3>(6 * k) =
        f1.p_r_b - f.p_r_b - 0.5 * g * T * T - R * pre.CorrectedDeltaP(pre.LinearizedBa(), bg);
    A.block<3, 3>(6 * k + 3, 3 * k) = -I;
    A.block<3, 3>(6 * k + 3, 3 * k + 3) = I;
    b.segment<3>(6 * k + 3) = R * pre.CorrectedDeltaV(pre.LinearizedBa(), bg) + g * T;
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  v->resize(frames.size());
  for (Eigen::Index k = 0; k < n; ++k) (*v)[static_cast<std::size_t>(k)] = x.segment<3>(3 * k);
  return (A * x - b).squaredNorm();
}

double AngleDeg(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

double MaxVelocityError(const AlignmentResult& r, const SimulatedWindow& w) {
  double err = 0.0;
  for (std::size_t k = 0; k < w.v_r.size(); ++k) err = std::max(err, (r.v_r[k] - w.v_r[k]).norm());
  return err;
}

const Vector3d kGyroBias(0.01, -0.02, 0.015);

TEST(Initialization, MovingNoiseFreeRecoversBiasVelocitiesAndGravity) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  double peak_speed = 0.0;
  for (const Vector3d& v : w.v_r) peak_speed = std::max(peak_speed, v.norm());
  ASSERT_GT(peak_speed, 0.5);  // the window really moves

  const std::vector<AlignmentFrame> frames = w.Frames();
  const Vector3d bg = SolveGyroBias(frames);
  EXPECT_LT((bg - kGyroBias).norm(), 1e-4) << bg.transpose();

  const AlignmentResult r = VisualInertialAlignment(frames, bg);
  ASSERT_TRUE(r.ok) << r.failure;
  ASSERT_EQ(r.v_r.size(), frames.size());
  EXPECT_EQ(r.bg, bg);
  EXPECT_LT(MaxVelocityError(r, w), 0.01);
  EXPECT_LT(AngleDeg(r.g_r, w.g_r), 0.1);
  EXPECT_NEAR(r.g_r.norm(), 9.81, 1e-9);
  std::cout << "noise-free moving: bg err " << (bg - kGyroBias).norm() << " rad/s, max v err "
            << MaxVelocityError(r, w) << " m/s, g dir err " << AngleDeg(r.g_r, w.g_r) << " deg\n";
}

TEST(Initialization, GyroBiasIsAbsoluteForMixedLinearizationPointsAndUnevenFrames) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w =
      Simulate(motion, 10, 50'000'000, kGyroBias,
               {Vector3d::Zero(), 0.5 * kGyroBias, Vector3d(0.02, 0, 0)}, 17'000'000);
  const std::vector<AlignmentFrame> frames = w.Frames();
  const Vector3d bg = SolveGyroBias(frames);
  EXPECT_LT((bg - kGyroBias).norm(), 1e-4) << bg.transpose();
  const AlignmentResult r = VisualInertialAlignment(frames, bg);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(MaxVelocityError(r, w), 0.01);
  EXPECT_LT(AngleDeg(r.g_r, w.g_r), 0.1);
}

TEST(Initialization, AtRestGivesZeroVelocityAndGravity) {
  const StaticMotion motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  const std::vector<AlignmentFrame> frames = w.Frames();
  const Vector3d bg = SolveGyroBias(frames);
  EXPECT_LT((bg - kGyroBias).norm(), 1e-4) << bg.transpose();
  const AlignmentResult r = VisualInertialAlignment(frames, bg);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(MaxVelocityError(r, w), 1e-3);
  EXPECT_LT(AngleDeg(r.g_r, w.g_r), 0.01);
  EXPECT_NEAR(r.g_r.norm(), 9.81, 1e-9);
  // Tilted attitude: gravity in r is far from the body z axis, so a wrong sign would show.
  EXPECT_GT(AngleDeg(w.g_r, -Vector3d::UnitZ()), 10.0);
}

// 1 cm / 0.2 deg pose noise (sigma per axis) on 10 frames at 10 Hz, 20 seeded trials. Measured
// worst case: bg 0.016 rad/s, velocity 0.13 m/s, gravity direction 1.4 deg; bounds ~2x that.
TEST(Initialization, NoisyPosesGiveBoundedErrors) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow clean = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  std::mt19937 rng(20240611);
  double worst_bg = 0.0;
  double worst_v = 0.0;
  double worst_g = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<AlignmentFrame> frames = clean.Frames();
    for (AlignmentFrame& f : frames) {
      f.p_r_b += vinsm::testing::RandomVector(rng, 0.01);
      f.q_r_b = f.q_r_b * ExpSO3(vinsm::testing::RandomVector(rng, 0.2 / kRadToDeg));
    }
    const Vector3d bg = SolveGyroBias(frames);
    const AlignmentResult r = VisualInertialAlignment(frames, bg);
    ASSERT_TRUE(r.ok) << "trial " << trial << ": " << r.failure;
    worst_bg = std::max(worst_bg, (bg - kGyroBias).norm());
    worst_v = std::max(worst_v, MaxVelocityError(r, clean));
    worst_g = std::max(worst_g, AngleDeg(r.g_r, clean.g_r));
  }
  std::cout << "noisy poses (worst of 20): bg err " << worst_bg << " rad/s, max v err " << worst_v
            << " m/s, g dir err " << worst_g << " deg\n";
  EXPECT_LT(worst_bg, 0.03);
  EXPECT_LT(worst_v, 0.25);
  EXPECT_LT(worst_g, 3.0);
}

// With noisy poses the equations are inconsistent: the result must be the least-squares optimum
// on the sphere |g| = 9.81 (velocities from the oracle; every small rotation of g costs more).
TEST(Initialization, NoisyResultIsConstrainedLeastSquaresOptimum) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow clean =
      Simulate(motion, 12, 70'000'000, kGyroBias, {Vector3d::Zero()}, 23'000'000);
  std::mt19937 rng(99);
  std::vector<AlignmentFrame> frames = clean.Frames();
  for (AlignmentFrame& f : frames) {
    f.p_r_b += vinsm::testing::RandomVector(rng, 0.01);
    f.q_r_b = f.q_r_b * ExpSO3(vinsm::testing::RandomVector(rng, 0.2 / kRadToDeg));
  }
  const Vector3d bg = SolveGyroBias(frames);
  const AlignmentResult r = VisualInertialAlignment(frames, bg);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_NEAR(r.g_r.norm(), 9.81, 1e-9);
  std::vector<Vector3d> v_oracle;
  const double cost = AlignmentCost(frames, bg, r.g_r, &v_oracle);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    EXPECT_LT((r.v_r[k] - v_oracle[k]).norm(), 1e-9) << "frame " << k;
  }
  std::vector<Vector3d> unused;
  const Eigen::Matrix3d R_g =
      Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), r.g_r).toRotationMatrix();
  const std::array<Vector3d, 4> axes = {R_g.col(0), R_g.col(1), -R_g.col(0), -R_g.col(1)};
  for (const Vector3d& axis : axes) {
    const Vector3d g_perturbed = ExpSO3(1e-3 * axis) * r.g_r;
    EXPECT_GT(AlignmentCost(frames, bg, g_perturbed, &unused), cost) << axis.transpose();
  }
}

TEST(Initialization, WrongVisualScaleFails) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  std::vector<AlignmentFrame> frames = w.Frames();
  for (AlignmentFrame& f : frames) f.p_r_b *= 2.0;
  const AlignmentResult r = VisualInertialAlignment(frames, SolveGyroBias(frames));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("scaled by"), std::string::npos) << r.failure;
  // The same poses at metric scale pass the check.
  EXPECT_TRUE(VisualInertialAlignment(w.Frames(), kGyroBias).ok);
}

TEST(Initialization, GravityNormMismatchFails) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  AlignmentOptions options;
  options.gravity_magnitude = 8.5;  // 13% below the 9.81 the IMU data were made with
  const AlignmentResult r = VisualInertialAlignment(w.Frames(), kGyroBias, options);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("norm"), std::string::npos) << r.failure;
  options.gravity_magnitude = 9.0;  // within the default 10%
  EXPECT_TRUE(VisualInertialAlignment(w.Frames(), kGyroBias, options).ok);
}

TEST(Initialization, MissingPreintegrationOrTooFewFramesFails) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  std::vector<AlignmentFrame> frames = w.Frames();
  frames[4].to_next = nullptr;
  AlignmentResult r = VisualInertialAlignment(frames, kGyroBias);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("frame 4"), std::string::npos) << r.failure;

  const std::vector<AlignmentFrame> all = w.Frames();
  for (const int n : {0, 1, 2}) {
    const std::vector<AlignmentFrame> few(all.begin(), all.begin() + n);
    r = VisualInertialAlignment(few, kGyroBias);
    EXPECT_FALSE(r.ok) << n << " frames";
    EXPECT_NE(r.failure.find("at least 3 frames"), std::string::npos) << r.failure;
  }
  // One frame has no interval: nothing to estimate, the bias stays zero.
  const std::vector<AlignmentFrame> one(all.begin(), all.begin() + 1);
  EXPECT_EQ(SolveGyroBias(one), Vector3d::Zero());
}

// A camera mounted with a rotation and a 5-10 cm lever arm (T_b_c = T_imu_cam).
Pose3 TestExtrinsic() {
  return Pose3(Eigen::Quaterniond(Eigen::AngleAxisd(1.9, Vector3d(0.6, -0.5, 0.62).normalized())),
               Vector3d(0.07, -0.05, 0.06));
}

/// Camera poses T_c0_ck = T_c_b T_r_bk T_b_c of a simulated window, positions times `scale`.
std::vector<Pose3> CameraPoses(const SimulatedWindow& w, const Pose3& T_b_c, double scale) {
  std::vector<Pose3> T_c0_c;
  for (std::size_t k = 0; k < w.q_r_b.size(); ++k) {
    Pose3 T = T_b_c.Inverse() * Pose3(w.q_r_b[k], w.p_r_b[k]) * T_b_c;
    T.p *= scale;
    T_c0_c.push_back(T);
  }
  return T_c0_c;
}

std::vector<const Preintegration*> Intervals(const SimulatedWindow& w) {
  std::vector<const Preintegration*> pre;
  for (const Preintegration& p : w.preintegrations) pre.push_back(&p);
  return pre;
}

/// Body rotations q_r_bk = q_b_c q_c0_ck q_c_b for SolveGyroBias.
std::vector<AlignmentFrame> RotationFrames(const std::vector<Pose3>& T_c0_c, const Pose3& T_b_c,
                                           const SimulatedWindow& w) {
  std::vector<AlignmentFrame> frames(T_c0_c.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    frames[k].q_r_b = T_b_c.q * T_c0_c[k].q * T_b_c.q.conjugate();
    if (k < w.preintegrations.size()) frames[k].to_next = &w.preintegrations[k];
  }
  return frames;
}

double MaxVelocityError(const ScaledAlignmentResult& r, const SimulatedWindow& w) {
  double err = 0.0;
  for (std::size_t k = 0; k < w.v_r.size(); ++k) err = std::max(err, (r.v_r[k] - w.v_r[k]).norm());
  return err;
}

/// Independent oracle: the cost of the documented scaled alignment equations for a fixed
/// gravity g, minimised over the velocities and the scale (returned in *s).
double ScaledAlignmentCost(const std::vector<Pose3>& T_c0_c, const Pose3& T_b_c,
                           const SimulatedWindow& w, const Vector3d& bg, const Vector3d& g,
                           double* s) {
  const Eigen::Index n = static_cast<Eigen::Index>(T_c0_c.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(6 * (n - 1), 3 * n + 1);
  Eigen::VectorXd b(6 * (n - 1));
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    const std::size_t ku = static_cast<std::size_t>(k);
    const Preintegration& pre = w.preintegrations[ku];
    const double T = pre.SumDt();
    const Pose3 T_r_b0 = T_b_c * T_c0_c[ku] * T_b_c.Inverse();
    const Pose3 T_r_b1 = T_b_c * T_c0_c[ku + 1] * T_b_c.Inverse();
    // p_r_bk = s R_b_c p_c0_ck + (p_r_bk at s = 0); T_r_bk's translation is exactly that.
    const Vector3d a0 = T_b_c.R() * T_c0_c[ku].p;
    const Vector3d a1 = T_b_c.R() * T_c0_c[ku + 1].p;
    const Vector3d c0 = T_r_b0.p - a0;
    const Vector3d c1 = T_r_b1.p - a1;
    const Eigen::Matrix3d R = T_r_b0.R();
    A.block<3, 3>(6 * k, 3 * k) = T * I;
    A.block<3, 1>(6 * k, 3 * n) = -(a1 - a0);
    b.segment<3>(6 * k) =
        c1 - c0 - 0.5 * g * T * T - R * pre.CorrectedDeltaP(pre.LinearizedBa(), bg);
    A.block<3, 3>(6 * k + 3, 3 * k) = -I;
    A.block<3, 3>(6 * k + 3, 3 * k + 3) = I;
    b.segment<3>(6 * k + 3) = R * pre.CorrectedDeltaV(pre.LinearizedBa(), bg) + g * T;
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  *s = x(3 * n);
  return (A * x - b).squaredNorm();
}

constexpr double kSfmScale = 0.37;  // arbitrary unit of the "visual" translations

TEST(ScaledAlignment, NoiseFreeRecoversScaleVelocitiesAndGravity) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  const Pose3 T_b_c = TestExtrinsic();
  const std::vector<Pose3> T_c0_c = CameraPoses(w, T_b_c, kSfmScale);
  const Vector3d bg = SolveGyroBias(RotationFrames(T_c0_c, T_b_c, w));
  EXPECT_LT((bg - kGyroBias).norm(), 1e-4) << bg.transpose();

  const ScaledAlignmentResult r = ScaledVisualInertialAlignment(T_c0_c, T_b_c, Intervals(w), bg);
  ASSERT_TRUE(r.ok) << r.failure;
  ASSERT_EQ(r.v_r.size(), T_c0_c.size());
  EXPECT_EQ(r.bg, bg);
  const double scale_error = std::abs(r.scale * kSfmScale - 1.0);
  EXPECT_LT(scale_error, 0.01) << r.scale;
  EXPECT_LT(MaxVelocityError(r, w), 0.02);
  EXPECT_LT(AngleDeg(r.g_r, w.g_r), 0.1);
  EXPECT_NEAR(r.g_r.norm(), 9.81, 1e-9);
  std::cout << "scaled noise-free: scale err " << scale_error << ", max v err "
            << MaxVelocityError(r, w) << " m/s, g dir err " << AngleDeg(r.g_r, w.g_r) << " deg\n";

  // The unit of the visual translations is arbitrary: 100x larger units, 100x smaller scale.
  const ScaledAlignmentResult r100 = ScaledVisualInertialAlignment(
      CameraPoses(w, T_b_c, 100.0 * kSfmScale), T_b_c, Intervals(w), bg);
  ASSERT_TRUE(r100.ok) << r100.failure;
  EXPECT_NEAR(r100.scale * 100.0, r.scale, 1e-6 * r.scale);
  EXPECT_LT(AngleDeg(r100.g_r, r.g_r), 1e-6);
}

// With noisy poses the result must be the least-squares optimum on the sphere |g| = 9.81
// (scale from the oracle; every small rotation of g costs more). The normalized free estimate
// is not that optimum here, so this fails without the refinement.
TEST(ScaledAlignment, NoisyResultIsConstrainedLeastSquaresOptimum) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w =
      Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()}, 13'000'000);
  const Pose3 T_b_c = TestExtrinsic();
  std::vector<Pose3> T_c0_c = CameraPoses(w, T_b_c, kSfmScale);
  std::mt19937 rng(4242);
  for (Pose3& T : T_c0_c) {
    T.p += vinsm::testing::RandomVector(rng, 0.003 * kSfmScale);
    T.q = T.q * ExpSO3(vinsm::testing::RandomVector(rng, 0.2 / kRadToDeg));
  }
  const Vector3d bg = SolveGyroBias(RotationFrames(T_c0_c, T_b_c, w));
  const ScaledAlignmentResult r = ScaledVisualInertialAlignment(T_c0_c, T_b_c, Intervals(w), bg);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_NEAR(r.g_r.norm(), 9.81, 1e-9);
  double s_oracle = 0.0;
  const double cost = ScaledAlignmentCost(T_c0_c, T_b_c, w, bg, r.g_r, &s_oracle);
  EXPECT_NEAR(r.scale, s_oracle, 1e-9 * s_oracle);
  const Eigen::Matrix3d R_g =
      Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), r.g_r).toRotationMatrix();
  const std::array<Vector3d, 4> axes = {R_g.col(0), R_g.col(1), -R_g.col(0), -R_g.col(1)};
  double unused = 0.0;
  for (const Vector3d& axis : axes) {
    const Vector3d g_perturbed = ExpSO3(1e-4 * axis) * r.g_r;
    EXPECT_GT(ScaledAlignmentCost(T_c0_c, T_b_c, w, bg, g_perturbed, &unused), cost)
        << axis.transpose();
  }
  std::cout << "scaled noisy (3 mm, 0.2 deg): scale err " << std::abs(r.scale * kSfmScale - 1.0)
            << ", max v err " << MaxVelocityError(r, w) << " m/s, g dir err "
            << AngleDeg(r.g_r, w.g_r) << " deg\n";
}

TEST(ScaledAlignment, MirroredPosesGiveNegativeScaleAndFail) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  const Pose3 T_b_c = TestExtrinsic();
  std::vector<Pose3> T_c0_c = CameraPoses(w, T_b_c, kSfmScale);
  for (Pose3& T : T_c0_c) T.p = -T.p;
  const ScaledAlignmentResult r =
      ScaledVisualInertialAlignment(T_c0_c, T_b_c, Intervals(w), kGyroBias);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("positive"), std::string::npos) << r.failure;
}

TEST(ScaledAlignment, MissingPreintegrationOrTooFewFramesFails) {
  const vinsm::testing::SmoothTrajectory motion;
  const SimulatedWindow w = Simulate(motion, 10, 100'000'000, kGyroBias, {Vector3d::Zero()});
  const Pose3 T_b_c = TestExtrinsic();
  const std::vector<Pose3> T_c0_c = CameraPoses(w, T_b_c, kSfmScale);
  std::vector<const Preintegration*> pre = Intervals(w);
  pre[4] = nullptr;
  ScaledAlignmentResult r = ScaledVisualInertialAlignment(T_c0_c, T_b_c, pre, kGyroBias);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("frame 4"), std::string::npos) << r.failure;

  pre = Intervals(w);
  pre.pop_back();
  r = ScaledVisualInertialAlignment(T_c0_c, T_b_c, pre, kGyroBias);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("preintegrations for 10 frames"), std::string::npos) << r.failure;

  for (const std::size_t n : {0, 1, 2, 3}) {
    const std::vector<Pose3> few(T_c0_c.begin(), T_c0_c.begin() + static_cast<long>(n));
    const std::vector<const Preintegration*> few_pre(
        pre.begin(), pre.begin() + static_cast<long>(n > 0 ? n - 1 : 0));
    r = ScaledVisualInertialAlignment(few, T_b_c, few_pre, kGyroBias);
    EXPECT_FALSE(r.ok) << n << " frames";
    EXPECT_NE(r.failure.find("at least 4 frames"), std::string::npos) << r.failure;
  }
  // Four frames are enough.
  const std::vector<Pose3> four(T_c0_c.begin(), T_c0_c.begin() + 4);
  const std::vector<const Preintegration*> four_pre(pre.begin(), pre.begin() + 3);
  r = ScaledVisualInertialAlignment(four, T_b_c, four_pre, kGyroBias);
  EXPECT_TRUE(r.ok) << r.failure;
}

TEST(Initialization, GravityAlignedRotationLevelsWithoutYaw) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> tilt(-1.4, 1.4);
  std::uniform_real_distribution<double> yaw(-3.1, 3.1);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Quaterniond q_w_r(Eigen::AngleAxisd(yaw(rng), Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(tilt(rng), Vector3d::UnitY()) *
                                   Eigen::AngleAxisd(tilt(rng), Vector3d::UnitX()));
    const Vector3d g_r = q_w_r.conjugate() * GravityW();
    const Eigen::Matrix3d R = GravityAlignedRotation(g_r).toRotationMatrix();
    EXPECT_LT((R * g_r - GravityW()).norm(), 1e-9) << g_r.transpose();
    // ZYX yaw of R: atan2(R(1,0), R(0,0)) = 0, i.e. R(1,0) = 0 with R(0,0) > 0.
    EXPECT_NEAR(R(1, 0), 0.0, 1e-9);
    EXPECT_GT(R(0, 0), 0.0);
    EXPECT_TRUE(IsRotationMatrix(R, 1e-9));
  }
  // Already aligned gravity needs no rotation.
  const Eigen::Quaterniond id = GravityAlignedRotation(GravityW());
  EXPECT_LT(id.angularDistance(Eigen::Quaterniond::Identity()), 1e-12);
  EXPECT_THROW(GravityAlignedRotation(Vector3d::Zero()), Error);
}

}  // namespace
}  // namespace vinsm::backend
