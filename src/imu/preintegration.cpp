#include "vinsm/imu/preintegration.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "vinsm/core/error.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"

namespace vinsm {

namespace {

using Matrix3d = Eigen::Matrix3d;
using Vector3d = Eigen::Vector3d;

// The preintegration's form of InterpolateImu.
Preintegration::Sample InterpolateSample(const ImuSample& s0, const ImuSample& s1,
                                         std::int64_t t_ns) {
  const ImuSample at = InterpolateImu(s0, s1, t_ns);
  Preintegration::Sample out;
  out.acc = at.accel;
  out.gyro = at.gyro;
  return out;
}

}  // namespace

Preintegration::Preintegration(const Vector3d& acc0, const Vector3d& gyro0, const Vector3d& ba,
                               const Vector3d& bg, const ImuNoise& noise, const Vector3d& gravity_w)
    : ba_(ba), bg_(bg), noise_(noise), gravity_w_(gravity_w) {
  Sample first;
  first.acc = acc0;
  first.gyro = gyro0;
  samples_.push_back(first);
}

Preintegration Preintegration::FromSamples(const std::vector<ImuSample>& samples,
                                           std::int64_t t_i_ns, std::int64_t t_j_ns,
                                           const Vector3d& ba, const Vector3d& bg,
                                           const ImuNoise& noise, const Vector3d& gravity_w) {
  const std::string where = "Preintegration::FromSamples [" + std::to_string(t_i_ns) + ", " +
                            std::to_string(t_j_ns) + "] ns: ";
  if (t_j_ns <= t_i_ns) throw Error(where + "expected t_j > t_i");
  if (samples.empty() || samples.front().t_ns > t_i_ns || samples.back().t_ns < t_j_ns) {
    throw Error(where + "IMU samples do not cover the interval" +
                (samples.empty() ? std::string(" (no samples)")
                                 : " (samples span [" + std::to_string(samples.front().t_ns) +
                                       ", " + std::to_string(samples.back().t_ns) + "])"));
  }
  const auto by_time = [](const ImuSample& s, std::int64_t t) { return s.t_ns < t; };
  // First sample strictly after t_i; the one before it is at or before t_i.
  auto it = std::upper_bound(samples.begin(), samples.end(), t_i_ns,
                             [](std::int64_t t, const ImuSample& s) { return t < s.t_ns; });
  // Last sample used as a regular measurement is the last one strictly before t_j.
  const auto end = std::lower_bound(samples.begin(), samples.end(), t_j_ns, by_time);
  auto check_order = [&where](const ImuSample& a, const ImuSample& b) {
    if (b.t_ns <= a.t_ns) {
      throw Error(where + "IMU stamps not strictly increasing (" + std::to_string(a.t_ns) +
                  " then " + std::to_string(b.t_ns) + ")");
    }
  };
  // Here it != begin (front <= t_i) and it != samples.end() (back >= t_j > t_i).
  const ImuSample& before = *(it - 1);
  const Sample start = before.t_ns == t_i_ns ? Sample{0.0, before.accel, before.gyro}
                                             : InterpolateSample(before, *it, t_i_ns);
  Preintegration pre(start.acc, start.gyro, ba, bg, noise, gravity_w);
  pre.samples_.reserve(static_cast<std::size_t>(end - it) + 2);
  std::int64_t t_prev = t_i_ns;
  for (; it < end; ++it) {
    check_order(*(it - 1), *it);
    pre.Integrate(NsToSec(it->t_ns - t_prev), it->accel, it->gyro);
    t_prev = it->t_ns;
  }
  // `end` is the first sample at or after t_j; `end - 1` is before t_j.
  const ImuSample& after = *end;
  const Sample last = after.t_ns == t_j_ns ? Sample{0.0, after.accel, after.gyro}
                                           : InterpolateSample(*(end - 1), after, t_j_ns);
  pre.Integrate(NsToSec(t_j_ns - t_prev), last.acc, last.gyro);
  return pre;
}

void Preintegration::Integrate(double dt, const Vector3d& acc, const Vector3d& gyro) {
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    throw Error("Preintegration::Integrate: dt = " + std::to_string(dt) +
                " s: expected a positive time step");
  }
  Sample s;
  s.dt = dt;
  s.acc = acc;
  s.gyro = gyro;
  samples_.push_back(s);
  Step(samples_[samples_.size() - 2], samples_.back());
}

