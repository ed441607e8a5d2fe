#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/world.hpp"

// Every member of the non-default policy compiles (the default one is instantiated
// in the library).
template class kinojgm::BasicVoxelMap<kinojgm::BinaryOccupancy>;

// Counts heap allocations, so that a test can assert that the hot paths allocate
// nothing after warm-up (replaceable global allocation functions).
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
// Out of line, so that callers see operator new / delete and not malloc / free.
[[gnu::noinline]] void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace kinojgm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ------------------------------------------------------------------ helpers

struct IdxLess {
  bool operator()(const Vec3i& a, const Vec3i& b) const {
    return std::tie(a.x(), a.y(), a.z()) < std::tie(b.x(), b.y(), b.z());
  }
};
using IdxSet = std::set<Vec3i, IdxLess>;

/// Calls f(global index) for every voxel of the map's window.
template <class Map, class F>
void forEachWindowVoxel(const Map& map, F&& f) {
  const Vec3i o = map.windowOrigin(), n = map.windowCells();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) f(Vec3i(o.x() + x, o.y() + y, o.z() + z));
}

/// The stencil rules, written here from their definitions (independent of the map).
bool testStencil(InflationStencil rule, double inflation, double res, const Vec3i& d) {
  if (d.isZero()) return true;
  if (rule == InflationStencil::kVoxelGap) {
    double g2 = 0.0;
    for (int i = 0; i < 3; ++i) g2 += std::pow(std::max(std::abs(d[i]) - 1, 0) * res, 2);
    return std::sqrt(g2) < inflation;
  }
  return d.cast<double>().norm() * res <= inflation;
}

std::vector<Vec3i> testStencilOffsets(InflationStencil rule, double inflation, double res) {
  std::vector<Vec3i> out;
  const int b = static_cast<int>(std::ceil(inflation / res)) + 2;
  for (int z = -b; z <= b; ++z)
    for (int y = -b; y <= b; ++y)
      for (int x = -b; x <= b; ++x)
        if (testStencil(rule, inflation, res, Vec3i(x, y, z))) out.emplace_back(x, y, z);
  return out;
}

/// Dense local array over the map's window, x fastest.
template <class T>
struct WindowArray {
  Vec3i origin, n;
  std::vector<T> data;
  template <class Map>
  explicit WindowArray(const Map& map, T init = T{})
      : origin(map.windowOrigin()), n(map.windowCells()), data(static_cast<std::size_t>(n.prod()), init) {}
  bool inside(const Vec3i& g) const {
    const Vec3i l = g - origin;
    return (l.array() >= 0).all() && (l.array() < n.array()).all();
  }
  T& operator[](const Vec3i& g) {
    const Vec3i l = g - origin;
    return data[(static_cast<std::size_t>(l.z()) * n.y() + l.y()) * n.x() + l.x()];
  }
};

/// Brute-force dilation: for each occupied voxel, +1 on every window voxel of its
/// stencil; then every window voxel's count and isFree must match the map's.
template <class Map>
::testing::AssertionResult inflationMatchesBruteForce(const Map& map) {
  const VoxelMapParams& p = map.params();
  const auto offsets = testStencilOffsets(p.stencil, p.inflation, p.resolution);
  WindowArray<std::uint32_t> count(map, 0u);
  forEachWindowVoxel(map, [&](const Vec3i& g) {
    if (map.state(g) != CellState::kOccupied) return;
    for (const Vec3i& d : offsets)
      if (count.inside(Vec3i(g + d))) ++count[Vec3i(g + d)];
  });
  int bad = 0;
  Vec3i first_bad = Vec3i::Zero();
  forEachWindowVoxel(map, [&](const Vec3i& g) {
    const std::uint32_t c = count[g];
    const CellState s = map.state(g);
    const bool free_known = c == 0 && s == CellState::kFree;
    const bool free_optimistic = c == 0 && s != CellState::kOccupied;
    if (map.inflationCount(g) != c || map.isFree(g, false) != free_known || map.isFree(g, true) != free_optimistic) {
      if (bad++ == 0) first_bad = g;
    }
  });
  if (bad == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << bad << " voxels differ from the brute-force dilation, first at "
                                       << first_bad.transpose() << " (map " << map.inflationCount(first_bad)
                                       << ", brute force " << count[first_bad] << ")";
}

/// Brute-force distance field: capped distance between voxel centres, searching
/// every voxel within the cap.
template <class Map>
::testing::AssertionResult distanceMatchesBruteForce(const Map& map) {
  WindowArray<std::uint8_t> occ(map, 0);
  forEachWindowVoxel(map, [&](const Vec3i& g) { occ[g] = map.state(g) == CellState::kOccupied; });
  const double res = map.resolution(), cap = map.params().distance_max;
  const int reach = static_cast<int>(std::ceil(cap / res)) + 1;
  int bad = 0;
  double worst = 0.0;
  forEachWindowVoxel(map, [&](const Vec3i& g) {
    double best = kInf;
    for (int z = -reach; z <= reach; ++z)
      for (int y = -reach; y <= reach; ++y)
        for (int x = -reach; x <= reach; ++x) {
          const Vec3i u = g + Vec3i(x, y, z);
          if (occ.inside(u) && occ[u]) best = std::min(best, static_cast<double>(x * x + y * y + z * z));
        }
    const double expected = std::min(cap, std::sqrt(best) * res);
    const double err = std::abs(map.distance(g) - expected);
    if (err > 1e-6) ++bad;
    worst = std::max(worst, err);
  });
  if (bad == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << bad << " voxels differ from the brute-force distance, worst by " << worst;
}

/// A small forest with a few boxes; the floor box is on by default.
ObstacleWorld smallForest(double size_xy, int obstacles, std::uint64_t seed, std::vector<Vec3> clear = {}) {
  ForestParams fp;
  fp.size = Vec3(size_xy, size_xy, 3.0);
  fp.num_obstacles = obstacles;
  fp.radius_min = 0.15;
  fp.radius_max = 0.5;
  fp.clear_zones = std::move(clear);
  fp.clear_radius = 0.8;
  fp.seed = seed;
  ObstacleWorld w = makeRandomForest(fp).value();
  EXPECT_TRUE(w.addBox({Vec3(1.03, -2.27, 0.51), Vec3(1.91, -1.13, 1.37)}));
  EXPECT_TRUE(w.addBox({Vec3(-2.55, 1.5, 2.0), Vec3(-1.0, 2.45, 2.3)}));
  return w;
}

// ------------------------------------------------------------------ traversal

/// Voxel of the point at parameter t of a -> b (voxel units), the definition.
Vec3i voxelAt(const Vec3& av, const Vec3& bv, double t) {
  const Vec3 q = av + t * (bv - av);
  return Vec3i(static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y())),
               static_cast<int>(std::floor(q.z())));
}

/// Appends the voxels strictly after v0 up to v1 met on (t0, t1] by bisection until
/// consecutive voxels share a face; sets *ambiguous when two crossings are closer
/// than 1e-9 in the segment parameter (the ray passes through an edge or a corner).
void refine(const Vec3& av, const Vec3& bv, double t0, double t1, const Vec3i& v0, const Vec3i& v1,
            std::vector<Vec3i>* out, bool* ambiguous) {
  if ((v1 - v0).cwiseAbs().sum() == 1) {
    out->push_back(v1);
    return;
  }
  // Closer than 1e-9 of the segment, the order of two crossings drowns in the
  // rounding of the sampled points (e.g. a start exactly on a corner).
  if (t1 - t0 < 1e-9) {
    *ambiguous = true;
    out->push_back(v1);
    return;
  }
  const double tm = 0.5 * (t0 + t1);
  const Vec3i vm = voxelAt(av, bv, tm);
  if (vm == v0) {
    refine(av, bv, tm, t1, v0, v1, out, ambiguous);
  } else if (vm == v1) {
    refine(av, bv, t0, tm, v0, v1, out, ambiguous);
  } else {
    refine(av, bv, t0, tm, v0, vm, out, ambiguous);
    refine(av, bv, tm, t1, vm, v1, out, ambiguous);
  }
}

/// Brute-force march: samples the segment every 1/50 voxel and bisects every change.
std::vector<Vec3i> marchVoxels(const Vec3& a, const Vec3& b, double res, bool* ambiguous) {
  const Vec3 av = a * (1.0 / res), bv = b * (1.0 / res);
  const int steps = 50 * (static_cast<int>((bv - av).norm()) + 1);
  std::vector<Vec3i> out{voxelAt(av, bv, 0.0)};
  double t_prev = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    const Vec3i v = voxelAt(av, bv, t);
    if (v != out.back()) refine(av, bv, t_prev, t, out.back(), v, &out, ambiguous);
    t_prev = t;
  }
  return out;
}

TEST(VoxelTraversal, DdaEqualsABruteForceFineStepMarchOn10000RandomRays) {
  Rng rng(7);
  int compared = 0, ambiguous_rays = 0;
  const double resolutions[] = {0.1, 0.05, 0.25};
  for (int k = 0; k < 10000; ++k) {
    const double res = resolutions[k % 3];
    Vec3 a = rng.uniformVec3(Vec3(-6, -6, -6), Vec3(6, 6, 6));
    Vec3 b = a + rng.normalVec3(1.0).normalized() * rng.uniform(0.0, 5.0);
    if (k % 10 == 1) b = a + Vec3(rng.uniform(-3, 3), 0, 0);                    // axis-aligned
    if (k % 10 == 2) b = Vec3(a.x(), b.y(), a.z());                               // two axes fixed
    if (k % 10 == 3) a = (a / res).array().round().matrix() * res;                // starts on a corner
    if (k % 10 == 4) b = a;                                                       // zero length
    std::vector<Vec3i> dda;
    ASSERT_TRUE(traceVoxels(a, b, res, [&](const Vec3i& v) { dda.push_back(v); }));
    bool ambiguous = false;
    const std::vector<Vec3i> march = marchVoxels(a, b, res, &ambiguous);
    if (ambiguous) {
      // The segment passes exactly through an edge or a corner, where the march
      // jumps diagonally and the DDA must pick one of the face-sharing neighbours:
      // the DDA's sequence is then the march's with voxels inserted at the jumps.
      ++ambiguous_rays;
      std::size_t j = 0;
      for (const Vec3i& v : dda)
        if (j < march.size() && v == march[j]) ++j;
      EXPECT_EQ(j, march.size()) << "ray " << k;
      EXPECT_EQ(dda.front(), march.front());
      EXPECT_EQ(dda.back(), march.back());
      for (std::size_t i = 1; i < dda.size(); ++i) ASSERT_EQ((dda[i] - dda[i - 1]).cwiseAbs().sum(), 1);
      continue;
    }
    ++compared;
    ASSERT_EQ(dda.size(), march.size()) << "ray " << k << " a " << a.transpose() << " b " << b.transpose();
    for (std::size_t i = 0; i < dda.size(); ++i) ASSERT_EQ(dda[i], march[i]) << "ray " << k << " voxel " << i;
    // 6-connected, and exactly |delta|_1 + 1 voxels.
    for (std::size_t i = 1; i < dda.size(); ++i) ASSERT_EQ((dda[i] - dda[i - 1]).cwiseAbs().sum(), 1);
  }
  EXPECT_GT(compared, 9000);
  EXPECT_LT(ambiguous_rays, 1000);
}

