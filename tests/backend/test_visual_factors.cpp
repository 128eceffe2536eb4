#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include <ceres/problem.h>
#include <ceres/solver.h>
#include <gtest/gtest.h>

#include "backend_test_utils.h"
#include "vinsm/backend/factors/depth_factor.h"
#include "vinsm/backend/factors/reprojection_factor.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

using testing::FromBlock;
using testing::JacobiansMatchNumeric;
using testing::Perturb;
using testing::PoseBlock;
using testing::RandomVec;
using testing::ToBlock;

constexpr double kSqrtInfo = 460.0 / 1.5;
constexpr double kHalfPi = 1.57079632679489661923;

// Delegates to a factor and then edits its ambient Jacobians: a deliberately wrong Jacobian
// that the numeric comparison must reject.
class EditedJacobian : public ceres::CostFunction {
 public:
  using Edit = std::function<void(double const* const*, double**)>;
  EditedJacobian(const ceres::CostFunction& inner, Edit edit) : inner_(inner), edit_(edit) {
    set_num_residuals(inner.num_residuals());
    *mutable_parameter_block_sizes() = inner.parameter_block_sizes();
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    if (!inner_.Evaluate(parameters, residuals, jacobians)) return false;
    if (jacobians) edit_(parameters, jacobians);
    return true;
  }

 private:
  const ceres::CostFunction& inner_;
  Edit edit_;
};

Eigen::Vector2d Project(const Eigen::Vector3d& P) { return P.head<2>() / P.z(); }

// Two body poses, a stereo rig and a feature anchored in camera 0 of frame i, with
// observations built from the first-order motion model of eq. 1 so the residuals vanish at the
// true values.
struct Scene {
  Pose3 T_w_bi, T_w_bj, T_b_c0, T_b_c1;
  double rho = 0.0;
  double td_true = 0.006;
  TimedObservation anchor, obs_j, right_i, right_j;
  double depth_j = 0.0;  // z of the feature in camera 0 of frame j

