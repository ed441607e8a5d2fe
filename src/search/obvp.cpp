#include "kinojgm/search/obvp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kinojgm {

namespace {

/// Horner evaluation of c[0..n] at x, with the derivative.
inline void evalPoly(const double* c, int n, double x, double* p, double* dp) {
  double v = c[n];
  double d = 0.0;
  for (int i = n - 1; i >= 0; --i) {
    d = d * x + v;
    v = v * x + c[i];
  }
  *p = v;
  *dp = d;
}

/// Root of c on [lo, hi] where c(lo), c(hi) have opposite signs (or one is zero):
/// Newton steps kept inside the shrinking bracket, bisection otherwise.
double bracketedRoot(const double* c, int n, double lo, double hi, double plo) {
  double x = 0.5 * (lo + hi);
  for (int it = 0; it < 200; ++it) {
    double p, dp;
    evalPoly(c, n, x, &p, &dp);
    if (p == 0.0) return x;
    // Shrink the bracket around the sign change.
    if ((p < 0.0) == (plo < 0.0)) {
      lo = x;
      plo = p;
    } else {
      hi = x;
    }
    double next = (dp != 0.0) ? x - p / dp : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - x) <= 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(x)) ||
        hi - lo <= 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(x))) {
      return next;
    }
    x = next;
  }
  return x;
}

}  // namespace

int realPolynomialRoots(const double* c_in, int degree, double* roots) {
  // Drop (relatively) vanishing leading coefficients.
  double scale = 0.0;
  for (int i = 0; i <= degree; ++i) scale = std::max(scale, std::abs(c_in[i]));
  if (!(scale > 0.0) || !std::isfinite(scale)) return 0;
  int n = degree;
  while (n > 0 && std::abs(c_in[n]) <= 1e-14 * scale) --n;
  if (n == 0) return 0;
  double c[5];
  for (int i = 0; i <= n; ++i) c[i] = c_in[i] / c_in[n];  // monic
  if (n == 1) {
    roots[0] = -c[0];
    return 1;
  }
  if (n == 2) {
    const double b = c[1], q = c[0];
    const double disc = b * b - 4.0 * q;
    if (disc < 0.0) {
      // A touching double root survives rounding only as a tiny negative discriminant.
      if (disc > -1e-14 * std::max(b * b, std::abs(q))) {
        roots[0] = -0.5 * b;
        return 1;
      }
      return 0;
    }
    if (disc == 0.0) {
      roots[0] = -0.5 * b;
      return 1;
    }
    // Numerically stable pair.
    const double s = -0.5 * (b + std::copysign(std::sqrt(disc), b));
    double r0 = s, r1 = (s != 0.0) ? q / s : 0.0;
    if (r0 > r1) std::swap(r0, r1);
    roots[0] = r0;
    roots[1] = r1;
    return 2;
  }
  // Critical points: roots of the derivative.
  double d[4];
  for (int i = 1; i <= n; ++i) d[i - 1] = i * c[i];
  double crit[4];
  const int nc = realPolynomialRoots(d, n - 1, crit);
  // Cauchy bound on |root| of the monic polynomial.
  double bound = 0.0;
  for (int i = 0; i < n; ++i) bound = std::max(bound, std::abs(c[i]));
  bound += 1.0;
  double pts[6];
  int np = 0;
  pts[np++] = -bound;
  for (int i = 0; i < nc; ++i)
    if (crit[i] > -bound && crit[i] < bound) pts[np++] = crit[i];
  pts[np++] = bound;
  int count = 0;
  double dummy;
  double pa;
  evalPoly(c, n, pts[0], &pa, &dummy);
  for (int k = 0; k + 1 < np; ++k) {
    double pb;
    evalPoly(c, n, pts[k + 1], &pb, &dummy);
    const bool interior_end = k + 1 < np - 1;
    // A critical point where the polynomial (nearly) vanishes is a multiple root.
    double mag = 0.0;
    for (int i = n; i >= 0; --i) mag = mag * std::abs(pts[k + 1]) + std::abs(c[i]);
    if (interior_end && std::abs(pb) <= 64.0 * std::numeric_limits<double>::epsilon() * mag) {
      if (count == 0 || roots[count - 1] < pts[k + 1]) roots[count++] = pts[k + 1];
      pa = 0.0;
      continue;
    }
    if (pa == 0.0) {
      pa = pb;
      continue;
    }
    if ((pa < 0.0) != (pb < 0.0)) {
      const double r = bracketedRoot(c, n, pts[k], pts[k + 1], pa);
      if (count == 0 || roots[count - 1] < r) roots[count++] = r;
    }
    pa = pb;
  }
  return count;
}

