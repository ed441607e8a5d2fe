// KinoJss and KinoRs on VoxelMaps (loadWorld of the ground truth) of hand-made worlds
// with known answers and of random forests, every route checked against the
// ObstacleWorld ground truth (FCL, vehicle radius 0.25 m).
//
// Inflation: VoxelMap's voxel-gap stencil guarantees clearance() >= inflation for every
// point of a free voxel (loadWorld is conservative), and the searchers sample every
// primitive at most resolution / 2 apart, so between samples the clearance can drop
// by resolution / 4: inflation 0.3 m at 0.1 m voxels leaves >= 0.275 m > 0.25 m.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/world.hpp"
#include "search_test_map.hpp"
#include "../benchmarks/route_scenarios.hpp"

namespace kinojgm {
namespace {

using TestMap = VoxelMap;

constexpr double kVehicleRadius = 0.25;  ///< The ground-truth check of the issue.
constexpr double kInflation = 0.3;       ///< VoxelMap's clearance guarantee (voxel-gap stencil).
constexpr double kResolution = 0.1;

/// A VoxelMap over `window` (x-y centred on it, z from its bottom) holding the whole
/// ground truth.
std::unique_ptr<TestMap> makeMap(const ObstacleWorld& world, const Aabb& window) {
  VoxelMapParams p;
  p.resolution = kResolution;
  p.window_size = window.size();
  p.z_min = window.min.z();
  p.inflation = kInflation;
  auto map = std::make_unique<TestMap>(p);
  EXPECT_TRUE(map->recenter(window.center()));
  map->loadWorld(world);
  EXPECT_LT((map->window().min - window.min).norm(), 1e-9);
  EXPECT_LT((map->window().max - window.max).norm(), 1e-9);
  EXPECT_GE(map->clearance(), kVehicleRadius + 0.25 * kResolution);
  return map;
}

/// The success test of DESIGN.md: starts at the start, ends within 0.5 m of the goal,
/// collision-free against FCL with the vehicle radius at every 10 ms sample, |v| <=
/// v_max and |a - e_f| <= a_max at every sample (relative tolerance 1e-6 for rounding).
/// `e_f` is the disturbance the commanded-acceleration limit is checked against,
/// `recorded` the one the route's a_cmd must be a minus (they differ for the
/// disturbance-blind baseline, held to |a| <= a_max).
::testing::AssertionResult routeIsValid(const Route& r, const ObstacleWorld& world, const Vec3& start,
                                        const Vec3& goal, const Vec3& e_f, const SearchParams& sp,
                                        double start_speed = 0.0, const Vec3* recorded = nullptr) {
  const Vec3 e_rec = recorded ? *recorded : e_f;
  if ((r.startPosition() - start).norm() > 1e-12) return ::testing::AssertionFailure() << "does not start at start";
  if ((r.endPosition() - goal).norm() > 0.5) return ::testing::AssertionFailure() << "ends away from the goal";
  const double v_cap = std::max(sp.v_max, start_speed) * (1.0 + 1e-6);
  for (double t = 0.0;; t += 0.01) {
    const double tt = std::min(t, r.duration());
    const RouteSample s = r.sample(tt);
    if (world.collides(s.p, kVehicleRadius))
      return ::testing::AssertionFailure() << "collides at t = " << tt << " p = " << s.p.transpose();
    if (s.v.norm() > v_cap) return ::testing::AssertionFailure() << "speed " << s.v.norm() << " at t = " << tt;
    if ((s.a - e_f).norm() > sp.a_max * (1.0 + 1e-6))
      return ::testing::AssertionFailure() << "|a - e_f| = " << (s.a - e_f).norm() << " at t = " << tt;
    if ((s.a_cmd - (s.a - e_rec)).norm() > 1e-9) return ::testing::AssertionFailure() << "a_cmd != a - e_f";
    if (tt >= r.duration()) break;
  }
  return ::testing::AssertionSuccess();
}

/// Largest distance of the route's 10 ms samples from the straight segment a -> b.
double maxDeviation(const Route& r, const Vec3& a, const Vec3& b) {
  const Vec3 u = (b - a).normalized();
  double worst = 0.0;
  for (double t = 0.0; t <= r.duration(); t += 0.01) {
    const Vec3 d = r.sample(t).p - a;
    worst = std::max(worst, (d - d.dot(u) * u).norm());
  }
  return worst;
}

KinoState atRest(const Vec3& p) {
  KinoState s;
  s.p = p;
  return s;
}

struct FreeSpace {
  Aabb bounds{Vec3(-15, -4, 0), Vec3(15, 4, 4)};
  ObstacleWorld world{bounds};
  std::unique_ptr<TestMap> map = makeMap(world, bounds);
  Vec3 start{-12, 0, 2};
  Vec3 goal{12, 0, 2};
};

// ---------------------------------------------------------------------------------
// Hand-made maps

template <class Searcher>
void expectNearStraightRoute(const char* name) {
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  Searcher searcher(*fs.map, sp);
  const SearchResult r = searcher.search(atRest(fs.start), fs.goal);
  ASSERT_EQ(r.status, Status::kOk) << name << ": " << r.message;
  EXPECT_TRUE(routeIsValid(r.route, fs.world, fs.start, fs.goal, Vec3::Zero(), sp)) << name;
  const double straight = (fs.goal - fs.start).norm();
  EXPECT_LT(r.route.length(), 1.05 * straight) << name;
  EXPECT_LT(maxDeviation(r.route, fs.start, fs.goal), 0.5) << name;
  EXPECT_LT((r.route.endVelocity()).norm(), 1e-9) << name << ": arrives at rest";
}

TEST(KinoJss, FreeSpaceGivesANearStraightRoute) { expectNearStraightRoute<KinoJss<TestMap>>("KinoJss"); }
TEST(KinoRs, FreeSpaceGivesANearStraightRoute) { expectNearStraightRoute<KinoRs<TestMap>>("KinoRs"); }

/// A wall across x = 0 with one rectangular gap y in [2.0, 3.4], z in [1.2, 2.6].
struct WallWithGap {
  Aabb bounds{Vec3(-8, -6, 0), Vec3(8, 6, 4)};
  ObstacleWorld world{bounds};
  std::unique_ptr<TestMap> map;
  Vec3 start{-5, -3, 1.0};
  Vec3 goal{5, -3, 1.0};
  WallWithGap() {
    EXPECT_TRUE(world.addBox({Vec3(-0.2, -6, 0), Vec3(0.2, 2.0, 4)}));
    EXPECT_TRUE(world.addBox({Vec3(-0.2, 3.4, 0), Vec3(0.2, 6, 4)}));
    EXPECT_TRUE(world.addBox({Vec3(-0.2, 2.0, 0), Vec3(0.2, 3.4, 1.2)}));
    EXPECT_TRUE(world.addBox({Vec3(-0.2, 2.0, 2.6), Vec3(0.2, 3.4, 4)}));
    map = makeMap(world, bounds);
  }
};

template <class Searcher>
void expectRouteThroughTheGap(const char* name) {
  WallWithGap w;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  Searcher searcher(*w.map, sp);
  const SearchResult r = searcher.search(atRest(w.start), w.goal);
  ASSERT_EQ(r.status, Status::kOk) << name << ": " << r.message;
  EXPECT_TRUE(routeIsValid(r.route, w.world, w.start, w.goal, Vec3::Zero(), sp)) << name;
  // Where the route crosses the wall's mid plane, it is inside the gap shrunk by the
  // inflation.
  int crossings = 0;
  Vec3 prev = r.route.sample(0.0).p;
  for (double t = 0.001; t <= r.route.duration(); t += 0.001) {
    const Vec3 p = r.route.sample(t).p;
    if ((prev.x() < 0.0) != (p.x() < 0.0)) {
      ++crossings;
      EXPECT_GT(p.y(), 2.0 + kInflation - 1e-3) << name;
      EXPECT_LT(p.y(), 3.4 - kInflation + 1e-3) << name;
      EXPECT_GT(p.z(), 1.2 + kInflation - 1e-3) << name;
      EXPECT_LT(p.z(), 2.6 - kInflation + 1e-3) << name;
    }
    prev = p;
  }
  EXPECT_EQ(crossings, 1) << name;
}

TEST(KinoJss, WallWithOneGapRoutesThroughTheGap) { expectRouteThroughTheGap<KinoJss<TestMap>>("KinoJss"); }
TEST(KinoRs, WallWithOneGapRoutesThroughTheGap) { expectRouteThroughTheGap<KinoRs<TestMap>>("KinoRs"); }

/// The goal inside a closed hollow box.
struct EnclosedGoal {
  Aabb bounds{Vec3(-3, -3, 0), Vec3(3, 3, 2.5)};
  ObstacleWorld world{bounds};
  std::unique_ptr<TestMap> map;
  Vec3 start{-2, 0, 1.25};
  Vec3 goal{1.5, 0, 1.25};
  EnclosedGoal() {
    const Vec3 lo(0.5, -1.0, 0.25), hi(2.5, 1.0, 2.25);
    const double t = 0.3;
    EXPECT_TRUE(world.addBox({lo, Vec3(lo.x() + t, hi.y(), hi.z())}));
    EXPECT_TRUE(world.addBox({Vec3(hi.x() - t, lo.y(), lo.z()), hi}));
    EXPECT_TRUE(world.addBox({lo, Vec3(hi.x(), lo.y() + t, hi.z())}));
    EXPECT_TRUE(world.addBox({Vec3(lo.x(), hi.y() - t, lo.z()), hi}));
    EXPECT_TRUE(world.addBox({lo, Vec3(hi.x(), hi.y(), lo.z() + t)}));
    EXPECT_TRUE(world.addBox({Vec3(lo.x(), lo.y(), hi.z() - t), hi}));
    map = makeMap(world, bounds);
  }
};

TEST(KinoRs, EnclosedGoalGivesNoPathWithinTheWorkBound) {
  EnclosedGoal e;
  ASSERT_TRUE(e.map->isFree(e.goal, true));
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  sp.resolution = 0.3;  // a coarse closed set, so that the open set empties quickly
  KinoRs<TestMap> rs(*e.map, sp);
  const SearchResult r = rs.search(atRest(e.start), e.goal);
  EXPECT_EQ(r.status, Status::kNoPath) << r.message;
  EXPECT_GT(r.stats.expanded, 100u);
  EXPECT_TRUE(r.route.empty());
}

TEST(KinoJss, EnclosedGoalGivesNoPathWithinTheWorkBound) {
  EnclosedGoal e;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  // Unguided, the open set must empty by itself.
  sp.kino_jss.guide_cell_voxels = 0;
  sp.kino_jss.resolution = 0.3;
  KinoJss<TestMap> plain(*e.map, sp);
  const SearchResult r = plain.search(atRest(e.start), e.goal);
  EXPECT_EQ(r.status, Status::kNoPath) << r.message;
  // Guided from the start, the guide proves the goal cut off before any expansion.
  SearchParams guided;
  guided.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  guided.kino_jss.guide_after_expansions = 0;
  KinoJss<TestMap> js(*e.map, guided);
  const SearchResult g = js.search(atRest(e.start), e.goal);
  EXPECT_EQ(g.status, Status::kNoPath) << g.message;
  EXPECT_EQ(g.stats.expanded, 0u);
  // With the defaults the plain phase gives up after guide_after_expansions and the
  // guide then proves it.
  SearchParams defaults;
  defaults.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoJss<TestMap> dflt(*e.map, defaults);
  EXPECT_EQ(dflt.search(atRest(e.start), e.goal).status, Status::kNoPath);
}

template <class Searcher>
void expectQueryStatuses(const char* name) {
  WallWithGap w;
  Searcher searcher(*w.map, SearchParams{});
  const Vec3 in_wall(0.0, 0.0, 1.0), near_wall(-0.35, 0.0, 1.0);  // inside the inflation
  EXPECT_EQ(searcher.search(atRest(in_wall), w.goal).status, Status::kStartInCollision) << name;
  EXPECT_EQ(searcher.search(atRest(near_wall), w.goal).status, Status::kStartInCollision) << name;
  EXPECT_EQ(searcher.search(atRest(w.start), in_wall).status, Status::kGoalInCollision) << name;
  EXPECT_EQ(searcher.search(atRest(w.start), Vec3(20, 0, 1)).status, Status::kOutOfBounds) << name;
  EXPECT_EQ(searcher.search(atRest(Vec3(-5, -3, -1)), w.goal).status, Status::kOutOfBounds) << name;
  EXPECT_EQ(searcher.search(atRest(w.start), Vec3(5, std::nan(""), 1)).status, Status::kInvalidArgument) << name;
  KinoState fast_goal = atRest(w.goal);
  fast_goal.v = Vec3(4, 0, 0);
  SearchResult r;
  EXPECT_EQ(searcher.search(atRest(w.start), fast_goal, Vec3::Zero(), &r), Status::kInvalidArgument) << name;
  EXPECT_FALSE(r.message.empty());
  EXPECT_EQ(searcher.search(atRest(w.start), w.goal, Vec3(std::nan(""), 0, 0)).status, Status::kInvalidArgument);
}

TEST(KinoJss, StartOrGoalInAnObstacleOrOutsideTheMapGiveTheirStatus) {
  expectQueryStatuses<KinoJss<TestMap>>("KinoJss");
}
TEST(KinoRs, StartOrGoalInAnObstacleOrOutsideTheMapGiveTheirStatus) {
  expectQueryStatuses<KinoRs<TestMap>>("KinoRs");
}

TEST(KinoJss, AStartAtAnUnphysicalSpeedIsAnInvalidArgumentNotANoPath) {
  // Probe finding (issue 10): a start at 1e300 m/s used to report "the goal is not
  // connected"; the searchers name the real problem.
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoJss<TestMap> js(*fs.map, sp);
  KinoRs<TestMap> rs(*fs.map, sp);
  const KinoState start{fs.start, Vec3(1e300, 0, 0)};
  for (const SearchResult& r : {js.search(start, fs.goal), rs.search(start, fs.goal)}) {
    EXPECT_EQ(r.status, Status::kInvalidArgument);
    EXPECT_NE(r.message.find("start speed"), std::string::npos) << r.message;
  }
}

TEST(KinoJss, ConstructorsRejectInvalidParams) {
  FreeSpace fs;
  SearchParams bad;
  bad.a_max = -1.0;
  EXPECT_THROW(KinoJss<TestMap>(*fs.map, bad), std::invalid_argument);
  EXPECT_THROW(KinoRs<TestMap>(*fs.map, bad), std::invalid_argument);
  SearchParams noisy;
  noisy.kino_jss.disturbance_noise_sigma = 0.7;  // 3 sigma >= a_max
  EXPECT_THROW(KinoJss<TestMap>(*fs.map, noisy), std::invalid_argument);
}

template <class Searcher>
void expectOverSpeedStartAccepted(const char* name) {
  // Fast-Planner issue #184: replanning from above v_max must not fail.
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  Searcher searcher(*fs.map, sp);
  KinoState start = atRest(fs.start);
  start.v = Vec3(3.3, 0.0, 0.0);
  const SearchResult r = searcher.search(start, fs.goal);
  ASSERT_EQ(r.status, Status::kOk) << name << ": " << r.message;
  EXPECT_TRUE(routeIsValid(r.route, fs.world, fs.start, fs.goal, Vec3::Zero(), sp, 3.3)) << name;
  EXPECT_LE(r.route.maxSpeed(), 3.3 + 1e-9) << name;
  // The excess decays: after the first primitive the speed is back under v_max + 0.3.
  const double t1 = r.route.segments().front().duration;
  for (double t = t1; t <= r.route.duration(); t += 0.01) EXPECT_LE(r.route.sample(t).v.norm(), 3.3) << name;
}

TEST(KinoJss, AcceptsAStartAboveTheSpeedLimit) { expectOverSpeedStartAccepted<KinoJss<TestMap>>("KinoJss"); }
TEST(KinoRs, AcceptsAStartAboveTheSpeedLimit) { expectOverSpeedStartAccepted<KinoRs<TestMap>>("KinoRs"); }

TEST(KinoRs, InputGridIsFastPlannersFiveLevelsPerAxis) {
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoRs<TestMap> euclid(*fs.map, sp);
  ASSERT_EQ(euclid.inputs().size(), 125u);
  double max_norm = 0.0;
  for (const Vec3& u : euclid.inputs()) max_norm = std::max(max_norm, u.norm());
  EXPECT_NEAR(max_norm, sp.a_max, 1e-12);
  // The corner input keeps its direction.
  EXPECT_LT((euclid.inputs().back().normalized() - Vec3::Ones().normalized()).norm(), 1e-12);
  sp.kino_rs.limit_norm = LimitNorm::kPerAxis;
  KinoRs<TestMap> literal(*fs.map, sp);
  EXPECT_EQ(literal.inputs().front(), Vec3(-2, -2, -2));
  EXPECT_EQ(literal.inputs()[62], Vec3(0, 0, 0));  // the middle of the grid
  EXPECT_EQ(literal.inputs()[1], Vec3(-2, -2, -1));
}

/// KinoRsParams::primitive_samples on an obstacle-free map: no collision check can
/// reject a primitive whose end is in the window, so Fast-Planner's 5 samples and the
/// dense check give the identical search and route; only the map queries differ.
TEST(KinoRs, PrimitiveSamplesChangeOnlyTheCollisionWorkInFreeSpace) {
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  const SearchResult dense = KinoRs<TestMap>(*fs.map, sp).search(atRest(fs.start), fs.goal);
  sp.kino_rs.primitive_samples = 5;
  const SearchResult five = KinoRs<TestMap>(*fs.map, sp).search(atRest(fs.start), fs.goal);
  ASSERT_EQ(dense.status, Status::kOk) << dense.message;
  ASSERT_EQ(five.status, Status::kOk) << five.message;
  EXPECT_EQ(five.stats.expanded, dense.stats.expanded);
  EXPECT_EQ(five.stats.opened, dense.stats.opened);
  ASSERT_EQ(five.route.size(), dense.route.size());
  EXPECT_EQ(five.route.controlCost(), dense.route.controlCost());
  EXPECT_LT(five.stats.collision_checks, dense.stats.collision_checks);
}

/// A wall one voxel thick (0.1 m, no inflation) closing the whole window between start
/// and goal. The dense check (half a voxel apart) never steps over it, so no route
/// exists; Fast-Planner's 5 samples per 0.6 s primitive are up to 0.36 m apart, so its
/// search jumps the wall and returns kOk with a route through an occupied voxel: the
/// reason the dense check stays the default.
TEST(KinoRs, FiveSamplesPerPrimitiveStepOverAThinWallTheDenseCheckCatches) {
  const Aabb window{Vec3(-4, -3, 0), Vec3(4, 3, 3)};
  const ObstacleWorld empty(window);
  testing::WorldGridMap map(empty, window, kResolution, 0.0);
  for (double y = -2.95; y < 3.0; y += kResolution)
    for (double z = 0.05; z < 3.0; z += kResolution) map.setOccupied(Vec3(0.05, y, z));
  const Vec3 start(-2, 0, 1.5), goal(2, 0, 1.5);
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work only
  sp.max_expansions = 2000;
  const SearchResult dense = KinoRs<testing::WorldGridMap>(map, sp).search(atRest(start), goal);
  EXPECT_NE(dense.status, Status::kOk) << dense.message;
  sp.kino_rs.primitive_samples = 5;
  const SearchResult five = KinoRs<testing::WorldGridMap>(map, sp).search(atRest(start), goal);
  ASSERT_EQ(five.status, Status::kOk) << five.message;
  EXPECT_LT((five.route.endPosition() - goal).norm(), 1e-6);
  // The route crosses the wall: some point of it, sampled 1 mm apart, is occupied.
  bool hits = false;
  for (double t = 0.0; t <= five.route.duration() && !hits; t += 1e-3) hits = !map.isFree(five.route.sample(t).p, true);
  EXPECT_TRUE(hits);
}

TEST(KinoRs, RejectsAPrimitiveSampleCountOutsideItsRange) {
  for (const int n : {-1, 1001}) {
    SearchParams sp;
    sp.kino_rs.primitive_samples = n;
    const Check c = sp.validate();
    ASSERT_FALSE(c) << n;
    EXPECT_EQ(c.status(), Status::kInvalidArgument);
    EXPECT_NE(c.message().find("primitive_samples"), std::string::npos) << c.message();
    FreeSpace fs;
    EXPECT_THROW(KinoRs<TestMap>(*fs.map, sp), std::invalid_argument);
  }
  for (const int n : {0, 1, 5, 1000}) {
    SearchParams sp;
    sp.kino_rs.primitive_samples = n;
    EXPECT_TRUE(sp.validate()) << n;
  }
}

// ---------------------------------------------------------------------------------
// Random forests

/// A 24 x 24 x 5 m forest with the density of the paper's 249-obstacle map, its
/// query's endpoints kept clear, and the map of it.
struct ForestCase {
  std::unique_ptr<ObstacleWorld> world;
  std::unique_ptr<TestMap> map;
  Vec3 start, goal;
  bool solvable{false};
};

std::vector<ForestCase> forestCases() {
  std::vector<ForestCase> cases;
  Rng rng(2024);
  for (int k = 0; k < 4; ++k) {
    ForestCase c;
    do {
      c.start = rng.uniformVec3(Vec3(-11, -11, 1), Vec3(11, 11, 4));
      c.goal = rng.uniformVec3(Vec3(-11, -11, 1), Vec3(11, 11, 4));
    } while ((c.start - c.goal).norm() < 18.0);
    ForestParams fp;
    fp.size = Vec3(24, 24, 5);
    fp.num_obstacles = 90;
    fp.seed = 300 + k;
    fp.clear_zones = {c.start, c.goal};
    c.world = std::make_unique<ObstacleWorld>(makeRandomForest(fp).value());
    c.map = makeMap(*c.world, Aabb{Vec3(-12, -12, -0.5), Vec3(12, 12, 5)});
    GridAstarParams gp;
    gp.heuristic_weight = 2.0;
    c.solvable = GridAstar<TestMap>(*c.map, gp).search(c.start, c.goal).ok();
    cases.push_back(std::move(c));
  }
  return cases;
}

const std::vector<ForestCase>& forests() {
  static const std::vector<ForestCase> cases = forestCases();
  return cases;
}

TEST(KinoJss, EveryForestRouteIsCollisionFreeAndWithinTheLimits) {
  int solved = 0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    SearchParams sp;
    sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
    KinoJss<TestMap> js(*c.map, sp);
    const SearchResult r = js.search(atRest(c.start), c.goal);
    ASSERT_EQ(r.status, Status::kOk) << r.message;  // every solvable query
    EXPECT_TRUE(routeIsValid(r.route, *c.world, c.start, c.goal, Vec3::Zero(), sp));
    ++solved;
  }
  EXPECT_GE(solved, 3);
}

// The closed loop's Kino-JSS (PipelineOptions::search) runs with lambda_heu = 1, the
// default 5 being Fast-Planner's weight for search speed: the weighted heuristic trades
// route cost for expansions, and the flights pay for it in time. Over the forest
// queries, from rest and from a moving start, the unweighted search must give routes
// that are cheaper in the search's own cost (integral of |a|^2 plus w_time T) and
// shorter in time, and every route must stay valid.
TEST(KinoJss, AnUnweightedHeuristicGivesCheaperAndQuickerForestRoutes) {
  double cost[2] = {0.0, 0.0}, duration[2] = {0.0, 0.0};
  std::size_t expanded[2] = {0, 0};
  int queries = 0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    for (const double speed : {0.0, 2.0}) {
      KinoState s = atRest(c.start);
      s.v = speed * (c.goal - c.start).normalized();
      const double lambdas[2] = {1.0, 5.0};
      SearchResult r[2];
      for (int k = 0; k < 2; ++k) {
        SearchParams sp;
        sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
        sp.kino_jss.lambda_heu = lambdas[k];
        KinoJss<TestMap> js(*c.map, sp);
        r[k] = js.search(s, c.goal);
        ASSERT_EQ(r[k].status, Status::kOk) << "lambda " << lambdas[k] << ": " << r[k].message;
        EXPECT_TRUE(routeIsValid(r[k].route, *c.world, c.start, c.goal, Vec3::Zero(), sp, speed));
        cost[k] += r[k].route.controlCost() + sp.kino_jss.w_time * r[k].route.duration();
        duration[k] += r[k].route.duration();
        expanded[k] += r[k].stats.expanded;
      }
      ++queries;
    }
  }
  ASSERT_GE(queries, 6);
  EXPECT_LT(cost[0], 0.95 * cost[1]) << "expansions " << expanded[0] << " vs " << expanded[1];
  EXPECT_LT(duration[0], 0.95 * duration[1]) << "expansions " << expanded[0] << " vs " << expanded[1];
  std::cout << "[ lambda 1 vs 5 ] " << queries << " queries: cost " << cost[0] << " vs " << cost[1] << ", duration "
            << duration[0] << " vs " << duration[1] << " s, expansions " << expanded[0] << " vs " << expanded[1] << "\n";
}

