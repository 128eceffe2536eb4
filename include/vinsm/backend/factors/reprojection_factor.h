#pragma once

#include <ceres/sized_cost_function.h>

#include "vinsm/backend/factors/point_transfer.h"

namespace vinsm::backend {

/// Isotropic square-root information of a normalized-plane residual: a pixel error of sigma_px
/// at focal length focal_px is one standard deviation (VINS-Mono uses focal / 1.5).
inline double ReprojectionSqrtInformation(double focal_px, double sigma_px = 1.5) {
  return focal_px / sigma_px;
}

/// Reprojection of a feature anchored in frame i of a camera, observed in frame j of the same
/// camera (VINS-Mono's two-frame factor with time offset, docs/BACKEND_FACTORS.md eq. 5):
///   r = sqrt_info * (pi(P_cj) - xy_j(t_d)),   pi(P) = (P_x / P_z, P_y / P_z),
/// with P_cj from TransferPoint and both observations moved to their state times (eq. 1).
/// Parameter blocks: pose_i (7), pose_j (7), T_imu_cam (7; all PoseManifold), rho (1), t_d (1).
/// Ambient Jacobians are tangent Jacobian * PoseManifold::MinusJacobian (as ImuFactor).
/// There is no cheirality test (as VINS-Mono): the estimator keeps only features with positive
/// depth in the window.
class ReprojectionFactor : public ceres::SizedCostFunction<2, 7, 7, 7, 1, 1> {
 public:
  ReprojectionFactor(const TimedObservation& anchor, const TimedObservation& obs,
                     double sqrt_information);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  TimedObservation anchor_;
  TimedObservation obs_;
  double sqrt_information_;
};

/// Stereo at the anchor frame: the anchor observation in camera 0 against the right camera
/// (camera 1) of the same frame (eq. 6). Parameter blocks: T_imu_cam0 (7), T_imu_cam1 (7), rho
/// (1), t_d (1). Both observations belong to one exposure, so the body pose cancels.
class StereoAnchorFactor : public ceres::SizedCostFunction<2, 7, 7, 1, 1> {
 public:
  StereoAnchorFactor(const TimedObservation& anchor, const TimedObservation& obs_right,
                     double sqrt_information);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  TimedObservation anchor_;
  TimedObservation obs_;
  double sqrt_information_;
};

/// Anchor in camera 0 of frame i, observed by camera 1 of frame j (eq. 5 with two extrinsics).
/// Parameter blocks: pose_i (7), pose_j (7), T_imu_cam0 (7), T_imu_cam1 (7), rho (1), t_d (1).
class StereoReprojectionFactor : public ceres::SizedCostFunction<2, 7, 7, 7, 7, 1, 1> {
 public:
  StereoReprojectionFactor(const TimedObservation& anchor, const TimedObservation& obs_right,
                           double sqrt_information);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  TimedObservation anchor_;
  TimedObservation obs_;
  double sqrt_information_;
};

}  // namespace vinsm::backend
