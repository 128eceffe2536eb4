#include "vinsm/backend/marginalization.h"

#include <algorithm>
#include <array>
#include <memory>
#include <random>
#include <vector>

#include <ceres/crs_matrix.h>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <gtest/gtest.h>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "backend_test_utils.h"
#include "vinsm/backend/factors/depth_factor.h"
#include "vinsm/backend/factors/reprojection_factor.h"
#include "vinsm/core/error.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

using testing::JacobiansMatchNumeric;
using testing::MatricesClose;
using testing::Perturb;
using testing::PoseBlock;
using testing::RandomVec;
using testing::ToBlock;

// r = sum_k A_k x_k - c over any number of vector blocks.
class LinearCost : public ceres::CostFunction {
 public:
  LinearCost(std::vector<Eigen::MatrixXd> A, Eigen::VectorXd c)
      : A_(std::move(A)), c_(std::move(c)) {
    set_num_residuals(static_cast<int>(c_.size()));
    for (const Eigen::MatrixXd& a : A_) {
      mutable_parameter_block_sizes()->push_back(static_cast<int32_t>(a.cols()));
    }
  }
  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    Eigen::Map<Eigen::VectorXd> r(residuals, c_.size());
    r = -c_;
    for (std::size_t k = 0; k < A_.size(); ++k) {
      r += A_[k] * Eigen::Map<const Eigen::VectorXd>(x[k], A_[k].cols());
      if (jacobians && jacobians[k]) {
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            jacobians[k], A_[k].rows(), A_[k].cols()) = A_[k];
      }
    }
    return true;
  }

 private:
  std::vector<Eigen::MatrixXd> A_;
  Eigen::VectorXd c_;
};

bool Touches(const MarginalizationResidual& r, const double* block) {
  return std::find(r.blocks.begin(), r.blocks.end(), block) != r.blocks.end();
}

// Stacked tangent Jacobian and residual of a set of residual blocks, columns in `order`,
// evaluated by Ceres itself (its manifold and robust-loss handling are the reference).
struct Linearization {
  Eigen::MatrixXd J;
  Eigen::VectorXd r;
  Eigen::MatrixXd H() const { return J.transpose() * J; }
  Eigen::VectorXd b() const { return J.transpose() * r; }
};

Linearization EvaluateWithCeres(const std::vector<MarginalizationResidual>& residuals,
                                const std::vector<double*>& order) {
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (const MarginalizationResidual& res : residuals) {
    problem.AddResidualBlock(const_cast<ceres::CostFunction*>(res.cost),
                             const_cast<ceres::LossFunction*>(res.loss), res.blocks);
    for (std::size_t k = 0; k < res.blocks.size(); ++k) {
      if (res.manifolds[k]) {
        problem.SetManifold(res.blocks[k], const_cast<ceres::Manifold*>(res.manifolds[k]));
      }
    }
  }
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = order;
  std::vector<double> r;
  ceres::CRSMatrix crs;
  EXPECT_TRUE(problem.Evaluate(eo, nullptr, &r, nullptr, &crs));
  Linearization lin;
  lin.r = Eigen::Map<Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size()));
  lin.J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int i = crs.rows[row]; i < crs.rows[row + 1]; ++i) lin.J(row, crs.cols[i]) = crs.values[i];
  }
  return lin;
}

// The prior, evaluated at its linearization point, carries exactly the Schur complement of the
// residuals' Ceres linearization: J_p^T J_p = S and J_p^T r0 = g.
void ExpectPriorIsSchurComplement(const std::vector<MarginalizationResidual>& residuals,
                                  const std::vector<double*>& marginalized,
                                  const MarginalizationPrior& prior, double tol) {
  std::vector<double*> order = marginalized;
  const std::vector<double*> kept = prior.KeptAddresses();
  order.insert(order.end(), kept.begin(), kept.end());
  const Linearization lin = EvaluateWithCeres(residuals, order);
  const Eigen::MatrixXd H = lin.H();
  const Eigen::VectorXd b = lin.b();
  const int nk = prior.tangent_size();
  const int nm = static_cast<int>(H.rows()) - nk;
  const Eigen::LDLT<Eigen::MatrixXd> Hmm(H.topLeftCorner(nm, nm));
  const Eigen::MatrixXd S = H.bottomRightCorner(nk, nk) -
                            H.bottomLeftCorner(nk, nm) * Hmm.solve(H.topRightCorner(nm, nk));
  const Eigen::VectorXd g = b.tail(nk) - H.bottomLeftCorner(nk, nm) * Hmm.solve(b.head(nm));
  const Eigen::MatrixXd& Jp = prior.jacobian();
  const double s_scale = S.cwiseAbs().maxCoeff();
  const double g_scale = std::max(1.0, g.cwiseAbs().maxCoeff());
  EXPECT_TRUE(MatricesClose((Jp.transpose() * Jp) / s_scale, S / s_scale, tol));
  EXPECT_TRUE(MatricesClose((Jp.transpose() * prior.residual0()) / g_scale, g / g_scale, tol));
}

