#include "vinsm/backend/structured_solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "vinsm/backend/marginalization.h"
#include "vinsm/core/error.h"

namespace vinsm::backend {
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstRowMap = Eigen::Map<const RowMajor>;
using RowMap = Eigen::Map<RowMajor>;
using ColMap = Eigen::Map<Eigen::MatrixXd>;
using VecMap = Eigen::Map<Eigen::VectorXd>;
using ConstVecMap = Eigen::Map<const Eigen::VectorXd>;

double Clamp(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

// Fixed-size kernels for the shapes of a visual-inertial window (rows 1, 2 or 15; pose blocks
// 7 -> 6): Eigen's dynamic-size products spend more on dispatch than on arithmetic there.
template <int R>
void PoseTangentJacobian(const double* ambient, const double* plus, double* tangent) {
  Eigen::Map<Eigen::Matrix<double, R, 6, Eigen::RowMajor>>(tangent).noalias() =
      Eigen::Map<const Eigen::Matrix<double, R, 7, Eigen::RowMajor>>(ambient) *
      Eigen::Map<const Eigen::Matrix<double, 7, 6, Eigen::RowMajor>>(plus);
}

// out (rows_a x cols_c block) += A^T C for row-major A (R x ca) and C (R x cc).
template <int R, class Out>
void AddAtB(const double* A, int ca, const double* C, int cc, Out&& out) {
  using Rows = Eigen::Matrix<double, R, Eigen::Dynamic, Eigen::RowMajor>;
  out.noalias() += Eigen::Map<const Rows>(A, R, ca).transpose() * Eigen::Map<const Rows>(C, R, cc);
}

template <class Out>
void AddAtBRows(int rows, const double* A, int ca, const double* C, int cc, Out&& out) {
  switch (rows) {
    case 1:
      AddAtB<1>(A, ca, C, cc, out);
      break;
    case 2:
      AddAtB<2>(A, ca, C, cc, out);
      break;
    default:
      out.noalias() += ConstRowMap(A, rows, ca).transpose() * ConstRowMap(C, rows, cc);
  }
}

}  // namespace

void StructuredProblem::Clear() {
  blocks_.clear();
  index_.clear();
  bounds_.clear();
  residuals_.clear();
  priors_.clear();
  residual_blocks_.clear();
}

void StructuredProblem::AddParameterBlock(double* x, int size, const ceres::Manifold* manifold,
                                          bool landmark) {
  if (index_.count(x)) throw Error("StructuredProblem: parameter block added twice");
  if (manifold && manifold->AmbientSize() != size) {
    throw Error("StructuredProblem: block size " + std::to_string(size) +
                " differs from its manifold's ambient size");
  }
  Block b;
  b.x = x;
  b.size = size;
  b.tangent = manifold ? manifold->TangentSize() : size;
  b.manifold = manifold;
  b.landmark = landmark;
  index_.emplace(x, static_cast<int>(blocks_.size()));
  blocks_.push_back(b);
}

void StructuredProblem::SetParameterBlockConstant(const double* x) {
  const auto it = index_.find(x);
  if (it == index_.end()) throw Error("StructuredProblem: constant block was not added");
  blocks_[it->second].constant = true;
}

void StructuredProblem::SetParameterBounds(const double* x, int index, double lower, double upper) {
  const auto it = index_.find(x);
  if (it == index_.end()) throw Error("StructuredProblem: bounded block was not added");
  bounds_.push_back({it->second, index, lower, upper});
}

void StructuredProblem::AddResidualBlock(const ceres::CostFunction* cost,
                                         const ceres::LossFunction* loss,
                                         const std::vector<double*>& blocks) {
  const std::vector<int32_t>& sizes = cost->parameter_block_sizes();
  if (sizes.size() != blocks.size()) {
    throw Error("StructuredProblem: residual has " + std::to_string(blocks.size()) +
                " blocks, its cost function " + std::to_string(sizes.size()));
  }
  Residual r;
  r.cost = cost;
  r.loss = loss;
  r.first = static_cast<int>(residual_blocks_.size());
  r.count = static_cast<int>(blocks.size());
  r.rows = cost->num_residuals();
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const auto it = index_.find(blocks[k]);
    if (it == index_.end()) throw Error("StructuredProblem: residual uses an unknown block");
    if (blocks_[it->second].size != sizes[k]) {
      throw Error("StructuredProblem: block size differs from the cost function's");
    }
    residual_blocks_.push_back(it->second);
  }
  residuals_.push_back(r);
}