TEST(VoxelTraversal, StopsWhenTheVisitorSaysSoAndRejectsBadInput) {
  int visited = 0;
  ASSERT_TRUE(traceVoxels(Vec3(0.05, 0.05, 0.05), Vec3(1.05, 0.05, 0.05), 0.1, [&](const Vec3i&) {
    return ++visited < 4;
  }));
  EXPECT_EQ(visited, 4);
  const auto none = [](const Vec3i&) { ADD_FAILURE() << "visited"; };
  EXPECT_EQ(traceVoxels(Vec3(kNaN, 0, 0), Vec3::Zero(), 0.1, none).status(), Status::kInvalidArgument);
  EXPECT_EQ(traceVoxels(Vec3::Zero(), Vec3(0, kInf, 0), 0.1, none).status(), Status::kInvalidArgument);
  EXPECT_EQ(traceVoxels(Vec3::Zero(), Vec3::Ones(), 0.0, none).status(), Status::kInvalidArgument);
  EXPECT_EQ(traceVoxels(Vec3::Zero(), Vec3(1e12, 0, 0), 0.1, none).status(), Status::kOutOfBounds);
}

// ------------------------------------------------------------------ params

TEST(VoxelMapParams, DefaultsAreValidAndEachBadFieldIsNamed) {
  EXPECT_TRUE(VoxelMapParams{}.validate());
  const auto rejects = [](auto mutate, const char* field) {
    VoxelMapParams p;
    mutate(p);
    const Check c = p.validate();
    EXPECT_EQ(c.status(), Status::kInvalidArgument) << field;
    EXPECT_NE(c.message().find(field), std::string::npos) << c.message();
    EXPECT_THROW(VoxelMap{p}, std::invalid_argument) << field;
  };
  rejects([](VoxelMapParams& p) { p.resolution = 0.0; }, "resolution");
  rejects([](VoxelMapParams& p) { p.resolution = kNaN; }, "resolution");
  rejects([](VoxelMapParams& p) { p.window_size.y() = -1.0; }, "window_size");
  rejects([](VoxelMapParams& p) { p.window_size = Vec3(1000, 1000, 100); }, "2^27");
  rejects([](VoxelMapParams& p) { p.z_min = kInf; }, "z_min");
  rejects([](VoxelMapParams& p) { p.inflation = -0.1; }, "inflation");
  rejects([](VoxelMapParams& p) { p.inflation = 2.5; }, "inflation");
  rejects([](VoxelMapParams& p) { p.prob_hit = 0.4; }, "prob_hit");
  rejects([](VoxelMapParams& p) { p.prob_miss = 0.6; }, "prob_miss");
  rejects([](VoxelMapParams& p) { p.clamp_min = 0.6; }, "clamp_min");
  rejects([](VoxelMapParams& p) { p.clamp_max = 1.0; }, "clamp_max");
  rejects([](VoxelMapParams& p) { p.occupancy_threshold = 0.0; }, "occupancy_threshold");
  rejects([](VoxelMapParams& p) { p.max_range = 0.0; }, "max_range");
  rejects([](VoxelMapParams& p) { p.distance_max = kInf; }, "distance_max");
  VoxelMapParams unlimited;
  unlimited.max_range = kInf;
  EXPECT_TRUE(unlimited.validate());
}

TEST(VoxelMapParams, WindowIsRoundedToVoxelsAndCentredOnTheOrigin) {
  VoxelMapParams p;
  p.window_size = Vec3(4.04, 3.0, 1.96);
  p.z_min = -0.52;
  const VoxelMap map(p);
  EXPECT_EQ(map.windowCells(), Vec3i(40, 30, 20));
  EXPECT_EQ(map.windowOrigin(), Vec3i(-20, -15, -5));
  EXPECT_NEAR(map.window().min.z(), -0.5, 1e-12);
  EXPECT_NEAR(map.window().max.x(), 2.0, 1e-12);
  EXPECT_TRUE(map.inWindow(Vec3(-2.0, -1.5, -0.5)));
  EXPECT_FALSE(map.inWindow(Vec3(2.0, 0, 0)));  // upper faces are outside
  EXPECT_EQ(map.toIndex(Vec3(-0.01, 0.25, 1.0)), Vec3i(-1, 2, 10));
  EXPECT_TRUE(map.toCenter(Vec3i(-1, 2, 10)).isApprox(Vec3(-0.05, 0.25, 1.05)));
}

// ------------------------------------------------------------------ stencil

TEST(InflationStencil, SizesAndClearanceFollowTheirDefinitions) {
  VoxelMapParams p;
  const VoxelMap gap(p);
  EXPECT_EQ(gap.stencilSize(), 311u);
  EXPECT_EQ(gap.stencilExtent(), Vec3i(3, 3, 3));
  EXPECT_NEAR(gap.clearance(), 0.3, 1e-12);
  p.stencil = InflationStencil::kCentreDistance;
  const VoxelMap centre(p);
  EXPECT_EQ(centre.stencilSize(), 123u);
  EXPECT_NEAR(centre.clearance(), 0.1 * std::sqrt(3.0), 1e-12);  // offset (2, 2, 2)
  // The clearance from the definition: the smallest box gap over offsets outside.
  Rng rng(3);
  for (int k = 0; k < 40; ++k) {
    VoxelMapParams q;
    q.window_size = Vec3(1, 1, 1);
    q.resolution = rng.uniform(0.05, 0.2);
    q.inflation = rng.uniform(0.0, 0.6);
    q.stencil = k % 2 ? InflationStencil::kVoxelGap : InflationStencil::kCentreDistance;
    const VoxelMap m(q);
    const auto offsets = testStencilOffsets(q.stencil, q.inflation, q.resolution);
    EXPECT_EQ(m.stencilSize(), offsets.size()) << q.inflation << " / " << q.resolution;
    double best = kInf;
    const int b = static_cast<int>(std::ceil(q.inflation / q.resolution)) + 3;
    for (int z = -b; z <= b; ++z)
      for (int y = -b; y <= b; ++y)
        for (int x = -b; x <= b; ++x) {
          if (testStencil(q.stencil, q.inflation, q.resolution, Vec3i(x, y, z))) continue;
          const Vec3 g(std::max(std::abs(x) - 1, 0), std::max(std::abs(y) - 1, 0), std::max(std::abs(z) - 1, 0));
          best = std::min(best, g.norm() * q.resolution);
        }
    EXPECT_NEAR(m.clearance(), best, 1e-12);
    if (q.stencil == InflationStencil::kVoxelGap) {
      EXPECT_GE(m.clearance(), q.inflation - 1e-9);
    } else {
      EXPECT_GE(m.clearance(), q.inflation - std::sqrt(3.0) * q.resolution - 1e-9);
    }
  }
}

// ------------------------------------------------------------------ insertion

VoxelMapParams smallParams() {
  VoxelMapParams p;
  p.window_size = Vec3(4.0, 4.0, 2.0);
  p.z_min = -0.5;
  p.max_range = 3.0;
  return p;
}

TEST(VoxelMapInsert, EachRayFreesTheVoxelsItCrossesAndHitsItsEndVoxelAcrossTheRing) {
  // Against traceVoxels (itself checked against the brute-force march above), with
  // the window moved so the ring buffers wrap, and with rays that leave the window
  // or exceed max_range.
  VoxelMap map(smallParams());
  Rng rng(11);
  int left = 0, truncated = 0, hits = 0, corner_rays = 0;
  for (int k = 0; k < 1500; ++k) {
    if (k % 100 == 0) {
      ASSERT_TRUE(map.recenter(rng.uniformVec3(Vec3(-7, -7, 0), Vec3(7, 7, 0))));
    }
    map.clear();
    const Aabb w = map.window();
    Vec3 o = rng.uniformVec3(w.min, w.max - Vec3::Constant(1e-9));
    Vec3 p = o + rng.normalVec3(1.0).normalized() * rng.uniform(0.0, 4.0);
    if (k % 5 == 0) {
      // A sensor exactly on a voxel corner with end points on the lattice: the ray
      // crosses edges exactly, and the map must take traceVoxels' decisions there.
      o = (o / 0.1).array().round().matrix() * 0.1;
      p = o + 0.1 * Vec3(rng.uniformIndex(61), rng.uniformIndex(61), rng.uniformIndex(31)) - Vec3(3.0, 3.0, 1.5);
      if (!map.inWindow(o)) continue;  // snapped onto an upper face
      ++corner_rays;
    }
    auto r = map.insertPointCloud(o, &p, 1);
    ASSERT_TRUE(r) << r;
    const double len = (p - o).norm();
    const bool trunc = len > 3.0;
    const Vec3 end = trunc ? Vec3(o + (p - o) * (3.0 / len)) : p;
    std::vector<Vec3i> ray;
    ASSERT_TRUE(traceVoxels(o, end, map.resolution(), [&](const Vec3i& v) { ray.push_back(v); }));
    // The walk inside the window is a prefix (the window is convex).
    std::size_t inside = 0;
    while (inside < ray.size() && map.inWindow(ray[inside])) ++inside;
    const bool clipped = inside < ray.size();
    IdxSet expected_free(ray.begin(), ray.begin() + static_cast<std::ptrdiff_t>(inside));
    Vec3i expected_hit = Vec3i::Constant(std::numeric_limits<int>::min());
    if (!clipped) {
      expected_free.erase(ray.back());
      if (!trunc) expected_hit = ray.back();
    }
    left += clipped;
    truncated += trunc;
    EXPECT_EQ(r->clipped, clipped ? 1u : 0u);
    EXPECT_EQ(r->truncated, trunc ? 1u : 0u);
    std::size_t known = 0;
    bool ok = true;
    forEachWindowVoxel(map, [&](const Vec3i& g) {
      const CellState s = map.state(g);
      if (s == CellState::kUnknown) return;
      ++known;
      if (g == expected_hit) {
        ok &= s == CellState::kOccupied;
        ++hits;
      } else {
        ok &= s == CellState::kFree && expected_free.count(g) == 1;
      }
    });
    const std::size_t expected_known = expected_free.size() + (expected_hit.x() == std::numeric_limits<int>::min() ? 0 : 1);
    ASSERT_TRUE(ok) << "ray " << k;
    ASSERT_EQ(known, expected_known) << "ray " << k;
  }
  EXPECT_GT(left, 100);
  EXPECT_GT(truncated, 100);
  EXPECT_GT(hits, 300);
  EXPECT_GT(corner_rays, 200);
}

