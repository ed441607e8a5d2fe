// Tests of local/local_planner.hpp (FASTER's whole / safe / committed routes): the
// safety contract against the ground truth (ObstacleWorld::distance) and the map, the
// commit point, the stability of G', the fallbacks and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "kinojgm/local/altitude_band.hpp"
#include "kinojgm/local/local_planner.hpp"
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/search/kino_jss.hpp"
#include "kinojgm/search/kino_rs.hpp"
#include "kinojgm/world/depth_sensor.hpp"
#include "kinojgm/world/forest.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {
namespace {

using Band = AltitudeBandMap<VoxelMap>;

VoxelMapParams mapParams(double inflation = 0.45) {
  VoxelMapParams p;
  p.inflation = inflation;
  return p;
}

SearchParams searchParams() {
  SearchParams sp;
  sp.time_budget = 0.0;  // bounded by work only: the same result under any load
  sp.max_nodes = 20000;
  sp.max_expansions = 20000;
  // The commanded acceleration also cancels the 2 m/s^2 wind of the tests (as the demo).
  sp.a_max = 4.0;
  return sp;
}

/// A camera scan from p looking along yaw into `map`.
void look(const ObstacleWorld& world, DepthSensor& sensor, VoxelMap& map, const Vec3& p, double yaw) {
  DepthScan scan;
  ASSERT_TRUE(map.recenter(p));
  ASSERT_TRUE(sensor.scan(world, p, Quat(Eigen::AngleAxisd(yaw, Vec3::UnitZ())), &scan));
  ASSERT_TRUE(map.insertPointCloud(scan.origin_W, scan.points_W));
}

/// The smallest ground-truth clearance along a route, every 1 cm.
double routeClearance(const ObstacleWorld& world, const Route& r) {
  double c = std::numeric_limits<double>::infinity();
  for (double t = 0.0; t <= r.duration() + 1e-9; t += 0.01) c = std::min(c, world.distance(r.sample(t).p, 5.0));
  return c;
}

/// A 60 x 60 m world, empty unless a test adds to it, known to the map around the origin.
struct KnownWorld {
  ObstacleWorld world{Aabb{Vec3(-30, -30, -1), Vec3(30, 30, 5)}};
  VoxelMap map{mapParams()};
  Band band{map, 1.0, 2.4};
  KnownWorld() {
    EXPECT_TRUE(map.recenter(Vec3(0, 0, 1.5)));
    map.loadWorld(world);
  }
};

TEST(LocalPlanner, InAKnownEmptyWorldCommitsTheWholeRouteToTheLocalGoalAtRest) {
  KnownWorld k;
  LocalPlanner<Band> planner(k.band, searchParams());
  const Vec3 goal(25, 0, 1.5);
  const LocalPlan& plan = planner.replan(0.0, KinoState{Vec3(0, 0, 1.5), Vec3::Zero()}, goal, Vec3::Zero());
  ASSERT_EQ(plan.status, Status::kOk) << plan.message;
  EXPECT_NEAR((plan.local_goal - Vec3(8.5, 0, 1.5)).norm(), 0.0, 0.3) << "G' horizon metres towards G";
  EXPECT_NEAR((plan.whole.endPosition() - plan.local_goal).norm(), 0.0, 1e-6);
  EXPECT_NEAR((plan.committed.endPosition() - plan.local_goal).norm(), 0.0, 1e-6) << "all known: committed whole";
  EXPECT_LT(plan.committed.endVelocity().norm(), 1e-6);
  EXPECT_TRUE(planner.checkSafe(plan.committed, Vec3(0, 0, 1.5)));
}

/// A forest seen by one scan from the start: the whole route runs on into unknown
/// space, the committed one ends at rest inside what the camera saw.
struct PartlySeen {
  const Vec3 start{-17, -17, 1.5}, goal{17, 17, 1.5};  // before `world`, which uses them
  ForestParams fp;
  ObstacleWorld world;
  VoxelMap map{mapParams()};
  Band band{map, 1.0, 2.4};
  DepthSensor sensor;
  explicit PartlySeen(int obstacles, std::uint64_t seed) : world(make(obstacles, seed)) {
    look(world, sensor, map, start, kPi / 4);
  }
  ObstacleWorld make(int obstacles, std::uint64_t seed) {
    fp.num_obstacles = obstacles;
    fp.seed = seed;
    fp.clear_zones = {start, goal};
    return *makeRandomForest(fp);
  }
};

/// A straight route from `p` at velocity `v`, accelerating at `a` (no disturbance) for
/// `duration` s, then a 0.5 s hold at rest.
Route brakingRoute(const Vec3& p, const Vec3& v, const Vec3& a, double duration) {
  Route r;
  r.reset(p, v);
  RouteSegment s;
  s.a0 = a;
  s.a_cmd0 = a;
  s.duration = duration;
  r.append(s);
  RouteSegment hold;
  hold.duration = 0.5;
  r.append(hold);
  return r;
}

TEST(LocalPlanner, ACommittedRouteMayNotComeToRestNextToUnknownSpaceHoweverNearTheVehicle) {
  // Table II seed 33's brake, reduced: at 1 m/s the vehicle brakes at 2 m/s^2 to rest
  // 0.25 m ahead, well inside unknown_blind, where the clearance check along the route
  // is ramped to nothing. An unknown voxel 0.2 m beyond the rest point (a trunk face
  // not yet seen) must refuse the route; one beside the vehicle's own position must not.
  KnownWorld k;
  LocalPlanner<Band> planner(k.band, searchParams());
  const Vec3 vehicle(0.05, 0.05, 1.55);  // a voxel centre
  const Route brake = brakingRoute(vehicle, Vec3(1, 0, 0), Vec3(-2, 0, 0), 0.5);
  ASSERT_NEAR((brake.endPosition() - Vec3(0.30, 0.05, 1.55)).norm(), 0.0, 1e-9);
  ASSERT_TRUE(planner.checkSafe(brake, vehicle)) << planner.checkSafe(brake, vehicle).message();

  const Vec3i ahead = k.map.toIndex(Vec3(0.50, 0.05, 1.55));
  ASSERT_TRUE(k.map.setState(ahead, CellState::kUnknown));
  const Check refused = planner.checkSafe(brake, vehicle);
  EXPECT_FALSE(refused);
  EXPECT_NE(refused.message().find("rest"), std::string::npos) << refused.message();
  LocalPlannerOptions off;
  off.unknown_rest_clearance = 0.0;
  EXPECT_TRUE(LocalPlanner<Band>(k.band, searchParams(), off).checkSafe(brake, vehicle))
      << "without the rest rule the ramped check passes it: the rule is what refuses it";

  // Beside the vehicle (0.22 m from it, 0.22 m from the rest point): exempt.
  ASSERT_TRUE(k.map.setState(ahead, CellState::kFree));
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(0.15, 0.25, 1.55)), CellState::kUnknown));
  EXPECT_TRUE(planner.checkSafe(brake, vehicle)) << planner.checkSafe(brake, vehicle).message();
}

