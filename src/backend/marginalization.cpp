#include "vinsm/backend/marginalization.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/pose_block.h"
#include "vinsm/imu/pose_manifold.h"

namespace vinsm::backend {
namespace {

using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct BlockInfo {
  double* address = nullptr;
  const ceres::Manifold* manifold = nullptr;
  int ambient_size = 0;
  int tangent_size = 0;
  int offset = 0;  // in the full (marginalized first, then kept) tangent vector
  bool marginalize = false;
};

std::string ResidualName(std::size_t index) {
  return "marginalization residual " + std::to_string(index);
}

std::vector<int32_t> ParameterBlockSizes(const MarginalizationResidual& res) {
  if (res.cost) return res.cost->parameter_block_sizes();
  std::vector<int32_t> sizes;
  for (const auto& b : res.prior->kept_blocks()) sizes.push_back(b.ambient_size);
  return sizes;
}

// Triggs et al. 2000, sec. 4.3 (the correction Ceres applies): the scaled residual and Jacobian
// whose Gauss-Newton model matches the robust cost rho(|r|^2) / 2 to second order, with the
// rho'' term dropped where it would make the model non-convex.
void ApplyRobustLoss(const ceres::LossFunction& loss, Eigen::VectorXd* r,
                     std::vector<Eigen::MatrixXd>* jacobians) {
  const double sq_norm = r->squaredNorm();
  double rho[3];
  loss.Evaluate(sq_norm, rho);
  const double sqrt_rho1 = std::sqrt(rho[1]);
  double residual_scaling = sqrt_rho1;
  double alpha_sq_norm = 0.0;
  if (sq_norm > 0.0 && rho[2] > 0.0) {
    const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * sq_norm * rho[2] / rho[1]);
    residual_scaling = sqrt_rho1 / (1.0 - alpha);
    alpha_sq_norm = alpha / sq_norm;
  }
  for (Eigen::MatrixXd& J : *jacobians) {
    const Eigen::RowVectorXd rtJ = r->transpose() * J;
    J = sqrt_rho1 * (J - alpha_sq_norm * (*r) * rtJ);
  }
  *r *= residual_scaling;
}

// d Minus(x (+) d, x0) / d d at d = 0 for a PoseManifold block: Log(q0^-1 q Exp(d)) moves by
// Jr^-1(Log(q0^-1 q)) d (Forster et al. eq. 8), the position part by d.
Eigen::Matrix3d PoseMinusRotationDerivative(const double* x, const double* x0) {
  const Eigen::Quaterniond q = BlockRotation(x);
  const Eigen::Quaterniond q0 = BlockRotation(x0);
  return RightJacobianInvSO3(LogSO3(q0.conjugate() * q));
}

}  // namespace

