#pragma once
/// @file
/// The double-integrator optimal boundary value problem (OBVP) of Zhou et al. 2019,
/// Sec. III-B (after Mueller et al. 2015): the heuristic of both route searchers and
/// their analytic "one shot" to the goal. Plus the small real-root finder it needs.

#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// Real roots of the polynomial c[0] + c[1] x + ... + c[degree] x^degree, degree <= 4,
/// written ascending into roots[0..count) (count returned, at most `degree`). Leading
/// zero coefficients lower the degree. Roots are bracketed between the real roots of
/// the derivative (found recursively, the quadratic in closed form) inside the Cauchy
/// bound, then polished by safeguarded Newton: every simple real root is found to
/// about 1e-15 relative accuracy, and a double root where the polynomial touches zero
/// is reported once. The zero polynomial has no roots reported. Allocation-free.
int realPolynomialRoots(const double* c, int degree, double* roots);

/// The minimum-time-and-energy cost of the OBVP over a fixed duration T > 0: the
/// optimal integral of |u|^2 for the double integrator from (p0, v0) to (p1, v1) in
/// T, plus w_time T. Per axis (Zhou et al. 2019 Eq. (4)):
///   J(T) = 12 |dp|^2 / T^3 - 12 (v0 + v1).dp / T^2 + 4 (|v0|^2 + v0.v1 + |v1|^2) / T + w_time T,
/// dp = p1 - p0.
double obvpCost(const Vec3& dp, const Vec3& v0, const Vec3& v1, double T, double w_time);

/// The OBVP heuristic of Fast-Planner's estimateHeuristic(): the minimum of J(T) over
/// T >= t_bar = |dp|_inf / (v_max / 2) (Fast-Planner's lower bound on the time to
/// goal), the candidates being t_bar and the positive roots of the quartic dJ/dT T^4 =
///   w_time T^4 - 4 (|v0|^2 + v0.v1 + |v1|^2) T^2 + 24 (v0 + v1).dp T - 36 |dp|^2 = 0.
/// Returns J* and writes the minimiser to *t_opt (if given). For dp = 0 and v0 = v1 = 0
/// returns 0 with T = 0. Allocation-free. Most calls of a search (the derivative
/// quartic with one positive root, i.e. a non-negative discriminant of its derivative)
/// skip the cubic; when the root is below t_bar they skip Newton too.
///
/// With a constant disturbance acceleration E (p'' = u + E, cost the integral of
/// |u|^2 = |a - E|^2 plus w_time T), the minimum-energy trajectory for a fixed T is the
/// same cubic (the energy differs by -2 E.(v1 - v0) + |E|^2 T, both independent of the
/// path), so J_E(T) = J(T) + |E|^2 T + 2 (v0 - v1).E: the same quartic with w_time +
/// |E|^2. `disturbance` = E gives that estimate (KinoJss); zero gives Fast-Planner's.
double obvpHeuristic(const Vec3& dp, const Vec3& v0, const Vec3& v1, double w_time, double v_max,
                     double* t_opt = nullptr, const Vec3& disturbance = Vec3::Zero());

/// The OBVP solution over duration T: the cubic p(t) = p0 + v0 t + a0 t^2 / 2 + j t^3 / 6
/// that meets (p1, v1) at t = T while minimising the integral of |u|^2 (Fast-Planner's
/// computeShotTraj coefficients). T > 0.
struct ObvpCubic {
  Vec3 a0{Vec3::Zero()};    ///< Acceleration at t = 0 [m/s^2].
  Vec3 jerk{Vec3::Zero()};  ///< Constant jerk [m/s^3].
};

/// Coefficients of the OBVP cubic from (p0, v0) to (p1, v1) in T:
///   a0 = 6 (dp - v0 T) / T^2 - 2 (v1 - v0) / T,  jerk = -12 (dp - v0 T) / T^3 + 6 (v1 - v0) / T^2.
ObvpCubic obvpCubic(const Vec3& p0, const Vec3& v0, const Vec3& p1, const Vec3& v1, double T);

}  // namespace kinojgm