TEST(KinoRs, EveryForestRouteIsCollisionFreeAndWithinTheLimits) {
  int solved = 0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    SearchParams sp;
    sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
    KinoRs<TestMap> rs(*c.map, sp);
    const SearchResult r = rs.search(atRest(c.start), c.goal);
    if (r.status != Status::kOk) continue;  // the baseline may fail; its routes must not be wrong
    EXPECT_TRUE(routeIsValid(r.route, *c.world, c.start, c.goal, Vec3::Zero(), sp));
    ++solved;
  }
  EXPECT_GE(solved, 1);
}

template <class Searcher>
void expectSameSeedSameRoute(const char* name) {
  const ForestCase& c = forests().front();
  SearchParams sp;
  sp.time_budget = 0.0;  // unlimited: timing must not decide the route
  Searcher a(*c.map, sp), b(*c.map, sp);
  const SearchResult first = a.search(atRest(c.start), c.goal);
  const SearchResult again = a.search(atRest(c.start), c.goal);  // reused workspace
  const SearchResult other = b.search(atRest(c.start), c.goal);  // fresh searcher
  ASSERT_EQ(first.status, Status::kOk) << name;
  for (const SearchResult* r : {&again, &other}) {
    ASSERT_EQ(r->status, first.status) << name;
    ASSERT_EQ(r->route.size(), first.route.size()) << name;
    for (std::size_t i = 0; i < first.route.size(); ++i) {
      const RouteSegment &x = first.route.segments()[i], &y = r->route.segments()[i];
      EXPECT_EQ(x.p0, y.p0);
      EXPECT_EQ(x.v0, y.v0);
      EXPECT_EQ(x.a0, y.a0);
      EXPECT_EQ(x.jerk, y.jerk);
      EXPECT_EQ(x.duration, y.duration);
    }
    EXPECT_EQ(r->stats.expanded, first.stats.expanded);
  }
}

