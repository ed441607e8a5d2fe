#pragma once
/// @file
/// Implementation of KinoJss<Map> (included by kino_jss.hpp).

#include <cmath>
#include <stdexcept>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/search/kino_jss.hpp"
#include "kinojgm/search/obvp.hpp"

namespace kinojgm {

namespace detail {

/// Largest lambda in [0, 1] with |lambda a - e| <= r (the ray lambda a leaves the
/// ball of radius r around e), or -1 when even lambda = 0 is outside (|e| > r).
inline double scaleIntoBall(const Vec3& a, const Vec3& e, double r) {
  const double ee = e.squaredNorm() - r * r;
  if (ee > 0.0) return -1.0;
  const double aa = a.squaredNorm();
  if (aa == 0.0) return 1.0;
  const double ae = a.dot(e);
  const double disc = ae * ae - aa * ee;  // >= 0 because ee <= 0
  const double lambda = (ae + std::sqrt(std::max(0.0, disc))) / aa;
  return std::min(1.0, lambda);
}

}  // namespace detail

template <class Map>
KinoJss<Map>::KinoJss(const Map& map, const SearchParams& params)
    : map_(&map), params_(params), rng_(params.kino_jss.seed), rng_after_cache_(params.kino_jss.seed) {
  if (Check c = params_.validate(); !c) throw std::invalid_argument(c.message());
  if (3.0 * params_.kino_jss.disturbance_noise_sigma >= params_.a_max)
    throw std::invalid_argument("KinoJssParams: 3 * disturbance_noise_sigma must be below a_max");
  ws_.allocate(params_.max_nodes);
  if (params_.kino_jss.guide_cell_voxels > 0) guide_.allocate(params_.kino_jss.guide_max_cells);
  // Escape motions: KinoRs's grid of commanded inputs, within the noise-reduced limit.
  escape_inputs_ = detail::inputGrid(params_.a_max - 3.0 * params_.kino_jss.disturbance_noise_sigma,
                                     params_.kino_rs.accel_levels, true);
  escape_durations_ = detail::initDurations(params_.kino_rs);
  // The root's motion set is the largest: 7 x 2 pyramid + brake + coast, at most 26
  // forced neighbours, and the escape grid over every init duration.
  motions_.reserve(16 + 26 + escape_inputs_.size() * escape_durations_.size());
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z) {
        if (x == 0 && y == 0 && z == 0) continue;
        lattice_int_.emplace_back(x, y, z);
        lattice_.push_back(Vec3(x, y, z).normalized());
      }
  const double th = params_.kino_jss.pyramid_half_angle;
  pyramid_cs_[0] = std::cos(th);
  pyramid_cs_[1] = std::sin(th);
  pyramid_cs_[2] = std::cos(2.0 * th);
  pyramid_cs_[3] = std::sin(2.0 * th);
  for (int i = 0; i < 26; ++i)
    for (int j = 0; j < 26; ++j)
      if (j != i && (lattice_int_[j] - lattice_int_[i]).cwiseAbs().maxCoeff() == 1) adjacent_[i] |= 1u << j;
}

template <class Map>
Vec3 KinoJss<Map>::nextNoise() {
  if (noise_pos_ < noise_.size()) return noise_[noise_pos_++];
  // Past the cache: the generator must stand at draw noise_pos_. It does, unless an
  // earlier search ran it further and this one has just left the cache.
  if (noise_drawn_ != noise_pos_) {
    rng_ = rng_after_cache_;
    noise_drawn_ = noise_pos_;
  }
  const Vec3 n = rng_.normalVec3(params_.kino_jss.disturbance_noise_sigma);
  ++noise_drawn_;
  ++noise_pos_;
  const std::size_t cache = params_.kino_jss.noise_cache_draws;
  if (noise_.size() < cache) {
    noise_.push_back(n);
    if (noise_.size() == cache) rng_after_cache_ = rng_;
  }
  return n;
}

