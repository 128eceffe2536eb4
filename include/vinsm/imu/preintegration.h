#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/core/types.h"
#include "vinsm/imu/imu_types.h"

namespace vinsm {

using Matrix15d = Eigen::Matrix<double, 15, 15>;
using Vector15d = Eigen::Matrix<double, 15, 1>;

/// Tangent-space Jacobians of Preintegration::Evaluate. Pose blocks are w.r.t. [dp, dtheta]
/// with p + dp, q * Exp(dtheta) (right / body-frame perturbation, see PoseManifold); speed-bias
/// blocks are w.r.t. [dv, dba, dbg] (plain addition).
struct ImuResidualJacobians {
  Eigen::Matrix<double, 15, 6> pose_i;
  Eigen::Matrix<double, 15, 9> speed_bias_i;
  Eigen::Matrix<double, 15, 6> pose_j;
  Eigen::Matrix<double, 15, 9> speed_bias_j;
};

/// IMU preintegration between two frames i and j (Forster et al., "On-Manifold Preintegration
/// for Real-Time Visual-Inertial Odometry", TRO 2017, Sec. V-VI), discretised with the midpoint
/// rule of VINS-Mono (Qin et al., TRO 2018, Sec. IV-B). See docs/IMU.md for every equation.
///
/// Preintegrated deltas in frame b_i, for g_w = (0, 0, -9.81) and accel = R_w_b^T (a_w - g_w):
///   dp = R_i^T (p_j - p_i - v_i T - 0.5 g_w T^2),  dv = R_i^T (v_j - v_i - g_w T),
///   dq = q_i^-1 q_j.
/// Error-state / residual order (15): [dp 0..2, dtheta 3..5, dv 6..8, dba 9..11, dbg 12..14];
/// the rotation error is right-multiplicative (dq_true = dq * Exp(dtheta)) and every error is
/// "true minus estimate", so Covariance() is the covariance of Evaluate() at the true states.
///
/// The raw measurements are kept so that the interval can be re-integrated with new
/// linearisation biases (Repropagate) or concatenated with the next interval (Append / Merge).
class Preintegration {
 public:
  static constexpr int kP = 0;
  static constexpr int kR = 3;
  static constexpr int kV = 6;
  static constexpr int kBa = 9;
  static constexpr int kBg = 12;

  /// One kept measurement; dt (s) is the time since the previous one (0 for the first).
  struct Sample {
    double dt = 0.0;
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
  };

  /// Starts an empty interval at the measurement (acc0, gyro0) taken at t_i, linearised at the
  /// biases (ba, bg).
  Preintegration(const Eigen::Vector3d& acc0, const Eigen::Vector3d& gyro0,
                 const Eigen::Vector3d& ba, const Eigen::Vector3d& bg, const ImuNoise& noise,
                 const Eigen::Vector3d& gravity_w = GravityW());

  /// Preintegrates exactly [t_i_ns, t_j_ns] (IMU clock) from time-sorted samples: the
  /// measurements at t_i and t_j are linearly interpolated between the bracketing samples, so
  /// frames need not fall on IMU stamps. Throws vinsm::Error if t_j <= t_i, the samples do not
  /// cover the interval, or their stamps are not strictly increasing inside it.
  static Preintegration FromSamples(const std::vector<ImuSample>& samples, std::int64_t t_i_ns,
                                    std::int64_t t_j_ns, const Eigen::Vector3d& ba,
                                    const Eigen::Vector3d& bg, const ImuNoise& noise,
                                    const Eigen::Vector3d& gravity_w = GravityW());

  /// Appends the measurement taken dt > 0 seconds after the previous one and integrates the
  /// step with the midpoint rule, propagating covariance and bias Jacobian (docs/IMU.md eq. 5-8).
  /// Throws vinsm::Error if dt is not positive and finite.
  void Integrate(double dt, const Eigen::Vector3d& acc, const Eigen::Vector3d& gyro);

  /// Re-integrates all kept measurements with new linearisation biases (when the estimate has
  /// drifted too far for the first-order correction).
  void Repropagate(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg);

  /// Continues this interval [t_i, t_j] with `next` = [t_j, t_k]: its measurements after its
  /// first one (which must be the measurement at t_j, i.e. this interval's last) are integrated
  /// with this interval's biases, noise and gravity. Used when the frame at t_j leaves the window.
  void Append(const Preintegration& next);
  /// The preintegration over [t_i, t_k] built from [t_i, t_j] and [t_j, t_k] (see Append).
  static Preintegration Merge(const Preintegration& first, const Preintegration& second);

  /// Predicts the state at t_j from the state at t_i using the bias-corrected deltas (biases
  /// are carried over unchanged).
  ImuState Predict(const ImuState& state_i) const;

  /// Unweighted residual [r_p, r_q, r_v, r_ba, r_bg] (docs/IMU.md eq. 12) with deltas corrected
  /// to first order for the biases of state_i, and optionally its tangent-space Jacobians.
  Vector15d Evaluate(const ImuState& state_i, const ImuState& state_j,
                     ImuResidualJacobians* jacobians = nullptr) const;

  /// Upper-triangular S with S^T S = Covariance()^-1 (Cholesky of the information matrix).
  /// Throws vinsm::Error if the covariance is not positive definite (no step integrated, or
  /// zero noise densities).
  Matrix15d SqrtInformation() const;

  /// Bias-corrected deltas for biases (ba, bg) (Forster et al., eq. 44).
  Eigen::Vector3d CorrectedDeltaP(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const;
  Eigen::Vector3d CorrectedDeltaV(const Eigen::Vector3d& ba, const Eigen::Vector3d& bg) const;
  Eigen::Quaterniond CorrectedDeltaQ(const Eigen::Vector3d& bg) const;

  const Eigen::Vector3d& DeltaP() const { return dp_; }
  const Eigen::Quaterniond& DeltaQ() const { return dq_; }
  const Eigen::Vector3d& DeltaV() const { return dv_; }
  /// Integrated time T = t_j - t_i in seconds.
  double SumDt() const { return sum_dt_; }
  /// Covariance of the 15-dim error state (order above).
  const Matrix15d& Covariance() const { return covariance_; }
  /// d(error at t_j) / d(error at t_i); its bias columns give d delta / d b for the correction.
  const Matrix15d& Jacobian() const { return jacobian_; }
  const Eigen::Vector3d& LinearizedBa() const { return ba_; }
  const Eigen::Vector3d& LinearizedBg() const { return bg_; }
  const ImuNoise& Noise() const { return noise_; }
  const Eigen::Vector3d& Gravity() const { return gravity_w_; }
  const std::vector<Sample>& Samples() const { return samples_; }

 private:
  void Reset();
  void Step(const Sample& s0, const Sample& s1);

  Eigen::Vector3d ba_;
  Eigen::Vector3d bg_;
  ImuNoise noise_;
  Eigen::Vector3d gravity_w_;
  std::vector<Sample> samples_;

  double sum_dt_ = 0.0;
  Eigen::Vector3d dp_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond dq_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d dv_ = Eigen::Vector3d::Zero();
  Matrix15d covariance_ = Matrix15d::Zero();
  Matrix15d jacobian_ = Matrix15d::Identity();
};

}  // namespace vinsm
