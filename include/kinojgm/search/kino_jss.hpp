#pragma once
/// @file
/// KinoJss: the Kinodynamic Jump Space Search (Kino-JSS) of Wang, O'Keeffe, Qian and
/// Boyle, "KinoJGM: A framework for efficient and accurate quadrotor trajectory
/// generation and tracking in dynamic environments" (Sec. III, Algorithms 1-3). The
/// authors' public code ships Fast-Planner's kinodynamic A* only; this is an
/// implementation from the paper's description, with every interpretation below.

#include <cstdint>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/search/detail/geodesic_guide.hpp"
#include "kinojgm/search/detail/search_core.hpp"
#include "kinojgm/search/map_concept.hpp"
#include "kinojgm/search/route.hpp"
#include "kinojgm/search/search_params.hpp"
#include "kinojgm/search/search_result.hpp"

namespace kinojgm {

/// Kino-JSS, templated on the map (see IsSearchMap).
///
/// Kino-JSS keeps KinoRs's hybrid-state best-first search (state (p, v), closed and
/// open sets on the position voxel, the OBVP heuristic, the analytic shot near the
/// goal) and changes what an expansion generates, in the manner of Jump Point Search
/// (Harabor and Grastien 2011) lifted to kinodynamic motions: a small goal-directed
/// motion set, disturbance-corrected; no open-set entry for states with no obstacle
/// around (the search jumps on from them); extra motions only where obstacles force
/// them. The parts, by the paper's names, with our reading of each:
///
/// **Algorithm 1 (the main loop).** Pop the node of least f; if nearGoal (within
/// KinoJssParams::shot_radius of the goal, Euclidean) try the analytic shot and return
/// on success; else close the node and run JSSMotion on it. The budget
/// (SearchParams::time_budget) is checked at every pop: kTimeout with the best partial
/// route (to the expanded node nearest the goal), as KinoRs; so is the work bound
/// (SearchParams::max_expansions, counted over all stages): kMaxIterations with the
/// best partial route of the current stage. An exhausted open set is
/// not a proof in a hybrid A* (closed voxels and dominance discard states), so it
/// escalates instead of giving up, in stages, each a fresh search from the start:
/// stage 0 plain (the OBVP heuristic), stage 1 guided (see "heuristic"; also entered
/// after guide_after_expansions expansions), stage 2 guided with the fine closed set
/// (SearchParams::resolution, 0.1 m), stage 3 with the escape motions at every node
/// (see "escape motions"). kNoPath when the last stage empties, or at once
/// when the guide proves the goal cut off from the start. (On Table I's densest
/// forests about 2 % of the solvable queries need stage 1 or 2 after an empty open
/// set.)
///
/// **JSSMotion / motionSet (Algorithm 2, the motion set).** Our reading of "a pyramid
/// around the direction to the goal and the current velocity": the pyramid is a set of
/// velocity targets around the goal direction g, reached from the current velocity v:
/// - targets v_t = s d for the 7 directions d in {g; g tilted by the half-angle theta
///   (pyramid_half_angle) left, right, up and down; g tilted by 2 theta left and right
///   (the horizontal wings, as obstacles of forests are vertical)}, with the speed
///   s = min(cruise_speed_fraction v_max, sqrt(2 approach_deceleration |goal - p|))
///   (slow enough to stop at the goal);
/// - for each target the kinematic acceleration a = lambda (v_t - v) / tau, lambda in
///   (0, 1] the largest value keeping the commanded acceleration |a - E_f| within
///   a_max - 3 sigma (so that the noise below rarely pushes it out), and a second level
///   at half that acceleration (14 motions);
/// - a brake motion towards v_t = 0 (same scaling) and, when moving, a coast
///   (kinematic a = 0): 16 motions in all, where KinoRs has 125.
/// Each motion is corrected by the estimated disturbance plus Gaussian noise,
/// m_cor = m_i + E_fcor with E_fcor = E_f + n, n ~ N(0, sigma^2 I) drawn per motion
/// from a seeded Rng (disturbance_noise_sigma; the generator restarts from
/// KinoJssParams::seed at every search): m_i = a - E_f is the nominal commanded
/// acceleration, m_cor = a + n the kinematic one the route follows and m_i + n the
/// commanded one it records, so the route anticipates the wind (it moves as a vehicle
/// commanding m_i under E_fcor would).
///
/// **JSSNeighbor and posToMotion (forced neighbours).** Only for nodes where
/// checkOccupiedAround holds. The candidates are the 26 lattice directions delta in
/// {-1, 0, 1}^3 \ {0} at neighbor_distance r_n: q = p + r_n delta / |delta|. A candidate
/// is blocked when the straight segment p -> q is not free (sampled every voxel: this
/// only classifies; the motion to a forced neighbour is checked like any other).
/// A free candidate is a forced neighbour when a lattice-adjacent direction
/// (|delta' - delta|_inf = 1) is blocked (it lies beside an obstacle), it is not the
/// natural neighbour (the lattice direction nearest the travel direction, which the
/// straight continuation reaches anyway) and it is not behind the travel direction
/// (direction . t >= -0.25, t the unit velocity, or g at rest). posToMotion gives the
/// constant acceleration reaching q from (p, v) in tau_f: a = 2 (q - p - v tau_f) /
/// tau_f^2, tau_f the first of {tau, 1.5 tau, 2 tau} whose motion passes checkFea (a
/// forced neighbour is often unreachable in tau from a standstill). These motions are
/// corrected and noised like the pyramid's.
///
/// **Escape motions (our addition; KinoJssParams::escape_motions).** The pyramid only
/// points within about 70 degrees of the goal, and the forced neighbours only cover
/// directions not behind the travel direction. From rest that is enough, but a replan
/// starts from the vehicle's current motion, often fast and close to an obstacle, and
/// there the way out may lie behind, or need a short hard brake. So the root, when
/// checkOccupiedAround holds, also gets KinoRs's full input grid (accel_levels^3
/// commanded accelerations, projected into the a_max - 3 sigma ball, each held over
/// every one of KinoRsParams's init durations), disturbance-corrected and noised like
/// the pyramid; and the last escalation stage gives every node that grid over tau.
/// The search is then never less complete than the baseline's motion set: on random
/// forests, replanning from states along a route (and with the velocity turned by 90
/// degrees) succeeds whenever KinoRs does (tests/search_test.cpp; without escape
/// motions two of those queries fail). Off, the motion set is the paper's.
///
/// **checkFea.** The commanded acceleration |m_cor - E_f| <= a_max and the speed <=
/// v_max over the whole primitive: under constant acceleration |v(t)| is convex in t,
/// so its maximum is at an end, and the start end is the (feasible) parent; hence the
/// end-speed test is exact for the whole primitive. An over-speed start decays as in
/// SearchParams::overspeed_decay. A motion failing checkFea is dropped.
///
/// **Algorithm 2, line 5.** The paper reads `inClose(child)` where `!inClose(child)`
/// is meant: a propagated child whose voxel is closed is dropped, otherwise it goes on
/// to KinoJSSRecursion. Also dropped, as in KinoRs: children in the parent's own voxel
/// (no progress), children whose voxel holds an open node at least as cheap (the
/// hybrid A*'s position-voxel dominance), colliding children (every primitive is
/// checked on the map at most half a voxel apart) and children leaving the window.
///
/// **KinoJSSRecursion (Algorithm 3).** checkOccupiedAround(p): any of the 52 probes
/// p + k/2 r_o u (k = 1, 2; u the 26 unit lattice directions; r_o =
/// occupied_check_radius) is not free in the map. A child with an occupied cell around
/// it, or nearGoal, or at the recursion bounds (max_jump_depth jumped states or
/// max_jump_length metres jumped in the chain) enters the open set with
/// g = parent g + the edge costs of its chain, f = g + heuristic (its forced neighbours
/// are generated when it is expanded). A child with no occupied cell around is not
/// inserted: the search jumps on from it along its natural continuation, which, as
/// JPS's straight continuation, keeps the motion: the same nominal commanded
/// acceleration m_i (corrected with a fresh noise draw, so that the noise is a random
/// walk along the chain, not a bias held over it) while that stays feasible and does
/// not reverse the velocity, else a coast (nominal kinematic a = 0, i.e. m = -E_f);
/// when the continuation fails checkFea or collides, the child is inserted instead.
/// Jumped states are recorded (the route passes through them) but never enter the open
/// or closed sets. Edge cost of every segment: (|m|^2 + w_time) tau, m the commanded
/// acceleration (the effort the vehicle spends, disturbance included).
///
/// **The heuristic** (the paper says only "cost = parent cost + edge cost +
/// heuristic"): lambda_heu (1 + tie_breaker) J*, J* the disturbance-aware OBVP estimate
/// (obvpHeuristic() with E = E_f: the exact minimum of the integral of |a - E_f|^2 +
/// w_time T for the double integrator, so that drifting with the wind is not mistaken
/// for a saving). Dense forests have dead-end pockets this Euclidean estimate cannot
/// see (at 499 obstacles the shortest geometric path is often 1.5-2 times the straight
/// line), and a search that has to flood a pocket at 0.2 m x 3D resolution runs out of
/// any budget. So when the plain search has not reached the goal after
/// guide_after_expansions expansions, it restarts guided: the displacement in J* is
/// stretched to the geodesic distance of a coarse geodesic guide (the "holonomic with
/// obstacles" heuristic of hybrid A*, Dolgov et al. 2008): an A* from the goal towards
/// the start over cells of guide_cell_voxels^3 voxels split into their connected
/// components, which has exactly the connectivity of the map's free voxels (no leaks
/// through thin walls, no closed narrow gaps), stopped once every cell within
/// guide_stretch * d(start) + guide_margin is settled. States the guide proves cut off
/// from the goal are pruned, and a start so cut off gives kNoPath at once. (A restart,
/// not a re-ranking: the first attempt's closed voxels, reached with whatever velocity,
/// would block the corridors the guided search needs.) guide_cell_voxels = 0 gives the
/// plain, paper-literal search.
///
/// **Closed set.** On the position voxel at KinoJssParams::resolution (0.2 m; 0 uses
/// SearchParams::resolution) in stages 0 and 1: a node stands for a whole jump chain
/// and the pyramid already spreads the motions, and the coarser set holds 8 times
/// fewer states per pocket volume; stages 2 and 3 use the fine SearchParams::resolution.
///
/// **nearGoal and the shot.** As KinoRs's checked shot: the OBVP cubic to the goal over
/// the (disturbance-aware) heuristic's optimal time, or longer (see tryShot);
/// accepted when its speed stays within v_max, its commanded acceleration |a(t) - E_f|
/// within a_max (both exact) and it is collision-free (half-voxel samples).
///
/// Result: the same SearchResult as KinoRs; every segment records its commanded
/// acceleration a - E_f, which stays within a_max. Node pool, voxel table, heap and
/// guide are sized at construction; the only allocation in a search is the noise
/// cache's growth (doubling, up to KinoJssParams::noise_cache_draws), in a search that
/// draws more noise than every earlier one. Not thread-safe: use one KinoJss per thread.
///
/// **Cost per expansion** (docs/BENCHMARKS.md, issue 11): the forced-neighbour
/// classification is lazy (only the candidates and their lattice neighbours are
/// classified, each at most once), the noise stream is replayed from its cache, and the
/// pyramid's angles are computed once; none changes a route or an expansion, only
/// SearchStats::collision_checks (fewer map queries).
template <class Map>
class KinoJss {
  static_assert(IsSearchMap<Map>::value,
                "KinoJss<Map>: Map needs isFree(const Vec3&, bool), resolution() and inWindow(const Vec3&)");

