#pragma once
/// @file
/// Internals shared by the route searchers: the preallocated node pool, the
/// open-addressing voxel table of the closed/open sets, the binary-heap open set,
/// and the primitive checks. Not part of the public API.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "kinojgm/core/types.hpp"
#include "kinojgm/search/obvp.hpp"
#include "kinojgm/search/route.hpp"
#include "kinojgm/search/search_params.hpp"
#include "kinojgm/search/search_result.hpp"

namespace kinojgm {
namespace detail {

inline constexpr std::uint32_t kNoNode = std::numeric_limits<std::uint32_t>::max();

/// Where a node stands in the search.
enum class NodeState : std::uint8_t {
  kOpen,    ///< In the open set (possibly with stale heap entries).
  kClosed,  ///< Expanded.
  kJump,    ///< KinoJss: a state jumped over; part of a chain, never in the sets.
};

/// One search state and the primitive that reached it from `parent`.
struct SearchNode {
  Vec3 p{Vec3::Zero()};      ///< Position [m].
  Vec3 v{Vec3::Zero()};      ///< Velocity [m/s].
  Vec3 a{Vec3::Zero()};      ///< Kinematic acceleration of the incoming primitive [m/s^2].
  Vec3 a_cmd{Vec3::Zero()};  ///< Commanded acceleration of the incoming primitive [m/s^2].
  double tau{0.0};           ///< Duration of the incoming primitive [s].
  double g{0.0};             ///< Cost from the start.
  double f{0.0};             ///< g + weighted heuristic.
  double h{0.0};             ///< Unweighted heuristic J* (for the best-partial choice).
  std::int64_t key{0};       ///< Closed-set voxel key.
  std::uint32_t parent{kNoNode};
  NodeState state{NodeState::kOpen};
};

/// Packs the closed-set voxel of p (edge 1 / inv_res, global grid) into 64 bits,
/// 21 bits per axis (+-10^6 voxels, i.e. +-100 km at 0.1 m).
inline std::int64_t voxelKey(const Vec3& p, double inv_res) {
  const auto ix = static_cast<std::int64_t>(std::floor(p.x() * inv_res));
  const auto iy = static_cast<std::int64_t>(std::floor(p.y() * inv_res));
  const auto iz = static_cast<std::int64_t>(std::floor(p.z() * inv_res));
  constexpr std::int64_t kMask = (std::int64_t{1} << 21) - 1;
  return ((ix & kMask) << 42) | ((iy & kMask) << 21) | (iz & kMask);
}

/// Voxel index of p on each axis (global grid of edge 1 / inv_res).
inline Vec3i voxelIndex(const Vec3& p, double inv_res) {
  return Vec3i(static_cast<int>(std::floor(p.x() * inv_res)), static_cast<int>(std::floor(p.y() * inv_res)),
               static_cast<int>(std::floor(p.z() * inv_res)));
}

/// Open-addressing hash map int64 voxel key -> node index, sized once; clear() costs
/// O(entries used), not O(capacity). Linear probing, Fibonacci hashing.
class VoxelTable {
 public:
  void allocate(std::size_t max_entries) {
    std::size_t cap = 16;
    while (cap < 2 * max_entries) cap <<= 1;
    keys_.assign(cap, 0);
    values_.assign(cap, kNoNode);
    used_.clear();
    used_.reserve(max_entries);
    mask_ = cap - 1;
    shift_ = 64;
    for (std::size_t c = cap; c > 1; c >>= 1) --shift_;
  }
  void clear() {
    for (const std::size_t slot : used_) values_[slot] = kNoNode;
    used_.clear();
  }
  /// Node stored for key, or kNoNode.
  std::uint32_t find(std::int64_t key) const {
    std::size_t slot = hash(key);
    while (values_[slot] != kNoNode) {
      if (keys_[slot] == key) return values_[slot];
      slot = (slot + 1) & mask_;
    }
    return kNoNode;
  }
  /// Inserts or overwrites. False when the table is full (more than max_entries).
  bool insert(std::int64_t key, std::uint32_t node) {
    std::size_t slot = hash(key);
    while (values_[slot] != kNoNode) {
      if (keys_[slot] == key) {
        values_[slot] = node;
        return true;
      }
      slot = (slot + 1) & mask_;
    }
    if (used_.size() >= used_.capacity()) return false;
    keys_[slot] = key;
    values_[slot] = node;
    used_.push_back(slot);
    return true;
  }

