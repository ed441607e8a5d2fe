// Seidel's incremental LP in up to four variables (see small_lp.hpp).
#include "kinojgm/corridor/detail/small_lp.hpp"

#include <algorithm>
#include <cmath>

namespace kinojgm {
namespace detail {
namespace {

constexpr int kD = kSmallLpStride;
// Rows of a sub-problem: the parent's rows plus two box rows per parent variable.
constexpr int kMaxRowsRec = kSmallLpMaxRows + 2 * (4 + 3 + 2);

double rowTolerance(const double* a, int d, double b, double xmax) {
  double s = 0.0;
  for (int j = 0; j < d; ++j) s += std::abs(a[j]);
  return 1e-9 * (1.0 + std::abs(b) + s * xmax);
}

SmallLpStatus solve(int d, const double* c, const double* A, const double* b, int n, double bound, double* x) {
  if (d == 1) {
    double lo = -bound, hi = bound;
    for (int i = 0; i < n; ++i) {
      const double a = A[i * kD];
      const double tol = rowTolerance(&A[i * kD], 1, b[i], bound);
      if (std::abs(a) < 1e-13) {
        if (b[i] < -tol) return SmallLpStatus::kInfeasible;
        continue;
      }
      if (a > 0.0)
        hi = std::min(hi, b[i] / a);
      else
        lo = std::max(lo, b[i] / a);
    }
    if (lo > hi + 1e-9 * (1.0 + std::abs(lo) + std::abs(hi))) return SmallLpStatus::kInfeasible;
    if (lo > hi) lo = hi = 0.5 * (lo + hi);
    x[0] = c[0] > 0.0 ? hi : (c[0] < 0.0 ? lo : std::clamp(0.0, lo, hi));
    return SmallLpStatus::kOptimal;
  }
  // The optimum over the box alone is one of its vertices.
  for (int j = 0; j < d; ++j) x[j] = c[j] >= 0.0 ? bound : -bound;
  double subA[kMaxRowsRec * kD];
  double subb[kMaxRowsRec];
  double subc[kD];
  double y[kD];
  for (int i = 0; i < n; ++i) {
    const double* a = &A[i * kD];
    double ax = 0.0, aa = 0.0;
    for (int j = 0; j < d; ++j) {
      ax += a[j] * x[j];
      aa += a[j] * a[j];
    }
    const double tol = rowTolerance(a, d, b[i], bound);
    if (ax <= b[i] + tol) continue;
    if (aa < 1e-26) {
      if (b[i] < -tol) return SmallLpStatus::kInfeasible;
      continue;
    }
    // The new optimum lies on a'x = b: x = x0 + U y with x0 = a b / |a|^2 and the
    // columns of U an orthonormal basis of a's complement (a Householder reflection
    // H = I - 2 w w' / w'w with w = a/|a| + sign e_k maps a/|a| to -sign e_k, so its
    // columns other than k are orthonormal and orthogonal to a).
    const double na = std::sqrt(aa);
    int k = 0;
    for (int j = 1; j < d; ++j)
      if (std::abs(a[j]) > std::abs(a[k])) k = j;
    double w[kD];
    for (int j = 0; j < d; ++j) w[j] = a[j] / na;
    w[k] += w[k] >= 0.0 ? 1.0 : -1.0;
    double ww = 0.0;
    for (int j = 0; j < d; ++j) ww += w[j] * w[j];
    double U[kD][kD];  // U[r][col], col over the d - 1 kept columns
    for (int r = 0; r < d; ++r) {
      int col = 0;
      for (int q = 0; q < d; ++q) {
        if (q == k) continue;
        U[r][col++] = (r == q ? 1.0 : 0.0) - 2.0 * w[r] * w[q] / ww;
      }
    }
    double x0[kD];
    double nx0 = 0.0;
    for (int j = 0; j < d; ++j) {
      x0[j] = a[j] * b[i] / aa;
      nx0 += x0[j] * x0[j];
    }
    const int dd = d - 1;
    int m = 0;
    auto addRow = [&](const double* r, double rb) {
      double ar0 = 0.0;
      for (int j = 0; j < d; ++j) ar0 += r[j] * x0[j];
      for (int col = 0; col < dd; ++col) {
        double s = 0.0;
        for (int j = 0; j < d; ++j) s += U[j][col] * r[j];
        subA[m * kD + col] = s;
      }
      subb[m] = rb - ar0;
      ++m;
    };
    for (int q = 0; q < i; ++q) addRow(&A[q * kD], b[q]);
    for (int j = 0; j < d; ++j) {
      double e[kD] = {0.0, 0.0, 0.0, 0.0};
      e[j] = 1.0;
      addRow(e, bound);
      e[j] = -1.0;
      addRow(e, bound);
    }
    for (int col = 0; col < dd; ++col) {
      double s = 0.0;
      for (int j = 0; j < d; ++j) s += U[j][col] * c[j];
      subc[col] = s;
    }
    const double sub_bound = 2.0 * (std::sqrt(static_cast<double>(d)) * bound + std::sqrt(nx0));
    if (solve(dd, subc, subA, subb, m, sub_bound, y) == SmallLpStatus::kInfeasible) return SmallLpStatus::kInfeasible;
    for (int j = 0; j < d; ++j) {
      double s = x0[j];
      for (int col = 0; col < dd; ++col) s += U[j][col] * y[col];
      x[j] = s;
    }
  }
  return SmallLpStatus::kOptimal;
}

}  // namespace

SmallLpStatus maximizeSmallLp(int d, const double* c, const double* A, const double* b, int n, double bound,
                              double* x) {
  if (d < 1 || d > kD || n < 0 || n > kSmallLpMaxRows || !(bound > 0.0)) return SmallLpStatus::kInfeasible;
  return solve(d, c, A, b, n, bound, x);
}

}  // namespace detail
}  // namespace kinojgm