bool StructuredProblem::Prepare(std::string* error) {
  for (Block& b : blocks_) {
    b.used = false;
    b.offset = -1;
  }
  for (const int id : residual_blocks_) blocks_[id].used = true;
  for (const PriorTerm& term : priors_) {
    for (int k = 0; k < term.count; ++k) {
      if (blocks_[residual_blocks_[term.first + k]].landmark) {
        *error = "a prior constrains a landmark block";
        return false;
      }
    }
  }

  // Column layout: free non-landmark blocks in insertion order; landmarks numbered likewise.
  reduced_size_ = 0;
  landmark_tangent_ = 0;
  landmarks_.clear();
  int value_offset = 0;
  int plus_offset = 0;
  int h_offset = 0;
  for (std::size_t id = 0; id < blocks_.size(); ++id) {
    Block& b = blocks_[id];
    b.value_offset = value_offset;
    value_offset += b.size;
    b.plus_offset = plus_offset;
    if (b.manifold) plus_offset += b.size * b.tangent;
    if (b.constant || !b.used) continue;
    if (b.landmark) {
      if (b.tangent > kMaxLandmarkTangent) {
        *error = "a landmark block has more than 3 degrees of freedom";
        return false;
      }
      b.offset = static_cast<int>(landmarks_.size());
      Landmark l;
      l.block = static_cast<int>(id);
      l.tangent = b.tangent;
      l.b_offset = landmark_tangent_;
      l.h_offset = h_offset;
      landmark_tangent_ += b.tangent;
      h_offset += b.tangent * b.tangent;
      landmarks_.push_back(l);
    } else {
      b.offset = reduced_size_;
      reduced_size_ += b.tangent;
    }
  }

  // Residual layout and the landmark each one touches.
  int r_offset = 0;
  int jac_offset = 0;
  for (Residual& res : residuals_) {
    res.landmark = -1;
    res.r_offset = r_offset;
    res.jac_offset = jac_offset;
    r_offset += res.rows;
    for (int k = 0; k < res.count; ++k) {
      const Block& b = blocks_[residual_blocks_[res.first + k]];
      if (b.constant) continue;
      jac_offset += res.rows * b.tangent;
      if (!b.landmark) continue;
      if (res.landmark >= 0) {
        *error = "a residual touches two free landmark blocks";
        return false;
      }
      res.landmark = b.offset;
    }
  }

  // Residuals grouped by landmark (CSR, in insertion order), and the blocks each couples to.
  for (Landmark& l : landmarks_) l.num_residuals = 0;
  for (const Residual& res : residuals_) {
    if (res.landmark >= 0) ++landmarks_[res.landmark].num_residuals;
  }
  int first = 0;
  for (Landmark& l : landmarks_) {
    l.first_residual = first;
    first += l.num_residuals;
    l.num_residuals = 0;
  }
  landmark_residuals_.resize(static_cast<std::size_t>(first));
  for (std::size_t i = 0; i < residuals_.size(); ++i) {
    const int lm = residuals_[i].landmark;
    if (lm < 0) continue;
    Landmark& l = landmarks_[lm];
    landmark_residuals_[l.first_residual + l.num_residuals++] = static_cast<int>(i);
  }
  links_.clear();
  link_scratch_.assign(blocks_.size(), -1);
  int w_offset = 0;
  for (Landmark& l : landmarks_) {
    l.first_link = static_cast<int>(links_.size());
    l.w_cols = 0;
    l.w_offset = w_offset;
    for (int i = 0; i < l.num_residuals; ++i) {
      const Residual& res = residuals_[landmark_residuals_[l.first_residual + i]];
      for (int k = 0; k < res.count; ++k) {
        const int id = residual_blocks_[res.first + k];
        const Block& b = blocks_[id];
        if (b.constant || b.landmark || link_scratch_[id] >= 0) continue;
        link_scratch_[id] = l.w_cols;
        links_.push_back({id, l.w_cols});
        l.w_cols += b.tangent;
      }
    }
    l.num_links = static_cast<int>(links_.size()) - l.first_link;
    for (int i = 0; i < l.num_links; ++i) link_scratch_[links_[l.first_link + i].block] = -1;
    w_offset += l.tangent * l.w_cols;
  }

  const auto n = static_cast<std::size_t>(reduced_size_);
  candidate_.resize(static_cast<std::size_t>(value_offset));
  plus_jacobian_.resize(static_cast<std::size_t>(plus_offset));
  r_.resize(static_cast<std::size_t>(r_offset));
  model_.resize(static_cast<std::size_t>(r_offset));
  jac_.resize(static_cast<std::size_t>(jac_offset));
  w_.resize(static_cast<std::size_t>(w_offset));
  m_.resize(static_cast<std::size_t>(w_offset));
  h_ll_.resize(static_cast<std::size_t>(h_offset));
  b_l_.resize(static_cast<std::size_t>(landmark_tangent_));
  hb_l_.resize(static_cast<std::size_t>(landmark_tangent_));
  diag_l_.resize(static_cast<std::size_t>(landmark_tangent_));
  step_l_.resize(static_cast<std::size_t>(landmark_tangent_));
  H_.resize(n * n);
  S_.resize(n * n);
  g_.resize(n);
  rhs_.resize(n);
  step_.resize(n);
  for (const Block& b : blocks_) {
    std::copy(b.x, b.x + b.size, candidate_.begin() + b.value_offset);
  }
  return true;
}

