#include "vinsm/backend/initialization.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"

namespace vinsm::backend {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using GravityParam = Eigen::Matrix<double, 3, Eigen::Dynamic>;

// Smallest reciprocal condition number accepted for the alignment normal equations.
constexpr double kMinRcond = 1e-12;

// The visual scale is only checked when its standard deviation is below this fraction of
// AlignmentOptions::max_scale_error: with noisy poses the noise in the translations biases the
// least-squares scale towards zero (errors in variables), a bias negligible only then.
constexpr double kScaleSigmaFraction = 0.1;
// ... and when the camera moved at least this far (m, summed over the intervals): the
// translations of a camera at rest are pixel noise, which the fit treats as exact data, so
// their scale looks well determined while it is arbitrary.
constexpr double kMinScalePathM = 0.2;

// Why an unconstrained gravity estimate is rejected ("" if its norm is plausible).
std::string GravityNormFailure(const Vector3d& g, double magnitude,
                               const AlignmentOptions& options) {
  if (std::abs(g.norm() - magnitude) / magnitude <= options.max_gravity_norm_error) return "";
  std::ostringstream msg;
  msg << "unconstrained gravity estimate has norm " << g.norm() << " m/s^2, expected " << magnitude
      << " within " << 100.0 * options.max_gravity_norm_error
      << "% (inconsistent visual scale, poses or IMU data)";
  return msg.str();
}

// Known parts of the two equation blocks of one interval, in frame r:
//   v_k T + 0.5 g T^2 = s dp_vis + dp_known - R_k dp_k,   v_k+1 - v_k - g T = R_k dv_k
// with s the scale of the visual translation dp_vis (1 for metric vision) and dp_known the
// scale-free part of the body translation (the lever arm of a monocular camera, else 0).
struct IntervalData {
  double T = 0.0;
  Vector3d dp_vis = Vector3d::Zero();
  Vector3d dp_known = Vector3d::Zero();
  Vector3d R_dp = Vector3d::Zero();
  Vector3d R_dv = Vector3d::Zero();
};

// Normal equations H x = b of all interval equations with gravity g = g0 + G w (G = I: free
// gravity, G with no columns: gravity fixed at g0) and, if with_scale, the visual scale s as
// the last unknown (else s = 1). Unknowns [v_0 .. v_n-1, w, (s)]. c = sum of squared right-hand
// sides, so the residual sum of squares at the solution is c - b^T x.
struct NormalEquations {
  Eigen::MatrixXd H;
  Eigen::VectorXd b;
  double c = 0.0;
};

NormalEquations BuildNormalEquations(const std::vector<IntervalData>& intervals, const Vector3d& g0,
                                     const GravityParam& G, bool with_scale) {
  const Eigen::Index n_v = 3 * static_cast<Eigen::Index>(intervals.size() + 1);
  const Eigen::Index m_g = G.cols();
  const Eigen::Index m = m_g + (with_scale ? 1 : 0);
  NormalEquations ne;
  ne.H = Eigen::MatrixXd::Zero(n_v + m, n_v + m);
  ne.b = Eigen::VectorXd::Zero(n_v + m);
  // Columns of A: v_k, v_k+1 (contiguous in x), then the m global unknowns.
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(6, 6 + m);
  A.block<3, 3>(3, 0) = -Matrix3d::Identity();
  A.block<3, 3>(3, 3).setIdentity();
  Eigen::Matrix<double, 6, 1> r;
  Eigen::MatrixXd AtA(6 + m, 6 + m);
  Eigen::VectorXd Atr(6 + m);
  for (std::size_t k = 0; k < intervals.size(); ++k) {
    const IntervalData& d = intervals[k];
    A.block<3, 3>(0, 0) = d.T * Matrix3d::Identity();
    A.block(0, 6, 3, m_g) = 0.5 * d.T * d.T * G;
    A.block(3, 6, 3, m_g) = -d.T * G;
    if (with_scale) A.block<3, 1>(0, 6 + m_g) = -d.dp_vis;
    r.head<3>() =
        (with_scale ? Vector3d::Zero() : d.dp_vis) + d.dp_known - d.R_dp - 0.5 * d.T * d.T * g0;
    r.tail<3>() = d.R_dv + d.T * g0;
    AtA.noalias() = A.transpose() * A;
    Atr.noalias() = A.transpose() * r;
    const Eigen::Index iv = 3 * static_cast<Eigen::Index>(k);
    ne.H.block<6, 6>(iv, iv) += AtA.topLeftCorner<6, 6>();
    ne.H.block(iv, n_v, 6, m) += AtA.topRightCorner(6, m);
    ne.H.block(n_v, iv, m, 6) += AtA.bottomLeftCorner(m, 6);
    ne.H.bottomRightCorner(m, m) += AtA.bottomRightCorner(m, m);
    ne.b.segment<6>(iv) += Atr.head<6>();
    ne.b.tail(m) += Atr.tail(m);
    ne.c += r.squaredNorm();
  }
  return ne;
}

// Solves the normal equations; false if they are singular or ill-conditioned.
bool Solve(const NormalEquations& ne, Eigen::LDLT<Eigen::MatrixXd>* ldlt, Eigen::VectorXd* x) {
  ldlt->compute(ne.H);
  if (ldlt->info() != Eigen::Success || !(ldlt->rcond() > kMinRcond)) return false;
  *x = ldlt->solve(ne.b);
  return x->allFinite();
}

// Least-squares scale s of the visual translations (all other unknowns eliminated by the Schur
// complement) and its standard deviation from the residual; sigma is infinite when s is
// unobservable (no acceleration, e.g. at rest, or no redundancy).
struct ScaleEstimate {
  double scale = 1.0;
  double sigma = std::numeric_limits<double>::infinity();
};

ScaleEstimate EstimateVisualScale(const std::vector<IntervalData>& intervals) {
  ScaleEstimate out;
  const NormalEquations ne =
      BuildNormalEquations(intervals, Vector3d::Zero(), Matrix3d::Identity(), true);
  const Eigen::Index n = ne.b.size() - 1;
  const Eigen::Index dof = 6 * static_cast<Eigen::Index>(intervals.size()) - (n + 1);
  const double h_ss = ne.H(n, n);
  if (dof <= 0 || !(h_ss > 0.0)) return out;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(ne.H.topLeftCorner(n, n));
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > kMinRcond)) return out;
  const Eigen::VectorXd h = ne.H.col(n).head(n);
  const Eigen::VectorXd Hinv_h = ldlt.solve(h);
  const Eigen::VectorXd Hinv_b = ldlt.solve(ne.b.head(n));
  const double info = h_ss - h.dot(Hinv_h);
  if (!(info > kMinRcond * h_ss)) return out;
  const double s = (ne.b(n) - h.dot(Hinv_b)) / info;
  // At the optimum the residual sum of squares is c - b^T x.
  const double rss = ne.c - ne.b.head(n).dot(Hinv_b - s * Hinv_h) - ne.b(n) * s;
  out.scale = s;
  out.sigma = std::sqrt(std::max(0.0, rss) / static_cast<double>(dof) / info);
  return out;
}

