#pragma once
/// @file
/// SearchResult: what a route search returns (status, message, route, statistics).

#include <cstddef>
#include <string>

#include "kinojgm/core/status.hpp"
#include "kinojgm/search/route.hpp"

namespace kinojgm {

/// Diagnostics of one search.
struct SearchStats {
  std::size_t expanded{0};     ///< Nodes popped from the open set and expanded.
  std::size_t generated{0};    ///< Motion primitives propagated (feasible or not).
  std::size_t collision_checks{0};  ///< Map queries made for collision checking.
  std::size_t opened{0};       ///< Insertions into the open set (new nodes and improvements).
  std::size_t jumped{0};       ///< KinoJss: states jumped over (never inserted).
  std::size_t shots{0};        ///< Analytic shots tried.
  std::size_t nodes_used{0};   ///< Node pool entries used.
  std::size_t guide_cells{0};  ///< KinoJss: cells the geodesic guide settled.
  double guide_time_s{0.0};    ///< KinoJss: wall time spent building the guide [s].
  std::size_t restarts{0};     ///< KinoJss: escalation restarts (guided; fine closed set).
  double time_s{0.0};          ///< Wall time of the search [s].
};

/// The outcome of KinoRs::search / KinoJss::search.
///
/// Status: kOk (route from the start to the goal, ending there at the goal velocity);
/// kNoPath (open set exhausted; route is empty); kTimeout (budget ran out: route is the
/// best partial route, to the expanded node closest to the goal); kMaxIterations (node
/// pool exhausted, or SearchParams::max_expansions reached: best partial route as for
/// kTimeout; `message` says which); kStartInCollision,
/// kGoalInCollision, kOutOfBounds (start or goal outside the map window),
/// kInvalidArgument (non-finite input, or a goal velocity above v_max). On every
/// failure `message` says what happened; on kOk it is empty.
struct SearchResult {
  Status status{Status::kNoPath};
  std::string message;
  Route route;
  SearchStats stats;

  bool ok() const { return status == Status::kOk; }
  explicit operator bool() const { return ok(); }
};

}  // namespace kinojgm