TEST(VoxelMapInsert, DepthScansMarkEndVoxelsOccupiedTraversedVoxelsFreeAndUnseenVoxelsUnknown) {
  const ObstacleWorld world = smallForest(12.0, 50, 5, {Vec3(0, 0, 1), Vec3(1, 1, 1.5), Vec3(-1, 0.5, 0.8)});
  VoxelMapParams mp;
  mp.window_size = Vec3(10, 10, 3.0);
  mp.max_range = 4.0;
  DepthSensorParams sp;
  sp.width = 48;
  sp.height = 36;
  sp.max_range = 4.0;
  DepthSensor sensor(sp);
  DepthScan scan;
  const std::vector<std::pair<Vec3, double>> poses = {{Vec3(0, 0, 1), 0.0}, {Vec3(1, 1, 1.5), 2.0}, {Vec3(-1, 0.5, 0.8), -1.7}};
  Rng rng(5);
  for (const auto& [pos, yaw] : poses) {
    VoxelMap map(mp);
    ASSERT_TRUE(sensor.scan(world, pos, Quat(Eigen::AngleAxisd(yaw, Vec3::UnitZ())), &scan));
    ASSERT_GT(scan.num_returns, 300u);
    const auto r = map.insertPointCloud(scan.origin_W, scan.points_W);
    ASSERT_TRUE(r) << r;
    IdxSet ends;
    std::vector<std::pair<Vec3, Vec3>> segments;  // what each ray swept, up to max range
    for (const Vec3& p : scan.points_W) {
      const double len = (p - scan.origin_W).norm();
      const bool ret = len <= mp.max_range;
      if (ret && map.inWindow(p)) ends.insert(map.toIndex(p));
      segments.emplace_back(scan.origin_W, ret ? p : Vec3(scan.origin_W + (p - scan.origin_W) * (mp.max_range / len)));
    }
    // End voxels are occupied.
    for (const Vec3i& e : ends) EXPECT_EQ(map.state(e), CellState::kOccupied) << e.transpose();
    // Voxels strictly between origin and end are free (unless another ray ends there).
    int checked_free = 0;
    for (const auto& [a, b] : segments) {
      const Vec3i end_voxel = map.toIndex(b);
      for (double t = 0.0; t < 1.0; t += 0.01) {
        const Vec3 q = a + t * (b - a);
        const Vec3i v = map.toIndex(q);
        if (v == end_voxel || ends.count(v) || !map.inWindow(v)) continue;
        ASSERT_EQ(map.state(v), CellState::kFree) << q.transpose();
        ++checked_free;
      }
    }
    EXPECT_GT(checked_free, 50000);
    // Voxels no ray comes near are unknown: their centre is farther than half a
    // diagonal from every swept segment.
    int checked_unknown = 0;
    const Aabb w = map.window();
    for (int k = 0; k < 1500; ++k) {
      const Vec3i g = map.toIndex(rng.uniformVec3(w.min, w.max - Vec3::Constant(1e-9)));
      const Vec3 c = map.toCenter(g);
      double dmin = kInf;
      for (const auto& [a, b] : segments) {
        const Vec3 ab = b - a;
        const double t = std::clamp((c - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        dmin = std::min(dmin, (a + t * ab - c).norm());
      }
      if (dmin <= 0.5 * std::sqrt(3.0) * map.resolution() + 1e-9) continue;
      EXPECT_EQ(map.state(g), CellState::kUnknown) << g.transpose();
      ++checked_unknown;
    }
    EXPECT_GT(checked_unknown, 700);
    EXPECT_TRUE(inflationMatchesBruteForce(map));
  }
}

TEST(VoxelMapInsert, SequentialScansFoldEachVoxelsHitsAndMissesLikeOctoMap) {
  // Reference: per scan, the voxel sets from traceVoxels (hit = end voxel of a return,
  // miss = the other voxels on the way, at most once per scan, hits win), folded with
  // the clamped log-odds update written out here.
  const ObstacleWorld world = smallForest(12.0, 60, 9, {Vec3(0, 0, 1.2)});
  VoxelMapParams mp;
  mp.window_size = Vec3(10, 10, 3.0);
  mp.max_range = 3.5;
  VoxelMap map(mp);
  DepthSensorParams sp;
  sp.width = 40;
  sp.height = 30;
  sp.max_range = 4.0;
  sp.range_noise_sigma = 0.03;  // ends scatter, so voxels see hits and misses
  DepthSensor sensor(sp);
  DepthScan scan;
  const float l_hit = static_cast<float>(std::log(0.7 / 0.3)), l_miss = static_cast<float>(std::log(0.4 / 0.6));
  const float l_min = static_cast<float>(std::log(0.12 / 0.88)), l_max = static_cast<float>(std::log(0.97 / 0.03));
  std::map<Vec3i, float, IdxLess> expected;
  Rng rng(2);
  for (int s = 0; s < 12; ++s) {
    const Vec3 pos(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.9, 1.5));
    ASSERT_TRUE(sensor.scan(world, pos, Quat(Eigen::AngleAxisd(0.5 * s, Vec3::UnitZ())), &scan));
    IdxSet hit, miss;
    for (const Vec3& p : scan.points_W) {
      const double len = (p - pos).norm();
      const bool ret = len <= mp.max_range;
      const Vec3 end = ret ? p : Vec3(pos + (p - pos) * (mp.max_range / len));
      std::vector<Vec3i> ray;
      traceVoxels(pos, end, mp.resolution, [&](const Vec3i& v) { ray.push_back(v); });
      for (std::size_t i = 0; i + 1 < ray.size(); ++i) miss.insert(ray[i]);
      if (ret) hit.insert(ray.back());
    }
    for (const Vec3i& v : hit) {
      float& l = expected.emplace(v, 0.0f).first->second;
      l = std::clamp(l + l_hit, l_min, l_max);
    }
    for (const Vec3i& v : miss) {
      if (hit.count(v)) continue;
      float& l = expected.emplace(v, 0.0f).first->second;
      l = std::clamp(l + l_miss, l_min, l_max);
    }
    ASSERT_TRUE(map.insertPointCloud(pos, scan.points_W));
  }
  std::size_t known = 0, occupied = 0, expected_in_window = 0;
  for (const auto& [g, l] : expected) expected_in_window += map.inWindow(g);
  forEachWindowVoxel(map, [&](const Vec3i& g) {
    const auto it = expected.find(g);
    if (it == expected.end()) {
      EXPECT_EQ(map.state(g), CellState::kUnknown);
      return;
    }
    ++known;
    ASSERT_EQ(map.value(g), it->second) << g.transpose();  // bit-identical floats
    const CellState s = it->second >= 0.0f ? CellState::kOccupied : CellState::kFree;
    EXPECT_EQ(map.state(g), s);
    occupied += s == CellState::kOccupied;
  });
  EXPECT_EQ(known, expected_in_window);
  EXPECT_GT(occupied, 500u);
  EXPECT_TRUE(inflationMatchesBruteForce(map));
}

TEST(VoxelMapInsert, EachVoxelIsUpdatedOncePerScanAndHitsWinOverMisses) {
  VoxelMap map(smallParams());
  const Vec3 o(0.05, 0.05, 0.55);
  // 200 rays through the voxel of (0.55, 0.05, 0.55) and one ray ending in it.
  PointCloud pts;
  for (int k = 0; k < 200; ++k) pts.push_back(Vec3(1.55, 0.05 + 0.0001 * k, 0.55));
  pts.push_back(Vec3(0.551, 0.051, 0.551));
  const auto r = map.insertPointCloud(o, pts);
  ASSERT_TRUE(r);
  const LogOddsOccupancy& lo = map.occupancy();
  EXPECT_EQ(map.value(map.toIndex(Vec3(0.25, 0.05, 0.55))), lo.missIncrement());  // once, not 201 times
  EXPECT_EQ(map.value(map.toIndex(Vec3(0.55, 0.05, 0.55))), lo.hitIncrement());   // the hit won
  EXPECT_EQ(map.state(Vec3(0.55, 0.05, 0.55)), CellState::kOccupied);
  EXPECT_EQ(map.state(Vec3(1.55, 0.05, 0.55)), CellState::kOccupied);
  EXPECT_EQ(r->hit_voxels, 2u);
  EXPECT_EQ(r->miss_voxels, 14u);  // voxels 0..14 along x minus the hit one (5)
  // A second identical scan adds one more update to each.
  ASSERT_TRUE(map.insertPointCloud(o, pts));
  EXPECT_EQ(map.value(map.toIndex(Vec3(0.25, 0.05, 0.55))), 2.0f * lo.missIncrement());
  EXPECT_EQ(map.value(map.toIndex(Vec3(0.55, 0.05, 0.55))), 2.0f * lo.hitIncrement());
}

TEST(VoxelMapInsert, PointsPastMaxRangeClearUpToTheRangeAndMarkNothingOccupied) {
  VoxelMap map(smallParams());  // max_range 3 m
  const Vec3 o(-1.55, 0.05, 0.55);
  const Vec3 p(-1.55 + 3.5, 0.05, 0.55);
  const auto r = map.insertPointCloud(o, &p, 1);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->truncated, 1u);
  EXPECT_EQ(r->hit_voxels, 0u);
  for (int i = 0; i < 30; ++i) EXPECT_EQ(map.state(Vec3(-1.55 + 0.1 * i, 0.05, 0.55)), CellState::kFree) << i;
  EXPECT_EQ(map.state(Vec3(-1.55 + 3.0, 0.05, 0.55)), CellState::kUnknown);  // the truncated end voxel
  EXPECT_EQ(map.state(p), CellState::kUnknown);
}

