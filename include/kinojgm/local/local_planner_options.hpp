#pragma once
/// @file
/// LocalPlannerOptions: the parameters of LocalPlanner (local/local_planner.hpp), with
/// their defaults for the demo's 20 x 20 x 5 m window at 0.1 m and a 5 m depth camera.

#include <cmath>
#include <cstddef>
#include <limits>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/search/grid_astar.hpp"
#include "kinojgm/search/search_params.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Parameters of LocalPlanner. Lengths in metres, times in seconds.
struct LocalPlannerOptions {
  // ---- the next goal G' ----
  /// G' lies this far along the geometric guide from the plan's start (or at G when
  /// G is nearer), > 0. The demo's window reaches 10 m from the vehicle. G itself is
  /// held to the rule of goal_switch_whole_ratio below too: when the last whole route
  /// to it and the guide to it both run far beyond the horizon, G' follows the guide
  /// until the guide to G is within the horizon again.
  double horizon{8.5};
  /// G' is kept at least this far inside the map's window, >= 0.
  double window_margin{1.0};
  /// G' is kept between replans (no dithering between two ways around an obstacle)
  /// until the plan's start comes within this distance of it; then it moves on along
  /// a new guide, >= 0. Also moved at once when it becomes occupied, leaves the window
  /// margin, or after `goal_failures` consecutive replans whose whole route failed.
  double refresh_distance{4.5};
  /// See refresh_distance, >= 1.
  int goal_failures{2};
  /// Hysteresis of G': at every replan a fresh guide towards G proposes a new G'; the
  /// current one is kept unless the guide's way through it (A -> G' -> the target) is
  /// longer than the fresh guide by more than this ratio and this margin [m], both >= 0.
  double goal_switch_ratio{0.1};
  double goal_switch_margin{1.0};
  /// The current G' is also given up when it is no longer within the horizon along
  /// the way: when the guide to it is longer than horizon by more than
  /// goal_switch_ratio and goal_switch_margin, or what is left of the last whole route
  /// found to it is longer than horizon by more than this ratio and the margin, >= 0
  /// (wider, as kinodynamic routes are longer than grid paths). A wall the growing map
  /// puts between the vehicle and a G' metres away otherwise keeps the searcher on
  /// whole routes far beyond the map's window (seed 14: 17-24 m routes to a G' 6 m
  /// away, for 20 s, until the time limit).
  double goal_switch_whole_ratio{0.5};
  /// The geometric guide (GridAstar over the map, unknown space free); its
  /// unknown_is_free is forced to true.
  GridAstarParams guide{2.0, true, 300000, 0.0};