TEST(LocalPlanner, NearTheVehicleOnlyTheCamerasViewIsExemptFromTheUnknownClearance) {
  // Held-out seed 27 [-1,2,0] with horizon 9.5, reduced: the vehicle turns back faster
  // than its camera, and a committed route 0.42 m from it passed 0.15 m from a trunk
  // face the camera had never seen, inside unknown_blind where the ramp checks nothing.
  // Here a route brakes from 2 m/s along -x to rest 1 m behind the vehicle; an unknown
  // voxel lies 0.3 m beside it, 0.58 m from the vehicle and from the rest point.
  KnownWorld k;
  const Vec3 vehicle(0.05, 0.05, 1.55);  // a voxel centre
  const Route back = brakingRoute(vehicle, Vec3(-2, 0, 0), Vec3(2, 0, 0), 1.0);
  ASSERT_NEAR((back.endPosition() - Vec3(-0.95, 0.05, 1.55)).norm(), 0.0, 1e-9);
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.45, 0.35, 1.55)), CellState::kUnknown));

  LocalPlannerOptions on;
  EXPECT_DOUBLE_EQ(on.unknown_view_half_angle, 0.25 * kPi) << "the default: the 90 deg camera's half view";
  LocalPlanner<Band> planner(k.band, searchParams(), on);
  EXPECT_TRUE(planner.checkSafe(back, vehicle)) << "no heading known: the ramp everywhere, as before";
  planner.setCameraHeading(kPi);  // looking where the route goes
  EXPECT_TRUE(planner.checkSafe(back, vehicle)) << planner.checkSafe(back, vehicle).message();
  planner.setCameraHeading(0.25);  // looking away from it: out of the view
  const Check refused = planner.checkSafe(back, vehicle);
  EXPECT_FALSE(refused);
  EXPECT_NE(refused.message().find("unknown-space clearance"), std::string::npos) << refused.message();
  planner.setCameraHeading(kPi - 0.7);  // the route's bearing 0.7 rad off the axis: in the 45 deg half-view
  EXPECT_TRUE(planner.checkSafe(back, vehicle)) << planner.checkSafe(back, vehicle).message();
  planner.setCameraHeading(kPi - 0.9);  // 0.9 rad off: out of it
  EXPECT_FALSE(planner.checkSafe(back, vehicle));

  LocalPlannerOptions off;
  off.unknown_view_half_angle = kPi;  // the rule off
  LocalPlanner<Band> unruled(k.band, searchParams(), off);
  unruled.setCameraHeading(0.25);
  EXPECT_TRUE(unruled.checkSafe(back, vehicle)) << "with the rule off the ramped check passes it";

  // A short creep backwards, every sample within the exempt 0.35 m of the vehicle: the
  // samples are still checked out of the view, only the vehicle's own surroundings are
  // left out (held-out seed 48 [0,2,0] with a 30 m window crept into a trunk so).
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.45, 0.35, 1.55)), CellState::kFree));
  const Route creep = brakingRoute(vehicle, Vec3(-1, 0, 0), Vec3(2, 0, 0), 0.5);
  ASSERT_NEAR((creep.endPosition() - Vec3(-0.20, 0.05, 1.55)).norm(), 0.0, 1e-9);
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.35, 0.35, 1.55)), CellState::kUnknown));  // 0.50 m from the vehicle
  planner.setCameraHeading(kPi);
  EXPECT_TRUE(planner.checkSafe(creep, vehicle)) << planner.checkSafe(creep, vehicle).message();
  planner.setCameraHeading(0.25);
  EXPECT_FALSE(planner.checkSafe(creep, vehicle)) << "0.34 m from the rest point, out of the view";
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.35, 0.35, 1.55)), CellState::kFree));

  // The vehicle's own surroundings stay exempt out of the view too: an unknown voxel
  // 0.22 m from the vehicle, the route leaving it backwards.
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(0.05, 0.25, 1.55)), CellState::kUnknown));
  planner.setCameraHeading(0.25);
  EXPECT_TRUE(planner.checkSafe(back, vehicle)) << planner.checkSafe(back, vehicle).message();

  // ... but out of the view a route may not approach them: Table II seed 91 [0,2,0]
  // crept backwards 0.04 m per replan for 5 s, camera 65 deg away, each route within
  // the exempt radius of where the vehicle then was, to 0.05 m of a trunk it never saw.
  // Here an unknown voxel 0.3 m behind the vehicle and a creep of 0.04 m towards it.
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(0.05, 0.25, 1.55)), CellState::kFree));
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.25, 0.05, 1.55)), CellState::kUnknown));
  const Route nudge = brakingRoute(vehicle, Vec3(-0.4, 0, 0), Vec3(2, 0, 0), 0.2);
  ASSERT_NEAR((nudge.endPosition() - Vec3(0.01, 0.05, 1.55)).norm(), 0.0, 1e-9);
  planner.setCameraHeading(0.0);  // looking away
  const Check crept = planner.checkSafe(nudge, vehicle);
  EXPECT_FALSE(crept) << "a creep towards an unseen voxel beside the vehicle";
  // Looking at it, the samples are in the blind zone, but the rest point, 0.26 m from
  // the voxel (nearer than the vehicle), is not exempt: no view makes it safe to stop
  // a vehicle radius from unknown space. (Seed 91's creeps were shorter than half a
  // voxel, so every sample counted as in the view; the rest point refuses them.)
  planner.setCameraHeading(kPi);
  const Check rest = planner.checkSafe(nudge, vehicle);
  EXPECT_FALSE(rest);
  EXPECT_NE(rest.message().find("rest"), std::string::npos) << rest.message();
  const Route away = brakingRoute(vehicle, Vec3(0.4, 0, 0), Vec3(-2, 0, 0), 0.2);
  EXPECT_TRUE(planner.checkSafe(away, vehicle)) << planner.checkSafe(away, vehicle).message();
  planner.setCameraHeading(kPi);  // the route away out of the view: leaving it is allowed
  EXPECT_TRUE(planner.checkSafe(away, vehicle)) << planner.checkSafe(away, vehicle).message();
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(-0.25, 0.05, 1.55)), CellState::kFree));

  // The view is judged by the route's bearing from its start, not from the vehicle: a
  // vehicle held 0.2 m off its route by a wind its controller does not know (the Zhou
  // baseline) would otherwise see the start of every route behind it. Here the route
  // runs along +x (the camera's heading) from A, the vehicle 0.2 m to A's +y, and an
  // unknown voxel 0.3 m on A's other side, 0.5 m from the vehicle.
  const Route ahead = brakingRoute(vehicle, Vec3(2, 0, 0), Vec3(-2, 0, 0), 1.0);
  const Vec3 held_off(0.05, 0.25, 1.55);
  ASSERT_TRUE(k.map.setState(k.map.toIndex(Vec3(0.05, -0.25, 1.55)), CellState::kUnknown));
  planner.setCameraHeading(0.0);
  EXPECT_TRUE(planner.checkSafe(ahead, held_off)) << planner.checkSafe(ahead, held_off).message();
  planner.setCameraHeading(kPi);  // the camera looking back: the route's start is out of view
  EXPECT_FALSE(planner.checkSafe(ahead, held_off));

  LocalPlannerOptions bad;
  bad.unknown_view_half_angle = 0.0;
  EXPECT_EQ(bad.validate().status(), Status::kInvalidArgument);
  bad.unknown_view_half_angle = 3.5;
  EXPECT_EQ(bad.validate().status(), Status::kInvalidArgument);
}

