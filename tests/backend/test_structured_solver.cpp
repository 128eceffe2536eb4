// StructuredProblem against ceres::Solve on the same cost functions: a small bundle adjustment
// with inverse-depth landmarks (eliminated), poses on PoseManifold, odometry factors, a robust
// loss, a bounded scalar shared by every reprojection and constant blocks.
#include "vinsm/backend/structured_solver.h"

#include <array>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/rotation.h>
#include <ceres/solver.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "vinsm/backend/marginalization.h"
#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

// Pose block [p, q_xyzw] (T_w_b) as Eigen types of scalar T.
template <typename T>
void ReadPoseBlock(const T* x, Eigen::Matrix<T, 3, 1>* p, Eigen::Quaternion<T>* q) {
  *p = Eigen::Matrix<T, 3, 1>(x[0], x[1], x[2]);
  *q = Eigen::Quaternion<T>(x[6], x[3], x[4], x[5]);
}

// A feature seen along unit-plane direction xy_i from pose i at inverse depth rho, reprojected
// into pose j and compared with xy_j; `shift` is a scalar added to both image coordinates (a
// stand-in for a shared calibration parameter such as a time offset).
struct InverseDepthReprojection {
  InverseDepthReprojection(Eigen::Vector2d anchor_xy, Eigen::Vector2d obs_xy)
      : xy_i(std::move(anchor_xy)), xy_j(std::move(obs_xy)) {}
  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, const T* rho, const T* shift, T* r) const {
    Eigen::Matrix<T, 3, 1> p_i, p_j;
    Eigen::Quaternion<T> q_i, q_j;
    ReadPoseBlock(pose_i, &p_i, &q_i);
    ReadPoseBlock(pose_j, &p_j, &q_j);
    const Eigen::Matrix<T, 3, 1> ray(T(xy_i.x()), T(xy_i.y()), T(1.0));
    const Eigen::Matrix<T, 3, 1> p_w = q_i * (ray / rho[0]) + p_i;
    const Eigen::Matrix<T, 3, 1> p_c = q_j.conjugate() * (p_w - p_j);
    r[0] = T(100.0) * (p_c.x() / p_c.z() + shift[0] - T(xy_j.x()));
    r[1] = T(100.0) * (p_c.y() / p_c.z() + shift[0] - T(xy_j.y()));
    return true;
  }
  Eigen::Vector2d xy_i, xy_j;
};

// Relative pose measurement T_i_j (6 residuals: position, rotation vector).
struct RelativePose {
  explicit RelativePose(const Pose3& measured) : T_i_j(measured) {}
  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, T* r) const {
    Eigen::Matrix<T, 3, 1> p_i, p_j;
    Eigen::Quaternion<T> q_i, q_j;
    ReadPoseBlock(pose_i, &p_i, &q_i);
    ReadPoseBlock(pose_j, &p_j, &q_j);
    const Eigen::Matrix<T, 3, 1> dp = q_i.conjugate() * (p_j - p_i) - T_i_j.p.cast<T>();
    const Eigen::Quaternion<T> dq = T_i_j.q.cast<T>().conjugate() * q_i.conjugate() * q_j;
    T aa[3];
    const T quat[4] = {dq.w(), dq.x(), dq.y(), dq.z()};
    ceres::QuaternionToAngleAxis(quat, aa);
    for (int k = 0; k < 3; ++k) {
      r[k] = T(10.0) * dp[k];
      r[3 + k] = T(10.0) * aa[k];
    }
    return true;
  }
  Pose3 T_i_j;
};

// Prior on one pose block (anchors the gauge).
struct PosePrior {
  explicit PosePrior(const Pose3& prior) : T_w_b(prior) {}
  template <typename T>
  bool operator()(const T* pose, T* r) const {
    const std::array<T, 7> identity = {T(0), T(0), T(0), T(0), T(0), T(0), T(1)};
    return RelativePose(T_w_b)(identity.data(), pose, r);
  }
  Pose3 T_w_b;
};

struct Scene {
  std::vector<std::array<double, 7>> poses;  // initial guesses (perturbed truth)
  std::vector<double> rho;
  double shift = 0.0;
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  struct Residual {
    ceres::CostFunction* cost;
    bool robust;
    std::vector<double*> blocks;
  };
  std::vector<Residual> residuals;
  std::vector<int> anchor;  // landmark -> anchor pose
};

void WriteBlock(const Pose3& T, std::array<double, 7>* x) {
  *x = {T.p.x(), T.p.y(), T.p.z(), T.q.x(), T.q.y(), T.q.z(), T.q.w()};
}

