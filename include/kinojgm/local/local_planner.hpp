#pragma once
/// @file
/// LocalPlanner: the whole / safe / committed routes of FASTER (Tordesillas, Lopez and
/// How, T-RO 2021), the second stage of KinoJGM (the paper's Fig. 2), on top of a
/// kinodynamic route searcher (KinoJss by default, KinoRs for the baseline).
///
/// At every replan, with A the plan start (where the committed route will be at
/// t + latency, or the measured state when the vehicle is off its reference):
///
/// 1. **G'**, the next goal on the way to G: a geometric guide (GridAstar over the map,
///    unknown space free) from A towards G (clamped into the window less
///    window_margin), and G' the guide's point `horizon` metres along it (G itself
///    when nearer). When the guide towards G fails (G's side enclosed), the target is
///    turned by +-0.5, 1, 1.5, 2.1 rad about A. G' is stable, so the planner does not
///    dither between two ways around an obstacle: a fresh guide proposes a new G' at
///    every replan, but the current G' is kept unless the guide's way through it
///    (A -> G' -> target) is longer than the fresh guide by more than
///    goal_switch_ratio and goal_switch_margin and G' is still within the horizon
///    along the way (the guide to it, and what is left of the last whole route to it,
///    not longer than horizon by more than those ratios, goal_switch_whole_ratio for
///    the whole route, and the margin); it is replaced at once when it becomes
///    occupied, leaves the window margin, when A comes within refresh_distance of it,
///    or after `goal_failures` replans in a row found no whole route to it. The way
///    through G' is searched first: when it passes the test against the octile
///    distance A -> target (a lower bound of any guide's length), G' stays without
///    the fresh guide, the longest of the three searches.
/// 2. **Whole route** A -> G' at rest: the searcher with unknown space free (its
///    SearchParams copy has unknown_is_free = true), under the disturbance e_f.
/// 3. **Commit point H and safe route.** The whole route is sampled every
///    sample_spacing metres; t_exit is its first sample that is not *safe*: known
///    free in the map's inflated layer and, with unknown_clearance > 0, no unknown
///    voxel within that clearance (UnknownClearance, ramped near the vehicle within
///    the camera's view, see unknown_view_half_angle and setCameraHeading()). When
///    the whole route is safe to its end (it ends at rest at G'), it is committed
///    whole. Otherwise H runs over t_exit - k h_step, k = 1..max_h_candidates (late to
///    early, >= 0), then A itself; for each H the safe route is, first, a straight brake
///    along H's velocity (deceleration brake_deceleration, capped so |a - e_f| <=
///    a_max), else the searcher with unknown space occupied (unknown_is_free = false)
///    from H to S at rest, S the whole route's last safe point before t_exit backed
///    off by safe_goal_backoff. The first H whose safe route passes the safety check
///    wins: the latest H, i.e. the longest optimistic commitment. Rule measured in
///    docs/BENCHMARKS.md (local planner).
/// 4. **Committed route** = the kept piece [t, t + latency] of the previous committed
///    route, the whole route up to H, the safe route, and a rest of hold_duration: it
///    ends at rest in known free space. It replaces the previous committed route only
///    when it passes checkSafe() whole.
///
/// When a replan fails (no G', no whole route, no safe route), the previous committed
/// route is kept while it is still free (it ends at rest in known free space, so
/// following it is safe). When it is blocked (new occupied voxels on it, see
/// committedIsFree()), a safe route from A is tried: a straight brake, a brake along
/// the blocked route's own path (which was checked when it was committed; it stops
/// short of the block whenever the block lies beyond the braking distance), then a
/// search to the previous route's end S and to the failed whole route's last safe
/// point. Only when every one fails checkSafe() is the plan an **emergency brake**
/// (unchecked: the caller may escape instead, see local/escape.hpp), reported in
/// LocalPlan::emergency_brake. It is the brake along the blocked route from the
/// reference at t when that touches no occupied voxel before the straight brake from
/// the measured state does, else the straight brake: a vehicle curving round a trunk
/// when a late-seen one blocks its route would otherwise brake along its tangent, into
/// the trunk it was curving round (a Wu-preset flight with the camera-view rule did).
///
/// **Contract** (checkSafe(), asserted at every replan of the closed-loop tests): the
/// committed route ends at rest; every sample of it, at most sample_spacing apart, is
/// free in the map's inflated layer with unknown space occupied, and keeps the
/// unknown clearance (ramped from the vehicle's position at commit time, in the
/// camera's view only when a heading was given); its rest
/// point has no unknown voxel centre within unknown_rest_clearance (no ramp; the
/// voxels within unknown_clearance of the vehicle's position and no nearer to the
/// rest point than to the vehicle or the route's start exempt); its speed
/// stays within v_max and its commanded acceleration within a_max (up to 1e-6
/// relative). Emergency brakes are the only routes exempt, and they are counted.
///
/// **When to replan** (replanDue()): at once when the committed route is blocked;
/// otherwise when the vehicle nears H (commit_lead) or max_replan_period has passed,
/// not more often than min_replan_period. A fresh optimistic search at every control
/// tick would replace a route passing a trunk on the left by one passing it on the
/// right as the map grows; the demo's seed 1 wandered for 30 s that way.
///
/// Work, not time: every search is bounded by SearchParams::max_expansions (and the
/// guide by GridAstarParams::max_expansions), so one seed gives the same flight on
/// every machine of the same floating-point behaviour; SearchParams::time_budget stays
/// available to users (it is copied to both searchers).
///
/// Requirements: `Map` as for the searchers (search/map_concept.hpp) plus toIndex(p)
/// toCenter(idx) and state(idx) for UnknownClearance and window() (VoxelMap, AltitudeBandMap);
/// `Searcher` constructible from (const Map&, const SearchParams&), with
/// `Status search(const KinoState&, const KinoState&, const Vec3&, SearchResult*)`.
/// Holds a reference to the map, which must outlive it. Not thread-safe. No heap
/// allocation per replan beyond the routes' vectors after the first few replans.

