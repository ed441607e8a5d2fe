#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "kinojgm/core/random.hpp"
#include "kinojgm/world.hpp"

namespace kinojgm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// A small mixed world: a forest plus a few boxes, some overhanging the bounds.
ObstacleWorld mixedWorld() {
  ForestParams fp;
  fp.size = Vec3(20, 20, 5);
  fp.num_obstacles = 60;
  fp.full_height = false;
  fp.seed = 42;
  ObstacleWorld world = makeRandomForest(fp).value();
  EXPECT_TRUE(world.addBox({Vec3(-3, -3, 1), Vec3(-1, 2, 2.5)}));
  EXPECT_TRUE(world.addBox({Vec3(8, 8, 0), Vec3(12, 12, 3)}));  // overhangs x, y > 10
  EXPECT_TRUE(world.addBox({Vec3(2, -9, 3.5), Vec3(2.5, -4, 4.5)}));
  return world;
}

TEST(ObstacleWorld, FclCollisionAgreesWithAnalyticGeometryOn10000RandomPoints) {
  const ObstacleWorld world = mixedWorld();
  Rng rng(1);
  int collisions = 0, compared = 0;
  for (int i = 0; i < 10000; ++i) {
    const Vec3 p = rng.uniformVec3(Vec3(-11, -11, -0.5), Vec3(11, 11, 5.5));
    const double r = rng.uniform(0.0, 0.6);
    const double d = world.distance(p);
    if (std::abs(d - r) < 1e-6) continue;  // on the boundary: either answer is right
    ++compared;
    const bool analytic = d <= r;
    EXPECT_EQ(world.collides(p, r), analytic) << "p = " << p.transpose() << " r = " << r << " d = " << d;
    EXPECT_EQ(world.collidesAnalytic(p, r), analytic);
    collisions += analytic;
  }
  EXPECT_GT(compared, 9900);
  EXPECT_GT(collisions, 1000);  // the test exercises both answers
  EXPECT_LT(collisions, 9000);
}

TEST(ObstacleWorld, SignedDistanceIsExactForACylinderAndABox) {
  ObstacleWorld world(Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 5)});
  ASSERT_TRUE(world.addCylinder({Vec2(0, 0), 1.0, 0.0, 2.0}));
  EXPECT_NEAR(world.distance(Vec3(3, 0, 1)), 2.0, 1e-12);       // beside
  EXPECT_NEAR(world.distance(Vec3(0, 0, 1.5)), -0.5, 1e-12);    // inside, nearest the top
  EXPECT_NEAR(world.distance(Vec3(0.5, 0, 4)), 2.0, 1e-12);     // above
  EXPECT_NEAR(world.distance(Vec3(4, 0, 6)), std::hypot(3.0, 4.0), 1e-12);  // off the rim
  ASSERT_TRUE(world.addBox({Vec3(5, 5, 0), Vec3(6, 7, 1)}));
  EXPECT_NEAR(world.distance(Vec3(5.5, 8, 0.5)), 1.0, 1e-12);
  EXPECT_NEAR(world.distance(Vec3(5.5, 6, 0.5)), -0.5, 1e-12);
}

TEST(ObstacleWorld, FclDistanceAgreesWithAnalyticDistanceOutsideObstacles) {
  const ObstacleWorld world = mixedWorld();
  Rng rng(2);
  int compared = 0;
  for (int i = 0; i < 2000; ++i) {
    const Vec3 p = rng.uniformVec3(Vec3(-10, -10, 0.2), Vec3(10, 10, 5));
    const double d = world.distance(p);
    if (d <= 1e-3) continue;
    ++compared;
    EXPECT_NEAR(world.distanceFcl(p), d, 1e-4 + 1e-4 * d) << p.transpose();
  }
  EXPECT_GT(compared, 1000);
}

