#pragma once
/// @file
/// MpcOptions: horizon, cost weights, constraint settings and solver settings of the
/// multiple-shooting MPC.

#include <Eigen/Core>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/mpc/riccati_ipm.hpp"

namespace kinojgm {

/// Diagonal least-squares weights on the error to the reference. The cost of one
/// stage is 1/2 sum_i w_i e_i^2 over the 12 error components (see Mpc). Units are the
/// inverse squares of the error's units.
struct MpcWeights {
  Vec3 position{200.0, 200.0, 300.0};  ///< On p - p_ref [1/m^2].
  Vec3 velocity{5.0, 5.0, 5.0};        ///< On v - v_ref [s^2/m^2].
  /// On the attitude error 2 sgn(w_e) vec(q_ref^-1 (x) q) [1/rad^2]; the yaw entry is
  /// what holds the heading (the thrust needs only roll and pitch).
  Vec3 attitude{2.0, 2.0, 10.0};
  Vec3 body_rate{0.5, 0.5, 0.5};       ///< On w - w_ref [s^2/rad^2].

  /// Ok, or kInvalidArgument if a weight is negative or not finite.
  Check validate() const;
};

/// Options of Mpc. Defaults follow the paper (N = 20, T_s = 50 ms, 13 states, 4
/// rotor thrusts) and weights tuned for the hummingbird of QuadrotorParams on
/// trajectories up to 3 m/s; every field is documented with its unit.
struct MpcOptions {
  /// Number of shooting intervals N, in [1, kMaxHorizon].
  int horizon{20};
  /// Resource limit on the horizon: every buffer of Mpc (states, inputs, QP
  /// stages, Riccati workspace) grows linearly with N, so validate() refuses an N
  /// above 1000 (50 s at T_s = 50 ms) before anything is allocated.
  static constexpr int kMaxHorizon = 1000;
  double dt{0.05};          ///< Shooting interval T_s [s] (one RK4 step each).
  MpcWeights stage_weights{};     ///< State weights of stages 0..N-1.
  /// State weights of the terminal stage N (heavier, standing in for the cost beyond
  /// the horizon).
  MpcWeights terminal_weights{Vec3(600.0, 600.0, 900.0), Vec3(15.0, 15.0, 15.0), Vec3(6.0, 6.0, 30.0),
                              Vec3(1.5, 1.5, 1.5)};
  /// Weight on u - u_hover per rotor [1/N^2] (the cost on inputs relative to hover).
  double input_weight{1.0};

  /// Speed bound |v| <= max_speed [m/s], soft; <= 0 or infinite disables it.
  double max_speed{0.0};
  /// Tilt bound [rad]: with b = R e_z the body z axis in the world, the four rows
  /// +-b_a - tan(max_tilt / 2) (1 + b_z) <= s (a = x, y), soft. Each says that the
  /// tilt of b seen in the world xz (yz) plane, atan2(b_x, b_z), is within max_tilt
  /// (half-angle form, valid up to a flip: the rows stay violated past 90 deg, unlike
  /// a bound on |b_xy|); the tilt itself is at most max_tilt about a world axis and
  /// 2 atan(sqrt(2) tan(max_tilt / 2)) on a diagonal (58.6 deg for 45 deg). Linear
  /// rows in b rather than one cone because a cone's linearisation has no gradient at
  /// a level attitude, so a real-time iteration from hover would not see the bound.
  /// In [0, pi/2); 0 disables it. Without it, a stage constraint that the plan can
  /// only keep by a violent manoeuvre (a corridor face it is about to cross, a large
  /// step in the reference) is kept by tilting the vehicle past 80 deg with the
  /// collective thrust far below hover, and it falls (docs/BENCHMARKS.md, "the
  /// sinking"). acos(m g / (4 T_max)) is the largest tilt at which the rotors can
  /// still hold altitude (73 deg for the default hummingbird).
  double max_tilt{0.0};
  /// Bound on the body roll and pitch rates, |w_x|, |w_y| <= max_tilt_rate [rad/s],
  /// soft, four rows; 0 disables it (>= 0). The tilt bound alone does not hold on a
  /// vehicle that already turns fast: at 10 rad/s the attitude moves 30 deg in one
  /// interval, whatever the thrusts, so the plan overshoots the tilt bound at stage 1.
  double max_tilt_rate{0.0};
  /// Exact (L1) penalty on the slacks of the tilt and tilt-rate rows [cost per unit],
  /// >= 0 (their quadratic penalty is soft_l2_penalty). Higher than soft_l1_penalty by
  /// default: when a corridor face and the attitude bounds conflict, the vehicle
  /// should rather leave the corridor by a few centimetres than fall.
  double attitude_l1_penalty{1e4};
  /// Most faces a per-stage position polytope A p <= b may have (storage is sized
  /// once for it, with the speed row and the four tilt and four rate rows), >= 0.
  int max_polytope_faces{24};
  /// Exact (L1) penalty on every soft-constraint slack [cost / unit of violation]. The
  /// soft problem has the hard problem's solution whenever that is feasible and this
  /// exceeds the constraints' multipliers. Measured trade-off (corridor test, 2.5 m/s
  /// along the faces): 1e3 keeps the true plant within 8 cm of the polytope; 1e4 and
  /// more make the one-QP-per-step closed loop fragile (excursions of 0.5 m, and
  /// divergence at 1e5), because the real-time iteration then acts on linearisations
  /// far from the optimum.
  double soft_l1_penalty{1e3};
  /// Quadratic penalty on every slack [cost / unit^2], > 0 (keeps the QP strictly
  /// convex in the slacks).
  double soft_l2_penalty{1e2};

  /// QP solver options of the real-time iteration.
  RiccatiIpmOptions qp{defaultQpOptions()};
  /// Warm-start the QP duals of a real-time iteration from the previous (shifted)
  /// solution. Off by default: measured, it does not save iterations on the
  /// quadrotor problem (see docs/BENCHMARKS.md), while a cold start is more robust.
  bool qp_warm_start{false};

  /// Full SQP: iteration limit, >= 1.
  int sqp_max_iterations{100};
  /// Full SQP: tolerance on the Lagrangian gradient (inf-norm), relative to the NLP's
  /// dual scale max(1, |grad f|_inf, soft_l1_penalty) (as the QP's, see RiccatiIpmOptions).
  double sqp_tol_stat{1e-6};
  double sqp_tol_eq{1e-8};    ///< Full SQP: tolerance on the shooting gaps (inf-norm, absolute).
  double sqp_tol_ineq{1e-8};  ///< Full SQP: tolerance on the input-bound violation (absolute).
  /// Full SQP: tolerance on complementarity (max lam * slack), relative like sqp_tol_stat.
  double sqp_tol_comp{1e-7};
  double line_search_armijo{1e-4};   ///< Sufficient-decrease constant of the merit line search, in (0, 0.5).
  double line_search_min_step{1e-4}; ///< Smallest step before kNotConverged, in (0, 1).

  /// Wall-time budget of one call [s]; past it the call returns kTimeout with the best
  /// plan so far. <= 0: none.
  double time_budget_s{0.0};

  /// Ok, or kInvalidArgument naming the first invalid field.
  Check validate() const;

  /// The QP options the real-time iteration uses by default (absolute tolerances
  /// matched to the default weights).
  static RiccatiIpmOptions defaultQpOptions();
};

}  // namespace kinojgm
