#pragma once

#include <array>

// Internal to the camera module: the odd polynomial shared by the radial part of radtan
// (t = r, c[3] = 0) and by Kannala-Brandt (t = theta).

namespace vinsm::camera_internal {

/// f(t) = t (1 + c0 t^2 + c1 t^4 + c2 t^6 + c3 t^8).
struct OddPolynomial {
  std::array<double, 4> c{};

  double Eval(double t) const {
    const double t2 = t * t;
    return t * (1.0 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3]))));
  }
  /// f'(t) = 1 + 3 c0 t^2 + 5 c1 t^4 + 7 c2 t^6 + 9 c3 t^8.
  double Derivative(double t) const {
    const double t2 = t * t;
    return 1.0 + t2 * (3.0 * c[0] + t2 * (5.0 * c[1] + t2 * (7.0 * c[2] + t2 * 9.0 * c[3])));
  }

  /// Smallest t in (0, t_hi] with f'(t) = 0 (where f stops increasing), or +inf if none.
  /// t_hi may be +inf. Exact up to bisection precision: the roots of f' as a polynomial in
  /// t^2 are isolated between the roots of its derivatives.
  double FirstStationaryPoint(double t_hi) const;

  /// Solves f(t) = target for t in [0, t_hi] (f must be increasing there; t_hi may be +inf)
  /// by Newton safeguarded with bisection, stopping once |f(t) - target| <= tol (or at
  /// round-off). False if target is not in [0, f(t_hi)] or the residual exceeds max(tol, 1e-10).
  bool Invert(double target, double t_hi, double tol, double* t) const;
};

}  // namespace vinsm::camera_internal