TEST(VoxelMapInsert, BadInputIsIgnoredOrReportedAndNeverCrashes) {
  VoxelMapParams mp = smallParams();
  mp.max_range = kInf;
  VoxelMap map(mp);
  const Vec3 o(0.05, 0.05, 0.55);
  const PointCloud pts = {Vec3(kNaN, 0, 0), Vec3(0, kInf, 0), Vec3(-kInf, kNaN, 1), Vec3(1e200, 1e200, 1e200),
                          Vec3(1e6, 0.05, 0.55), Vec3(-3e7, 2e7, 0.55), o, Vec3(0.35, 0.05, 0.55)};
  const auto r = map.insertPointCloud(o, pts);
  ASSERT_TRUE(r) << r;
  EXPECT_EQ(r->rejected, 4u);  // the three non-finite points and 1e200 (its square overflows)
  EXPECT_EQ(r->clipped, 2u);   // the far points clear up to the window face
  EXPECT_EQ(map.state(Vec3(1.95, 0.05, 0.55)), CellState::kFree);
  EXPECT_EQ(map.state(o), CellState::kOccupied);  // zero-length ray: a hit in the origin's voxel
  EXPECT_EQ(map.state(Vec3(0.35, 0.05, 0.55)), CellState::kOccupied);
  EXPECT_TRUE(inflationMatchesBruteForce(map));

  VoxelMap untouched(mp);
  EXPECT_EQ(untouched.insertPointCloud(Vec3(kNaN, 0, 0), pts).status(), Status::kInvalidArgument);
  EXPECT_EQ(untouched.insertPointCloud(Vec3(5.0, 0, 0.5), pts).status(), Status::kOutOfBounds);
  EXPECT_EQ(untouched.insertPointCloud(Vec3(0, 0, 1.5), pts).status(), Status::kOutOfBounds);  // above the z range
  EXPECT_EQ(untouched.insertPointCloud(o, nullptr, 3).status(), Status::kInvalidArgument);
  EXPECT_TRUE(untouched.insertPointCloud(o, nullptr, 0));
  bool all_unknown = true;
  forEachWindowVoxel(untouched, [&](const Vec3i& g) { all_unknown &= untouched.state(g) == CellState::kUnknown; });
  EXPECT_TRUE(all_unknown);

  EXPECT_EQ(map.state(Vec3(kNaN, 0, 0)), CellState::kOutOfWindow);
  EXPECT_EQ(map.state(Vec3(1e300, 0, 0)), CellState::kOutOfWindow);
  EXPECT_FALSE(map.isFree(Vec3(0, kNaN, 0), true));
  EXPECT_FALSE(map.isFree(Vec3(0, 0, -1e300), true));
  EXPECT_FALSE(map.segmentIsFree(Vec3(0.5, 0.5, 0.5), Vec3(kNaN, 0, 0), true));
  EXPECT_EQ(map.distance(Vec3(kNaN, 0, 0)), 0.0);
  EXPECT_EQ(map.recenter(Vec3(kNaN, 0, 0)).status(), Status::kInvalidArgument);
  EXPECT_EQ(map.recenter(Vec3(1e300, 0, 0)).status(), Status::kOutOfBounds);
  EXPECT_EQ(map.setState(Vec3i(1000, 0, 0), CellState::kOccupied).status(), Status::kOutOfBounds);
  EXPECT_EQ(map.setState(Vec3i(0, 0, 0), CellState::kOutOfWindow).status(), Status::kInvalidArgument);
  EXPECT_EQ(map.updateDistanceField().status(), Status::kInvalidArgument);  // field disabled
  int visits = 0;
  map.forEachOccupied(Aabb{Vec3(kNaN, 0, 0), Vec3::Ones()}, [&](const Vec3&) { ++visits; });
  map.forEachOccupied(Aabb{Vec3::Ones(), Vec3::Zero()}, [&](const Vec3&) { ++visits; });
  EXPECT_EQ(visits, 0);
}

// ------------------------------------------------------------------ recenter

struct Snapshot {
  std::map<Vec3i, std::pair<float, CellState>, IdxLess> cells;
  Aabb window;
};

Snapshot snapshot(const VoxelMap& map) {
  Snapshot s;
  s.window = map.window();
  forEachWindowVoxel(map, [&](const Vec3i& g) { s.cells[g] = {map.value(g), map.state(g)}; });
  return s;
}

/// A 360 x 108 deg spherical sensor of 72 x 24 rays and 3 m range: a ring of
/// observations around a moving centre.
DepthSensor ringSensor() {
  DepthSensorParams sp;
  sp.model = SensorModel::kSpherical;
  sp.hfov = 2.0 * kPi;
  sp.vfov = 0.6 * kPi;
  sp.width = 72;
  sp.height = 24;
  sp.max_range = 3.0;
  return DepthSensor(sp);
}

TEST(VoxelMapRecenter, CellsInBothWindowsKeepTheirValuesAndCellsThatLeftReadUnknown) {
  const ObstacleWorld world = smallForest(16.0, 90, 13, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(5.0, 4.0, 2.0);
  mp.max_range = 3.0;
  VoxelMap map(mp);
  DepthSensor sensor = ringSensor();
  DepthScan scan;
  Rng rng(17);
  Vec3 centre(0, 0, 1);
  for (int step = 0; step < 24; ++step) {
    // Moves: mostly small, sometimes along one axis, twice farther than the window.
    Vec3 move(rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), 0);
    if (step % 6 == 1) move.y() = 0;
    if (step % 6 == 2) move.x() = 0;
    if (step == 9 || step == 19) move = Vec3(6.0, -5.0, 0);
    const Snapshot before = snapshot(map);
    centre += move;
    ASSERT_TRUE(map.recenter(centre));
    int kept = 0, entered = 0;
    forEachWindowVoxel(map, [&](const Vec3i& g) {
      const auto it = before.cells.find(g);
      if (it != before.cells.end()) {
        ++kept;
        ASSERT_EQ(map.value(g), it->second.first) << g.transpose();
        ASSERT_EQ(map.state(g), it->second.second) << g.transpose();
      } else {
        ++entered;
        ASSERT_EQ(map.state(g), CellState::kUnknown) << g.transpose();
        ASSERT_EQ(map.value(g), 0.0f);
      }
    });
    if (step == 9 || step == 19) {
      EXPECT_EQ(kept, 0);
    }
    ASSERT_TRUE(inflationMatchesBruteForce(map)) << "after move " << step;
    // Then observe from the new centre (the sensor rides the vehicle).
    const Vec3 pos(centre.x(), centre.y(), 1.0);
    if (world.distance(pos) > 0.2) {
      ASSERT_TRUE(sensor.scan(world, pos, Quat::Identity(), &scan));
      ASSERT_TRUE(map.insertPointCloud(scan.origin_W, scan.points_W));
    }
    (void)entered;
  }
}