// Poses on an arc looking at a wall of points; observations with pixel noise and a few
// outliers; initial values perturbed.
std::unique_ptr<Scene> MakeScene(unsigned seed, int num_poses = 8, int num_points = 60) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto scene = std::make_unique<Scene>();
  std::vector<Pose3> truth;
  for (int i = 0; i < num_poses; ++i) {
    const double a = 0.08 * i;
    truth.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d(std::sin(a), 0.1 * std::cos(3 * a), 0.2 * a));
  }
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < num_points; ++k) {
    points.emplace_back(1.5 * n01(rng), 1.0 * n01(rng), 4.0 + 0.5 * n01(rng));
  }
  const double true_shift = 0.002;
  scene->poses.resize(num_poses);
  for (int i = 0; i < num_poses; ++i) {
    Pose3 guess = truth[i];
    if (i > 0) {
      guess.p += 0.05 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
      guess.q =
          (guess.q * ExpSO3(0.02 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)))).normalized();
    }
    WriteBlock(guess, &scene->poses[i]);
  }
  scene->rho.resize(num_points);
  auto add = [&](ceres::CostFunction* cost, bool robust, std::vector<double*> blocks) {
    scene->costs.emplace_back(cost);
    scene->residuals.push_back({cost, robust, std::move(blocks)});
  };
  add(new ceres::AutoDiffCostFunction<PosePrior, 6, 7>(new PosePrior(truth[0])), false,
      {scene->poses[0].data()});
  for (int i = 0; i + 1 < num_poses; ++i) {
    Pose3 rel = truth[i].Inverse() * truth[i + 1];
    rel.p += 0.01 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    add(new ceres::AutoDiffCostFunction<RelativePose, 6, 7, 7>(new RelativePose(rel)), false,
        {scene->poses[i].data(), scene->poses[i + 1].data()});
  }
  for (int k = 0; k < num_points; ++k) {
    const int a = k % 3;  // anchors spread over the first poses
    const Eigen::Vector3d p_a = truth[a].Inverse() * points[k];
    const Eigen::Vector2d xy_a = p_a.head<2>() / p_a.z();
    scene->rho[k] = (1.0 / p_a.z()) * (1.0 + 0.2 * n01(rng));
    scene->anchor.push_back(a);
    for (int j = a + 1; j < num_poses; ++j) {
      const Eigen::Vector3d p_j = truth[j].Inverse() * points[k];
      Eigen::Vector2d xy = p_j.head<2>() / p_j.z() + Eigen::Vector2d::Constant(true_shift) +
                           0.003 * Eigen::Vector2d(n01(rng), n01(rng));
      if ((k * 7 + j) % 41 == 0) xy += Eigen::Vector2d(0.05, -0.04);  // outlier
      add(new ceres::AutoDiffCostFunction<InverseDepthReprojection, 2, 7, 7, 1, 1>(
              new InverseDepthReprojection(xy_a, xy)),
          true, {scene->poses[a].data(), scene->poses[j].data(), &scene->rho[k], &scene->shift});
    }
  }
  return scene;
}

struct SolveSetup {
  bool shift_constant = false;
  double shift_bound = 1.0;
  bool pose0_constant = false;
};

StructuredSolverSummary SolveStructured(Scene* s, const SolveSetup& setup,
                                        const StructuredSolverOptions& options,
                                        StructuredProblem* problem) {
  static const PoseManifold manifold;
  static const ceres::HuberLoss loss(1.0);
  problem->Clear();
  for (auto& p : s->poses) problem->AddParameterBlock(p.data(), 7, &manifold, false);
  problem->AddParameterBlock(&s->shift, 1, nullptr, false);
  for (double& rho : s->rho) problem->AddParameterBlock(&rho, 1, nullptr, true);
  for (const auto& r : s->residuals) {
    problem->AddResidualBlock(r.cost, r.robust ? &loss : nullptr, r.blocks);
  }
  if (setup.shift_constant) problem->SetParameterBlockConstant(&s->shift);
  if (setup.pose0_constant) problem->SetParameterBlockConstant(s->poses[0].data());
  problem->SetParameterBounds(&s->shift, 0, -setup.shift_bound, setup.shift_bound);
  return problem->Solve(options);
}

