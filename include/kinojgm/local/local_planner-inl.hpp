#pragma once
/// @file
/// LocalPlanner implementation (included by local_planner.hpp).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "kinojgm/core/timing.hpp"

namespace kinojgm {

namespace detail {

inline const LocalPlannerOptions& validatedLocalPlannerOptions(const LocalPlannerOptions& o) {
  if (const Check c = o.validate(); !c) throw std::invalid_argument(c.message());
  return o;
}

inline SearchParams withUnknown(SearchParams p, bool unknown_is_free, std::size_t max_expansions) {
  p.unknown_is_free = unknown_is_free;
  if (max_expansions > 0 && (p.max_expansions == 0 || p.max_expansions > max_expansions)) p.max_expansions = max_expansions;
  return p;
}

/// The safe-route searches' parameters: known space only, the work bound, and Kino-JSS's
/// guided stage only when `guide` (LocalPlannerOptions::safe_guide).
inline SearchParams safeSearchParams(const SearchParams& search, std::size_t max_expansions, bool guide) {
  SearchParams p = withUnknown(search, false, max_expansions);
  if (!guide) p.kino_jss.guide_cell_voxels = 0;
  return p;
}

inline GridAstarParams optimisticGuide(GridAstarParams g) {
  g.unknown_is_free = true;
  return g;
}

/// The point `arc` metres along a polyline (its end when shorter).
inline Vec3 pointAlong(const std::vector<Vec3>& pts, double arc) {
  if (pts.empty()) return Vec3::Zero();
  double along = 0.0;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const double l = (pts[i] - pts[i - 1]).norm();
    if (along + l >= arc) return pts[i];
    along += l;
  }
  return pts.back();
}

}  // namespace detail

template <class Map, class Searcher>
LocalPlanner<Map, Searcher>::LocalPlanner(const Map& map, const SearchParams& search, const LocalPlannerOptions& options)
    : map_(&map),
      options_(detail::validatedLocalPlannerOptions(options)),
      whole_params_(detail::withUnknown(search, true, 0)),
      safe_params_(detail::safeSearchParams(search, options.safe_max_expansions, options.safe_guide)),
      whole_(map, whole_params_),
      safe_(map, safe_params_),
      // The guide indexes its cells by a dense array over the window (allocated at
      // the first search), so its hash table only needs room for cells outside a
      // non-box window: a small table, grown on demand, not 24 MB touched per planner.
      guide_(map, detail::optimisticGuide(options.guide), std::size_t{1} << 12),
      unknown_(std::max(options.unknown_clearance, 0.0), map.resolution(), options.unknown_blind, options.unknown_ramp) {}

template <class Map, class Searcher>
void LocalPlanner<Map, Searcher>::reset() {
  prepared_.valid = false;
  has_committed_ = false;
  committed_is_brake_ = false;
  has_local_goal_ = false;
  has_whole_length_ = false;
  goal_detour_ = false;
  last_replan_ = -std::numeric_limits<double>::infinity();
  whole_failures_ = 0;
  committed_.reset(Vec3::Zero());
}

template <class Map, class Searcher>
void LocalPlanner<Map, Searcher>::follow(const Route& route, double t0) {
  reset();
  committed_ = route;
  committed_t0_ = t0;
  has_committed_ = true;
}

