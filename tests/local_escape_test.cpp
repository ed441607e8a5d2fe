// Tests of local/escape.hpp (the way out for a vehicle inside a planning margin) and
// local/unknown_clearance.hpp (safe routes keep a radius from unknown space), against
// the ground-truth world (ObstacleWorld::distance) as the independent reference.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "kinojgm/local/altitude_band.hpp"
#include "kinojgm/local/escape.hpp"
#include "kinojgm/search/grid_astar.hpp"
#include "kinojgm/local/unknown_clearance.hpp"
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {
namespace {

/// A 0.5 m trunk at the origin, loaded into a known map with the demo's main inflation.
struct Trunk {
  ObstacleWorld world{Aabb{Vec3(-10, -10, -1), Vec3(10, 10, 5)}};
  VoxelMap map{params()};
  static VoxelMapParams params() {
    VoxelMapParams p;
    p.window_size = Vec3(8, 8, 5);
    p.inflation = 0.45;
    return p;
  }
  Trunk() {
    EXPECT_TRUE(world.addCylinder(Cylinder{Vec2(0, 0), 0.5, -1.0, 5.0}));
    EXPECT_TRUE(map.recenter(Vec3::Zero()));
    map.loadWorld(world);
  }
};

/// Samples of a route every 10 ms.
template <class F>
void forEachSample(const Route& r, F&& f) {
  for (double t = 0.0; t <= r.duration() + 1e-9; t += 0.01) f(r.sample(t));
}

TEST(Escape, FromInsideTheMarginReachesAFreeVoxelWithoutApproachingTheObstacle) {
  Trunk s;
  const Vec3 p(0.82, 0.1, 1.5);  // 0.32 m from the bark: inside the 0.45 m margin
  ASSERT_FALSE(s.map.isFree(p, false));
  const double c0 = s.world.distance(p);
  EscapeOptions o;
  const Vec3 wind(0.0, 2.0, 0.0);
  o.a_max = 2.0 + wind.norm();  // as the demo: the paper's 2 m/s^2 on top of cancelling the wind
  const EscapeResult e = planEscape(s.map, KinoState{p, Vec3::Zero()}, wind, o);
  ASSERT_EQ(e.status, Status::kOk) << e.message;
  EXPECT_TRUE(s.map.isFree(e.route.endPosition(), false)) << "ends in a voxel free at the main inflation";
  EXPECT_LT(e.route.endVelocity().norm(), 1e-9) << "ends at rest";
  EXPECT_LE(e.route.maxCommandedAcceleration(), o.a_max + 1e-9);
  EXPECT_LE(e.route.maxSpeed(), o.v_max + 1e-9);
  double closest = 1e9;
  forEachSample(e.route, [&](const RouteSample& q) { closest = std::min(closest, s.world.distance(q.p)); });
  // The map's voxel cubes lie within a voxel diagonal of the true surface.
  EXPECT_GE(closest, std::min(c0, o.min_clearance) - o.clearance_slack - std::sqrt(3.0) * 0.1);
  EXPECT_GT(s.world.distance(e.route.endPosition()), c0) << "moves away from the trunk";
}

TEST(Escape, UnknownSpaceCountsAsAnObstacleSoTheEscapeDoesNotBackIntoWhatWasNeverSeen) {
  // Table II seed 48 [-1,2,0], reduced: inside a trunk's margin, the way out that the
  // seen obstacles suggest leads towards space the camera never observed. Here the
  // voxels from x = 1.2 m on are unknown (a slab, as behind a camera looking along -x).
  Trunk s;
  const Vec3 p(0.82, 0.1, 1.5);  // inside the 0.45 m margin, 0.38 m from the slab's face
  ASSERT_FALSE(s.map.isFree(p, false));
  auto slabDistance = [&](const Vec3& q) { return std::max(1.2 - q.x(), 0.0); };
  EscapeOptions o;
  const EscapeResult seen_only = planEscape(s.map, KinoState{p, Vec3::Zero()}, Vec3::Zero(), o);
  ASSERT_EQ(seen_only.status, Status::kOk) << seen_only.message;
  for (int z = 0; z < 50; ++z)
    for (int y = -40; y < 40; ++y)
      for (int x = 12; x < 40; ++x) {
        const Vec3i idx(x, y, z - 25);
        if (!s.map.inWindow(idx)) continue;
        ASSERT_TRUE(s.map.setState(idx, CellState::kUnknown));
      }
  ASSERT_EQ(s.map.state(Vec3(1.25, 0.1, 1.5)), CellState::kUnknown);
  ASSERT_EQ(s.map.state(Vec3(1.15, 0.1, 1.5)), CellState::kFree);

  const EscapeResult e = planEscape(s.map, KinoState{p, Vec3::Zero()}, Vec3::Zero(), o);
  ASSERT_EQ(e.status, Status::kOk) << e.message;
  EXPECT_LE(e.start_clearance, slabDistance(p) + 1e-9);
  const double bound = std::min(e.start_clearance, o.min_clearance) - o.clearance_slack;
  double closest = 1e9, seen_only_closest = 1e9, bark = 1e9;
  forEachSample(e.route, [&](const RouteSample& q) {
    closest = std::min(closest, slabDistance(q.p));
    bark = std::min(bark, s.world.distance(q.p));
  });
  forEachSample(seen_only.route, [&](const RouteSample& q) { seen_only_closest = std::min(seen_only_closest, slabDistance(q.p)); });
  EXPECT_LT(seen_only_closest, bound) << "by the seen obstacles alone, the way out runs into the unknown slab";
  EXPECT_GE(closest, bound - 1e-9) << "unknown space keeps the escape's clearance bound as obstacles do";
  EXPECT_TRUE(s.map.isFree(e.route.endPosition(), false));
  EXPECT_GT(bark, 0.25) << "nor does it run into the trunk";
}

TEST(Escape, TheGroundCountsAsAnObstacleSoASinkingVehicleStopsAboveIt) {
  Trunk s;  // the map holds no floor: the camera rarely sees it
  const Vec3 p(2.5, 0.0, 0.6);
  const Vec3 v(0.0, 0.0, -1.2);  // sinking
  EscapeOptions o;
  o.a_max = 4.25;
  o.floor_z = 0.0;
  const EscapeResult e = planEscape(s.map, KinoState{p, v}, Vec3::Zero(), o);
  ASSERT_EQ(e.status, Status::kOk) << e.message;
  EXPECT_NEAR(e.start_clearance, 0.6, 1e-9) << "the ground is the nearest obstacle";
  double lowest = 1e9;
  forEachSample(e.route, [&](const RouteSample& q) { lowest = std::min(lowest, q.p.z()); });
  EXPECT_GE(lowest, std::min(0.6, o.min_clearance) - o.clearance_slack - 1e-9);
  // Too low to stop in time: a best effort, flagged, that keeps the most height.
  const EscapeResult low = planEscape(s.map, KinoState{Vec3(2.5, 0.0, 0.2), Vec3(0.0, 0.0, -2.0)}, Vec3::Zero(), o);
  ASSERT_FALSE(low.route.empty()) << low.message;
  EXPECT_EQ(low.status, Status::kInfeasible);
  double low_lowest = 1e9;
  forEachSample(low.route, [&](const RouteSample& q) { low_lowest = std::min(low_lowest, q.p.z()); });
  // The straight brake at a_max is the best possible: 2^2 / (2 a_max) of sinking.
  EXPECT_NEAR(low_lowest, 0.2 - 4.0 / (2.0 * o.a_max), 0.02);
  o.floor_z = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(planEscape(s.map, KinoState{p, v}, Vec3::Zero(), o).status, Status::kInvalidArgument);
}

TEST(Escape, MovingTowardsTheObstacleBrakesFirstAndEndsOutsideTheMargin) {
  Trunk s;
  const Vec3 p(0.85, 0.0, 1.5);
  const Vec3 v(-0.6, 0.0, 0.0);  // towards the trunk
  const EscapeResult e = planEscape(s.map, KinoState{p, v}, Vec3::Zero());
  ASSERT_FALSE(e.route.empty()) << e.message;
  EXPECT_TRUE(e.status == Status::kOk || e.status == Status::kInfeasible);
  double closest = 1e9;
  forEachSample(e.route, [&](const RouteSample& q) { closest = std::min(closest, s.world.distance(q.p)); });
  EXPECT_GT(closest, 0.25) << "the 0.25 m vehicle never touches the trunk";
  EXPECT_TRUE(s.map.isFree(e.route.endPosition(), false));
  EXPECT_NEAR((e.route.startVelocity() - v).norm(), 0.0, 1e-12) << "starts from the current motion";
}

TEST(Escape, EnclosedInObstaclesGivesNoPathAndAnEmptyRoute) {
  ObstacleWorld world(Aabb{Vec3(-5, -5, -1), Vec3(5, 5, 5)});
  // A closed 1.2 m box shell around the vehicle.
  const double h = 0.6, t = 0.2;
  for (int axis = 0; axis < 3; ++axis) {
    for (const double side : {-1.0, 1.0}) {
      Vec3 lo = Vec3::Constant(-h - t) + Vec3(0, 0, 1.5), hi = Vec3::Constant(h + t) + Vec3(0, 0, 1.5);
      if (side < 0) hi[axis] = lo[axis] + t; else lo[axis] = hi[axis] - t;
      ASSERT_TRUE(world.addBox(Box{lo, hi}));
    }
  }
  VoxelMapParams mp;
  mp.window_size = Vec3(6, 6, 5);
  mp.inflation = 0.45;
  VoxelMap map(mp);
  ASSERT_TRUE(map.recenter(Vec3::Zero()));
  map.loadWorld(world);
  const EscapeResult e = planEscape(map, KinoState{Vec3(0, 0, 1.5), Vec3::Zero()}, Vec3::Zero());
  EXPECT_EQ(e.status, Status::kNoPath) << e.message;
  EXPECT_TRUE(e.route.empty());
  EXPECT_FALSE(e.message.empty());
}

TEST(Escape, BadInputGivesItsStatus) {
  Trunk s;
  const Vec3 nan = Vec3::Constant(std::nan(""));
  EXPECT_EQ(planEscape(s.map, KinoState{nan, Vec3::Zero()}, Vec3::Zero()).status, Status::kInvalidArgument);
  EXPECT_EQ(planEscape(s.map, KinoState{Vec3(0.8, 0, 1.5), nan}, Vec3::Zero()).status, Status::kInvalidArgument);
  EXPECT_EQ(planEscape(s.map, KinoState{Vec3(0.8, 0, 1.5), Vec3::Zero()}, nan).status, Status::kInvalidArgument);
  EXPECT_EQ(planEscape(s.map, KinoState{Vec3(50, 0, 1.5), Vec3::Zero()}, Vec3::Zero()).status, Status::kOutOfBounds);
  EscapeOptions bad;
  bad.max_duration = 0.1;  // below min_duration
  EXPECT_FALSE(bad.validate());
  EXPECT_EQ(planEscape(s.map, KinoState{Vec3(0.8, 0, 1.5), Vec3::Zero()}, Vec3::Zero(), bad).status,
            Status::kInvalidArgument);
}

TEST(UnknownClearance, FlagsPointsNearUnknownVoxelsAndOnlyThose) {
  Trunk s;  // everything known after loadWorld
  const UnknownClearance uc(0.3, s.map.resolution());
  const Vec3 p(2.05, 2.05, 2.05);
  EXPECT_TRUE(uc.isClear(s.map, p, 0.3));
  // One unknown voxel 0.25 m away (gap 0.15 m between the cubes) is within 0.3 m.
  ASSERT_TRUE(s.map.setState(s.map.toIndex(p + Vec3(0.25, 0, 0)), CellState::kUnknown));
  EXPECT_FALSE(uc.isClear(s.map, p, 0.3));
  EXPECT_TRUE(uc.isClear(s.map, p, 0.1)) << "a smaller radius does not reach it";
  // Brute force: the stencil holds exactly the voxels whose cube gap is within 0.3 m
  // plus one voxel (isClearAround() reaches half a voxel past the radius).
  std::size_t expected = 0;
  for (int z = -5; z <= 5; ++z)
    for (int y = -5; y <= 5; ++y)
      for (int x = -5; x <= 5; ++x) {
        const Vec3 gap(std::max(std::abs(x) - 1, 0), std::max(std::abs(y) - 1, 0), std::max(std::abs(z) - 1, 0));
        if (gap.norm() * 0.1 <= 0.4 + 1e-12) ++expected;
      }
  EXPECT_EQ(uc.stencilSize(), expected);
}

TEST(UnknownClearance, TheMemoizedCheckAnswersAsTheDirectOneForEveryRadius) {
  // isClearAt() through a memo of unknownGap() per voxel against the direct stencil
  // walk: random points in a few hundred voxels, random vehicle distances (so ramped
  // radii), unknown voxels added between rounds (the memo cleared then), with a memo
  // that holds them all and one of 2^4 slots that are overwritten all the time.
  Trunk s;
  const UnknownClearance uc(0.3, s.map.resolution(), 0.5, 1.0);
  UnknownClearance::Memo big(12), small(4);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.3, 0.3), d(0.0, 2.0);
  const Vec3 base(2.0, 2.0, 2.0);
  int refused = 0, cleared = 0;
  for (int round = 0; round < 6; ++round) {
    ASSERT_TRUE(s.map.setState(s.map.toIndex(base + 2.0 * Vec3(u(rng), u(rng), u(rng))), CellState::kUnknown));
    big.clear();  // the map changed
    small.clear();
    for (int trial = 0; trial < 1000; ++trial) {
      const Vec3 p = base + Vec3(u(rng), u(rng), u(rng));
      const double from_vehicle = d(rng);
      const bool direct = uc.isClearAt(s.map, p, from_vehicle);
      EXPECT_EQ(uc.isClearAt(s.map, p, from_vehicle, &big), direct) << "round " << round << " trial " << trial;
      EXPECT_EQ(uc.isClearAt(s.map, p, from_vehicle, &small), direct) << "round " << round << " trial " << trial;
      refused += !direct;
      cleared += direct && from_vehicle > 1.5;
    }
  }
  EXPECT_GT(refused, 300);
  EXPECT_GT(cleared, 300);
}

TEST(UnknownClearance, ClearAroundAgreesWithABruteForceOverVoxelCentres) {
  // isClearAround() against the definition, evaluated over every voxel of a box: no
  // unknown voxel centre within the radius of p unless within the exempt radius of e
  // and either no nearer to p than to e or to the anchor a, or more than 60 deg off
  // the direction p - a.
  Trunk s;
  const double res = s.map.resolution();
  const UnknownClearance uc(0.3, res);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Vec3 base(2.0, 2.0, 2.0);
  std::vector<Vec3i> unknown;
  for (int k = 0; k < 6; ++k) {
    const Vec3i idx = s.map.toIndex(base + Vec3(u(rng), u(rng), u(rng)));
    ASSERT_TRUE(s.map.setState(idx, CellState::kUnknown));
    unknown.push_back(idx);
  }
  int refused = 0, exempted = 0, approached = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Vec3 p = base + Vec3(u(rng), u(rng), u(rng));
    const Vec3 e = p + 0.4 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 a = e + 0.2 * Vec3(u(rng), u(rng), u(rng));
    const double r = 0.05 + 0.3 * (u(rng) + 0.5), er = 0.4 * (u(rng) + 0.5);
    bool clear = true, any_exempt = false, any_approached = false;
    for (const Vec3i& idx : unknown) {
      const Vec3 q = s.map.toCenter(idx);
      if ((q - p).norm() > r) continue;
      if ((q - e).norm() <= er) {
        const double cos_heading = (p - a).dot(q - a) / ((p - a).norm() * (q - a).norm());
        if ((q - p).norm() >= std::min((q - e).norm(), (q - a).norm()) || cos_heading <= 0.5) {
          any_exempt = true;
          continue;
        }
        any_approached = true;  // beside the vehicle, but p heads for it
      }
      clear = false;
    }
    refused += !clear;
    approached += any_approached;
    exempted += clear && any_exempt;
    EXPECT_EQ(uc.isClearAround(s.map, p, r, e, er, a), clear) << "trial " << trial;
  }
  EXPECT_GT(refused, 20);
  EXPECT_GT(exempted, 5);
  EXPECT_GT(approached, 5);
  // A point at the exempt centre is clear for any radius up to the exempt radius.
  EXPECT_TRUE(uc.isClearAround(s.map, s.map.toCenter(unknown[0]), 0.3, s.map.toCenter(unknown[0]), 0.3));
}