TEST(KinoJss, SameSeedGivesTheIdenticalRoute) { expectSameSeedSameRoute<KinoJss<TestMap>>("KinoJss"); }
TEST(KinoRs, SameSeedGivesTheIdenticalRoute) { expectSameSeedSameRoute<KinoRs<TestMap>>("KinoRs"); }

// The noise cache only replays the stream's draws: routes and work must not depend on
// its size. Reference: a fresh searcher per query whose cache holds every draw of these
// searches (2^24), so it never runs the generator past the cache or resumes it. The
// others reuse one searcher over all queries (an earlier search leaves the generator
// ahead of a later one's position) with caches of 0 and 7 draws (the generator resumed
// from its saved state at every restart, within and between searches) and 1000.
TEST(KinoJss, TheNoiseCacheSizeChangesNoRouteOverRepeatedSearches) {
  SearchParams sp;
  sp.time_budget = 0.0;
  sp.max_expansions = 20000;
  std::vector<std::unique_ptr<KinoJss<TestMap>>> reused;
  for (const std::size_t cache : {std::size_t{0}, std::size_t{7}, std::size_t{1000}}) {
    SearchParams p = sp;
    p.kino_jss.noise_cache_draws = cache;
    reused.push_back(std::make_unique<KinoJss<TestMap>>(*forests().front().map, p));
  }
  int restarts = 0;
  const std::vector<int> order{0, 1, 2, 3, 0, 2};  // the first query again after the others
  for (const int k : order) {
    const ForestCase& c = forests()[k];
    SearchParams p = sp;
    p.kino_jss.noise_cache_draws = std::size_t{1} << 24;
    KinoJss<TestMap> reference(*c.map, p);
    const SearchResult want = reference.search(atRest(c.start), c.goal);
    restarts += static_cast<int>(want.stats.restarts);
    for (auto& js : reused) {
      js->setMap(*c.map);
      const SearchResult got = js->search(atRest(c.start), c.goal);
      const std::size_t cache = js->params().kino_jss.noise_cache_draws;
      ASSERT_EQ(got.status, want.status) << "forest " << k << ", cache " << cache;
      ASSERT_EQ(got.stats.expanded, want.stats.expanded) << "forest " << k << ", cache " << cache;
      ASSERT_EQ(got.route.size(), want.route.size()) << "forest " << k << ", cache " << cache;
      for (std::size_t i = 0; i < want.route.size(); ++i) {
        const RouteSegment &x = want.route.segments()[i], &y = got.route.segments()[i];
        ASSERT_EQ(x.a0, y.a0) << "forest " << k << ", cache " << cache << ", segment " << i;
        ASSERT_EQ(x.duration, y.duration) << "forest " << k << ", cache " << cache << ", segment " << i;
      }
    }
  }
  EXPECT_GE(restarts, 1);  // a restart within a search rewinds the stream too: exercised
}

