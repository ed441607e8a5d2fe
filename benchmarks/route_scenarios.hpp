#pragma once
// The route-search scenarios of the paper's Table I as DESIGN.md defines them, shared by
// table1_route_search.cpp and search_bench.cpp: 40 x 40 x 5 m forests of 499, 249 or 149
// cylinders, queries at rest >= 30 m apart with z in [1, 4] m on a known map, the 2 m
// around start and goal kept clear, and the success test.

#include <cstdint>
#include <memory>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/world.hpp"

namespace kinojgm {
namespace bench {

using RouteMap = VoxelMap;

inline constexpr double kVehicleRadius = 0.25;  ///< Ground-truth collision radius [m].
inline constexpr double kMapResolution = 0.1;   ///< [m]
/// VoxelMap's voxel-gap clearance guarantee [m]: the searchers sample every
/// primitive at most half a voxel apart, so between samples the clearance can drop by
/// a quarter voxel; 0.3 m leaves >= 0.275 m > the 0.25 m vehicle radius.
inline constexpr double kInflation = 0.3;

/// splitmix64: decorrelates the seeds of (seed, density, map).
inline std::uint64_t mixSeed(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// Seed of map k of a density.
inline std::uint64_t mapSeed(std::uint64_t seed, int obstacles, int k) {
  return mixSeed(mixSeed(mixSeed(seed) + static_cast<std::uint64_t>(obstacles)) + static_cast<std::uint64_t>(k));
}

struct Query {
  Vec3 start{Vec3::Zero()};
  Vec3 goal{Vec3::Zero()};
};

/// The queries of one map: start and goal uniform over the forest's x-y extent shrunk
/// by 1 m, z uniform in [1, 4] m, redrawn until they are >= 30 m apart.
inline std::vector<Query> makeQueries(std::uint64_t map_seed, int count) {
  Rng rng(mixSeed(map_seed ^ 0x5175657279ull));
  std::vector<Query> out;
  const Vec3 lo(-19.0, -19.0, 1.0), hi(19.0, 19.0, 4.0);
  for (int i = 0; i < count; ++i) {
    Query q;
    do {
      q.start = rng.uniformVec3(lo, hi);
      q.goal = rng.uniformVec3(lo, hi);
    } while ((q.start - q.goal).norm() < 30.0);
    out.push_back(q);
  }
  return out;
}

/// Map k's forest for one query: makeRandomForest with the map's seed and the query's
/// start and goal as the clear zones (2 m, DESIGN.md). The rejection sampling redraws
/// the few cylinders that would violate them, so every query has exactly `obstacles`
/// cylinders.
inline ObstacleWorld makeForest(std::uint64_t map_seed, int obstacles, const Query& q) {
  ForestParams fp;
  fp.num_obstacles = obstacles;
  fp.seed = map_seed;
  fp.clear_zones = {q.start, q.goal};
  return makeRandomForest(fp).value();
}

/// The known map of Table I's forests: a VoxelMap whose window is the whole 40 x 40 m
/// world and z in [-0.5, 5) m (the floor inside, nothing above the canopy to fly
/// over), 0.1 m voxels, inflated by 0.3 m (voxel-gap stencil). 72 MB; reuse it.
inline std::unique_ptr<RouteMap> makeMap() {
  VoxelMapParams p;
  p.resolution = kMapResolution;
  p.window_size = Vec3(40.0, 40.0, 5.5);
  p.z_min = -0.5;
  p.inflation = kInflation;
  return std::make_unique<RouteMap>(p);
}

/// Loads a forest into the map (the whole ground truth, known).
inline void loadMap(const ObstacleWorld& world, RouteMap* map) { map->loadWorld(world); }

/// DESIGN.md's search success: kOk, starts at the start, ends within 0.5 m of the goal,
/// and at every 10 ms sample no collision with the ground truth (FCL, vehicle radius),
/// |v| <= v_max and |a - e_f| <= a_max (relative rounding tolerance 1e-6). With
/// LimitNorm::kPerAxis the limits hold per axis instead (|v_i| <= v_max, |(a - e_f)_i|
/// <= a_max): the limits Fast-Planner's search keeps.
inline bool searchSucceeded(const SearchResult& r, const ObstacleWorld& world, const Query& q, const Vec3& e_f,
                            const SearchParams& sp, LimitNorm norm = LimitNorm::kEuclidean) {
  const bool per_axis = norm == LimitNorm::kPerAxis;
  auto size = [per_axis](const Vec3& x) { return per_axis ? x.cwiseAbs().maxCoeff() : x.norm(); };
  if (r.status != Status::kOk) return false;
  const Route& route = r.route;
  if ((route.startPosition() - q.start).norm() > 1e-9 || (route.endPosition() - q.goal).norm() > 0.5) return false;
  for (double t = 0.0;; t += 0.01) {
    const double tt = std::min(t, route.duration());
    const RouteSample s = route.sample(tt);
    if (world.collides(s.p, kVehicleRadius)) return false;
    if (size(s.v) > sp.v_max * (1.0 + 1e-6)) return false;
    if (size(s.a - e_f) > sp.a_max * (1.0 + 1e-6)) return false;
    if (tt >= route.duration()) break;
  }
  return true;
}

}  // namespace bench
}  // namespace kinojgm
