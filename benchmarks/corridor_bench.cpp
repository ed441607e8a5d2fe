// Corridor decomposition micro-benchmarks: Kino-JSS routes of about 10 m (start
// (-5, -1, 1.5), goal (5, 1, 2)) through the 20 x 20 x 5 m sliding window (0.1 m
// voxels, 0.3 m inflation, the demo's VoxelMap) of a 40 x 40 x 5 m forest of 499, 249
// or 149 cylinders, the window filled with the ground truth (VoxelMap::loadWorld).
// Four forests per density (seeds 1-4, those with a route); each iteration decomposes
// all their routes. Counters: time per polytope, faces per polytope, mean polytope
// volume [m^3], polytopes per route, and the work (voxels read, surface voxels, LPs).
// BM_RouteSearch searches the same routes again with Kino-JSS in the same binary: the
// scale the corridor's cost is compared with (a planner runs both per replan).
//
//   corridor_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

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

struct Scenario {
  std::unique_ptr<VoxelMap> map;
  std::vector<ObstacleWorld> worlds;  // ground truth, kept for reloading
  std::vector<Route> routes;
};

VoxelMapParams windowParams() {
  VoxelMapParams p;
  p.window_size = Vec3(20.0, 20.0, 5.0);
  p.z_min = -0.5;
  return p;
}

/// The routes of a density, each with its forest (one map per forest, 9 MB each).
struct DensityCase {
  std::vector<std::unique_ptr<VoxelMap>> maps;
  std::vector<Route> routes;
};

const DensityCase& scenario(int obstacles) {
  static std::map<int, DensityCase> cache;
  auto it = cache.find(obstacles);
  if (it != cache.end()) return it->second;
  DensityCase& dc = cache[obstacles];
  const Vec3 start(-5.0, -1.0, 1.5), goal(5.0, 1.0, 2.0);
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    ForestParams fp;
    fp.num_obstacles = obstacles;
    fp.seed = seed;
    fp.clear_zones = {start, goal};
    Result<ObstacleWorld> w = makeRandomForest(fp);
    if (!w) continue;
    auto map = std::make_unique<VoxelMap>(windowParams());
    map->loadWorld(w.value());
    SearchParams sp;
    sp.time_budget = 0.0;
    KinoJss<VoxelMap> jss(*map, sp);
    KinoState s0;
    s0.p = start;
    const SearchResult r = jss.search(s0, goal);
    if (!r.ok()) continue;
    dc.routes.push_back(r.route);
    dc.maps.push_back(std::move(map));
  }
  if (dc.routes.empty()) std::abort();
  return dc;
}

void runCorridor(benchmark::State& state, CorridorMethod method, const Vec3& box_half_size = CorridorOptions{}.box_half_size) {
  const DensityCase& dc = scenario(static_cast<int>(state.range(0)));
  CorridorOptions opt;
  opt.method = method;
  opt.box_half_size = box_half_size;
  std::vector<CorridorDecomposer<VoxelMap>> decs(dc.routes.size(), CorridorDecomposer<VoxelMap>(opt));
  std::vector<Corridor> out(dc.routes.size());
  std::size_t polytopes = 0, faces = 0, voxels = 0, surface = 0, lps = 0, shrinks = 0, splits = 0;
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
  state.counters["lp_solves"] = static_cast<double>(lps) / np;
  state.counters["box_shrinks"] = static_cast<double>(shrinks) / np;
  state.counters["splits"] = static_cast<double>(splits) / np;
}

void BM_CorridorLiu(benchmark::State& state) { runCorridor(state, CorridorMethod::kLiu); }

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
  const DensityCase& dc = scenario(static_cast<int>(state.range(0)));
  SearchParams sp;
  sp.time_budget = 0.0;
  std::vector<std::unique_ptr<KinoJss<VoxelMap>>> searchers;
  for (const auto& map : dc.maps) searchers.push_back(std::make_unique<KinoJss<VoxelMap>>(*map, sp));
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
  state.counters["routes"] = static_cast<double>(dc.routes.size());
}
BENCHMARK(BM_CorridorLiu)->Arg(499)->Arg(249)->Arg(149)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RouteSearch)->Arg(499)->Arg(249)->Arg(149)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