  explicit Scene(unsigned seed) {
    std::mt19937 rng(seed);
    T_w_bi = Pose3(ExpSO3(RandomVec(rng, 1.0)), RandomVec(rng, 2.0));
    T_w_bj = T_w_bi * Pose3(ExpSO3(RandomVec(rng, 0.1)), RandomVec(rng, 0.3));
    // Camera looking along body x, small mounting offset; right camera 11 cm to the right.
    const Eigen::Quaterniond q_bc(Eigen::AngleAxisd(-kHalfPi, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(-kHalfPi, Eigen::Vector3d::UnitX()));
    T_b_c0 = Pose3(q_bc * ExpSO3(RandomVec(rng, 0.05)), Eigen::Vector3d(0.05, -0.02, 0.01));
    T_b_c1 = T_b_c0 * Pose3(ExpSO3(RandomVec(rng, 0.01)), Eigen::Vector3d(0.11, 0.003, -0.002));

    std::uniform_real_distribution<double> u(-0.3, 0.3);
    std::uniform_real_distribution<double> depth(3.0, 6.0);
    const double z = depth(rng);
    rho = 1.0 / z;
    const Eigen::Vector3d P_c0i = Eigen::Vector3d(u(rng), u(rng), 1.0) * z;
    const Eigen::Vector3d P_w = T_w_bi * (T_b_c0 * P_c0i);
    const Eigen::Vector3d P_c0j = (T_w_bj * T_b_c0).Inverse() * P_w;
    const Eigen::Vector3d P_c1i = (T_w_bi * T_b_c1).Inverse() * P_w;
    const Eigen::Vector3d P_c1j = (T_w_bj * T_b_c1).Inverse() * P_w;
    depth_j = P_c0j.z();

    // Raw observations: the state-time position moved to the exposure (inverse of eq. 1).
    const auto observe = [&](const Eigen::Vector3d& P, double td_at_obs, double dt_to_state) {
      TimedObservation o;
      o.velocity = Eigen::Vector2d(u(rng), u(rng));
      o.td_at_obs = td_at_obs;
      o.dt_to_state = dt_to_state;
      o.xy = Project(P) + o.velocity * (dt_to_state + td_true - td_at_obs);
      return o;
    };
    anchor = observe(P_c0i, 0.002, 0.0);
    right_i = observe(P_c1i, 0.002, 0.0);
    obs_j = observe(P_c0j, 0.001, 0.0015);  // a near-simultaneous frame attached to state j
    right_j = observe(P_c1j, 0.001, 0.0015);
  }
};

// Parameter values away from the truth so every Jacobian term is exercised.
struct Values {
  PoseBlock pose_i, pose_j, ext0, ext1;
  double rho, td;
  Values(const Scene& s, bool perturbed) {
    std::mt19937 rng(99);
    const double sp = perturbed ? 0.05 : 0.0;
    const double sr = perturbed ? 0.05 : 0.0;
    pose_i = ToBlock(Perturb(s.T_w_bi, rng, sp, sr));
    pose_j = ToBlock(Perturb(s.T_w_bj, rng, sp, sr));
    ext0 = ToBlock(Perturb(s.T_b_c0, rng, 0.2 * sp, 0.2 * sr));
    ext1 = ToBlock(Perturb(s.T_b_c1, rng, 0.2 * sp, 0.2 * sr));
    rho = s.rho * (perturbed ? 1.3 : 1.0);
    td = s.td_true + (perturbed ? 0.004 : 0.0);
  }
};

const PoseManifold kPose;

TEST(ReprojectionFactor, ZeroAtTruthWithTimeOffsetCompensation) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Scene s(seed);
    Values v(s, false);
    double r[2];
    const ReprojectionFactor mono(s.anchor, s.obs_j, kSqrtInfo);
    const double* p_mono[] = {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), &v.rho, &v.td};
    ASSERT_TRUE(mono.Evaluate(p_mono, r, nullptr));
    EXPECT_LT(Eigen::Map<Eigen::Vector2d>(r).norm(), 1e-9) << "seed " << seed;

    const StereoAnchorFactor stereo0(s.anchor, s.right_i, kSqrtInfo);
    const double* p_s0[] = {v.ext0.data(), v.ext1.data(), &v.rho, &v.td};
    ASSERT_TRUE(stereo0.Evaluate(p_s0, r, nullptr));
    EXPECT_LT(Eigen::Map<Eigen::Vector2d>(r).norm(), 1e-9);

    const StereoReprojectionFactor stereo(s.anchor, s.right_j, kSqrtInfo);
    const double* p_s[] = {v.pose_i.data(), v.pose_j.data(), v.ext0.data(),
                           v.ext1.data(),   &v.rho,          &v.td};
    ASSERT_TRUE(stereo.Evaluate(p_s, r, nullptr));
    EXPECT_LT(Eigen::Map<Eigen::Vector2d>(r).norm(), 1e-9);

    // A wrong offset leaves a residual of sqrt_info * (velocity difference) * delta_td.
    v.td += 0.01;
    ASSERT_TRUE(mono.Evaluate(p_mono, r, nullptr));
    EXPECT_GT(Eigen::Map<Eigen::Vector2d>(r).norm(), 1e-3);
  }
}

TEST(ReprojectionFactor, JacobiansMatchNumeric) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Scene s(seed);
    Values v(s, true);
    const ReprojectionFactor f(s.anchor, s.obs_j, kSqrtInfo);
    EXPECT_TRUE(
        JacobiansMatchNumeric(f, {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), &v.rho, &v.td},
                              {&kPose, &kPose, &kPose, nullptr, nullptr}))
        << "seed " << seed;
  }
}