#include <limits>
#include <vector>

#include "kinojgm/local/local_plan.hpp"
#include "kinojgm/local/local_planner_options.hpp"
#include "kinojgm/local/unknown_clearance.hpp"
#include "kinojgm/search/grid_astar.hpp"
#include "kinojgm/search/kino_jss.hpp"
#include "kinojgm/search/search_result.hpp"

namespace kinojgm {

template <class Map, class Searcher = KinoJss<Map>>
class LocalPlanner {
 public:
  using MapType = Map;
  using SearcherType = Searcher;

  /// Builds the two searchers (whole: unknown free; safe: unknown occupied) on `map`
  /// from `search` (its unknown_is_free is overridden) and the guide.
  /// @throws std::invalid_argument with the first invalid option's message (options
  /// or searcher parameters), as the searchers' constructors do.
  LocalPlanner(const Map& map, const SearchParams& search, const LocalPlannerOptions& options = {});

  const LocalPlannerOptions& options() const { return options_; }
  const SearchParams& searchParams() const { return whole_params_; }

  /// One replan at time t [s] from the measured state (p, v), towards the terminal
  /// goal G, under the disturbance acceleration e_f [m/s^2] (world frame). Returns the
  /// plan (also kept, see plan()); the committed route it holds is what the vehicle
  /// must follow from t on (committedReference()).
  const LocalPlan& replan(double t, const KinoState& state, const Vec3& goal, const Vec3& e_f);
  /// Optional first part of replan(t, state, goal, e_f): chooses G' (the guide
  /// searches, often the larger part of a replan's time) and keeps the choice for the
  /// next replan() with the same t, state and goal, which then starts with the whole
  /// route: the same plan as replan() alone, its work split so that a caller can run
  /// the two parts in different control steps. The map must not change in between. A
  /// replan() with other inputs or a second prepare() discard the choice, and the
  /// planner's G' state goes back to what it was before it (so they plan as if it had
  /// not run); reset() discards it too. Non-finite input does nothing (replan() reports
  /// it).
  void prepare(double t, const KinoState& state, const Vec3& goal);