AlignmentResult Fail(AlignmentResult result, const std::string& why) {
  result.ok = false;
  result.failure = "VisualInertialAlignment: " + why;
  return result;
}

ScaledAlignmentResult Fail(ScaledAlignmentResult result, const std::string& why) {
  result.ok = false;
  result.failure = "ScaledVisualInertialAlignment: " + why;
  return result;
}

// Solves the normal equations after Jacobi equilibration D H D y = D b, x = D y with
// D = diag(H)^-1/2: the scale column's size depends on the arbitrary unit of the visual
// translations, which this makes irrelevant to the conditioning test.
bool SolveEquilibrated(const NormalEquations& ne, Eigen::VectorXd* x) {
  const Eigen::VectorXd diag = ne.H.diagonal();
  if (!(diag.array() > 0.0).all()) return false;
  const Eigen::VectorXd D = diag.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd H = D.asDiagonal() * ne.H * D.asDiagonal();
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(H);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > kMinRcond)) return false;
  *x = D.asDiagonal() * ldlt.solve(D.asDiagonal() * ne.b);
  return x->allFinite();
}

// Orthonormal basis (3 x 2) of the plane perpendicular to g.
GravityParam TangentBasis(const Vector3d& g) {
  const Vector3d n = g.normalized();
  const Vector3d seed = std::abs(n.z()) < 0.9 ? Vector3d::UnitZ() : Vector3d::UnitX();
  GravityParam B(3, 2);
  B.col(0) = (seed - n * n.dot(seed)).normalized();
  B.col(1) = n.cross(B.col(0));
  return B;
}

}  // namespace