TEST(ReprojectionFactor, NumericCheckRejectsWrongJacobians) {
  const Scene s(3);
  Values v(s, true);
  const ReprojectionFactor f(s.anchor, s.obs_j, kSqrtInfo);
  const std::vector<double*> blocks = {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), &v.rho,
                                       &v.td};
  const std::vector<const ceres::Manifold*> mans = {&kPose, &kPose, &kPose, nullptr, nullptr};
  ASSERT_TRUE(JacobiansMatchNumeric(f, blocks, mans));

  // VINS-Mono's layout [J_tangent, 0] in the ambient Jacobian: wrong with a true PlusJacobian.
  const EditedJacobian padded(f, [](double const* const* x, double** J) {
    Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> A(J[1]);
    Eigen::Matrix<double, 7, 6, Eigen::RowMajor> plus;
    kPose.PlusJacobian(x[1], plus.data());
    const Eigen::Matrix<double, 2, 6> tangent = A * plus;
    A.leftCols<6>() = tangent;
    A.col(6).setZero();
  });
  EXPECT_FALSE(JacobiansMatchNumeric(padded, blocks, mans));

  // Forgetting the target observation's time compensation in d r / d t_d.
  const Eigen::Vector2d vel = s.obs_j.velocity;
  const EditedJacobian no_target_td(f, [vel](double const* const*, double** J) {
    J[4][0] -= kSqrtInfo * vel.x();
    J[4][1] -= kSqrtInfo * vel.y();
  });
  EXPECT_FALSE(JacobiansMatchNumeric(no_target_td, blocks, mans));

  // A sign error in the rotation block of pose_j.
  const EditedJacobian flipped(f, [](double const* const*, double** J) {
    Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> A(J[1]);
    A.rightCols<4>() *= -1.0;
  });
  EXPECT_FALSE(JacobiansMatchNumeric(flipped, blocks, mans));
}

TEST(StereoAnchorFactor, JacobiansMatchNumeric) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Scene s(seed);
    Values v(s, true);
    const StereoAnchorFactor f(s.anchor, s.right_i, kSqrtInfo);
    EXPECT_TRUE(JacobiansMatchNumeric(f, {v.ext0.data(), v.ext1.data(), &v.rho, &v.td},
                                      {&kPose, &kPose, nullptr, nullptr}))
        << "seed " << seed;
  }
}

TEST(StereoReprojectionFactor, JacobiansMatchNumeric) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Scene s(seed);
    Values v(s, true);
    const StereoReprojectionFactor f(s.anchor, s.right_j, kSqrtInfo);
    EXPECT_TRUE(JacobiansMatchNumeric(
        f, {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), v.ext1.data(), &v.rho, &v.td},
        {&kPose, &kPose, &kPose, &kPose, nullptr, nullptr}))
        << "seed " << seed;
  }
}

TEST(DepthFactor, ZeroAtTruthAndWeightedByQuadraticNoise) {
  const Scene s(4);
  Values v(s, false);
  const double sigma_1m = 0.003;
  double r = 0.0;
  const DepthAnchorFactor anchor(1.0 / s.rho, sigma_1m);
  const double* pa[] = {&v.rho};
  ASSERT_TRUE(anchor.Evaluate(pa, &r, nullptr));
  EXPECT_NEAR(r, 0.0, 1e-12);
  const DepthFactor at_j(s.anchor, s.depth_j, sigma_1m);
  const double* pj[] = {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), &v.rho, &v.td};
  ASSERT_TRUE(at_j.Evaluate(pj, &r, nullptr));
  EXPECT_NEAR(r, 0.0, 1e-9);
  // The error is measured in units of sigma(z_measured) = sigma_1m * z_measured^2.
  const double z = 1.0 / s.rho;
  const double zm = z - 0.05;
  const DepthAnchorFactor short_by_5cm(zm, sigma_1m);
  ASSERT_TRUE(short_by_5cm.Evaluate(pa, &r, nullptr));
  EXPECT_NEAR(r, 0.05 / (sigma_1m * zm * zm), 1e-9);
  EXPECT_THROW(DepthAnchorFactor(0.0, sigma_1m), Error);
  EXPECT_THROW(DepthFactor(s.anchor, 2.0, -1.0), Error);
}

TEST(DepthFactor, JacobiansMatchNumeric) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Scene s(seed);
    Values v(s, true);
    const DepthAnchorFactor anchor(1.0 / s.rho + 0.1, 0.003);
    EXPECT_TRUE(JacobiansMatchNumeric(anchor, {&v.rho}, {nullptr}));
    const DepthFactor at_j(s.anchor, s.depth_j + 0.1, 0.003);
    EXPECT_TRUE(JacobiansMatchNumeric(
        at_j, {v.pose_i.data(), v.pose_j.data(), v.ext0.data(), &v.rho, &v.td},
        {&kPose, &kPose, &kPose, nullptr, nullptr}, 1e-5))
        << "seed " << seed;
  }
}

