#pragma once
/// @file
/// planEscape(): the way out for a vehicle that is already inside a planning margin.
///
/// The route searchers refuse a start whose voxel is not free in the inflated layer
/// (kStartInCollision), and rightly so for a planner; but a gust, a tracking error or
/// a newly seen obstacle can put the vehicle itself inside the margin, and then every
/// replan fails and a vehicle that merely holds position drifts under the wind into
/// the obstacle (issue 10: a demo flight hovered inside the margin for 90 s; another
/// drifted into a trunk at 2.2 m/s^2 of wind). planEscape() gives the way out: a short
/// route from the current state to the nearest voxel that is free again, chosen to
/// move away from the nearest obstacle, after which normal planning resumes.
///
/// Method.
/// 1. Targets: a breadth-first search over the 26-connected voxels of the map's
///    global grid, from the vehicle's voxel through known free voxels (inflated ones
///    may be crossed; obstacles and unknown space, which may hide one, not), out to
///    EscapeOptions::search_radius; the first `max_candidates` voxels reached that
///    are free in the inflated layer (known free: isFree(idx, false)) and whose
///    centre keeps the clearance bound of 3. are the candidates, nearest first (BFS
///    order = 26-connected distance); if none keeps it, the first `max_candidates`
///    free ones (at most 40 x max_candidates free voxels are examined).
/// 2. Routes per candidate q, each followed by a rest segment at q: (a) one cubic
///    segment from (p, v) to (q, 0) over a duration T (the double integrator's
///    fixed-time boundary-value solution, the same cubic as the searchers' analytic
///    shot), T the shortest of T_min, T_min + dT, ... <= max_duration keeping |v| <=
///    v_max and the commanded acceleration |a - e_f| <= a_max (exact: linear in t,
///    so its norm peaks at an end), which may curve away while it brakes; (b) a
///    straight brake at the largest deceleration the commanded limit allows, then
///    such a cubic from rest (the shortest stop when moving towards the obstacle).
///    The one keeping more clearance is taken.
/// 3. Clearance: every 0.02 s the distance from the route to the nearest Occupied
///    voxel cube of the window, to the nearest Unknown voxel cube on the boundary of
///    known free space (unknown space may hide an obstacle, and a route from known
///    free space into unknown space crosses that boundary), or to the ground plane
///    floor_z (brute force over those voxels near the candidates, exact for
///    axis-aligned cubes). Without the unknown voxels an escape chose its way by the
///    obstacles seen only: Table II seed 48 [-1,2,0], a chain of 31 escapes backed the
///    vehicle, camera looking away, into a trunk it had never seen. A candidate is
///    accepted when that
///    clearance never drops below min(c_0, min_clearance) - clearance_slack, c_0 the
///    clearance at the start: the vehicle never moves closer to an obstacle than it
///    already is (unless c_0 is already comfortable). If no candidate is accepted the
///    one with the largest smallest clearance is returned with kInfeasible, as a best
///    effort (doing nothing is worse under a disturbance).
///
/// Cost: the BFS touches at most (2 r / res + 1)^3 voxels (29 791 for r = 1.5 m at
/// 0.1 m) and each candidate costs (T / 0.02) x (obstacle voxels near it) point-cube
/// distances, plus one state query per voxel of the box around the start for the
/// unknown boundary; a few milliseconds, only when the vehicle is inside a margin. The
/// function allocates (it is a rare rescue, not a hot path).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/map/occupancy.hpp"
#include "kinojgm/search/route.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Options of planEscape().
struct EscapeOptions {
  double search_radius{1.5};     ///< How far the BFS looks for a free voxel [m], > 0.
  int max_candidates{24};        ///< Candidate targets tried, nearest first, >= 1.
  double v_max{3.0};             ///< Speed limit of the escape route [m/s], > 0.
  double a_max{2.0};             ///< Limit on the commanded acceleration |a - e_f| [m/s^2], > 0.
  double min_duration{0.4};      ///< Shortest duration of the escape cubic [s], > 0.
  double max_duration{4.0};      ///< Longest duration of the escape cubic [s], >= min_duration.
  double duration_step{0.1};     ///< Step of the duration search [s], > 0.
  /// The clearance the escape must keep: it may not fall below min(c_0, min_clearance)
  /// - clearance_slack, c_0 the start's clearance [m], >= 0.
  double min_clearance{0.35};
  double clearance_slack{0.01};  ///< [m], >= 0.
  double hold_duration{1.0};     ///< Rest segment appended at the target [s], > 0.
  /// Height of the ground [m] (-inf: none). The plane z = floor_z counts as an obstacle
  /// in the clearance, so an escape never dives closer to the ground than the vehicle
  /// is (the forward camera rarely sees the floor, so the map does not hold it: escapes
  /// from a sinking state otherwise chained down to the floor, seeds 16 and 18 in
  /// [0, 2, 0]). Not NaN.
  double floor_z{-std::numeric_limits<double>::infinity()};

