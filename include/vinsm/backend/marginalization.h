#pragma once

#include <memory>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <Eigen/Core>

namespace vinsm::backend {

/// One residual block that touches a state to marginalize: the cost function, its optional
/// robust loss and its parameter blocks with the manifold of each (nullptr: Euclidean). The
/// cost and loss are only used during MarginalizationPrior::Build and are not owned.
/// Marginalized blocks may have any manifold; kept blocks must be Euclidean (nullptr) or
/// vinsm::PoseManifold, whose Minus the prior differentiates away from x0.
class MarginalizationPrior;
struct MarginalizationResidual {
  const ceres::CostFunction* cost = nullptr;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> blocks;
  std::vector<const ceres::Manifold*> manifolds;
  /// Instead of `cost`: an earlier prior in information form on `blocks` (its kept blocks or
  /// the blocks that replaced them), which needs no square-root factor.
  const MarginalizationPrior* prior = nullptr;
};

struct MarginalizationOptions {
  /// Eigenvalues of H_mm and of the Schur complement at or below this are treated as zero
  /// (pseudo-inverse / dropped prior directions), as VINS-Mono's 1e-8.
  double eigenvalue_threshold = 1e-8;
  /// Also factor S into the square-root prior J_p, r0 (an eigendecomposition of S, the most
  /// expensive step): MarginalizationFactor (the Ceres path) needs it; the structured solver
  /// and later Build calls use the information form S, g only.
  bool square_root = true;
  /// Eliminate each 1-dof marginalized block that shares no residual with another marginalized
  /// block (an inverse depth) on its own, by a rank-1 update, before the pseudo-inverse of the
  /// rest (the states): exact where its information exceeds eigenvalue_threshold, and the
  /// eigendecomposition then runs on 15 dimensions instead of 15 + one per landmark.
  bool eliminate_scalar_blocks = false;
};

/// Linear prior left by marginalizing states out of a sliding window (Sibley et al. 2010;
/// VINS-Mono sec. VI-E; docs/BACKEND_FACTORS.md sec. 3). Build() linearizes the given residuals
/// at the current parameter values in the tangent space (J = J_ambient * PlusJacobian, robust
/// losses applied as Ceres does, Triggs et al. 2000 sec. 4.3), forms H = J^T J and b = J^T r,
/// Schur-complements the marginalized blocks out (pseudo-inverse of H_mm),
///   S = H_kk - H_km H_mm^+ H_mk,   g = b_k - H_km H_mm^+ b_m,
/// and factors S = V diag(s) V^T to the prior
///   r(x) = r0 + J_p dx,  dx = Minus(x, x0) per kept block,  J_p = diag(sqrt s) V^T,
///   r0 = diag(1 / sqrt s) V^T g   (so J_p^T J_p = S, J_p^T r0 = g),
/// keeping only eigen-directions with s above the threshold. Every prior also keeps the
/// information form, the quadratic cost c + g^T dx + dx^T S dx / 2 with c = r0^T r0 / 2.
class MarginalizationPrior {
 public:
  /// A parameter block the prior constrains, in the prior's parameter-block order.
  struct KeptBlock {
    double* address = nullptr;  ///< where the block lived when the prior was built
    const ceres::Manifold* manifold = nullptr;
    int ambient_size = 0;
    int tangent_size = 0;
    int tangent_offset = 0;  ///< first column of this block in jacobian()
    bool is_pose = false;    ///< PoseManifold (otherwise Euclidean)
    Eigen::VectorXd x0;      ///< linearization point
  };

  /// Throws vinsm::Error if a residual is malformed (block/manifold count or sizes disagree
  /// with the cost function), a block is given two different manifolds, a manifold is not
  /// supported, a block to marginalize is not touched by any residual, nothing is kept, or a
  /// residual fails to evaluate.
  static std::shared_ptr<const MarginalizationPrior> Build(
      const std::vector<MarginalizationResidual>& residuals,
      const std::vector<const double*>& marginalize, const MarginalizationOptions& options = {});

  const std::vector<KeptBlock>& kept_blocks() const { return kept_; }
  /// Addresses of the kept blocks, in order: the parameter blocks of a MarginalizationFactor.
  std::vector<double*> KeptAddresses() const;
  int num_residuals() const { return static_cast<int>(r0_.size()); }
  int tangent_size() const { return static_cast<int>(S_.rows()); }
  /// J_p (num_residuals x tangent_size) and r0; empty unless built with square_root.
  const Eigen::MatrixXd& jacobian() const { return J_; }
  const Eigen::VectorXd& residual0() const { return r0_; }
  bool has_square_root() const { return J_.size() > 0; }
  /// S (tangent_size square), g and c of the information form.
  const Eigen::MatrixXd& information() const { return S_; }
  const Eigen::VectorXd& gradient() const { return g_; }
  double cost0() const { return cost0_; }

  /// dx = Minus(x_k, x0_k) of every kept block at `parameters` (tangent_size entries) and, per
  /// kept block, the derivative of the rotation part of Minus(x (+) d, x0) by d at d = 0
  /// (Jr^-1(Log(q0^-1 q)), Forster et al. eq. 8; identity for Euclidean blocks). The tangent
  /// Jacobian of the prior is J_p * diag(I, R_k): its Gauss-Newton Hessian M^T S M.
  void Linearize(double const* const* parameters, Eigen::VectorXd* dx,
                 std::vector<Eigen::Matrix3d>* rotation_derivatives) const;

  /// r(x) and, for every non-null jacobians[k], the row-major ambient Jacobian of block k:
  /// tangent Jacobian J_p,k * dMinus(x (+) d, x0)/dd times the manifold's MinusJacobian(x),
  /// the convention of ImuFactor (Ceres multiplies by PlusJacobian and recovers the tangent).
  void Evaluate(double const* const* parameters, double* residuals, double** jacobians) const;

 private:
  MarginalizationPrior() = default;

  std::vector<KeptBlock> kept_;
  Eigen::MatrixXd J_;
  Eigen::VectorXd r0_;
  Eigen::MatrixXd S_;
  Eigen::VectorXd g_;
  double cost0_ = 0.0;
};

/// Ceres cost function of a MarginalizationPrior; parameter blocks are the prior's kept blocks
/// in order (KeptAddresses() or the blocks that replaced them after the window shifted).
class MarginalizationFactor : public ceres::CostFunction {
 public:
  /// Throws vinsm::Error if the prior was built without its square-root form.
  explicit MarginalizationFactor(std::shared_ptr<const MarginalizationPrior> prior);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

  const MarginalizationPrior& prior() const { return *prior_; }
  /// This factor as an input to the next MarginalizationPrior::Build, on `blocks` (default: the
  /// kept addresses) with the prior's manifolds. The factor must outlive that Build call.
  MarginalizationResidual AsResidual(std::vector<double*> blocks = {}) const;
  /// The prior itself in information form as such an input (no factor needed).
  static MarginalizationResidual InformationResidual(const MarginalizationPrior& prior,
                                                     std::vector<double*> blocks = {});

 private:
  std::shared_ptr<const MarginalizationPrior> prior_;
};

}  // namespace vinsm::backend