template <class Map>
SearchResult KinoJss<Map>::search(const KinoState& start, const Vec3& goal, const Vec3& disturbance) {
  SearchResult out;
  KinoState g;
  g.p = goal;
  search(start, g, disturbance, &out);
  return out;
}

template <class Map>
bool KinoJss<Map>::feasible(const Vec3& v, const Vec3& a, const Vec3& a_cmd, double tau) const {
  constexpr double kTol = 1e-9;
  if (a_cmd.norm() > params_.a_max * (1.0 + kTol)) return false;
  const double cap = detail::endSpeedCap(v.norm(), params_.v_max, params_.overspeed_decay * params_.a_max * tau);
  return (v + tau * a).norm() <= cap * (1.0 + kTol);
}

template <class Map>
void KinoJss<Map>::pyramidMotions(const Vec3& p, const Vec3& v, const Vec3& goal_p, const Vec3& e_f) {
  const KinoJssParams& jp = params_.kino_jss;
  const double tau = jp.tau;
  const double sigma = jp.disturbance_noise_sigma;
  const double a_lim = params_.a_max - 3.0 * sigma;
  const Vec3 to_goal = goal_p - p;
  const double dist = to_goal.norm();
  Vec3 g;
  if (dist > 1e-9)
    g = to_goal / dist;
  else if (v.norm() > 1e-9)
    g = v.normalized();
  else
    g = Vec3::UnitX();
  Vec3 e1 = Vec3::UnitZ().cross(g);
  if (e1.norm() < 1e-6) e1 = Vec3::UnitY();
  e1.normalize();
  const Vec3 e2 = g.cross(e1);
  const double c1 = pyramid_cs_[0], s1 = pyramid_cs_[1], c2 = pyramid_cs_[2], s2 = pyramid_cs_[3];
  const Vec3 dirs[7] = {g, c1 * g + s1 * e1, c1 * g - s1 * e1, c1 * g + s1 * e2, c1 * g - s1 * e2,
                        c2 * g + s2 * e1, c2 * g - s2 * e1};
  const double speed = std::min(jp.cruise_speed_fraction * params_.v_max, std::sqrt(2.0 * jp.approach_deceleration * dist));
  auto add = [&](const Vec3& a_kin) {
    // E_fcor = E_f + n: the route follows a_kin + n, the vehicle commands a_kin - E_f + n.
    const Vec3 n = nextNoise();
    motions_.push_back(Motion{a_kin - e_f, a_kin + n, a_kin - e_f + n, tau});
  };
  for (const Vec3& d : dirs) {
    const Vec3 a = (speed * d - v) / tau;
    const double lambda = detail::scaleIntoBall(a, e_f, a_lim);
    if (lambda <= 0.0) continue;
    add(lambda * a);
    add(0.5 * lambda * a);
  }
  const double speed0 = v.norm();
  if (speed0 > 1e-6) {
    const Vec3 brake = -v / tau;
    const double lambda = detail::scaleIntoBall(brake, e_f, a_lim);
    if (lambda > 0.0) add(lambda * brake);
    if (e_f.norm() <= a_lim) add(Vec3::Zero());  // coast
  }
}

template <class Map>
void KinoJss<Map>::escapeMotions(const Vec3& e_f, bool root) {
  const double tau = params_.kino_jss.tau;
  for (const Vec3& u : escape_inputs_) {  // commanded accelerations
    if (root) {
      for (const double d : escape_durations_) {
        const Vec3 n = nextNoise();
        motions_.push_back(Motion{u, u + e_f + n, u + n, d});
      }
    } else {
      const Vec3 n = nextNoise();
      motions_.push_back(Motion{u, u + e_f + n, u + n, tau});
    }
  }
}

template <class Map>
bool KinoJss<Map>::occupiedAround(const Vec3& p, SearchStats* st) const {
  const double r = params_.kino_jss.occupied_check_radius;
  const bool unknown_free = params_.unknown_is_free;
  for (int k = 1; k <= 2; ++k) {
    const double rk = 0.5 * k * r;
    for (const Vec3& u : lattice_) {
      ++st->collision_checks;
      if (!map_->isFree(Vec3(p + rk * u), unknown_free)) return true;
    }
  }
  return false;
}