bool StructuredProblem::Evaluate(bool candidate, bool linearize, double* cost) {
  if (linearize) {
    for (const Block& b : blocks_) {
      if (b.manifold && !b.constant && b.used) {
        b.manifold->PlusJacobian(b.x, plus_jacobian_.data() + b.plus_offset);
      }
    }
  }
  double total = 0.0;
  for (const Residual& res : residuals_) {
    param_ptrs_.resize(static_cast<std::size_t>(res.count));
    jac_ptrs_.resize(static_cast<std::size_t>(res.count));
    int ambient_size = 0;
    for (int k = 0; k < res.count; ++k) {
      const Block& b = blocks_[residual_blocks_[res.first + k]];
      param_ptrs_[k] = candidate ? candidate_.data() + b.value_offset : b.x;
      if (linearize && !b.constant) ambient_size += res.rows * b.size;
    }
    ambient_.resize(static_cast<std::size_t>(ambient_size));
    int a = 0;
    for (int k = 0; k < res.count; ++k) {
      const Block& b = blocks_[residual_blocks_[res.first + k]];
      jac_ptrs_[k] = nullptr;
      if (linearize && !b.constant) {
        jac_ptrs_[k] = ambient_.data() + a;
        a += res.rows * b.size;
      }
    }
    double* r = r_.data() + res.r_offset;
    if (!res.cost->Evaluate(param_ptrs_.data(), r, linearize ? jac_ptrs_.data() : nullptr)) {
      return false;
    }
    VecMap rv(r, res.rows);
    if (!rv.allFinite()) return false;
    const double sq_norm = rv.squaredNorm();
    double rho[3] = {sq_norm, 1.0, 0.0};
    if (res.loss) res.loss->Evaluate(sq_norm, rho);
    total += 0.5 * rho[0];
    if (!linearize) continue;

    // Tangent Jacobians (ambient * PlusJacobian), then the robust-loss correction of Triggs et
    // al. sec. 4.3 exactly as Ceres' Corrector applies it (Jacobian first, with the raw r).
    double sqrt_rho1 = 1.0;
    double residual_scaling = 1.0;
    double alpha_sq_norm = 0.0;
    if (res.loss) {
      sqrt_rho1 = std::sqrt(rho[1]);
      residual_scaling = sqrt_rho1;
      if (sq_norm > 0.0 && rho[2] > 0.0) {
        const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * sq_norm * rho[2] / rho[1]);
        residual_scaling = sqrt_rho1 / (1.0 - alpha);
        alpha_sq_norm = alpha / sq_norm;
      }
    }
    double* J = jac_.data() + res.jac_offset;
    for (int k = 0; k < res.count; ++k) {
      const Block& b = blocks_[residual_blocks_[res.first + k]];
      if (b.constant) continue;
      RowMap Jt(J, res.rows, b.tangent);
      const ConstRowMap Ja(jac_ptrs_[k], res.rows, b.size);
      const double* plus = plus_jacobian_.data() + b.plus_offset;
      if (b.manifold && b.size == 7 && b.tangent == 6 && res.rows == 2) {
        PoseTangentJacobian<2>(jac_ptrs_[k], plus, J);
      } else if (b.manifold && b.size == 7 && b.tangent == 6 && res.rows == 1) {
        PoseTangentJacobian<1>(jac_ptrs_[k], plus, J);
      } else if (b.manifold && b.size == 7 && b.tangent == 6 && res.rows == 15) {
        PoseTangentJacobian<15>(jac_ptrs_[k], plus, J);
      } else if (b.manifold) {
        Jt.noalias() = Ja * ConstRowMap(plus, b.size, b.tangent);
      } else {
        Jt = Ja;
      }
      if (!Jt.allFinite()) return false;
      if (alpha_sq_norm != 0.0) {
        for (int c = 0; c < b.tangent; ++c) {
          const double rtj = rv.dot(Jt.col(c));
          Jt.col(c) = sqrt_rho1 * (Jt.col(c) - alpha_sq_norm * rtj * rv);
        }
      } else if (res.loss) {
        Jt *= sqrt_rho1;
      }
      J += res.rows * b.tangent;
    }
    if (res.loss) rv *= residual_scaling;
  }
  for (PriorTerm& term : priors_) total += EvaluatePrior(&term, candidate, linearize);
  if (!std::isfinite(total)) return false;
  *cost = total;
  return true;
}

