// The searchers allocate nothing after warm-up: this binary replaces the global
// allocation functions with counting ones and checks that repeating searches (ok,
// guided, failing) into a reused SearchResult makes no allocation at all.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>

#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/world.hpp"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};

void* countedAlloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* countedAlignedAlloc(std::size_t n, std::size_t align) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t size = (n + align - 1) / align * align;
  void* p = std::aligned_alloc(align, size ? size : align);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return countedAlloc(n); }
void* operator new[](std::size_t n) { return countedAlloc(n); }
void* operator new(std::size_t n, std::align_val_t a) { return countedAlignedAlloc(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return countedAlignedAlloc(n, static_cast<std::size_t>(a)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace kinojgm {
namespace {

/// Allocations made while running f.
template <class F>
long allocationsDuring(F&& f) {
  g_allocations = 0;
  g_counting = true;
  f();
  g_counting = false;
  return g_allocations.load();
}

struct Scene {
  std::unique_ptr<ObstacleWorld> world;
  std::unique_ptr<VoxelMap> map;
  KinoState start, goal, enclosed_goal;
};

/// A dense 24 x 24 x 5 m forest (the 499-obstacle density), so that KinoJss needs its
/// guide, plus a goal sealed inside a box for the failing case.
Scene makeScene() {
  Scene s;
  s.start.p = Vec3(-10, -10, 2);
  s.goal.p = Vec3(10, 9, 2);
  s.enclosed_goal.p = Vec3(-10.0, 10.0, 2.0);
  ForestParams fp;
  fp.size = Vec3(24, 24, 5);
  fp.num_obstacles = 180;
  fp.seed = 7;
  fp.clear_zones = {s.start.p, s.goal.p, s.enclosed_goal.p};
  s.world = std::make_unique<ObstacleWorld>(makeRandomForest(fp).value());
  const Vec3 c = s.enclosed_goal.p;
  const double h = 1.0, t = 0.2;
  EXPECT_TRUE(s.world->addBox({c - Vec3(h, h, h), c + Vec3(-h + t, h, h)}));
  EXPECT_TRUE(s.world->addBox({c + Vec3(h - t, -h, -h), c + Vec3(h, h, h)}));
  EXPECT_TRUE(s.world->addBox({c - Vec3(h, h, h), c + Vec3(h, -h + t, h)}));
  EXPECT_TRUE(s.world->addBox({c + Vec3(-h, h - t, -h), c + Vec3(h, h, h)}));
  EXPECT_TRUE(s.world->addBox({c - Vec3(h, h, h), c + Vec3(h, h, -h + t)}));
  EXPECT_TRUE(s.world->addBox({c + Vec3(-h, -h, h - t), c + Vec3(h, h, h)}));
  VoxelMapParams p;
  p.window_size = Vec3(24, 24, 5.5);
  p.z_min = -0.5;
  s.map = std::make_unique<VoxelMap>(p);
  s.map->loadWorld(*s.world);
  return s;
}

const Scene& scene() {
  static const Scene s = makeScene();
  return s;
}

template <class Searcher>
void expectNoAllocationAfterWarmUp(const SearchParams& sp, bool expect_guide) {
  const Scene& s = scene();
  Searcher searcher(*s.map, sp);
  SearchResult ok_result, fail_result, timeout_result, capped_result;
  SearchParams tiny = sp;
  tiny.time_budget = 1e-7;
  Searcher hurried(*s.map, tiny);
  SearchParams bounded = sp;
  bounded.max_expansions = 3;  // the work bound's partial route
  Searcher capped(*s.map, bounded);
  // Warm-up: every buffer reaches the size these queries need.
  searcher.search(s.start, s.goal, Vec3::Zero(), &ok_result);
  searcher.search(s.start, s.enclosed_goal, Vec3::Zero(), &fail_result);
  hurried.search(s.start, s.goal, Vec3::Zero(), &timeout_result);
  capped.search(s.start, s.goal, Vec3::Zero(), &capped_result);
  ASSERT_EQ(capped_result.status, Status::kMaxIterations) << capped_result.message;
  ASSERT_EQ(ok_result.status, Status::kOk) << ok_result.message;
  ASSERT_EQ(fail_result.status, Status::kNoPath) << fail_result.message;
  ASSERT_EQ(timeout_result.status, Status::kTimeout);
  if (expect_guide) {
    EXPECT_GT(ok_result.stats.guide_cells, 0u);
  }
  EXPECT_EQ(allocationsDuring([&] { searcher.search(s.start, s.goal, Vec3::Zero(), &ok_result); }), 0);
  EXPECT_EQ(ok_result.status, Status::kOk);
  EXPECT_EQ(allocationsDuring([&] { searcher.search(s.start, s.enclosed_goal, Vec3::Zero(), &fail_result); }), 0);
  EXPECT_EQ(fail_result.status, Status::kNoPath);
  EXPECT_EQ(allocationsDuring([&] { hurried.search(s.start, s.goal, Vec3::Zero(), &timeout_result); }), 0);
  EXPECT_EQ(timeout_result.status, Status::kTimeout);
  EXPECT_EQ(allocationsDuring([&] { capped.search(s.start, s.goal, Vec3::Zero(), &capped_result); }), 0);
  EXPECT_EQ(capped_result.status, Status::kMaxIterations);
}

TEST(SearchAllocation, KinoJssAllocatesNothingAfterWarmUpIncludingItsGuide) {
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  sp.kino_jss.guide_after_expansions = 50;  // make sure the guided restart runs
  expectNoAllocationAfterWarmUp<KinoJss<VoxelMap>>(sp, true);
}

TEST(SearchAllocation, KinoRsAllocatesNothingAfterWarmUp) {
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  sp.resolution = 0.5;  // so that the enclosed goal's open set empties quickly
  expectNoAllocationAfterWarmUp<KinoRs<VoxelMap>>(sp, false);
}

TEST(SearchAllocation, GridAstarAllocatesNothingAfterWarmUp) {
  const Scene& s = scene();
  GridAstar<VoxelMap> grid(*s.map);
  GridPath path, none;
  grid.search(s.start.p, s.goal.p, &path);
  grid.search(s.start.p, s.enclosed_goal.p, &none);
  ASSERT_TRUE(path.ok());
  ASSERT_EQ(none.status, Status::kNoPath);
  EXPECT_EQ(allocationsDuring([&] { grid.search(s.start.p, s.goal.p, &path); }), 0);
  EXPECT_EQ(allocationsDuring([&] { grid.search(s.start.p, s.enclosed_goal.p, &none); }), 0);
  EXPECT_TRUE(path.ok());
}

TEST(SearchAllocation, TheCounterSeesAllocations) {
  // The test above cannot pass vacuously: the counting operator new is in use.
  EXPECT_GT(allocationsDuring([] { auto v = std::make_unique<std::vector<int>>(100); }), 0);
}

}  // namespace
}  // namespace kinojgm