double obvpCost(const Vec3& dp, const Vec3& v0, const Vec3& v1, double T, double w_time) {
  const double c1 = 12.0 * dp.squaredNorm();
  const double c2 = -12.0 * (v0 + v1).dot(dp);
  const double c3 = 4.0 * (v0.squaredNorm() + v0.dot(v1) + v1.squaredNorm());
  const double inv = 1.0 / T;
  return ((c1 * inv + c2) * inv + c3) * inv + w_time * T;
}

namespace {

/// Positive real roots of the depressed cubic t^3 + p t + q, ascending (closed form:
/// trigonometric for three real roots, Cardano otherwise).
int positiveDepressedCubicRoots(double p, double q, double* out) {
  double r[3];
  int n = 0;
  const double disc = 4.0 * p * p * p + 27.0 * q * q;
  if (p < 0.0 && disc < 0.0) {
    const double m = 2.0 * std::sqrt(-p / 3.0);
    const double arg = std::clamp(3.0 * q / (p * m), -1.0, 1.0);
    const double theta = std::acos(arg) / 3.0;
    for (int k = 0; k < 3; ++k) r[n++] = m * std::cos(theta - 2.0 * kPi * k / 3.0);
  } else {
    const double sq = std::sqrt(std::max(0.0, q * q / 4.0 + p * p * p / 27.0));
    r[n++] = std::cbrt(-q / 2.0 + sq) + std::cbrt(-q / 2.0 - sq);
  }
  int m = 0;
  for (int i = 0; i < n; ++i)
    if (r[i] > 0.0) out[m++] = r[i];
  for (int i = 1; i < m; ++i)  // at most three: insertion sort
    for (int j = i; j > 0 && out[j] < out[j - 1]; --j) std::swap(out[j], out[j - 1]);
  return m;
}

/// J(T) = A / T^3 + B / T^2 + C / T + w T (A = 12 |dp|^2, B = -12 (v0 + v1).dp,
/// C = 4 (|v0|^2 + v0.v1 + |v1|^2)).
inline double jOf(double A, double B, double C, double w, double T) {
  const double inv = 1.0 / T;
  return ((A * inv + B) * inv + C) * inv + w * T;
}

}  // namespace