void StructuredProblem::BuildNormalEquations() {
  const int n = reduced_size_;
  ColMap H(H_.data(), n, n);
  VecMap g(g_.data(), n);
  H.setZero();
  g.setZero();
  std::fill(w_.begin(), w_.end(), 0.0);
  std::fill(h_ll_.begin(), h_ll_.end(), 0.0);
  std::fill(b_l_.begin(), b_l_.end(), 0.0);

  // Per landmark: h = J_l^T J_l, b = J_l^T r and W = J_l^T J_p over the blocks it couples to.
  std::vector<int>& link_col = link_scratch_;
  for (const Landmark& l : landmarks_) {
    for (int i = 0; i < l.num_links; ++i) {
      link_col[links_[l.first_link + i].block] = links_[l.first_link + i].col;
    }
    ColMap h(h_ll_.data() + l.h_offset, l.tangent, l.tangent);
    VecMap b(b_l_.data() + l.b_offset, l.tangent);
    RowMap W(w_.data() + l.w_offset, l.tangent, l.w_cols);
    for (int i = 0; i < l.num_residuals; ++i) {
      const Residual& res = residuals_[landmark_residuals_[l.first_residual + i]];
      const ConstVecMap r(r_.data() + res.r_offset, res.rows);
      const double* Jl = nullptr;
      const double* J = jac_.data() + res.jac_offset;
      for (int k = 0; k < res.count; ++k) {
        const Block& blk = blocks_[residual_blocks_[res.first + k]];
        if (blk.constant) continue;
        if (blk.landmark) Jl = J;
        J += res.rows * blk.tangent;
      }
      const ConstRowMap JL(Jl, res.rows, l.tangent);
      AddAtBRows(res.rows, Jl, l.tangent, Jl, l.tangent, h);
      b.noalias() += JL.transpose() * r;
      J = jac_.data() + res.jac_offset;
      for (int k = 0; k < res.count; ++k) {
        const int id = residual_blocks_[res.first + k];
        const Block& blk = blocks_[id];
        if (blk.constant) continue;
        if (!blk.landmark) {
          AddAtBRows(res.rows, Jl, l.tangent, J, blk.tangent,
                     W.middleCols(link_col[id], blk.tangent));
        }
        J += res.rows * blk.tangent;
      }
    }
    for (int i = 0; i < l.num_links; ++i) link_col[links_[l.first_link + i].block] = -1;
  }

  // J^T J (upper triangle by column offset) and J^T r over the free non-landmark blocks.
  for (const Residual& res : residuals_) {
    const ConstVecMap r(r_.data() + res.r_offset, res.rows);
    const double* Ja = jac_.data() + res.jac_offset;
    for (int a = 0; a < res.count; ++a) {
      const Block& ba = blocks_[residual_blocks_[res.first + a]];
      if (ba.constant) continue;
      if (!ba.landmark) {
        const ConstRowMap A(Ja, res.rows, ba.tangent);
        g.segment(ba.offset, ba.tangent).noalias() += A.transpose() * r;
        const double* Jc = jac_.data() + res.jac_offset;
        for (int c = 0; c < res.count; ++c) {
          const Block& bc = blocks_[residual_blocks_[res.first + c]];
          if (bc.constant) continue;
          if (!bc.landmark && bc.offset >= ba.offset) {
            AddAtBRows(res.rows, Ja, ba.tangent, Jc, bc.tangent,
                       H.block(ba.offset, bc.offset, ba.tangent, bc.tangent));
          }
          Jc += res.rows * bc.tangent;
        }
      }
      Ja += res.rows * ba.tangent;
    }
  }

  // Priors: J^T J = M^T S M and J^T r = M^T y per pair of blocks, M = diag(I, R) for poses.
  for (const PriorTerm& term : priors_) {
    const auto& kept = term.prior->kept_blocks();
    const Eigen::MatrixXd& S = term.prior->information();
    for (int a = 0; a < term.count; ++a) {
      const Block& ba = blocks_[residual_blocks_[term.first + a]];
      if (ba.constant) continue;
      const auto& ka = kept[a];
      if (ka.is_pose) {
        g.segment<3>(ba.offset) += term.y.segment<3>(ka.tangent_offset);
        g.segment<3>(ba.offset + 3) +=
            term.rot[a].transpose() * term.y.segment<3>(ka.tangent_offset + 3);
      } else {
        g.segment(ba.offset, ba.tangent) += term.y.segment(ka.tangent_offset, ka.tangent_size);
      }
      for (int c = 0; c < term.count; ++c) {
        const Block& bc = blocks_[residual_blocks_[term.first + c]];
        if (bc.constant || bc.offset < ba.offset) continue;
        const auto& kc = kept[c];
        auto Hac = H.block(ba.offset, bc.offset, ba.tangent, bc.tangent);
        const auto Sac =
            S.block(ka.tangent_offset, kc.tangent_offset, ka.tangent_size, kc.tangent_size);
        if (!ka.is_pose && !kc.is_pose) {
          Hac += Sac;
          continue;
        }
        block_scratch_ = Sac;
        if (ka.is_pose)
          block_scratch_.bottomRows<3>() = term.rot[a].transpose() * block_scratch_.bottomRows<3>();
        if (kc.is_pose) block_scratch_.rightCols<3>() = block_scratch_.rightCols<3>() * term.rot[c];
        Hac += block_scratch_;
      }
    }
  }
}