/// A searcher that never finds a route: only the planner's own fallbacks (its brakes)
/// remain when a committed route is blocked.
template <class Map>
struct NoRouteSearcher {
  NoRouteSearcher(const Map&, const SearchParams&) {}
  Status search(const KinoState&, const KinoState&, const Vec3&, SearchResult* out) {
    out->status = Status::kNoPath;
    out->message = "NoRouteSearcher";
    out->route.reset(Vec3::Zero());
    return out->status;
  }
};

/// Largest distance from a sample of `r` (every 1 cm) to the path of `path` (sampled
/// every 1 ms).
double distanceFromPath(const Route& r, const Route& path) {
  std::vector<Vec3> pts;
  for (double t = 0.0; t <= path.duration() + 1e-9; t += 0.001) pts.push_back(path.sample(t).p);
  double worst = 0.0;
  for (double t = 0.0; t <= r.duration() + 1e-9; t += 0.01) {
    double d = std::numeric_limits<double>::infinity();
    for (const Vec3& q : pts) d = std::min(d, (r.sample(t).p - q).norm());
    worst = std::max(worst, d);
  }
  return worst;
}

TEST(LocalPlanner, ABlockedCurvedRouteIsBrakedAlongItsPathNotAlongItsTangent) {
  // Wu-preset seed 6 [0,2,0] (with the camera-view rule), reduced: the vehicle curves
  // left round a trunk at 2-2.5 m/s when a trunk seen late blocks its route further
  // on, and no search finds a way. The straight brake along the velocity runs into the
  // trunk it was curving round; braking along the route's own path stops clear of it.
  ObstacleWorld world(Aabb{Vec3(-30, -30, -1), Vec3(30, 30, 5)});
  ASSERT_TRUE(world.addBox(Box{Vec3(1.15, -0.3, -1), Vec3(1.6, 0.0, 5)}));  // on the tangent
  VoxelMap map{mapParams(0.1)};
  Band band{map, 1.0, 2.4};
  ASSERT_TRUE(map.recenter(Vec3(0, 0, 1.5)));
  map.loadWorld(world);
  // The committed route: left at 3 m/s^2 for 0.5 s, then a brake to rest at 2 m/s^2.
  Route route;
  route.reset(Vec3(0, 0, 1.5), Vec3(2.5, 0, 0));
  RouteSegment turn;
  turn.a0 = turn.a_cmd0 = Vec3(0, 3, 0);
  turn.duration = 0.5;
  route.append(turn);
  RouteSegment stop;
  const Vec3 v_turn(2.5, 1.5, 0);
  stop.a0 = stop.a_cmd0 = -2.0 * v_turn.normalized();
  stop.duration = 0.5 * v_turn.norm();
  route.append(stop);
  RouteSegment hold;
  hold.duration = 0.5;
  route.append(hold);
  ASSERT_LT(route.endVelocity().norm(), 1e-9);
  ASSERT_GT(routeClearance(world, route), 0.18);
  const KinoState at{Vec3(0, 0, 1.5), Vec3(2.5, 0, 0)};
  const Vec3 goal(10, 5, 1.5);

  // A trunk seen late on the route, 2.5 m further on: the route is blocked.
  const Vec3 late = route.sample(1.6).p;
  for (double x = -0.15; x < 0.2; x += 0.1)
    for (double y = -0.15; y < 0.2; y += 0.1)
      for (double z = -0.45; z < 0.5; z += 0.1)
        ASSERT_TRUE(map.setState(map.toIndex(late + Vec3(x, y, z)), CellState::kOccupied));

  LocalPlanner<Band, NoRouteSearcher<Band>> planner(band, searchParams());
  planner.follow(route, 0.0);
  ASSERT_TRUE(planner.replanDue(0.0)) << "the route is blocked";
  const LocalPlan& fallback = planner.replan(0.0, at, goal, Vec3::Zero());
  EXPECT_FALSE(fallback.ok());
  ASSERT_TRUE(fallback.replaced) << fallback.message;
  EXPECT_TRUE(fallback.safe_fallback) << fallback.message;
  EXPECT_FALSE(fallback.emergency_brake) << fallback.message;
  EXPECT_TRUE(planner.checkSafe(fallback.committed, at.p));
  EXPECT_LT(distanceFromPath(fallback.committed, route), 0.01) << "it keeps to the route's path";
  EXPECT_LT(fallback.committed.endVelocity().norm(), 1e-9);
  EXPECT_GT(routeClearance(world, fallback.committed), 0.18);

  // The same with an unknown voxel beside the brake's rest point: no safe route at
  // all, so an emergency brake. It keeps to the path too, which touches no occupied
  // voxel, where the straight brake from the state would hit the first trunk.
  const Vec3 rest = fallback.committed.endPosition();
  ASSERT_TRUE(map.setState(map.toIndex(rest + Vec3(-0.1, 0.15, 0)), CellState::kUnknown));
  LocalPlanner<Band, NoRouteSearcher<Band>> braking(band, searchParams());
  braking.follow(route, 0.0);
  const LocalPlan& brake = braking.replan(0.0, at, goal, Vec3::Zero());
  ASSERT_TRUE(brake.replaced) << brake.message;
  EXPECT_TRUE(brake.emergency_brake) << brake.message;
  EXPECT_TRUE(braking.committedIsBrake());
  EXPECT_LT(distanceFromPath(brake.committed, route), 0.01);
  EXPECT_LT(brake.committed.endVelocity().norm(), 1e-9);
  EXPECT_LE(brake.committed.maxCommandedAcceleration(), searchParams().a_max * (1 + 1e-9));
  EXPECT_LE(brake.committed.maxSpeed(), 2.5 + 1e-9);
  for (double t = 0.0; t <= brake.committed.duration(); t += 0.01)
    ASSERT_TRUE(band.isFree(brake.committed.sample(t).p, true)) << "t " << t;
  EXPECT_GT(routeClearance(world, brake.committed), 0.18);
  bool straight_hits = false;
  for (double x = 0.0; x <= 1.56; x += 0.01) straight_hits = straight_hits || !band.isFree(Vec3(x, 0, 1.5), true);
  EXPECT_TRUE(straight_hits) << "the straight brake (to rest 1.56 m ahead) would touch the first trunk";
}