TEST(KinoJss, RejectsANoiseCacheLargerThanItsRange) {
  SearchParams sp;
  sp.kino_jss.noise_cache_draws = (std::size_t{1} << 24) + 1;
  EXPECT_FALSE(sp.validate());
  sp.kino_jss.noise_cache_draws = 0;
  EXPECT_TRUE(sp.validate());
}

TEST(KinoJss, DifferentNoiseSeedsGiveDifferentButValidRoutes) {
  const ForestCase& c = forests().front();
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoJss<TestMap> a(*c.map, sp);
  sp.kino_jss.seed = 99;
  KinoJss<TestMap> b(*c.map, sp);
  const SearchResult ra = a.search(atRest(c.start), c.goal), rb = b.search(atRest(c.start), c.goal);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_NE(ra.route.segments().front().a0, rb.route.segments().front().a0);
  EXPECT_TRUE(routeIsValid(rb.route, *c.world, c.start, c.goal, Vec3::Zero(), sp));
}

TEST(KinoJss, TinyBudgetGivesTimeoutWithAPartialRouteFromTheStart) {
  const ForestCase& c = forests().front();
  SearchParams sp;
  sp.time_budget = 1e-7;
  KinoJss<TestMap> js(*c.map, sp);
  KinoRs<TestMap> rs(*c.map, sp);
  for (const SearchResult& r : {js.search(atRest(c.start), c.goal), rs.search(atRest(c.start), c.goal)}) {
    EXPECT_EQ(r.status, Status::kTimeout) << r.message;
    EXPECT_EQ(r.route.startPosition(), c.start);
    EXPECT_FALSE(r.message.empty());
  }
}

