#pragma once
/// @file
/// SearchParams: the limits, budget and discretisation shared by the kinodynamic route
/// searchers, with the algorithm-specific KinoRsParams (Zhou et al. 2019) and
/// KinoJssParams (Wang et al., KinoJGM, Algorithms 1-3).

#include <cstddef>
#include <cstdint>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// Which norm KinoRs applies to its velocity and acceleration limits.
enum class LimitNorm {
  /// |v| <= v_max and |a| <= a_max in the Euclidean norm, the limits of the
  /// benchmark's success test (DESIGN.md) and of KinoJss. Fast-Planner's 5^3 input
  /// grid is kept, each input scaled radially into the a_max ball (so the corner
  /// inputs keep their direction with magnitude a_max). The default, so that the
  /// baseline is held to the same limits it is measured against.
  kEuclidean,
  /// Fast-Planner's literal check: |v_i| <= v_max and inputs |a_i| <= a_max per axis,
  /// so the Euclidean speed and acceleration reach sqrt(3) times the limits.
  kPerAxis,
};

/// Parameters of KinoRs, the kinodynamic A* of Zhou et al. 2019 as published in
/// HKUST-Aerial-Robotics/Fast-Planner (path_searching/kinodynamic_astar.cpp) with the
/// values of its launch file (plan_manage/launch/kino_algorithm.xml).
struct KinoRsParams {
  /// Duration every input is held, search/max_tau [s]. Fast-Planner's time_res = 1
  /// gives the single duration max_tau.
  double max_tau{0.6};
  /// Longest duration of the first expansion, search/init_max_tau [s].
  double init_max_tau{0.8};
  /// The first expansion holds every input for k * init_max_tau / init_durations,
  /// k = 1..init_durations. Fast-Planner's first ("init") expansion holds the start
  /// acceleration for 20 such durations; our states carry no acceleration, so the
  /// first expansion applies the whole input grid over these durations instead.
  int init_durations{4};
  /// Inputs per axis, evenly spaced in [-a_max, a_max]: Fast-Planner's res = 1/2
  /// gives 5 levels, i.e. {-a_max, -a_max/2, 0, a_max/2, a_max}^3 = 125 inputs. Odd, >= 3.
  int accel_levels{5};
  /// Weight of time in the edge cost (|u|^2 + w_time) tau, search/w_time [m^2/s^4 per s].
  double w_time{10.0};
  /// Heuristic weight, search/lambda_heu.
  double lambda_heu{5.0};
  /// Fast-Planner's tie_breaker_ = 1 + 1/10000. Its estimateHeuristic() returns
  /// (1 + tie_breaker_) * J*, so the heuristic is lambda_heu * (1 + tie_breaker) * J*:
  /// an effective weight of about 10 that we keep, to be faithful.
  double tie_breaker{1.0001};
  /// The analytic shot is tried when the popped node's closed-set voxel is within
  /// ceil(shot_distance / resolution) voxels of the goal's on every axis: Fast-Planner's
  /// `tolerance = ceil(1 / resolution_)` for shot_distance = 1 m.
  double shot_distance{1.0};
  /// Norm of the limits, see LimitNorm.
  LimitNorm limit_norm{LimitNorm::kEuclidean};
  /// Collision samples of every motion primitive (not of the analytic shot, which is
  /// always checked densely). 0, the default: as many as keep consecutive samples at
  /// most half a map voxel apart, so no voxel is stepped over; this is what keeps the
  /// routes collision-free against the inflated map (kino_rs.hpp, deviation 4).
  /// N >= 1: N samples at t = k tau / N, k = 1..N, Fast-Planner's check_num (5 in
  /// kinodynamic_astar.cpp). Cheaper per child, but a 0.6 s primitive at 3 m/s then has
  /// samples 0.36 m apart, so it can step over a thin obstacle (or the corner of an
  /// inflated one) and the route may collide. In [0, 1000].
  int primitive_samples{0};
  /// Whether the search accounts for the disturbance e_f given to search(), as the
  /// external-force-aware kinodynamic search of Wu et al. 2021 ("External forces
  /// resilient safe motion planning for quadrotor", RA-L; the paper's Table II
  /// baseline) does: the input grid is then the *commanded* acceleration u (|u| <=
  /// a_max, so the route's |a - e_f| <= a_max), the primitives move with the kinematic
  /// acceleration u + e_f, and the analytic shot is checked on |a - e_f|. false
  /// (Fast-Planner, Zhou et al. 2019): the grid is the kinematic acceleration and e_f
  /// is only recorded (the route's |a - e_f| may exceed a_max). The two coincide when
  /// e_f = 0. Not used with LimitNorm::kPerAxis (per-axis limits stay kinematic).
  bool disturbance_aware{false};