void Preintegration::Reset() {
  sum_dt_ = 0.0;
  dp_.setZero();
  dq_.setIdentity();
  dv_.setZero();
  covariance_.setZero();
  jacobian_.setIdentity();
}

void Preintegration::Repropagate(const Vector3d& ba, const Vector3d& bg) {
  ba_ = ba;
  bg_ = bg;
  Reset();
  for (std::size_t k = 1; k < samples_.size(); ++k) Step(samples_[k - 1], samples_[k]);
}

void Preintegration::Append(const Preintegration& next) {
  samples_.reserve(samples_.size() + next.samples_.size() - 1);
  for (std::size_t k = 1; k < next.samples_.size(); ++k) {
    const Sample& s = next.samples_[k];
    Integrate(s.dt, s.acc, s.gyro);
  }
}

Preintegration Preintegration::Merge(const Preintegration& first, const Preintegration& second) {
  Preintegration merged = first;
  merged.Append(second);
  return merged;
}

// Midpoint step k -> k+1 (docs/IMU.md eq. 3-8). Errors are "true minus estimate", rotation error
// on the right; the per-step noises are the interval-averaged measurement noises eta_a, eta_g
// (variance density^2 / dt) and the bias increments (variance random_walk^2 * dt).
void Preintegration::Step(const Sample& s0, const Sample& s1) {
  const double dt = s1.dt;
  const Vector3d phi = (0.5 * (s0.gyro + s1.gyro) - bg_) * dt;
  const Eigen::Quaterniond dq_step = ExpSO3(phi);
  const Matrix3d R0 = dq_.toRotationMatrix();
  const Eigen::Quaterniond q1 = (dq_ * dq_step).normalized();
  const Matrix3d R1 = q1.toRotationMatrix();
  const Vector3d f0 = s0.acc - ba_;
  const Vector3d f1 = s1.acc - ba_;
  const Vector3d a = 0.5 * (R0 * f0 + R1 * f1);

  dp_ += dv_ * dt + 0.5 * dt * dt * a;
  dv_ += dt * a;
  dq_ = q1;
  sum_dt_ += dt;

  // Derivatives of the midpoint acceleration a w.r.t. dtheta_k, dba and dbg (or eta_g).
  const Matrix3d step_rot_t = dq_step.toRotationMatrix().transpose();
  const Matrix3d jr_dt = RightJacobianSO3(phi) * dt;
  const Matrix3d R1_f1x = R1 * Skew(f1);
  const Matrix3d a_theta = -0.5 * (R0 * Skew(f0) + R1_f1x * step_rot_t);
  const Matrix3d a_ba = -0.5 * (R0 + R1);
  const Matrix3d a_bg = 0.5 * R1_f1x * jr_dt;
  const double h = 0.5 * dt * dt;

  Matrix15d F = Matrix15d::Identity();
  F.block<3, 3>(kP, kR) = h * a_theta;
  F.block<3, 3>(kP, kV) = Matrix3d::Identity() * dt;
  F.block<3, 3>(kP, kBa) = h * a_ba;
  F.block<3, 3>(kP, kBg) = h * a_bg;
  F.block<3, 3>(kR, kR) = step_rot_t;
  F.block<3, 3>(kR, kBg) = -jr_dt;
  F.block<3, 3>(kV, kR) = dt * a_theta;
  F.block<3, 3>(kV, kBa) = dt * a_ba;
  F.block<3, 3>(kV, kBg) = dt * a_bg;

  // Noise input matrix for [eta_a, eta_g, eta_ba, eta_bg].
  Eigen::Matrix<double, 15, 12> G = Eigen::Matrix<double, 15, 12>::Zero();
  G.block<3, 3>(kP, 0) = h * a_ba;
  G.block<3, 3>(kP, 3) = h * a_bg;
  G.block<3, 3>(kR, 3) = -jr_dt;
  G.block<3, 3>(kV, 0) = dt * a_ba;
  G.block<3, 3>(kV, 3) = dt * a_bg;
  G.block<3, 3>(kBa, 6).setIdentity();
  G.block<3, 3>(kBg, 9).setIdentity();
  Eigen::Matrix<double, 12, 1> q_diag;
  const double na2 = noise_.accel_noise_density * noise_.accel_noise_density / dt;
  const double ng2 = noise_.gyro_noise_density * noise_.gyro_noise_density / dt;
  const double nba2 = noise_.accel_random_walk * noise_.accel_random_walk * dt;
  const double nbg2 = noise_.gyro_random_walk * noise_.gyro_random_walk * dt;
  q_diag << na2, na2, na2, ng2, ng2, ng2, nba2, nba2, nba2, nbg2, nbg2, nbg2;

  covariance_ = F * covariance_ * F.transpose() + G * q_diag.asDiagonal() * G.transpose();
  jacobian_ = F * jacobian_;
}