  /// The last replan's result.
  const LocalPlan& plan() const { return plan_; }
  /// Whether a committed route exists (after the first replan that made one).
  bool hasCommitted() const { return has_committed_; }
  /// The committed route and its start time.
  const Route& committed() const { return committed_; }
  double committedStart() const { return committed_t0_; }
  /// The committed route's state at absolute time t (its end at rest past its end).
  RouteSample committedReference(double t) const;
  /// Whether the committed route from absolute time t to its end is still free in the
  /// map's inflated layer with unknown space occupied (false when new obstacles block
  /// it: replan at once). True when there is no committed route.
  bool committedIsFree(double t) const;
  /// Whether a replan is due at time t (see LocalPlannerOptions, timing): no committed
  /// route, the committed route blocked (committedIsFree(t) false), the commit point H
  /// within commit_lead, max_replan_period since the last replan, or the last replan
  /// failed and min_replan_period has passed. Never within min_replan_period of the
  /// last replan unless blocked.
  bool replanDue(double t) const;
  /// The safety contract (see the file comment) of `route`, the vehicle being at
  /// `vehicle` when it was committed: kOk, or kInfeasible naming the first violation
  /// and its route time.
  Check checkSafe(const Route& route, const Vec3& vehicle) const;
  /// The camera's heading (yaw [rad] of its optical axis in the world frame) for the
  /// checks that follow, until the next call: unknown_view_half_angle's rule. A
  /// non-finite yaw (the default) means none is known: the ramp holds in every direction.
  void setCameraHeading(double yaw) { heading_ = yaw; }
  /// Forgets the committed route and G' (e.g. after the caller flew an escape route).
  void reset();
  /// reset(), then takes `route` (route time 0 at time t0) as the committed route: for
  /// a route the vehicle now flies that this planner did not plan (an escape, another
  /// planner's rescue route). Later replans start on it at t + latency, as on their own
  /// committed route, instead of at the state measured at t: with latency > 0 a plan
  /// from the measured state would take effect one latency after the state it starts
  /// from. The route is not checked (see checkSafe); a non-empty route is expected.
  void follow(const Route& route, double t0);
  /// Whether the committed route is an emergency brake (unchecked; kept by failing
  /// replans, see replanDue()).
  bool committedIsBrake() const { return committed_is_brake_; }
  /// Counts over the planner's lifetime.
  int emergencyBrakes() const { return emergency_brakes_; }

 private:
  bool isSafePoint(const Vec3& p, const Vec3& vehicle) const;
  /// The unknown clearance of p, ramped by its distance from `vehicle` within the
  /// camera's view, the view judged by p's bearing from `origin` (the route's start).
  bool unknownClearAt(const Vec3& p, const Vec3& vehicle, const Vec3& origin) const;
  bool chooseLocalGoal(const Vec3& a, const Vec3& goal, LocalPlan* plan);
  /// Undoes an unused prepare(): the G' state goes back to what it was before it.
  void discardPrepared();
  /// One guide search into guide_path_, counted in plan's stats.
  Status guideSearch(const Vec3& from, const Vec3& to, LocalPlan* plan);
  /// Where a plan from the state at t starts: on the committed route at t + latency,
  /// or at the measured state when off it (`*on_route`).
  KinoState planStart(double t, const KinoState& state, bool* on_route) const;
  bool straightBrake(const RouteSample& h, const Vec3& e_f, const Vec3& vehicle, Route* out) const;
  bool safeRoute(const RouteSample& h, const Vec3& s_goal, const Vec3& e_f, const Vec3& vehicle, Route* out,
                 LocalPlan* plan);
  void appendHold(const Vec3& e_f, Route* route) const;
  Route emergencyBrake(const KinoState& state, const Vec3& e_f) const;
  /// A brake that keeps to `route`'s path from its time s0 on: the route re-timed by
  /// sigma(tau) with lambda = d sigma / d tau falling from 1 to 0, as constant-
  /// acceleration pieces of at most kAlongBrakePiece seconds whose end velocities are
  /// the re-timed route's, then a hold. Each piece brakes at brake_deceleration along
  /// the path, or less where the path's own curvature leaves less within a_max under
  /// e_f. false when no such brake stops within kAlongBrakeMaxPieces pieces, or when
  /// |e_f| >= a_max. Not checked against the map.
  bool alongRouteBrake(const Route& route, double s0, const Vec3& e_f, Route* out) const;
  /// Route time of the first sample of `route` from route time `from` on (sample_spacing
  /// apart) that is not free in the map (unknown space free or not, as asked): with
  /// unknown free, the first touch of an occupied voxel's inflation. +infinity when none.
  double firstContact(const Route& route, double from, bool unknown_is_free) const;
  static constexpr double kAlongBrakePiece = 0.05;
  static constexpr int kAlongBrakeMaxPieces = 400;