  /// kInvalidArgument for non-finite or non-positive durations, init_durations < 1,
  /// accel_levels even or < 3, w_time < 0, lambda_heu < 0, tie_breaker < 0,
  /// shot_distance < 0, primitive_samples outside [0, 1000].
  Check validate() const;
};

/// Parameters of KinoJss, the Kinodynamic Jump Space Search of the KinoJGM paper
/// (Algorithms 1-3). The interpretation of every parameter is written out in
/// kino_jss.hpp, with the algorithm line it concerns.
struct KinoJssParams {
  /// Duration of every pyramid motion [s] (Algorithm 2's motion duration).
  double tau{0.5};
  /// Weight of time in the edge cost (|m|^2 + w_time) tau, m the commanded acceleration.
  double w_time{10.0};
  /// Heuristic weight: f = g + lambda_heu * (1 + tie_breaker) * J*, J* the same OBVP
  /// estimate as KinoRs (Algorithm 3: "cost = parent cost + edge cost + heuristic").
  double lambda_heu{5.0};
  /// Same role as KinoRsParams::tie_breaker.
  double tie_breaker{1.0001};
  /// Cruise speed of the pyramid's velocity targets, as a fraction of v_max, in (0, 1].
  double cruise_speed_fraction{1.0};
  /// Half-angle of the pyramid's inner ring of directions around the goal direction
  /// [rad], in (0, pi/4].
  double pyramid_half_angle{0.6};
  /// Deceleration the pyramid plans to stop at the goal with [m/s^2], in (0, a_max]:
  /// the speed target is capped by sqrt(2 * approach_deceleration * distance).
  double approach_deceleration{1.0};
  /// Standard deviation of the Gaussian noise added to the disturbance estimate of
  /// every motion, E_fcor = E_f + n, n ~ N(0, sigma^2 I) [m/s^2], >= 0.
  double disturbance_noise_sigma{0.05};
  /// Radius of checkOccupiedAround [m], > 0.
  double occupied_check_radius{1.0};
  /// Distance of the JSSNeighbor candidates (the 26 lattice directions) [m], > 0.
  double neighbor_distance{0.8};
  /// Longest recursion of KinoJSSRecursion (jumped states per chain), >= 0; 0 disables
  /// jumping (every propagated state enters the open set).
  int max_jump_depth{8};
  /// Longest path a chain may jump over [m], > 0.
  double max_jump_length{6.0};
  /// nearGoal radius [m]: the analytic shot is tried for every popped node within it.
  double shot_radius{4.0};
  /// Seed of the disturbance noise; each search restarts the generator from it, so the
  /// same seed gives the identical route.
  std::uint64_t seed{1};
  /// Edge of KinoJss's closed-set voxels [m], > 0; 0 uses SearchParams::resolution.
  /// Coarser than KinoRs's 0.1 m because a KinoJss node stands for a whole jump chain
  /// and the pyramid already spreads the motions (see KinoJss, closed set).
  double resolution{0.2};
  /// The search starts with the plain OBVP heuristic and, after this many expansions
  /// without reaching the goal, restarts with the guided one (0: guided from the
  /// start), so that easy queries never pay for the guide.
  int guide_after_expansions{1000};
  /// Edge of the geodesic guide's cells, in map voxels (see KinoJss, "heuristic"), in
  /// [1, 4]; 0 turns the guide off (the plain OBVP heuristic of KinoRs).
  int guide_cell_voxels{4};
  /// The guide's Dijkstra settles every cell nearer the goal than
  /// guide_stretch * d(start) + guide_margin, then stops; guide_stretch >= 1.
  double guide_stretch{1.0};
  /// See guide_stretch [m], >= 0.
  double guide_margin{5.0};
  /// Escape motions (see KinoJss, "escape motions"): KinoRs's full input grid is added
  /// at the root when obstacles are around it (over KinoRsParams::init_durations) and
  /// at every node of a last escalation stage. false gives the paper-literal motion set.
  bool escape_motions{true};
  /// Largest guide grid (cells over the map window), allocated at construction; a
  /// larger window turns the guide off for that search. >= 1.
  std::size_t guide_max_cells{4000000};
  /// Noise draws kept for replay, in [0, 2^24]: every search restarts the noise stream
  /// from `seed`, so its first draws are the same in every search; up to this many are
  /// stored (24 bytes each, grown on first use, 12 MiB at the default) instead of being
  /// drawn again (Box-Muller: a log and a sincos per pair). Only speed and memory
  /// depend on it: the draws, hence the routes, are bit-identical for every value.
  std::size_t noise_cache_draws{std::size_t{1} << 19};