// Seeded random linear least squares over six vector blocks: a unary residual per block (full
// rank), a chain of pairwise residuals and a few triples.
struct LinearProblem {
  std::vector<std::vector<double>> x;
  std::vector<std::unique_ptr<LinearCost>> costs;
  std::vector<MarginalizationResidual> residuals;

  explicit LinearProblem(unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    const std::vector<int> sizes = {3, 2, 4, 1, 3, 2};
    for (const int s : sizes) {
      std::vector<double> v(s);
      for (double& e : v) e = n(rng);
      x.push_back(v);
    }
    const auto add = [&](const std::vector<int>& ids) {
      std::uniform_int_distribution<int> rows_dist(2, 5);
      const int rows = rows_dist(rng);
      std::vector<Eigen::MatrixXd> A;
      MarginalizationResidual res;
      for (const int id : ids) {
        A.push_back(Eigen::MatrixXd::NullaryExpr(rows, sizes[id], [&] { return n(rng); }));
        res.blocks.push_back(x[id].data());
        res.manifolds.push_back(nullptr);
      }
      costs.push_back(std::make_unique<LinearCost>(
          A, Eigen::VectorXd::NullaryExpr(rows, [&] { return n(rng); })));
      res.cost = costs.back().get();
      residuals.push_back(res);
    };
    for (int i = 0; i < 6; ++i) add({i});
    for (int i = 0; i + 1 < 6; ++i) add({i, i + 1});
    add({0, 2, 4});
    add({1, 3, 5});
    add({0, 5});
  }
  double* block(int i) { return x[i].data(); }
  std::vector<int> Sizes(const std::vector<int>& ids) const {
    std::vector<int> out;
    for (const int i : ids) out.push_back(static_cast<int>(x[i].size()));
    return out;
  }
  Eigen::Index TangentSize(const std::vector<int>& ids) const {
    Eigen::Index n = 0;
    for (const int s : Sizes(ids)) n += s;
    return n;
  }
  /// Moves the given blocks to random other values.
  void Shift(const std::vector<int>& ids, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, 0.5);
    for (const int i : ids) {
      for (double& e : x[i]) e += n(rng);
    }
  }
  std::vector<double*> Blocks(const std::vector<int>& ids) {
    std::vector<double*> out;
    for (const int i : ids) out.push_back(block(i));
    return out;
  }
};

// Gauss-Newton from the current values, exact for a linear problem: the minimiser and the
// covariance (inverse Hessian) of the Euclidean blocks in `order`.
struct Solution {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;
};
Solution SolveLinear(const std::vector<MarginalizationResidual>& residuals,
                     const std::vector<double*>& order, const std::vector<int>& sizes) {
  const Linearization lin = EvaluateWithCeres(residuals, order);
  const Eigen::Index n = lin.J.cols();
  Eigen::VectorXd x(n);
  Eigen::Index o = 0;
  for (std::size_t k = 0; k < order.size(); ++k) {
    x.segment(o, sizes[k]) = Eigen::Map<const Eigen::VectorXd>(order[k], sizes[k]);
    o += sizes[k];
  }
  EXPECT_EQ(o, n);
  const Eigen::LDLT<Eigen::MatrixXd> H(lin.H());
  Solution s;
  s.x = x - H.solve(lin.b());
  s.covariance = H.solve(Eigen::MatrixXd::Identity(n, n));
  return s;
}

