#pragma once

#include <ceres/sized_cost_function.h>

#include "vinsm/backend/factors/point_transfer.h"

namespace vinsm::backend {

/// Depth noise of a structured-light / stereo RGB-D sensor, sigma(z) = sigma_1m * z^2
/// (Khoshelham and Elberink 2012: depth resolution degrades quadratically). The weight uses the
/// measured z, so it is constant during the solve (docs/BACKEND_FACTORS.md eq. 8).
inline double DepthSigma(double sigma_1m, double measured_z) {
  return sigma_1m * measured_z * measured_z;
}

/// Measured depth at the anchor observation vs the feature's anchor depth (eq. 8):
///   r = (1 / rho - z_measured) / sigma(z_measured).   Parameter block: rho (1).
class DepthAnchorFactor : public ceres::SizedCostFunction<1, 1> {
 public:
  /// Throws vinsm::Error unless measured_z > 0 and sigma_1m > 0.
  DepthAnchorFactor(double measured_z, double sigma_1m);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  double measured_z_;
  double inv_sigma_;
};

/// Measured depth in frame j of the anchor's camera vs the z of the transferred point P_cj
/// (eq. 9): r = (P_cj,z - z_measured) / sigma(z_measured). Parameter blocks as
/// ReprojectionFactor: pose_i (7), pose_j (7), T_imu_cam (7), rho (1), t_d (1).
class DepthFactor : public ceres::SizedCostFunction<1, 7, 7, 7, 1, 1> {
 public:
  /// Throws vinsm::Error unless measured_z > 0 and sigma_1m > 0.
  DepthFactor(const TimedObservation& anchor, double measured_z, double sigma_1m);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  TimedObservation anchor_;
  double measured_z_;
  double inv_sigma_;
};

}  // namespace vinsm::backend