TEST(KinoJss, ExhaustedNodePoolGivesMaxIterationsWithAPartialRoute) {
  const ForestCase& c = forests().front();
  SearchParams sp;
  sp.max_nodes = 40;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  sp.kino_jss.guide_cell_voxels = 0;
  KinoJss<TestMap> js(*c.map, sp);
  KinoRs<TestMap> rs(*c.map, sp);
  for (const SearchResult& r : {js.search(atRest(c.start), c.goal), rs.search(atRest(c.start), c.goal)}) {
    EXPECT_EQ(r.status, Status::kMaxIterations) << r.message;
    EXPECT_LE(r.stats.nodes_used, 40u);
    EXPECT_EQ(r.route.startPosition(), c.start);
  }
}

/// The work bound, against the unbounded search as the reference: a cap of exactly the
/// expansions the unbounded search needed changes nothing; one fewer stops it with
/// kMaxIterations after exactly that many expansions, with a partial route from the
/// start that ends no farther from the goal than the start.
template <class Searcher>
void expectMaxExpansionsIsAnExactWorkBound(const char* name) {
  const ForestCase& c = forests().front();
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work only
  const SearchResult free_run = Searcher(*c.map, sp).search(atRest(c.start), c.goal);
  ASSERT_EQ(free_run.status, Status::kOk) << name << ": " << free_run.message;
  const std::size_t e = free_run.stats.expanded;
  ASSERT_GE(e, 2u) << name;

  sp.max_expansions = e;
  const SearchResult at_cap = Searcher(*c.map, sp).search(atRest(c.start), c.goal);
  ASSERT_EQ(at_cap.status, Status::kOk) << name << ": " << at_cap.message;
  EXPECT_EQ(at_cap.stats.expanded, e) << name;
  ASSERT_EQ(at_cap.route.size(), free_run.route.size()) << name;
  EXPECT_EQ(at_cap.route.controlCost(), free_run.route.controlCost()) << name;

  for (const std::size_t cap : {e - 1, std::size_t{1}}) {
    sp.max_expansions = cap;
    const SearchResult r = Searcher(*c.map, sp).search(atRest(c.start), c.goal);
    EXPECT_EQ(r.status, Status::kMaxIterations) << name << " cap " << cap;
    EXPECT_EQ(r.stats.expanded, cap) << name;
    EXPECT_NE(r.message.find("max_expansions"), std::string::npos) << r.message;
    EXPECT_EQ(r.route.startPosition(), c.start) << name;
    EXPECT_LE((r.route.endPosition() - c.goal).norm(), (c.start - c.goal).norm() + 1e-12) << name;
  }
}