// A map not yet written (construction, clear()) only moves its origin on recenter();
// once written, every recenter moves its cells. Both must give the map that the full
// move of every cell gives: `fresh` takes the short cut until its first scan and after
// clear(), `written` (one voxel set and reset before the first recenter, so that it has
// been written but holds the same cells) never does. Same recenters, scans and clears;
// every cell, the inflated layer and the distance field must agree bit for bit.
TEST(VoxelMapRecenter, AMapNotYetWrittenMovesOnlyItsOriginAndEndsAsTheFullyMovedMap) {
  const ObstacleWorld world = smallForest(16.0, 90, 29, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(5.0, 4.0, 2.0);
  mp.max_range = 3.0;
  mp.distance_field = true;
  VoxelMap fresh(mp), written(mp);
  const Vec3i probe = written.toIndex(Vec3(0.05, 0.05, 1.05));
  ASSERT_TRUE(written.setState(probe, CellState::kOccupied));
  ASSERT_TRUE(written.setState(probe, CellState::kUnknown));
  DepthSensor sensor = ringSensor();
  DepthScan scan;
  Rng rng(31);
  Vec3 centre(0, 0, 1);
  int scans = 0;
  for (int step = 0; step < 30; ++step) {
    // Partial moves, moves past the window, and a clear() half way.
    Vec3 move(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0);
    if (step % 7 == 3) move = Vec3(-6.0, 5.5, 0);
    centre += move;
    ASSERT_TRUE(fresh.recenter(centre));
    ASSERT_TRUE(written.recenter(centre));
    if (step == 15) {
      fresh.clear();
      written.clear();
      ASSERT_TRUE(written.setState(written.toIndex(centre), CellState::kFree));
      ASSERT_TRUE(written.setState(written.toIndex(centre), CellState::kUnknown));
    }
    // No scans in the first three steps and right after the clear: moves of maps
    // with nothing in them.
    const Vec3 pos(centre.x(), centre.y(), 1.0);
    if (step >= 3 && step != 15 && step != 16 && world.distance(pos) > 0.2) {
      ASSERT_TRUE(sensor.scan(world, pos, Quat::Identity(), &scan));
      ASSERT_TRUE(fresh.insertPointCloud(scan.origin_W, scan.points_W));
      ASSERT_TRUE(written.insertPointCloud(scan.origin_W, scan.points_W));
      ++scans;
    }
    ASSERT_TRUE(fresh.updateDistanceField());
    ASSERT_TRUE(written.updateDistanceField());
    ASSERT_EQ(fresh.window().min, written.window().min) << "step " << step;
    int known = 0;
    forEachWindowVoxel(fresh, [&](const Vec3i& g) {
      known += fresh.state(g) != CellState::kUnknown;
      ASSERT_EQ(fresh.value(g), written.value(g)) << "step " << step << " at " << g.transpose();
      ASSERT_EQ(fresh.state(g), written.state(g)) << "step " << step << " at " << g.transpose();
      ASSERT_EQ(fresh.isFree(g, false), written.isFree(g, false)) << "step " << step << " at " << g.transpose();
      ASSERT_EQ(fresh.distance(g), written.distance(g)) << "step " << step << " at " << g.transpose();
    });
    if (step < 3) {
      ASSERT_EQ(known, 0);
    }
    ASSERT_TRUE(inflationMatchesBruteForce(fresh)) << "step " << step;
  }
  EXPECT_GT(scans, 20);
}

TEST(VoxelMapRecenter, MatchesAMapRebuiltFromTheSameScansOnCellsThatNeverLeft) {
  const ObstacleWorld world = smallForest(16.0, 90, 21, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(6.0, 6.0, 2.0);
  mp.max_range = 2.5;
  VoxelMap moving(mp);
  DepthSensorParams sp;
  sp.model = SensorModel::kSpherical;
  sp.hfov = 2.0 * kPi;
  sp.vfov = 0.6 * kPi;
  sp.width = 90;
  sp.height = 20;
  sp.max_range = 2.5;
  DepthSensor sensor(sp);
  std::vector<DepthScan> scans;
  Rng rng(23);
  Vec3 lo = Vec3::Constant(-kInf), hi = Vec3::Constant(kInf);  // intersection of all windows
  Vec3 centre = Vec3::Zero();
  for (int k = 0; k < 20; ++k) {
    centre = Vec3(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0);
    ASSERT_TRUE(moving.recenter(centre));
    lo = lo.cwiseMax(moving.window().min);
    hi = hi.cwiseMin(moving.window().max);
    const Vec3 pos(centre.x(), centre.y(), rng.uniform(0.8, 1.4));
    if (world.distance(pos) < 0.2) continue;
    DepthScan s;
    ASSERT_TRUE(sensor.scan(world, pos, Quat(Eigen::AngleAxisd(0.3 * k, Vec3::UnitZ())), &s));
    ASSERT_TRUE(moving.insertPointCloud(s.origin_W, s.points_W));
    scans.push_back(std::move(s));
  }
  ASSERT_GT(scans.size(), 15u);
  VoxelMap rebuilt(mp);
  ASSERT_TRUE(rebuilt.recenter(centre));
  for (const DepthScan& s : scans) ASSERT_TRUE(rebuilt.insertPointCloud(s.origin_W, s.points_W));
  int compared = 0, known = 0;
  forEachWindowVoxel(moving, [&](const Vec3i& g) {
    const Vec3 c = moving.toCenter(g);
    if (!((c.array() > lo.array()).all() && (c.array() < hi.array()).all())) return;
    ++compared;
    known += moving.state(g) != CellState::kUnknown;
    ASSERT_EQ(moving.value(g), rebuilt.value(g)) << g.transpose();
    ASSERT_EQ(moving.state(g), rebuilt.state(g)) << g.transpose();
  });
  EXPECT_GT(compared, 25000);
  EXPECT_GT(known, 10000);
  EXPECT_TRUE(inflationMatchesBruteForce(moving));
  EXPECT_TRUE(inflationMatchesBruteForce(rebuilt));
}

TEST(VoxelMapRecenter, InflationStaysExactWhetherTheFacesAreSparseOrCrowded) {
  // recenter() follows the counts incrementally while the moving faces hold few
  // occupied cells (a sensed map) and rebuilds them when crowded (a loaded world):
  // both must give the brute-force dilation, for moves of one voxel to most of the
  // window, along one axis or both, either way.
  const ObstacleWorld world = smallForest(16.0, 160, 5, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(5.0, 4.0, 2.0);
  mp.inflation = 0.45;
  VoxelMap map(mp);
  DepthSensor sensor = ringSensor();
  DepthScan scan;
  Rng rng(41);
  Vec3 centre(0, 0, 1);
  const double moves[] = {0.1, -0.1, 0.25, -0.4, 1.3, -2.2, 3.9};
  for (int round = 0; round < 28; ++round) {
    if (round % 7 == 0) {
      ASSERT_TRUE(map.recenter(centre));
      map.loadWorld(world);  // crowded faces
    } else if (world.distance(Vec3(centre.x(), centre.y(), 1.0)) > 0.2) {
      ASSERT_TRUE(sensor.scan(world, Vec3(centre.x(), centre.y(), 1.0), Quat::Identity(), &scan));
      ASSERT_TRUE(map.insertPointCloud(scan.origin_W, scan.points_W));
    }
    const double m = moves[round % 7];
    const int axes = round % 3;  // x, y, both
    centre += Vec3(axes != 1 ? m : 0.0, axes != 0 ? -0.7 * m : 0.0, 0.0) + Vec3(rng.uniform(-0.02, 0.02), 0, 0);
    ASSERT_TRUE(map.recenter(centre));
    ASSERT_TRUE(inflationMatchesBruteForce(map)) << "round " << round;
  }
}

// ------------------------------------------------------------------ inflation

TEST(VoxelMapInflation, InflatedLayerEqualsBruteForceDilationAfterRandomInsertAndClearSequences) {
  struct Config {
    InflationStencil rule;
    double inflation;
  };
  // Radii off the ties of each rule, so that the test's rule needs no tolerance.
  const Config configs[] = {{InflationStencil::kVoxelGap, 0.25},
                            {InflationStencil::kVoxelGap, 0.0},
                            {InflationStencil::kCentreDistance, 0.25},
                            {InflationStencil::kCentreDistance, 0.37}};
  for (const Config& cfg : configs) {
    VoxelMapParams mp;
    mp.window_size = Vec3(3.0, 2.6, 1.4);
    mp.inflation = cfg.inflation;
    mp.stencil = cfg.rule;
    mp.max_range = 2.0;
    VoxelMap map(mp);
    Rng rng(31);
    for (int round = 0; round < 8; ++round) {
      const Aabb w = map.window();
      // Random setState edits, including clears of occupied voxels...
      for (int k = 0; k < 150; ++k) {
        const Vec3i g = map.toIndex(rng.uniformVec3(w.min, w.max - Vec3::Constant(1e-9)));
        const CellState s = static_cast<CellState>(rng.uniformIndex(3));
        ASSERT_TRUE(map.setState(g, s));
      }
      // ...random scans whose rays free occupied voxels and whose ends occupy free ones...
      PointCloud pts;
      const Vec3 o = w.center();
      for (int k = 0; k < 300; ++k) pts.push_back(rng.uniformVec3(w.min - Vec3::Constant(0.5), w.max + Vec3::Constant(0.5)));
      for (int rep = 0; rep < 3; ++rep) ASSERT_TRUE(map.insertPointCloud(o, pts));
      ASSERT_TRUE(inflationMatchesBruteForce(map)) << "round " << round << " inflation " << cfg.inflation;
      // ...and a recenter.
      ASSERT_TRUE(map.recenter(w.center() + Vec3(rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), 0)));
      ASSERT_TRUE(inflationMatchesBruteForce(map)) << "after recenter " << round;
    }
  }
}

TEST(VoxelMapInflation, ExactTiesFollowTheDocumentedRules) {
  VoxelMapParams mp;
  mp.window_size = Vec3(2, 2, 2);
  mp.z_min = -1.0;
  VoxelMap gap(mp);
  ASSERT_TRUE(gap.setState(Vec3i(0, 0, 0), CellState::kOccupied));
  EXPECT_EQ(gap.inflationCount(Vec3i(3, 0, 0)), 1u);  // boxes 0.2 apart
  EXPECT_EQ(gap.inflationCount(Vec3i(4, 0, 0)), 0u);  // exactly 0.3 apart: outside
  EXPECT_EQ(gap.inflationCount(Vec3i(3, 3, 1)), 1u);  // 0.283 apart
  EXPECT_EQ(gap.inflationCount(Vec3i(3, 3, 2)), 0u);  // exactly 0.3 apart
  mp.stencil = InflationStencil::kCentreDistance;
  VoxelMap centre(mp);
  ASSERT_TRUE(centre.setState(Vec3i(0, 0, 0), CellState::kOccupied));
  EXPECT_EQ(centre.inflationCount(Vec3i(3, 0, 0)), 1u);  // centre distance exactly 0.3: inside
  EXPECT_EQ(centre.inflationCount(Vec3i(2, 2, 1)), 1u);  // exactly 0.3
  EXPECT_EQ(centre.inflationCount(Vec3i(2, 2, 2)), 0u);
}

// ------------------------------------------------------------------ known map

TEST(VoxelMapLoadWorld, MarksExactlyTheVoxelsWhoseClosedBoxTouchesAnObstacle) {
  const ObstacleWorld world = smallForest(8.0, 30, 41);
  VoxelMapParams mp;
  mp.window_size = Vec3(8.4, 8.4, 3.6);
  mp.z_min = -0.4;
  mp.resolution = 0.1;
  VoxelMap map(mp);
  ASSERT_TRUE(map.recenter(Vec3(0.03, -0.04, 0)));
  const std::size_t occupied = map.loadWorld(world);
  std::size_t counted = 0;
  const double res = map.resolution(), half_diag = 0.5 * std::sqrt(3.0) * res;
  int sampled = 0;
  forEachWindowVoxel(map, [&](const Vec3i& g) {
    const CellState s = map.state(g);
    ASSERT_NE(s, CellState::kUnknown);
    counted += s == CellState::kOccupied;
    const Vec3 c = map.toCenter(g);
    const double dc = world.distance(c, 1.0);
    if (dc <= 0.0) {
      ASSERT_EQ(s, CellState::kOccupied) << c.transpose();
      return;
    }
    if (dc > half_diag + 1e-9) {
      ASSERT_EQ(s, CellState::kFree) << c.transpose();
      return;
    }
    // Near a surface: sample the closed box on a 5 x 5 x 5 grid (faces included).
    ++sampled;
    double dmin = kInf;
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j)
        for (int k = 0; k < 5; ++k)
          dmin = std::min(dmin, world.distance(c + res * Vec3(i / 4.0 - 0.5, j / 4.0 - 0.5, k / 4.0 - 0.5), 1.0));
    if (dmin <= 0.0) {
      ASSERT_EQ(s, CellState::kOccupied) << c.transpose();
    }
    // Every box point is within sqrt(3) res / 8 of a sample.
    if (s == CellState::kOccupied) {
      ASSERT_LE(dmin, std::sqrt(3.0) * res / 8.0 + 1e-6) << c.transpose();
    }
  });
  EXPECT_EQ(counted, occupied);
  EXPECT_GT(sampled, 10000);
  EXPECT_TRUE(inflationMatchesBruteForce(map));
}

TEST(VoxelMapLoadWorld, FreeInflatedVoxelsKeepTheGuaranteedClearanceFromEveryObstacle) {
  const ObstacleWorld world = smallForest(10.0, 70, 43);
  struct Config {
    InflationStencil rule;
    double inflation;
    double resolution;
  };
  const Config configs[] = {{InflationStencil::kVoxelGap, 0.3, 0.1},
                            {InflationStencil::kVoxelGap, 0.26, 0.1},
                            {InflationStencil::kCentreDistance, 0.3, 0.1},
                            {InflationStencil::kCentreDistance, 0.45, 0.15},
                            {InflationStencil::kVoxelGap, 0.2, 0.07}};
  for (const Config& cfg : configs) {
    VoxelMapParams mp;
    mp.resolution = cfg.resolution;
    mp.window_size = Vec3(10.2, 10.2, 3.4);
    mp.z_min = -0.2;
    mp.inflation = cfg.inflation;
    mp.stencil = cfg.rule;
    VoxelMap map(mp);
    map.loadWorld(world);
    const double clearance = map.clearance();
    Rng rng(44);
    int free_points = 0;
    double min_slack = kInf;
    // Obstacles outside the window are not in the map: stay clearance inside it.
    const Aabb w = map.window();
    const Vec3 margin = Vec3::Constant(clearance + 1e-6);
    for (int k = 0; k < 100000; ++k) {
      const Vec3 p = rng.uniformVec3(w.min + margin, w.max - margin);
      if (!map.isFree(p, false)) continue;
      ++free_points;
      const double d = world.distance(p, clearance + 1.0);
      ASSERT_GE(d, clearance - 1e-9) << p.transpose() << " rule " << static_cast<int>(cfg.rule);
      min_slack = std::min(min_slack, d - clearance);
    }
    EXPECT_GT(free_points, 20000);
    // Not vacuous: free points come within two voxels of the guaranteed clearance.
    EXPECT_LT(min_slack, 2.0 * cfg.resolution);
  }
  // What the route search asserts: 0.26 m of voxel-gap inflation keeps a 0.25 m
  // sphere clear of the FCL ground truth.
  VoxelMapParams mp;
  mp.window_size = Vec3(10.2, 10.2, 3.4);
  mp.z_min = -0.2;
  mp.inflation = 0.26;
  VoxelMap map(mp);
  map.loadWorld(world);
  Rng rng(45);
  int checked = 0;
  for (int k = 0; k < 30000; ++k) {
    const Vec3 p = rng.uniformVec3(map.window().min + Vec3::Constant(0.27), map.window().max - Vec3::Constant(0.27));
    if (!map.isFree(p, false)) continue;
    ++checked;
    ASSERT_FALSE(world.collides(p, 0.25)) << p.transpose();
  }
  EXPECT_GT(checked, 5000);
}

TEST(VoxelMapLoadWorld, HoldsThePapersFortyByFortyMetreForestAtTenCentimetres) {
  ForestParams fp;
  fp.num_obstacles = 499;
  const ObstacleWorld world = makeRandomForest(fp).value();
  VoxelMapParams mp;
  mp.window_size = Vec3(40.0, 40.0, 5.0);
  mp.z_min = 0.0;
  VoxelMap map(mp);
  EXPECT_EQ(map.numCells(), 8000000u);
  const std::size_t occupied = map.loadWorld(world);
  EXPECT_GT(occupied, 1000000u);
  Rng rng(46);
  int free_points = 0;
  for (int k = 0; k < 20000; ++k) {
    const Vec3 p = rng.uniformVec3(Vec3(-19.6, -19.6, 0), Vec3(19.6, 19.6, 5 - 1e-9));  // 0.4 m inside the window
    if (!map.isFree(p, false)) continue;
    ++free_points;
    ASSERT_GE(world.distance(p, 1.5), map.clearance() - 1e-9) << p.transpose();
  }
  EXPECT_GT(free_points, 3000);
}

// ------------------------------------------------------------------ queries

TEST(VoxelMapQuery, ForEachOccupiedVisitsExactlyTheOccupiedCentresInTheBox) {
  const ObstacleWorld world = smallForest(8.0, 40, 51);
  VoxelMapParams mp;
  mp.window_size = Vec3(6.0, 6.0, 3.0);
  VoxelMap map(mp);
  ASSERT_TRUE(map.recenter(Vec3(0.7, -0.9, 0)));
  map.loadWorld(world);
  Rng rng(52);
  for (int k = 0; k < 30; ++k) {
    const Vec3 a = rng.uniformVec3(Vec3(-4, -4, -1), Vec3(4, 4, 3));
    const Vec3 b = a + rng.uniformVec3(Vec3::Zero(), Vec3(3, 3, 2));
    const Aabb box{a, b};
    std::vector<Vec3> expected;
    forEachWindowVoxel(map, [&](const Vec3i& g) {
      if (map.state(g) == CellState::kOccupied && box.contains(map.toCenter(g))) expected.push_back(map.toCenter(g));
    });
    PointCloud got;
    map.occupiedCentres(box, &got);
    const auto less = [](const Vec3& u, const Vec3& v) { return std::tie(u.x(), u.y(), u.z()) < std::tie(v.x(), v.y(), v.z()); };
    std::sort(expected.begin(), expected.end(), less);
    std::sort(got.begin(), got.end(), less);
    ASSERT_EQ(got.size(), expected.size()) << k;
    for (std::size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], expected[i]);
  }
}

