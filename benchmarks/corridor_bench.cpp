// Corridor decomposition micro-benchmarks on a camera-filled map: Kino-JSS routes of
// about 10 m (start (-5, -1, 1.5), goal (5, 1, 2)) through the 20 x 20 x 5 m sliding
// window (0.1 m voxels, the demo's VoxelMap) of a 40 x 40 x 5 m forest of 499, 249 or
// 149 cylinders. The route is searched on the ground truth (VoxelMap::loadWorld, 0.3 m
// inflation); the map the corridor reads is then filled as the demo fills it: a depth
// camera (the demo's 80 x 60 pixels, 90 x 60 deg, 5 m) scanning at 10 Hz along the
// route, looking along its direction of travel, each scan inserted with
// insertPointCloud. The window is centred on the route's middle (the demo centres it
// on the vehicle; a 10 m route and its scans fit in the 20 m window either way), so
// everything the camera saw is in it; the rest is Unknown (free for the corridor, its
// default). Four forests per density (seeds 1-4, those with a route); each iteration
// decomposes all their routes.
//
// BM_CorridorLiu/<density> and BM_CorridorFiri/<density>: the two methods on the same
// maps and routes. Counters: time per polytope, faces per polytope, mean polytope
// volume [m^3], polytopes per route, the work (voxels read, obstacle voxels and boxes,
// LPs, FIRI's passes and Newton steps) and the map (occupied voxels in the window).
// BM_RouteSearch searches the same routes again with Kino-JSS on the ground truth in
// the same binary: the scale the corridor's cost is compared with.
//
//   corridor_bench --benchmark_filter='BM_Corridor(Liu|Firi)/' --benchmark_repetitions=9
//                  --benchmark_report_aggregates_only=true   (one line)
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <vector>

#include "kinojgm/corridor.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/world.hpp"

namespace {
using namespace kinojgm;

VoxelMapParams windowParams() {
  VoxelMapParams p;  // the demo's: 20 x 20 x 5 m from z = -0.5 m, 0.1 m voxels, 5 m rays
  p.window_size = Vec3(20.0, 20.0, 5.0);
  p.z_min = -0.5;
  return p;
}

/// The routes of a density, each with its camera-filled map (9 MB each).
struct DensityCase {
  std::vector<std::unique_ptr<VoxelMap>> maps;
  std::vector<Route> routes;
  std::size_t occupied{0};  // occupied voxels over the maps
  std::size_t scans{0};     // depth scans over the maps
};

/// Fills *map (empty, recentred) by depth scans every 0.1 s of the route, the camera
/// level and facing along the route's velocity (its last heading while at rest).
std::size_t scanAlongRoute(const ObstacleWorld& world, const Route& route, VoxelMap* map) {
  DepthSensorParams sp;  // the demo's camera
  sp.width = 80;
  sp.height = 60;
  DepthSensor sensor(sp);
  DepthScan scan;
  double yaw = 0.0;
  std::size_t scans = 0;
  for (double t = 0.0; t <= route.duration() + 1e-9; t += 0.1) {
    const RouteSample r = route.sample(std::min(t, route.duration()));
    if (r.v.head<2>().norm() > 1e-3) yaw = std::atan2(r.v.y(), r.v.x());
    const Quat q(Eigen::AngleAxisd(yaw, Vec3::UnitZ()));
    if (!sensor.scan(world, r.p, q, &scan)) std::abort();
    if (!map->insertPointCloud(scan.origin_W, scan.points_W)) std::abort();
    ++scans;
  }
  return scans;
}

const DensityCase& scenario(int obstacles) {
  static std::map<int, DensityCase> cache;
  auto it = cache.find(obstacles);
  if (it != cache.end()) return it->second;
  DensityCase& dc = cache[obstacles];
  const Vec3 start(-5.0, -1.0, 1.5), goal(5.0, 1.0, 2.0);
  VoxelMap truth(windowParams());
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    ForestParams fp;
    fp.num_obstacles = obstacles;
    fp.seed = seed;
    fp.clear_zones = {start, goal};
    Result<ObstacleWorld> w = makeRandomForest(fp);
    if (!w) continue;
    truth.loadWorld(w.value());
    SearchParams sp;
    sp.time_budget = 0.0;
    KinoJss<VoxelMap> jss(truth, sp);
    KinoState s0;
    s0.p = start;
    const SearchResult r = jss.search(s0, goal);
    if (!r.ok()) continue;
    auto map = std::make_unique<VoxelMap>(windowParams());
    if (!map->recenter(0.5 * (start + goal))) std::abort();
    dc.scans += scanAlongRoute(w.value(), r.route, map.get());
    const Vec3i o = map->windowOrigin();
    map->forEachVoxelRow(o, o + map->windowCells(), [&](const Vec3i&, int count, const VoxelMap::StateRow& row) {
      for (int k = 0; k < count; ++k) dc.occupied += row[k] == CellState::kOccupied;
    });
    dc.routes.push_back(r.route);
    dc.maps.push_back(std::move(map));
  }
  if (dc.routes.empty()) std::abort();
  return dc;
}

/// The same routes on their ground-truth maps, for BM_RouteSearch.
struct TruthCase {
  std::vector<std::unique_ptr<VoxelMap>> maps;
};

