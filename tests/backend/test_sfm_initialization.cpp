#include "vinsm/backend/sfm_initialization.h"

#include <algorithm>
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
#include "vinsm/backend/initialization.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/imu_types.h"
#include "vinsm/imu/preintegration.h"

namespace vinsm::backend {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kRadToDeg = 180.0 / vinsm::testing::kPi;
constexpr double kFocal = 460.0;
constexpr double kWidth = 752.0;
constexpr double kHeight = 480.0;
constexpr int kFrames = 10;
constexpr std::int64_t kT0Ns = 1'000'000'000;
constexpr std::int64_t kFramePeriodNs = 100'000'000;  // 10 Hz
constexpr std::int64_t kImuPeriodNs = 2'500'000;      // 400 Hz
const Vector3d kGyroBias(0.01, -0.02, 0.015);

Pose3 Extrinsic() {  // T_b_c: rotated camera with a 5-10 cm lever arm
  return Pose3(Eigen::Quaterniond(Eigen::AngleAxisd(1.9, Vector3d(0.6, -0.5, 0.62).normalized())),
               Vector3d(0.07, -0.05, 0.06));
}

std::int64_t FrameTimeNs(int k) { return kT0Ns + k * kFramePeriodNs; }

enum class Motion { kMoving, kSlow, kPureRotation, kRest };

/// Camera poses T_w_c of the window: the smooth test trajectory, the same with a tenth of its
/// translation, its rotation only at a fixed position, or the first pose held still.
std::vector<Pose3> CameraPosesW(Motion motion) {
  const vinsm::testing::SmoothTrajectory traj;
  const double t0 = NsToSec(kT0Ns);
  const double translation = motion == Motion::kMoving ? 1.0 : motion == Motion::kSlow ? 0.1 : 0.0;
  std::vector<Pose3> T_w_c;
  for (int k = 0; k < kFrames; ++k) {
    const double t = motion == Motion::kRest ? t0 : NsToSec(FrameTimeNs(k));
    const Vector3d p = traj.Position(t0) + translation * (traj.Position(t) - traj.Position(t0));
    T_w_c.push_back(Pose3(traj.Rotation(t), p) * Extrinsic());
  }
  return T_w_c;
}

struct Scene {
  std::vector<Pose3> T_c0_c;        ///< truth
  std::vector<Vector3d> points_c0;  ///< truth, index = track id
  std::vector<SfmFrame> frames;
};

/// n_points landmarks, each seeded 3-8 m in front of a random pixel of frame (id % kFrames), and
/// their projections (with pixel noise sigma_px) in every frame whose image contains them.
Scene MakeScene(Motion motion, int n_points, double sigma_px, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, kWidth);
  std::uniform_real_distribution<double> v(0.0, kHeight);
  std::uniform_real_distribution<double> depth(3.0, 8.0);
  std::normal_distribution<double> noise(0.0, sigma_px / kFocal);
  const std::vector<Pose3> T_w_c = CameraPosesW(motion);
  const Pose3 T_c0_w = T_w_c.front().Inverse();
  Scene scene;
  for (const Pose3& T : T_w_c) scene.T_c0_c.push_back(T_c0_w * T);
  scene.frames.resize(kFrames);
  for (int id = 0; id < n_points; ++id) {
    const Pose3& T_seed = T_w_c[static_cast<std::size_t>(id % kFrames)];
    const Vector2d xy((u(rng) - 0.5 * kWidth) / kFocal, (v(rng) - 0.5 * kHeight) / kFocal);
    const Vector3d X_w = T_seed * (depth(rng) * xy.homogeneous());
    scene.points_c0.push_back(T_c0_w * X_w);
    for (int k = 0; k < kFrames; ++k) {
      const Vector3d P = T_w_c[static_cast<std::size_t>(k)].Inverse() * X_w;
      if (P.z() < 0.5) continue;
      const Vector2d obs = P.hnormalized();
      if (std::abs(obs.x()) * kFocal > 0.5 * kWidth || std::abs(obs.y()) * kFocal > 0.5 * kHeight) {
        continue;
      }
      scene.frames[static_cast<std::size_t>(k)].features.emplace_back(
          id, obs + Vector2d(noise(rng), noise(rng)));
    }
  }
  return scene;
}