TEST(VoxelMapQuery, FreeBlockMaskEqualsPerVoxelIsFreeAcrossTheRingAndTheWindowEdges) {
  // A recentred window (so blocks straddle the ring's seams), scanned (so there are
  // free, occupied and unknown voxels), blocks of every size partly outside it.
  const ObstacleWorld world = smallForest(8.0, 40, 61);
  VoxelMapParams mp;
  mp.window_size = Vec3(6.0, 6.0, 3.0);
  VoxelMap map(mp);
  ASSERT_TRUE(map.recenter(Vec3(1.37, -2.21, 0)));
  DepthSensorParams dp;
  dp.model = SensorModel::kSpherical;
  dp.hfov = 2.0 * kPi - 0.01;
  DepthSensor sensor(dp);
  DepthScan scan;
  ASSERT_TRUE(sensor.scan(world, Vec3(1.3, -2.2, 1.2), Quat::Identity(), &scan));
  map.insertPointCloud(scan.origin_W, scan.points_W);
  Rng rng(62);
  const Vec3i lo = map.windowOrigin();
  int free_bits = 0;
  for (int n = 0; n < 3000; ++n) {
    const int k = 1 + static_cast<int>(rng.uniformIndex(4));
    const Vec3i first(lo.x() - 4 + static_cast<int>(rng.uniformIndex(70)), lo.y() - 4 + static_cast<int>(rng.uniformIndex(70)),
                      lo.z() - 4 + static_cast<int>(rng.uniformIndex(40)));
    for (const bool unknown_free : {false, true}) {
      std::uint64_t expected = 0;
      int bit = 0;
      for (int z = 0; z < k; ++z)
        for (int y = 0; y < k; ++y)
          for (int x = 0; x < k; ++x, ++bit)
            if (map.isFree(Vec3i(first.x() + x, first.y() + y, first.z() + z), unknown_free))
              expected |= std::uint64_t{1} << bit;
      ASSERT_EQ(map.freeBlockMask(first, k, unknown_free), expected) << n;
      for (std::uint64_t m = expected; m != 0; m &= m - 1) ++free_bits;
    }
  }
  EXPECT_GT(free_bits, 10000);  // the blocks were not all empty
  EXPECT_EQ(map.freeBlockMask(lo, 0, true), 0u);
  EXPECT_EQ(map.freeBlockMask(lo, 5, true), 0u);
}

TEST(VoxelMapQuery, SegmentIsFreeIffEveryVoxelOnTheSegmentIsFree) {
  const ObstacleWorld world = smallForest(8.0, 40, 53);
  VoxelMapParams mp;
  mp.window_size = Vec3(10.0, 10.0, 3.0);  // holds the whole world, overhangs included
  VoxelMap map(mp);
  ASSERT_TRUE(map.recenter(Vec3(-0.4, 0.3, 0)));
  map.loadWorld(world);
  Rng rng(54);
  int free_segments = 0;
  for (int k = 0; k < 3000; ++k) {
    const Aabb w = map.window();
    const Vec3 a = rng.uniformVec3(w.min, w.max - Vec3::Constant(1e-9));
    const Vec3 b = a + rng.normalVec3(1.0).normalized() * rng.uniform(0.0, 1.5);
    bool expected = map.inWindow(b);
    if (expected)
      traceVoxels(a, b, map.resolution(), [&](const Vec3i& v) { return expected = map.isFree(v, false); });
    ASSERT_EQ(map.segmentIsFree(a, b, false), expected) << k;
    if (!expected) continue;
    ++free_segments;
    for (double t = 0.0; t <= 1.0; t += 0.05)
      ASSERT_GE(world.distance(a + t * (b - a), 1.0), map.clearance() - 1e-9);
  }
  EXPECT_GT(free_segments, 300);
}

// ------------------------------------------------------------------ distance field

TEST(DistanceTransform, OneDimensionalTransformEqualsBruteForce) {
  Rng rng(61);
  Edt1dWorkspace ws(64);
  for (int k = 0; k < 2000; ++k) {
    const int n = 1 + static_cast<int>(rng.uniformIndex(64));
    std::vector<std::int32_t> f(static_cast<std::size_t>(n));
    for (auto& v : f) v = rng.uniform() < 0.3 ? static_cast<std::int32_t>(rng.uniformIndex(200)) : kEdtInfinity;
    std::vector<std::int32_t> d = f;
    squaredDistanceTransform1d(d.data(), n, 1, &ws);
    for (int q = 0; q < n; ++q) {
      std::int64_t best = kEdtInfinity;
      for (int p = 0; p < n; ++p)
        if (f[static_cast<std::size_t>(p)] < kEdtInfinity)
          best = std::min<std::int64_t>(best, static_cast<std::int64_t>(q - p) * (q - p) + f[static_cast<std::size_t>(p)]);
      ASSERT_EQ(d[static_cast<std::size_t>(q)], best) << "n " << n << " q " << q;
    }
  }
}

TEST(VoxelMapDistance, FieldEqualsBruteForceAfterLoadsScansEditsAndRecenters) {
  const ObstacleWorld world = smallForest(8.0, 25, 62, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(3.6, 3.2, 1.6);
  mp.z_min = -0.1;
  mp.distance_field = true;
  mp.distance_max = 0.7;
  mp.max_range = 2.5;
  VoxelMap map(mp);
  ASSERT_TRUE(map.updateDistanceField());
  EXPECT_TRUE(map.distanceFieldUpToDate());
  EXPECT_TRUE(distanceMatchesBruteForce(map));  // empty: everything at the cap
  map.loadWorld(world);
  EXPECT_FALSE(map.distanceFieldUpToDate());
  ASSERT_TRUE(map.updateDistanceField());
  ASSERT_TRUE(distanceMatchesBruteForce(map)) << "after loadWorld";
  Rng rng(63);
  DepthSensorParams sp;
  sp.width = 40;
  sp.height = 30;
  sp.max_range = 2.5;
  DepthSensor sensor(sp);
  DepthScan scan;
  for (int round = 0; round < 6; ++round) {
    // A few scattered edits (more than the dirty slots, so boxes merge)...
    const Aabb w = map.window();
    for (int k = 0; k < 7; ++k) {
      const Vec3i g = map.toIndex(rng.uniformVec3(w.min, w.max - Vec3::Constant(1e-9)));
      ASSERT_TRUE(map.setState(g, rng.uniform() < 0.5 ? CellState::kOccupied : CellState::kFree));
    }
    ASSERT_TRUE(map.updateDistanceField());
    ASSERT_TRUE(distanceMatchesBruteForce(map)) << "after edits " << round;
    // ...a recenter...
    ASSERT_TRUE(map.recenter(w.center() + Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), 0)));
    ASSERT_TRUE(map.updateDistanceField());
    ASSERT_TRUE(distanceMatchesBruteForce(map)) << "after recenter " << round;
    // ...and a scan from the new centre.
    const Vec3 pos(map.window().center().x(), map.window().center().y(), 1.0);
    if (world.distance(pos) > 0.1) {
      ASSERT_TRUE(sensor.scan(world, pos, Quat(Eigen::AngleAxisd(round, Vec3::UnitZ())), &scan));
      ASSERT_TRUE(map.insertPointCloud(scan.origin_W, scan.points_W));
      ASSERT_TRUE(map.updateDistanceField());
      ASSERT_TRUE(distanceMatchesBruteForce(map)) << "after scan " << round;
    }
  }
  EXPECT_EQ(map.distance(Vec3(100, 0, 0)), 0.0);  // outside the window: conservative 0
}

// ------------------------------------------------------------------ allocations

TEST(VoxelMapHotPaths, AllocateNothingAfterWarmUp) {
  const ObstacleWorld world = smallForest(16.0, 80, 71, {Vec3(0, 0, 1.2)});
  VoxelMapParams mp;
  mp.window_size = Vec3(8.0, 8.0, 3.0);
  mp.distance_field = true;
  VoxelMap map(mp);
  DepthSensorParams sp;
  sp.width = 80;
  sp.height = 60;
  DepthSensor sensor(sp);
  DepthScan scan;
  ASSERT_TRUE(sensor.scan(world, Vec3(0, 0, 1.2), Quat::Identity(), &scan));
  const auto exercise = [&] {
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(map.insertPointCloud(scan.origin_W, scan.points_W));
      ASSERT_TRUE(map.recenter(Vec3(0.7, -0.4, 0)));
      ASSERT_TRUE(map.recenter(Vec3::Zero()));
      ASSERT_TRUE(map.updateDistanceField());
    }
  };
  exercise();  // warm-up: per-scan lists and recenter scratch reach their sizes
  const long before = g_allocations.load();
  exercise();
  int free_count = 0;
  for (double x = -3.0; x < 3.0; x += 0.05) free_count += map.isFree(Vec3(x, 0.3, 1.0), false);
  bool segment = false;
  for (double x = -2.0; x < 2.0; x += 0.5) segment |= map.segmentIsFree(Vec3(x, 0.3, 1.0), Vec3(x + 0.4, 0.5, 1.0), false);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(free_count, 10);
  EXPECT_TRUE(segment);
}

// ------------------------------------------------------------------ ray kernels