Vector3d Preintegration::CorrectedDeltaP(const Vector3d& ba, const Vector3d& bg) const {
  return dp_ + jacobian_.block<3, 3>(kP, kBa) * (ba - ba_) +
         jacobian_.block<3, 3>(kP, kBg) * (bg - bg_);
}

Vector3d Preintegration::CorrectedDeltaV(const Vector3d& ba, const Vector3d& bg) const {
  return dv_ + jacobian_.block<3, 3>(kV, kBa) * (ba - ba_) +
         jacobian_.block<3, 3>(kV, kBg) * (bg - bg_);
}

Eigen::Quaterniond Preintegration::CorrectedDeltaQ(const Vector3d& bg) const {
  return (dq_ * ExpSO3(jacobian_.block<3, 3>(kR, kBg) * (bg - bg_))).normalized();
}

ImuState Preintegration::Predict(const ImuState& si) const {
  const double T = sum_dt_;
  ImuState sj;
  sj.q = (si.q * CorrectedDeltaQ(si.bg)).normalized();
  sj.p = si.p + si.v * T + 0.5 * T * T * gravity_w_ + si.q * CorrectedDeltaP(si.ba, si.bg);
  sj.v = si.v + T * gravity_w_ + si.q * CorrectedDeltaV(si.ba, si.bg);
  sj.ba = si.ba;
  sj.bg = si.bg;
  return sj;
}