// End to end: observations exposed at t_stamp + t_d on a smooth oscillating motion, image
// velocities from that motion; solving for t_d and the inverse depths with the state poses
// known recovers the offset. (A constant body twist would leave t_d unobservable: shifting all
// exposures by the same time does not change the relative poses.)
TEST(ReprojectionFactor, SolveRecoversTimeOffset) {
  const double td_true = 0.008;
  const double td_at_obs = 0.005;  // the estimate the states were placed with
  const Pose3 T0(ExpSO3(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(1.0, 2.0, 0.5));
  const auto body = [&](double t) {
    const Eigen::Vector3d p(0.4 * std::sin(4.0 * t), 0.3 * std::sin(5.0 * t + 1.0),
                            0.2 * std::sin(3.0 * t));
    const Eigen::Vector3d w(0.2 * std::sin(3.0 * t), 0.3 * std::sin(4.0 * t + 0.5),
                            0.4 * std::sin(2.0 * t));
    return Pose3(T0.q * ExpSO3(w), T0.p + p);
  };
  const Pose3 T_b_c(Eigen::Quaterniond(Eigen::AngleAxisd(-kHalfPi, Eigen::Vector3d::UnitZ()) *
                                       Eigen::AngleAxisd(-kHalfPi, Eigen::Vector3d::UnitX())),
                    Eigen::Vector3d(0.05, 0.0, 0.0));
  const auto project = [&](const Eigen::Vector3d& P_w, double t) {
    return Project((body(t) * T_b_c).Inverse() * P_w);
  };
  // Anchor frame at stamp 0 on its own state; target frames each attached to a state 2 ms
  // before them (near-simultaneous frames).
  const double stamp_i = 0.0, dt_attached = 0.002;
  const std::vector<double> stamps_j = {0.1, 0.25, 0.4};
  PoseBlock pose_i = ToBlock(body(stamp_i + td_at_obs));
  std::vector<PoseBlock> poses_j;
  for (const double t : stamps_j) poses_j.push_back(ToBlock(body(t + td_at_obs - dt_attached)));
  PoseBlock ext = ToBlock(T_b_c);

  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  std::uniform_real_distribution<double> depth(2.0, 8.0);
  const Pose3 T_w_ci = body(stamp_i + td_true) * T_b_c;
  const int n = 40;
  std::vector<double> rho(n);
  double td = td_at_obs;
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  PoseManifold manifold;
  for (int k = 0; k < n; ++k) {
    const double z = depth(rng);
    const Eigen::Vector3d P_w = T_w_ci * (Eigen::Vector3d(u(rng), u(rng), 1.0) * z);
    const auto observe = [&](double stamp, double dt) {
      const double t = stamp + td_true;
      const double h = 1e-5;
      TimedObservation o;
      o.xy = project(P_w, t);
      o.velocity = (project(P_w, t + h) - project(P_w, t - h)) / (2 * h);
      o.td_at_obs = td_at_obs;
      o.dt_to_state = dt;
      return o;
    };
    const TimedObservation oi = observe(stamp_i, 0.0);
    rho[k] = 1.1 / z;
    for (std::size_t j = 0; j < stamps_j.size(); ++j) {
      problem.AddResidualBlock(
          new ReprojectionFactor(oi, observe(stamps_j[j], dt_attached), kSqrtInfo), nullptr,
          pose_i.data(), poses_j[j].data(), ext.data(), &rho[k], &td);
    }
  }
  std::vector<double*> fixed = {pose_i.data(), ext.data()};
  for (PoseBlock& p : poses_j) fixed.push_back(p.data());
  for (double* b : fixed) {
    problem.SetManifold(b, &manifold);
    problem.SetParameterBlockConstant(b);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  ASSERT_TRUE(summary.IsSolutionUsable()) << summary.BriefReport();
  // The first-order compensation leaves O(dt^2) image errors, a small bias on t_d.
  EXPECT_NEAR(td, td_true, 1e-4) << summary.BriefReport();
}

}  // namespace
}  // namespace vinsm::backend