// Residual r_k(bg) = Log(dq_k(bg)^-1 q_vis_k) with dq_k(bg) = dq_k Exp(J_k (bg - bg_lin_k)).
// For bg + delta: dq_k^-1 becomes Exp(-Jr(phi_k) J_k delta) dq_k^-1, and
// Log(Exp(a) Exp(r)) = r + Jl^-1(r) a, so dr/d delta = -Jl^-1(r) Jr(phi_k) J_k with
// Jl^-1(r) = Jr^-1(-r).
Eigen::Vector3d SolveGyroBias(const std::vector<AlignmentFrame>& frames) {
  constexpr int kIterations = 3;
  Vector3d bg = Vector3d::Zero();
  for (const AlignmentFrame& f : frames) {
    if (f.to_next != nullptr) {
      bg = f.to_next->LinearizedBg();
      break;
    }
  }
  for (int iter = 0; iter < kIterations; ++iter) {
    Matrix3d H = Matrix3d::Zero();
    Vector3d b = Vector3d::Zero();
    int used = 0;
    for (std::size_t k = 0; k + 1 < frames.size(); ++k) {
      const Preintegration* pre = frames[k].to_next;
      if (pre == nullptr) continue;
      const Matrix3d J = pre->Jacobian().block<3, 3>(Preintegration::kR, Preintegration::kBg);
      const Vector3d phi = J * (bg - pre->LinearizedBg());
      const Eigen::Quaterniond q_vis =
          frames[k].q_r_b.normalized().conjugate() * frames[k + 1].q_r_b.normalized();
      const Vector3d r = LogSO3(pre->CorrectedDeltaQ(bg).conjugate() * q_vis);
      const Matrix3d A = -RightJacobianInvSO3(-r) * RightJacobianSO3(phi) * J;
      H += A.transpose() * A;
      b += A.transpose() * r;
      ++used;
    }
    if (used == 0) break;
    const Eigen::LDLT<Matrix3d> ldlt(H);
    if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > kMinRcond)) break;
    bg -= ldlt.solve(b);
  }
  return bg;
}

