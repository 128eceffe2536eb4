#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <Eigen/Core>

namespace vinsm::backend {

class MarginalizationPrior;

/// Trust-region settings of StructuredProblem::Solve. The defaults are Ceres 2.1's
/// Levenberg-Marquardt defaults (ceres::Solver::Options), so a problem converges under the same
/// rules with either solver.
struct StructuredSolverOptions {
  /// Ceres' DOGLEG (traditional dogleg) or LEVENBERG_MARQUARDT trust-region strategy.
  enum class Strategy { kDogleg, kLevenbergMarquardt };
  Strategy strategy = Strategy::kDogleg;
  int max_iterations = 10;            ///< steps tried, accepted or not (Ceres' iteration count)
  double max_time_s = 0.0;            ///< wall-clock budget (s); 0: none (deterministic)
  double function_tolerance = 1e-6;   ///< |cost change| <= tol * cost ends the solve
  double gradient_tolerance = 1e-10;  ///< max |gradient| (tangent) <= tol ends the solve
  double parameter_tolerance = 1e-8;  ///< |step| <= tol * (|x| + tol) ends the solve
  double initial_trust_region_radius = 1e4;
  double max_trust_region_radius = 1e16;
  double min_trust_region_radius = 1e-32;
  double min_relative_decrease = 1e-3;  ///< accepted when actual / model decrease exceeds it
  double min_lm_diagonal = 1e-6;        ///< clamp of diag(J^T J) in the damping term
  double max_lm_diagonal = 1e32;
};

struct StructuredSolverSummary {
  double initial_cost = 0.0;  ///< 1/2 sum rho(|r|^2) at the start
  double final_cost = 0.0;
  int iterations = 0;  ///< steps tried (as ceres::Solver::Summary::iterations.size() - 1)
  int successful_steps = 0;
  int linear_solver_failures = 0;  ///< reduced systems that were not positive definite
  bool usable = false;             ///< the parameters hold a solution (false: evaluation failed)
  bool converged = false;          ///< a tolerance ended the solve (not the iteration limit)
  double total_time_s = 0.0;
  std::string message;
};

/// A sparse nonlinear least-squares problem solved with Levenberg-Marquardt on the reduced
/// camera system: "landmark" blocks (any block every residual touches at most one of, e.g. an
/// inverse depth) are eliminated in closed form per landmark (Schur complement, Triggs et al.
/// 2000 sec. 6.1; the structure Basalt and Ceres' DENSE_SCHUR use), the remaining states are
/// solved densely, and the landmark steps are back-substituted. Residuals, manifolds, robust
/// losses (Triggs correction, as Ceres applies it), constant blocks and per-coordinate bounds
/// follow Ceres' semantics, so the same cost functions run under either solver and the result
/// is tested against ceres::Solve (tests/backend/test_structured_solver.cpp).
///
/// The object keeps its buffers between solves (Clear() keeps their capacity): a sliding-window
/// estimator that reuses one instance allocates nothing in steady state. Single-threaded and
/// deterministic: every sum runs in insertion order.
class StructuredProblem {
 public:
  /// Forgets every block and residual; keeps the allocated memory.
  void Clear();
  /// `x` stays owned by the caller and receives the solution. A landmark block may be touched
  /// by many residuals, but each residual by at most one free landmark block.
  void AddParameterBlock(double* x, int size, const ceres::Manifold* manifold, bool landmark);
  bool HasParameterBlock(const double* x) const { return index_.count(x) > 0; }
  void SetParameterBlockConstant(const double* x);
  /// Coordinate `index` of block `x` stays in [lower, upper] (Ceres clamps after Plus, too).
  void SetParameterBounds(const double* x, int index, double lower, double upper);
  /// Cost and loss are not owned and must outlive Solve(); `blocks` must have been added.
  /// Throws vinsm::Error if a block is unknown or a residual touches two free landmarks.
  void AddResidualBlock(const ceres::CostFunction* cost, const ceres::LossFunction* loss,
                        const std::vector<double*>& blocks);
  /// A marginalization prior in information form (c + g^T dx + dx^T S dx / 2 on the tangent
  /// deltas of its kept blocks, MarginalizationPrior::information()) on `blocks`: its kept
  /// blocks or the blocks that replaced them. Needs no square-root factor, and its
  /// Gauss-Newton Hessian M^T S M costs one small block product per pair of blocks instead of
  /// a rows x columns product. The prior must outlive Solve().
  void AddPrior(const MarginalizationPrior* prior, const std::vector<double*>& blocks);
  StructuredSolverSummary Solve(const StructuredSolverOptions& options);

  int num_parameter_blocks() const { return static_cast<int>(blocks_.size()); }
  int num_residual_blocks() const { return static_cast<int>(residuals_.size()); }