TEST(KinoJss, MaxExpansionsIsAnExactWorkBoundWithAPartialRoute) {
  expectMaxExpansionsIsAnExactWorkBound<KinoJss<TestMap>>("KinoJss");
}
TEST(KinoRs, MaxExpansionsIsAnExactWorkBoundWithAPartialRoute) {
  expectMaxExpansionsIsAnExactWorkBound<KinoRs<TestMap>>("KinoRs");
}

TEST(KinoJss, RunsOnAnyMapOfferingTheThreeConceptMembers) {
  // testing::WorldGridMap has isFree, resolution and inWindow only (no window(), no
  // voxel-index query): the guide probes the window and queries voxel centres.
  static_assert(IsSearchMap<testing::WorldGridMap>::value, "the adapter meets the concept");
  static_assert(!detail::HasWindow<testing::WorldGridMap>::value && !detail::HasVoxelQuery<testing::WorldGridMap>::value,
                "the adapter has nothing more");
  static_assert(detail::HasWindow<VoxelMap>::value && detail::HasVoxelQuery<VoxelMap>::value, "VoxelMap has both");
  const ForestCase& c = forests().front();
  testing::WorldGridMap grid(*c.world, Aabb{Vec3(-12, -12, -0.5), Vec3(12, 12, 5)}, kResolution, kInflation);
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  sp.kino_jss.guide_after_expansions = 0;  // exercise the guide on this map too
  KinoJss<testing::WorldGridMap> js(grid, sp);
  const SearchResult r = js.search(atRest(c.start), c.goal);
  ASSERT_EQ(r.status, Status::kOk) << r.message;
  EXPECT_GT(r.stats.guide_cells, 0u);
  EXPECT_TRUE(routeIsValid(r.route, *c.world, c.start, c.goal, Vec3::Zero(), sp));
  KinoRs<testing::WorldGridMap> rs(grid, sp);
  const SearchResult b = rs.search(atRest(c.start), c.goal);
  if (b.ok()) {
    EXPECT_TRUE(routeIsValid(b.route, *c.world, c.start, c.goal, Vec3::Zero(), sp));
  }
}