// Residual and Jacobians: docs/IMU.md eq. 12-14.
Vector15d Preintegration::Evaluate(const ImuState& si, const ImuState& sj,
                                   ImuResidualJacobians* jacobians) const {
  const double T = sum_dt_;
  const Vector3d dbg = si.bg - bg_;
  const Matrix3d jq_bg = jacobian_.block<3, 3>(kR, kBg);
  const Vector3d phi = jq_bg * dbg;
  const Eigen::Quaterniond dq_corr = dq_ * ExpSO3(phi);
  const Matrix3d Ri_t = si.q.toRotationMatrix().transpose();
  const Vector3d pos = Ri_t * (sj.p - si.p - si.v * T - 0.5 * T * T * gravity_w_);
  const Vector3d vel = Ri_t * (sj.v - si.v - T * gravity_w_);
  const Eigen::Quaterniond err = dq_corr.conjugate() * si.q.conjugate() * sj.q;

  Vector15d r;
  r.segment<3>(kP) = pos - CorrectedDeltaP(si.ba, si.bg);
  r.segment<3>(kR) = LogSO3(err);
  r.segment<3>(kV) = vel - CorrectedDeltaV(si.ba, si.bg);
  r.segment<3>(kBa) = sj.ba - si.ba;
  r.segment<3>(kBg) = sj.bg - si.bg;
  if (jacobians == nullptr) return r;

  const Matrix3d jr_inv = RightJacobianInvSO3(r.segment<3>(kR));
  const Matrix3d I = Matrix3d::Identity();

  auto& pi = jacobians->pose_i;
  pi.setZero();
  pi.block<3, 3>(kP, 0) = -Ri_t;
  pi.block<3, 3>(kP, 3) = Skew(pos);
  pi.block<3, 3>(kR, 3) = -jr_inv * sj.q.toRotationMatrix().transpose() * Ri_t.transpose();
  pi.block<3, 3>(kV, 3) = Skew(vel);

  auto& sbi = jacobians->speed_bias_i;
  sbi.setZero();
  sbi.block<3, 3>(kP, 0) = -T * Ri_t;
  sbi.block<3, 3>(kP, 3) = -jacobian_.block<3, 3>(kP, kBa);
  sbi.block<3, 3>(kP, 6) = -jacobian_.block<3, 3>(kP, kBg);
  sbi.block<3, 3>(kR, 6) =
      -jr_inv * err.toRotationMatrix().transpose() * RightJacobianSO3(phi) * jq_bg;
  sbi.block<3, 3>(kV, 0) = -Ri_t;
  sbi.block<3, 3>(kV, 3) = -jacobian_.block<3, 3>(kV, kBa);
  sbi.block<3, 3>(kV, 6) = -jacobian_.block<3, 3>(kV, kBg);
  sbi.block<3, 3>(kBa, 3) = -I;
  sbi.block<3, 3>(kBg, 6) = -I;

  auto& pj = jacobians->pose_j;
  pj.setZero();
  pj.block<3, 3>(kP, 0) = Ri_t;
  pj.block<3, 3>(kR, 3) = jr_inv;

  auto& sbj = jacobians->speed_bias_j;
  sbj.setZero();
  sbj.block<3, 3>(kV, 0) = Ri_t;
  sbj.block<3, 3>(kBa, 3) = I;
  sbj.block<3, 3>(kBg, 6) = I;
  return r;
}

Matrix15d Preintegration::SqrtInformation() const {
  // Scaled to unit diagonal first: over a few milliseconds the position variances (~dt^3) and
  // the bias variances (~dt) differ by many orders of magnitude. With D = diag(1 / sqrt(C_ii))
  // and the correlation matrix Cn = D C D, C^-1 = D Cn^-1 D = (U D)^T (U D) for Cn^-1 = U^T U.
  // An interval of a single midpoint step has dp and dv driven by the same accelerometer noise
  // (exactly correlated to first order): Cn is then singular, so its diagonal is inflated by
  // kCorrelationFloor, bounding the information any direction can carry.
  constexpr double kCorrelationFloor = 1e-6;
  const Vector15d diag = covariance_.diagonal();
  if (!(diag.array() > 0.0).all()) {
    throw Error("Preintegration over " + std::to_string(sum_dt_) +
                " s: covariance not positive definite (no IMU step integrated, or zero noise "
                "densities)");
  }
  const Vector15d d = diag.cwiseSqrt().cwiseInverse();
  const Matrix15d correlation =
      d.asDiagonal() * covariance_ * d.asDiagonal() + kCorrelationFloor * Matrix15d::Identity();
  const Eigen::LLT<Matrix15d> cov_llt(correlation);
  if (cov_llt.info() != Eigen::Success) {
    throw Error("Preintegration over " + std::to_string(sum_dt_) +
                " s: covariance not positive definite (no IMU step integrated, or zero noise "
                "densities)");
  }
  Matrix15d information = cov_llt.solve(Matrix15d::Identity());
  information = 0.5 * (information + information.transpose()).eval();
  const Eigen::LLT<Matrix15d> info_llt(information);
  if (info_llt.info() != Eigen::Success) {
    throw Error("Preintegration over " + std::to_string(sum_dt_) +
                " s: information matrix not positive definite (ill-conditioned covariance)");
  }
  return Matrix15d(info_llt.matrixU()) * d.asDiagonal();
}

}  // namespace vinsm