  // ---- the safe route and the commit point H ----
  /// H candidates are tried from the latest admissible one (where the whole route
  /// first leaves known free space, less `h_step`) back to earlier ones, `h_step`
  /// apart, at most `max_h_candidates` of them; the plan start itself (H = A, a safe
  /// route from where the vehicle will be) is always the last candidate. h_step > 0,
  /// max_h_candidates >= 1.
  double h_step{0.1};
  int max_h_candidates{10};
  /// A plan start on the main margin's edge: when the whole route leaves known free
  /// space into a known obstacle's margin (not into unknown space) before `h_step`, so
  /// that A is the only commit point, and the plan start is slower than this [m/s],
  /// the replan fails with kStartInCollision instead of holding at A. The search
  /// samples its primitives half a voxel apart and can clip the corner of an inflated
  /// voxel that the denser samples of this planner find; from (nearly) rest the next
  /// replan finds the same route, so holding would repeat forever. The caller's
  /// recovery for a start in the margin (the Pipeline's rescue planner on the less
  /// inflated map) moves the vehicle off the edge. 0 turns the rule off; >= 0.
  double edge_rest_speed{0.5};
  /// The safe route's goal S is the last point of the whole route before it leaves
  /// known free space, backed off along it by this arc length, >= 0.
  double safe_goal_backoff{0.3};
  /// Work bound of each safe-route search (its SearchParams::max_expansions is the
  /// smaller of this and the caller's bound), >= 1: a replan may run up to
  /// max_h_candidates + 1 of them. A safe-route search costs about 10 us per
  /// expansion; measured on the 100 Table II KinoJGM flights at latency 0 and at
  /// 0.2 s, no search that needed more than 800 succeeded within 2000 (800 and 2000
  /// gave the same 200 flights), so 800 bounds a replan's failing searches at about
  /// 8 ms each instead of 21 ms (docs/BENCHMARKS.md, "Bounded step").
  std::size_t safe_max_expansions{800};
  /// Whether a safe-route search with Kino-JSS may escalate to its guided stage (the
  /// geodesic guide, KinoJssParams::guide_cell_voxels); false gives it the stages plain
  /// -> fine closed set -> escape motions. Safe routes are short and end at rest in
  /// known free space, where the guide (a Dijkstra over the map window, built when
  /// the plain stage fails) does not help: on the 100 Table II KinoJGM flights
  /// (latency 0) 1 of 25 000 safe searches succeeded in the guided stage, 1 383 in
  /// the fine one, 129 with escape motions. Without it the same 200 flights at
  /// latency 0 (seeds 1..100) are identical in every outcome field and their safe
  /// searches take 26 % less time; at latency 0.2 one flight of 100 changes
  /// (docs/BENCHMARKS.md, "Safe-route searches without the guide"). Not used by KinoRs.
  bool safe_guide{false};
  /// Braking deceleration of the straight safe-route candidate and of the brake along a
  /// blocked route (both tried before a search), capped so that the commanded
  /// acceleration stays within a_max under e_f, > 0 [m/s^2].
  double brake_deceleration{2.0};
  /// Rest appended at the end of every safe route, so the reference ends at rest with
  /// zero acceleration, > 0 [s].
  double hold_duration{0.5};

  // ---- what counts as safe ----
  /// Distance between the samples every safety check takes along a route, > 0.
  double sample_spacing{0.05};
  /// Safe and committed routes keep this clearance from unknown space (UnknownClearance,
  /// ramped near the vehicle: no check within `unknown_blind`, full radius from
  /// unknown_blind + unknown_ramp), >= 0; 0 turns the check off.
  double unknown_clearance{0.3};
  double unknown_blind{0.5};  ///< >= 0.
  double unknown_ramp{1.0};   ///< > 0.
  /// The committed route's rest point keeps min(unknown_rest_clearance,
  /// unknown_clearance) from unknown space without the ramp, however near the vehicle
  /// it is (issue 10, Table II seed 33: a brake came to rest 0.4 m ahead, inside
  /// unknown_blind, beside a trunk face the camera had not yet seen). Voxels within
  /// unknown_clearance of the vehicle's own position and no nearer to the rest point
  /// than to the vehicle or the route's start are exempt: the vehicle is there, and
  /// near-lens voxels beside it are seldom observed, but a route may not approach them
  /// (UnknownClearance::isClearAround()). >= 0; 0 turns it off.
  double unknown_rest_clearance{0.25};
  /// The blind zone and the ramp of unknown_clearance hold only in the camera's view:
  /// for a point whose horizontal bearing from the vehicle is more than this angle
  /// [rad] from the camera's heading (LocalPlanner::setCameraHeading()), the full
  /// unknown_clearance applies however near the vehicle it is, the voxels within
  /// unknown_clearance of the vehicle itself exempt as long as the point is no nearer
  /// to them than the vehicle or the route's start is (as for the rest point). The ramp
  /// rests on "the space was in front of the camera on the way"; a vehicle turning
  /// faster than its camera flies where it has not looked (held-out seed 27 [-1,2,0]
  /// with horizon 9.5: a committed route 0.42 m from the vehicle, 100 deg off the
  /// camera's heading, passed 0.15 m from a trunk face never observed). Half the
  /// camera's horizontal field of view: the default pi / 4 is the 90 deg depth camera
  /// of the simulator and the presets; set your camera's. (0, pi]; pi turns the rule
  /// off (the ramp in every direction). On by default since the emergency brake keeps
  /// to the blocked route's path: docs/BENCHMARKS.md, "The unknown clearance near the
  /// vehicle only in the camera's view" and "The emergency brake along the route".
  double unknown_view_half_angle{0.25 * kPi};