TEST(ObstacleWorld, TruncatedDistanceEqualsTheFullScanCappedAtTheLimit) {
  const ObstacleWorld world = mixedWorld();
  Rng rng(3);
  for (int i = 0; i < 5000; ++i) {
    const Vec3 p = rng.uniformVec3(Vec3(-14, -14, -1), Vec3(14, 14, 6));
    const double cap = rng.uniform(0.0, 3.0);
    EXPECT_DOUBLE_EQ(world.distance(p, cap), std::min(world.distance(p), cap)) << p.transpose();
  }
}

TEST(ObstacleWorld, RaycastEqualsBruteForceAndAFineMarch) {
  const ObstacleWorld world = mixedWorld();
  Rng rng(4);
  int hits = 0;
  for (int i = 0; i < 10000; ++i) {
    const Vec3 o = rng.uniformVec3(Vec3(-12, -12, -0.5), Vec3(12, 12, 5.5));
    Vec3 d = rng.normalVec3(1.0);
    if (i % 10 == 0) d = Vec3(0, 0, i % 20 == 0 ? 1 : -1);  // vertical rays
    if (i % 10 == 5) d.z() = 0.0;                          // horizontal rays
    const double range = rng.uniform(0.5, 15.0);
    const double t = world.raycast(o, d, range);
    const double ref = world.raycastBruteForce(o, d, range);
    if (std::isinf(ref)) {
      EXPECT_TRUE(std::isinf(t));
    } else {
      EXPECT_NEAR(t, ref, 1e-12);
      ++hits;
    }
  }
  EXPECT_GT(hits, 2000);
  // The brute force itself against a 1 mm march on the analytic distance.
  for (int i = 0; i < 300; ++i) {
    const Vec3 o = rng.uniformVec3(Vec3(-10, -10, 0.1), Vec3(10, 10, 5));
    const Vec3 d = rng.normalVec3(1.0).normalized();
    const double range = 6.0;
    double march = kInf;
    for (double s = 0.0; s <= range; s += 1e-3) {
      if (world.distance(o + s * d) <= 0.0) {
        march = s;
        break;
      }
    }
    const double t = world.raycast(o, d, range);
    if (std::isinf(march)) {
      // The march may step over a sliver thinner than 1 mm; a hit must still be a
      // surface point.
      if (!std::isinf(t)) {
        EXPECT_NEAR(world.distance(o + t * d), 0.0, 1e-9);
      }
    } else {
      EXPECT_NEAR(t, march, 1e-3);
    }
  }
}

TEST(ObstacleWorld, SegmentCollisionIsConservativeWithinItsStatedFraction) {
  const ObstacleWorld world = mixedWorld();
  Rng rng(5);
  int collide = 0;
  for (int i = 0; i < 400; ++i) {
    const Vec3 a = rng.uniformVec3(Vec3(-9, -9, 0.5), Vec3(9, 9, 4.5));
    const Vec3 b = a + rng.normalVec3(1.5);
    const double r = rng.uniform(0.1, 0.4);
    const bool hit = world.segmentCollides(a, b, r);
    // Dense reference: 2000 samples with the analytic (exact) sphere test.
    bool dense_full = false, dense_shrunk = false;
    for (int k = 0; k <= 2000; ++k) {
      const Vec3 p = a + (b - a) * (k / 2000.0);
      const double d = world.distance(p);
      dense_full |= d <= r;
      dense_shrunk |= d <= (1.0 - ObstacleWorld::kSegmentMinStepFraction) * r;
    }
    if (!hit) {
      EXPECT_FALSE(dense_shrunk) << "missed a collision deeper than the stated fraction";
    } else {
      EXPECT_TRUE(dense_full);
    }
    collide += hit;
  }
  EXPECT_GT(collide, 40);
  EXPECT_LT(collide, 360);
}