std::shared_ptr<const MarginalizationPrior> MarginalizationPrior::Build(
    const std::vector<MarginalizationResidual>& residuals,
    const std::vector<const double*>& marginalize, const MarginalizationOptions& options) {
  // Collect the blocks in order of first appearance and check every residual.
  std::vector<BlockInfo> blocks;
  std::unordered_map<const double*, int> index;
  for (std::size_t ri = 0; ri < residuals.size(); ++ri) {
    const MarginalizationResidual& res = residuals[ri];
    if (!res.cost && !res.prior) throw Error(ResidualName(ri) + ": no cost function");
    const std::vector<int32_t> sizes = ParameterBlockSizes(res);
    if (res.blocks.size() != sizes.size() || res.manifolds.size() != sizes.size()) {
      throw Error(ResidualName(ri) + ": expected " + std::to_string(sizes.size()) +
                  " parameter blocks and manifolds, got " + std::to_string(res.blocks.size()) +
                  " and " + std::to_string(res.manifolds.size()));
    }
    for (std::size_t k = 0; k < sizes.size(); ++k) {
      const ceres::Manifold* m = res.manifolds[k];
      if (m && m->AmbientSize() != sizes[k]) {
        throw Error(ResidualName(ri) + ": block " + std::to_string(k) + " has size " +
                    std::to_string(sizes[k]) + " but its manifold's ambient size is " +
                    std::to_string(m->AmbientSize()));
      }
      const auto [it, inserted] = index.emplace(res.blocks[k], static_cast<int>(blocks.size()));
      if (inserted) {
        BlockInfo info;
        info.address = res.blocks[k];
        info.manifold = m;
        info.ambient_size = sizes[k];
        info.tangent_size = m ? m->TangentSize() : sizes[k];
        blocks.push_back(info);
      } else if (blocks[it->second].manifold != m || blocks[it->second].ambient_size != sizes[k]) {
        throw Error(ResidualName(ri) + ": block " + std::to_string(k) +
                    " was given a different size or manifold by an earlier residual");
      }
    }
  }
  for (std::size_t i = 0; i < marginalize.size(); ++i) {
    const auto it = index.find(marginalize[i]);
    if (it == index.end()) {
      throw Error("marginalization: block " + std::to_string(i) +
                  " to marginalize is not touched by any residual");
    }
    blocks[it->second].marginalize = true;
  }

  // Tangent layout: marginalized blocks first, then kept blocks, each in appearance order.
  int n_m = 0;
  for (BlockInfo& b : blocks) {
    if (b.marginalize) {
      b.offset = n_m;
      n_m += b.tangent_size;
    }
  }
  int n = n_m;
  auto prior = std::shared_ptr<MarginalizationPrior>(new MarginalizationPrior());
  for (BlockInfo& b : blocks) {
    if (b.marginalize) continue;
    b.offset = n;
    KeptBlock kept;
    kept.address = b.address;
    kept.manifold = b.manifold;
    kept.ambient_size = b.ambient_size;
    kept.tangent_size = b.tangent_size;
    kept.tangent_offset = n - n_m;
    kept.is_pose = dynamic_cast<const PoseManifold*>(b.manifold) != nullptr;
    if (b.manifold && !kept.is_pose) {
      throw Error("marginalization: a kept block has a manifold other than PoseManifold");
    }
    kept.x0 = Eigen::Map<const Eigen::VectorXd>(b.address, b.ambient_size);
    prior->kept_.push_back(std::move(kept));
    n += b.tangent_size;
  }
  const int n_k = n - n_m;
  if (n_k == 0) throw Error("marginalization: every block is marginalized, nothing is kept");

  // H = J^T J, b = J^T r over the tangent spaces.
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  std::vector<RowMajorMatrix> ambient;
  std::vector<Eigen::MatrixXd> tangent;
  std::vector<double*> jacobian_ptrs;
  std::vector<int> ids;
  Eigen::VectorXd dx;
  std::vector<Eigen::Matrix3d> rot;
  for (std::size_t ri = 0; ri < residuals.size(); ++ri) {
    const MarginalizationResidual& res = residuals[ri];
    if (res.prior) {
      // An information-form prior: J = J_p M, r = r0 + J_p dx, so J^T J = M^T S M and
      // J^T r = M^T (g + S dx), with M = diag(I, R_k) per kept block.
      const MarginalizationPrior& p = *res.prior;
      p.Linearize(res.blocks.data(), &dx, &rot);
      const Eigen::VectorXd y = p.gradient() + p.information() * dx;
      const auto& kb = p.kept_blocks();
      for (std::size_t a = 0; a < kb.size(); ++a) {
        const BlockInfo& ba = blocks[index.at(res.blocks[a])];
        Eigen::VectorXd ya = y.segment(kb[a].tangent_offset, kb[a].tangent_size);
        if (kb[a].is_pose) ya.tail<3>() = rot[a].transpose() * ya.tail<3>();
        g.segment(ba.offset, ba.tangent_size) += ya;
        for (std::size_t c = 0; c < kb.size(); ++c) {
          const BlockInfo& bc = blocks[index.at(res.blocks[c])];
          Eigen::MatrixXd Sac = p.information().block(kb[a].tangent_offset, kb[c].tangent_offset,
                                                      kb[a].tangent_size, kb[c].tangent_size);
          if (kb[a].is_pose) Sac.bottomRows<3>() = rot[a].transpose() * Sac.bottomRows<3>();
          if (kb[c].is_pose) Sac.rightCols<3>() = Sac.rightCols<3>() * rot[c];
          H.block(ba.offset, bc.offset, ba.tangent_size, bc.tangent_size) += Sac;
        }
      }
      continue;
    }
    const int rows = res.cost->num_residuals();
    const std::size_t nb = res.blocks.size();
    ambient.resize(nb);
    tangent.resize(nb);
    jacobian_ptrs.resize(nb);
    ids.resize(nb);
    for (std::size_t k = 0; k < nb; ++k) {
      ids[k] = index.at(res.blocks[k]);
      ambient[k].resize(rows, blocks[ids[k]].ambient_size);
      jacobian_ptrs[k] = ambient[k].data();
    }
    Eigen::VectorXd r(rows);
    if (!res.cost->Evaluate(res.blocks.data(), r.data(), jacobian_ptrs.data()) || !r.allFinite()) {
      throw Error(ResidualName(ri) + ": evaluation failed at the linearization point");
    }
    for (std::size_t k = 0; k < nb; ++k) {
      const BlockInfo& b = blocks[ids[k]];
      if (b.manifold) {
        RowMajorMatrix plus(b.ambient_size, b.tangent_size);
        b.manifold->PlusJacobian(b.address, plus.data());
        tangent[k] = ambient[k] * plus;
      } else {
        tangent[k] = ambient[k];
      }
      if (!tangent[k].allFinite()) {
        throw Error(ResidualName(ri) + ": non-finite Jacobian at the linearization point");
      }
    }
    if (res.loss) ApplyRobustLoss(*res.loss, &r, &tangent);
    for (std::size_t a = 0; a < nb; ++a) {
      const BlockInfo& ba = blocks[ids[a]];
      g.segment(ba.offset, ba.tangent_size).noalias() += tangent[a].transpose() * r;
      for (std::size_t c = 0; c < nb; ++c) {
        const BlockInfo& bc = blocks[ids[c]];
        H.block(ba.offset, bc.offset, ba.tangent_size, bc.tangent_size).noalias() +=
            tangent[a].transpose() * tangent[c];
      }
    }
  }

  // Schur complement with a pseudo-inverse of H_mm.
  std::vector<int> rest;  // marginalized tangent indices left for the pseudo-inverse
  for (int i = 0; i < n_m; ++i) rest.push_back(i);
  if (options.eliminate_scalar_blocks && n_m > 0) {
    // A 1-dof marginalized block coupled to no other marginalized block (an inverse depth)
    // is eliminated on its own: a rank-1 update over the indices it touches.
    std::vector<char> scalar(static_cast<std::size_t>(n_m), 0);
    for (const BlockInfo& b : blocks) {
      if (!b.marginalize || b.tangent_size != 1) continue;
      const int i = b.offset;
      bool alone = H(i, i) > options.eigenvalue_threshold;
      for (int j = 0; j < n_m && alone; ++j) alone = j == i || H(i, j) == 0.0;
      scalar[i] = alone;
    }
    rest.clear();
    std::vector<int> nz;
    for (int i = 0; i < n_m; ++i) {
      if (!scalar[i]) {
        rest.push_back(i);
        continue;
      }
      nz.clear();
      for (int j = 0; j < n; ++j) {
        if (j != i && H(i, j) != 0.0) nz.push_back(j);
      }
      const double inv = 1.0 / H(i, i);
      for (const int a : nz) {
        const double f = H(a, i) * inv;
        g[a] -= f * g[i];
        for (const int c : nz) H(a, c) -= f * H(i, c);
      }
    }
  }
  Eigen::MatrixXd S = H.bottomRightCorner(n_k, n_k);
  Eigen::VectorXd g_k = g.tail(n_k);
  if (!rest.empty()) {
    std::vector<int> kept(static_cast<std::size_t>(n_k));
    for (int i = 0; i < n_k; ++i) kept[i] = n_m + i;
    const Eigen::MatrixXd H_mm = 0.5 * (H(rest, rest) + H(rest, rest).transpose());
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig_m(H_mm);
    const Eigen::VectorXd inv_values = (eig_m.eigenvalues().array() > options.eigenvalue_threshold)
                                           .select(eig_m.eigenvalues().array().inverse(), 0.0);
    // H_km H_mm^+ = (H_km V) diag(1/lambda) V^T.
    const Eigen::MatrixXd H_km_V = H(kept, rest) * eig_m.eigenvectors();
    const Eigen::MatrixXd K = H_km_V * inv_values.asDiagonal() * eig_m.eigenvectors().transpose();
    S.noalias() -= K * H(rest, kept);
    g_k.noalias() -= K * g(rest);
  }
  S = 0.5 * (S + S.transpose());
  prior->S_ = S;
  prior->g_ = g_k;
  if (!options.square_root) {
    // c = g^T S^+ g / 2 (= r0^T r0 / 2 of the square-root form), from a pivoted LDL^T whose
    // solve leaves the directions of zero pivots out.
    prior->cost0_ = 0.5 * g_k.dot(S.ldlt().solve(g_k));
    return prior;
  }

  // S = V diag(s) V^T -> J_p = diag(sqrt s) V^T, r0 = diag(1/sqrt s) V^T g over s > threshold.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig_s(S);
  const Eigen::VectorXd& s = eig_s.eigenvalues();
  std::vector<int> keep;
  for (int i = 0; i < n_k; ++i) {
    if (s[i] > options.eigenvalue_threshold) keep.push_back(i);
  }
  // A prior without information keeps one zero row so the factor stays a valid cost function.
  const int rows = std::max<int>(1, static_cast<int>(keep.size()));
  prior->J_ = Eigen::MatrixXd::Zero(rows, n_k);
  prior->r0_ = Eigen::VectorXd::Zero(rows);
  for (std::size_t row = 0; row < keep.size(); ++row) {
    const int i = keep[row];
    const double sqrt_s = std::sqrt(s[i]);
    const auto v = eig_s.eigenvectors().col(i);
    prior->J_.row(static_cast<Eigen::Index>(row)) = sqrt_s * v.transpose();
    prior->r0_[static_cast<Eigen::Index>(row)] = v.dot(g_k) / sqrt_s;
  }
  prior->cost0_ = 0.5 * prior->r0_.squaredNorm();
  return prior;
}