std::vector<MarginalizationResidual> Touching(const std::vector<MarginalizationResidual>& all,
                                              const std::vector<double*>& blocks, bool touching) {
  std::vector<MarginalizationResidual> out;
  for (const MarginalizationResidual& r : all) {
    const bool t =
        std::any_of(blocks.begin(), blocks.end(), [&](const double* b) { return Touches(r, b); });
    if (t == touching) out.push_back(r);
  }
  return out;
}

// (a) Marginalizing blocks and solving the reduced problem gives the full problem's solution
// and covariance for the kept blocks, from the linearization point and from anywhere else.
TEST(Marginalization, LinearProblemKeepsSolutionAndCovariance) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    LinearProblem lp(seed);
    const std::vector<int> kept_ids = {2, 3, 4, 5};
    const std::vector<double*> kept = lp.Blocks(kept_ids);
    const std::vector<double*> marg = lp.Blocks({0, 1});
    const std::vector<int> kept_sizes = lp.Sizes(kept_ids);
    const Solution full =
        SolveLinear(lp.residuals, lp.Blocks({2, 3, 4, 5, 0, 1}), lp.Sizes({2, 3, 4, 5, 0, 1}));
    const Eigen::Index nk = lp.TangentSize(kept_ids);

    const auto prior =
        MarginalizationPrior::Build(Touching(lp.residuals, marg, true), {marg.begin(), marg.end()});
    const MarginalizationFactor factor(prior);
    std::vector<MarginalizationResidual> reduced = Touching(lp.residuals, marg, false);
    reduced.push_back(factor.AsResidual());
    const Solution red = SolveLinear(reduced, kept, kept_sizes);
    EXPECT_TRUE(MatricesClose(red.x, full.x.head(nk), 1e-9)) << "seed " << seed;
    EXPECT_TRUE(MatricesClose(red.covariance, full.covariance.topLeftCorner(nk, nk), 1e-9));

    // The prior is exact away from x0 too (dx = x - x0 on Euclidean blocks).
    lp.Shift(kept_ids, seed + 100);
    const Solution moved = SolveLinear(reduced, kept, kept_sizes);
    EXPECT_TRUE(MatricesClose(moved.x, full.x.head(nk), 1e-9)) << "seed " << seed;
  }
}

// (c) Marginalizing block 0, feeding the prior back and marginalizing block 1 equals
// marginalizing both at once.
TEST(Marginalization, SequentialEqualsJoint) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    LinearProblem lp(seed);
    const std::vector<int> kept_ids = {2, 3, 4, 5};
    const std::vector<double*> kept = lp.Blocks(kept_ids);
    const std::vector<int> kept_sizes = lp.Sizes(kept_ids);
    const std::vector<double*> b0 = lp.Blocks({0});
    const std::vector<double*> b1 = lp.Blocks({1});
    const std::vector<double*> both = lp.Blocks({0, 1});

    const auto joint =
        MarginalizationPrior::Build(Touching(lp.residuals, both, true), {both.begin(), both.end()});
    const MarginalizationFactor joint_factor(joint);
    std::vector<MarginalizationResidual> joint_reduced = Touching(lp.residuals, both, false);
    joint_reduced.push_back(joint_factor.AsResidual());

    const auto first = MarginalizationPrior::Build(Touching(lp.residuals, b0, true), {b0[0]});
    const MarginalizationFactor first_factor(first);
    ASSERT_TRUE(Touches(first_factor.AsResidual(), b1[0]));  // the prior must be fed back
    std::vector<MarginalizationResidual> remaining = Touching(lp.residuals, b0, false);
    remaining.push_back(first_factor.AsResidual());
    const auto second = MarginalizationPrior::Build(Touching(remaining, b1, true), {b1[0]});
    const MarginalizationFactor second_factor(second);
    std::vector<MarginalizationResidual> seq_reduced = Touching(remaining, b1, false);
    seq_reduced.push_back(second_factor.AsResidual());

    const Linearization lj = EvaluateWithCeres(joint_reduced, kept);
    const Linearization ls = EvaluateWithCeres(seq_reduced, kept);
    EXPECT_TRUE(MatricesClose(ls.H(), lj.H(), 1e-9)) << "seed " << seed;
    EXPECT_TRUE(MatricesClose(ls.b(), lj.b(), 1e-9));
    const Solution sj = SolveLinear(joint_reduced, kept, kept_sizes);
    const Solution ss = SolveLinear(seq_reduced, kept, kept_sizes);
    EXPECT_TRUE(MatricesClose(ss.x, sj.x, 1e-9));
    EXPECT_TRUE(MatricesClose(ss.covariance, sj.covariance, 1e-9));
  }
}