template <class Map>
void KinoJss<Map>::forcedMotions(const Vec3& p, const Vec3& v, const Vec3& goal_p, const Vec3& e_f, SearchStats* st) {
  const KinoJssParams& jp = params_.kino_jss;
  // One voxel per sample: this only classifies directions (the motions to the forced
  // neighbours are collision-checked at half a voxel like every other primitive).
  const double step = map_->resolution();
  const double rn = jp.neighbor_distance;
  // Blocked (the straight line to the neighbour at rn not free, one sample per voxel),
  // classified lazily: only candidates and their lattice neighbours are ever needed.
  // -1 not yet classified, else 0 / 1.
  int blocked[26];
  for (int& b : blocked) b = -1;
  auto is_blocked = [&](int i) {
    if (blocked[i] < 0)
      blocked[i] = !detail::straightFree(*map_, p, p + rn * lattice_[i], step, params_.unknown_is_free,
                                         &st->collision_checks);
    return blocked[i] == 1;
  };
  Vec3 t;
  if (v.norm() > 0.1)
    t = v.normalized();
  else if ((goal_p - p).norm() > 1e-9)
    t = (goal_p - p).normalized();
  else
    t = Vec3::UnitX();
  int natural = 0;
  double best_dot = -2.0;
  for (int i = 0; i < 26; ++i) {
    const double d = lattice_[i].dot(t);
    if (d > best_dot) {
      best_dot = d;
      natural = i;
    }
  }
  for (int i = 0; i < 26; ++i) {
    if (i == natural || lattice_[i].dot(t) < -0.25 || is_blocked(i)) continue;
    bool beside = false;  // a lattice neighbour of i is blocked
    for (std::uint32_t m = adjacent_[i]; m != 0 && !beside; m &= m - 1) beside = is_blocked(__builtin_ctz(m));
    if (!beside) continue;
    const Vec3 q = p + rn * lattice_[i];
    const Vec3 n = nextNoise();
    for (int k = 0; k < 3; ++k) {
      const double tau_f = jp.tau * (1.0 + 0.5 * k);
      const Vec3 a = 2.0 * (q - p - v * tau_f) / (tau_f * tau_f);  // posToMotion
      const Motion m{a - e_f, a + n, a - e_f + n, tau_f};
      if (feasible(v, m.a, m.a_cmd, tau_f)) {
        motions_.push_back(m);
        break;
      }
    }
  }
}