void MarginalizationPrior::Linearize(double const* const* parameters, Eigen::VectorXd* dx,
                                     std::vector<Eigen::Matrix3d>* rotation_derivatives) const {
  dx->resize(tangent_size());
  rotation_derivatives->resize(kept_.size());
  for (std::size_t k = 0; k < kept_.size(); ++k) {
    const KeptBlock& b = kept_[k];
    const double* x = parameters[k];
    if (b.is_pose) {
      b.manifold->Minus(x, b.x0.data(), dx->data() + b.tangent_offset);
      (*rotation_derivatives)[k] = PoseMinusRotationDerivative(x, b.x0.data());
    } else {
      dx->segment(b.tangent_offset, b.tangent_size) =
          Eigen::Map<const Eigen::VectorXd>(x, b.ambient_size) - b.x0;
      (*rotation_derivatives)[k].setIdentity();
    }
  }
}

std::vector<double*> MarginalizationPrior::KeptAddresses() const {
  std::vector<double*> out;
  out.reserve(kept_.size());
  for (const KeptBlock& b : kept_) out.push_back(b.address);
  return out;
}

void MarginalizationPrior::Evaluate(double const* const* parameters, double* residuals,
                                    double** jacobians) const {
  const Eigen::Index rows = r0_.size();
  Eigen::Map<Eigen::VectorXd> r(residuals, rows);
  r = r0_;
  for (std::size_t k = 0; k < kept_.size(); ++k) {
    const KeptBlock& b = kept_[k];
    const double* x = parameters[k];
    const auto Jk = J_.middleCols(b.tangent_offset, b.tangent_size);
    double* out = jacobians ? jacobians[k] : nullptr;
    if (b.is_pose) {
      Eigen::Matrix<double, 6, 1> dx;
      b.manifold->Minus(x, b.x0.data(), dx.data());
      r.noalias() += Jk * dx;
      if (out) {
        Eigen::Map<RowMajorMatrix> A(out, rows, 7);
        const Eigen::Quaterniond q = BlockRotation(x);
        const Eigen::Matrix<double, 3, 4> rot =
            PoseMinusRotationDerivative(x, b.x0.data()) * PoseManifold::QuaternionMinusJacobian(q);
        A.leftCols<3>() = Jk.leftCols<3>();
        A.rightCols<4>().noalias() = Jk.rightCols<3>() * rot;
      }
    } else {
      Eigen::Map<const Eigen::VectorXd> xv(x, b.ambient_size);
      r.noalias() += Jk * (xv - b.x0);
      if (out) Eigen::Map<RowMajorMatrix>(out, rows, b.ambient_size) = Jk;
    }
  }
}