// A rank-deficient H_mm is pseudo-inverted: an extra marginalized 3-vector enters one scalar
// residual through its first component only (two unobserved directions). That residual is
// absorbed by the free component, so the kept blocks' solution is the one without it.
TEST(Marginalization, UnobservedMarginalDirectionIsPseudoInverted) {
  LinearProblem lp(11);
  const std::vector<int> kept_ids = {2, 3, 4, 5};
  const std::vector<double*> marg = lp.Blocks({0, 1});
  std::vector<double> extra = {0.3, -0.2, 0.7};
  Eigen::MatrixXd A_extra = Eigen::MatrixXd::Zero(1, 3);
  A_extra(0, 0) = 1.5;
  Eigen::MatrixXd A_kept(1, 4);
  A_kept << 0.4, -1.0, 0.3, 2.0;
  const LinearCost extra_cost({A_extra, A_kept}, Eigen::VectorXd::Constant(1, 0.5));
  const MarginalizationResidual extra_res{
      &extra_cost, nullptr, {extra.data(), lp.block(2)}, {nullptr, nullptr}};

  std::vector<MarginalizationResidual> to_marg = Touching(lp.residuals, marg, true);
  to_marg.push_back(extra_res);
  const auto prior = MarginalizationPrior::Build(to_marg, {marg[0], marg[1], extra.data()});
  const MarginalizationFactor factor(prior);
  std::vector<MarginalizationResidual> reduced = Touching(lp.residuals, marg, false);
  reduced.push_back(factor.AsResidual());
  const Solution red = SolveLinear(reduced, lp.Blocks(kept_ids), lp.Sizes(kept_ids));
  const Solution full =
      SolveLinear(lp.residuals, lp.Blocks({2, 3, 4, 5, 0, 1}), lp.Sizes({2, 3, 4, 5, 0, 1}));
  const Eigen::Index nk = lp.TangentSize(kept_ids);
  EXPECT_TRUE(MatricesClose(red.x, full.x.head(nk), 1e-9));
  EXPECT_TRUE(MatricesClose(red.covariance, full.covariance.topLeftCorner(nk, nk), 1e-9));
}

TEST(Marginalization, RejectsMalformedInput) {
  LinearProblem lp(2);
  std::vector<double> stranger = {1.0};
  EXPECT_THROW(MarginalizationPrior::Build(lp.residuals, {stranger.data()}), Error);
  std::vector<MarginalizationResidual> bad = {lp.residuals[0]};
  bad[0].manifolds.clear();
  EXPECT_THROW(MarginalizationPrior::Build(bad, {lp.block(0)}), Error);
  const std::vector<MarginalizationResidual> only_0 = {lp.residuals[0]};
  EXPECT_THROW(MarginalizationPrior::Build(only_0, {lp.block(0)}), Error);  // nothing kept
  // The same block with two different manifolds.
  const ceres::EuclideanManifold<3> euclidean3;
  std::vector<MarginalizationResidual> mixed = {lp.residuals[0], lp.residuals[6]};
  mixed[0].manifolds[0] = &euclidean3;
  EXPECT_THROW(MarginalizationPrior::Build(mixed, {lp.block(1)}), Error);
  // A kept block with a manifold the prior cannot differentiate.
  mixed[1].manifolds[0] = &euclidean3;
  EXPECT_THROW(MarginalizationPrior::Build(mixed, {lp.block(1)}), Error);
  mixed[0].manifolds[0] = nullptr;
  mixed[1].manifolds[0] = nullptr;
  EXPECT_NO_THROW(MarginalizationPrior::Build(mixed, {lp.block(1)}));
}

