#include "odd_polynomial.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace vinsm::camera_internal {
namespace {

double Horner(const std::vector<double>& c, double s) {
  double v = 0.0;
  for (auto it = c.rbegin(); it != c.rend(); ++it) v = v * s + *it;
  return v;
}

// Root of c on [a, b] given a sign change (or a zero at an end point).
double Bisect(const std::vector<double>& c, double a, double b) {
  double fa = Horner(c, a);
  for (int i = 0; i < 200; ++i) {
    const double m = 0.5 * (a + b);
    if (m <= a || m >= b) break;
    const double fm = Horner(c, m);
    if (fm == 0.0) return m;
    if ((fm < 0.0) == (fa < 0.0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

// All real roots of the polynomial c (ascending coefficients) in [lo, hi], sorted. The roots of
// the derivative split [lo, hi] into intervals on which c is monotonic, so each holds at most
// one root, found by bisection when c changes sign across it.
std::vector<double> RootsIn(std::vector<double> c, double lo, double hi) {
  while (!c.empty() && c.back() == 0.0) c.pop_back();
  if (c.size() <= 1) return {};
  if (c.size() == 2) {
    const double r = -c[0] / c[1];
    if (r >= lo && r <= hi) return {r};
    return {};
  }
  std::vector<double> d(c.size() - 1);
  for (std::size_t i = 0; i + 1 < c.size(); ++i) d[i] = static_cast<double>(i + 1) * c[i + 1];
  std::vector<double> breaks{lo};
  for (double r : RootsIn(d, lo, hi)) breaks.push_back(r);
  breaks.push_back(hi);

  std::vector<double> roots;
  for (std::size_t i = 0; i + 1 < breaks.size(); ++i) {
    const double a = breaks[i], b = breaks[i + 1];
    const double fa = Horner(c, a), fb = Horner(c, b);
    double root = std::numeric_limits<double>::quiet_NaN();
    if (fa == 0.0) {
      root = a;
    } else if (fb == 0.0) {
      root = b;
    } else if ((fa < 0.0) != (fb < 0.0)) {
      root = Bisect(c, a, b);
    }
    if (std::isfinite(root) && (roots.empty() || root > roots.back())) roots.push_back(root);
  }
  return roots;
}

}  // namespace

double OddPolynomial::FirstStationaryPoint(double t_hi) const {
  // f'(t) as a polynomial in s = t^2.
  std::vector<double> q{1.0, 3.0 * c[0], 5.0 * c[1], 7.0 * c[2], 9.0 * c[3]};
  while (q.back() == 0.0) q.pop_back();
  if (q.size() == 1) return std::numeric_limits<double>::infinity();
  double s_hi = t_hi * t_hi;
  if (!std::isfinite(s_hi)) {
    // Cauchy's bound: every root has |s| <= 1 + max |q_i / q_n|.
    double bound = 0.0;
    for (std::size_t i = 0; i + 1 < q.size(); ++i)
      bound = std::max(bound, std::abs(q[i] / q.back()));
    s_hi = 1.0 + bound;
  }
  for (double s : RootsIn(q, 0.0, s_hi)) {
    if (s > 0.0) return std::sqrt(s);
  }
  return std::numeric_limits<double>::infinity();
}

bool OddPolynomial::Invert(double target, double t_hi, double tol, double* t) const {
  if (!(target >= 0.0) || !std::isfinite(target)) return false;
  if (target == 0.0) {
    *t = 0.0;
    return true;
  }
  double lo = 0.0, hi = t_hi;
  if (std::isfinite(hi)) {
    if (Eval(hi) < target) return false;
  } else {
    // f increases without bound when it has no stationary point.
    hi = std::max(target, 1.0);
    for (int i = 0; i < 64 && Eval(hi) < target; ++i) hi *= 2.0;
    if (Eval(hi) < target) return false;
  }
  double x = std::min(target, hi);  // distortion is a perturbation: f(t) ~ t
  for (int i = 0; i < 100; ++i) {
    const double r = Eval(x) - target;
    if (std::abs(r) <= tol) break;
    if (r < 0.0) {
      lo = x;
    } else {
      hi = x;
    }
    double next = x - r / Derivative(x);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const bool done = std::abs(next - x) <= 1e-16 * std::max(1.0, x);
    x = next;
    if (done) break;
  }
  *t = x;
  return std::abs(Eval(x) - target) <= std::max(tol, 1e-10);
}

}  // namespace vinsm::camera_internal