TEST(ObstacleWorld, BadInputIsRejectedOrAnsweredConservatively) {
  ObstacleWorld world(Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 5)});
  EXPECT_EQ(world.addCylinder({Vec2(0, 0), -1.0, 0, 1}).status(), Status::kInvalidArgument);
  EXPECT_EQ(world.addCylinder({Vec2(std::nan(""), 0), 1.0, 0, 1}).status(), Status::kInvalidArgument);
  EXPECT_EQ(world.addCylinder({Vec2(0, 0), 1.0, 2, 1}).status(), Status::kInvalidArgument);
  EXPECT_EQ(world.addCylinder({Vec2(50, 0), 1.0, 0, 1}).status(), Status::kOutOfBounds);
  EXPECT_EQ(world.addBox({Vec3(0, 0, 0), Vec3(0, 1, 1)}).status(), Status::kInvalidArgument);
  EXPECT_EQ(world.numObstacles(), 0u);
  EXPECT_FALSE(world.collides(Vec3(0, 0, 1), 0.5));
  EXPECT_TRUE(std::isinf(world.distance(Vec3(0, 0, 1))));
  const Vec3 nan3(std::nan(""), 0, 0);
  EXPECT_TRUE(world.collides(nan3, 0.1));
  EXPECT_TRUE(world.segmentCollides(nan3, Vec3::Zero(), 0.1));
  EXPECT_TRUE(std::isnan(world.distance(nan3)));
  ASSERT_TRUE(world.addCylinder({Vec2(0, 0), 1.0, 0, 5}));
  EXPECT_TRUE(std::isinf(world.raycast(Vec3(5, 0, 1), Vec3::Zero(), 10)));
  EXPECT_TRUE(std::isinf(world.raycast(Vec3(5, 0, 1), nan3, 10)));
  EXPECT_TRUE(std::isinf(world.raycast(Vec3(5, 0, 1), Vec3(-1, 0, 0), -1)));
  EXPECT_NEAR(world.raycast(Vec3(5, 0, 1), Vec3(-2, 0, 0), 10), 4.0, 1e-12);
  EXPECT_EQ(world.raycast(Vec3(0, 0, 1), Vec3(1, 0, 0), 10), 0.0);  // from inside
  EXPECT_THROW(ObstacleWorld(Aabb{Vec3(0, 0, 0), Vec3(0, 1, 1)}), std::invalid_argument);
}

TEST(ObstacleWorld, CopiesAreIndependentAndAnswerAlike) {
  ObstacleWorld a = mixedWorld();
  ObstacleWorld b = a;
  ASSERT_TRUE(b.addCylinder({Vec2(0, 0), 0.5, 0, 5}));
  EXPECT_EQ(b.numObstacles(), a.numObstacles() + 1);
  Rng rng(6);
  for (int i = 0; i < 500; ++i) {
    const Vec3 p = rng.uniformVec3(Vec3(-10, -10, 0), Vec3(10, 10, 5));
    if ((p.head<2>()).norm() < 1.2) continue;
    EXPECT_EQ(a.collides(p, 0.3), b.collides(p, 0.3));
  }
}

TEST(Forest, SameSeedGivesTheSameForestAndDifferentSeedsDiffer) {
  ForestParams p;
  p.num_obstacles = 149;
  const ObstacleWorld a = makeRandomForest(p).value();
  const ObstacleWorld b = makeRandomForest(p).value();
  p.seed = 2;
  const ObstacleWorld c = makeRandomForest(p).value();
  ASSERT_EQ(a.cylinders().size(), 149u);
  ASSERT_EQ(b.cylinders().size(), 149u);
  bool differs = false;
  for (std::size_t i = 0; i < a.cylinders().size(); ++i) {
    EXPECT_EQ(a.cylinders()[i].center_xy, b.cylinders()[i].center_xy);
    EXPECT_EQ(a.cylinders()[i].radius, b.cylinders()[i].radius);
    differs |= a.cylinders()[i].center_xy != c.cylinders()[i].center_xy;
  }
  EXPECT_TRUE(differs);
}