AlignmentResult VisualInertialAlignment(const std::vector<AlignmentFrame>& frames,
                                        const Eigen::Vector3d& bg,
                                        const AlignmentOptions& options) {
  AlignmentResult result;
  result.bg = bg;
  const double magnitude = options.gravity_magnitude;
  if (!(magnitude > 0.0) || !std::isfinite(magnitude)) {
    return Fail(result, "gravity magnitude " + std::to_string(magnitude) +
                            " m/s^2: expected a positive value");
  }
  // 6 (n-1) equations for 3 n + 3 unknowns: three frames are the minimum.
  if (frames.size() < 3) {
    return Fail(result, "needs at least 3 frames, got " + std::to_string(frames.size()));
  }
  std::vector<IntervalData> intervals(frames.size() - 1);
  for (std::size_t k = 0; k + 1 < frames.size(); ++k) {
    const Preintegration* pre = frames[k].to_next;
    if (pre == nullptr) {
      return Fail(result, "frame " + std::to_string(k) + " has no preintegration to frame " +
                              std::to_string(k + 1));
    }
    IntervalData& d = intervals[k];
    d.T = pre->SumDt();
    if (!(d.T > 0.0)) {
      return Fail(result, "preintegration of frame " + std::to_string(k) + " spans " +
                              std::to_string(d.T) + " s: expected a positive duration");
    }
    const Matrix3d R_k = frames[k].q_r_b.normalized().toRotationMatrix();
    const Vector3d& ba = pre->LinearizedBa();
    d.dp_vis = frames[k + 1].p_r_b - frames[k].p_r_b;
    d.R_dp = R_k * pre->CorrectedDeltaP(ba, bg);
    d.R_dv = R_k * pre->CorrectedDeltaV(ba, bg);
  }

  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  Eigen::VectorXd x;
  if (!Solve(BuildNormalEquations(intervals, Vector3d::Zero(), Matrix3d::Identity(), false), &ldlt,
             &x)) {
    return Fail(result, "degenerate linear system for velocities and gravity");
  }
  Vector3d g = x.tail<3>();
  if (const std::string why = GravityNormFailure(g, magnitude, options); !why.empty()) {
    return Fail(result, why);
  }
  g *= magnitude / g.norm();

  // A wrong visual scale is mostly absorbed by the velocities, not by |g|: check it directly
  // where it is well determined.
  double path = 0.0;
  for (const IntervalData& d : intervals) path += d.dp_vis.norm();
  const ScaleEstimate scale = EstimateVisualScale(intervals);
  if (path >= kMinScalePathM && scale.sigma < kScaleSigmaFraction * options.max_scale_error &&
      std::abs(scale.scale - 1.0) > options.max_scale_error) {
    std::ostringstream msg;
    msg << "the IMU needs the visual translations scaled by " << scale.scale << " (sigma "
        << scale.sigma << "), expected 1 within " << 100.0 * options.max_scale_error
        << "% (wrong visual scale or calibration)";
    return Fail(result, msg.str());
  }

  // No tangent-space refinement of g is needed: every unknown enters the equations through a
  // scalar times I_3, so the Schur complement of the velocities is c I_3 and the least-squares
  // cost is c |g - g_free|^2 + const, minimised on the sphere by the normalized g_free. Only
  // the velocities change with the normalization.
  if (!Solve(BuildNormalEquations(intervals, g, GravityParam(3, 0), false), &ldlt, &x)) {
    return Fail(result, "degenerate system for the velocities");
  }

  result.v_r.resize(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    result.v_r[k] = x.segment<3>(3 * static_cast<Eigen::Index>(k));
  }
  result.g_r = g;
  result.ok = true;
  return result;
}