 private:
  static constexpr int kMaxLandmarkTangent = 3;
  // Ceres' DoglegStrategy bounds on the Gauss-Newton damping mu (times diag(J^T J)).
  static constexpr double kMinDoglegMu = 1e-8;
  static constexpr double kMaxDoglegMu = 1.0;
  struct Block {
    double* x = nullptr;
    int size = 0;
    int tangent = 0;
    const ceres::Manifold* manifold = nullptr;
    bool landmark = false;
    bool constant = false;
    bool used = false;
    int offset = -1;       ///< first column in the reduced system, or landmark index
    int value_offset = 0;  ///< first entry in candidate_ (ambient) and plus_jacobian_
    int plus_offset = 0;
  };
  struct Bound {
    int block;
    int index;
    double lower;
    double upper;
  };
  struct Residual {
    const ceres::CostFunction* cost = nullptr;
    const ceres::LossFunction* loss = nullptr;
    int first = 0;  ///< into residual_blocks_
    int count = 0;
    int rows = 0;
    int landmark = -1;   ///< landmark index, or -1
    int r_offset = 0;    ///< into r_
    int jac_offset = 0;  ///< into jac_: tangent Jacobians of the free blocks, row-major
  };
  struct PriorTerm {
    const MarginalizationPrior* prior = nullptr;
    int first = 0;  ///< into residual_blocks_
    int count = 0;
    Eigen::VectorXd y;                 ///< g + S dx at the current values
    std::vector<Eigen::Matrix3d> rot;  ///< rotation part of M per block, current values
  };
  struct Landmark {
    int block = -1;
    int tangent = 0;
    int first_residual = 0;  ///< into landmark_residuals_
    int num_residuals = 0;
    int first_link = 0;  ///< into links_: the free non-landmark blocks it couples to
    int num_links = 0;
    int w_offset = 0;  ///< into w_: tangent x (sum of link sizes), row-major
    int w_cols = 0;
    int b_offset = 0;  ///< into b_l_ / step_l_ / diag_l_ (tangent entries)
    int h_offset = 0;  ///< into h_ll_ (tangent x tangent, column-major)
  };
  struct Link {
    int block;
    int col;  ///< first column of this block in the landmark's W
  };

  bool Prepare(std::string* error);
  /// Cost at the blocks' current values (candidate == false) or at candidate_; with
  /// `linearize`, also the corrected residuals and tangent Jacobians at the current values.
  bool Evaluate(bool candidate, bool linearize, double* cost);
  double EvaluatePrior(PriorTerm* term, bool candidate, bool linearize);
  /// J^T J, J^T r of the free states and, per landmark, its blocks of J^T J and J^T r.
  void BuildNormalEquations();
  /// The step for damping diag(J^T J) / radius (into step_, step_l_): Levenberg-Marquardt's,
  /// or with a huge radius the Gauss-Newton step. False if the reduced system is not
  /// positive definite.
  bool SolveDamped(double radius, const StructuredSolverOptions& options);
  /// The decrease of the linear model for the step (d, d_l) and, if jd_sq, |J d|^2.
  double ModelDecrease(const double* d, const double* d_l, double* jd_sq);
  /// Dogleg: the scaling, the gradient norm and the Cauchy point at the current linearization.
  void PrepareDogleg(const StructuredSolverOptions& options);
  /// Dogleg: step_ / step_l_ for the trust region `radius`; returns its scaled norm.
  double DoglegStep(double radius);
  double ScaledNorm(const double* d, const double* d_l) const;
  /// candidate_ = Plus(x, step) for the free blocks, clamped to the bounds; returns the norm
  /// of candidate - x over the free blocks (ambient, as Ceres' step_norm).
  double ComputeCandidate();
  void AcceptCandidate();
  double FreeParameterNorm() const;
  double GradientMaxNorm() const;

  std::vector<Block> blocks_;
  std::unordered_map<const double*, int> index_;
  std::vector<Bound> bounds_;
  std::vector<Residual> residuals_;
  std::vector<PriorTerm> priors_;
  std::vector<int> residual_blocks_;

  // Per-solve layout and buffers (sizes change; capacity is kept).
  int reduced_size_ = 0;
  int landmark_tangent_ = 0;
  std::vector<Landmark> landmarks_;
  std::vector<int> landmark_residuals_;
  std::vector<Link> links_;
  std::vector<int> link_scratch_;
  std::vector<double> candidate_;
  std::vector<double> plus_jacobian_;
  std::vector<double> r_;
  std::vector<double> jac_;
  std::vector<double> ambient_;
  std::vector<double*> param_ptrs_;
  std::vector<double*> jac_ptrs_;
  std::vector<double> H_;     ///< reduced_size^2, column-major, J^T J of the free states
  std::vector<double> g_;     ///< reduced_size: J^T r of the free states
  std::vector<double> w_;     ///< per landmark: J_l^T J_p over its links
  std::vector<double> h_ll_;  ///< per landmark: J_l^T J_l (tangent x tangent)
  std::vector<double> b_l_;   ///< per landmark: J_l^T r
  std::vector<double> S_;     ///< the damped reduced system
  std::vector<double> rhs_;
  std::vector<double> step_;    ///< reduced_size: step of the free states
  std::vector<double> step_l_;  ///< landmark steps
  std::vector<double> diag_l_;  ///< landmark damping of the current step
  std::vector<double> hb_l_;    ///< (h_ll + D)^-1 b_l of the current step
  std::vector<double> m_;       ///< (h_ll + D)^-1 W of the current step, per landmark
  std::vector<double> model_;   ///< J step, per residual row
  Eigen::VectorXd prior_dx_;    ///< scratch of the priors' evaluation
  Eigen::VectorXd prior_u_;
  std::vector<Eigen::Matrix3d> prior_rot_;
  std::vector<const double*> prior_params_;
  Eigen::MatrixXd block_scratch_;
  // Dogleg state of the current linearization.
  std::vector<double> scale_, scale_l_;    ///< D = sqrt(clamp(diag(J^T J)))
  std::vector<double> cauchy_, cauchy_l_;  ///< D^-1 g_y = D^-2 g (unscaled)
  std::vector<double> gn_step_, gn_step_l_;
  double gradient_norm_ = 0.0;  ///< |g_y|
  double alpha_ = 0.0;          ///< Cauchy step length along -g_y
};

}  // namespace vinsm::backend