TEST(UnknownClearance, RampsTheRadiusDownNearTheVehicleAndChecksRoutes) {
  Trunk s;
  const UnknownClearance uc(0.3, s.map.resolution(), 0.5, 1.0);
  const Vec3 p(2.05, 2.05, 2.05);
  ASSERT_TRUE(s.map.setState(s.map.toIndex(p + Vec3(0.25, 0, 0)), CellState::kUnknown));
  EXPECT_TRUE(uc.isClearAt(s.map, p, 0.4)) << "within the blind distance nothing is checked";
  EXPECT_FALSE(uc.isClearAt(s.map, p, 2.0)) << "far from the vehicle the full radius applies";
  // A straight route passing the unknown voxel 1.5 m from its start is refused; the same
  // route starting next to it (inside the blind distance) is not.
  Route r;
  r.reset(p - Vec3(0, 1.5, 0), Vec3(0, 1, 0));
  RouteSegment seg;
  seg.duration = 3.0;
  r.append(seg);
  EXPECT_FALSE(uc.routeIsClear(s.map, r, 0.0));
  EXPECT_TRUE(uc.routeIsClear(s.map, r, 1.45)) << "from t = 1.45 s the voxel is within 0.1 m of the vehicle";
}

}  // namespace
}  // namespace kinojgm