  const Map* map_;
  LocalPlannerOptions options_;
  SearchParams whole_params_;
  SearchParams safe_params_;
  Searcher whole_;
  Searcher safe_;
  GridAstar<Map> guide_;
  UnknownClearance unknown_;
  /// unknownGap() per voxel, valid during one replan (memo_on_); outside it (checkSafe()
  /// called by a user after the map changed) the checks go to the map.
  mutable UnknownClearance::Memo unknown_memo_{12};
  mutable bool memo_on_{false};
  double heading_{std::numeric_limits<double>::quiet_NaN()};  ///< setCameraHeading()
  /// The plan start A during replan() (the bearings of isSafePoint()), NaN outside it.
  Vec3 view_origin_{Vec3::Constant(std::numeric_limits<double>::quiet_NaN())};
  GridPath guide_path_;
  SearchResult result_;
  LocalPlan plan_;
  Route committed_;
  double committed_t0_{0.0};
  bool has_committed_{false};
  bool committed_is_brake_{false};  ///< The committed route is an (unchecked) emergency brake.
  Vec3 goal_{Vec3::Constant(std::numeric_limits<double>::quiet_NaN())};  ///< G of the current G'.
  Vec3 local_goal_{Vec3::Zero()};
  bool has_local_goal_{false};
  int whole_failures_{0};
  /// The last whole route found towards local_goal_: its length and its start (for
  /// the hysteresis of G', which also compares the way the searcher actually found).
  bool has_whole_length_{false};
  double whole_length_{0.0};
  Vec3 whole_start_{Vec3::Zero()};
  /// G was given up as G' because the way to it is far beyond the horizon; until it is
  /// chosen again it must be near along the guide too (see chooseLocalGoal).
  bool goal_detour_{false};
  double last_replan_{-std::numeric_limits<double>::infinity()};
  // prepare()'s choice of G', for the replan() with the same inputs.
  struct Prepared {
    bool valid{false};
    double t{0.0};
    Vec3 p{Vec3::Zero()}, v{Vec3::Zero()}, goal{Vec3::Zero()};
    bool ok{false};
    Status guide_status{Status::kOk};
    bool goal_moved{false};
    int guide_searches{0};
    std::size_t guide_expanded{0};
    Vec3 local_goal{Vec3::Zero()};
    double time_s{0.0};
    struct GoalState {
      Vec3 goal{Vec3::Zero()}, local_goal{Vec3::Zero()};
      bool has_local_goal{false};
      int whole_failures{0};
      bool has_whole_length{false};
      bool goal_detour{false};
    } goal_state;  ///< The G' state before the choice.
  };
  Prepared prepared_;
  LocalPlan prepare_scratch_;
  int emergency_brakes_{0};
  std::vector<double> scratch_;  ///< (time, arc length) of the whole route's safe samples.
};

}  // namespace kinojgm

#include "kinojgm/local/local_planner-inl.hpp"
