#pragma once

#include <ceres/sized_cost_function.h>

namespace vinsm::backend {

/// Zero-velocity update (ZUPT; OpenVINS' UpdaterZeroVelocity, here as a factor): r = v / sigma
/// on a speed-bias block [v, b_a, b_g] (9) of a state at which the platform rests
/// (docs/BACKEND.md, "Rest"). With a monocular rig at rest no landmark has a depth yet, and
/// the IMU factors alone would let the window drift quadratically.
class ZeroVelocityFactor : public ceres::SizedCostFunction<3, 9> {
 public:
  /// Throws vinsm::Error unless sigma (m/s) is positive.
  explicit ZeroVelocityFactor(double sigma_v);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  double inv_sigma_;
};

}  // namespace vinsm::backend