MarginalizationFactor::MarginalizationFactor(std::shared_ptr<const MarginalizationPrior> prior)
    : prior_(std::move(prior)) {
  if (!prior_->has_square_root()) {
    throw Error("MarginalizationFactor: the prior was built without its square-root form");
  }
  set_num_residuals(prior_->num_residuals());
  for (const MarginalizationPrior::KeptBlock& b : prior_->kept_blocks()) {
    mutable_parameter_block_sizes()->push_back(b.ambient_size);
  }
}

bool MarginalizationFactor::Evaluate(double const* const* parameters, double* residuals,
                                     double** jacobians) const {
  prior_->Evaluate(parameters, residuals, jacobians);
  return true;
}

MarginalizationResidual MarginalizationFactor::AsResidual(std::vector<double*> blocks) const {
  MarginalizationResidual res;
  res.cost = this;
  res.blocks = blocks.empty() ? prior_->KeptAddresses() : std::move(blocks);
  for (const MarginalizationPrior::KeptBlock& b : prior_->kept_blocks()) {
    res.manifolds.push_back(b.manifold);
  }
  return res;
}

MarginalizationResidual MarginalizationFactor::InformationResidual(
    const MarginalizationPrior& prior, std::vector<double*> blocks) {
  MarginalizationResidual res;
  res.prior = &prior;
  res.blocks = blocks.empty() ? prior.KeptAddresses() : std::move(blocks);
  for (const MarginalizationPrior::KeptBlock& b : prior.kept_blocks()) {
    res.manifolds.push_back(b.manifold);
  }
  return res;
}

}  // namespace vinsm::backend