TEST(Forest, RespectsItsParameters) {
  for (const int n : {499, 249, 149}) {
    ForestParams p;
    p.num_obstacles = n;
    p.clear_zones = {Vec3(-18, -18, 2), Vec3(18, 18, 2)};
    const auto world = makeRandomForest(p);
    ASSERT_TRUE(world) << world;
    EXPECT_EQ(world->cylinders().size(), static_cast<std::size_t>(n));
    ASSERT_EQ(world->boxes().size(), 1u);  // the floor
    EXPECT_EQ(world->bounds().min, Vec3(-20, -20, 0));
    EXPECT_EQ(world->bounds().max, Vec3(20, 20, 5));
    for (const Cylinder& c : world->cylinders()) {
      EXPECT_GE(c.radius, p.radius_min);
      EXPECT_LE(c.radius, p.radius_max);
      EXPECT_TRUE(world->bounds().contains(Vec3(c.center_xy.x(), c.center_xy.y(), 1)));
      EXPECT_EQ(c.z_min, 0.0);
      EXPECT_EQ(c.z_max, 5.0);
      for (const Vec3& z : p.clear_zones) EXPECT_GE((z.head<2>() - c.center_xy).norm() - c.radius, p.clear_radius);
    }
    for (const Vec3& z : p.clear_zones) EXPECT_FALSE(world->collides(z, 1.9));
  }
  ForestParams gap;
  gap.num_obstacles = 100;
  gap.min_gap = 1.0;
  const auto spaced = makeRandomForest(gap);
  ASSERT_TRUE(spaced);
  const auto& cs = spaced->cylinders();
  for (std::size_t i = 0; i < cs.size(); ++i)
    for (std::size_t j = i + 1; j < cs.size(); ++j)
      EXPECT_GE((cs[i].center_xy - cs[j].center_xy).norm() - cs[i].radius - cs[j].radius, 1.0);
}

TEST(Forest, InvalidOrImpossibleParametersGiveAStatus) {
  ForestParams p;
  p.radius_min = 0.9;  // > radius_max
  EXPECT_EQ(makeRandomForest(p).status(), Status::kInvalidArgument);
  p = {};
  p.num_obstacles = -1;
  EXPECT_EQ(makeRandomForest(p).status(), Status::kInvalidArgument);
  p = {};
  p.size = Vec3(4, 4, 5);
  p.num_obstacles = 50;
  p.min_gap = 2.0;
  p.max_attempts_per_obstacle = 50;
  const auto r = makeRandomForest(p);
  EXPECT_EQ(r.status(), Status::kInfeasible);
  EXPECT_FALSE(r.message().empty());
}

TEST(DepthSensor, ReturnsLieOnSurfacesAndNoReturnsLieBeyondRange) {
  const ObstacleWorld world = mixedWorld();
  DepthSensor sensor;
  DepthScan scan;
  Rng rng(8);
  for (int pose = 0; pose < 5; ++pose) {
    Vec3 p = rng.uniformVec3(Vec3(-8, -8, 1), Vec3(8, 8, 4));
    while (world.distance(p) < 0.3) p = rng.uniformVec3(Vec3(-8, -8, 1), Vec3(8, 8, 4));
    const Quat q(Eigen::AngleAxisd(rng.uniform(-kPi, kPi), Vec3::UnitZ()));
    ASSERT_TRUE(sensor.scan(world, p, q, &scan));
    ASSERT_EQ(scan.points_W.size(), 160u * 120u);
    std::size_t returns = 0;
    for (std::size_t i = 0; i < scan.points_W.size(); ++i) {
      const double range = (scan.points_W[i] - p).norm();
      if (range <= 5.0 + 1e-9) {
        ++returns;
        EXPECT_NEAR(world.distance(scan.points_W[i]), 0.0, 1e-9);
      } else {
        EXPECT_NEAR(range, 10.0, 1e-9);
        EXPECT_TRUE(std::isinf(world.raycast(p, scan.points_W[i] - p, 5.0)));
      }
    }
    EXPECT_EQ(returns, scan.num_returns);
  }
}

