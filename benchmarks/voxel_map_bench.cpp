// VoxelMap: scan insertion against OctoMap's OcTree::insertPointCloud on the same
// depth scans at the same resolution (0.1 m, 5 m range) in the same binary, plus
// recentering, planner queries, the whole-world load and the distance field.
//
// OctoMap (Debian liboctomap-dev) is a benchmark-only peer: when CMake does not find
// it, the OctoMap cases are skipped with a message.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <utility>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/world.hpp"

#ifdef KINOJGM_HAVE_OCTOMAP
#include <octomap/octomap.h>
#endif

namespace {
using namespace kinojgm;

const Vec3 kSensor(0.0, 0.0, 1.5);

/// The paper's 40 x 40 x 5 m forest (249 pillars) with the sensor's spot kept clear.
const ObstacleWorld& forest() {
  static const ObstacleWorld world = [] {
    ForestParams p;
    p.clear_zones.push_back(kSensor);
    p.clear_radius = 1.0;
    return makeRandomForest(p).value();
  }();
  return world;
}

/// A depth scan of the forest from kSensor looking along +x (90 x 60 deg, 5 m).
const DepthScan& scanOf(int width, int height) {
  static std::map<std::pair<int, int>, DepthScan> cache;
  auto it = cache.find({width, height});
  if (it == cache.end()) {
    DepthSensorParams sp;
    sp.width = width;
    sp.height = height;
    sp.max_range = 5.0;
    DepthSensor sensor(sp);
    DepthScan scan;
    (void)sensor.scan(forest(), kSensor, Quat::Identity(), &scan);
    it = cache.emplace(std::make_pair(width, height), std::move(scan)).first;
  }
  return it->second;
}

/// Default map: 20 x 20 x 5 m window at 0.1 m, 5 m range, 0.3 m voxel-gap inflation.
VoxelMapParams mapParams() { return VoxelMapParams{}; }

// ------------------------------------------------------------------ insertion

/// Voxels the scan's rays visit inside the window (their crossings plus the first
/// voxel), counted with traceVoxels on each ray cut at max_range: the work of any
/// exact per-ray walk.
double crossingsOf(const DepthScan& scan) {
  const VoxelMap map(mapParams());
  const double range = map.params().max_range;
  double visits = 0.0;
  for (const Vec3& p : scan.points_W) {
    const Vec3 d = p - scan.origin_W;
    const double len = d.norm();
    const Vec3 e = len > range ? Vec3(scan.origin_W + d * (range / len)) : p;
    (void)traceVoxels(scan.origin_W, e, map.resolution(), [&](const Vec3i& v) {
      if (!map.inWindow(v)) return false;
      visits += 1.0;
      return true;
    });
  }
  return visits;
}

void insertVoxelMap(benchmark::State& state, int width, int height, bool fresh, RayKernel kernel, int threads) {
  const DepthScan& scan = scanOf(width, height);
  VoxelMapParams params = mapParams();
  params.ray_kernel = kernel;
  params.insert_threads = threads;
  if (!params.validate()) {
    state.SkipWithError("this CPU lacks the kernel's instruction set (AVX2 or AVX-512F)");
    return;
  }
  VoxelMap map(params);
  (void)map.insertPointCloud(scan.origin_W, scan.points_W);  // warm-up: per-scan lists grow once
  InsertStats last;
  for (auto _ : state) {
    if (fresh) {
      state.PauseTiming();
      map.clear();
      state.ResumeTiming();
    }
    auto r = map.insertPointCloud(scan.origin_W, scan.points_W);
    benchmark::DoNotOptimize(r);
    last = *r;
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(scan.points_W.size()));
  state.counters["voxels"] = static_cast<double>(last.hit_voxels + last.miss_voxels);
  state.counters["flipped"] = static_cast<double>(last.flipped);
  static std::map<std::pair<int, int>, double> crossings;
  if (!crossings.count({width, height})) crossings[{width, height}] = crossingsOf(scan);
  // Seconds per crossing (shown as e.g. 1.2n = 1.2 ns).
  state.counters["t_per_crossing"] = benchmark::Counter(crossings[{width, height}] * static_cast<double>(state.iterations()),
                                                        benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

#ifdef KINOJGM_HAVE_OCTOMAP
octomap::Pointcloud toOctomap(const DepthScan& scan) {
  octomap::Pointcloud pc;
  pc.reserve(scan.points_W.size());
  for (const Vec3& p : scan.points_W)
    pc.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  return pc;
}

void insertOctoMap(benchmark::State& state, int width, int height, bool fresh) {
  const DepthScan& scan = scanOf(width, height);
  const octomap::Pointcloud pc = toOctomap(scan);
  const octomap::point3d origin(static_cast<float>(scan.origin_W.x()), static_cast<float>(scan.origin_W.y()),
                                static_cast<float>(scan.origin_W.z()));
  octomap::OcTree tree(0.1);  // OctoMap's defaults: hit 0.7, miss 0.4, clamping 0.12 / 0.97
  tree.insertPointCloud(pc, origin, 5.0);
  for (auto _ : state) {
    if (fresh) {
      state.PauseTiming();
      tree.clear();
      state.ResumeTiming();
    }
    tree.insertPointCloud(pc, origin, 5.0);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(scan.points_W.size()));
}

/// Both maps after one insertion of the same scan into empty maps: the same numbers
/// of occupied and free voxels show that both ran the same update.
void compareWithOctoMap(int width, int height) {
  const DepthScan& scan = scanOf(width, height);
  VoxelMap map(mapParams());
  const auto r = map.insertPointCloud(scan.origin_W, scan.points_W);
  octomap::OcTree tree(0.1);
  tree.insertPointCloud(toOctomap(scan),
                        octomap::point3d(static_cast<float>(kSensor.x()), static_cast<float>(kSensor.y()),
                                         static_cast<float>(kSensor.z())),
                        5.0);
  double occ = 0.0, free = 0.0;  // in voxels (pruned leaves count their volume)
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const double cells = std::pow(it.getSize() / 0.1, 3);
    (tree.isNodeOccupied(*it) ? occ : free) += cells;
  }
  std::printf("# %dx%d scan, one insertion into empty maps: VoxelMap %zu occupied + %zu free voxels, "
              "OctoMap %.0f occupied + %.0f free voxels\n",
              width, height, r->hit_voxels, r->miss_voxels, occ, free);
}
#endif

// ------------------------------------------------------------------ window and queries

/// The 20 x 20 x 5 m window loaded with the ground truth around the origin.
VoxelMap& loadedMap() {
  static VoxelMap map = [] {
    VoxelMap m(mapParams());
    m.loadWorld(forest());
    return m;
  }();
  return map;
}

void BM_Recenter(benchmark::State& state, Vec3 move) {
  VoxelMap map(mapParams());
  map.loadWorld(forest());
  bool away = false;
  for (auto _ : state) {
    away = !away;
    auto c = map.recenter(away ? move : Vec3::Zero());
    benchmark::DoNotOptimize(c);
  }
  const Vec3i n = map.windowCells();
  const Vec3i d = map.toIndex(move).cwiseAbs();
  state.counters["cells_leaving"] =
      static_cast<double>(static_cast<long>(d.x()) * n.y() * n.z() + static_cast<long>(d.y()) * n.x() * n.z() -
                          static_cast<long>(d.x()) * d.y() * n.z());
}

/// The Pipeline's rescue map brought up to date: the loaded forest's occupancy copied
/// into a map of another inflation (0.3 m from the default 0.45 m of the presets), an
/// empty one each time (every occupied cell flips: the bulk rebuild).
void BM_CopyOccupancy(benchmark::State& state) {
  VoxelMapParams p = mapParams();
  p.inflation = 0.45;
  VoxelMap from(p);
  from.loadWorld(forest());
  p.inflation = 0.3;
  VoxelMap to(p);
  for (auto _ : state) {
    state.PauseTiming();
    to.clear();
    state.ResumeTiming();
    auto c = to.copyOccupancyFrom(from);
    benchmark::DoNotOptimize(c);
  }
  state.counters["cells"] = static_cast<double>(to.numCells());
}

/// A vehicle crossing the forest at 1.2 m/s, one depth scan per 0.1 s: advance() moves
/// it by one scan's travel (0.1 m in x, 0.07 m in y) after inserting the scan taken
/// where it is into *map, and starts again (clearing *map) at the far side.
struct SensedCrossing {
  const ObstacleWorld& world = forest();
  DepthSensor sensor{[] {
    DepthSensorParams sp;
    sp.width = 80;
    sp.height = 60;
    return sp;
  }()};
  DepthScan scan;
  const Vec3 start{-15.0, -12.0, 1.2}, step{0.1, 0.07, 0.0};
  Vec3 p = start;
  int k = 0;
  void advance(VoxelMap* map) {
    if (++k == 250) {
      k = 0;
      p = start;
      map->clear();
    }
    if (world.distance(p) > 0.3 && sensor.scan(world, p, Quat(Eigen::AngleAxisd(0.6, Vec3::UnitZ())), &scan))
      static_cast<void>(map->insertPointCloud(scan.origin_W, scan.points_W));
    p += step;
  }
};

/// The rescue map synced again as in flight: the main map (0.45 m) is built from the
/// scans of a SensedCrossing (12 scans and recenters between syncs, 1.2 s of flight),
/// then copied into the 0.3 m map that holds the previous sync: the incremental path
/// (the cells that flipped since).
void BM_CopyOccupancyResync(benchmark::State& state) {
  VoxelMapParams mp = mapParams();
  mp.inflation = 0.45;
  VoxelMap from(mp);
  mp.inflation = 0.3;
  VoxelMap to(mp);
  SensedCrossing crossing;
  for (auto _ : state) {
    state.PauseTiming();
    for (int s = 0; s < 12; ++s) {
      crossing.advance(&from);
      static_cast<void>(from.recenter(crossing.p));
    }
    state.ResumeTiming();
    auto c = to.copyOccupancyFrom(from);
    benchmark::DoNotOptimize(c);
  }
  state.counters["cells"] = static_cast<double>(to.numCells());
}

/// Recentring as the Pipeline does: a map built from the scans of a SensedCrossing,
/// moved by one scan's travel after each scan; the scan's insertion is not timed.
void BM_RecenterSensed(benchmark::State& state) {
  VoxelMap map(mapParams());
  SensedCrossing crossing;
  for (auto _ : state) {
    state.PauseTiming();
    crossing.advance(&map);
    state.ResumeTiming();
    auto c = map.recenter(crossing.p);
    benchmark::DoNotOptimize(c);
  }
}

/// The Pipeline's map stage as in flight: each scan of a SensedCrossing (80 x 60,
/// 0.45 m inflation as the Pipeline's main map) recentres the map on the sensor and is
/// inserted; both are timed. Between scans (not timed) the scan is rendered and, with
/// evict_mb > 0, a buffer of that many MiB is written, as the control step's other work
/// (MPC, GP, planner, simulator) evicts the map's arrays from the caches in flight.
void BM_MapStageFlight(benchmark::State& state) {
  VoxelMapParams mp = mapParams();
  mp.inflation = 0.45;
  VoxelMap map(mp);
  SensedCrossing crossing;
  std::vector<std::uint64_t> evict(static_cast<std::size_t>(state.range(0)) << 17);  // 8-byte words
  std::uint64_t tick = 0;
  double voxels = 0.0, flipped = 0.0, scans = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    const bool seen = crossing.world.distance(crossing.p) > 0.3 &&
                      crossing.sensor.scan(crossing.world, crossing.p,
                                           Quat(Eigen::AngleAxisd(0.6, Vec3::UnitZ())), &crossing.scan);
    ++tick;
    for (std::uint64_t& w : evict) w += tick;
    benchmark::ClobberMemory();
    state.ResumeTiming();
    auto c = map.recenter(crossing.p);
    benchmark::DoNotOptimize(c);
    if (seen) {
      auto r = map.insertPointCloud(crossing.scan.origin_W, crossing.scan.points_W);
      benchmark::DoNotOptimize(r);
      if (r) {
        voxels += static_cast<double>(r->hit_voxels + r->miss_voxels);
        flipped += static_cast<double>(r->flipped);
        scans += 1.0;
      }
    }
    state.PauseTiming();
    crossing.p += crossing.step;
    if (++crossing.k == 250) {
      crossing.k = 0;
      crossing.p = crossing.start;
      map.clear();
    }
    state.ResumeTiming();
  }
  state.counters["voxels_per_scan"] = scans > 0 ? voxels / scans : 0.0;
  state.counters["flipped_per_scan"] = scans > 0 ? flipped / scans : 0.0;
}

std::vector<Vec3> randomPoints(const Aabb& box, int n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Vec3> pts(static_cast<std::size_t>(n));
  for (Vec3& p : pts) p = rng.uniformVec3(box.min, box.max);
  return pts;
}

void BM_QueryIsFreeRandom(benchmark::State& state) {
  const VoxelMap& map = loadedMap();
  const auto pts = randomPoints(map.window(), 1 << 16, 1);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(map.isFree(pts[i++ & 0xffff], false));
}

/// Samples 5 cm apart along random 2 m segments, as a route search checks them.
void BM_QueryIsFreeAlongPaths(benchmark::State& state) {
  const VoxelMap& map = loadedMap();
  Rng rng(2);
  std::vector<Vec3> pts;
  while (pts.size() < (1u << 16)) {
    const Vec3 a = rng.uniformVec3(Vec3(-8, -8, 0.5), Vec3(8, 8, 4));
    const Vec3 d = rng.normalVec3(1.0).normalized();
    for (int k = 0; k < 40; ++k) pts.push_back(a + 0.05 * k * d);
  }
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(map.isFree(pts[i++ & 0xffff], false));
}

void BM_QueryState(benchmark::State& state) {
  const VoxelMap& map = loadedMap();
  const auto pts = randomPoints(map.window(), 1 << 16, 3);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(map.state(pts[i++ & 0xffff]));
}

void BM_SegmentIsFree1m(benchmark::State& state) {
  const VoxelMap& map = loadedMap();
  const auto pts = randomPoints(Aabb{Vec3(-8, -8, 0.5), Vec3(8, 8, 4)}, 4096, 4);
  std::size_t i = 0;
  for (auto _ : state) {
    const Vec3& p = pts[i++ & 4095];
    benchmark::DoNotOptimize(map.segmentIsFree(p, p + Vec3(0.6, 0.8, 0.0), false));
  }
}

void BM_ForEachOccupied2m(benchmark::State& state) {
  const VoxelMap& map = loadedMap();
  const auto pts = randomPoints(Aabb{Vec3(-8, -8, 0.5), Vec3(8, 8, 3)}, 4096, 5);
  std::size_t i = 0;
  PointCloud out;
  for (auto _ : state) {
    const Vec3& p = pts[i++ & 4095];
    benchmark::DoNotOptimize(map.occupiedCentres(Aabb{p - Vec3::Ones(), p + Vec3::Ones()}, &out));
  }
}

/// The Table I known map: 40 x 40 x 5 m at 0.1 m (8 M voxels), 499 pillars.
void BM_LoadWorld40x40x5(benchmark::State& state) {
  ForestParams fp;
  fp.num_obstacles = 499;
  const ObstacleWorld world = makeRandomForest(fp).value();
  VoxelMapParams p;
  p.window_size = Vec3(40.0, 40.0, 5.0);
  p.z_min = 0.0;
  VoxelMap map(p);
  std::size_t occupied = 0;
  for (auto _ : state) benchmark::DoNotOptimize(occupied = map.loadWorld(world));
  state.counters["occupied"] = static_cast<double>(occupied);
  state.counters["MB"] = static_cast<double>(map.memoryBytes()) / 1e6;
}

void BM_DistanceFieldFull(benchmark::State& state) {
  VoxelMapParams p = mapParams();
  p.distance_field = true;
  VoxelMap map(p);
  for (auto _ : state) {
    state.PauseTiming();
    map.loadWorld(forest());  // marks the whole window dirty
    state.ResumeTiming();
    auto c = map.updateDistanceField();
    benchmark::DoNotOptimize(c);
  }
}

void BM_DistanceFieldAfterScan(benchmark::State& state) {
  VoxelMapParams p = mapParams();
  p.distance_field = true;
  VoxelMap map(p);
  const DepthScan& scan = scanOf(160, 120);
  for (auto _ : state) {
    state.PauseTiming();
    map.clear();
    (void)map.insertPointCloud(scan.origin_W, scan.points_W);
    state.ResumeTiming();
    auto c = map.updateDistanceField();
    benchmark::DoNotOptimize(c);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const std::pair<int, int> sizes[] = {{160, 120}, {320, 240}};
  for (const bool fresh : {false, true}) {
    for (const auto& [w, h] : sizes) {
      const std::string suffix = std::string(fresh ? "/fresh/" : "/steady/") + std::to_string(w) + "x" + std::to_string(h);
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapScalar" + suffix).c_str(), insertVoxelMap, w, h, fresh,
                                   RayKernel::kScalar, 1)
          ->Unit(benchmark::kMicrosecond);
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapAvx2" + suffix).c_str(), insertVoxelMap, w, h, fresh,
                                   RayKernel::kAvx2, 1)
          ->Unit(benchmark::kMicrosecond);
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapAvx512" + suffix).c_str(), insertVoxelMap, w, h, fresh,
                                   RayKernel::kAvx512, 1)
          ->Unit(benchmark::kMicrosecond);
      // VoxelMapParams::insert_threads = 2: wall time is what the threads save (the
      // CPU column counts the calling thread only), so these report real time.
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapScalar2Threads" + suffix).c_str(), insertVoxelMap, w, h,
                                   fresh, RayKernel::kScalar, 2)
          ->Unit(benchmark::kMicrosecond)
          ->UseRealTime();
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapAvx22Threads" + suffix).c_str(), insertVoxelMap, w, h,
                                   fresh, RayKernel::kAvx2, 2)
          ->Unit(benchmark::kMicrosecond)
          ->UseRealTime();
      benchmark::RegisterBenchmark(("BM_InsertScan/VoxelMapAvx5122Threads" + suffix).c_str(), insertVoxelMap, w, h,
                                   fresh, RayKernel::kAvx512, 2)
          ->Unit(benchmark::kMicrosecond)
          ->UseRealTime();