double obvpHeuristic(const Vec3& dp, const Vec3& v0, const Vec3& v1, double w_time_in, double v_max,
                     double* t_opt, const Vec3& disturbance) {
  const double w = w_time_in + disturbance.squaredNorm();
  const double offset = 2.0 * (v0 - v1).dot(disturbance);
  const double t_bar = dp.lpNorm<Eigen::Infinity>() / (0.5 * v_max);
  const double A = 12.0 * dp.squaredNorm();
  const double B = -12.0 * (v0 + v1).dot(dp);
  const double C = 4.0 * (v0.squaredNorm() + v0.dot(v1) + v1.squaredNorm());
  double best_t = t_bar;
  double best = std::numeric_limits<double>::infinity();
  if (t_bar > 0.0) best = jOf(A, B, C, w, t_bar);
  if (w > 0.0 && A > 0.0) {
    // dJ/dT = q(T) / T^4 with q(T) = w T^4 - C T^2 - 2 B T - 3 A, q(0) = -3A < 0: the
    // local minima of J on T > 0 are the roots where q turns from - to +. q' = 4 w T^3
    // - 2 C T - 2 B is a depressed cubic: its positive roots split (0, inf) into pieces
    // where q is monotone, each holding at most one root.
    const double cp = -C / (2.0 * w), cq = -B / (2.0 * w);
    auto q = [&](double T) { return ((w * T * T - C) * T - 2.0 * B) * T - 3.0 * A; };
    // Fast path (most calls of a search, far from the goal): when q' has a single real
    // root (non-negative discriminant), q' < 0 before it and > 0 after, and q(0) < 0, so
    // q has exactly one positive root r and J decreases on (0, r) and increases after.
    // Then q(t_bar) >= 0 means r <= t_bar and the minimum over T >= t_bar is J(t_bar):
    // no root is needed. (Otherwise the general path below finds r.)
    const bool single_min = 4.0 * cp * cp * cp + 27.0 * cq * cq >= 0.0;
    const bool bound_wins = single_min && t_bar > 0.0 && q(t_bar) >= 0.0;
    // With a single real root, q' has at most one positive root c (when B > 0), and q < 0
    // on [0, c]: the old search over the pieces [0, c] and [c, bound] found the root by
    // Newton from `bound` on the last piece, whose iterates never go below the root, so
    // searching [0, bound] directly gives the identical iterates without the cubic.
    double crit[3];
    const int nc = bound_wins ? -1 : single_min ? 0 : positiveDepressedCubicRoots(cp, cq, crit);
    // Fujiwara's bound on the positive roots: within a factor 2 of the largest.
    const double bound =
        2.0 * std::max({std::sqrt(C / w), std::cbrt(2.0 * std::abs(B) / w), std::sqrt(std::sqrt(3.0 * A / w))});
    auto dq = [&](double T) { return (4.0 * w * T * T - 2.0 * C) * T - 2.0 * B; };
    double lo = 0.0, qlo = -3.0 * A;
    for (int k = 0; k <= nc; ++k) {
      const double hi = k < nc ? std::min(crit[k], bound) : bound;
      const double qhi = q(hi);
      if (qlo < 0.0 && qhi >= 0.0 && hi > lo) {
        // Safeguarded Newton on the monotone piece [lo, hi], from its upper end (on the
        // last piece q is convex there, so the iterates decrease monotonically).
        double a = lo, b = hi, x = hi;
        for (int it = 0; it < 100; ++it) {
          const double fx = q(x);
          if (fx < 0.0)
            a = x;
          else
            b = x;
          if (fx == 0.0) break;
          const double d = dq(x);
          double nx = d != 0.0 ? x - fx / d : 0.5 * (a + b);
          // Converged: test the Newton step before the safeguard. (Testing it after, as
          // before, turned the last step at the root, where q(x) is rounding noise and
          // the step leaves the bracket, into some 40 bisections.)
          if (std::abs(nx - x) <= 1e-13 * x) {
            if (nx > a && nx < b) x = nx;
            break;
          }
          if (!(nx > a && nx < b)) nx = 0.5 * (a + b);
          if (b - a <= 1e-15 * b) {
            x = nx;
            break;
          }
          x = nx;
        }
        if (x >= t_bar) {
          const double c = jOf(A, B, C, w, x);
          if (c < best) {
            best = c;
            best_t = x;
          }
        }
      }
      if (k < nc) {
        lo = hi;
        qlo = qhi;
      }
    }
  } else if (A > 0.0 || C > 0.0) {
    // Degenerate weights (w = 0: J decreases towards T -> infinity; or dp = 0): fall
    // back to the general root finder on the same quartic.
    const double qc[5] = {-3.0 * A, -2.0 * B, -C, 0.0, w};
    double r[4];
    const int nr = realPolynomialRoots(qc, 4, r);
    for (int i = 0; i < nr; ++i) {
      if (!(r[i] > 0.0) || r[i] < t_bar) continue;
      const double c = jOf(A, B, C, w, r[i]);
      if (c < best) {
        best = c;
        best_t = r[i];
      }
    }
  }
  if (!std::isfinite(best)) {
    if (C == 0.0) {  // dp = 0 and v0 = v1 = 0 (up to v0.v1 cancellation): at the goal
      best = 0.0;
      best_t = 0.0;
    } else {  // w = 0: no finite minimiser; take a long, cheap duration
      best_t = std::max(t_bar, 1.0);
      best = jOf(A, B, C, w, best_t);
    }
  }
  if (t_opt) *t_opt = best_t;
  return std::max(0.0, best + offset);
}

ObvpCubic obvpCubic(const Vec3& p0, const Vec3& v0, const Vec3& p1, const Vec3& v1, double T) {
  const Vec3 e = p1 - p0 - v0 * T;
  const Vec3 dv = v1 - v0;
  ObvpCubic c;
  c.a0 = 6.0 / (T * T) * e - 2.0 / T * dv;
  c.jerk = -12.0 / (T * T * T) * e + 6.0 / (T * T) * dv;
  return c;
}

}  // namespace kinojgm