/// Every voxel of two maps over the same window: value bit for bit, state and
/// inflation count.
::testing::AssertionResult sameMaps(const VoxelMap& a, const VoxelMap& b) {
  if (a.windowOrigin() != b.windowOrigin()) return ::testing::AssertionFailure() << "windows differ";
  long bad = 0;
  Vec3i first_bad = Vec3i::Zero();
  forEachWindowVoxel(a, [&](const Vec3i& g) {
    const float va = a.value(g), vb = b.value(g);
    std::uint32_t ba = 0, bb = 0;
    std::memcpy(&ba, &va, sizeof ba);
    std::memcpy(&bb, &vb, sizeof bb);
    if (ba != bb || a.state(g) != b.state(g) || a.inflationCount(g) != b.inflationCount(g)) {
      if (bad++ == 0) first_bad = g;
    }
  });
  if (bad == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << bad << " voxels differ, first at " << first_bad.transpose();
}

::testing::AssertionResult sameStats(const InsertStats& a, const InsertStats& b) {
  if (a.points == b.points && a.rejected == b.rejected && a.truncated == b.truncated && a.clipped == b.clipped &&
      a.hit_voxels == b.hit_voxels && a.miss_voxels == b.miss_voxels && a.flipped == b.flipped)
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "stats differ: clipped " << a.clipped << "/" << b.clipped << ", hits "
                                       << a.hit_voxels << "/" << b.hit_voxels << ", misses " << a.miss_voxels << "/"
                                       << b.miss_voxels << ", flipped " << a.flipped << "/" << b.flipped;
}

TEST(VoxelMapRayKernel, ScalarIsForcedByTheParamsAndEachVectorWalkIsValidExactlyWhenTheCpuHasIt) {
  VoxelMapParams p = smallParams();
  p.ray_kernel = RayKernel::kScalar;
  EXPECT_EQ(VoxelMap(p).rayKernel(), RayKernel::kScalar);
  p.ray_kernel = RayKernel::kAvx2;
  EXPECT_EQ(static_cast<bool>(p.validate()), detail::cpuHasAvx2());
  if (detail::cpuHasAvx2()) {
    EXPECT_EQ(VoxelMap(p).rayKernel(), RayKernel::kAvx2);
  }
  p.ray_kernel = RayKernel::kAvx512;
  EXPECT_EQ(static_cast<bool>(p.validate()), detail::cpuHasAvx512());
  if (detail::cpuHasAvx512()) {
    EXPECT_EQ(VoxelMap(p).rayKernel(), RayKernel::kAvx512);
  } else {
    EXPECT_NE(p.validate().message().find("AVX-512F"), std::string::npos);
  }
  p.ray_kernel = RayKernel::kAuto;
  const RayKernel best = detail::cpuHasAvx512() ? RayKernel::kAvx512
                         : detail::cpuHasAvx2() ? RayKernel::kAvx2
                                                : RayKernel::kScalar;
  EXPECT_EQ(VoxelMap(p).rayKernel(), best);
  p.ray_kernel = static_cast<RayKernel>(7);
  EXPECT_FALSE(p.validate());
}

/// The vector walks this CPU can run (kAvx2, kAvx512), each to be compared with the
/// scalar walk.
std::vector<RayKernel> vectorKernels() {
  std::vector<RayKernel> k;
  if (detail::cpuHasAvx2()) k.push_back(RayKernel::kAvx2);
  if (detail::cpuHasAvx512()) k.push_back(RayKernel::kAvx512);
  return k;
}

/// Appends n points seen from o that stress a ray walk: clutter near and beyond the
/// window (60 %), points on the 0.1 m voxel grid's faces, edges and corners (30 %),
/// zero-length rays (5 %), non-finite (2 %) and huge (3 %) points.
void addAdversarialPoints(Rng& rng, const Vec3& o, const Aabb& w, int n, PointCloud* pts) {
  for (int k = 0; k < n; ++k) {
    const double u = rng.uniform();
    if (u < 0.6) {
      pts->push_back(o + rng.uniformVec3(Vec3::Constant(-6.0), Vec3::Constant(6.0)));
    } else if (u < 0.9) {
      Vec3 g = rng.uniformVec3(w.min, w.max);
      for (int i = 0; i < 3; ++i)
        if (rng.uniform() < 0.7) g[i] = std::round(g[i] * 10.0) / 10.0;
      pts->push_back(g);
    } else if (u < 0.95) {
      pts->push_back(o);
    } else if (u < 0.97) {
      pts->push_back(Vec3(kNaN, 0.0, 1.0));
    } else {
      pts->push_back(o + Vec3(1e300, -2.0, 0.5));
    }
  }
}

TEST(VoxelMapInsertThreads, ThreadedWalksBuildTheSameMapAndStatsAsOneThread) {
  // The scans of the kernel test below (forest, clutter, grid-aligned, zero-length,
  // non-finite and huge points, recentering), large enough to split: 96 x 64 depth
  // pixels + 3000 points = 9144 rays, so 2 and 4 threads get 2 and 4 parts of >= 2048
  // rays. A voxel hit in one part and crossed in another must end up hit once, as
  // with one thread; both ray kernels.
  const ObstacleWorld world = smallForest(14.0, 70, 19, {Vec3(0, 0, 1), Vec3(2.5, -1.5, 1.2), Vec3(-3.2, 2.9, 0.7)});
  std::vector<RayKernel> kernels{RayKernel::kScalar};
  for (const RayKernel k : vectorKernels()) kernels.push_back(k);
  for (const RayKernel kernel : kernels) {
    VoxelMapParams mp;
    mp.window_size = Vec3(8.0, 7.3, 3.0);
    mp.max_range = 3.5;
    mp.ray_kernel = kernel;
    VoxelMap one(mp);
    mp.insert_threads = 2;
    VoxelMap two(mp);
    mp.insert_threads = 4;
    VoxelMap four(mp);
    DepthSensorParams sp;
    sp.width = 96;
    sp.height = 64;
    sp.max_range = 6.0;
    DepthSensor sensor(sp);
    DepthScan scan;
    Rng rng(2020);
    const std::vector<Vec3> centres = {Vec3(0, 0, 1), Vec3(2.5, -1.5, 1.2), Vec3(-3.2, 2.9, 0.7)};
    std::size_t hits = 0, misses = 0;
    for (int round = 0; round < 8; ++round) {
      const Vec3 c = centres[static_cast<std::size_t>(round) % centres.size()];
      for (VoxelMap* m : {&one, &two, &four}) ASSERT_TRUE(m->recenter(c));
      const Aabb w = one.window();
      const Vec3 o = rng.uniformVec3(w.min + Vec3::Constant(0.05), w.max - Vec3::Constant(0.05));
      ASSERT_TRUE(sensor.scan(world, o, Quat(Eigen::AngleAxisd(rng.uniform(-3.2, 3.2), Vec3::UnitZ())), &scan));
      PointCloud pts = scan.points_W;
      addAdversarialPoints(rng, o, w, 3000, &pts);
      ASSERT_GE(pts.size(), 4u * 2048u);
      const auto r1 = one.insertPointCloud(o, pts);
      const auto r2 = two.insertPointCloud(o, pts);
      const auto r4 = four.insertPointCloud(o, pts);
      ASSERT_TRUE(r1 && r2 && r4);
      EXPECT_TRUE(sameStats(*r1, *r2)) << "2 threads, round " << round;
      EXPECT_TRUE(sameStats(*r1, *r4)) << "4 threads, round " << round;
      ASSERT_TRUE(sameMaps(one, two)) << "2 threads, round " << round;
      ASSERT_TRUE(sameMaps(one, four)) << "4 threads, round " << round;
      hits += r1->hit_voxels;
      misses += r1->miss_voxels;
    }
    EXPECT_GT(hits, 1000u);
    EXPECT_GT(misses, 10000u);
    EXPECT_GT(four.memoryBytes(), one.memoryBytes()) << "the extra threads' marks are counted";
  }
}

TEST(VoxelMapInsertThreads, ThreadCountsOutsideOneToSixtyFourAreRefused) {
  VoxelMapParams p;
  for (const int t : {0, -1, 65}) {
    p.insert_threads = t;
    EXPECT_FALSE(p.validate()) << t;
  }
  for (const int t : {1, 2, 64}) {
    p.insert_threads = t;
    EXPECT_TRUE(p.validate()) << t;
  }
}

TEST(VoxelMapCopyOccupancy, GivesTheMapTheSameScansWouldHaveBuiltAtItsOwnInflation) {
  // A 0.45 m map fed scans, recenters and edits; a 0.3 m map fed the same stream; a
  // third 0.3 m map copied from the first at several points of the stream (once it
  // has fallen behind by several recenters) must equal the second cell for cell:
  // values bit for bit, states, inflation counts and so both isFree() layers.
  const ObstacleWorld world = smallForest(14.0, 70, 31, {Vec3(0, 0, 1), Vec3(2.5, -1.5, 1.2), Vec3(-3.2, 2.9, 0.7)});
  VoxelMapParams mp;
  mp.window_size = Vec3(8.0, 7.3, 3.0);
  mp.max_range = 3.5;
  mp.inflation = 0.45;
  VoxelMap fed_main(mp);
  mp.inflation = 0.3;
  mp.distance_field = true;
  VoxelMap fed_rescue(mp), copied(mp);
  DepthSensorParams sp;
  sp.width = 64;
  sp.height = 48;
  sp.max_range = 4.0;
  DepthSensor sensor(sp);
  DepthScan scan;
  Rng rng(77);
  int compared = 0;
  std::size_t flipped = 0;
  for (int round = 0; round < 12; ++round) {
    const Vec3 c(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), 0.0);
    for (VoxelMap* m : {&fed_main, &fed_rescue}) ASSERT_TRUE(m->recenter(c));
    const Aabb w = fed_main.window();
    const Vec3 o = rng.uniformVec3(w.min + Vec3::Constant(0.05), w.max - Vec3::Constant(0.05));
    ASSERT_TRUE(sensor.scan(world, o, Quat(Eigen::AngleAxisd(rng.uniform(-3.2, 3.2), Vec3::UnitZ())), &scan));
    PointCloud pts = scan.points_W;
    addAdversarialPoints(rng, o, w, 500, &pts);
    const auto r = fed_main.insertPointCloud(o, pts);
    ASSERT_TRUE(r && fed_rescue.insertPointCloud(o, pts));
    flipped += r->flipped;
    if (round % 4 == 1) {  // edits between scans
      const Vec3i g = fed_main.toIndex(o) + Vec3i(3, -2, 0);
      for (VoxelMap* m : {&fed_main, &fed_rescue}) ASSERT_TRUE(m->setState(g, CellState::kOccupied));
    }
    if (round % 3 != 2) continue;
    ASSERT_TRUE(copied.copyOccupancyFrom(fed_main));
    ASSERT_TRUE(sameMaps(copied, fed_rescue)) << "round " << round;
    ASSERT_TRUE(inflationMatchesBruteForce(copied)) << "round " << round;
    ASSERT_TRUE(copied.updateDistanceField());
    ASSERT_TRUE(fed_rescue.updateDistanceField());
    forEachWindowVoxel(copied, [&](const Vec3i& g) {
      ASSERT_EQ(copied.distance(g), fed_rescue.distance(g)) << g.transpose();
    });
    ++compared;
  }
  EXPECT_EQ(compared, 4);
  EXPECT_GT(flipped, 1000u);
  EXPECT_TRUE(copied.copyOccupancyFrom(copied)) << "a copy from itself changes nothing";
}