SfmOptions Options() {
  SfmOptions options;
  options.ransac_threshold = 1.0 / kFocal;
  return options;
}

double AngleDeg(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

/// Errors of an SfM result against the truth, after fixing its unit with the true distance
/// between the reference pair's camera centres.
struct SfmErrors {
  double true_unit = 0.0;      ///< metric length of the SfM unit
  double rotation_deg = 0.0;   ///< max over frames
  double direction_deg = 0.0;  ///< max angle between estimated and true p_c0_ck, k >= 1
  double position_m = 0.0;     ///< max |unit * p_est - p_true|
  double point_m = 0.0;        ///< median |unit * X_est - X_true|
};

SfmErrors Compare(const SfmResult& r, const Scene& scene) {
  SfmErrors e;
  const std::size_t l = static_cast<std::size_t>(r.reference_frame);
  e.true_unit = (scene.T_c0_c[l].p - scene.T_c0_c.back().p).norm();
  for (std::size_t k = 0; k < scene.T_c0_c.size(); ++k) {
    const Pose3& est = r.T_c0_c[k];
    const Pose3& truth = scene.T_c0_c[k];
    e.rotation_deg = std::max(e.rotation_deg, est.q.angularDistance(truth.q) * kRadToDeg);
    e.position_m = std::max(e.position_m, (e.true_unit * est.p - truth.p).norm());
    if (k > 0) e.direction_deg = std::max(e.direction_deg, AngleDeg(est.p, truth.p));
  }
  std::vector<double> point_errors;
  for (const auto& [id, X] : r.points) {
    point_errors.push_back(
        (e.true_unit * X - scene.points_c0[static_cast<std::size_t>(id)]).norm());
  }
  if (!point_errors.empty()) {
    std::nth_element(point_errors.begin(), point_errors.begin() + point_errors.size() / 2,
                     point_errors.end());
    e.point_m = point_errors[point_errors.size() / 2];
  }
  return e;
}

void ExpectValidGauge(const SfmResult& r) {
  ASSERT_EQ(r.T_c0_c.size(), static_cast<std::size_t>(kFrames));
  ASSERT_GE(r.reference_frame, 0);
  ASSERT_LT(r.reference_frame, kFrames - 1);
  EXPECT_LT(r.T_c0_c.front().q.angularDistance(Eigen::Quaterniond::Identity()), 1e-9);
  EXPECT_LT(r.T_c0_c.front().p.norm(), 1e-9);
  const std::size_t l = static_cast<std::size_t>(r.reference_frame);
  EXPECT_NEAR((r.T_c0_c[l].p - r.T_c0_c.back().p).norm(), 1.0, 1e-9);
}

TEST(MonocularSfm, NoiseFreeRecoversPosesUpToScale) {
  const Scene scene = MakeScene(Motion::kMoving, 400, 0.0, 11);
  const SfmResult r = SolveMonocularSfm(scene.frames, Options());
  ASSERT_TRUE(r.ok) << r.failure;
  ExpectValidGauge(r);
  const SfmErrors e = Compare(r, scene);
  EXPECT_LT(e.rotation_deg, 0.1);
  EXPECT_LT(e.direction_deg, 0.1);
  EXPECT_LT(e.position_m, 1e-3);
  EXPECT_LT(e.point_m, 1e-3);
  EXPECT_GT(r.points.size(), 300u);
  std::cout << "sfm noise-free: l " << r.reference_frame << ", unit " << e.true_unit
            << " m, rot err " << e.rotation_deg << " deg, dir err " << e.direction_deg
            << " deg, pos err " << e.position_m << " m, median point err " << e.point_m << " m, "
            << r.points.size() << " points\n";
}

// 0.5 px pixel noise at f = 460, 5 seeds.
TEST(MonocularSfm, NoisyPixelsGiveBoundedErrors) {
  SfmErrors worst;
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const Scene scene = MakeScene(Motion::kMoving, 400, 0.5, seed);
    const SfmResult r = SolveMonocularSfm(scene.frames, Options());
    ASSERT_TRUE(r.ok) << "seed " << seed << ": " << r.failure;
    ExpectValidGauge(r);
    const SfmErrors e = Compare(r, scene);
    worst.rotation_deg = std::max(worst.rotation_deg, e.rotation_deg);
    worst.direction_deg = std::max(worst.direction_deg, e.direction_deg);
    worst.position_m = std::max(worst.position_m, e.position_m);
    worst.point_m = std::max(worst.point_m, e.point_m);
  }
  std::cout << "sfm 0.5 px (worst of 5): rot err " << worst.rotation_deg << " deg, dir err "
            << worst.direction_deg << " deg, pos err " << worst.position_m
            << " m, median point err " << worst.point_m << " m\n";
  EXPECT_LT(worst.rotation_deg, 1.0);
  EXPECT_LT(worst.direction_deg, 3.0);
  EXPECT_LT(worst.position_m, 0.03);
  EXPECT_LT(worst.point_m, 0.1);
}