TEST(DepthSensor, FieldOfViewAndMountingAreHonoured) {
  DepthSensor sensor;
  const auto& dirs = sensor.rayDirections();
  double max_az = 0, max_el = 0;
  for (const Vec3& d : dirs) {
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    EXPECT_GT(d.x(), 0.0);
    max_az = std::max(max_az, std::abs(std::atan2(d.y(), d.x())));
    max_el = std::max(max_el, std::abs(std::atan2(d.z(), d.x())));
  }
  EXPECT_LT(max_az, 45.0 * kPi / 180.0);
  EXPECT_GT(max_az, 44.0 * kPi / 180.0);
  EXPECT_LT(max_el, 30.0 * kPi / 180.0);
  EXPECT_GT(max_el, 29.0 * kPi / 180.0);

  // A wall 3 m ahead along world +y, 4 m wide, is seen when the body yaws +90 deg
  // (rays within atan(2 / 3) = 33.7 deg of the axis hit it) and not at identity.
  ObstacleWorld world(Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 5)});
  ASSERT_TRUE(world.addBox({Vec3(-2, 3, 0), Vec3(2, 4, 5)}));
  DepthScan scan;
  ASSERT_TRUE(sensor.scan(world, Vec3(0, 0, 2), Quat(Eigen::AngleAxisd(kPi / 2, Vec3::UnitZ())), &scan));
  std::size_t expected = 0;
  for (const Vec3& d : dirs) expected += std::abs(d.y() / d.x()) <= 2.0 / 3.0;
  EXPECT_NEAR(static_cast<double>(scan.num_returns), static_cast<double>(expected), 0.01 * expected);
  EXPECT_GT(scan.num_returns, dirs.size() / 2);
  ASSERT_TRUE(sensor.scan(world, Vec3(0, 0, 2), Quat::Identity(), &scan));
  EXPECT_EQ(scan.num_returns, 0u);

  DepthSensorParams lidar;
  lidar.model = SensorModel::kSpherical;
  lidar.hfov = 2 * kPi;
  lidar.width = 360;
  lidar.height = 16;
  lidar.vfov = 30.0 * kPi / 180.0;
  DepthSensor omni(lidar);
  ASSERT_TRUE(omni.scan(world, Vec3(0, 0, 2), Quat::Identity(), &scan));
  EXPECT_GT(scan.num_returns, 0u);
  EXPECT_LT(scan.num_returns, scan.points_W.size() / 2);
}

TEST(DepthSensor, NoiseIsSeededAndBadPosesAreRejected) {
  ObstacleWorld world(Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 5)});
  ASSERT_TRUE(world.addBox({Vec3(3, -5, 0), Vec3(4, 5, 5)}));
  DepthSensorParams p;
  p.range_noise_sigma = 0.02;
  DepthSensor a(p), b(p);
  DepthScan sa, sb;
  ASSERT_TRUE(a.scan(world, Vec3(0, 0, 2), Quat::Identity(), &sa));
  ASSERT_TRUE(b.scan(world, Vec3(0, 0, 2), Quat::Identity(), &sb));
  ASSERT_EQ(sa.points_W.size(), sb.points_W.size());
  double spread = 0;
  for (std::size_t i = 0; i < sa.points_W.size(); ++i) {
    EXPECT_EQ(sa.points_W[i], sb.points_W[i]);
    spread = std::max(spread, std::abs(world.distance(sa.points_W[i])));
  }
  EXPECT_GT(spread, 0.01);
  const Quat bad(std::nan(""), 0, 0, 0);
  EXPECT_EQ(a.scan(world, Vec3(0, 0, 2), bad, &sa).status(), Status::kInvalidArgument);
  EXPECT_TRUE(sa.points_W.empty());
  DepthSensorParams wide;
  wide.hfov = kPi;
  EXPECT_THROW(DepthSensor{wide}, std::invalid_argument);
}