TEST(KinoJss, AnEmptiedOpenSetEscalatesInsteadOfGivingUp) {
  // Table I, 249 obstacles, map 4, query 0 (seed 1): the plain search empties its open
  // set after a few dozen expansions (its start lies in a tight pocket, and the coarse
  // closed set and the position-voxel dominance discard the states that get out).
  // That is no proof: the escalation finds the route.
  const std::uint64_t seed = bench::mapSeed(1, 249, 4);
  const bench::Query q = bench::makeQueries(seed, 20)[0];
  const ObstacleWorld world = bench::makeForest(seed, 249, q);
  const auto map = bench::makeMap();
  bench::loadMap(world, map.get());
  ASSERT_TRUE(GridAstar<VoxelMap>(*map).search(q.start, q.goal).ok());  // solvable
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoJss<VoxelMap> js(*map, sp);
  const SearchResult r = js.search(atRest(q.start), q.goal);
  ASSERT_EQ(r.status, Status::kOk) << r.message;
  EXPECT_GE(r.stats.restarts, 1u);
  EXPECT_TRUE(routeIsValid(r.route, world, q.start, q.goal, Vec3::Zero(), sp));
  // Without the escalation (no guide, no finer closed set, no escape motions) the same
  // search gives up.
  SearchParams plain = sp;
  plain.kino_jss.guide_cell_voxels = 0;
  plain.kino_jss.escape_motions = false;
  plain.kino_jss.resolution = 0.0;  // stage 2's resolution would equal stage 0's
  plain.resolution = 0.2;
  KinoJss<VoxelMap> given_up(*map, plain);
  const SearchResult p = given_up.search(atRest(q.start), q.goal);
  EXPECT_EQ(p.status, Status::kNoPath) << "the scenario no longer exercises the escalation";
  EXPECT_LT(p.stats.expanded, 500u);
  // The escape stage alone (no guide, one resolution) finds it.
  plain.kino_jss.escape_motions = true;
  KinoJss<VoxelMap> escaped(*map, plain);
  const SearchResult e = escaped.search(atRest(q.start), q.goal);
  ASSERT_EQ(e.status, Status::kOk) << e.message;
  EXPECT_GE(e.stats.restarts, 1u);
  EXPECT_TRUE(routeIsValid(e.route, world, q.start, q.goal, Vec3::Zero(), plain));
}

TEST(KinoJss, ReplansFromMovingStatesAtLeastAsOftenAsTheBaseline) {
  // Replanning starts from the vehicle's current motion, not from rest: states sampled
  // along a route through each forest (moving at up to v_max, often towards an
  // obstacle), and the same positions with the velocity turned by 90 degrees.
  int js_ok = 0, rs_ok = 0, literal_ok = 0, queries = 0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    SearchParams sp;
    sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
    KinoJss<TestMap> js(*c.map, sp);
    KinoRs<TestMap> rs(*c.map, sp);
    SearchParams lp = sp;
    lp.kino_jss.escape_motions = false;
    KinoJss<TestMap> literal(*c.map, lp);
    const SearchResult first = js.search(atRest(c.start), c.goal);
    ASSERT_TRUE(first.ok()) << first.message;
    for (double t = 1.0; t < first.route.duration() - 2.0; t += 1.5) {
      for (int turn = 0; turn < 2; ++turn) {
        const RouteSample s = first.route.sample(t);
        KinoState from;
        from.p = s.p;
        from.v = turn == 0 ? s.v : Vec3(-s.v.y(), s.v.x(), 0.0);
        ++queries;
        const SearchResult a = js.search(from, c.goal);
        const SearchResult b = rs.search(from, c.goal);
        if (a.ok()) {
          ++js_ok;
          EXPECT_TRUE(routeIsValid(a.route, *c.world, from.p, c.goal, Vec3::Zero(), sp, from.v.norm()));
        } else {
          EXPECT_FALSE(b.ok()) << "KinoRs solves it";
          std::cout << "  KinoJss fails from p = " << from.p.transpose() << " v = " << from.v.transpose() << ": "
                    << a.message << " (KinoRs " << (b.ok() ? "ok" : "fails") << ")\n";
        }
        if (b.ok()) ++rs_ok;
        if (literal.search(from, c.goal).ok()) ++literal_ok;
      }
    }
  }
  std::cout << "[ report ] moving starts: KinoJss " << js_ok << " / " << queries << ", KinoRs " << rs_ok << " / "
            << queries << ", KinoJss without escape motions " << literal_ok << " / " << queries << "\n";
  // Some turned states are inevitable collisions (2.5 m/s towards a trunk 1 m away
  // cannot stop at 2 m/s^2); none of them may be one the baseline solves.
  EXPECT_GE(queries, 12);
  EXPECT_GE(js_ok, rs_ok);
  EXPECT_GE(js_ok, queries * 3 / 4);
}