#ifdef KINOJGM_HAVE_OCTOMAP
      benchmark::RegisterBenchmark(("BM_InsertScan/OctoMap" + suffix).c_str(), insertOctoMap, w, h, fresh)
          ->Unit(benchmark::kMicrosecond);
#endif
    }
  }
#ifdef KINOJGM_HAVE_OCTOMAP
  for (const auto& [w, h] : sizes) compareWithOctoMap(w, h);
#else
  std::printf("# OctoMap not found at configure time (apt-get install liboctomap-dev): "
              "BM_InsertScan/OctoMap cases skipped\n");
#endif
  benchmark::RegisterBenchmark("BM_Recenter/1m_x", BM_Recenter, Vec3(1.0, 0.0, 0.0))->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_Recenter/1m_diagonal", BM_Recenter, Vec3(0.71, 0.71, 0.0))
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_Recenter/sensed_per_scan", BM_RecenterSensed)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_MapStageFlight", BM_MapStageFlight)
      ->ArgName("evict_mb")
      ->Arg(0)
      ->Arg(16)
      ->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_CopyOccupancy/rescue_map", BM_CopyOccupancy)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_CopyOccupancy/resync_sensed", BM_CopyOccupancyResync)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_QueryIsFree/random", BM_QueryIsFreeRandom);
  benchmark::RegisterBenchmark("BM_QueryIsFree/along_paths", BM_QueryIsFreeAlongPaths);
  benchmark::RegisterBenchmark("BM_QueryState/random", BM_QueryState);
  benchmark::RegisterBenchmark("BM_SegmentIsFree/1m", BM_SegmentIsFree1m);
  benchmark::RegisterBenchmark("BM_ForEachOccupied/2m_box", BM_ForEachOccupied2m)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("BM_LoadWorld/40x40x5", BM_LoadWorld40x40x5)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_DistanceField/full_window", BM_DistanceFieldFull)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_DistanceField/after_scan", BM_DistanceFieldAfterScan)->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
