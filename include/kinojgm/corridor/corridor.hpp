#pragma once
/// @file
/// Corridor: the ordered polytopes along a route, each with the route interval it
/// covers.

#include <cstddef>
#include <vector>

#include "kinojgm/core/types.hpp"
#include "kinojgm/corridor/polytope.hpp"

namespace kinojgm {

/// Convex polytopes along a route (CorridorDecomposer's output). Polytope i covers
/// the route interval [t_begin[i], t_end[i]]: route time [s] for a Route, arc length
/// [m] for a polyline. The intervals are consecutive (t_end[i] == t_begin[i + 1]),
/// start at 0 and, after a kOk decomposition, end at the route's duration (length).
/// The route point at a shared bound lies in both polytopes, with a ball of
/// CorridorOptions::overlap_radius around it, so consecutive polytopes overlap with a
/// non-empty interior.
struct Corridor {
  std::vector<Polytope> polytopes;  ///< In route order.
  std::vector<double> t_begin;      ///< Start of each polytope's interval [s] or [m].
  std::vector<double> t_end;        ///< End of each polytope's interval [s] or [m].

  std::size_t size() const { return polytopes.size(); }
  bool empty() const { return polytopes.empty(); }
  /// End of the covered interval (0 when empty).
  double coveredUntil() const { return t_end.empty() ? 0.0 : t_end.back(); }

  /// Index of the polytope a time-indexed stage at t should use: the one whose
  /// interval holds t (the later one at a shared bound; t is clamped to the covered
  /// interval). When a position `p` is given (the stage's predicted position) and it
  /// is not yet inside that polytope but is inside the previous one, the previous one:
  /// a stage moves to the next polytope once its point is inside it. O(log n).
  /// Returns size() when empty.
  std::size_t indexAt(double t, const Vec3* p = nullptr) const;
  /// polytopes[indexAt(t, p)], or nullptr when empty.
  const Polytope* polytopeAt(double t, const Vec3* p = nullptr) const {
    const std::size_t i = indexAt(t, p);
    return i < polytopes.size() ? &polytopes[i] : nullptr;
  }
};

inline std::size_t Corridor::indexAt(double t, const Vec3* p) const {
  const std::size_t n = polytopes.size();
  if (n == 0 || t_begin.size() != n) return n;
  // Last i with t_begin[i] <= t (0 before the start, NaN included).
  std::size_t lo = 0, hi = n;
  while (hi - lo > 1) {
    const std::size_t mid = (lo + hi) / 2;
    if (t_begin[mid] <= t)
      lo = mid;
    else
      hi = mid;
  }
  if (p && lo > 0 && !polytopes[lo].contains(*p) && polytopes[lo - 1].contains(*p)) --lo;
  return lo;
}

}  // namespace kinojgm