  /// kInvalidArgument naming the first invalid field.
  Check validate() const {
    auto pos = [](double x) { return std::isfinite(x) && x > 0.0; };
    if (!pos(search_radius)) return Error(Status::kInvalidArgument, "EscapeOptions: search_radius must be > 0");
    if (std::isnan(floor_z) || floor_z == std::numeric_limits<double>::infinity())
      return Error(Status::kInvalidArgument, "EscapeOptions: floor_z must be a height or -inf");
    if (max_candidates < 1) return Error(Status::kInvalidArgument, "EscapeOptions: max_candidates must be >= 1");
    if (!pos(v_max) || !pos(a_max)) return Error(Status::kInvalidArgument, "EscapeOptions: v_max and a_max must be > 0");
    if (!pos(min_duration) || !pos(duration_step) || !std::isfinite(max_duration) || max_duration < min_duration)
      return Error(Status::kInvalidArgument, "EscapeOptions: need 0 < min_duration <= max_duration, duration_step > 0");
    if (!(min_clearance >= 0.0) || !(clearance_slack >= 0.0) || !std::isfinite(min_clearance + clearance_slack))
      return Error(Status::kInvalidArgument, "EscapeOptions: clearances must be >= 0 and finite");
    if (!pos(hold_duration)) return Error(Status::kInvalidArgument, "EscapeOptions: hold_duration must be > 0");
    return ok();
  }
};

/// What planEscape() found.
struct EscapeResult {
  /// kOk (route accepted), kInfeasible (best effort: the route is the candidate with
  /// the largest clearance, which drops below the bound), kNoPath (no free voxel
  /// within search_radius, or none reachable within the limits: route empty),
  /// kInvalidArgument (non-finite state or disturbance, invalid options), kOutOfBounds
  /// (the vehicle's voxel is outside the map's window).
  Status status{Status::kNoPath};
  std::string message;
  Route route;                   ///< The escape route, ending at rest at `target`.
  Vec3 target{Vec3::Zero()};     ///< Centre of the chosen free voxel [m].
  double start_clearance{0.0};   ///< Clearance of the start to the occupied voxels, unknown space and the ground [m].
  double min_clearance{0.0};     ///< Smallest clearance along the route [m].
  int candidates{0};             ///< Candidate targets evaluated.
  bool ok() const { return status == Status::kOk; }
};

namespace detail {

/// Distance [m] from p to the axis-aligned cube of edge `res` centred on c.
inline double pointCubeDistance(const Vec3& p, const Vec3& c, double res) {
  const Vec3 d = ((p - c).cwiseAbs().array() - 0.5 * res).max(0.0).matrix();
  return d.norm();
}

/// Fixed-time double-integrator cubic from (p, v) to (q, 0) over T, with the
/// commanded acceleration a - e_f recorded.
inline RouteSegment escapeCubic(const Vec3& p, const Vec3& v, const Vec3& q, const Vec3& e_f, double T) {
  const Vec3 d = q - p - v * T;
  RouteSegment s;
  s.p0 = p;
  s.v0 = v;
  s.jerk = -12.0 * (d + 0.5 * T * v) / (T * T * T);
  s.a0 = -v / T - 0.5 * T * s.jerk;
  s.a_cmd0 = s.a0 - e_f;
  s.duration = T;
  return s;
}

}  // namespace detail

