#pragma once
/// @file
/// Implementation of KinoRs<Map> (included by kino_rs.hpp).

#include <cmath>
#include <stdexcept>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/search/kino_rs.hpp"
#include "kinojgm/search/obvp.hpp"

namespace kinojgm {

template <class Map>
KinoRs<Map>::KinoRs(const Map& map, const SearchParams& params) : map_(&map), params_(params) {
  if (Check c = params_.validate(); !c) throw std::invalid_argument(c.message());
  const KinoRsParams& rp = params_.kino_rs;
  inputs_ = detail::inputGrid(params_.a_max, rp.accel_levels, rp.limit_norm == LimitNorm::kEuclidean);
  init_durations_ = detail::initDurations(rp);
  ws_.allocate(params_.max_nodes);
}

template <class Map>
SearchResult KinoRs<Map>::search(const KinoState& start, const Vec3& goal, const Vec3& disturbance) {
  SearchResult out;
  KinoState g;
  g.p = goal;
  search(start, g, disturbance, &out);
  return out;
}

template <class Map>
Status KinoRs<Map>::search(const KinoState& start, const KinoState& goal, const Vec3& disturbance,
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

  const KinoRsParams& rp = params_.kino_rs;
  const Map& map = *map_;
  const bool per_axis = rp.limit_norm == LimitNorm::kPerAxis;
  const bool unknown_free = params_.unknown_is_free;
  const double inv_res = 1.0 / params_.resolution;
  const double step = 0.5 * map.resolution();
  const int fixed_samples = rp.primitive_samples;  // 0: dense, `step` apart
  const double v_max = params_.v_max;
  const std::size_t max_exp = params_.max_expansions;
  const double heu_w = rp.lambda_heu * (1.0 + rp.tie_breaker);
  const Vec3i goal_idx = detail::voxelIndex(goal.p, inv_res);
  const int tolerance = static_cast<int>(std::ceil(rp.shot_distance * inv_res - 1e-9));
  // Wu et al.'s external-force-aware search: the grid is the commanded acceleration,
  // the primitive moves with it plus e_f (see KinoRsParams::disturbance_aware).
  const bool aware = rp.disturbance_aware && !per_axis;
  const Vec3 e_kin = aware ? disturbance : Vec3::Zero();
  const detail::AccelCheck shot_check = per_axis ? detail::AccelCheck::kPerAxis
                                        : aware  ? detail::AccelCheck::kCommandedNorm
                                                 : detail::AccelCheck::kKinematicNorm;

  ws_.reset();
  auto& nodes = ws_.nodes;
  auto heuristic = [&](const Vec3& p, const Vec3& v) {
    return obvpHeuristic(goal.p - p, v, goal.v, rp.w_time, v_max);
  };

  const std::uint32_t root = ws_.newNode();
  {
    SearchNode& n = nodes[root];
    n = SearchNode{};
    n.p = start.p;
    n.v = start.v;
    n.h = heuristic(n.p, n.v);
    n.f = heu_w * n.h;
    n.key = detail::voxelKey(n.p, inv_res);
    n.state = NodeState::kOpen;
    ws_.table.insert(n.key, root);
    ws_.heap.push(n.f, root);
    ++st.opened;
  }
  std::uint32_t best = root;
  double best_dist = (start.p - goal.p).norm();
  RouteSegment shot;
  auto partial = [&](Status s, const char* msg) {
    detail::buildRoute(nodes, best, start.p, start.v, nullptr, &ws_.chain, &out->route);
    out->message = msg;
    return finish(s);
  };

  bool first = true;
  std::vector<std::uint32_t>& siblings = ws_.scratch;
  while (!ws_.heap.empty()) {
    const detail::OpenHeap::Entry e = ws_.heap.pop();
    if (nodes[e.node].state != NodeState::kOpen || nodes[e.node].f != e.f) continue;  // stale entry
    if (deadline.expired()) return partial(Status::kTimeout, "KinoRs: time budget exhausted; best partial route");
    const std::uint32_t cur = e.node;
    // Copy: the pool does not move, but keep the parent's state independent of updates.
    const Vec3 cp = nodes[cur].p, cv = nodes[cur].v;
    const double cg = nodes[cur].g;
    const std::int64_t ckey = nodes[cur].key;

    const Vec3i idx = detail::voxelIndex(cp, inv_res);
    const bool near_end = (idx - goal_idx).cwiseAbs().maxCoeff() <= tolerance;
    if (near_end && detail::tryShot(map, params_, cp, cv, goal, disturbance, rp.w_time, shot_check, step, &shot, &st)) {
      detail::buildRoute(nodes, cur, start.p, start.v, &shot, &ws_.chain, &out->route);
      return finish(Status::kOk);
    }
    if (max_exp != 0 && st.expanded >= max_exp)
      return partial(Status::kMaxIterations, "KinoRs: max_expansions reached; best partial route");
    nodes[cur].state = NodeState::kClosed;
    ++st.expanded;
    const double dist = (cp - goal.p).norm();
    if (dist < best_dist) {
      best_dist = dist;
      best = cur;
    }

    const double speed0 = cv.norm();
    siblings.clear();
    const std::size_t n_dur = first ? init_durations_.size() : 1;
    for (const Vec3& u_in : inputs_) {
      const Vec3 u = u_in + e_kin;  // the kinematic acceleration; u_in = u - e_f when aware
      for (std::size_t di = 0; di < n_dur; ++di) {
        const double tau = first ? init_durations_[di] : rp.max_tau;
        ++st.generated;
        const Vec3 pp = cp + tau * cv + (0.5 * tau * tau) * u;
        const Vec3 pv = cv + tau * u;
        if (!map.inWindow(pp)) continue;
        const std::int64_t key = detail::voxelKey(pp, inv_res);
        const std::uint32_t existing = ws_.table.find(key);
        if (existing != detail::kNoNode && nodes[existing].state == NodeState::kClosed) continue;
        const double decay = params_.overspeed_decay * params_.a_max * tau;
        if (per_axis) {
          bool too_fast = false;
          for (int i = 0; i < 3; ++i)
            too_fast |= std::abs(pv[i]) > detail::endSpeedCap(std::abs(cv[i]), v_max, decay);
          if (too_fast) continue;
        } else if (pv.norm() > detail::endSpeedCap(speed0, v_max, decay)) {
          continue;
        }
        if (key == ckey) continue;  // same voxel as the parent
        const double g = cg + (u_in.squaredNorm() + rp.w_time) * tau;
        // Siblings (nodes created by this expansion) in the same voxel keep the lower f.
        std::uint32_t sibling = detail::kNoNode;
        for (const std::uint32_t s : siblings)
          if (nodes[s].key == key) {
            sibling = s;
            break;
          }
        // An open node of an earlier expansion with no greater g wins whatever h is: skip
        // before paying for either check.
        if (sibling == detail::kNoNode && existing != detail::kNoNode && !(g < nodes[existing].g)) continue;
        // Collision before the heuristic, as Fast-Planner does: most children collide in
        // a forest, and the OBVP root costs about as much as a short collision check.
        // Both are pure, so the order changes only the work, never the route.
        const bool free =
            fixed_samples > 0
                ? detail::segmentSamplesFree(map, cp, cv, u, Vec3::Zero(), tau, fixed_samples, unknown_free,
                                             &st.collision_checks)
                : detail::segmentFree(map, cp, cv, u, Vec3::Zero(), tau, std::max(speed0, pv.norm()), step,
                                      unknown_free, &st.collision_checks);
        if (!free) continue;
        const double h = heuristic(pp, pv);
        const double f = g + heu_w * h;
        auto assign = [&](std::uint32_t id) {
          SearchNode& n = nodes[id];
          n.p = pp;
          n.v = pv;
          n.a = u;
          n.a_cmd = u - disturbance;
          n.tau = tau;
          n.g = g;
          n.h = h;
          n.f = f;
          n.key = key;
          n.parent = cur;
          n.state = NodeState::kOpen;
          ws_.heap.push(f, id);
          ++st.opened;
        };
        if (sibling != detail::kNoNode) {
          if (f < nodes[sibling].f) assign(sibling);
          continue;
        }
        if (existing == detail::kNoNode) {
          if (ws_.full()) return partial(Status::kMaxIterations, "KinoRs: node pool exhausted; best partial route");
          const std::uint32_t id = ws_.newNode();
          nodes[id] = SearchNode{};
          assign(id);
          ws_.table.insert(key, id);
          siblings.push_back(id);
        } else {
          assign(existing);  // g < nodes[existing].g (checked above)
        }
      }
    }
    first = false;
  }
  out->route.reset(start.p, start.v);
  out->message = "KinoRs: open set exhausted, no route";
  return finish(Status::kNoPath);
}

}  // namespace kinojgm
