#pragma once
/// @file
/// KinoRs: the kinodynamic route search baseline of the KinoJGM paper, i.e. the
/// hybrid-state A* of Zhou et al. 2019, "Robust and efficient quadrotor trajectory
/// generation for fast autonomous flight" (Sec. III), as published in
/// HKUST-Aerial-Robotics/Fast-Planner (path_searching/src/kinodynamic_astar.cpp) and
/// configured by its launch file (plan_manage/launch/kino_algorithm.xml).

#include <cstdint>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/search/detail/search_core.hpp"
#include "kinojgm/search/map_concept.hpp"
#include "kinojgm/search/route.hpp"
#include "kinojgm/search/search_params.hpp"
#include "kinojgm/search/search_result.hpp"

namespace kinojgm {

/// Fast-Planner's kinodynamic A*, templated on the map (see IsSearchMap).
///
/// The algorithm, faithful to kinodynamic_astar.cpp (search()):
/// - State (p, v); motion primitives hold an input u from the grid
///   {-a_max, -a_max/2, 0, a_max/2, a_max}^3 (KinoRsParams::accel_levels) for
///   tau = max_tau = 0.6 s: p' = p + v tau + u tau^2 / 2, v' = v + u tau.
///   The first expansion applies the grid over init_durations durations up to
///   init_max_tau = 0.8 s (see KinoRsParams::init_durations for why it is the grid).
/// - Edge cost (|u|^2 + w_time) tau, w_time = 10.
/// - Heuristic: lambda_heu (1 + tie_breaker) J*, J* the closed-form double-integrator
///   OBVP cost (obvpHeuristic(): the quartic in T, with Fast-Planner's lower bound
///   T >= |dp|_inf / (v_max / 2)); lambda_heu = 5, tie_breaker = 1.0001.
/// - Closed and open sets keyed on the position voxel at SearchParams::resolution
///   (0.1 m, resolution_astar). Static mode only (no time dimension).
/// - Per child, in Fast-Planner's order: end inside the map window; not in a closed
///   voxel; velocity limit at the end of the primitive (enough: |v(t)| is convex in t
///   under constant acceleration); not in the parent's voxel; collision-free; only then
///   the heuristic; then siblings ending in the same voxel keep the lower f, and an open
///   node of an earlier expansion is replaced when the new g is lower. (One shortcut
///   Fast-Planner lacks: a child whose voxel holds an open node of an earlier expansion
///   with no greater g is dropped before its collision check, as it would be after.)
/// - When the popped node's voxel is within ceil(shot_distance / resolution) voxels of
///   the goal's on every axis, the analytic shot (the OBVP cubic over the heuristic's
///   optimal time, Zhou et al. Sec. III-B) is tried; success ends the search.
///
/// Deliberate departures, all documented:
/// 1. The shot checks the velocity and acceleration limits (Fast-Planner computes and
///    then ignores them: the check is commented out in computeShotTraj). Checked, the
///    heuristic's time-optimal duration T* (w_time = 10) usually needs more than a_max
///    to stop at the goal, so the shot also tries T* (1 + k / 4), k = 1..8, and takes
///    the first that passes (detail::tryShot); without this the checked search almost
///    never ends.
/// 2. The search honours SearchParams::time_budget and returns the best partial route
///    (to the expanded node nearest the goal) with kTimeout; likewise the work bound
///    SearchParams::max_expansions, with kMaxIterations.
/// 3. Fast-Planner stops with NEAR_END (a route that merely ends near the goal) when
///    the shot fails; a Route's kOk promises to end at the goal, so we keep searching
///    instead (the node is expanded and the shot is tried again from later nodes).
/// 4. Collision checks sample each primitive at most half a map voxel apart instead of
///    check_num = 5 samples per primitive, so that no voxel is stepped over (5 samples
///    of a 0.6 s primitive at 3 m/s are 0.36 m apart, and its routes can collide).
///    KinoRsParams::primitive_samples = 5 gives Fast-Planner's sampling, for the
///    Table I baseline; the analytic shot is checked densely in either mode.
/// 5. Fast-Planner changes f of nodes already in its std::priority_queue (which breaks
///    the heap order); we push a new entry and skip stale ones (lazy decrease-key).
/// 6. Limits in the Euclidean norm by default (LimitNorm); kPerAxis is Fast-Planner's.
/// 7. No planning horizon (Fast-Planner's horizon = 7 m serves receding-horizon
///    replanning; the route search of the paper's Table I is global).
/// 8. A start above v_max is accepted (Fast-Planner issue #184): see
///    SearchParams::overspeed_decay.
///
/// By default KinoRs is disturbance-blind: its primitives take u as the kinematic
/// acceleration and limit |u| (or |u_i|) by a_max. The disturbance e_f given to search()
/// is only used to record each segment's commanded acceleration a - e_f in the route,
/// which may then exceed a_max (the paper's argument for Kino-JSS). With
/// KinoRsParams::disturbance_aware (Wu et al. 2021's external-force-aware search, the
/// Table II baseline) u is the commanded acceleration instead: every primitive moves
/// with u + e_f and the shot is checked on |a - e_f|, so the whole route keeps
/// |a - e_f| <= a_max, the limit LocalPlanner::checkSafe() holds committed routes to.
///
/// Cost: one expansion propagates 125 primitives (500 at the first), each checked at
/// about |v| tau / (resolution_map / 2) map samples (or KinoRsParams::primitive_samples).
/// No allocation per search after the first (the node pool, voxel table and heap are
/// sized at construction, the result's route keeps its storage). Not thread-safe: use one KinoRs per thread.
template <class Map>
class KinoRs {
  static_assert(IsSearchMap<Map>::value,
                "KinoRs<Map>: Map needs isFree(const Vec3&, bool), resolution() and inWindow(const Vec3&)");

 public:
  using MapType = Map;

  /// Keeps a reference to `map` (which must outlive the searcher; it may change between
  /// searches, e.g. a sliding VoxelMap) and allocates the workspace.
  /// @throws std::invalid_argument with SearchParams::validate()'s message.
  explicit KinoRs(const Map& map, const SearchParams& params = SearchParams{});

  const SearchParams& params() const { return params_; }
  /// Points the searcher at another map of the same type.
  void setMap(const Map& map) { map_ = &map; }

  /// Searches a route from `start` to `goal` (goal.v is the velocity to arrive with;
  /// |goal.v| <= v_max). `disturbance` (e_f [m/s^2]) is only recorded, or with
  /// KinoRsParams::disturbance_aware propagated (see the class comment). Writes everything into *out, reusing its
  /// storage, and returns out->status.
  Status search(const KinoState& start, const KinoState& goal, const Vec3& disturbance, SearchResult* out);

  /// Convenience: a route to `goal` at rest, by value.
  SearchResult search(const KinoState& start, const Vec3& goal, const Vec3& disturbance = Vec3::Zero());

  /// The input grid (kinematic accelerations of the regular expansions) [m/s^2].
  const std::vector<Vec3>& inputs() const { return inputs_; }

 private:
  const Map* map_;
  SearchParams params_;
  std::vector<Vec3> inputs_;
  std::vector<double> init_durations_;
  detail::SearchWorkspace ws_;
};

}  // namespace kinojgm

#include "kinojgm/search/kino_rs-inl.hpp"