/// Plans an escape from state `start` under the disturbance acceleration `e_f`
/// [m/s^2] (world frame) to the nearest voxel free in `map`'s inflated layer (see the
/// file comment). `Map` needs the VoxelMap queries toIndex(), toCenter(), state(idx),
/// isFree(idx, bool), resolution(), inWindow(idx) and forEachOccupied(box, f).
template <class Map>
EscapeResult planEscape(const Map& map, const KinoState& start, const Vec3& e_f,
                        const EscapeOptions& options = EscapeOptions{}) {
  EscapeResult out;
  if (const Check valid = options.validate(); !valid) {
    out.status = valid.status();
    out.message = valid.message();
    return out;
  }
  if (!start.p.allFinite() || !start.v.allFinite() || !e_f.allFinite()) {
    out.status = Status::kInvalidArgument;
    out.message = "planEscape: non-finite start state or disturbance";
    return out;
  }
  const Vec3i s_idx = map.toIndex(start.p);
  if (!map.inWindow(s_idx)) {
    out.status = Status::kOutOfBounds;
    out.message = "planEscape: the start is outside the map's window";
    return out;
  }
  const double res = map.resolution();
  const int r = std::max(1, static_cast<int>(std::ceil(options.search_radius / res)));
  const int n = 2 * r + 1;

  // The obstacle voxels that can matter. The cubic brakes first: it can overshoot by
  // about |v|^2 / (2 a_max) beyond the candidates, which lie within search_radius.
  const double box_half = options.search_radius + start.v.squaredNorm() / (2.0 * options.a_max) + 1.0;
  std::vector<Vec3> obstacles;  // occupied and boundary-unknown voxel centres
  const Aabb box{start.p - Vec3::Constant(box_half), start.p + Vec3::Constant(box_half)};
  map.forEachOccupied(box, [&](const Vec3& c) { obstacles.push_back(c); });
  // The unknown voxels of the window that touch a known free one (6-neighbours).
  {
    const Vec3i lo = map.toIndex(box.min), hi = map.toIndex(box.max);
    const Vec3i nb[6] = {Vec3i(1, 0, 0), Vec3i(-1, 0, 0), Vec3i(0, 1, 0), Vec3i(0, -1, 0), Vec3i(0, 0, 1), Vec3i(0, 0, -1)};
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Vec3i idx(x, y, z);
          if (map.state(idx) != CellState::kUnknown) continue;
          for (const Vec3i& d : nb) {
            if (map.state(Vec3i(idx + d)) == CellState::kFree) {
              obstacles.push_back(map.toCenter(idx));
              break;
            }
          }
        }
  }
  auto clearance = [&](const Vec3& p) {
    double c = p.z() - options.floor_z;  // the ground (infinite without one)
    for (const Vec3& o : obstacles) c = std::min(c, detail::pointCubeDistance(p, o, res));
    return c;
  };
  // clearance(p) >= c, stopping at the first obstacle nearer than c.
  auto clearOf = [&](const Vec3& p, double c) {
    if (p.z() - options.floor_z < c) return false;
    for (const Vec3& o : obstacles)
      if (detail::pointCubeDistance(p, o, res) < c) return false;
    return true;
  };
  out.start_clearance = clearance(start.p);
  const double bound = std::min(out.start_clearance, options.min_clearance) - options.clearance_slack;

  // 1. BFS through non-occupied voxels; candidates are the first free ones reached
  // that keep the bound themselves (a route cannot keep it if its end does not). Free
  // voxels that do not are searched through, and kept as the best effort's candidates
  // in case none does; the checks are capped at 40 per candidate wanted.
  std::vector<std::uint8_t> seen(static_cast<std::size_t>(n) * n * n, 0);
  auto slot = [&](const Vec3i& d) {
    return (static_cast<std::size_t>(d.z() + r) * n + static_cast<std::size_t>(d.y() + r)) * n +
           static_cast<std::size_t>(d.x() + r);
  };
  std::vector<Vec3i> queue{Vec3i::Zero()};
  seen[slot(Vec3i::Zero())] = 1;
  std::vector<Vec3> candidates, near_candidates;
  int checks = 0;
  const int max_checks = 40 * options.max_candidates;
  for (std::size_t head = 0; head < queue.size() && static_cast<int>(candidates.size()) < options.max_candidates &&
                             checks < max_checks;
       ++head) {
    const Vec3i d = queue[head];
    const Vec3i idx = s_idx + d;
    if (d != Vec3i::Zero() && map.isFree(idx, false)) {
      const Vec3 c = map.toCenter(idx);
      ++checks;
      if (clearOf(c, bound)) {
        candidates.push_back(c);
        continue;  // a target; do not search beyond it
      }
      if (static_cast<int>(near_candidates.size()) < options.max_candidates) near_candidates.push_back(c);
    }
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Vec3i nd = d + Vec3i(dx, dy, dz);
          if (nd.cwiseAbs().maxCoeff() > r) continue;
          std::uint8_t& mark = seen[slot(nd)];
          if (mark) continue;
          mark = 1;
          const Vec3i ni = s_idx + nd;
          if (map.state(ni) != CellState::kFree) continue;  // out of the window, occupied or unknown
          queue.push_back(nd);
        }
  }
  if (candidates.empty()) candidates.swap(near_candidates);
  if (candidates.empty()) {
    out.status = Status::kNoPath;
    out.message = "planEscape: no free voxel reachable within " + std::to_string(options.search_radius) + " m";
    return out;
  }

  // Two ways to each candidate: the direct cubic (which may curve away while braking),
  // or a straight brake at the largest feasible deceleration followed by the cubic
  // from rest (shorter braking distance when moving towards the obstacle).
  auto segmentClearance = [&](const RouteSegment& seg, double floor) {
    double c = std::numeric_limits<double>::infinity();
    const int samples = std::max(1, static_cast<int>(std::ceil(seg.duration / 0.02)));
    for (int i = 1; i <= samples && c > floor; ++i) c = std::min(c, clearance(seg.position(seg.duration * i / samples)));
    return c;
  };
  auto shortestCubic = [&](const Vec3& p0, const Vec3& v0, const Vec3& q, RouteSegment* seg) {
    for (double T = options.min_duration; T <= options.max_duration + 1e-9; T += options.duration_step) {
      *seg = detail::escapeCubic(p0, v0, q, e_f, T);
      if (std::max(seg->commanded(0.0).norm(), seg->commanded(T).norm()) > options.a_max) continue;
      if (maxSpeed(*seg) > std::max(options.v_max, v0.norm())) continue;
      return true;
    }
    return false;
  };
  RouteSegment brake;
  double brake_clear = std::numeric_limits<double>::infinity();
  bool have_brake = false;
  if (const double speed = start.v.norm(); speed > 1e-3) {
    // Kinematic a = -beta v/|v|, commanded -beta v/|v| - e_f within a_max.
    const Vec3 u = start.v / speed;
    const double ue = u.dot(e_f);
    const double disc = ue * ue - e_f.squaredNorm() + options.a_max * options.a_max;
    const double beta = disc >= 0.0 ? -ue + std::sqrt(disc) : 0.0;
    if (beta > 1e-3) {
      brake.p0 = start.p;
      brake.v0 = start.v;
      brake.a0 = -beta * u;
      brake.a_cmd0 = brake.a0 - e_f;
      brake.duration = speed / beta;
      brake_clear = segmentClearance(brake, -std::numeric_limits<double>::infinity());
      have_brake = true;
    }
  }

  double best_clear = -std::numeric_limits<double>::infinity();
  RouteSegment best, best_second;
  bool best_braked = false;
  Vec3 best_target = Vec3::Zero();
  bool have = false;
  for (const Vec3& q : candidates) {
    ++out.candidates;
    RouteSegment seg;
    if (shortestCubic(start.p, start.v, q, &seg)) {
      const double c = segmentClearance(seg, best_clear);
      if (c > best_clear) {
        best_clear = c;
        best = seg;
        best_braked = false;
        best_target = q;
        have = true;
      }
    }
    RouteSegment after;
    if (have_brake && brake_clear > best_clear && shortestCubic(brake.position(brake.duration), Vec3::Zero(), q, &after)) {
      const double c = std::min(brake_clear, segmentClearance(after, best_clear));
      if (c > best_clear) {
        best_clear = c;
        best = brake;
        best_second = after;
        best_braked = true;
        best_target = q;
        have = true;
      }
    }
    if (have && best_clear >= bound) break;  // nearest acceptable candidate
  }
  if (!have) {
    out.status = Status::kNoPath;
    out.message = "planEscape: no free voxel reachable within the speed and acceleration limits";
    return out;
  }
  out.route.reset(start.p, start.v);
  out.route.append(best);
  if (best_braked) out.route.append(best_second);
  RouteSegment hold;
  hold.a_cmd0 = -e_f;
  hold.duration = options.hold_duration;
  out.route.append(hold);
  out.target = best_target;
  out.min_clearance = best_clear;
  out.status = best_clear >= bound ? Status::kOk : Status::kInfeasible;
  if (!out.ok()) {
    out.message = "planEscape: best escape keeps " + std::to_string(best_clear) + " m of clearance, below " +
                  std::to_string(bound) + " m";
  }
  return out;
}

}  // namespace kinojgm