TEST(LocalPlanner, CommittedRouteStaysInKnownFreeSpaceWhileTheWholeRouteGoesOnIntoUnknownSpace) {
  // Two replans from rest, as the closed loop starts: after one scan towards G, and
  // after a second scan with the camera turned to the first plan's look-ahead point
  // (Pipeline turns it there). Both committed routes are safe; the second commits to
  // part of the whole route (after one scan the rest points near the lens lie beside
  // voxels the narrow frustum never saw, and the rest clearance may leave only a stop).
  int through_unknown = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    PartlySeen s(249, seed);
    LocalPlanner<Band> planner(s.band, searchParams());
    const Vec3 wind(0, 2, 0);
    const LocalPlan first = planner.replan(0.0, KinoState{s.start, Vec3::Zero()}, s.goal, wind);
    ASSERT_EQ(first.status, Status::kOk) << "seed " << seed << ": " << first.message;
    const Vec3 to_look = first.look - s.start;
    look(s.world, s.sensor, s.map, s.start, std::atan2(to_look.y(), to_look.x()));
    const RouteSample at = planner.committedReference(0.25);
    const LocalPlan& plan = planner.replan(0.25, KinoState{at.p, at.v}, s.goal, wind);
    ASSERT_EQ(plan.status, Status::kOk) << "seed " << seed << ": " << plan.message;
    for (const LocalPlan* p : {&first, &plan}) {
      EXPECT_TRUE(planner.checkSafe(p->committed, p->committed.startPosition()))
          << planner.checkSafe(p->committed, p->committed.startPosition()).message();
      // Every committed sample is known free in the map, and the ground truth agrees.
      for (double t = 0.0; t <= p->committed.duration(); t += 0.02) {
        ASSERT_TRUE(s.map.isFree(p->committed.sample(t).p, false)) << "seed " << seed << " t " << t;
      }
      EXPECT_GT(routeClearance(s.world, p->committed), 0.45 - 0.1) << "seed " << seed;
      EXPECT_LT(p->committed.endVelocity().norm(), 1e-6);
    }
    bool unknown = false;
    for (double t = 0.0; t <= plan.whole.duration(); t += 0.02) unknown |= !s.map.isFree(plan.whole.sample(t).p, false);
    if (unknown) {
      ++through_unknown;
      EXPECT_LT(plan.t_commit_end - plan.t_start, plan.whole.duration()) << "H before the whole route leaves known space";
    }
    EXPECT_GT(plan.t_commit_end - 0.25, 0.2) << "seed " << seed << ": commits to part of the whole route, not only a stop";
  }
  EXPECT_GE(through_unknown, 3) << "the whole routes do plan through unknown space";
}

TEST(LocalPlanner, LocalGoalStaysPutWhileNothingChangesAndMovesWhenBlocked) {
  PartlySeen s(249, 2);
  LocalPlanner<Band> planner(s.band, searchParams());
  const KinoState at{s.start, Vec3::Zero()};
  const LocalPlan first = planner.replan(0.0, at, s.goal, Vec3::Zero());
  ASSERT_EQ(first.status, Status::kOk) << first.message;
  for (int k = 1; k <= 5; ++k) {
    const LocalPlan& again = planner.replan(0.25 * k, at, s.goal, Vec3::Zero());
    EXPECT_EQ(again.local_goal, first.local_goal) << "replan " << k;
    EXPECT_FALSE(again.stats.goal_moved);
  }
  // Block G' with a trunk the map now knows about.
  ObstacleWorld blocked = s.world;
  ASSERT_TRUE(blocked.addCylinder(Cylinder{first.local_goal.head<2>(), 0.4, 0.0, 5.0}));
  s.map.loadWorld(blocked);
  const LocalPlan& moved = planner.replan(2.0, at, s.goal, Vec3::Zero());
  EXPECT_TRUE(moved.stats.goal_moved);
  EXPECT_GT((moved.local_goal - first.local_goal).norm(), 0.3);
  EXPECT_TRUE(s.band.isFree(moved.local_goal, true)) << "the new G' is free";
}