 public:
  using MapType = Map;

  /// Keeps a reference to `map` (which must outlive the searcher) and allocates the
  /// workspace.
  /// @throws std::invalid_argument with SearchParams::validate()'s message, or when
  /// 3 disturbance_noise_sigma >= a_max.
  explicit KinoJss(const Map& map, const SearchParams& params = SearchParams{});

  const SearchParams& params() const { return params_; }
  /// Points the searcher at another map of the same type.
  void setMap(const Map& map) { map_ = &map; }

  /// Searches a route from `start` to `goal` (goal.v the arrival velocity, |goal.v| <=
  /// v_max) under the estimated disturbance acceleration `disturbance` (E_f [m/s^2],
  /// world frame; zero for none). Writes into *out, reusing its storage; returns
  /// out->status.
  Status search(const KinoState& start, const KinoState& goal, const Vec3& disturbance, SearchResult* out);

  /// Convenience: a route to `goal` at rest, by value.
  SearchResult search(const KinoState& start, const Vec3& goal, const Vec3& disturbance = Vec3::Zero());

 private:
  /// One candidate motion over tau: m is the nominal commanded acceleration m_i,
  /// a = m + E_f + n the kinematic one (E_fcor = E_f + n), a_cmd = a - E_f = m + n.
  struct Motion {
    Vec3 m;
    Vec3 a;
    Vec3 a_cmd;
    double tau;
  };
  void pyramidMotions(const Vec3& p, const Vec3& v, const Vec3& goal_p, const Vec3& e_f);
  void forcedMotions(const Vec3& p, const Vec3& v, const Vec3& goal_p, const Vec3& e_f, SearchStats* st);
  void escapeMotions(const Vec3& e_f, bool root);
  bool occupiedAround(const Vec3& p, SearchStats* st) const;
  bool feasible(const Vec3& v, const Vec3& a, const Vec3& a_cmd, double tau) const;
  /// The next draw of the disturbance noise n ~ N(0, sigma^2 I): the stream restarts
  /// from KinoJssParams::seed at every restart, so its draws are the same sequence in
  /// every search. The first KinoJssParams::noise_cache_draws draws are kept (grown on
  /// first use) and replayed; past them the generator runs on (resumed from its state
  /// after the last cached draw). Bit-identical to drawing every value from a freshly
  /// seeded Rng.
  Vec3 nextNoise();
  /// Rewinds the noise stream to its first draw (what re-seeding the Rng would do).
  void rewindNoise() { noise_pos_ = 0; }

  const Map* map_;
  SearchParams params_;
  detail::SearchWorkspace ws_;
  detail::GeodesicGuide guide_;
  Rng rng_;                    ///< The noise generator, positioned after draw noise_drawn_.
  Rng rng_after_cache_;        ///< Its state after the last cached draw.
  std::vector<Vec3> noise_;    ///< The stream's first draws (at most noise_cache_draws).
  std::size_t noise_pos_{0};   ///< Index of the next draw of the current search.
  std::size_t noise_drawn_{0}; ///< Draws rng_ has produced since it was seeded.
  std::uint32_t adjacent_[26]{};  ///< Bit j: lattice direction j is a lattice neighbour of i (j != i).
  double pyramid_cs_[4]{};        ///< cos, sin of the pyramid's half angle, and of twice it.
  std::vector<Motion> motions_;
  std::vector<Vec3> lattice_;  ///< The 26 unit lattice directions.
  std::vector<Vec3> escape_inputs_;      ///< KinoRs's input grid, commanded, a_max - 3 sigma.
  std::vector<double> escape_durations_; ///< KinoRs's init durations (the root's escape set).
  std::vector<Vec3i> lattice_int_;
};

}  // namespace kinojgm

#include "kinojgm/search/kino_jss-inl.hpp"