bool StructuredProblem::SolveDamped(double radius, const StructuredSolverOptions& options) {
  const int n = reduced_size_;
  const ColMap H(H_.data(), n, n);
  ColMap S(S_.data(), n, n);
  VecMap rhs(rhs_.data(), n);
  // Levenberg-Marquardt damping D = clamp(diag(J^T J)) / radius (Ceres' LM strategy).
  S.triangularView<Eigen::Upper>() = H;
  for (int i = 0; i < n; ++i) {
    S(i, i) += Clamp(H(i, i), options.min_lm_diagonal, options.max_lm_diagonal) / radius;
  }
  rhs = -ConstVecMap(g_.data(), n);

  // Eliminate each landmark: S -= W^T (h + D)^-1 W, rhs += W^T (h + D)^-1 b (upper blocks).
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLandmarkTangent,
                              kMaxLandmarkTangent>;
  for (const Landmark& l : landmarks_) {
    Small hd = ColMap(h_ll_.data() + l.h_offset, l.tangent, l.tangent);
    for (int i = 0; i < l.tangent; ++i) {
      diag_l_[l.b_offset + i] =
          Clamp(hd(i, i), options.min_lm_diagonal, options.max_lm_diagonal) / radius;
      hd(i, i) += diag_l_[l.b_offset + i];
    }
    const Eigen::LLT<Small> llt(hd);
    if (llt.info() != Eigen::Success) return false;
    const RowMap W(w_.data() + l.w_offset, l.tangent, l.w_cols);
    RowMap M(m_.data() + l.w_offset, l.tangent, l.w_cols);
    // A landmark coupled to no free state (all its other blocks constant) has an empty W, whose
    // buffer may be null: Eigen's solve must not touch it.
    if (l.w_cols > 0) M = llt.solve(W);
    VecMap hb(hb_l_.data() + l.b_offset, l.tangent);
    hb = llt.solve(ConstVecMap(b_l_.data() + l.b_offset, l.tangent));
    for (int i = 0; i < l.num_links; ++i) {
      const Link& li = links_[l.first_link + i];
      const Block& bi = blocks_[li.block];
      const auto Wi = W.middleCols(li.col, bi.tangent);
      rhs.segment(bi.offset, bi.tangent).noalias() += Wi.transpose() * hb;
      for (int j = 0; j < l.num_links; ++j) {
        const Link& lj = links_[l.first_link + j];
        const Block& bj = blocks_[lj.block];
        if (bj.offset < bi.offset) continue;
        if (l.tangent == 1 && bi.tangent == 6 && bj.tangent == 6) {
          using Row6 = Eigen::Matrix<double, 1, 6>;
          S.block<6, 6>(bi.offset, bj.offset).noalias() -=
              Eigen::Map<const Row6>(w_.data() + l.w_offset + li.col).transpose() *
              Eigen::Map<const Row6>(m_.data() + l.w_offset + lj.col);
        } else {
          S.block(bi.offset, bj.offset, bi.tangent, bj.tangent).noalias() -=
              Wi.transpose() * M.middleCols(lj.col, bj.tangent);
        }
      }
    }
  }

  VecMap dx(step_.data(), n);
  if (n > 0) {
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>, Eigen::Upper> llt(S);
    if (llt.info() != Eigen::Success) return false;
    dx = llt.solve(rhs);
    if (!dx.allFinite()) return false;
  }
  // Back-substitution: dl = -(h + D)^-1 (b + W dx) = -hb - M dx.
  for (const Landmark& l : landmarks_) {
    VecMap dl(step_l_.data() + l.b_offset, l.tangent);
    dl = -ConstVecMap(hb_l_.data() + l.b_offset, l.tangent);
    const RowMap M(m_.data() + l.w_offset, l.tangent, l.w_cols);
    for (int i = 0; i < l.num_links; ++i) {
      const Link& li = links_[l.first_link + i];
      const Block& bi = blocks_[li.block];
      dl.noalias() -= M.middleCols(li.col, bi.tangent) * dx.segment(bi.offset, bi.tangent);
    }
  }

  return true;
}