TEST(LocalPlanner, ALocalGoalThatAWallPutsFarBeyondTheHorizonAlongTheWayIsReplaced) {
  // G' is chosen 8.5 m ahead in a known empty world; then a wall (x = 4 m, y < 5 m)
  // appears between the vehicle and G'. The way to G' now runs around the wall's end
  // (about 15 m), while the way to G through G' is still within the switch hysteresis
  // of the fresh guide's: only the horizon rule replaces G', with one about `horizon`
  // metres along the new way (past the wall's end), instead of flying whole routes
  // far beyond the map's window to a G' metres away.
  KnownWorld k;
  LocalPlanner<Band> planner(k.band, searchParams());
  const Vec3 goal(25, 0, 1.5);
  const KinoState at{Vec3(0, 0, 1.5), Vec3::Zero()};
  const LocalPlan first = planner.replan(0.0, at, goal, Vec3::Zero());
  ASSERT_EQ(first.status, Status::kOk) << first.message;
  ASSERT_NEAR((first.local_goal - Vec3(8.5, 0, 1.5)).norm(), 0.0, 0.3);
  ASSERT_TRUE(k.world.addBox(Box{Vec3(3.8, -30.0, -1.0), Vec3(4.2, 5.0, 5.0)}));
  k.map.loadWorld(k.world);
  const LocalPlan& moved = planner.replan(0.25, at, goal, Vec3::Zero());
  EXPECT_TRUE(moved.stats.goal_moved);
  EXPECT_GT(moved.local_goal.y(), 4.0) << "the new G' lies along the way round the wall's end";
  EXPECT_LT((moved.local_goal - at.p).norm(), 8.5 + 0.1);
  EXPECT_TRUE(k.band.isFree(moved.local_goal, true));
}

TEST(LocalPlanner, TheGoalIsGivenUpAsLocalGoalWhenTheWayToItRunsFarBeyondTheHorizon) {
  // G is 7 m ahead in a known empty world: G' = G. Then a wall (x = 4 m, y < 8 m)
  // appears between the vehicle and G: G is still 7 m away in a straight line, but
  // the way to it runs round the wall's end (about 19 m). Once a whole route has shown
  // it, G' follows the guide (past the wall's end, within the horizon) instead of
  // staying at G; once the wall is gone, G is the local goal again.
  KnownWorld k;
  LocalPlanner<Band> planner(k.band, searchParams());
  const Vec3 goal(7, 0, 1.5);
  const KinoState at{Vec3(0, 0, 1.5), Vec3::Zero()};
  const LocalPlan first = planner.replan(0.0, at, goal, Vec3::Zero());
  ASSERT_EQ(first.status, Status::kOk) << first.message;
  ASSERT_EQ(first.local_goal, goal);
  const ObstacleWorld open = k.world;
  ASSERT_TRUE(k.world.addBox(Box{Vec3(3.8, -30.0, -1.0), Vec3(4.2, 8.0, 5.0)}));
  k.map.loadWorld(k.world);
  const LocalPlan second = planner.replan(0.25, at, goal, Vec3::Zero());
  ASSERT_EQ(second.status, Status::kOk) << second.message;
  EXPECT_EQ(second.local_goal, goal) << "the last whole route (7 m) says nothing of the wall yet";
  EXPECT_GT(second.whole.length(), 15.0);
  const LocalPlan& walled = planner.replan(0.5, at, goal, Vec3::Zero());
  EXPECT_TRUE(walled.stats.goal_moved);
  EXPECT_GT((walled.local_goal - goal).norm(), 1.0);
  EXPECT_GT(walled.local_goal.y(), 4.0) << "G' lies along the way round the wall's end";
  EXPECT_LT((walled.local_goal - at.p).norm(), 8.5 + 0.1);
  EXPECT_TRUE(k.band.isFree(walled.local_goal, true));
  k.world = open;
  k.map.loadWorld(k.world);
  const LocalPlan& reopened = planner.replan(0.75, at, goal, Vec3::Zero());
  EXPECT_EQ(reopened.local_goal, goal);
}

/// A searcher that returns the straight rest-to-rest route from the start to the goal
/// (accelerating at 2 m/s^2, then braking) without asking the map: the whole route a
/// real search returns when its samples, half a voxel apart, step over the corner of
/// an inflated voxel.
template <class Map>
struct StraightLineSearcher {
  StraightLineSearcher(const Map&, const SearchParams& params) : params_(params) {}
  const SearchParams& params() const { return params_; }
  Status search(const KinoState& start, const KinoState& goal, const Vec3& e_f, SearchResult* out) {
    const Vec3 d = goal.p - start.p;
    const double a = 2.0, half = std::sqrt(d.norm() / a);
    out->route.reset(start.p, Vec3::Zero());
    for (const double sign : {1.0, -1.0}) {
      RouteSegment s;
      s.a0 = sign * a * d.normalized();
      s.a_cmd0 = s.a0 - e_f;
      s.duration = half;
      out->route.append(s);
    }
    out->status = Status::kOk;
    return out->status;
  }
  SearchParams params_;
};