ceres::Solver::Summary SolveCeres(Scene* s, const SolveSetup& setup, int max_iterations,
                                  ceres::TrustRegionStrategyType strategy) {
  static const PoseManifold manifold;
  static ceres::HuberLoss loss(1.0);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::Solver::Options options;
  options.linear_solver_ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (auto& p : s->poses) {
    problem.AddParameterBlock(p.data(), 7, const_cast<PoseManifold*>(&manifold));
    options.linear_solver_ordering->AddElementToGroup(p.data(), 1);
  }
  problem.AddParameterBlock(&s->shift, 1);
  options.linear_solver_ordering->AddElementToGroup(&s->shift, 1);
  for (double& rho : s->rho) {
    problem.AddParameterBlock(&rho, 1);
    options.linear_solver_ordering->AddElementToGroup(&rho, 0);
  }
  for (const auto& r : s->residuals) {
    problem.AddResidualBlock(r.cost, r.robust ? &loss : nullptr, r.blocks);
  }
  if (setup.shift_constant) problem.SetParameterBlockConstant(&s->shift);
  if (setup.pose0_constant) problem.SetParameterBlockConstant(s->poses[0].data());
  problem.SetParameterLowerBound(&s->shift, 0, -setup.shift_bound);
  problem.SetParameterUpperBound(&s->shift, 0, setup.shift_bound);
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.trust_region_strategy_type = strategy;
  options.max_num_iterations = max_iterations;
  options.logging_type = ceres::SILENT;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  return summary;
}

void ExpectSameSolution(const Scene& a, const Scene& b, double tol) {
  for (std::size_t i = 0; i < a.poses.size(); ++i) {
    for (int k = 0; k < 7; ++k) {
      EXPECT_NEAR(a.poses[i][k], b.poses[i][k], tol) << "pose " << i << " coordinate " << k;
    }
  }
  for (std::size_t k = 0; k < a.rho.size(); ++k) {
    EXPECT_NEAR(a.rho[k], b.rho[k], tol) << "landmark " << k;
  }
  EXPECT_NEAR(a.shift, b.shift, tol);
}

using Strategy = StructuredSolverOptions::Strategy;

ceres::TrustRegionStrategyType CeresStrategy(Strategy s) {
  return s == Strategy::kDogleg ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
}

class StructuredSolverStrategy : public ::testing::TestWithParam<Strategy> {};

TEST_P(StructuredSolverStrategy, ConvergesToCeresSolution) {
  for (unsigned seed : {1u, 2u, 3u}) {
    SCOPED_TRACE(seed);
    auto ours = MakeScene(seed);
    auto ref = MakeScene(seed);
    StructuredSolverOptions options;
    options.strategy = GetParam();
    options.max_iterations = 50;
    StructuredProblem problem;
    const StructuredSolverSummary s = SolveStructured(ours.get(), {}, options, &problem);
    const ceres::Solver::Summary c = SolveCeres(ref.get(), {}, 50, CeresStrategy(GetParam()));
    ASSERT_TRUE(s.usable) << s.message;
    ASSERT_TRUE(c.IsSolutionUsable());
    EXPECT_TRUE(s.converged) << s.message;
    EXPECT_NEAR(s.initial_cost, c.initial_cost, 1e-9 * c.initial_cost);
    EXPECT_NEAR(s.final_cost, c.final_cost, 1e-6 * c.final_cost);
    EXPECT_LT(s.final_cost, 0.05 * s.initial_cost);
    ExpectSameSolution(*ours, *ref, 1e-5);
    // The shared scalar is recovered (truth 0.002; pixel noise 0.003 and a few outliers).
    EXPECT_NEAR(ours->shift, 0.002, 6e-4);
  }
}

TEST_P(StructuredSolverStrategy, ActiveBoundAndConstantBlocksMatchCeres) {
  auto ours = MakeScene(4);
  auto ref = MakeScene(4);
  SolveSetup setup;
  setup.shift_bound = 0.001;  // below the true 0.002: the bound is active at the solution
  setup.pose0_constant = true;
  const std::array<double, 7> pose0 = ours->poses[0];
  StructuredSolverOptions options;
  options.strategy = GetParam();
  options.max_iterations = 50;
  StructuredProblem problem;
  const StructuredSolverSummary s = SolveStructured(ours.get(), setup, options, &problem);
  const ceres::Solver::Summary c = SolveCeres(ref.get(), setup, 50, CeresStrategy(GetParam()));
  ASSERT_TRUE(s.usable);
  EXPECT_DOUBLE_EQ(ours->shift, 0.001);
  EXPECT_EQ(ours->poses[0], pose0);
  if (GetParam() == Strategy::kLevenbergMarquardt) {
    ExpectSameSolution(*ours, *ref, 1e-5);
  } else {
    // A clamped dogleg step is a poor model of the cost, so both dogleg implementations crawl
    // along the active bound and stop at different points (Ceres by its function tolerance,
    // 0.3 % above the LM minimum here): ours must end no higher.
    EXPECT_LE(s.final_cost, c.final_cost * (1.0 + 1e-9));
  }

  // A constant shared block stays where it was, and the rest still matches Ceres.
  auto ours2 = MakeScene(5);
  auto ref2 = MakeScene(5);
  SolveSetup fixed;
  fixed.shift_constant = true;
  SolveStructured(ours2.get(), fixed, options, &problem);
  SolveCeres(ref2.get(), fixed, 50, CeresStrategy(GetParam()));
  EXPECT_EQ(ours2->shift, 0.0);
  ExpectSameSolution(*ours2, *ref2, 1e-5);
}