  /// kInvalidArgument for values outside the ranges above (non-finite included).
  Check validate() const;
};

/// Parameters shared by KinoRs and KinoJss: the paper's limits, the time budget, the
/// closed-set resolution, and each algorithm's own block.
struct SearchParams {
  /// Speed limit [m/s] (the paper's 3 m/s).
  double v_max{3.0};
  /// Limit on the commanded acceleration |a - e_f| [m/s^2] (the paper's 2 m/s^2).
  double a_max{2.0};
  /// Wall-clock budget of one search [s]; past it the search returns kTimeout with the
  /// best partial route. <= 0 means unlimited.
  double time_budget{0.1};
  /// Work bound of one search: the most nodes it may expand, summed over all of
  /// KinoJss's escalation stages. Reaching it returns kMaxIterations with the best
  /// partial route, as an exhausted node pool does; unlike time_budget the outcome does
  /// not depend on machine load, so tests and reproducible benchmarks bound work with
  /// it. 0 (the default) means unlimited. Checked at every pop, after the analytic shot
  /// from the popped node and before its expansion, so a search that succeeds after E
  /// expansions succeeds identically with max_expansions = E. Any value is valid.
  std::size_t max_expansions{0};
  /// Edge of the closed-set voxels (states are deduplicated on their position voxel,
  /// Fast-Planner's resolution_astar) [m], > 0. Collision checks use the map's own
  /// resolution instead.
  double resolution{0.1};
  /// Whether unknown map cells count as free (Fast-Planner's "optimistic" search).
  bool unknown_is_free{true};
  /// Node pool size, allocated once at construction (Fast-Planner's allocate_num);
  /// a search that needs more returns kMaxIterations with its best partial route.
  std::size_t max_nodes{200000};
  /// A start above v_max is accepted (Fast-Planner issue #184: replanning above the
  /// limit must not fail). While the speed is above v_max every primitive must end
  /// with a speed of at most max(v_max, |v0| - overspeed_decay * a_max * tau), so the
  /// excess decays and never grows. In [0, 1].
  double overspeed_decay{0.25};
  KinoRsParams kino_rs;   ///< KinoRs only.
  KinoJssParams kino_jss; ///< KinoJss only.

  /// kInvalidArgument naming the first offending field (non-finite or non-positive
  /// limits and resolution, max_nodes < 2 or > 2^31, overspeed_decay outside [0, 1],
  /// or an invalid algorithm block; KinoJss also needs approach_deceleration <= a_max).
  Check validate() const;
};

}  // namespace kinojgm