double StructuredProblem::ModelDecrease(const double* d, const double* d_l, double* jd_sq) {
  // Decrease of the linear model, -(J d) . (r + J d / 2), as Ceres computes it, and |J d|^2.
  double decrease = 0.0;
  double sq = 0.0;
  for (const Residual& res : residuals_) {
    VecMap model(model_.data() + res.r_offset, res.rows);
    model.setZero();
    const double* J = jac_.data() + res.jac_offset;
    for (int k = 0; k < res.count; ++k) {
      const Block& b = blocks_[residual_blocks_[res.first + k]];
      if (b.constant) continue;
      const double* db = b.landmark ? d_l + landmarks_[b.offset].b_offset : d + b.offset;
      model.noalias() += ConstRowMap(J, res.rows, b.tangent) * ConstVecMap(db, b.tangent);
      J += res.rows * b.tangent;
    }
    const ConstVecMap r(r_.data() + res.r_offset, res.rows);
    decrease -= model.dot(r + 0.5 * model);
    sq += model.squaredNorm();
  }
  for (const PriorTerm& term : priors_) {
    // u = M step over the prior's blocks (zero for constant ones): -(u.y + u^T S u / 2).
    const auto& kept = term.prior->kept_blocks();
    prior_u_.setZero(term.prior->tangent_size());
    for (int k = 0; k < term.count; ++k) {
      const Block& b = blocks_[residual_blocks_[term.first + k]];
      if (b.constant || !b.used) continue;
      auto u = prior_u_.segment(kept[k].tangent_offset, kept[k].tangent_size);
      u = ConstVecMap(d + b.offset, b.tangent);
      if (kept[k].is_pose) u.tail<3>() = term.rot[k] * u.tail<3>().eval();
    }
    const double usu = prior_u_.dot(term.prior->information() * prior_u_);
    decrease -= prior_u_.dot(term.y) + 0.5 * usu;
    sq += usu;
  }
  if (jd_sq) *jd_sq = sq;
  return decrease;
}

void StructuredProblem::PrepareDogleg(const StructuredSolverOptions& options) {
  // Scaling D = sqrt(clamp(diag(J^T J))) (Ceres' DoglegStrategy); the trust region bounds
  // |D step|. Cauchy point: y_c = -alpha g_y in the scaled space, g_y = g / D,
  // alpha = |g_y|^2 / |J D^-1 g_y|^2.
  const int n = reduced_size_;
  const ColMap H(H_.data(), n, n);
  scale_.resize(static_cast<std::size_t>(n));
  scale_l_.resize(step_l_.size());
  cauchy_.resize(static_cast<std::size_t>(n));
  cauchy_l_.resize(step_l_.size());
  double g_sq = 0.0;
  for (int i = 0; i < n; ++i) {
    scale_[i] = std::sqrt(Clamp(H(i, i), options.min_lm_diagonal, options.max_lm_diagonal));
    const double gy = g_[i] / scale_[i];
    g_sq += gy * gy;
    cauchy_[i] = gy / scale_[i];  // D^-1 g_y, the unscaled direction
  }
  for (const Landmark& l : landmarks_) {
    for (int i = 0; i < l.tangent; ++i) {
      const int k = l.b_offset + i;
      scale_l_[k] = std::sqrt(Clamp(h_ll_[l.h_offset + i * (l.tangent + 1)],
                                    options.min_lm_diagonal, options.max_lm_diagonal));
      const double gy = b_l_[k] / scale_l_[k];
      g_sq += gy * gy;
      cauchy_l_[k] = gy / scale_l_[k];
    }
  }
  double jg_sq = 0.0;
  ModelDecrease(cauchy_.data(), cauchy_l_.data(), &jg_sq);
  gradient_norm_ = std::sqrt(g_sq);
  alpha_ = jg_sq > 0.0 ? g_sq / jg_sq : 0.0;
}

double StructuredProblem::ScaledNorm(const double* d, const double* d_l) const {
  double sq = 0.0;
  for (int i = 0; i < reduced_size_; ++i) sq += std::pow(scale_[i] * d[i], 2);
  for (std::size_t i = 0; i < scale_l_.size(); ++i) sq += std::pow(scale_l_[i] * d_l[i], 2);
  return std::sqrt(sq);
}