 private:
  std::size_t hash(std::int64_t key) const {
    return static_cast<std::size_t>((static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> shift_) & mask_;
  }
  std::vector<std::int64_t> keys_;
  std::vector<std::uint32_t> values_;
  std::vector<std::size_t> used_;
  std::size_t mask_{0};
  int shift_{60};
};

/// Binary min-heap of (f, insertion sequence, node): ties go to the earlier insertion,
/// so the expansion order (and the route) is deterministic. Improvements push a new
/// entry; stale entries are skipped when popped (lazy decrease-key).
class OpenHeap {
 public:
  struct Entry {
    double f;
    std::uint32_t seq;
    std::uint32_t node;
  };
  void reserve(std::size_t n) { heap_.reserve(n); }
  void clear() {
    heap_.clear();
    seq_ = 0;
  }
  bool empty() const { return heap_.empty(); }
  std::size_t size() const { return heap_.size(); }
  void push(double f, std::uint32_t node) {
    heap_.push_back(Entry{f, seq_++, node});
    std::push_heap(heap_.begin(), heap_.end(), greater);
  }
  Entry pop() {
    std::pop_heap(heap_.begin(), heap_.end(), greater);
    const Entry e = heap_.back();
    heap_.pop_back();
    return e;
  }

 private:
  static bool greater(const Entry& x, const Entry& y) { return x.f > y.f || (x.f == y.f && x.seq > y.seq); }
  std::vector<Entry> heap_;
  std::uint32_t seq_{0};
};

/// Speed limit of a primitive starting at speed `speed0`: v_max, or, above it (an
/// over-speed start), the decaying cap of SearchParams::overspeed_decay.
inline double endSpeedCap(double speed0, double v_max, double decay_step) {
  return speed0 > v_max ? std::max(v_max, speed0 - decay_step) : v_max;
}

/// Fast-Planner's input grid: `levels` values per axis evenly spaced in [-limit,
/// limit], ax outermost and az innermost, each from -limit up; with `project` the
/// inputs outside the ball of radius `limit` are scaled onto it (Euclidean limits).
inline std::vector<Vec3> inputGrid(double limit, int levels, bool project) {
  std::vector<Vec3> grid;
  grid.reserve(static_cast<std::size_t>(levels) * levels * levels);
  const double step = 2.0 * limit / (levels - 1);
  for (int i = 0; i < levels; ++i)
    for (int j = 0; j < levels; ++j)
      for (int k = 0; k < levels; ++k) {
        Vec3 u(-limit + i * step, -limit + j * step, -limit + k * step);
        if (project && u.norm() > limit) u *= limit / u.norm();
        grid.push_back(u);
      }
  return grid;
}

/// Fast-Planner's durations of the first expansion: init_max_tau * k / init_durations,
/// k = 1..init_durations.
inline std::vector<double> initDurations(const KinoRsParams& rp) {
  std::vector<double> d;
  for (int k = 1; k <= rp.init_durations; ++k) d.push_back(rp.init_max_tau * k / rp.init_durations);
  return d;
}

/// Asks the map at the n samples t = k T / n, k = 1..n, of the polynomial segment
/// (p0, v0, a0, jerk). True when all are free. Counts the queries into *queries.
template <class Map>
bool segmentSamplesFree(const Map& map, const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& jerk,
                        double T, int n, bool unknown_is_free, std::size_t* queries) {
  const double dt = T / n;
  const Vec3 half_a = 0.5 * a0;
  const Vec3 sixth_j = jerk / 6.0;
  for (int k = 1; k <= n; ++k) {
    const double t = k * dt;
    const Vec3 p = p0 + t * (v0 + t * (half_a + t * sixth_j));
    ++*queries;
    if (!map.isFree(p, unknown_is_free)) return false;
  }
  return true;
}

/// Samples the polynomial segment (p0, v0, a0, jerk) over (0, T] at most `step` apart
/// in arc length (speed_bound bounds |v| on the segment) and asks the map at every
/// sample. True when all are free. Counts the queries into *queries.
template <class Map>
bool segmentFree(const Map& map, const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& jerk, double T,
                 double speed_bound, double step, bool unknown_is_free, std::size_t* queries) {
  const double n_real = std::ceil(speed_bound * T / step);
  const int n = std::max(1, static_cast<int>(std::min(n_real, 1e6)));
  return segmentSamplesFree(map, p0, v0, a0, jerk, T, n, unknown_is_free, queries);
}

/// The straight segment p0 -> p1 sampled at most `step` apart (excluding p0).
template <class Map>
bool straightFree(const Map& map, const Vec3& p0, const Vec3& p1, double step, bool unknown_is_free,
                  std::size_t* queries) {
  const Vec3 d = p1 - p0;
  const int n = std::max(1, static_cast<int>(std::ceil(d.norm() / step)));
  for (int k = 1; k <= n; ++k) {
    ++*queries;
    if (!map.isFree(Vec3(p0 + (static_cast<double>(k) / n) * d), unknown_is_free)) return false;
  }
  return true;
}

/// Rebuilds the route start -> `last` from the parent chain (reusing the route's
/// storage) and appends `shot` when given. `chain` is scratch storage.
inline void buildRoute(const std::vector<SearchNode>& nodes, std::uint32_t last, const Vec3& start_p,
                       const Vec3& start_v, const RouteSegment* shot, std::vector<std::uint32_t>* chain,
                       Route* route) {
  chain->clear();
  for (std::uint32_t i = last; i != kNoNode && nodes[i].parent != kNoNode; i = nodes[i].parent) chain->push_back(i);
  route->reset(start_p, start_v);
  for (auto it = chain->rbegin(); it != chain->rend(); ++it) {
    const SearchNode& n = nodes[*it];
    RouteSegment s;
    s.a0 = n.a;
    s.a_cmd0 = n.a_cmd;
    s.duration = n.tau;
    route->append(s);
  }
  if (shot) route->append(*shot);
}

/// The buffers of one searcher, allocated once at construction (max_nodes nodes, the
/// voxel table, heap and scratch vectors); reset() costs O(nodes used).
struct SearchWorkspace {
  std::vector<SearchNode> nodes;
  std::size_t used{0};
  VoxelTable table;
  OpenHeap heap;
  std::vector<std::uint32_t> chain;
  std::vector<std::uint32_t> scratch;