TEST(MonocularSfm, NoParallaxFails) {
  for (const Motion motion : {Motion::kPureRotation, Motion::kRest}) {
    for (const double sigma_px : {0.0, 0.5}) {
      const Scene scene = MakeScene(motion, 400, sigma_px, 3);
      const SfmResult r = SolveMonocularSfm(scene.frames, Options());
      EXPECT_FALSE(r.ok) << (motion == Motion::kRest ? "rest" : "rotation") << " " << sigma_px;
      EXPECT_NE(r.failure.find("parallax"), std::string::npos) << r.failure;
      EXPECT_EQ(r.reference_frame, -1);
      EXPECT_TRUE(r.T_c0_c.empty());
      std::cout << (motion == Motion::kRest ? "rest" : "rotation") << ", " << sigma_px
                << " px: " << r.failure << "\n";
    }
  }
  // A tenth of the translation (8 cm): a well-determined essential matrix, but too little
  // parallax for the default threshold; it passes a lower one.
  const Scene slow = MakeScene(Motion::kSlow, 400, 0.0, 3);
  const SfmResult r = SolveMonocularSfm(slow.frames, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("parallax"), std::string::npos) << r.failure;
  std::cout << "slow: " << r.failure << "\n";
  SfmOptions lenient = Options();
  lenient.min_parallax_rad = 0.002;
  EXPECT_TRUE(SolveMonocularSfm(slow.frames, lenient).ok);
  // The moving window has a few times the default parallax.
  SfmOptions strict = Options();
  strict.min_parallax_rad = 0.5;
  const SfmResult moving =
      SolveMonocularSfm(MakeScene(Motion::kMoving, 400, 0.5, 3).frames, strict);
  EXPECT_FALSE(moving.ok);
  std::cout << "moving, min parallax 0.5 rad: " << moving.failure << "\n";
}

TEST(MonocularSfm, TooFewFeaturesOrFramesFails) {
  const Scene scene = MakeScene(Motion::kMoving, 20, 0.0, 5);
  SfmResult r = SolveMonocularSfm(scene.frames, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("most shared features"), std::string::npos) << r.failure;

  const std::vector<SfmFrame> one(1);
  r = SolveMonocularSfm(one, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("at least 2 frames"), std::string::npos) << r.failure;

  std::vector<SfmFrame> duplicate = MakeScene(Motion::kMoving, 400, 0.0, 5).frames;
  duplicate[3].features.push_back(duplicate[3].features.front());
  r = SolveMonocularSfm(duplicate, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("twice"), std::string::npos) << r.failure;
}

// 5% of the observations replaced by random points: RANSAC and the Huber loss keep the poses.
TEST(MonocularSfm, OutliersAreTolerated) {
  Scene scene = MakeScene(Motion::kMoving, 400, 0.5, 21);
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  int outliers = 0;
  for (SfmFrame& f : scene.frames) {
    for (auto& [id, xy] : f.features) {
      if (uniform(rng) > 0.05) continue;
      xy =
          Vector2d((uniform(rng) - 0.5) * kWidth / kFocal, (uniform(rng) - 0.5) * kHeight / kFocal);
      ++outliers;
    }
  }
  ASSERT_GT(outliers, 50);
  const SfmResult r = SolveMonocularSfm(scene.frames, Options());
  ASSERT_TRUE(r.ok) << r.failure;
  const SfmErrors e = Compare(r, scene);
  std::cout << "sfm with " << outliers << " outliers: rot err " << e.rotation_deg
            << " deg, pos err " << e.position_m << " m\n";
  EXPECT_LT(e.rotation_deg, 1.0);
  EXPECT_LT(e.position_m, 0.05);
}