// (b) A small visual problem with pose blocks: three body poses, an extrinsic, a time offset
// and features anchored in frame i, some with depth, under Huber and tolerant (convex) losses.
struct PoseScene {
  PoseManifold pose_manifold;
  PoseBlock pose_i, pose_j, pose_k, ext;
  double td = 0.004;
  std::vector<double> rho;
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  ceres::HuberLoss huber{1.0};
  ceres::TolerantLoss tolerant{15.0, 5.0};
  std::vector<MarginalizationResidual> residuals;  // all touch pose_i or a rho

  PoseScene() {
    std::mt19937 rng(21);
    const Pose3 T_w_bi(ExpSO3(RandomVec(rng, 1.0)), RandomVec(rng, 1.0));
    const Pose3 T_w_bj = T_w_bi * Pose3(ExpSO3(RandomVec(rng, 0.1)), RandomVec(rng, 0.3));
    const Pose3 T_w_bk = T_w_bj * Pose3(ExpSO3(RandomVec(rng, 0.1)), RandomVec(rng, 0.3));
    const Pose3 T_b_c(ExpSO3(RandomVec(rng, 0.5)), Eigen::Vector3d(0.05, -0.02, 0.01));
    // Values slightly off the truth, so residuals (and the losses) are active.
    pose_i = ToBlock(Perturb(T_w_bi, rng, 0.003, 0.0015));
    pose_j = ToBlock(Perturb(T_w_bj, rng, 0.003, 0.0015));
    pose_k = ToBlock(Perturb(T_w_bk, rng, 0.003, 0.0015));
    ext = ToBlock(T_b_c);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    std::uniform_real_distribution<double> depth(2.0, 5.0);
    const int n = 6;
    rho.resize(n);
    const double sqrt_info = 460.0 / 1.5;
    for (int f = 0; f < n; ++f) {
      const double z = depth(rng);
      const Eigen::Vector3d P_ci = Eigen::Vector3d(u(rng), u(rng), 1.0) * z;
      const Eigen::Vector3d P_w = T_w_bi * (T_b_c * P_ci);
      const auto observe = [&](const Pose3& T_w_b) {
        TimedObservation o;
        const Eigen::Vector3d P = (T_w_b * T_b_c).Inverse() * P_w;
        o.xy = P.head<2>() / P.z();
        o.velocity = Eigen::Vector2d(u(rng), u(rng));
        return o;
      };
      const TimedObservation oi = observe(T_w_bi);
      rho[f] = 1.05 / z;
      for (const Pose3* T : {&T_w_bj, &T_w_bk}) {
        costs.push_back(std::make_unique<ReprojectionFactor>(oi, observe(*T), sqrt_info));
        Add(costs.back().get(),
            T == &T_w_bj ? &huber : static_cast<ceres::LossFunction*>(&tolerant),
            {pose_i.data(), T == &T_w_bj ? pose_j.data() : pose_k.data(), ext.data(), &rho[f], &td},
            {&pose_manifold, &pose_manifold, &pose_manifold, nullptr, nullptr});
      }
      if (f < 2) {
        costs.push_back(std::make_unique<DepthAnchorFactor>(z, 0.003));
        Add(costs.back().get(), nullptr, {&rho[f]}, {nullptr});
      } else if (f == 2) {
        costs.push_back(
            std::make_unique<DepthFactor>(oi, ((T_w_bj * T_b_c).Inverse() * P_w).z(), 0.003));
        Add(costs.back().get(), nullptr, {pose_i.data(), pose_j.data(), ext.data(), &rho[f], &td},
            {&pose_manifold, &pose_manifold, &pose_manifold, nullptr, nullptr});
      }
    }
  }
  void Add(const ceres::CostFunction* cost, const ceres::LossFunction* loss,
           std::vector<double*> blocks, std::vector<const ceres::Manifold*> mans) {
    residuals.push_back({cost, loss, std::move(blocks), std::move(mans)});
  }
  std::vector<double*> Marginalized() {
    std::vector<double*> m = {pose_i.data()};
    for (double& r : rho) m.push_back(&r);
    return m;
  }
};

std::vector<const ceres::Manifold*> KeptManifolds(const MarginalizationPrior& prior) {
  std::vector<const ceres::Manifold*> out;
  for (const auto& b : prior.kept_blocks()) out.push_back(b.manifold);
  return out;
}

