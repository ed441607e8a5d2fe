// Maximum-volume inscribed ellipsoid by a log-barrier Newton method (see mvie.hpp).
#include "kinojgm/corridor/detail/mvie.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

namespace kinojgm {
namespace detail {
namespace {

using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

// x = (d_0, d_1, d_2, L00, L10, L11, L20, L21, L22).
constexpr int kDiag[3] = {3, 5, 8};
// For the l-entries (x[3 + p]): which component of w = L'a they feed and which
// component of a multiplies them: w_row[p] += x[3 + p] * a[col[p]].
constexpr int kWRow[6] = {0, 0, 1, 0, 1, 2};
constexpr int kACol[6] = {0, 1, 1, 2, 2, 2};

Vec9 pack(const Vec3& d, const Mat3& L) {
  Vec9 x;
  x << d, L(0, 0), L(1, 0), L(1, 1), L(2, 0), L(2, 1), L(2, 2);
  return x;
}

Mat3 unpackL(const Vec9& x) {
  Mat3 L = Mat3::Zero();
  L(0, 0) = x[3];
  L(1, 0) = x[4];
  L(1, 1) = x[5];
  L(2, 0) = x[6];
  L(2, 1) = x[7];
  L(2, 2) = x[8];
  return L;
}

inline Vec3 wOf(const Vec9& x, const Vec3& a) {
  // w = L'a with L lower triangular.
  return Vec3(x[3] * a[0] + x[4] * a[1] + x[6] * a[2], x[5] * a[1] + x[7] * a[2], x[8] * a[2]);
}

// The barrier objective t (-log det L) - sum log(s^2 - |w|^2); +inf outside.
double objective(const Vec3* a, const double* b, int n, const Vec9& x, double t) {
  double f = 0.0;
  for (const int j : kDiag) {
    if (!(x[j] > 0.0)) return std::numeric_limits<double>::infinity();
    f -= t * std::log(x[j]);
  }
  for (int i = 0; i < n; ++i) {
    const double s = b[i] - a[i].dot(x.head<3>());
    const double g = s * s - wOf(x, a[i]).squaredNorm();
    if (!(s > 0.0) || !(g > 0.0)) return std::numeric_limits<double>::infinity();
    f -= std::log(g);
  }
  return f;
}

}  // namespace

double ellipsoidVolume(const Mat3& L) { return 4.0 / 3.0 * 3.14159265358979323846 * std::abs(L.determinant()); }

double inscribedScale(const Vec3* a, const double* b, int n, const Vec3& d, const Mat3& L) {
  double s = 1.0;
  for (int i = 0; i < n; ++i) {
    const double slack = b[i] - a[i].dot(d);
    if (!(slack > 0.0)) return 0.0;
    const double r = (L.transpose() * a[i]).norm();
    if (r > 0.0) s = std::min(s, slack / r);
  }
  return s;
}

bool solveMvie(const Vec3* a, const double* b, int n, const Vec3& d0, const Mat3& L0, const MvieOptions& opt,
               MvieResult* out) {
  if (out == nullptr || n < 0 || n > kMvieMaxFaces || opt.max_newton < 1 || !(opt.gap_tol > 0.0) || !(opt.mu > 1.0) ||
      !(opt.t0_factor > 0.0))
    return false;
  Vec9 x = pack(d0, L0);
  if (!x.allFinite()) return false;
  const double nu = 2.0 * n + 3.0;  // SOC barriers (2 each) and the three logs of the diagonal
  double t = opt.t0_factor * nu;
  if (!std::isfinite(objective(a, b, n, x, t))) return false;
  int newton = 0;
  bool converged = false;
  for (;;) {
    // Centring: damped Newton on the barrier objective at this t.
    bool centred = false;
    while (newton < opt.max_newton) {
      Vec9 grad = Vec9::Zero();
      Mat9 H = Mat9::Zero();
      for (const int j : kDiag) {
        grad[j] = -t / x[j];
        H(j, j) = t / (x[j] * x[j]);
      }
      for (int i = 0; i < n; ++i) {
        const Vec3& ai = a[i];
        const double s = b[i] - ai.dot(x.head<3>());
        const Vec3 w = wOf(x, ai);
        const double g = s * s - w.squaredNorm();
        const double ig = 1.0 / g;
        // J = grad of g: (-2 s a, -2 w_row[p] a_col[p]).
        Vec9 J;
        J.head<3>() = -2.0 * s * ai;
        for (int p = 0; p < 6; ++p) J[3 + p] = -2.0 * w[kWRow[p]] * ai[kACol[p]];
        grad -= ig * J;
        const double ig2 = ig * ig;
        for (int p = 0; p < 9; ++p) {
          const double jp = ig2 * J[p];
          for (int q = 0; q <= p; ++q) H(p, q) += jp * J[q];
        }
        // - Hess(g) / g: -2 a a' / g on d, +2 (G'G) / g on l (G'G couples entries feeding
        // the same component of w).
        for (int p = 0; p < 3; ++p)
          for (int q = 0; q <= p; ++q) H(p, q) -= 2.0 * ig * ai[p] * ai[q];
        for (int p = 0; p < 6; ++p)
          for (int q = 0; q <= p; ++q)
            if (kWRow[p] == kWRow[q]) H(3 + p, 3 + q) += 2.0 * ig * ai[kACol[p]] * ai[kACol[q]];
      }
      const Eigen::LLT<Mat9, Eigen::Lower> llt(H);  // reads the lower triangle only
      if (llt.info() != Eigen::Success) break;
      const Vec9 dx = -llt.solve(grad);
      const double lambda2 = -grad.dot(dx);
      ++newton;
      if (!(lambda2 >= 0.0) || !dx.allFinite()) break;
      if (0.5 * lambda2 <= opt.newton_tol) {
        centred = true;
        break;
      }
      // Backtracking line search (Armijo, alpha = 0.25) inside the domain.
      const double f0 = objective(a, b, n, x, t);
      double step = 1.0;
      bool moved = false;
      for (int ls = 0; ls < 60; ++ls) {
        const Vec9 xn = x + step * dx;
        const double f = objective(a, b, n, xn, t);
        if (f <= f0 - 0.25 * step * lambda2) {
          x = xn;
          moved = true;
          break;
        }
        step *= 0.5;
      }
      if (!moved) {
        centred = true;  // no progress possible at this precision: as centred as it gets
        break;
      }
    }
    if (!centred) break;
    if (nu / t <= opt.gap_tol) {
      converged = true;
      break;
    }
    t *= opt.mu;
  }
  out->d = x.head<3>();
  out->L = unpackL(x);
  out->newton = newton;
  out->converged = converged;
  return true;
}

}  // namespace detail
}  // namespace kinojgm
