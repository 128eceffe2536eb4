#pragma once

#include <algorithm>
#include <array>
#include <random>
#include <sstream>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/manifold.h>
#include <gtest/gtest.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "vinsm/core/geometry.h"

namespace vinsm::backend::testing {

using PoseBlock = std::array<double, 7>;

/// Passes when max |a - b| <= tol * max(1, max |b|).
inline ::testing::AssertionResult MatricesClose(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                                double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure() << "size mismatch " << a.rows() << "x" << a.cols()
                                         << " vs " << b.rows() << "x" << b.cols();
  }
  if (a.size() == 0) return ::testing::AssertionSuccess();
  const double scale = std::max(1.0, b.cwiseAbs().maxCoeff());
  Eigen::Index r = 0;
  Eigen::Index c = 0;
  const double err = (a - b).cwiseAbs().maxCoeff(&r, &c);
  if (!(err <= tol * scale)) {
    return ::testing::AssertionFailure()
           << "max error " << err << " at (" << r << ", " << c << "): " << a(r, c) << " vs "
           << b(r, c) << " (tolerance " << tol * scale << ")";
  }
  return ::testing::AssertionSuccess();
}

/// Residual, tangent analytic Jacobians (ambient * PlusJacobian) and central-difference tangent
/// Jacobians through each block's manifold Plus (Euclidean for nullptr).
struct TangentJacobians {
  Eigen::VectorXd residual;
  std::vector<Eigen::MatrixXd> analytic;
  std::vector<Eigen::MatrixXd> numeric;
};

inline TangentJacobians ComputeTangentJacobians(const ceres::CostFunction& f,
                                                const std::vector<double*>& blocks,
                                                const std::vector<const ceres::Manifold*>& mans,
                                                double h = 1e-6) {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int rows = f.num_residuals();
  const std::vector<int32_t>& sizes = f.parameter_block_sizes();
  const std::size_t n = sizes.size();
  TangentJacobians out;
  out.residual.resize(rows);
  std::vector<RowMajor> ambient(n);
  std::vector<double*> jac_ptrs(n);
  for (std::size_t k = 0; k < n; ++k) {
    ambient[k].resize(rows, sizes[k]);
    jac_ptrs[k] = ambient[k].data();
  }
  EXPECT_TRUE(f.Evaluate(blocks.data(), out.residual.data(), jac_ptrs.data()));
  // Copies so the perturbations never touch the caller's values.
  std::vector<std::vector<double>> values(n);
  std::vector<double*> ptrs(n);
  for (std::size_t k = 0; k < n; ++k) {
    values[k].assign(blocks[k], blocks[k] + sizes[k]);
    ptrs[k] = values[k].data();
  }
  for (std::size_t k = 0; k < n; ++k) {
    const ceres::Manifold* m = mans[k];
    const int tangent = m ? m->TangentSize() : sizes[k];
    if (m) {
      RowMajor plus(sizes[k], tangent);
      m->PlusJacobian(blocks[k], plus.data());
      out.analytic.push_back(ambient[k] * plus);
    } else {
      out.analytic.push_back(ambient[k]);
    }
    Eigen::MatrixXd num(rows, tangent);
    std::vector<double> original = values[k];
    for (int c = 0; c < tangent; ++c) {
      Eigen::VectorXd r_plus(rows);
      Eigen::VectorXd r_minus(rows);
      for (const double sign : {1.0, -1.0}) {
        std::vector<double> delta(tangent, 0.0);
        delta[c] = sign * h;
        if (m) {
          m->Plus(original.data(), delta.data(), values[k].data());
        } else {
          for (int i = 0; i < sizes[k]; ++i) values[k][i] = original[i] + delta[i];
        }
        EXPECT_TRUE(f.Evaluate(ptrs.data(), sign > 0 ? r_plus.data() : r_minus.data(), nullptr));
      }
      num.col(c) = (r_plus - r_minus) / (2 * h);
    }
    values[k] = original;
    out.numeric.push_back(num);
  }
  return out;
}

/// Every block's analytic tangent Jacobian agrees with numeric differentiation.
inline ::testing::AssertionResult JacobiansMatchNumeric(
    const ceres::CostFunction& f, const std::vector<double*>& blocks,
    const std::vector<const ceres::Manifold*>& mans, double tol = 1e-6) {
  const TangentJacobians J = ComputeTangentJacobians(f, blocks, mans);
  for (std::size_t k = 0; k < J.analytic.size(); ++k) {
    const ::testing::AssertionResult res = MatricesClose(J.analytic[k], J.numeric[k], tol);
    if (!res) return ::testing::AssertionFailure() << "block " << k << ": " << res.message();
  }
  return ::testing::AssertionSuccess();
}

inline Eigen::Vector3d RandomVec(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

inline PoseBlock ToBlock(const Pose3& T) {
  return {T.p.x(), T.p.y(), T.p.z(), T.q.x(), T.q.y(), T.q.z(), T.q.w()};
}

inline Pose3 FromBlock(const double* b) {
  return Pose3(Eigen::Quaterniond(b[6], b[3], b[4], b[5]), Eigen::Vector3d(b[0], b[1], b[2]));
}

/// Applies the PoseManifold tangent perturbation [dp, dtheta].
inline Pose3 Perturb(const Pose3& T, std::mt19937& rng, double sigma_p, double sigma_theta) {
  return Pose3((T.q * ExpSO3(RandomVec(rng, sigma_theta))).normalized(),
               T.p + RandomVec(rng, sigma_p));
}

}  // namespace vinsm::backend::testing