double StructuredProblem::DoglegStep(double radius) {
  // Ceres' traditional dogleg in the scaled space: the Gauss-Newton step if it fits, else the
  // Cauchy point scaled to the boundary, else the point of the segment between them on it.
  const double gn_norm = ScaledNorm(gn_step_.data(), gn_step_l_.data());
  const auto combine = [this](double a, double b) {  // step = a * (D^-1 g_y) + b * gn
    for (std::size_t i = 0; i < step_.size(); ++i) step_[i] = a * cauchy_[i] + b * gn_step_[i];
    for (std::size_t i = 0; i < step_l_.size(); ++i) {
      step_l_[i] = a * cauchy_l_[i] + b * gn_step_l_[i];
    }
  };
  if (gn_norm <= radius) {
    combine(0.0, 1.0);
    return gn_norm;
  }
  if (gradient_norm_ * alpha_ >= radius) {
    combine(-radius / gradient_norm_, 0.0);
    return radius;
  }
  // a = -alpha g_y, b = y_gn; g_y . y_gn = (D^-1 g_y) . (D^2 gn) = sum cauchy * D^2 * gn.
  double g_dot_gn = 0.0;
  for (std::size_t i = 0; i < gn_step_.size(); ++i) {
    g_dot_gn += cauchy_[i] * scale_[i] * scale_[i] * gn_step_[i];
  }
  for (std::size_t i = 0; i < gn_step_l_.size(); ++i) {
    g_dot_gn += cauchy_l_[i] * scale_l_[i] * scale_l_[i] * gn_step_l_[i];
  }
  const double b_dot_a = -alpha_ * g_dot_gn;
  const double a_sq = std::pow(alpha_ * gradient_norm_, 2);
  const double b_minus_a_sq = a_sq - 2.0 * b_dot_a + gn_norm * gn_norm;
  const double c = b_dot_a - a_sq;
  const double d = std::sqrt(c * c + b_minus_a_sq * (radius * radius - a_sq));
  const double beta = c <= 0.0 ? (d - c) / b_minus_a_sq : (radius * radius - a_sq) / (d + c);
  combine(-alpha_ * (1.0 - beta), beta);
  return radius;
}

double StructuredProblem::ComputeCandidate() {
  double sq = 0.0;
  for (const Block& b : blocks_) {
    if (b.constant || !b.used) continue;
    const double* d =
        b.landmark ? step_l_.data() + landmarks_[b.offset].b_offset : step_.data() + b.offset;
    double* out = candidate_.data() + b.value_offset;
    if (b.manifold) {
      b.manifold->Plus(b.x, d, out);
    } else {
      for (int i = 0; i < b.size; ++i) out[i] = b.x[i] + d[i];
    }
  }
  for (const Bound& bound : bounds_) {
    const Block& b = blocks_[bound.block];
    if (b.constant || !b.used) continue;
    double& v = candidate_[b.value_offset + bound.index];
    v = Clamp(v, bound.lower, bound.upper);
  }
  for (const Block& b : blocks_) {
    if (b.constant || !b.used) continue;
    for (int i = 0; i < b.size; ++i) {
      const double d = candidate_[b.value_offset + i] - b.x[i];
      sq += d * d;
    }
  }
  return std::sqrt(sq);
}

void StructuredProblem::AcceptCandidate() {
  for (const Block& b : blocks_) {
    if (b.constant || !b.used) continue;
    std::copy(candidate_.begin() + b.value_offset, candidate_.begin() + b.value_offset + b.size,
              b.x);
  }
}

double StructuredProblem::FreeParameterNorm() const {
  double sq = 0.0;
  for (const Block& b : blocks_) {
    if (b.constant || !b.used) continue;
    for (int i = 0; i < b.size; ++i) sq += b.x[i] * b.x[i];
  }
  return std::sqrt(sq);
}

double StructuredProblem::GradientMaxNorm() const {
  double m = 0.0;
  for (const double v : g_) m = std::max(m, std::abs(v));
  for (const double v : b_l_) m = std::max(m, std::abs(v));
  return m;
}

void StructuredProblem::AddPrior(const MarginalizationPrior* prior,
                                 const std::vector<double*>& blocks) {
  const auto& kept = prior->kept_blocks();
  if (kept.size() != blocks.size()) {
    throw Error("StructuredProblem: a prior on " + std::to_string(kept.size()) +
                " blocks was given " + std::to_string(blocks.size()));
  }
  PriorTerm term;
  term.prior = prior;
  term.first = static_cast<int>(residual_blocks_.size());
  term.count = static_cast<int>(blocks.size());
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const auto it = index_.find(blocks[k]);
    if (it == index_.end()) throw Error("StructuredProblem: prior uses an unknown block");
    if (blocks_[it->second].size != kept[k].ambient_size) {
      throw Error("StructuredProblem: block size differs from the prior's");
    }
    residual_blocks_.push_back(it->second);
  }
  priors_.push_back(std::move(term));
}

double StructuredProblem::EvaluatePrior(PriorTerm* term, bool candidate, bool linearize) {
  const MarginalizationPrior& p = *term->prior;
  prior_params_.resize(static_cast<std::size_t>(term->count));
  for (int k = 0; k < term->count; ++k) {
    const Block& b = blocks_[residual_blocks_[term->first + k]];
    prior_params_[k] = candidate ? candidate_.data() + b.value_offset : b.x;
  }
  p.Linearize(prior_params_.data(), &prior_dx_, &prior_rot_);
  const Eigen::VectorXd& g = p.gradient();
  const Eigen::MatrixXd& S = p.information();
  prior_u_.noalias() = S * prior_dx_;
  const double cost = p.cost0() + g.dot(prior_dx_) + 0.5 * prior_dx_.dot(prior_u_);
  if (linearize) {
    term->y = g + prior_u_;
    term->rot = prior_rot_;
  }
  return cost;
}