  void allocate(std::size_t max_nodes) {
    nodes.resize(max_nodes);
    table.allocate(max_nodes);
    heap.reserve(4 * max_nodes);
    chain.reserve(max_nodes);
    scratch.reserve(1024);
  }
  void reset() {
    used = 0;
    table.clear();
    heap.clear();
    chain.clear();
    scratch.clear();
  }
  bool full() const { return used >= nodes.size(); }
  /// A fresh node (the caller checked !full()).
  std::uint32_t newNode() { return static_cast<std::uint32_t>(used++); }
};

/// Fills `out` with a failure and returns false.
inline bool fail(SearchResult* out, Status s, const std::string& msg) {
  out->status = s;
  out->message = msg;
  return false;
}

/// Largest start speed the searchers accept, as a multiple of v_max.
inline constexpr double kMaxStartSpeedFactor = 10.0;

/// The checks both searchers make before searching: finite input, goal velocity
/// within v_max, start speed within kMaxStartSpeedFactor v_max, start and goal inside
/// the map window and free. False (with `out`
/// filled) when the query cannot be searched.
template <class Map>
bool checkQuery(const Map& map, const SearchParams& sp, const KinoState& start, const KinoState& goal,
                const Vec3& disturbance, SearchResult* out) {
  if (!start.p.allFinite() || !start.v.allFinite() || !goal.p.allFinite() || !goal.v.allFinite() ||
      !disturbance.allFinite())
    return fail(out, Status::kInvalidArgument, "search: non-finite start, goal or disturbance");
  if (goal.v.norm() > sp.v_max) return fail(out, Status::kInvalidArgument, "search: goal velocity above v_max");
  // An over-speed start is accepted (it decays, see SearchParams::overspeed_decay), but
  // not one no vehicle can have: that is a unit or estimation error upstream.
  if (start.v.norm() > kMaxStartSpeedFactor * sp.v_max)
    return fail(out, Status::kInvalidArgument,
                "search: start speed " + std::to_string(start.v.norm()) + " m/s is above " +
                    std::to_string(kMaxStartSpeedFactor) + " x v_max (" + std::to_string(sp.v_max) +
                    " m/s): not a state to plan from");
  if (!map.inWindow(start.p)) return fail(out, Status::kOutOfBounds, "search: start outside the map window");
  if (!map.inWindow(goal.p)) return fail(out, Status::kOutOfBounds, "search: goal outside the map window");
  if (!map.isFree(start.p, sp.unknown_is_free))
    return fail(out, Status::kStartInCollision, "search: start is occupied in the inflated map");
  if (!map.isFree(goal.p, sp.unknown_is_free))
    return fail(out, Status::kGoalInCollision, "search: goal is occupied in the inflated map");
  return true;
}

/// How a shot's (and a primitive's) acceleration limit is measured.
enum class AccelCheck {
  kCommandedNorm,  ///< |a - e_f| <= a_max (disturbance-aware).
  kKinematicNorm,  ///< |a| <= a_max (disturbance-blind, Euclidean).
  kPerAxis,        ///< |a_i| <= a_max and |v_i| <= v_max per axis (Fast-Planner literal).
};

/// Largest |v_i(t)| of one axis over [0, T] for v_i(t) = v0 + a0 t + j t^2 / 2.
inline double maxAxisSpeed(double v0, double a0, double j, double T) {
  double best = std::max(std::abs(v0), std::abs(v0 + T * (a0 + 0.5 * T * j)));
  if (j != 0.0) {
    const double t = -a0 / j;
    if (t > 0.0 && t < T) best = std::max(best, std::abs(v0 + t * (a0 + 0.5 * t * j)));
  }
  return best;
}

/// Number of durations the checked shot tries: T* (1 + k / 4), k = 0..kShotDurations-1.
inline constexpr int kShotDurations = 9;

/// The analytic one-shot (Zhou et al. 2019, Sec. III-B; Fast-Planner computeShotTraj):
/// the OBVP cubic from node state (p, v) to the goal, accepted when its speed stays
/// within max(v_max, |v|), its acceleration within a_max (by `check`; acceleration is
/// linear in t, so its norm peaks at an end; the speed maximum is exact) and every
/// sample, at most `step` apart, is free. Fast-Planner leaves the limit checks
/// commented out; we make them (a deliberate, documented fix). Because the heuristic's
/// time-optimal duration T* (w_time = 10) typically needs more than a_max to stop at
/// the goal, the shot tries T* (1 + k / 4) for k = 0..8 in turn and takes the first
/// that meets the limits and is collision-free.
template <class Map>
bool tryShot(const Map& map, const SearchParams& sp, const Vec3& p, const Vec3& v, const KinoState& goal,
             const Vec3& disturbance, double w_time, AccelCheck check, double step, RouteSegment* shot,
             SearchStats* stats) {
  ++stats->shots;
  double T_opt = 0.0;
  obvpHeuristic(goal.p - p, v, goal.v, w_time, sp.v_max, &T_opt,
                check == AccelCheck::kCommandedNorm ? disturbance : Vec3::Zero());
  if (!(T_opt > 0.0) || !std::isfinite(T_opt)) return false;
  constexpr double kTol = 1e-9;
  const double v_cap = std::max(sp.v_max, v.norm()) * (1.0 + kTol);
  const double a_cap = sp.a_max * (1.0 + kTol);
  for (int k = 0; k < kShotDurations; ++k) {
    const double T = T_opt * (1.0 + 0.25 * k);
    const ObvpCubic c = obvpCubic(p, v, goal.p, goal.v, T);
    RouteSegment s;
    s.p0 = p;
    s.v0 = v;
    s.a0 = c.a0;
    s.jerk = c.jerk;
    s.a_cmd0 = c.a0 - disturbance;
    s.duration = T;
    const Vec3 a1 = s.acceleration(T);
    double speed_bound = 0.0;
    bool within = true;
    if (check == AccelCheck::kPerAxis) {
      for (int i = 0; i < 3 && within; ++i) {
        const double vi_cap = std::max(sp.v_max, std::abs(v[i])) * (1.0 + kTol);
        within = maxAxisSpeed(v[i], c.a0[i], c.jerk[i], T) <= vi_cap && std::abs(c.a0[i]) <= a_cap &&
                 std::abs(a1[i]) <= a_cap;
      }
      if (!within) continue;
      speed_bound = maxSpeed(s);
    } else {
      const Vec3 e = check == AccelCheck::kCommandedNorm ? disturbance : Vec3::Zero();
      if ((c.a0 - e).norm() > a_cap || (a1 - e).norm() > a_cap) continue;
      speed_bound = maxSpeed(s);
      if (speed_bound > v_cap) continue;
    }
    if (!segmentFree(map, p, v, c.a0, c.jerk, T, speed_bound, step, sp.unknown_is_free, &stats->collision_checks))
      continue;
    *shot = s;
    return true;
  }
  return false;
}

}  // namespace detail
}  // namespace kinojgm
