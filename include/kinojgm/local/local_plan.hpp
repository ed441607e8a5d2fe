#pragma once
/// @file
/// LocalPlan: what LocalPlanner::replan() returns (the whole, safe and committed
/// routes of FASTER's scheme, the next goal G', and what the replan did).

#include <string>

#include "kinojgm/core/status.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/search/route.hpp"

namespace kinojgm {

/// What one replan did, for reports and tests.
struct LocalPlanStats {
  Status guide_status{Status::kOk};   ///< GridAstar towards G (when G' was chosen anew).
  Status whole_status{Status::kOk};   ///< The whole-route search.
  Status safe_status{Status::kOk};    ///< The last safe-route attempt.
  int h_candidates{0};                ///< Commit points H tried.
  int safe_searches{0};               ///< Safe-route searches run (straight brakes not counted).
  std::size_t expanded{0};            ///< Search nodes expanded, all searches of the replan.
  bool goal_moved{false};             ///< G' was chosen anew in this replan.
  double time_s{0.0};                 ///< Wall time of the replan [s] (reported, never decided on).
  double guide_time_s{0.0};           ///< Of which choosing G' (the guide searches) [s].
  int guide_searches{0};              ///< GridAstar searches run to choose G'.
  std::size_t guide_expanded{0};      ///< Cells they expanded.
  double whole_time_s{0.0};           ///< Of which the whole-route search [s].
};

/// The result of LocalPlanner::replan().
///
/// Times (absolute, the replan's clock): `t_start` is where `committed` starts (its
/// route time 0; the replan's time t when the route is new, the earlier start of a
/// kept route); `t_commit_end` is the time of the commit point H, where the committed
/// route leaves the whole route for the safe one.
struct LocalPlan {
  /// kOk: a new committed route replaced the previous one. Otherwise the previous
  /// committed route is kept (`replaced` false) or, when it was blocked, replaced by a
  /// safe route from the plan start or an emergency brake (see LocalPlanner):
  /// kNoPath (no whole route, or no guide towards G), kMaxIterations (a search hit its
  /// work bound), kTimeout (its time budget), kStartInCollision (the plan start is not
  /// free), kInfeasible (no safe route from any candidate H: FASTER's "no safe
  /// route"), kInvalidArgument (NaN state, goal or disturbance; goal outside the
  /// bounds), kOutOfBounds (the plan start is outside the map's window).
  Status status{Status::kNoPath};
  std::string message;
  Route whole;      ///< A -> G' through known free and unknown space (empty when it failed).
  Route safe;       ///< H -> S at rest through known free space only.
  Route committed;  ///< The route the vehicle follows now: [t, A] kept, A -> H, then the safe route.
  double t_start{0.0};
  double t_commit_end{0.0};
  Vec3 local_goal{Vec3::Zero()};  ///< G'.
  Vec3 safe_goal{Vec3::Zero()};   ///< S, where the committed route ends at rest.
  /// A point about 3 m along the whole route ahead of the plan start (G' when there is
  /// no whole route): where a forward camera should look.
  Vec3 look{Vec3::Zero()};
  bool replaced{false};          ///< `committed` is new (a full plan, a fallback safe route or a brake).
  bool safe_fallback{false};     ///< The previous route was blocked; a safe route from the plan start replaced it.
  bool emergency_brake{false};   ///< The previous route was blocked and no safe route was found.
  LocalPlanStats stats;

  bool ok() const { return status == Status::kOk; }
};

}  // namespace kinojgm