TEST(LocalPlanner, AStartAtRestOnTheMarginsEdgeWhoseRouteEntersTheMarginAtOnceIsReportedNotHeld) {
  // A box 1 m ahead; the vehicle at rest 5 mm before its margin, the whole route going
  // straight through the margin (as a route whose search samples stepped over it). A
  // is the only commit point: holding there, the next replan would find the same
  // route again (seed 72 [0,2,0] held 55 s this way). The planner reports the start as
  // on the margin's edge (kStartInCollision: the Pipeline's rescue moves it off).
  KnownWorld k;
  ASSERT_TRUE(k.world.addBox(Box{Vec3(1.0, 0.0, -1.0), Vec3(1.4, 1.0, 5.0)}));
  k.map.loadWorld(k.world);
  double x_edge = 0.0;
  while (k.band.isFree(Vec3(x_edge + 0.001, 0.2, 1.5), false)) x_edge += 0.001;
  ASSERT_GT(x_edge, 0.3);
  ASSERT_LT(x_edge, 0.6);
  const KinoState at_edge{Vec3(x_edge - 0.005, 0.2, 1.5), Vec3::Zero()};
  const Vec3 goal(7.0, 0.2, 1.5);  // free, within the horizon: G' = G
  ASSERT_TRUE(k.band.isFree(goal, false));
  LocalPlanner<Band, StraightLineSearcher<Band>> planner(k.band, searchParams());
  for (int i = 0; i < 2; ++i) {  // the same start, the same answer
    const LocalPlan& plan = planner.replan(0.25 * i, at_edge, goal, Vec3::Zero());
    EXPECT_EQ(plan.status, Status::kStartInCollision) << plan.message;
    EXPECT_NE(plan.message.find("edge"), std::string::npos) << plan.message;
  }
  // Moving faster than edge_rest_speed, or with the rule off, A is committed (a brake
  // or a hold), as for any route leaving known free space at once.
  const KinoState moving{at_edge.p, Vec3(1.0, 0.0, 0.0)};
  LocalPlanner<Band, StraightLineSearcher<Band>> fresh(k.band, searchParams());
  EXPECT_NE(fresh.replan(0.0, moving, goal, Vec3::Zero()).status, Status::kStartInCollision);
  LocalPlannerOptions off;
  off.edge_rest_speed = 0.0;
  LocalPlanner<Band, StraightLineSearcher<Band>> old_rule(k.band, searchParams(), off);
  const LocalPlan& held = old_rule.replan(0.0, at_edge, goal, Vec3::Zero());
  EXPECT_EQ(held.status, Status::kOk) << held.message;
  EXPECT_LT((held.committed.endPosition() - at_edge.p).norm(), 1e-9) << "the hold at A";
}

TEST(LocalPlanner, BadInputIsRejectedAndKeepsTheCommittedRoute) {
  PartlySeen s(149, 3);
  LocalPlannerOptions o;
  o.bounds = Aabb{Vec3(-20, -20, 0), Vec3(20, 20, 5)};
  LocalPlanner<Band> planner(s.band, searchParams(), o);
  const KinoState at{s.start, Vec3::Zero()};
  ASSERT_EQ(planner.replan(0.0, at, s.goal, Vec3::Zero()).status, Status::kOk);
  const Route before = planner.committed();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(planner.replan(0.1, KinoState{Vec3(nan, 0, 1), Vec3::Zero()}, s.goal, Vec3::Zero()).status,
            Status::kInvalidArgument);
  EXPECT_EQ(planner.replan(0.1, at, Vec3(0, nan, 1), Vec3::Zero()).status, Status::kInvalidArgument);
  EXPECT_EQ(planner.replan(0.1, at, s.goal, Vec3(nan, 0, 0)).status, Status::kInvalidArgument);
  EXPECT_EQ(planner.replan(nan, at, s.goal, Vec3::Zero()).status, Status::kInvalidArgument);
  const LocalPlan& outside = planner.replan(0.1, at, Vec3(50, 0, 1.5), Vec3::Zero());
  EXPECT_EQ(outside.status, Status::kInvalidArgument);
  EXPECT_NE(outside.message.find("bounds"), std::string::npos);
  ASSERT_TRUE(planner.hasCommitted());
  EXPECT_EQ(planner.committed().duration(), before.duration()) << "nothing lost";
  LocalPlannerOptions bad;
  bad.h_step = -1.0;
  EXPECT_THROW((LocalPlanner<Band>(s.band, searchParams(), bad)), std::invalid_argument);
}

TEST(LocalPlanner, StartInsideAnObstacleReportsIt) {
  PartlySeen s(249, 1);
  LocalPlanner<Band> planner(s.band, searchParams());
  // A point inside a trunk the camera saw.
  Vec3 inside = s.start;
  bool found = false;
  for (double d = 0.5; d < 5.0 && !found; d += 0.05) {
    inside = s.start + d * Vec3(1, 1, 0).normalized();
    found = s.map.state(inside) == CellState::kOccupied;
  }
  ASSERT_TRUE(found);
  const LocalPlan& plan = planner.replan(0.0, KinoState{inside, Vec3::Zero()}, s.goal, Vec3::Zero());
  EXPECT_EQ(plan.status, Status::kStartInCollision) << plan.message;
  EXPECT_TRUE(plan.emergency_brake) << "nothing committed before and no safe route: the brake (hold)";
}

/// Flies the committed route perfectly (the reference is the state), scanning at
/// 10 Hz looking along the velocity, replanning at 4 Hz and when blocked; asserts the
/// contract at every replan and the ground-truth clearance at every step.
/// A random forest of `obstacles` trunks with the corner-to-corner start and goal clear.
const Vec3 kStart(-17, -17, 1.5), kGoal(17, 17, 1.5);
ObstacleWorld cornerForest(int obstacles, std::uint64_t seed) {
  ForestParams fp;
  fp.num_obstacles = obstacles;
  fp.seed = seed;
  fp.clear_zones = {kStart, kGoal};
  return *makeRandomForest(fp);
}

struct KinematicFlight {
  bool reached{false};
  int replans{0}, failed{0}, emergency{0};
  double time{0.0}, min_clearance{std::numeric_limits<double>::infinity()};
};