TEST_P(StructuredSolverStrategy, IterationLimitIsCeresIterationCount) {
  auto ours = MakeScene(6);
  auto ref = MakeScene(6);
  StructuredSolverOptions options;
  options.strategy = GetParam();
  options.max_iterations = 3;
  StructuredProblem problem;
  const StructuredSolverSummary s = SolveStructured(ours.get(), {}, options, &problem);
  const ceres::Solver::Summary c = SolveCeres(ref.get(), {}, 3, CeresStrategy(GetParam()));
  EXPECT_EQ(s.iterations, 3);
  EXPECT_EQ(static_cast<int>(c.iterations.size()) - 1, 3);
  EXPECT_FALSE(s.converged);
  // Both took the same three steps from the same start.
  EXPECT_NEAR(s.final_cost, c.final_cost, 1e-6 * c.final_cost);
  ExpectSameSolution(*ours, *ref, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(Strategies, StructuredSolverStrategy,
                         ::testing::Values(Strategy::kDogleg, Strategy::kLevenbergMarquardt),
                         [](const ::testing::TestParamInfo<Strategy>& param_info) {
                           return param_info.param == Strategy::kDogleg ? "Dogleg" : "LM";
                         });

TEST(StructuredSolver, ReusedProblemIsBitIdenticalToAFreshOne) {
  auto a = MakeScene(7);
  auto b = MakeScene(7);
  StructuredSolverOptions options;
  StructuredProblem reused;
  auto warmup = MakeScene(8, 10, 90);  // a larger problem first: buffers are shrunk, not freed
  SolveStructured(warmup.get(), {}, options, &reused);
  const StructuredSolverSummary sa = SolveStructured(a.get(), {}, options, &reused);
  StructuredProblem fresh;
  const StructuredSolverSummary sb = SolveStructured(b.get(), {}, options, &fresh);
  EXPECT_EQ(sa.final_cost, sb.final_cost);
  EXPECT_EQ(a->poses, b->poses);
  EXPECT_EQ(a->rho, b->rho);
}

// Marginalizes pose 0 and the landmarks anchored there out of a scene, as the estimator does.
std::shared_ptr<const MarginalizationPrior> MarginalizeFirstPose(Scene* s,
                                                                 const MarginalizationOptions& o) {
  static const PoseManifold manifold;
  static const ceres::HuberLoss loss(1.0);
  std::vector<MarginalizationResidual> residuals;
  std::vector<const double*> marginalize = {s->poses[0].data()};
  for (std::size_t k = 0; k < s->rho.size(); ++k) {
    if (s->anchor[k] == 0) marginalize.push_back(&s->rho[k]);
  }
  for (const auto& r : s->residuals) {
    if (r.blocks[0] != s->poses[0].data()) continue;  // every factor on pose 0 has it first
    std::vector<const ceres::Manifold*> mans;
    for (const double* b : r.blocks) {
      const bool pose = b != &s->shift && (b < s->rho.data() || b >= s->rho.data() + s->rho.size());
      mans.push_back(pose ? &manifold : nullptr);
    }
    residuals.push_back({r.cost, r.robust ? &loss : nullptr, r.blocks, mans});
  }
  return MarginalizationPrior::Build(residuals, marginalize, o);
}

TEST(StructuredSolver, InformationFormPriorMatchesSquareRootPriorInCeres) {
  // Build a prior both ways: square root (eigendecompositions) and information form with the
  // landmarks eliminated one by one; they must agree, and the solves on them too.
  auto ours = MakeScene(9);
  auto ref = MakeScene(9);
  MarginalizationOptions sqrt_form;
  MarginalizationOptions info_form;
  info_form.square_root = false;
  info_form.eliminate_scalar_blocks = true;
  const auto p_ref = MarginalizeFirstPose(ref.get(), sqrt_form);
  const auto p_ours = MarginalizeFirstPose(ours.get(), info_form);
  ASSERT_TRUE(p_ref->has_square_root());
  ASSERT_FALSE(p_ours->has_square_root());
  const Eigen::MatrixXd& J = p_ref->jacobian();
  const double scale = p_ours->information().cwiseAbs().maxCoeff();
  EXPECT_LT((J.transpose() * J - p_ours->information()).cwiseAbs().maxCoeff(), 1e-9 * scale);
  EXPECT_LT((J.transpose() * p_ref->residual0() - p_ours->gradient()).cwiseAbs().maxCoeff(),
            1e-9 * std::max(1.0, p_ours->gradient().cwiseAbs().maxCoeff()));
  EXPECT_NEAR(p_ours->cost0(), p_ref->cost0(), 1e-9 * std::max(1.0, p_ref->cost0()));

  // Solve the rest of the window (poses 1.., landmarks not anchored at 0) on the prior after
  // perturbing it: ours with the information form, Ceres with MarginalizationFactor.
  for (Scene* s : {ours.get(), ref.get()}) {
    for (std::size_t i = 1; i < s->poses.size(); ++i) s->poses[i][0] += 0.01 * i;
  }
  static const PoseManifold manifold;
  static ceres::HuberLoss loss(1.0);
  const auto keep = [](const Scene& s, const Scene::Residual& r) {
    return r.blocks[0] != s.poses[0].data();
  };
  StructuredProblem problem;
  for (std::size_t i = 1; i < ours->poses.size(); ++i) {
    problem.AddParameterBlock(ours->poses[i].data(), 7, &manifold, false);
  }
  problem.AddParameterBlock(&ours->shift, 1, nullptr, false);
  for (std::size_t k = 0; k < ours->rho.size(); ++k) {
    if (ours->anchor[k] != 0) problem.AddParameterBlock(&ours->rho[k], 1, nullptr, true);
  }
  for (const auto& r : ours->residuals) {
    if (keep(*ours, r)) problem.AddResidualBlock(r.cost, r.robust ? &loss : nullptr, r.blocks);
  }
  problem.AddPrior(p_ours.get(), p_ours->KeptAddresses());
  StructuredSolverOptions options;
  options.max_iterations = 50;
  const StructuredSolverSummary summary = problem.Solve(options);
  ASSERT_TRUE(summary.usable);

  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem cp(po);
  for (std::size_t i = 1; i < ref->poses.size(); ++i) {
    cp.AddParameterBlock(ref->poses[i].data(), 7, const_cast<PoseManifold*>(&manifold));
  }
  for (const auto& r : ref->residuals) {
    if (keep(*ref, r)) cp.AddResidualBlock(r.cost, r.robust ? &loss : nullptr, r.blocks);
  }
  MarginalizationFactor prior_factor(p_ref);
  cp.AddResidualBlock(&prior_factor, nullptr, p_ref->KeptAddresses());
  ceres::Solver::Options co;
  co.linear_solver_type = ceres::DENSE_SCHUR;
  co.trust_region_strategy_type = ceres::DOGLEG;
  co.max_num_iterations = 50;
  co.logging_type = ceres::SILENT;
  ceres::Solver::Summary cs;
  ceres::Solve(co, &cp, &cs);
  EXPECT_NEAR(summary.final_cost, cs.final_cost, 1e-6 * cs.final_cost);
  for (std::size_t i = 1; i < ours->poses.size(); ++i) {
    for (int k = 0; k < 7; ++k) EXPECT_NEAR(ours->poses[i][k], ref->poses[i][k], 1e-5);
  }
}

struct Difference {
  template <typename T>
  bool operator()(const T* a, const T* b, T* r) const {
    r[0] = a[0] - b[0];
    return true;
  }
};

TEST(StructuredSolver, ResidualOnTwoLandmarksIsRejected) {
  double x[1] = {1.0};
  double y[1] = {2.0};
  ceres::AutoDiffCostFunction<Difference, 1, 1, 1> cost(new Difference);
  StructuredProblem problem;
  problem.AddParameterBlock(x, 1, nullptr, true);
  problem.AddParameterBlock(y, 1, nullptr, true);
  problem.AddResidualBlock(&cost, nullptr, {x, y});
  EXPECT_THROW(problem.Solve({}), Error);
  // With one of them constant the residual touches one free landmark: fine.
  problem.SetParameterBlockConstant(y);
  const StructuredSolverSummary s = problem.Solve({});
  EXPECT_TRUE(s.usable);
  EXPECT_NEAR(x[0], 2.0, 1e-6);
}

}  // namespace
}  // namespace vinsm::backend