const TruthCase& truthScenario(int obstacles) {
  static std::map<int, TruthCase> cache;
  auto it = cache.find(obstacles);
  if (it != cache.end()) return it->second;
  TruthCase& tc = cache[obstacles];
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    ForestParams fp;
    fp.num_obstacles = obstacles;
    fp.seed = seed;
    fp.clear_zones = {Vec3(-5.0, -1.0, 1.5), Vec3(5.0, 1.0, 2.0)};
    Result<ObstacleWorld> w = makeRandomForest(fp);
    if (!w) continue;
    auto map = std::make_unique<VoxelMap>(windowParams());
    map->loadWorld(w.value());
    SearchParams sp;
    sp.time_budget = 0.0;
    KinoJss<VoxelMap> jss(*map, sp);
    KinoState s0;
    s0.p = Vec3(-5.0, -1.0, 1.5);
    if (!jss.search(s0, Vec3(5.0, 1.0, 2.0)).ok()) continue;  // the routes scenario() keeps
    tc.maps.push_back(std::move(map));
  }
  return tc;
}

void runCorridor(benchmark::State& state, CorridorMethod method, const Vec3& box_half_size = CorridorOptions{}.box_half_size) {
  const DensityCase& dc = scenario(static_cast<int>(state.range(0)));
  CorridorOptions opt;
  opt.method = method;
  opt.box_half_size = box_half_size;
  std::vector<CorridorDecomposer<VoxelMap>> decs(dc.routes.size(), CorridorDecomposer<VoxelMap>(opt));
  std::vector<Corridor> out(dc.routes.size());
  std::size_t polytopes = 0, faces = 0, voxels = 0, surface = 0, boxes = 0, lps = 0, shrinks = 0, splits = 0,
              passes = 0, newton = 0;
  double volume = 0.0;
  for (std::size_t i = 0; i < dc.routes.size(); ++i) {  // warm-up, and the counters
    if (decs[i].decompose(dc.routes[i], *dc.maps[i], &out[i]) != Status::kOk) {
      state.SkipWithError(decs[i].message().c_str());
      return;
    }
    polytopes += out[i].size();
    const CorridorStats& st = decs[i].stats();
    voxels += st.voxels_read;
    surface += st.obstacle_voxels;
    boxes += st.obstacle_boxes;
    passes += st.ellipsoid_passes;
    newton += st.mvie_newton_steps;
    lps += st.lp_solves;
    shrinks += st.box_shrinks;
    splits += st.splits;
    for (const Polytope& P : out[i].polytopes) {
      faces += static_cast<std::size_t>(P.numFaces());
      volume += P.volume();
    }
  }
  for (auto _ : state) {
    for (std::size_t i = 0; i < dc.routes.size(); ++i) {
      const Status s = decs[i].decompose(dc.routes[i], *dc.maps[i], &out[i]);
      benchmark::DoNotOptimize(s);
    }
  }
  state.counters["per_polytope"] = benchmark::Counter(static_cast<double>(polytopes),
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
  state.counters["faces"] = static_cast<double>(faces) / static_cast<double>(polytopes);
  state.counters["volume_m3"] = volume / static_cast<double>(polytopes);
  state.counters["polytopes"] = static_cast<double>(polytopes) / static_cast<double>(dc.routes.size());
  state.counters["routes"] = static_cast<double>(dc.routes.size());
  const double np = static_cast<double>(polytopes);
  state.counters["voxels_read"] = static_cast<double>(voxels) / np;
  state.counters["surface_voxels"] = static_cast<double>(surface) / np;
  state.counters["obstacle_boxes"] = static_cast<double>(boxes) / np;
  state.counters["passes"] = static_cast<double>(passes) / np;
  state.counters["newton"] = static_cast<double>(newton) / np;
  state.counters["occupied_k"] = 1e-3 * static_cast<double>(dc.occupied) / static_cast<double>(dc.routes.size());
  state.counters["lp_solves"] = static_cast<double>(lps) / np;
  state.counters["box_shrinks"] = static_cast<double>(shrinks) / np;
  state.counters["splits"] = static_cast<double>(splits) / np;
}

void BM_CorridorLiu(benchmark::State& state) { runCorridor(state, CorridorMethod::kLiu); }
void BM_CorridorFiri(benchmark::State& state) { runCorridor(state, CorridorMethod::kFiri); }

/// The box trade-off: BM_CorridorLiuBox/<density>/<x-y half-size [cm]>/<z half-size [cm]>.
void BM_CorridorLiuBox(benchmark::State& state) {
  const double hxy = 0.01 * static_cast<double>(state.range(1)), hz = 0.01 * static_cast<double>(state.range(2));
  runCorridor(state, CorridorMethod::kLiu, Vec3(hxy, hxy, hz));
}
BENCHMARK(BM_CorridorLiuBox)
    ->Args({499, 80, 60})
    ->Args({499, 100, 50})
    ->Args({499, 120, 80})
    ->Unit(benchmark::kMicrosecond);

void BM_RouteSearch(benchmark::State& state) {
  const TruthCase& tc = truthScenario(static_cast<int>(state.range(0)));
  SearchParams sp;
  sp.time_budget = 0.0;
  std::vector<std::unique_ptr<KinoJss<VoxelMap>>> searchers;
  for (const auto& map : tc.maps) searchers.push_back(std::make_unique<KinoJss<VoxelMap>>(*map, sp));
  SearchResult r;
  KinoState s0;
  s0.p = Vec3(-5.0, -1.0, 1.5);
  KinoState goal;
  goal.p = Vec3(5.0, 1.0, 2.0);
  for (auto& s : searchers) s->search(s0, goal, Vec3::Zero(), &r);  // warm-up
  for (auto _ : state) {
    for (auto& s : searchers) {
      s->search(s0, goal, Vec3::Zero(), &r);
      benchmark::DoNotOptimize(r.route.duration());
    }
  }
  state.counters["routes"] = static_cast<double>(tc.maps.size());
}
BENCHMARK(BM_CorridorFiri)->Arg(499)->Arg(249)->Arg(149)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CorridorLiu)->Arg(499)->Arg(249)->Arg(149)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RouteSearch)->Arg(499)->Arg(249)->Arg(149)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