ScaledAlignmentResult ScaledVisualInertialAlignment(const std::vector<Pose3>& T_c0_c,
                                                    const Pose3& T_b_c,
                                                    const std::vector<const Preintegration*>& pre,
                                                    const Eigen::Vector3d& bg,
                                                    const AlignmentOptions& options) {
  constexpr int kRefineIterations = 4;
  ScaledAlignmentResult result;
  result.bg = bg;
  const double magnitude = options.gravity_magnitude;
  if (!(magnitude > 0.0) || !std::isfinite(magnitude)) {
    return Fail(result, "gravity magnitude " + std::to_string(magnitude) +
                            " m/s^2: expected a positive value");
  }
  // 6 (n-1) equations for 3 n + 4 unknowns: four frames are the minimum.
  const std::size_t n = T_c0_c.size();
  if (n < 4) return Fail(result, "needs at least 4 frames, got " + std::to_string(n));
  if (pre.size() != n - 1) {
    return Fail(result, "got " + std::to_string(pre.size()) + " preintegrations for " +
                            std::to_string(n) + " frames, expected " + std::to_string(n - 1));
  }
  const Eigen::Quaterniond q_b_c = T_b_c.q.normalized();
  const Matrix3d R_b_c = q_b_c.toRotationMatrix();
  // p_r_bk = s a_k + c_k with a_k = R_b_c p_c0_ck and c_k = p_b_c - R_r_bk p_b_c.
  auto a = [&](std::size_t k) -> Vector3d { return R_b_c * T_c0_c[k].p; };
  auto R_r_b = [&](std::size_t k) -> Matrix3d {
    return (q_b_c * T_c0_c[k].q * q_b_c.conjugate()).normalized().toRotationMatrix();
  };
  std::vector<IntervalData> intervals(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    if (pre[k] == nullptr) {
      return Fail(result, "frame " + std::to_string(k) + " has no preintegration to frame " +
                              std::to_string(k + 1));
    }
    IntervalData& d = intervals[k];
    d.T = pre[k]->SumDt();
    if (!(d.T > 0.0)) {
      return Fail(result, "preintegration of frame " + std::to_string(k) + " spans " +
                              std::to_string(d.T) + " s: expected a positive duration");
    }
    const Matrix3d R_k = R_r_b(k);
    const Vector3d& ba = pre[k]->LinearizedBa();
    d.dp_vis = a(k + 1) - a(k);
    d.dp_known = (R_k - R_r_b(k + 1)) * T_b_c.p;
    d.R_dp = R_k * pre[k]->CorrectedDeltaP(ba, bg);
    d.R_dv = R_k * pre[k]->CorrectedDeltaV(ba, bg);
  }
  const Eigen::Index n_v = 3 * static_cast<Eigen::Index>(n);

  Eigen::VectorXd x;
  if (!SolveEquilibrated(
          BuildNormalEquations(intervals, Vector3d::Zero(), Matrix3d::Identity(), true), &x)) {
    return Fail(result, "degenerate linear system for velocities, gravity and scale");
  }
  Vector3d g = x.segment<3>(n_v);
  double s = x(n_v + 3);
  if (!(s > 0.0)) {
    return Fail(result, "unconstrained scale estimate " + std::to_string(s) +
                            ": expected a positive value (too little motion or wrong poses)");
  }
  if (const std::string why = GravityNormFailure(g, magnitude, options); !why.empty()) {
    return Fail(result, why);
  }

  // Gauss-Newton on the sphere: the scale couples the position rows, so unlike the metric case
  // the cost is not isotropic in g and the normalized free estimate is not the optimum.
  g *= magnitude / g.norm();
  for (int iter = 0; iter < kRefineIterations; ++iter) {
    const GravityParam B = TangentBasis(g);
    if (!SolveEquilibrated(BuildNormalEquations(intervals, g, B, true), &x)) {
      return Fail(result, "degenerate system in the gravity refinement");
    }
    const Vector3d g_new = g + B * x.segment<2>(n_v);
    g = magnitude * g_new.normalized();
  }
  if (!SolveEquilibrated(BuildNormalEquations(intervals, g, GravityParam(3, 0), true), &x)) {
    return Fail(result, "degenerate system for the velocities and scale");
  }
  s = x(n_v);
  if (!(s > 0.0)) {
    return Fail(result, "scale estimate " + std::to_string(s) +
                            " after gravity refinement: expected a positive value");
  }
  result.v_r.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    result.v_r[k] = x.segment<3>(3 * static_cast<Eigen::Index>(k));
  }
  result.scale = s;
  result.g_r = g;
  result.ok = true;
  return result;
}

Eigen::Quaterniond GravityAlignedRotation(const Eigen::Vector3d& g_r) {
  if (!g_r.allFinite() || !(g_r.norm() > 0.0)) {
    std::ostringstream msg;
    msg << "GravityAlignedRotation: gravity (" << g_r.transpose()
        << ") has no direction: expected a finite non-zero vector";
    throw Error(msg.str());
  }
  const Eigen::Quaterniond q_min =
      Eigen::Quaterniond::FromTwoVectors(g_r, Vector3d(0.0, 0.0, -1.0));
  const Matrix3d R = q_min.toRotationMatrix();
  // R = Rz(yaw) Ry(pitch) Rx(roll); rotating about world z keeps g_w and removes the yaw.
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return (Eigen::AngleAxisd(-yaw, Vector3d::UnitZ()) * q_min).normalized();
}

}  // namespace vinsm::backend