template <class Searcher>
KinematicFlight flyKinematic(const ObstacleWorld& world, const Vec3& start, const Vec3& goal, const Vec3& e_f,
                             double limit = 60.0) {
  VoxelMap map(mapParams());
  const Band band(map, 1.0, 2.4);
  DepthSensorParams dp;
  dp.width = 80;
  dp.height = 60;
  DepthSensor sensor(dp);
  LocalPlanner<Band, Searcher> planner(band, searchParams());
  KinematicFlight f;
  double yaw = std::atan2(goal.y() - start.y(), goal.x() - start.x());
  RouteSample x{start, Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  const double dt = 0.05;
  for (int step = 0; step * dt < limit; ++step) {
    const double t = step * dt;
    if (step % 2 == 0) {
      // The camera looks along the whole route (LocalPlan::look), as the demo's yaw does.
      const Vec3 to = planner.plan().look - x.p;
      if (planner.hasCommitted() && to.head<2>().norm() > 0.5) yaw = std::atan2(to.y(), to.x());
      look(world, sensor, map, x.p, yaw);
    }
    if (planner.replanDue(t)) {
      const LocalPlan& plan = planner.replan(t, KinoState{x.p, x.v}, goal, e_f);
      ++f.replans;
      if (!plan.ok()) ++f.failed;
      if (plan.emergency_brake) ++f.emergency;
      if (plan.replaced && !plan.emergency_brake) {
        const Check c = planner.checkSafe(plan.committed, x.p);
        EXPECT_TRUE(c) << "t " << t << ": " << c.message();
      }
    }
    x = planner.committedReference(t + dt);
    f.min_clearance = std::min(f.min_clearance, world.distance(x.p, 5.0));
    f.time = t + dt;
    if ((x.p - goal).norm() < 0.5) {
      f.reached = true;
      break;
    }
  }
  return f;
}

TEST(LocalPlanner, KinematicFlightsThroughUnknownForestsStayClearAndReachTheGoal) {
  // 249 trunks (the demo's density): safe and the goal reached. 499: safe (in the
  // densest forests the 20 m window's guide can lead into dead ends, so reaching the
  // goal within the limit is not asserted there).
  const struct {
    int obstacles;
    std::uint64_t seed;
    double limit;
    bool must_reach;
  } cases[] = {{249, 1, 60.0, true}, {249, 2, 60.0, true}, {249, 3, 60.0, true}, {499, 1, 30.0, false},
               {499, 2, 30.0, false}};
  for (const auto& c : cases) {
    const Vec3 start = kStart, goal = kGoal;
    const ObstacleWorld world = cornerForest(c.obstacles, c.seed);
    const KinematicFlight f = flyKinematic<KinoJss<Band>>(world, start, goal, Vec3(0, 2, 0), c.limit);
    std::printf("  %d trunks seed %llu: %s in %.2f s (%.2f m/s), %d replans (%d failed), min clearance %.3f m\n",
                c.obstacles, static_cast<unsigned long long>(c.seed), f.reached ? "reached" : "NOT reached", f.time,
                f.reached ? (goal - start).norm() / f.time : 0.0, f.replans, f.failed, f.min_clearance);
    if (c.must_reach) {
      EXPECT_TRUE(f.reached) << c.obstacles << " seed " << c.seed;
    }
    EXPECT_GT(f.min_clearance, 0.45 - 0.1) << c.obstacles << " seed " << c.seed;
    // An emergency brake happens when a trunk seen late puts the committed route's
    // start inside its inflation (known free space turns inflated-occupied): rare, not
    // impossible; seed 2 has 3 in 73 replans since G' follows the way round walls.
    EXPECT_LE(20 * f.emergency, f.replans) << c.obstacles << " seed " << c.seed;
  }
}

TEST(LocalPlanner, PrepareThenReplanGivesTheSamePlansAsReplanAlone) {
  // Two planners on two maps fed the same scans: one replans in one call, the other
  // chooses G' with prepare() first (as the Pipeline does a step earlier). Every plan
  // must be the same; a prepare() for other inputs must be ignored.
  const Vec3 start = kStart, goal = kGoal;
  const ObstacleWorld world = cornerForest(249, 2);
  VoxelMap map_a(mapParams()), map_b(mapParams());
  const Band band_a(map_a, 1.0, 2.4), band_b(map_b, 1.0, 2.4);
  DepthSensorParams dp;
  dp.width = 80;
  dp.height = 60;
  DepthSensor sensor(dp);
  LocalPlanner<Band, KinoJss<Band>> alone(band_a, searchParams()), split(band_b, searchParams());
  const Vec3 e_f(0, 2, 0);
  RouteSample x{start, Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  double yaw = std::atan2(goal.y() - start.y(), goal.x() - start.x());
  int replans = 0, prepared_guides = 0;
  const double dt = 0.05;
  for (int step = 0; step * dt < 25.0 && (x.p - goal).norm() > 0.5; ++step) {
    const double t = step * dt;
    if (step % 2 == 0) {
      const Vec3 to = alone.plan().look - x.p;
      if (alone.hasCommitted() && to.head<2>().norm() > 0.5) yaw = std::atan2(to.y(), to.x());
      look(world, sensor, map_a, x.p, yaw);
      look(world, sensor, map_b, x.p, yaw);
    }
    ASSERT_EQ(alone.replanDue(t), split.replanDue(t)) << "t " << t;
    if (alone.replanDue(t)) {
      const KinoState s{x.p, x.v};
      if (replans % 3 == 2) split.prepare(t + dt, s, goal);  // another time: must be ignored
      split.prepare(t, s, goal);
      if (replans % 3 == 1) split.prepare(t, s, goal + Vec3(1, 0, 0));  // replaced by other inputs
      const LocalPlan& a = alone.replan(t, s, goal, e_f);
      const LocalPlan& b = split.replan(t, s, goal, e_f);
      ++replans;
      if (replans % 3 != 2) prepared_guides += b.stats.guide_searches;
      ASSERT_EQ(a.status, b.status) << "t " << t << ": " << a.message << " / " << b.message;
      ASSERT_EQ(a.local_goal, b.local_goal) << "t " << t;
      ASSERT_EQ(a.stats.guide_status, b.stats.guide_status) << "t " << t;
      ASSERT_EQ(a.stats.guide_searches, b.stats.guide_searches) << "t " << t;
      ASSERT_EQ(a.stats.goal_moved, b.stats.goal_moved) << "t " << t;
      ASSERT_EQ(a.committed.duration(), b.committed.duration()) << "t " << t;
      for (double u = 0.0; u <= a.committed.duration(); u += 0.1)
        ASSERT_EQ(a.committed.sample(u).p, b.committed.sample(u).p) << "t " << t << " u " << u;
    }
    x = alone.committedReference(t + dt);
  }
  EXPECT_GT(replans, 15);
  EXPECT_GT(prepared_guides, 5);  // the guide did run in the prepared replans
}

TEST(LocalPlanner, AWallAppearingAheadStopsTheVehicleInKnownFreeSpace) {
  // A wall across the whole world, 12 m ahead: unknown until the camera sees it.
  ObstacleWorld world(Aabb{Vec3(-30, -30, -1), Vec3(30, 30, 5)});
  ASSERT_TRUE(world.addBox(Box{Vec3(12, -30, -1), Vec3(12.3, 30, 5)}));
  const KinematicFlight f = flyKinematic<KinoJss<Band>>(world, Vec3(0, 0, 1.5), Vec3(25, 0, 1.5), Vec3::Zero(), 20.0);
  EXPECT_FALSE(f.reached);
  EXPECT_GT(f.min_clearance, 0.45 - 0.1) << "stopped short of the wall";
  EXPECT_EQ(f.emergency, 0) << "the committed route always had a safe stop";
}

TEST(LocalPlanner, WorksWithTheKinoRsBaselineToo) {
  const ObstacleWorld world = cornerForest(149, 5);
  const KinematicFlight f = flyKinematic<KinoRs<Band>>(world, kStart, kGoal, Vec3::Zero());
  EXPECT_TRUE(f.reached) << f.replans << " replans, " << f.failed << " failed";
  EXPECT_GT(f.min_clearance, 0.45 - 0.1);
}

/// Wu et al.'s baseline (KinoRs with e_f): the whole route is the prefix of every
/// committed route, and checkSafe() holds committed routes to the commanded limit
/// |a - e_f| <= a_max. A disturbance-blind KinoRs limits the kinematic |a| instead, so
/// under a 2 m/s^2 wind its whole routes need up to a_max + |e_f|; every commit point H
/// past the first such segment then fails, H stays at the plan start and the vehicle
/// brakes into its safe routes at every replan (the Table II row: 0.5 m/s). With
/// KinoRsParams::disturbance_aware the input grid is the commanded acceleration.
TEST(LocalPlanner, DisturbanceAwareKinoRsWholeRoutesAreCommittableUnderWind) {
  const Vec3 e_f(0, 2, 0);
  SearchParams sp = searchParams();
  sp.kino_rs.disturbance_aware = true;
  // A known empty world: the whole route is safe to its end, so it is committed whole
  // exactly when it meets the commanded limit.
  {
    ObstacleWorld world(Aabb{Vec3(-30, -30, -1), Vec3(30, 30, 5)});
    VoxelMap map(mapParams());
    ASSERT_TRUE(map.recenter(Vec3(0, 0, 1.5)));
    map.loadWorld(world);
    const Band band(map, 1.0, 2.4);
    LocalPlanner<Band, KinoRs<Band>> planner(band, sp);
    const LocalPlan& plan = planner.replan(0.0, KinoState{Vec3(0, 0, 1.5), Vec3::Zero()}, Vec3(25, 0, 1.5), e_f);
    ASSERT_EQ(plan.status, Status::kOk) << plan.message;
    EXPECT_LE(plan.whole.maxCommandedAcceleration(), sp.a_max * (1.0 + 1e-6));
    EXPECT_NEAR(plan.t_commit_end, plan.whole.duration(), 1e-9) << "committed whole";
    EXPECT_NEAR((plan.committed.endPosition() - plan.local_goal).norm(), 0.0, 1e-6);
    EXPECT_LE(plan.stats.expanded, static_cast<std::size_t>(sp.max_expansions));
  }
  // One scan into a forest: H lies beyond the commit lead, so the next replan is not
  // due at once, and the committed route meets the commanded limit.
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    PartlySeen s(249, seed);
    LocalPlanner<Band, KinoRs<Band>> planner(s.band, sp);
    const LocalPlan& plan = planner.replan(0.0, KinoState{s.start, Vec3::Zero()}, s.goal, e_f);
    ASSERT_EQ(plan.status, Status::kOk) << "seed " << seed << ": " << plan.message;
    EXPECT_LE(plan.whole.maxCommandedAcceleration(), sp.a_max * (1.0 + 1e-6)) << "seed " << seed;
    EXPECT_TRUE(planner.checkSafe(plan.committed, s.start)) << "seed " << seed;
    EXPECT_GT(plan.t_commit_end, planner.options().commit_lead) << "seed " << seed;
  }
}

TEST(LocalPlanner, SafeRouteSearchesUseKnownSpaceTheirBoundAndNoGuideUnlessAsked) {
  SearchParams search = searchParams();
  search.unknown_is_free = true;
  search.max_expansions = 0;  // unbounded: the safe searches take safe_max_expansions
  const SearchParams off = detail::safeSearchParams(search, 800, false);
  EXPECT_FALSE(off.unknown_is_free);
  EXPECT_EQ(off.max_expansions, 800u);
  EXPECT_EQ(off.kino_jss.guide_cell_voxels, 0);
  EXPECT_EQ(off.kino_jss.escape_motions, search.kino_jss.escape_motions);  // the other stages stay
  const SearchParams on = detail::safeSearchParams(search, 800, true);
  EXPECT_EQ(on.kino_jss.guide_cell_voxels, search.kino_jss.guide_cell_voxels);
  EXPECT_GT(on.kino_jss.guide_cell_voxels, 0);
  search.max_expansions = 300;  // a tighter caller bound wins
  EXPECT_EQ(detail::safeSearchParams(search, 800, false).max_expansions, 300u);
  EXPECT_TRUE(LocalPlannerOptions{}.validate());
  EXPECT_FALSE(LocalPlannerOptions{}.safe_guide);
}

}  // namespace
}  // namespace kinojgm