/// Preintegrations between the frames of the window from exact IMU samples with gyro bias
/// kGyroBias, linearized at zero bias.
std::vector<Preintegration> WindowPreintegrations() {
  const vinsm::testing::SmoothTrajectory traj;
  const std::vector<ImuSample> samples = traj.Samples(
      kT0Ns, FrameTimeNs(kFrames - 1) + kImuPeriodNs, kImuPeriodNs, Vector3d::Zero(), kGyroBias);
  std::vector<Preintegration> pre;
  for (int k = 0; k + 1 < kFrames; ++k) {
    pre.push_back(Preintegration::FromSamples(samples, FrameTimeNs(k), FrameTimeNs(k + 1),
                                              Vector3d::Zero(), Vector3d::Zero(), ImuNoise{}));
  }
  return pre;
}

// SfM, then the gyro bias from its rotations, then the scaled alignment: the SfM unit in
// metres must come out right.
TEST(MonocularSfm, EndToEndWithScaledAlignmentRecoversMetricScale) {
  const std::vector<Preintegration> pre = WindowPreintegrations();
  std::vector<const Preintegration*> intervals;
  for (const Preintegration& p : pre) intervals.push_back(&p);
  const Pose3 T_b_c = Extrinsic();
  const vinsm::testing::SmoothTrajectory traj;
  const Eigen::Quaterniond q_w_b0 = traj.Rotation(NsToSec(kT0Ns));
  const Vector3d g_r = q_w_b0.conjugate() * GravityW();
  for (const double sigma_px : {0.0, 0.5}) {
    const Scene scene = MakeScene(Motion::kMoving, 400, sigma_px, 31);
    const SfmResult sfm = SolveMonocularSfm(scene.frames, Options());
    ASSERT_TRUE(sfm.ok) << sfm.failure;
    std::vector<AlignmentFrame> frames(sfm.T_c0_c.size());
    for (std::size_t k = 0; k < frames.size(); ++k) {
      frames[k].q_r_b = T_b_c.q * sfm.T_c0_c[k].q * T_b_c.q.conjugate();
      if (k < pre.size()) frames[k].to_next = &pre[k];
    }
    const Vector3d bg = SolveGyroBias(frames);
    const ScaledAlignmentResult r = ScaledVisualInertialAlignment(sfm.T_c0_c, T_b_c, intervals, bg);
    ASSERT_TRUE(r.ok) << r.failure;
    const SfmErrors e = Compare(sfm, scene);
    const double scale_error = std::abs(r.scale / e.true_unit - 1.0);
    double v_error = 0.0;
    for (int k = 0; k < kFrames; ++k) {
      const Vector3d v_true = q_w_b0.conjugate() * traj.Velocity(NsToSec(FrameTimeNs(k)));
      v_error = std::max(v_error, (r.v_r[static_cast<std::size_t>(k)] - v_true).norm());
    }
    std::cout << "sfm + alignment, " << sigma_px << " px: bg err " << (bg - kGyroBias).norm()
              << " rad/s, scale err " << scale_error << ", max v err " << v_error
              << " m/s, g dir err " << AngleDeg(r.g_r, g_r) << " deg\n";
    EXPECT_LT(scale_error, sigma_px > 0.0 ? 0.05 : 0.01) << sigma_px << " px";
    EXPECT_LT((bg - kGyroBias).norm(), sigma_px > 0.0 ? 5e-3 : 1e-4) << sigma_px << " px";
    EXPECT_LT(AngleDeg(r.g_r, g_r), sigma_px > 0.0 ? 2.0 : 0.1) << sigma_px << " px";
  }
}

}  // namespace
}  // namespace vinsm::backend