// ---------------------------------------------------------------------------------
// Disturbance

TEST(KinoJss, ConstantDisturbanceKeepsCommandedAccelerationWithinTheLimit) {
  const Vec3 e_f(0.0, 1.0, 0.0);
  int checked = 0;
  double rs_worst = 0.0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    SearchParams sp;
    sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
    KinoJss<TestMap> js(*c.map, sp);
    const SearchResult r = js.search(atRest(c.start), c.goal, e_f);
    ASSERT_EQ(r.status, Status::kOk) << r.message;
    EXPECT_TRUE(routeIsValid(r.route, *c.world, c.start, c.goal, e_f, sp));
    EXPECT_LE(r.route.maxCommandedAcceleration(), sp.a_max * (1 + 1e-9));
    ++checked;
    // The disturbance-blind baseline: its kinematic |a| respects a_max, its commanded
    // |a - e_f| is allowed not to. Reported, not asserted.
    KinoRs<TestMap> rs(*c.map, sp);
    const SearchResult b = rs.search(atRest(c.start), c.goal, e_f);
    if (b.ok()) {
      EXPECT_TRUE(routeIsValid(b.route, *c.world, c.start, c.goal, Vec3::Zero(), sp, 0.0, &e_f));
      rs_worst = std::max(rs_worst, b.route.maxCommandedAcceleration());
    }
  }
  EXPECT_GE(checked, 3);
  std::cout << "[ report ] KinoRs under e_f = (0, 1, 0): max |a - e_f| = " << rs_worst << " m/s^2 (a_max = 2)\n";
  ::testing::Test::RecordProperty("kino_rs_max_commanded_acceleration", std::to_string(rs_worst));
}

TEST(KinoRs, DisturbanceAwareSearchKeepsTheCommandedAccelerationWithinTheLimit) {
  // Wu et al.'s external-force-aware search (KinoRsParams::disturbance_aware): the input
  // grid is the commanded acceleration, so |a - e_f| <= a_max holds on every route,
  // the shot included; with e_f = 0 it is the Fast-Planner search exactly.
  const Vec3 e_f(0.0, 2.0, 0.0);
  int checked = 0;
  for (const ForestCase& c : forests()) {
    if (!c.solvable) continue;
    SearchParams sp;
    sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
    sp.a_max = 4.0;        // 2 m/s^2 of manoeuvre on top of cancelling the wind
    sp.kino_rs.disturbance_aware = true;
    KinoRs<TestMap> rs(*c.map, sp);
    const SearchResult r = rs.search(atRest(c.start), c.goal, e_f);
    ASSERT_EQ(r.status, Status::kOk) << r.message;
    EXPECT_TRUE(routeIsValid(r.route, *c.world, c.start, c.goal, e_f, sp));
    EXPECT_LE(r.route.maxCommandedAcceleration(), sp.a_max * (1 + 1e-9));
    // No wind: identical to the disturbance-blind search.
    SearchParams blind = sp;
    blind.kino_rs.disturbance_aware = false;
    const SearchResult a = rs.search(atRest(c.start), c.goal);
    const SearchResult b = KinoRs<TestMap>(*c.map, blind).search(atRest(c.start), c.goal);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a.route.duration(), b.route.duration());
    EXPECT_EQ(a.route.endPosition(), b.route.endPosition());
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST(KinoJss, CompensatesAConstantCrossWindInFreeSpace) {
  // The goal straight ahead along x, a disturbance along y: the route stays on the
  // line while the commanded acceleration cancels the disturbance.
  FreeSpace fs;
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work (max_nodes), never by the clock
  KinoJss<TestMap> js(*fs.map, sp);
  const Vec3 e_f(0.0, 1.5, 0.0);
  const SearchResult r = js.search(atRest(fs.start), fs.goal, e_f);
  ASSERT_EQ(r.status, Status::kOk) << r.message;
  EXPECT_TRUE(routeIsValid(r.route, fs.world, fs.start, fs.goal, e_f, sp));
  EXPECT_LT(maxDeviation(r.route, fs.start, fs.goal), 0.5);
  double mean_cmd_y = 0.0;
  for (const RouteSegment& s : r.route.segments()) mean_cmd_y += s.a_cmd0.y() * s.duration;
  mean_cmd_y /= r.route.duration();
  EXPECT_NEAR(mean_cmd_y, -1.5, 0.3);
}

}  // namespace

// Every member of the templates compiles (STYLE.md rule 6), for VoxelMap and for a map
// offering nothing but the three members of IsSearchMap.
template class KinoJss<VoxelMap>;
template class KinoRs<VoxelMap>;
template class KinoJss<testing::WorldGridMap>;
template class KinoRs<testing::WorldGridMap>;

}  // namespace kinojgm