// The prior's Jacobian with the common shortcut tangent = J_p (no Jr^-1 away from x0).
class WithoutJrInv : public ceres::CostFunction {
 public:
  explicit WithoutJrInv(const MarginalizationFactor& f) : f_(f) {
    set_num_residuals(f.num_residuals());
    *mutable_parameter_block_sizes() = f.parameter_block_sizes();
  }
  bool Evaluate(double const* const* x, double* res, double** jac) const override {
    f_.Evaluate(x, res, jac);
    if (!jac) return true;
    const MarginalizationPrior& pr = f_.prior();
    for (std::size_t k = 0; k < pr.kept_blocks().size(); ++k) {
      const auto& b = pr.kept_blocks()[k];
      if (!b.is_pose || !jac[k]) continue;
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor>> A(
          jac[k], pr.num_residuals(), 7);
      const Eigen::Quaterniond q(x[k][6], x[k][3], x[k][4], x[k][5]);
      A.rightCols<4>() = pr.jacobian().middleCols<3>(b.tangent_offset + 3) *
                         PoseManifold::QuaternionMinusJacobian(q);
    }
    return true;
  }

 private:
  const MarginalizationFactor& f_;
};

TEST(Marginalization, PosePriorIsSchurComplementWithNumericJacobians) {
  PoseScene s;
  const std::vector<double*> marg = s.Marginalized();
  const auto prior = MarginalizationPrior::Build(s.residuals, {marg.begin(), marg.end()});
  const std::vector<double*> kept = prior->KeptAddresses();
  ASSERT_EQ(kept.size(), 4u);  // pose_j, ext, td, pose_k
  ASSERT_EQ(prior->tangent_size(), 6 + 6 + 1 + 6);
  ExpectPriorIsSchurComplement(s.residuals, marg, *prior, 1e-8);

  const MarginalizationFactor factor(prior);
  Eigen::VectorXd r(prior->num_residuals());
  ASSERT_TRUE(factor.Evaluate(kept.data(), r.data(), nullptr));
  EXPECT_TRUE(MatricesClose(r, prior->residual0(), 1e-12));

  // Away from x0 the rotation part of Minus(x, x0) bends: Jr^-1 enters the Jacobian.
  std::mt19937 rng(4);
  for (double* b : {s.pose_j.data(), s.pose_k.data(), s.ext.data()}) {
    const PoseBlock moved = ToBlock(Perturb(testing::FromBlock(b), rng, 0.1, 0.2));
    std::copy(moved.begin(), moved.end(), b);
  }
  s.td += 0.01;
  const std::vector<const ceres::Manifold*> mans = KeptManifolds(*prior);
  EXPECT_TRUE(JacobiansMatchNumeric(factor, kept, mans, 1e-7));
  // Leaving out Jr^-1 is detected.
  const WithoutJrInv approximate(factor);
  EXPECT_FALSE(JacobiansMatchNumeric(approximate, kept, mans, 1e-7));

  // Feeding the prior back, away from its x0: marginalize pose_j together with a feature
  // anchored in frame j and seen in frame k.
  double rho_j = 0.3;
  TimedObservation a, o;
  a.xy = Eigen::Vector2d(0.1, -0.05);
  o.xy = Eigen::Vector2d(0.12, -0.02);
  const ReprojectionFactor jk(a, o, 460.0 / 1.5);
  std::vector<MarginalizationResidual> second_in = {factor.AsResidual()};
  second_in.push_back({&jk,
                       nullptr,
                       {s.pose_j.data(), s.pose_k.data(), s.ext.data(), &rho_j, &s.td},
                       {&s.pose_manifold, &s.pose_manifold, &s.pose_manifold, nullptr, nullptr}});
  const std::vector<double*> marg2 = {s.pose_j.data(), &rho_j};
  const auto second = MarginalizationPrior::Build(second_in, {marg2.begin(), marg2.end()});
  EXPECT_EQ(second->KeptAddresses(), (std::vector<double*>{s.ext.data(), &s.td, s.pose_k.data()}));
  ExpectPriorIsSchurComplement(second_in, marg2, *second, 1e-8);
}
}  // namespace
}  // namespace vinsm::backend