TEST(VoxelMapCopyOccupancy, RepeatedCopiesOfALoadedWorldAndItsEditsMatchTheBulkRebuild) {
  // A loaded forest: the first copy flips most occupied cells (the bulk rebuild); then
  // a few edits and a recenter between copies (the incremental update of only the
  // cells that flip). Each copy equals a map given the same loads, edits and
  // recenters at its own inflation, and its counts a brute-force inflation.
  const ObstacleWorld world = smallForest(14.0, 90, 5, {Vec3(0, 0, 1)});
  VoxelMapParams mp;
  mp.window_size = Vec3(8.0, 7.3, 3.0);
  mp.inflation = 0.45;
  VoxelMap main_map(mp);
  mp.inflation = 0.3;
  VoxelMap direct(mp), copied(mp);
  for (VoxelMap* m : {&main_map, &direct}) m->loadWorld(world);
  ASSERT_TRUE(copied.copyOccupancyFrom(main_map));
  ASSERT_TRUE(sameMaps(copied, direct));
  ASSERT_TRUE(inflationMatchesBruteForce(copied));
  Rng rng(9);
  for (int round = 0; round < 6; ++round) {
    const Aabb w = main_map.window();
    for (int k = 0; k < 40; ++k) {
      const Vec3i g = main_map.toIndex(rng.uniformVec3(w.min + Vec3::Constant(0.05), w.max - Vec3::Constant(0.05)));
      const CellState s = k % 3 == 0 ? CellState::kFree : (k % 3 == 1 ? CellState::kOccupied : CellState::kUnknown);
      for (VoxelMap* m : {&main_map, &direct}) ASSERT_TRUE(m->setState(g, s));
    }
    if (round % 2 == 1) {
      const Vec3 c(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0.0);
      for (VoxelMap* m : {&main_map, &direct}) ASSERT_TRUE(m->recenter(c));
    }
    ASSERT_TRUE(copied.copyOccupancyFrom(main_map));
    ASSERT_TRUE(sameMaps(copied, direct)) << "round " << round;
    ASSERT_TRUE(inflationMatchesBruteForce(copied)) << "round " << round;
  }
}

TEST(VoxelMapCopyOccupancy, RefusesAnotherGridOrOtherProbabilitiesAndKeepsItsCells) {
  VoxelMapParams mp;
  mp.window_size = Vec3(4.0, 4.0, 2.0);
  VoxelMap target(mp);
  ASSERT_TRUE(target.setState(Vec3i(1, 1, 5), CellState::kOccupied));
  const auto refused = [&](const VoxelMapParams& other_params) {
    VoxelMap other(other_params);
    const Check c = target.copyOccupancyFrom(other);
    return c.status() == Status::kInvalidArgument && !c.message().empty() &&
           target.state(Vec3i(1, 1, 5)) == CellState::kOccupied && target.windowOrigin() == VoxelMap(mp).windowOrigin();
  };
  VoxelMapParams p = mp;
  p.resolution = 0.2;
  EXPECT_TRUE(refused(p));
  p = mp;
  p.window_size = Vec3(4.0, 5.0, 2.0);
  EXPECT_TRUE(refused(p));
  p = mp;
  p.z_min = 0.0;
  EXPECT_TRUE(refused(p));
  p = mp;
  p.prob_hit = 0.8;
  EXPECT_TRUE(refused(p));
  p = mp;
  p.occupancy_threshold = 0.6;
  EXPECT_TRUE(refused(p));
  p = mp;
  p.inflation = 0.6;  // only the inflation differs: accepted
  VoxelMap wide(p);
  EXPECT_TRUE(target.copyOccupancyFrom(wide));
  EXPECT_EQ(target.state(Vec3i(1, 1, 5)), CellState::kUnknown);
}

TEST(VoxelMapRayKernel, EachVectorWalkAndTheScalarWalkBuildTheSameMapBitForBitOnRandomScans) {
  if (vectorKernels().empty()) GTEST_SKIP() << "no AVX2 on this CPU: only the scalar walk exists";
  for (const RayKernel kernel : vectorKernels()) {
  SCOPED_TRACE(kernel == RayKernel::kAvx2 ? "AVX2" : "AVX-512");
  // Forest depth scans from poses near and far from the window's faces (rays leave
  // it), random clutter with far points (max-range truncation), points on voxel
  // faces, edges and corners (ties), zero-length and non-finite points, and
  // recentering between scans, so marks and inflation evolve over many scans.
  const ObstacleWorld world = smallForest(14.0, 70, 19, {Vec3(0, 0, 1), Vec3(2.5, -1.5, 1.2), Vec3(-3.2, 2.9, 0.7)});
  VoxelMapParams mp;
  mp.window_size = Vec3(8.0, 7.3, 3.0);
  mp.max_range = 3.5;
  mp.ray_kernel = RayKernel::kScalar;
  VoxelMap scalar(mp);
  mp.ray_kernel = kernel;
  VoxelMap avx2(mp);
  ASSERT_EQ(scalar.rayKernel(), RayKernel::kScalar);
  ASSERT_EQ(avx2.rayKernel(), kernel);
  DepthSensorParams sp;
  sp.width = 64;
  sp.height = 48;
  sp.max_range = 6.0;  // beyond the map's 3.5 m: truncated rays
  DepthSensor sensor(sp);
  DepthScan scan;
  Rng rng(1919);
  const std::vector<Vec3> centres = {Vec3(0, 0, 1), Vec3(2.5, -1.5, 1.2), Vec3(-3.2, 2.9, 0.7)};
  std::size_t scans = 0, clipped = 0, truncated = 0, flipped = 0;
  for (int round = 0; round < 12; ++round) {
    const Vec3 c = centres[static_cast<std::size_t>(round) % centres.size()];
    ASSERT_TRUE(scalar.recenter(c));
    ASSERT_TRUE(avx2.recenter(c));
    // The sensor anywhere in the window (also one voxel from its faces).
    const Aabb w = scalar.window();
    const Vec3 o = rng.uniformVec3(w.min + Vec3::Constant(0.05), w.max - Vec3::Constant(0.05));
    PointCloud pts;
    if (round % 3 != 2) {
      ASSERT_TRUE(sensor.scan(world, o, Quat(Eigen::AngleAxisd(rng.uniform(-3.2, 3.2), Vec3::UnitZ())), &scan));
      pts = scan.points_W;
    }
    addAdversarialPoints(rng, o, w, 3000, &pts);
    const auto rs = scalar.insertPointCloud(o, pts);
    const auto ra = avx2.insertPointCloud(o, pts);
    ASSERT_TRUE(rs) << rs;
    ASSERT_TRUE(ra) << ra;
    EXPECT_TRUE(sameStats(*rs, *ra)) << "round " << round;
    ASSERT_TRUE(sameMaps(scalar, avx2)) << "round " << round;
    ++scans;
    clipped += rs->clipped;
    truncated += rs->truncated;
    flipped += rs->flipped;
  }
  // The cases the test is meant to cover did occur.
  EXPECT_EQ(scans, 12u);
  EXPECT_GT(clipped, 1000u);
  EXPECT_GT(truncated, 1000u);
  EXPECT_GT(flipped, 1000u);
  }
}

TEST(VoxelMapRayKernel, EachVectorWalkEqualsTraceVoxelsOnEveryRayAlone) {
  if (vectorKernels().empty()) GTEST_SKIP() << "no AVX2 on this CPU";
  for (const RayKernel kernel : vectorKernels()) {
  SCOPED_TRACE(kernel == RayKernel::kAvx2 ? "AVX2" : "AVX-512");
  // One ray per scan, so that the marked set is that ray's voxels (an independent
  // reference: traceVoxels, itself checked against a brute-force march).
  VoxelMapParams mp = smallParams();
  mp.max_range = kInf;
  mp.inflation = 0.0;
  mp.ray_kernel = kernel;
  Rng rng(4242);
  for (int k = 0; k < 300; ++k) {
    VoxelMap map(mp);
    const Aabb w = map.window();
    const Vec3 o = rng.uniformVec3(w.min, w.max);
    const Vec3 e = o + rng.uniformVec3(Vec3::Constant(-3.0), Vec3::Constant(3.0));
    const auto r = map.insertPointCloud(o, &e, 1);
    ASSERT_TRUE(r) << r;
    IdxSet expected;
    Vec3i last = Vec3i::Zero();
    bool left = false;
    ASSERT_TRUE(traceVoxels(o, e, map.resolution(), [&](const Vec3i& v) {
      if (!map.inWindow(v)) {
        left = true;
        return false;
      }
      expected.insert(v);
      last = v;
      return true;
    }));
    IdxSet got;
    forEachWindowVoxel(map, [&](const Vec3i& g) {
      if (map.state(g) != CellState::kUnknown) got.insert(g);
    });
    EXPECT_EQ(got, expected) << "ray " << k;
    EXPECT_EQ(map.state(last), left ? CellState::kFree : CellState::kOccupied) << "ray " << k;
    EXPECT_EQ(r->clipped, left ? 1u : 0u);
  }
  }
}

// ------------------------------------------------------------------ policies

TEST(OccupancyPolicy, BinaryPolicyKeepsTheLastObservation) {
  VoxelMapParams mp = smallParams();
  BasicVoxelMap<BinaryOccupancy> map(mp);
  const Vec3 o(0.05, 0.05, 0.55);
  const Vec3 p(0.55, 0.05, 0.55), beyond(1.05, 0.05, 0.55);
  ASSERT_TRUE(map.insertPointCloud(o, &p, 1));
  EXPECT_EQ(map.state(p), CellState::kOccupied);
  ASSERT_TRUE(map.insertPointCloud(o, &beyond, 1));  // one miss frees it
  EXPECT_EQ(map.state(p), CellState::kFree);
  EXPECT_EQ(map.state(beyond), CellState::kOccupied);
  EXPECT_TRUE(inflationMatchesBruteForce(map));
}

TEST(OccupancyPolicy, LogOddsPolicyNeedsThreeMissesToClearOneHit) {
  // OctoMap's defaults: 0.847 - 0.405 * k stays >= 0 for k = 2 and drops below at 3.
  VoxelMap map(smallParams());
  const Vec3 o(0.05, 0.05, 0.55);
  const Vec3 p(0.55, 0.05, 0.55), beyond(1.05, 0.05, 0.55);
  ASSERT_TRUE(map.insertPointCloud(o, &p, 1));
  for (int k = 1; k <= 3; ++k) {
    ASSERT_TRUE(map.insertPointCloud(o, &beyond, 1));
    EXPECT_EQ(map.state(p), k < 3 ? CellState::kOccupied : CellState::kFree) << k;
  }
  // Clamping: many hits saturate at logit(0.97).
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(map.insertPointCloud(o, &beyond, 1));
  EXPECT_EQ(map.value(map.toIndex(beyond)), map.occupancy().clampMax());
}

}  // namespace
}  // namespace kinojgm