namespace kinojgm {
namespace {

TEST(AltitudeBandMap, IsFreeOnlyInsideTheBandAndItsBlockQueryAgreesWithItsVoxelQuery) {
  Trunk s;
  const AltitudeBandMap<VoxelMap> band(s.map, 0.6, 4.0);
  static_assert(IsSearchMap<AltitudeBandMap<VoxelMap>>::value, "a search map");
  static_assert(detail::HasVoxelQuery<AltitudeBandMap<VoxelMap>>::value &&
                    detail::HasBlockQuery<AltitudeBandMap<VoxelMap>>::value &&
                    detail::HasWindow<AltitudeBandMap<VoxelMap>>::value,
                "forwards VoxelMap's fast queries");
  EXPECT_TRUE(band.isFree(Vec3(3.05, 3.05, 2.05), false));
  EXPECT_FALSE(band.isFree(Vec3(3.05, 3.05, 0.45), false)) << "below the band";
  EXPECT_FALSE(band.isFree(Vec3(3.05, 3.05, 4.15), false)) << "above the band";
  EXPECT_TRUE(s.map.isFree(Vec3(3.05, 3.05, 4.15), false)) << "while the map itself is free there";
  // Brute force over blocks straddling both band edges.
  for (const int z0 : {2, 4, 5, 38, 39, 40}) {
    const Vec3i first(28, 28, z0);
    const std::uint64_t mask = band.freeBlockMask(first, 4, false);
    for (int z = 0; z < 4; ++z)
      for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) {
          const bool bit = (mask >> (x + 4 * y + 16 * z)) & 1u;
          EXPECT_EQ(bit, band.isFree(Vec3i(first + Vec3i(x, y, z)), false)) << z0 << " " << x << y << z;
        }
  }
}

TEST(AltitudeBandMap, AGridPathOnTheViewStaysInsideTheBand) {
  Trunk s;
  const AltitudeBandMap<VoxelMap> band(s.map, 0.6, 4.0);
  GridAstar<AltitudeBandMap<VoxelMap>> grid(band);
  const GridPath path = grid.search(Vec3(-3.0, 0.05, 1.0), Vec3(3.0, 0.05, 1.0));
  ASSERT_EQ(path.status, Status::kOk) << path.message;
  for (const Vec3& q : path.points) {
    EXPECT_GE(q.z(), 0.6);
    EXPECT_LE(q.z(), 4.0);
    EXPECT_GT(s.world.distance(q), 0.25);
  }
}

}  // namespace
}  // namespace kinojgm