StructuredSolverSummary StructuredProblem::Solve(const StructuredSolverOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  StructuredSolverSummary summary;
  std::string error;
  if (!Prepare(&error)) throw Error("StructuredProblem: " + error);
  double cost = 0.0;
  if (!Evaluate(false, true, &cost)) {
    summary.message = "the residuals could not be evaluated at the initial point";
    summary.total_time_s = elapsed();
    return summary;
  }
  summary.usable = true;
  summary.initial_cost = cost;
  BuildNormalEquations();

  // Ceres' trust-region loop (TrustRegionMinimizer): an accepted step re-linearizes; a rejected
  // one shrinks the trust region. Levenberg-Marquardt re-solves the damped system for every
  // step; dogleg solves the (nearly undamped) Gauss-Newton system once per linearization and
  // only re-combines it with the Cauchy point after a rejection.
  const bool dogleg = options.strategy == StructuredSolverOptions::Strategy::kDogleg;
  double radius = options.initial_trust_region_radius;
  double decrease_factor = 2.0;  // LM
  double mu = kMinDoglegMu;      // dogleg: damping of the Gauss-Newton system
  bool need_gn = true;
  bool gn_valid = false;
  summary.message = "iteration limit";
  if (GradientMaxNorm() <= options.gradient_tolerance) {
    summary.converged = true;
    summary.message = "gradient tolerance";
  }
  while (!summary.converged && summary.iterations < options.max_iterations) {
    if (options.max_time_s > 0.0 && elapsed() >= options.max_time_s) {
      summary.message = "time limit";
      break;
    }
    ++summary.iterations;
    bool success = false;
    bool step_valid = false;
    double step_norm_scaled = 0.0;
    if (dogleg) {
      if (need_gn) {
        // A system that is not positive definite is damped tenfold more, up to mu = 1.
        PrepareDogleg(options);
        gn_valid = SolveDamped(1.0 / mu, options);
        while (!gn_valid && mu < kMaxDoglegMu) {
          ++summary.linear_solver_failures;
          mu *= 10.0;
          gn_valid = SolveDamped(1.0 / mu, options);
        }
        if (!gn_valid) ++summary.linear_solver_failures;
        gn_step_ = step_;
        gn_step_l_ = step_l_;
        need_gn = !gn_valid;
      }
      step_valid = gn_valid;
      if (step_valid) step_norm_scaled = DoglegStep(radius);
    } else {
      step_valid = SolveDamped(radius, options);
      if (!step_valid) ++summary.linear_solver_failures;
    }
    const double model_decrease =
        step_valid ? ModelDecrease(step_.data(), step_l_.data(), nullptr) : 0.0;
    if (step_valid && model_decrease > 0.0) {
      const double step_norm = ComputeCandidate();
      const double x_norm = FreeParameterNorm();
      if (step_norm <= options.parameter_tolerance * (x_norm + options.parameter_tolerance)) {
        summary.converged = true;
        summary.message = "parameter tolerance";
        break;
      }
      double candidate_cost = 0.0;
      if (Evaluate(true, false, &candidate_cost)) {
        const double cost_change = cost - candidate_cost;
        if (std::abs(cost_change) <= options.function_tolerance * cost) {
          summary.converged = true;
          summary.message = "function tolerance";
          break;
        }
        const double quality = cost_change / model_decrease;
        success = quality > options.min_relative_decrease;
        if (success) {
          AcceptCandidate();
          ++summary.successful_steps;
          if (dogleg) {
            if (quality > 0.75) radius = std::max(radius, 3.0 * step_norm_scaled);
            radius = std::min(radius, options.max_trust_region_radius);
            mu = std::max(kMinDoglegMu, mu / 5.0);
            need_gn = true;
          } else {
            radius = std::min(options.max_trust_region_radius,
                              radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * quality - 1.0, 3)));
            decrease_factor = 2.0;
          }
          if (!Evaluate(false, true, &cost)) {
            summary.message = "the residuals could not be evaluated at an accepted point";
            break;
          }
          BuildNormalEquations();
          if (GradientMaxNorm() <= options.gradient_tolerance) {
            summary.converged = true;
            summary.message = "gradient tolerance";
          }
        }
      }
    }
    if (!success) {
      if (dogleg) {
        radius *= 0.5;
      } else {
        radius /= decrease_factor;
        decrease_factor *= 2.0;
      }
      if (radius < options.min_trust_region_radius) {
        summary.converged = true;
        summary.message = "trust region radius below its minimum";
      }
    }
  }
  summary.final_cost = cost;
  summary.total_time_s = elapsed();
  return summary;
}

}  // namespace vinsm::backend