  // ---- timing ----
  /// When a replan is due (LocalPlanner::replanDue()): at once when there is no
  /// committed route or it is blocked; otherwise when the vehicle comes within
  /// `commit_lead` of the commit point H, or `max_replan_period` after the last
  /// replan, but never sooner than `min_replan_period` after it. Replanning less often
  /// than every control period lets the vehicle fly the whole route it committed to
  /// (a fresh optimistic search every 0.25 s turns a route that passes a trunk on the
  /// left into one passing on the right and back, as the map grows). All > 0,
  /// min_replan_period <= max_replan_period.
  double commit_lead{0.75};
  double min_replan_period{0.25};
  double max_replan_period{1.0};
  /// The plan starts where the current committed route will be `latency` after the
  /// replan's time t (FASTER's rule, so that the plan is valid when it takes effect);
  /// the committed route up to then is kept. 0 in simulation, where planning takes no
  /// simulated time; >= 0.
  double latency{0.0};
  /// The plan starts from the measured state instead when the vehicle is farther than
  /// this from the committed route's reference at t (a gust, a bad track), > 0.
  double max_deviation{0.6};

  /// Optional world bounds: a goal outside them is kInvalidArgument. Unbounded by
  /// default.
  Aabb bounds{Vec3::Constant(-std::numeric_limits<double>::infinity()),
              Vec3::Constant(std::numeric_limits<double>::infinity())};

  /// kInvalidArgument naming the first field outside its range (non-finite included).
  Check validate() const {
    auto pos = [](double x) { return std::isfinite(x) && x > 0.0; };
    auto nonneg = [](double x) { return std::isfinite(x) && x >= 0.0; };
    auto bad = [](const char* what) {
      return Error(Status::kInvalidArgument, std::string("LocalPlannerOptions: ") + what);
    };
    if (!pos(horizon)) return bad("horizon must be > 0");
    if (!nonneg(window_margin)) return bad("window_margin must be >= 0");
    if (!nonneg(refresh_distance)) return bad("refresh_distance must be >= 0");
    if (goal_failures < 1) return bad("goal_failures must be >= 1");
    if (!nonneg(goal_switch_ratio) || !nonneg(goal_switch_margin) || !nonneg(goal_switch_whole_ratio))
      return bad("goal_switch_ratio, goal_switch_whole_ratio and goal_switch_margin must be >= 0");
    if (const Check g = guide.validate(); !g) return bad(g.message().c_str());
    if (!pos(h_step)) return bad("h_step must be > 0");
    if (max_h_candidates < 1) return bad("max_h_candidates must be >= 1");
    if (!nonneg(edge_rest_speed)) return bad("edge_rest_speed must be >= 0");
    if (safe_max_expansions < 1) return bad("safe_max_expansions must be >= 1");
    if (!nonneg(safe_goal_backoff)) return bad("safe_goal_backoff must be >= 0");
    if (!pos(brake_deceleration)) return bad("brake_deceleration must be > 0");
    if (!pos(hold_duration)) return bad("hold_duration must be > 0");
    if (!pos(sample_spacing)) return bad("sample_spacing must be > 0");
    if (!nonneg(unknown_clearance) || !nonneg(unknown_blind) || !pos(unknown_ramp) || !nonneg(unknown_rest_clearance))
      return bad("unknown_clearance, unknown_blind and unknown_rest_clearance must be >= 0, unknown_ramp > 0");
    if (!(unknown_view_half_angle > 0.0 && unknown_view_half_angle <= kPi))
      return bad("unknown_view_half_angle must be in (0, pi]");
    if (!nonneg(latency)) return bad("latency must be >= 0");
    if (!pos(commit_lead) || !pos(min_replan_period) || !pos(max_replan_period) ||
        min_replan_period > max_replan_period)
      return bad("commit_lead, min_replan_period and max_replan_period must be > 0, min <= max");
    if (!pos(max_deviation)) return bad("max_deviation must be > 0");
    if (bounds.min.hasNaN() || bounds.max.hasNaN() || (bounds.min.array() > bounds.max.array()).any())
      return bad("bounds must have min <= max");
    return ok();
  }
};

}  // namespace kinojgm