TEST(WorldStats, FootprintMatchesTheCylinderAreaWhenTheyDoNotOverlap) {
  ForestParams p;
  p.num_obstacles = 50;
  p.min_gap = 0.5;
  const ObstacleWorld world = makeRandomForest(p).value();
  double area = 0;
  for (const Cylinder& c : world.cylinders()) area += kPi * c.radius * c.radius;
  const WorldStats s = computeStats(world);
  EXPECT_EQ(s.cylinders, 50u);
  EXPECT_NEAR(s.footprint_fraction, area / 1600.0, 0.002);
}


// ---------------------------------------------------------------------------
// Issue 10: the bin-grid resource limit.

TEST(ObstacleWorld, BoundsNeedingTooManyBinsThrowInvalidArgumentNotBadAlloc) {
  // 1e6 m (bad_alloc before), 1e9 m (length_error) and 1e10 m (an undefined cast
  // of 2e10 to int) all name the limit.
  for (double half : {5e5, 5e8, 5e9}) {
    try {
      ObstacleWorld w(Aabb{Vec3(-half, -half, 0), Vec3(half, half, 5)});
      ADD_FAILURE() << "no exception for half-size " << half;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("kMaxBins"), std::string::npos) << e.what();
    }
  }
  // The same bounds with bins to match are fine (2000 x 2000 bins of 500 m).
  ObstacleWorld coarse(Aabb{Vec3(-5e5, -5e5, 0), Vec3(5e5, 5e5, 5)}, 500.0);
  EXPECT_TRUE(coarse.addCylinder({Vec2(0, 0), 1.0, 0, 5}));
  EXPECT_TRUE(coarse.collides(Vec3(0.5, 0, 1), 0.1));
  EXPECT_THROW(ObstacleWorld(Aabb{Vec3(0, 0, 0), Vec3(1, 1, 1)}, std::nan("")), std::invalid_argument);
}

TEST(ObstacleWorld, AnObstacleReachingFarBeyondTheBoundsIsAStatusAndAddsNothing) {
  ObstacleWorld world(Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 5)});
  ASSERT_TRUE(world.addCylinder({Vec2(0, 0), 1.0, 0, 5}));
  // Footprints of 2e9 m and 1e300 m overlap the bounds but would need a bin grid
  // of 4e18 bins or more (std::length_error / bad_alloc before).
  const Check c = world.addCylinder({Vec2(0, 0), 1e9, 0, 5});
  EXPECT_EQ(c.status(), Status::kOutOfBounds);
  EXPECT_NE(c.message().find("kMaxBins"), std::string::npos) << c.message();
  EXPECT_EQ(world.addBox({Vec3(-1e300, -1, 0), Vec3(1e300, 1, 1)}).status(), Status::kOutOfBounds);
  EXPECT_EQ(world.addBox({Vec3(-1, -1, 0), Vec3(1, 2e9, 1)}).status(), Status::kOutOfBounds);
  EXPECT_EQ(world.numObstacles(), 1u);
  EXPECT_EQ(world.cylinders().size(), 1u);
  EXPECT_TRUE(world.boxes().empty());
  // The world still answers as before.
  EXPECT_TRUE(world.collides(Vec3(0.5, 0, 1), 0.1));
  EXPECT_FALSE(world.collides(Vec3(5, 5, 1), 0.1));
  EXPECT_NEAR(world.raycast(Vec3(5, 0, 1), Vec3(-1, 0, 0), 10), 4.0, 1e-12);
  // A moderate overhang still grows the grid and is found by every query.
  ASSERT_TRUE(world.addBox({Vec3(8, -2, 0), Vec3(40, 2, 1)}));
  EXPECT_TRUE(world.collides(Vec3(30, 0, 0.5), 0.1));
  EXPECT_NEAR(world.raycast(Vec3(20, 5, 0.5), Vec3(0, -1, 0), 10), 3.0, 1e-12);
  EXPECT_EQ(world.raycast(Vec3(20, 5, 0.5), Vec3(0, -1, 0), 10), world.raycastBruteForce(Vec3(20, 5, 0.5), Vec3(0, -1, 0), 10));
}

}  // namespace
}  // namespace kinojgm