template <class Map>
Status KinoJss<Map>::search(const KinoState& start, const KinoState& goal, const Vec3& disturbance,
                            SearchResult* out) {
  using detail::NodeState;
  using detail::SearchNode;
  Stopwatch watch;
  const Deadline deadline(params_.time_budget);
  out->stats = SearchStats{};
  out->message.clear();
  out->route.reset(start.p, start.v);
  SearchStats& st = out->stats;
  auto finish = [&](Status s) {
    st.nodes_used = ws_.used;
    st.time_s = watch.seconds();
    out->status = s;
    return s;
  };
  if (!detail::checkQuery(*map_, params_, start, goal, disturbance, out)) return finish(out->status);
  if ((start.p - goal.p).norm() < 1e-9 && (start.v - goal.v).norm() < 1e-9) return finish(Status::kOk);

  const KinoJssParams& jp = params_.kino_jss;
  const Map& map = *map_;
  const bool unknown_free = params_.unknown_is_free;
  // Closed-set resolution of stages 0 and 1 (KinoJssParams::resolution), and of the
  // last stage (SearchParams::resolution); see the escalation below.
  const double coarse_res = jp.resolution > 0.0 ? jp.resolution : params_.resolution;
  double inv_res = 1.0 / coarse_res;
  int stage = 0;  // 0 plain, 1 guided, 2 guided with the fine closed set, 3 also complete motions
  const double step = 0.5 * map.resolution();
  const double v_max = params_.v_max;
  const double heu_w = jp.lambda_heu * (1.0 + jp.tie_breaker);
  const Vec3& e_f = disturbance;

  ws_.reset();
  auto& nodes = ws_.nodes;
  bool guided = false;
  auto build_guide = [&] {
    Stopwatch guide_watch;
    Vec3 lo, hi;
    detail::probeWindow(map, start.p, map.resolution(), 1e4, &lo, &hi);
    guided = guide_.build(map, unknown_free, lo, hi, jp.guide_cell_voxels, start.p, goal.p, jp.guide_stretch,
                          jp.guide_margin, &st.collision_checks);
    st.guide_cells = guide_.settled();
    st.guide_time_s = guide_watch.seconds();
  };
  const bool use_guide = jp.guide_cell_voxels > 0;
  if (use_guide && jp.guide_after_expansions == 0) build_guide();
  // The OBVP estimate with the displacement stretched to the geodesic distance.
  auto heuristic = [&](const Vec3& p, const Vec3& v) {
    const Vec3 dp = goal.p - p;
    if (!guided) return obvpHeuristic(dp, v, goal.v, jp.w_time, v_max, nullptr, e_f);
    const double d = guide_.distance(p);
    if (!std::isfinite(d)) return d;
    const double e = dp.norm();
    return obvpHeuristic(e > 1e-9 && d > e ? Vec3(dp * (d / e)) : dp, v, goal.v, jp.w_time, v_max, nullptr, e_f);
  };
  auto near_goal = [&](const Vec3& p) { return (p - goal.p).norm() <= jp.shot_radius; };

  // A fresh search from the start (every stage begins with one). False when the guide
  // proves the goal cut off from the start.
  std::uint32_t best = 0;  // the expanded node nearest the goal (the root first)
  double best_dist = (start.p - goal.p).norm();
  auto restart = [&] {
    best = 0;
    best_dist = (start.p - goal.p).norm();
    ws_.reset();
    rewindNoise();
    const std::uint32_t root = ws_.newNode();
    SearchNode& n = nodes[root];
    n = SearchNode{};
    n.p = start.p;
    n.v = start.v;
    n.h = heuristic(n.p, n.v);
    n.f = heu_w * n.h;
    n.key = detail::voxelKey(n.p, inv_res);
    ws_.table.insert(n.key, root);
    ws_.heap.push(n.f, root);
    ++st.opened;
    return std::isfinite(n.h);
  };
  auto cut_off = [&] {
    out->message = "KinoJss: the goal is not connected to the start in the map";
    return finish(Status::kNoPath);
  };
  if (!restart()) return cut_off();
  constexpr std::uint32_t root = 0;
  RouteSegment shot;
  bool pool_full = false;
  auto partial = [&](Status s, const char* msg) {
    detail::buildRoute(nodes, best, start.p, start.v, nullptr, &ws_.chain, &out->route);
    out->message = msg;
    return finish(s);
  };
  // A primitive from (p, v) with motion m: collision-free?
  auto free = [&](const Vec3& p, const Vec3& v, const Motion& m) {
    const double bound = std::max(v.norm(), (v + m.tau * m.a).norm());
    return detail::segmentFree(map, p, v, m.a, Vec3::Zero(), m.tau, bound, step, unknown_free, &st.collision_checks);
  };
  // Allocates a node for state (p, v) reached from `parent` by m, with cost g.
  auto make = [&](std::uint32_t parent, const Vec3& p, const Vec3& v, const Motion& m, double g) -> std::uint32_t {
    if (ws_.full()) {
      pool_full = true;
      return detail::kNoNode;
    }
    const std::uint32_t id = ws_.newNode();
    SearchNode& n = nodes[id];
    n = SearchNode{};
    n.p = p;
    n.v = v;
    n.a = m.a;
    n.a_cmd = m.a_cmd;
    n.tau = m.tau;
    n.g = g;
    n.parent = parent;
    n.state = NodeState::kJump;
    return id;
  };
  // Inserts the chain end `id` into the open set (Algorithm 3's insertion), or drops
  // it (rolling the pool back to `rollback`) when its voxel is closed or an open node
  // there is at least as cheap.
  auto insert = [&](std::uint32_t id, std::size_t rollback) {
    SearchNode& n = nodes[id];
    n.key = detail::voxelKey(n.p, inv_res);
    const std::uint32_t existing = ws_.table.find(n.key);
    if (existing != detail::kNoNode &&
        (nodes[existing].state == NodeState::kClosed || nodes[existing].g <= n.g)) {
      ws_.used = rollback;
      return;
    }
    n.h = heuristic(n.p, n.v);
    if (!std::isfinite(n.h)) {  // cannot reach the goal (the guide proves it)
      ws_.used = rollback;
      return;
    }
    n.f = n.g + heu_w * n.h;
    if (existing != detail::kNoNode) {
      // Improve the open node in place: it takes the new state and chain.
      SearchNode& o = nodes[existing];
      const std::uint32_t parent = n.parent;
      o = n;
      o.parent = parent;
      o.state = NodeState::kOpen;
      ws_.heap.push(o.f, existing);
      // The improved node reuses `existing`; the chain end's slot is dropped if it is
      // the pool's last entry (it always is: nothing was allocated after it).
      if (ws_.used == static_cast<std::size_t>(id) + 1) ws_.used = id;
    } else {
      n.state = NodeState::kOpen;
      ws_.table.insert(n.key, id);
      ws_.heap.push(n.f, id);
    }
    ++st.opened;
  };

  // Escalation when the open set empties without a proof (a hybrid A*'s closed voxels
  // and dominance pruning discard states, so an empty open set proves nothing): the
  // plain search restarts guided; the guided one restarts with the fine closed set.
  // Returns false when there is nothing left to try.
  auto escalate = [&]() -> bool {
    if (stage == 0 && use_guide) {
      if (!guided) build_guide();
      if (guided) {
        stage = 1;
        return true;
      }
    }
    if (stage < 2 && params_.resolution < coarse_res) {
      stage = 2;
      inv_res = 1.0 / params_.resolution;
      return true;
    }
    if (stage < 3 && jp.escape_motions) {
      stage = 3;
      inv_res = 1.0 / std::min(params_.resolution, coarse_res);
      return true;
    }
    return false;
  };
  for (;;) {
  while (!ws_.heap.empty()) {
    const detail::OpenHeap::Entry e = ws_.heap.pop();
    if (nodes[e.node].state != NodeState::kOpen || nodes[e.node].f != e.f) continue;  // stale entry
    if (deadline.expired()) return partial(Status::kTimeout, "KinoJss: time budget exhausted; best partial route");
    if (pool_full) return partial(Status::kMaxIterations, "KinoJss: node pool exhausted; best partial route");
    const std::uint32_t cur = e.node;
    const Vec3 cp = nodes[cur].p, cv = nodes[cur].v;
    const double cg = nodes[cur].g;
    const std::int64_t ckey = nodes[cur].key;

    // Algorithm 1: nearGoal -> analytic shot.
    if (near_goal(cp) &&
        detail::tryShot(map, params_, cp, cv, goal, e_f, jp.w_time, detail::AccelCheck::kCommandedNorm, step, &shot,
                        &st)) {
      detail::buildRoute(nodes, cur, start.p, start.v, &shot, &ws_.chain, &out->route);
      return finish(Status::kOk);
    }
    if (params_.max_expansions != 0 && st.expanded >= params_.max_expansions)
      return partial(Status::kMaxIterations, "KinoJss: max_expansions reached; best partial route");
    nodes[cur].state = NodeState::kClosed;
    ++st.expanded;
    if (stage == 0 && use_guide && st.expanded > static_cast<std::size_t>(jp.guide_after_expansions)) {
      // The plain heuristic has not reached the goal: restart, guided. (A restart, not a
      // re-ranking of the open set: the first attempt's closed voxels, reached with
      // whatever velocity, would block the corridors the guided search needs.)
      build_guide();
      if (guided) {
        stage = 1;
        ++st.restarts;
        if (!restart()) return cut_off();
        continue;
      }
    }
    const double dist = (cp - goal.p).norm();
    if (dist < best_dist) {
      best_dist = dist;
      best = cur;
    }

    // Algorithm 2: JSSMotion = pyramid motions + forced-neighbour motions.
    motions_.clear();
    pyramidMotions(cp, cv, goal.p, e_f);
    const bool obstacles_around = occupiedAround(cp, &st);
    if (obstacles_around) forcedMotions(cp, cv, goal.p, e_f, &st);
    if (stage == 3 || (jp.escape_motions && cur == root && obstacles_around)) escapeMotions(e_f, cur == root);

    for (const Motion& m0 : motions_) {
      ++st.generated;
      if (!feasible(cv, m0.a, m0.a_cmd, m0.tau)) continue;  // checkFea
      Vec3 p = cp + m0.tau * cv + (0.5 * m0.tau * m0.tau) * m0.a;
      Vec3 v = cv + m0.tau * m0.a;
      if (!map.inWindow(p)) continue;
      const std::int64_t key = detail::voxelKey(p, inv_res);
      if (key == ckey) continue;  // no progress
      const std::uint32_t existing = ws_.table.find(key);
      if (existing != detail::kNoNode && nodes[existing].state == NodeState::kClosed) continue;  // line 5: !inClose
      double g = cg + (m0.a_cmd.squaredNorm() + jp.w_time) * m0.tau;
      if (existing != detail::kNoNode && nodes[existing].g <= g) continue;  // dominated (as insert() would decide)
      if (!free(cp, cv, m0)) continue;
      const std::size_t rollback = ws_.used;
      std::uint32_t id = make(cur, p, v, m0, g);
      if (id == detail::kNoNode) break;

      // Algorithm 3: KinoJSSRecursion, iteratively.
      Motion m = m0;
      int depth = 0;
      double jumped = 0.0;
      while (true) {
        if (depth >= jp.max_jump_depth || jumped >= jp.max_jump_length || near_goal(p) || occupiedAround(p, &st))
          break;
        // Natural continuation: the same nominal motion, freshly noised; else coast.
        const Vec3 n = nextNoise();
        Motion next{m.m, m.m + e_f + n, m.m + n, jp.tau};
        if (!feasible(v, next.a, next.a_cmd, next.tau) || (v + next.tau * next.a).dot(v) <= 0.0) {
          next = Motion{-e_f, n, n - e_f, jp.tau};
          if (!feasible(v, next.a, next.a_cmd, next.tau)) break;
        }
        const Vec3 np = p + next.tau * v + (0.5 * next.tau * next.tau) * next.a;
        const Vec3 nv = v + next.tau * next.a;
        if (!map.inWindow(np) || !free(p, v, next)) break;
        const double seg_len = std::max(v.norm(), nv.norm()) * next.tau;  // bound on the arc length
        g += (next.a_cmd.squaredNorm() + jp.w_time) * next.tau;
        const std::uint32_t nid = make(id, np, nv, next, g);
        if (nid == detail::kNoNode) break;
        ++st.jumped;
        id = nid;
        p = np;
        v = nv;
        m = next;
        ++depth;
        jumped += seg_len;
      }
      if (pool_full) break;
      insert(id, rollback);
    }
  }
  if (pool_full) return partial(Status::kMaxIterations, "KinoJss: node pool exhausted; best partial route");
  if (!escalate()) break;
  ++st.restarts;
  if (!restart()) return cut_off();
  }  // for (;;): the escalation stages
  out->route.reset(start.p, start.v);
  out->message = "KinoJss: open set exhausted in every stage, no route";
  return finish(Status::kNoPath);
}

}  // namespace kinojgm
