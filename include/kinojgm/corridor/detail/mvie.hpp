#pragma once
/// @file
/// The maximum-volume ellipsoid inscribed in a polytope {x : a_i'x <= b_i}, the
/// second half of FIRI's iteration (Wang et al. 2022, Sec. V). Internal: not part of
/// the public API.
///
/// The ellipsoid is E = {L u + d : |u| <= 1} with L lower triangular, positive
/// diagonal (every ellipsoid has exactly one such L: the Cholesky factor of its shape
/// matrix L L'), so that log det L = sum_j log L_jj and E lies in face i iff
/// |L'a_i| <= b_i - a_i'd, a second-order cone in (L, d). The problem
///   maximise log det L  subject to  |L'a_i| <= b_i - a_i'd  (i < n)
/// is then convex in the 9 numbers (d, L), and is solved by a log-barrier path
/// following method with Newton steps (Boyd & Vandenberghe, Convex Optimization,
/// Sec. 11.3): minimise t (-log det L) - sum_i log((b_i - a_i'd)^2 - |L'a_i|^2) for
/// t = t0 nu, mu t0 nu, mu^2 t0 nu, ... (nu = 2 n + 3, bounding the barrier's
/// parameter) until nu / t, a bound on the gap in log det L (hence on the relative
/// volume error), is below the tolerance. Every iterate is strictly inside: the result is always an inscribed
/// ellipsoid, whatever the iteration bound stopped.

#include "kinojgm/core/types.hpp"

namespace kinojgm {
namespace detail {

/// Most faces solveMvie() accepts.
inline constexpr int kMvieMaxFaces = 96;

/// Iteration bounds and tolerance of solveMvie().
struct MvieOptions {
  int max_newton{80};       ///< Most Newton steps over all barrier stages, >= 1.
  double gap_tol{1e-3};     ///< Stop when the log-det gap bound nu / t is below this, > 0.
  /// Factor of t between stages, > 1. (FIRI uses 30 with t0_factor 4 and a 1e-2 gap:
  /// the fewest Newton steps on the benchmark's polytopes, 17.8 per polytope against
  /// 22.7 with these defaults; for tight gaps such long steps between stages can need
  /// many more Newton steps.)
  double mu{12.0};
  double t0_factor{1.0};    ///< First t = t0_factor * nu, > 0.
  double newton_tol{1e-7};  ///< A stage ends when half the squared Newton decrement is below this.
};

/// Outcome of solveMvie().
struct MvieResult {
  Vec3 d{Vec3::Zero()};      ///< Centre [m].
  Mat3 L{Mat3::Identity()};  ///< Lower-triangular factor: E = {L u + d : |u| <= 1}.
  int newton{0};             ///< Newton steps taken.
  bool converged{false};     ///< The gap tolerance was reached within max_newton.
};

/// Volume of {L u + d : |u| <= 1} [m^3]: 4/3 pi |det L|.
double ellipsoidVolume(const Mat3& L);

/// Largest slack scale: the largest s in (0, 1] with {s L u + d} inside every face
/// (0 when d is not strictly inside). O(n).
double inscribedScale(const Vec3* a, const double* b, int n, const Vec3& d, const Mat3& L);

/// The maximum-volume inscribed ellipsoid of {x : a_i'x <= b_i, i < n}, started from
/// (d0, L0) (L0 lower triangular with positive diagonal, strictly inside every face:
/// see inscribedScale()). False (and *out untouched) for n > kMvieMaxFaces, a start
/// that is not strictly inside, or non-finite data; true otherwise, with out->L, out->d
/// strictly inscribed (the last iterate) and out->converged telling whether the
/// tolerance was met. Cost: about n * 100 flops plus a 9 x 9 Cholesky factorisation per
/// Newton step; no heap allocation.
bool solveMvie(const Vec3* a, const double* b, int n, const Vec3& d0, const Mat3& L0, const MvieOptions& opt,
               MvieResult* out);

}  // namespace detail
}  // namespace kinojgm