template <class Map, class Searcher>
RouteSample LocalPlanner<Map, Searcher>::committedReference(double t) const {
  return committed_.sample(t - committed_t0_);
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::committedIsFree(double t) const {
  if (!has_committed_) return true;
  return std::isinf(firstContact(committed_, std::max(0.0, t - committed_t0_), false));
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::replanDue(double t) const {
  if (!has_committed_) return true;
  const double since = t - last_replan_;
  // An emergency brake is unchecked by definition: re-planning it at every tick would
  // re-anchor it at the measured state (no position hold); retry at the minimum period.
  if (!committed_is_brake_ && !committedIsFree(t)) return true;
  if (since < options_.min_replan_period - 1e-9) return false;
  if (!plan_.ok() || since >= options_.max_replan_period - 1e-9) return true;
  return t >= plan_.t_commit_end - options_.commit_lead;
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::isSafePoint(const Vec3& p, const Vec3& vehicle) const {
  if (!map_->isFree(p, false)) return false;
  return options_.unknown_clearance <= 0.0 || unknownClearAt(p, vehicle, view_origin_.allFinite() ? view_origin_ : vehicle);
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::unknownClearAt(const Vec3& p, const Vec3& vehicle, const Vec3& origin) const {
  const double from_vehicle = (p - vehicle).norm();
  const double exempt = options_.unknown_clearance + 0.5 * map_->resolution();
  // The bearing is the route's, from its start: a vehicle held off its route (a wind
  // the controller does not know) would otherwise see the start of every route "behind"
  // it.
  const Vec3 d = p - origin;
  if (std::isfinite(heading_) && options_.unknown_view_half_angle < kPi &&
      from_vehicle < options_.unknown_blind + options_.unknown_ramp &&
      d.head<2>().norm() > 0.5 * map_->resolution() &&
      std::abs(std::remainder(std::atan2(d.y(), d.x()) - heading_, 2.0 * kPi)) > options_.unknown_view_half_angle) {
    // Out of the camera's view: the full radius, however near the vehicle, but for the
    // vehicle's own surroundings that the point is no nearer to than the vehicle or the
    // route's start (UnknownClearance::isClearAround(); centre distances, as
    // for the rest point in checkSafe()). Exempting whole samples near the vehicle
    // instead would let it creep on, exempt step by exempt step, into a face it never
    // saw (seed 48 [0,2,0] with a 30 m window: 0.1-0.6 m/s backwards, down to 0.227 m of
    // a trunk); so would exempting the surroundings it approaches (Table II seed 91
    // [0,2,0]: 0.04 m per replan, down to 0.05 m).
    return unknown_.isClearAround(*map_, p, options_.unknown_clearance + 0.5 * map_->resolution(), vehicle, exempt,
                                  origin);
  }
  // Within a replan the map does not change: the memo answers the many checks of the
  // same voxels (every commit point H re-checks the same stretch of the whole route).
  return memo_on_ ? unknown_.isClearAt(*map_, p, from_vehicle, &unknown_memo_)
                  : unknown_.isClearAt(*map_, p, from_vehicle);
}

template <class Map, class Searcher>
Check LocalPlanner<Map, Searcher>::checkSafe(const Route& route, const Vec3& vehicle) const {
  auto fail = [](const std::string& what, double t) {
    char buf[64];
    std::snprintf(buf, sizeof buf, " at route time %.3f s", t);
    return Error(Status::kInfeasible, "committed route " + what + buf);
  };
  if (route.endVelocity().norm() > 1e-6) return fail("does not end at rest", route.duration());
  const double v_cap = std::max(whole_params_.v_max, route.startVelocity().norm()) * (1.0 + 1e-6) + 1e-9;
  if (route.maxSpeed() > v_cap) return fail("exceeds v_max", 0.0);
  if (route.maxCommandedAcceleration() > whole_params_.a_max * (1.0 + 1e-6) + 1e-9)
    return fail("exceeds a_max (commanded)", 0.0);
  const double dt = options_.sample_spacing / std::max(route.maxSpeed(), 0.1);
  for (double u = 0.0;; u += dt) {
    const double s = std::min(u, route.duration());
    const Vec3 p = route.sample(s).p;
    if (!map_->isFree(p, false)) return fail("leaves known free space", s);
    if (options_.unknown_clearance > 0.0 && !unknownClearAt(p, vehicle, route.startPosition()))
      return fail("comes within the unknown-space clearance", s);
    if (s >= route.duration()) break;
  }
  // The rest point: no unknown voxel centre within r_rest (+ half a voxel), however
  // near the vehicle, except around the vehicle itself.
  const double r_rest = std::min(options_.unknown_rest_clearance, options_.unknown_clearance);
  const double half = 0.5 * map_->resolution();
  if (r_rest > 0.0 &&
      !unknown_.isClearAround(*map_, route.endPosition(), r_rest + half, vehicle, options_.unknown_clearance + half,
                              route.startPosition()))
    return fail("comes to rest within the unknown-space rest clearance", route.duration());
  return ok();
}

template <class Map, class Searcher>
void LocalPlanner<Map, Searcher>::appendHold(const Vec3& e_f, Route* route) const {
  RouteSegment hold;
  hold.a_cmd0 = -e_f;
  hold.duration = options_.hold_duration;
  route->append(hold);
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::straightBrake(const RouteSample& h, const Vec3& e_f, const Vec3& vehicle,
                                                Route* out) const {
  out->reset(h.p, h.v);
  const double speed = h.v.norm();
  const double a_max = whole_params_.a_max;
  if (speed > 1e-6) {
    // The largest b with |-b u - e_f| <= a_max (u the unit velocity), capped.
    const Vec3 u = h.v / speed;
    const double ue = u.dot(e_f);
    const double disc = ue * ue - e_f.squaredNorm() + a_max * a_max;
    if (disc <= 0.0) return false;
    const double b = std::min(options_.brake_deceleration, (-ue + std::sqrt(disc)) * (1.0 - 1e-9));
    if (!(b > 1e-3)) return false;
    RouteSegment s;
    s.a0 = -b * u;
    s.a_cmd0 = s.a0 - e_f;
    s.duration = speed / b;
    out->append(s);
  } else if (e_f.norm() > a_max) {
    return false;
  }
  appendHold(e_f, out);
  // Rest exactly: the brake's end velocity is zero up to rounding.
  const double dt = options_.sample_spacing / std::max(speed, 0.1);
  for (double t = 0.0;; t += dt) {
    const double s = std::min(t, out->duration());
    if (!isSafePoint(out->sample(s).p, vehicle)) return false;
    if (s >= out->duration()) return true;
  }
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::safeRoute(const RouteSample& h, const Vec3& s_goal, const Vec3& e_f,
                                            const Vec3& vehicle, Route* out, LocalPlan* plan) {
  if (!isSafePoint(s_goal, vehicle)) return false;
  ++plan->stats.safe_searches;
  safe_.search(KinoState{h.p, h.v}, KinoState{s_goal, Vec3::Zero()}, e_f, &result_);
  plan->stats.expanded += result_.stats.expanded;
  plan->stats.safe_status = result_.status;
  if (!result_.ok()) return false;
  *out = result_.route;
  appendHold(e_f, out);
  return static_cast<bool>(checkSafe(*out, vehicle));
}

template <class Map, class Searcher>
Route LocalPlanner<Map, Searcher>::emergencyBrake(const KinoState& state, const Vec3& e_f) const {
  Route r;
  r.reset(state.p, state.v);
  const double speed = state.v.norm();
  if (speed > 1e-6) {
    RouteSegment s;
    const double b = options_.brake_deceleration;
    s.a0 = -state.v * (b / speed);
    s.a_cmd0 = s.a0 - e_f;
    s.duration = speed / b;
    r.append(s);
  }
  appendHold(e_f, &r);
  return r;
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::alongRouteBrake(const Route& route, double s0, const Vec3& e_f, Route* out) const {
  const double end = route.duration();
  double sigma = std::min(std::max(s0, 0.0), end);
  const RouteSample start = route.sample(sigma);
  out->reset(start.p, start.v);
  const double a_max = whole_params_.a_max;
  if (!(e_f.norm() < a_max)) return false;
  // The path p(sigma(tau)): velocity c'(sigma) lambda, acceleration c''(sigma) lambda^2
  // + c'(sigma) lambda', lambda = sigma' falling from 1 to 0. Per piece, lambda' is the
  // brake's (-b / |c'|) or, where that with the path's own curvature would exceed
  // a_max under e_f, the hardest one within 0.95 a_max (lambda' = 0 always is: the
  // commanded c'' lambda^2 - e_f lies between the route's own and -e_f).
  const double a_solve = 0.95 * a_max, a_check = a_max * (1.0 - 1e-9);
  double lambda = 1.0;
  Vec3 v_prev = start.v;
  for (int piece = 0; piece < kAlongBrakeMaxPieces; ++piece) {
    const RouteSample c = route.sample(sigma);
    const double speed = c.v.norm();
    if (speed * lambda <= 1e-9 || sigma >= end) {
      if (v_prev.norm() > 1e-9) return false;  // (a route at rest before lambda reaches 0 ends here)
      appendHold(e_f, out);
      return true;
    }
    const Vec3 w = c.a * (lambda * lambda) - e_f;
    const double wc = w.dot(c.v), cc = speed * speed;
    const double disc = wc * wc - cc * (w.squaredNorm() - a_solve * a_solve);
    double rate = -options_.brake_deceleration / speed;
    if (disc >= 0.0) rate = std::max(rate, std::min(0.0, (-wc - std::sqrt(disc)) / cc));
    else rate = 0.0;
    bool placed = false;
    for (int halving = 0; halving < 8 && !placed; ++halving, rate *= 0.5) {
      double h = kAlongBrakePiece;
      double next = lambda + rate * h;
      if (next <= 0.0) {
        h = -lambda / rate;
        next = 0.0;
      }
      const double sigma_next = std::min(sigma + 0.5 * h * (lambda + next), end);
      const Vec3 v = next == 0.0 ? Vec3::Zero() : Vec3(route.sample(sigma_next).v * next);
      RouteSegment seg;
      seg.a0 = (v - v_prev) / h;
      seg.a_cmd0 = seg.a0 - e_f;
      seg.duration = h;
      if (!seg.a0.allFinite() || seg.a_cmd0.norm() > a_check) continue;
      out->append(seg);
      v_prev = v;
      lambda = next;
      sigma = sigma_next;
      placed = true;
    }
    if (!placed) return false;
  }
  return false;
}

template <class Map, class Searcher>
double LocalPlanner<Map, Searcher>::firstContact(const Route& route, double from, bool unknown_is_free) const {
  const double dt = options_.sample_spacing / std::max(route.maxSpeed(), 0.1);
  for (double u = from;; u += dt) {
    const double s = std::min(u, route.duration());
    if (!map_->isFree(route.sample(s).p, unknown_is_free)) return s;
    if (s >= route.duration()) return std::numeric_limits<double>::infinity();
  }
}

template <class Map, class Searcher>
bool LocalPlanner<Map, Searcher>::chooseLocalGoal(const Vec3& a, const Vec3& goal, LocalPlan* plan) {
  const double res = map_->resolution();
  const Aabb w = map_->window();
  const double m = options_.window_margin;
  Vec3 lo(w.min.x() + m, w.min.y() + m, w.min.z() + res), hi(w.max.x() - m, w.max.y() - m, w.max.z() - res);
  hi = hi.cwiseMax(lo);
  auto inMargin = [&](const Vec3& p) { return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all(); };
  auto freeNear = [&](const Vec3& p, Vec3* out) {
    if (map_->isFree(p, true)) {
      *out = p;
      return true;
    }
    for (double r = 0.3; r <= 3.0 + 1e-9; r += 0.3) {
      for (int k = 0; k < 16; ++k) {
        const double th = 2.0 * kPi * k / 16;
        const Vec3 q = p + r * Vec3(std::cos(th), std::sin(th), 0.0);
        if (inMargin(q) && map_->isFree(q, true)) {
          *out = q;
          return true;
        }
      }
    }
    return false;
  };

  if (!(goal_ == goal)) {
    goal_ = goal;
    has_local_goal_ = false;
    goal_detour_ = false;
  }
  const double inf = std::numeric_limits<double>::infinity();
  const double whole_left = has_whole_length_ ? std::max(0.0, whole_length_ - (a - whole_start_).norm()) : 0.0;
  const double guide_limit = options_.horizon * (1.0 + options_.goal_switch_ratio) + options_.goal_switch_margin;
  const bool whole_far =
      whole_left > options_.horizon * (1.0 + options_.goal_switch_whole_ratio) + options_.goal_switch_margin;
  const auto withinHorizon = [&](double guide_to_goal) { return guide_to_goal <= guide_limit && !whole_far; };
  // G itself, once it is G', is held to the horizon rule of every G' too: near in a
  // straight line but behind a wall the map has grown, the whole routes to it run far
  // around, and another way may win at each replan (seed 4 [0,2,0] with glibc's
  // AVX2/FMA variants masked: whole routes of 13-24 m and guides of 12-16 m to a G
  // 6-8 m away, the vehicle turning between two ways for 25 s until the time limit).
  // When the last whole route and the guide are both that long, G' follows the guide
  // (with its hysteresis), and G comes back only when the guide to it is near again.
  // A guide that fails proves nothing here: G stays, as before.
  int goal_near = -1;  // the guide to G within the horizon (1), beyond it (0), not yet asked (-1)
  const auto guideToGoalNear = [&] {
    if (goal_near < 0) goal_near = guideSearch(a, goal, plan) != Status::kOk || guide_path_.length <= guide_limit;
    return goal_near == 1;
  };
  const bool terminal = has_local_goal_ && (local_goal_ - goal).norm() < 1e-9;
  if (terminal && has_whole_length_ && whole_far && !guideToGoalNear()) goal_detour_ = true;
  // The current G' may stay when it is still usable at all.
  const bool usable = has_local_goal_ && whole_failures_ < options_.goal_failures && map_->isFree(local_goal_, true) &&
                      (terminal || (inMargin(local_goal_) && (local_goal_ - a).norm() > options_.refresh_distance)) &&
                      !(terminal && goal_detour_);
  if (usable && terminal) {
    plan->local_goal = local_goal_;
    return true;
  }
  auto choose = [&](const Vec3& g) {
    plan->stats.goal_moved = !has_local_goal_ || (g - local_goal_).norm() > 1e-9;
    if (plan->stats.goal_moved) has_whole_length_ = false;
    local_goal_ = g;
    has_local_goal_ = true;
    plan->local_goal = g;
    whole_failures_ = 0;
    return true;
  };
  // G itself when it is within the horizon and free.
  if ((goal - a).norm() <= options_.horizon && inMargin(goal) && map_->isFree(goal, true) &&
      (!goal_detour_ || guideToGoalNear())) {
    goal_detour_ = false;
    return choose(goal);
  }

  // The hysteresis test below compares the guide's way through the current G' (A ->
  // G' -> T, T the target G clamped into the window and moved free) with the fresh
  // guide A -> T. The fresh guide is at least as long as the octile distance between
  // the voxels of A and T, so when the way through G' passes the test against that
  // lower bound, it passes against the fresh guide too and G' stays: the fresh guide,
  // the longest of the three searches, is then not run. (The same decision, except
  // that a fresh guide proposing G' itself would also have reset the whole-route
  // failure count.)
  double first = inf, via = inf;
  bool have_via = false;
  Vec3 via_target = a;
  if (usable && freeNear(goal.cwiseMax(lo).cwiseMin(hi), &via_target)) {
    have_via = true;
    if (guideSearch(a, local_goal_, plan) == Status::kOk) {
      first = guide_path_.length;
      if (guideSearch(local_goal_, via_target, plan) == Status::kOk) via = first + guide_path_.length;
    }
    const double lower =
        res * detail::octileDistance(Vec3i(detail::voxelIndex(via_target, 1.0 / res) - detail::voxelIndex(a, 1.0 / res))) *
        (1.0 - 1e-12);
    if (withinHorizon(first) && via <= lower * (1.0 + options_.goal_switch_ratio) + options_.goal_switch_margin) {
      plan->stats.guide_status = Status::kOk;
      plan->local_goal = local_goal_;
      return true;
    }
  }

  // A fresh guide towards G (clamped into the window), then the turned targets.
  Vec3 d = goal - a;
  d.z() = 0.0;
  const double dist = d.norm();
  const Vec3 dir = dist > 1e-9 ? Vec3(d / dist) : Vec3::UnitX();
  const double turns[] = {0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.1, -2.1};
  Vec3 fresh = a, fresh_target = a;
  double fresh_length = 0.0;
  bool have_fresh = false;
  for (const double turn : turns) {
    Vec3 target = turn == 0.0 ? goal : Vec3(a + options_.horizon * (Eigen::AngleAxisd(turn, Vec3::UnitZ()) * dir));
    if (turn != 0.0) target.z() = goal.z();
    target = target.cwiseMax(lo).cwiseMin(hi);
    Vec3 free_target;
    if (!freeNear(target, &free_target)) continue;
    const Status st = guideSearch(a, free_target, plan);
    plan->stats.guide_status = st;
    if (st == Status::kStartInCollision || st == Status::kOutOfBounds || st == Status::kInvalidArgument) break;
    if (st != Status::kOk || guide_path_.points.empty()) continue;
    Vec3 g = detail::pointAlong(guide_path_.points, options_.horizon);
    if ((g - a).norm() < 1e-6) continue;
    // The guide ends at the target: when that is G (moved free), aim at it exactly.
    if ((g - free_target).norm() < 1e-9 && (free_target - goal).norm() < 1e-9) g = goal;
    fresh = g;
    fresh_target = free_target;
    fresh_length = guide_path_.length;
    have_fresh = true;
    // A turned target is a detour by construction: no comparison with the current G'.
    if (turn != 0.0) fresh_length = std::numeric_limits<double>::infinity();
    break;
  }
  if (!have_fresh) {
    if (usable) {
      plan->local_goal = local_goal_;
      return true;
    }
    has_local_goal_ = false;
    return false;
  }
  if (usable && (fresh - local_goal_).norm() > 1e-9) {
    // Hysteresis: keep the current G' unless the way through it (guide A -> G' -> the
    // same target) is longer than the fresh guide by more than goal_switch_ratio and
    // goal_switch_margin, so that the vehicle does not alternate between two ways
    // around an obstacle, yet gives up a G' that the growing map has made a detour.
    // G' must also still be within the horizon along the way: the growing map can put
    // a wall between A and a G' only metres away, so that the guide to it (or the whole
    // route the searcher found to it) runs around the wall, far beyond the horizon and
    // the map's window (seed 14: a G' 6 m away kept for 20 s with 17-24 m whole
    // routes). The fresh G' then lies `horizon` metres along the way instead. The
    // whole-route test has its own, wider ratio, as kinodynamic routes are longer
    // than grid paths.
    // (A finite fresh_length comes from the straight target, so via_target is its
    // fresh_target and the searches above are the ones this test needs.)
    if (std::isfinite(fresh_length) && !(have_via && (via_target - fresh_target).norm() < 1e-12)) {
      first = via = inf;
      if (guideSearch(a, local_goal_, plan) == Status::kOk) {
        first = guide_path_.length;
        if (guideSearch(local_goal_, fresh_target, plan) == Status::kOk) via = first + guide_path_.length;
      }
    }
    if (!std::isfinite(fresh_length) ||
        (via <= fresh_length * (1.0 + options_.goal_switch_ratio) + options_.goal_switch_margin && withinHorizon(first))) {
      plan->local_goal = local_goal_;
      return true;
    }
  }
  return choose(fresh);
}

template <class Map, class Searcher>
Status LocalPlanner<Map, Searcher>::guideSearch(const Vec3& from, const Vec3& to, LocalPlan* plan) {
  const Status st = guide_.search(from, to, &guide_path_);
  ++plan->stats.guide_searches;
  plan->stats.guide_expanded += guide_path_.expanded;
  return st;
}

template <class Map, class Searcher>
void LocalPlanner<Map, Searcher>::discardPrepared() {
  if (!prepared_.valid) return;
  const auto& g = prepared_.goal_state;
  goal_ = g.goal;
  local_goal_ = g.local_goal;
  has_local_goal_ = g.has_local_goal;
  whole_failures_ = g.whole_failures;
  has_whole_length_ = g.has_whole_length;
  goal_detour_ = g.goal_detour;
  prepared_.valid = false;
}

template <class Map, class Searcher>
KinoState LocalPlanner<Map, Searcher>::planStart(double t, const KinoState& state, bool* on_route) const {
  *on_route = has_committed_ && (committedReference(t).p - state.p).norm() <= options_.max_deviation;
  if (!*on_route) return state;
  const RouteSample ra = committedReference(t + options_.latency);
  return KinoState{ra.p, ra.v};
}

template <class Map, class Searcher>
void LocalPlanner<Map, Searcher>::prepare(double t, const KinoState& state, const Vec3& goal) {
  discardPrepared();
  if (!std::isfinite(t) || !state.p.allFinite() || !state.v.allFinite() || !goal.allFinite() ||
      !options_.bounds.contains(goal))
    return;
  Stopwatch clock;
  bool on_route = false;
  const KinoState a = planStart(t, state, &on_route);
  Prepared& saved = prepared_;  // the G' state before the choice, restored if it is not used
  saved.goal_state = {goal_, local_goal_, has_local_goal_, whole_failures_, has_whole_length_, goal_detour_};
  LocalPlan& scratch = prepare_scratch_;
  scratch.stats = LocalPlanStats{};
  Prepared& pre = prepared_;
  pre.ok = chooseLocalGoal(a.p, goal, &scratch);
  pre.guide_status = scratch.stats.guide_status;
  pre.goal_moved = scratch.stats.goal_moved;
  pre.guide_searches = scratch.stats.guide_searches;
  pre.guide_expanded = scratch.stats.guide_expanded;
  pre.local_goal = scratch.local_goal;
  pre.t = t;
  pre.p = state.p;
  pre.v = state.v;
  pre.goal = goal;
  pre.time_s = clock.seconds();
  pre.valid = true;
}

template <class Map, class Searcher>
const LocalPlan& LocalPlanner<Map, Searcher>::replan(double t, const KinoState& state, const Vec3& goal,
                                                       const Vec3& e_f) {
  Stopwatch clock;
  LocalPlan& plan = plan_;
  last_replan_ = t;
  unknown_memo_.clear();  // the map may have changed since the last replan
  struct MemoScope {
    bool* on;
    ~MemoScope() { *on = false; }
  } memo_scope{&memo_on_};
  memo_on_ = true;
  plan.stats = LocalPlanStats{};
  plan.replaced = plan.safe_fallback = plan.emergency_brake = false;
  plan.whole.reset(state.p);
  plan.safe.reset(state.p);
  double prepared_s = 0.0;  // prepare()'s time, when its G' is used
  auto finish = [&](Status status, std::string message) -> const LocalPlan& {
    plan.status = status;
    plan.message = std::move(message);
    plan.stats.time_s = prepared_s + clock.seconds();
    return plan;
  };
  if (!std::isfinite(t) || !state.p.allFinite() || !state.v.allFinite() || !goal.allFinite() || !e_f.allFinite())
    return finish(Status::kInvalidArgument, "LocalPlanner::replan: non-finite time, state, goal or disturbance");
  if (!options_.bounds.contains(goal))
    return finish(Status::kInvalidArgument, "LocalPlanner::replan: goal outside the bounds");

  // The plan start A: where the committed route will be when the plan takes effect.
  bool on_route = false;
  const KinoState a = planStart(t, state, &on_route);
  Route prefix;
  if (on_route)
    prefix = committed_.slice(t - committed_t0_, t + options_.latency - committed_t0_);
  else
    prefix.reset(state.p, state.v);
  const Vec3& vehicle = state.p;
  const double t_a = t + (on_route ? options_.latency : 0.0);
  struct OriginScope {
    Vec3* origin;
    ~OriginScope() { *origin = Vec3::Constant(std::numeric_limits<double>::quiet_NaN()); }
  } origin_scope{&view_origin_};
  view_origin_ = a.p;  // the bearings of isSafePoint()

  Status failure = Status::kOk;
  std::string why;
  Vec3 last_safe = a.p;  // the failed whole route's last safe point, for the fallback
  bool have_last_safe = false;
  plan.look = goal;
  Stopwatch phase_clock;
  bool have_goal = false;
  const Prepared& pre = prepared_;
  if (pre.valid && pre.t == t && pre.p == state.p && pre.v == state.v && pre.goal == goal) {
    have_goal = pre.ok;  // chosen by prepare(): the planner's G' state is already updated
    plan.stats.guide_status = pre.guide_status;
    plan.stats.goal_moved = pre.goal_moved;
    plan.stats.guide_searches = pre.guide_searches;
    plan.stats.guide_expanded = pre.guide_expanded;
    if (pre.ok) plan.local_goal = pre.local_goal;  // (a failed choice leaves it, as below)
    plan.stats.guide_time_s = prepared_s = pre.time_s;
    prepared_.valid = false;
  } else {
    discardPrepared();  // a choice for other inputs: as if prepare() had not run
    have_goal = chooseLocalGoal(a.p, goal, &plan);
    plan.stats.guide_time_s = phase_clock.seconds();
  }
  if (!have_goal) {
    failure = plan.stats.guide_status == Status::kStartInCollision ? Status::kStartInCollision : Status::kNoPath;
    why = std::string("no local goal: the guide towards G failed (") + std::string(toString(plan.stats.guide_status)) + ")";
  } else {
    plan.look = plan.local_goal;
    phase_clock.reset();
    const Status ws = whole_.search(a, KinoState{plan.local_goal, Vec3::Zero()}, e_f, &result_);
    plan.stats.whole_time_s = phase_clock.seconds();
    plan.stats.whole_status = ws;
    plan.stats.expanded += result_.stats.expanded;
    if (ws != Status::kOk) {
      ++whole_failures_;
      failure = ws == Status::kTimeout || ws == Status::kMaxIterations || ws == Status::kStartInCollision ||
                        ws == Status::kOutOfBounds || ws == Status::kInvalidArgument
                    ? ws
                    : Status::kNoPath;
      why = "whole route: " + result_.message;
    } else {
      whole_failures_ = 0;
      plan.whole = result_.route;
      has_whole_length_ = true;
      whole_length_ = plan.whole.length();
      whole_start_ = a.p;
      const Route& whole = plan.whole;
      // Sample the whole route: where it first stops being safe, and its safe points.
      const double dt = options_.sample_spacing / std::max(whole.maxSpeed(), 0.1);
      double t_exit = -1.0, arc = 0.0, look_arc = -1.0;
      Vec3 prev = whole.startPosition();
      scratch_.clear();
      std::vector<double>& arcs = scratch_;  // pairs (t, arc) of safe samples, interleaved
      for (double u = 0.0;; u += dt) {
        const double s = std::min(u, whole.duration());
        const Vec3 p = whole.sample(s).p;
        arc += (p - prev).norm();
        prev = p;
        if (look_arc < 0.0 && arc >= 3.0) {
          plan.look = p;
          look_arc = arc;
        }
        if (t_exit < 0.0) {
          if (isSafePoint(p, vehicle)) {
            arcs.push_back(s);
            arcs.push_back(arc);
          } else {
            t_exit = s;
          }
        }
        if (s >= whole.duration()) break;
      }
      if (look_arc < 0.0) plan.look = plan.local_goal;
      auto commit = [&](double t_h, const Route& safe) {
        Route c;
        c.reset(prefix.startPosition(), prefix.startVelocity());
        c.append(prefix);
        c.append(whole.slice(0.0, t_h));
        c.append(safe);
        if (const Check chk = checkSafe(c, vehicle); !chk) {
          plan.stats.safe_status = Status::kInfeasible;
          return false;
        }
        committed_ = std::move(c);
        committed_t0_ = t;
        has_committed_ = true;
        committed_is_brake_ = false;
        plan.safe = safe;
        plan.t_commit_end = t_a + t_h;
        plan.safe_goal = committed_.endPosition();
        return true;
      };
      bool done = false;
      bool on_edge = false;
      if (t_exit >= 0.0 && t_exit < options_.h_step && a.v.norm() < options_.edge_rest_speed) {
        // On the margin's edge (LocalPlannerOptions::edge_rest_speed): the route clips
        // a known obstacle's margin at once. Seed 72 [0,2,0]: at rest 1 cm outside the
        // main margin, every whole route clipped an inflated voxel's corner for 0.03 s
        // between the search's samples; A was the only commit point and the vehicle held
        // there for 55 s, replanning the same route.
        const Vec3i pe = map_->toIndex(whole.sample(t_exit).p);
        on_edge = map_->state(pe) != CellState::kUnknown && !map_->isFree(pe, true);
      }
      if (on_edge) {
        failure = Status::kStartInCollision;
        why = "whole route: the plan start is on the margin's edge (the route enters a known obstacle's margin at once)";
      } else if (t_exit < 0.0) {
        // Safe to its end (which is at rest at G'): commit it whole.
        Route rest;
        rest.reset(whole.endPosition());
        appendHold(e_f, &rest);
        ++plan.stats.h_candidates;
        done = commit(whole.duration(), rest);
      } else {
        // S: the last safe sample at least safe_goal_backoff before the exit.
        const std::size_t n = arcs.size() / 2;
        Vec3 s_goal = a.p;
        bool have_s = false;
        if (n > 0) {
          const double arc_exit = arcs[2 * (n - 1) + 1];
          for (std::size_t i = n; i-- > 0;) {
            if (arcs[2 * i + 1] <= arc_exit - options_.safe_goal_backoff) {
              s_goal = whole.sample(arcs[2 * i]).p;
              have_s = true;
              break;
            }
          }
        }
        if (have_s) {
          last_safe = s_goal;
          have_last_safe = true;
        }
        // H from late to early, then A itself.
        for (int k = 1; k <= options_.max_h_candidates + 1 && !done; ++k) {
          double t_h = k <= options_.max_h_candidates ? t_exit - k * options_.h_step : 0.0;
          if (t_h <= 0.0) {
            t_h = 0.0;
            k = options_.max_h_candidates + 1;  // A is the last candidate
          }
          ++plan.stats.h_candidates;
          const RouteSample h = whole.sample(t_h);
          Route safe;
          if ((straightBrake(h, e_f, vehicle, &safe) && commit(t_h, safe)) ||
              (have_s && safeRoute(h, s_goal, e_f, vehicle, &safe, &plan) && commit(t_h, safe))) {
            done = true;
          }
        }
      }
      if (done) {
        plan.committed = committed_;
        plan.t_start = committed_t0_;
        plan.replaced = true;
        return finish(Status::kOk, "");
      }
      if (!on_edge) {
        failure = Status::kInfeasible;
        why = "no safe route from any commit point H";
      }
    }
  }

  // The replan failed: keep the committed route while it is free (or while braking:
  // a new brake from the measured state would lose the position the first one holds).
  if (has_committed_ && (committed_is_brake_ || committedIsFree(t))) {
    plan.committed = committed_;
    plan.t_start = committed_t0_;
    return finish(failure, why + "; the previous committed route is kept");
  }
  // Blocked (or none): a safe route from A, else an emergency brake.
  const RouteSample ra{a.p, a.v, Vec3::Zero(), Vec3::Zero()};
  Route safe;
  // Each candidate is taken only when the prefix and it pass checkSafe() together.
  auto adopt = [&]() {
    Route c;
    c.reset(prefix.startPosition(), prefix.startVelocity());
    c.append(prefix);
    c.append(safe);
    if (!checkSafe(c, vehicle)) return false;
    committed_ = std::move(c);
    plan.safe = safe;
    plan.safe_fallback = true;
    return true;
  };
  bool found = straightBrake(ra, e_f, vehicle, &safe) && adopt();
  if (!found && on_route) found = alongRouteBrake(committed_, t_a - committed_t0_, e_f, &safe) && adopt();
  if (!found && has_committed_) found = safeRoute(ra, committed_.endPosition(), e_f, vehicle, &safe, &plan) && adopt();
  if (!found && have_last_safe) found = safeRoute(ra, last_safe, e_f, vehicle, &safe, &plan) && adopt();
  committed_is_brake_ = !found;
  if (!found) {
    Route brake = emergencyBrake(state, e_f);
    Route along;
    if (on_route && alongRouteBrake(committed_, t - committed_t0_, e_f, &along) &&
        firstContact(along, 0.0, true) >= firstContact(brake, 0.0, true))
      brake = std::move(along);
    committed_ = std::move(brake);
    plan.emergency_brake = true;
    ++emergency_brakes_;
  }
  committed_t0_ = t;
  has_committed_ = true;
  plan.committed = committed_;
  plan.t_start = t;
  plan.t_commit_end = t_a;
  plan.safe_goal = committed_.endPosition();
  plan.replaced = true;
  return finish(failure, why + (found ? "; a safe route from the plan start replaced the blocked route"
                                      : "; emergency brake (the committed route is blocked, no safe route)"));
}

}  // namespace kinojgm
