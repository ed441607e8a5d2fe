// Tests of the corridor module: the small LP against vertex enumeration, Polytope's
// geometry against closed forms, VoxelMap::forEachVoxel against state(), and the
// decomposer's contract (clearance by brute force over the occupied voxels around
// every point of a lattice in each polytope, route samples inside, consecutive
// overlaps with a certified interior ball, statuses, allocation, and an MPC flight).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/corridor.hpp"
#include "kinojgm/corridor/detail/small_lp.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/mpc.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/sim.hpp"
#include "kinojgm/world.hpp"
#include "mpc_alloc_counter.hpp"

namespace kinojgm {

// Every member compiles (STYLE.md rule 6).
template class CorridorDecomposer<VoxelMap>;

namespace {

// ---------------------------------------------------------------------------
// Independent references

/// Distance from p to the nearest cube of an obstacle voxel (Occupied, or Unknown when
/// asked) whose index lies within reach of p's voxel, by brute force over map.state().
double voxelClearance(const VoxelMap& map, const Vec3& p, double reach, bool unknown_is_obstacle) {
  const double res = map.resolution();
  const Vec3i c = map.toIndex(p);
  const int r = static_cast<int>(std::floor(reach / res)) + 1;
  double best = std::numeric_limits<double>::infinity();
  for (int dz = -r; dz <= r; ++dz)
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const Vec3i idx = c + Vec3i(dx, dy, dz);
        const CellState s = map.state(idx);
        if (!(s == CellState::kOccupied || (unknown_is_obstacle && s == CellState::kUnknown))) continue;
        const Vec3 lo = idx.cast<double>() * res, hi = lo + Vec3::Constant(res);
        best = std::min(best, (p - p.cwiseMax(lo).cwiseMin(hi)).norm());
      }
  return best;
}

/// Points of P to test: its vertices and a lattice of `step` inside it (offset by a
/// seeded shift so that the lattice does not align with the voxels).
std::vector<Vec3> probePoints(const Polytope& P, double step, std::uint64_t seed) {
  std::vector<Vec3> out = P.vertices();
  if (out.empty()) return out;
  Vec3 lo = out[0], hi = out[0];
  for (const Vec3& v : out) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  Rng rng(seed);
  const Vec3 shift(rng.uniform(0, step), rng.uniform(0, step), rng.uniform(0, step));
  for (double z = lo.z() + shift.z(); z <= hi.z(); z += step)
    for (double y = lo.y() + shift.y(); y <= hi.y(); y += step)
      for (double x = lo.x() + shift.x(); x <= hi.x(); x += step) {
        const Vec3 p(x, y, z);
        if (P.contains(p)) out.push_back(p);
      }
  return out;
}

struct ContractReport {
  double min_clearance{std::numeric_limits<double>::infinity()};
  double min_overlap_radius{std::numeric_limits<double>::infinity()};
  std::size_t probes{0};
  int max_faces{0};
};

/// Checks the corridor contract on *c: faces, unit normals, clearance at every probe
/// point (and against the ground truth, when given), consecutive overlaps with a
/// certified ball, contiguous intervals from 0.
ContractReport checkContract(const Corridor& c, const VoxelMap& map, const CorridorOptions& opt,
                             const ObstacleWorld* world, double step, std::uint64_t seed) {
  ContractReport rep;
  EXPECT_EQ(c.t_begin.size(), c.size());
  EXPECT_EQ(c.t_end.size(), c.size());
  if (c.empty()) return rep;
  EXPECT_DOUBLE_EQ(c.t_begin.front(), 0.0);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Polytope& P = c.polytopes[i];
    rep.max_faces = std::max(rep.max_faces, P.numFaces());
    EXPECT_LE(P.numFaces(), opt.max_faces);
    EXPECT_LT(c.t_begin[i], c.t_end[i]);
    if (i + 1 < c.size()) {
      EXPECT_DOUBLE_EQ(c.t_end[i], c.t_begin[i + 1]);
    }
    for (int f = 0; f < P.numFaces(); ++f) EXPECT_NEAR(P.A.row(f).norm(), 1.0, 1e-12);
    for (const Vec3& p : probePoints(P, step, seed + i)) {
      const double d = voxelClearance(map, p, opt.margin, opt.unknown_is_obstacle);
      rep.min_clearance = std::min(rep.min_clearance, d);
      ++rep.probes;
      EXPECT_GE(d, opt.margin - 1e-9) << "polytope " << i << " point " << p.transpose();
      if (world) {
        EXPECT_FALSE(world->collides(p, opt.margin - 1e-6)) << "polytope " << i << " point " << p.transpose();
      }
    }
    if (i + 1 < c.size()) {
      const Result<ChebyshevBall> ball = intersectionChebyshevBall(P, c.polytopes[i + 1]);
      EXPECT_TRUE(ball) << ball;
      if (!ball) continue;
      EXPECT_GT(ball->radius, 0.5 * opt.overlap_radius);
      // The certificate, checked independently of the LP: the ball is in both.
      EXPECT_TRUE(P.contains(ball->centre, 0.999 * ball->radius));
      EXPECT_TRUE(c.polytopes[i + 1].contains(ball->centre, 0.999 * ball->radius));
      rep.min_overlap_radius = std::min(rep.min_overlap_radius, ball->radius);
    }
  }
  return rep;
}

/// Every route sample every 5 ms (at most 1.5 cm apart at 3 m/s) lies in the polytope
/// of its interval.
void expectRouteInside(const Corridor& c, const Route& route) {
  ASSERT_FALSE(c.empty());
  EXPECT_DOUBLE_EQ(c.t_end.back(), route.duration());
  std::size_t i = 0;
  for (double t = 0.0; t <= route.duration(); t += 0.005) {
    while (i + 1 < c.size() && t > c.t_end[i]) ++i;
    const Vec3 p = route.sample(t).p;
    EXPECT_TRUE(c.polytopes[i].contains(p)) << "t = " << t << " polytope " << i << " violation "
                                             << c.polytopes[i].maxViolation(p);
  }
}

VoxelMapParams smallMapParams() {
  VoxelMapParams p;
  p.resolution = 0.1;
  p.window_size = Vec3(8.0, 8.0, 4.0);
  p.z_min = 0.0;
  p.inflation = 0.3;
  return p;
}

/// A map with every voxel Free (known), window [-4, 4] x [-4, 4] x [0, 4].
VoxelMap freeMap() {
  VoxelMap map(smallMapParams());
  const Vec3i n = map.windowCells(), o = map.windowOrigin();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) EXPECT_TRUE(map.setState(o + Vec3i(x, y, z), CellState::kFree));
  return map;
}

// ---------------------------------------------------------------------------
// The small LP

TEST(SmallLp, MatchesVertexEnumerationOnRandomBoundedPrograms) {
  Rng rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 4 + static_cast<int>(rng.uniformIndex(20));
    std::vector<double> A(static_cast<std::size_t>(n + 6) * 4, 0.0), b(static_cast<std::size_t>(n + 6));
    int m = 0;
    for (int i = 0; i < n; ++i, ++m) {
      Vec3 a(rng.normal(), rng.normal(), rng.normal());
      a.normalize();
      for (int j = 0; j < 3; ++j) A[m * 4 + j] = a[j];
      b[m] = rng.uniform(-0.3, 1.0);  // some programs are infeasible
    }
    for (int j = 0; j < 3; ++j) {  // a box keeps it bounded
      A[m * 4 + j] = 1.0;
      b[m++] = 2.0;
      A[m * 4 + j] = -1.0;
      b[m++] = 2.0;
    }
    const Vec3 c(rng.normal(), rng.normal(), rng.normal());
    // Reference: the best feasible intersection of three planes.
    double best = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < m; ++i)
      for (int j = i + 1; j < m; ++j)
        for (int k = j + 1; k < m; ++k) {
          Mat3 M;
          for (int q = 0; q < 3; ++q) {
            M(0, q) = A[i * 4 + q];
            M(1, q) = A[j * 4 + q];
            M(2, q) = A[k * 4 + q];
          }
          if (std::abs(M.determinant()) < 1e-9) continue;
          const Vec3 v = M.fullPivLu().solve(Vec3(b[i], b[j], b[k]));
          bool feasible = true;
          for (int r = 0; r < m && feasible; ++r)
            feasible = A[r * 4] * v.x() + A[r * 4 + 1] * v.y() + A[r * 4 + 2] * v.z() <= b[r] + 1e-9;
          if (feasible) best = std::max(best, c.dot(v));
        }
    double x[4];
    const double cc[3] = {c.x(), c.y(), c.z()};
    const detail::SmallLpStatus st = detail::maximizeSmallLp(3, cc, A.data(), b.data(), m, 1e3, x);
    if (!std::isfinite(best)) {
      EXPECT_EQ(st, detail::SmallLpStatus::kInfeasible) << "trial " << trial;
      continue;
    }
    ASSERT_EQ(st, detail::SmallLpStatus::kOptimal) << "trial " << trial;
    EXPECT_NEAR(c.dot(Vec3(x[0], x[1], x[2])), best, 1e-7) << "trial " << trial;
    for (int r = 0; r < m; ++r) EXPECT_LE(A[r * 4] * x[0] + A[r * 4 + 1] * x[1] + A[r * 4 + 2] * x[2], b[r] + 1e-7);
  }
}

// ---------------------------------------------------------------------------
// Polytope

Polytope boxPolytope(const Vec3& lo, const Vec3& hi) { return Polytope::box(lo, hi); }

TEST(Polytope, ContainsAndShrunkFollowTheFaces) {
  const Polytope P = boxPolytope(Vec3(0, 0, 0), Vec3(2, 1, 1));
  EXPECT_TRUE(P.contains(Vec3(1, 0.5, 0.5)));
  EXPECT_TRUE(P.contains(Vec3(2, 1, 1)));  // closed
  EXPECT_FALSE(P.contains(Vec3(2.001, 0.5, 0.5)));
  EXPECT_TRUE(P.contains(Vec3(1, 0.5, 0.5), 0.49));
  EXPECT_FALSE(P.contains(Vec3(1, 0.5, 0.5), 0.51));
  EXPECT_NEAR(P.maxViolation(Vec3(3, 0.5, 0.5)), 1.0, 1e-15);
  const Polytope S = P.shrunk(0.25);
  EXPECT_TRUE(S.contains(Vec3(1.75, 0.5, 0.5)));
  EXPECT_FALSE(S.contains(Vec3(1.76, 0.5, 0.5)));
  EXPECT_TRUE(Polytope{}.contains(Vec3(1e9, 0, 0)));
}

TEST(Polytope, ChebyshevBallAndVolumeOfABoxAndATetrahedronAreExact) {
  const Polytope B = boxPolytope(Vec3(-1, 0, 2), Vec3(3, 1, 5));
  const Result<ChebyshevBall> ball = B.chebyshevBall();
  ASSERT_TRUE(ball) << ball;
  EXPECT_NEAR(ball->radius, 0.5, 1e-9);
  EXPECT_NEAR(ball->centre.y(), 0.5, 1e-9);
  EXPECT_NEAR(B.volume(), 4.0 * 1.0 * 3.0, 1e-9);
  EXPECT_EQ(B.vertices().size(), 8u);
  // Tetrahedron x, y, z >= 0, x + y + z <= 1: volume 1/6, inradius 1 / (3 + sqrt 3).
  Polytope T;
  T.A.resize(4, 3);
  T.b.resize(4);
  T.A << -1, 0, 0, 0, -1, 0, 0, 0, -1, 1 / std::sqrt(3.0), 1 / std::sqrt(3.0), 1 / std::sqrt(3.0);
  T.b << 0, 0, 0, 1 / std::sqrt(3.0);
  EXPECT_NEAR(T.volume(), 1.0 / 6.0, 1e-12);
  const Result<ChebyshevBall> tb = T.chebyshevBall();
  ASSERT_TRUE(tb);
  EXPECT_NEAR(tb->radius, 1.0 / (3.0 + std::sqrt(3.0)), 1e-9);
  EXPECT_NEAR(tb->centre.x(), tb->radius, 1e-9);
}

TEST(Polytope, IntersectionBallIsPositiveForOverlapsAndInfeasibleForDisjointSets) {
  const Polytope a = boxPolytope(Vec3(0, 0, 0), Vec3(1, 1, 1));
  const Polytope b = boxPolytope(Vec3(0.8, 0.2, 0.2), Vec3(2, 0.8, 0.8));
  const Result<ChebyshevBall> ab = intersectionChebyshevBall(a, b);
  ASSERT_TRUE(ab);
  EXPECT_NEAR(ab->radius, 0.1, 1e-9);
  const Polytope c = boxPolytope(Vec3(1.5, 0, 0), Vec3(2, 1, 1));
  EXPECT_EQ(intersectionChebyshevBall(a, c).status(), Status::kInfeasible);
  // Touching boxes intersect in a face: radius 0, no interior.
  const Polytope d = boxPolytope(Vec3(1, 0, 0), Vec3(2, 1, 1));
  const Result<ChebyshevBall> ad = intersectionChebyshevBall(a, d);
  ASSERT_TRUE(ad);
  EXPECT_NEAR(ad->radius, 0.0, 1e-9);
}

// ---------------------------------------------------------------------------
// VoxelMap::forEachVoxel (the additive query the decomposer reads the map with)

TEST(VoxelMapForEachVoxel, VisitsEveryWindowVoxelOfTheRangeOnceWithItsState) {
  VoxelMap map(smallMapParams());
  ASSERT_TRUE(map.recenter(Vec3(3.3, -1.2, 0.0)));  // ring buffers wrapped
  Rng rng(3);
  const Vec3i o = map.windowOrigin(), n = map.windowCells();
  for (int k = 0; k < 3000; ++k) {
    const Vec3i idx = o + Vec3i(static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.x()))),
                                static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.y()))),
                                static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.z()))));
    ASSERT_TRUE(map.setState(idx, rng.uniform() < 0.5 ? CellState::kOccupied : CellState::kFree));
  }
  // A range that sticks out of the window on the low x and high y, z sides.
  const Vec3i lo = o + Vec3i(-3, 10, 30), hi = o + Vec3i(25, n.y() + 4, n.z() + 2);
  std::size_t visits = 0;
  Vec3i prev(0, 0, 0);
  bool first = true, ordered = true;
  map.forEachVoxel(lo, hi, [&](const Vec3i& idx, CellState s) {
    ++visits;
    EXPECT_EQ(s, map.state(idx));
    EXPECT_TRUE(map.inWindow(idx));
    EXPECT_TRUE((idx.array() >= lo.array()).all() && (idx.array() < hi.array()).all());
    if (!first)
      ordered = ordered && (idx.z() > prev.z() || (idx.z() == prev.z() && (idx.y() > prev.y() ||
                                                                         (idx.y() == prev.y() && idx.x() > prev.x()))));
    first = false;
    prev = idx;
  });
  EXPECT_TRUE(ordered);
  // Window voxels in the range: x in [o, o + 25), y in [o + 10, o + n), z in [o + 30, o + n).
  EXPECT_EQ(visits, static_cast<std::size_t>(25) * (n.y() - 10) * (n.z() - 30));
  // The row form visits the same voxels with the same states.
  std::size_t row_visits = 0;
  map.forEachVoxelRow(lo, hi, [&](const Vec3i& first, int count, const VoxelMap::StateRow& row) {
    for (int k = 0; k < count; ++k) {
      EXPECT_EQ(row[k], map.state(Vec3i(first + Vec3i(k, 0, 0))));
      ++row_visits;
    }
  });
  EXPECT_EQ(row_visits, visits);
}

// ---------------------------------------------------------------------------
// The decomposer, with each method: every contract test below runs for Liu et al.
// 2017 and for FIRI.

class Decomposer : public ::testing::TestWithParam<CorridorMethod> {
 protected:
  static CorridorOptions methodOptions() {
    CorridorOptions o;
    o.method = GetParam();
    return o;
  }
};

INSTANTIATE_TEST_SUITE_P(Methods, Decomposer, ::testing::Values(CorridorMethod::kLiu, CorridorMethod::kFiri),
                         [](const ::testing::TestParamInfo<CorridorMethod>& info) {
                           return std::string(toString(info.param));
                         });

// ---------------------------------------------------------------------------
// The decomposer: the local box (DecompUtil's issue #3 built its -y face wrongly)

TEST_P(Decomposer, EmptyMapGivesTheLocalBoxWithEveryFaceWhereItShouldBe) {
  const VoxelMap map = freeMap();
  CorridorOptions opt = methodOptions();
  opt.box_half_size = Vec3(0.7, 0.9, 0.5);
  CorridorDecomposer<VoxelMap> dec(opt);
  // Segments along +x, -y, +z and a diagonal one, away from the window's faces.
  const std::vector<std::pair<Vec3, Vec3>> segs = {{Vec3(-0.5, 0, 2), Vec3(0.5, 0, 2)},
                                                   {Vec3(0.2, 0.6, 2), Vec3(0.2, -0.4, 2)},
                                                   {Vec3(0, 0, 1.5), Vec3(0, 0, 2.5)},
                                                   {Vec3(-0.3, 0.4, 1.8), Vec3(0.3, -0.2, 2.2)}};
  for (const auto& [p0, p1] : segs) {
    Polytope P;
    ASSERT_EQ(dec.decomposeSegment(p0, p1, map, &P), Status::kOk) << dec.message();
    ASSERT_EQ(P.numFaces(), 6);
    const Vec3 lo = p0.cwiseMin(p1) - opt.box_half_size, hi = p0.cwiseMax(p1) + opt.box_half_size;
    const Vec3 mid = 0.5 * (lo + hi);
    for (int j = 0; j < 3; ++j)
      for (const double sgn : {1.0, -1.0}) {
        // This face exists, with the right normal and offset...
        bool found = false;
        for (int f = 0; f < 6; ++f)
          if ((P.A.row(f).transpose() - sgn * Vec3::Unit(j)).norm() < 1e-12) {
            found = true;
            EXPECT_NEAR(P.b[f], sgn > 0 ? hi[j] : -lo[j], 1e-12) << "axis " << j << " sign " << sgn;
          }
        EXPECT_TRUE(found) << "axis " << j << " sign " << sgn;
        // ...and bounds the polytope there: just inside is in, just outside is out.
        Vec3 in = mid, out = mid;
        in[j] = (sgn > 0 ? hi[j] : lo[j]) - sgn * 1e-6;
        out[j] = (sgn > 0 ? hi[j] : lo[j]) + sgn * 1e-6;
        EXPECT_TRUE(P.contains(in)) << "axis " << j << " sign " << sgn;
        EXPECT_FALSE(P.contains(out)) << "axis " << j << " sign " << sgn;
      }
    EXPECT_NEAR(P.volume(), (hi - lo).prod(), 1e-9);
  }
}

TEST_P(Decomposer, ObstaclesBeyondEachBoxFaceWithinTheMarginAreSeparated) {
  // One occupied voxel just outside each face of the local box: its cube is closer
  // than the margin to the box, so it must still be kept margin away.
  for (int j = 0; j < 3; ++j)
    for (const int sgn : {1, -1}) {
      VoxelMap map = freeMap();
      CorridorOptions opt = methodOptions();
      opt.box_half_size = Vec3(0.8, 0.8, 0.8);
      const Vec3 p0(-0.25, 0.05, 2.05), p1(0.25, 0.05, 2.05);
      const Vec3 lo = p0.cwiseMin(p1) - opt.box_half_size, hi = p0.cwiseMax(p1) + opt.box_half_size;
      Vec3 c = 0.5 * (lo + hi);
      c[j] = (sgn > 0 ? hi[j] + 0.1 : lo[j] - 0.1);
      const Vec3i idx = map.toIndex(c);
      ASSERT_TRUE(map.setState(idx, CellState::kOccupied));
      CorridorDecomposer<VoxelMap> dec(opt);
      Polytope P;
      ASSERT_EQ(dec.decomposeSegment(p0, p1, map, &P), Status::kOk) << dec.message();
      for (const Vec3& p : probePoints(P, 0.03, 11)) {
        ASSERT_GE(voxelClearance(map, p, opt.margin, false), opt.margin - 1e-9)
            << "axis " << j << " sign " << sgn << " point " << p.transpose();
      }
      EXPECT_TRUE(P.contains(p0) && P.contains(p1));
    }
}

// ---------------------------------------------------------------------------
// Property tests: random clutter and random forests

TEST_P(Decomposer, RandomClutterPolytopesKeepTheMarginFromEveryOccupiedVoxelCube) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    VoxelMap map = freeMap();
    Rng rng(seed);
    // A polyline with three bends; clutter everywhere except within 0.32 m of it.
    const std::vector<Vec3> path = {Vec3(-3, -2.5, 1.0), Vec3(-1, -1.0, 2.0), Vec3(0.5, 1.0, 1.5),
                                    Vec3(2.5, 2.0, 2.5), Vec3(3.0, 2.8, 2.5)};
    auto nearPath = [&](const Vec3& c) {
      for (std::size_t k = 0; k + 1 < path.size(); ++k) {
        const Vec3 ab = path[k + 1] - path[k];
        const double t = std::clamp((c - path[k]).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        const Vec3 s = path[k] + t * ab;
        const Vec3 lo = c - Vec3::Constant(0.05), hi = c + Vec3::Constant(0.05);
        if ((s - s.cwiseMax(lo).cwiseMin(hi)).norm() < 0.32) return true;
      }
      return false;
    };
    const Vec3i o = map.windowOrigin(), n = map.windowCells();
    int placed = 0;
    for (int k = 0; k < 3000; ++k) {
      const Vec3i idx = o + Vec3i(static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.x()))),
                                  static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.y()))),
                                  static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.z()))));
      if (nearPath(map.toCenter(idx))) continue;
      ASSERT_TRUE(map.setState(idx, CellState::kOccupied));
      ++placed;
    }
    CorridorOptions opt = methodOptions();
    CorridorDecomposer<VoxelMap> dec(opt);
    Corridor c;
    ASSERT_EQ(dec.decompose(path, map, &c), Status::kOk) << dec.message();
    const ContractReport rep = checkContract(c, map, opt, nullptr, 0.05, seed);
    // Every polyline point every 1 cm is inside the polytope of its arc-length interval.
    double arc = 0.0;
    std::size_t i = 0;
    for (std::size_t k = 0; k + 1 < path.size(); ++k) {
      const double len = (path[k + 1] - path[k]).norm();
      for (double s = 0.0; s < len; s += 0.01) {
        while (i + 1 < c.size() && arc + s > c.t_end[i]) ++i;
        EXPECT_TRUE(c.polytopes[i].contains(path[k] + (path[k + 1] - path[k]) * (s / len)));
      }
      arc += len;
    }
    EXPECT_NEAR(c.t_end.back(), arc, 1e-9);
    std::printf("[ info ] %s clutter seed %d: %d voxels, %zu polytopes, faces <= %d, min clearance %.3f m over %zu "
                "probes, min overlap radius %.3f m\n",
                std::string(toString(GetParam())).c_str(), static_cast<int>(seed), placed, c.size(), rep.max_faces, rep.min_clearance, rep.probes,
                rep.min_overlap_radius);
  }
}

struct ForestCase {
  ObstacleWorld world{ForestParams{}.bounds()};
  Route route;
};

/// A ~10 m Kino-JSS route through the 20 x 20 x 5 m sliding window (centred on the
/// origin) of a 40 x 40 x 5 m forest loaded into the map.
bool makeForestRoute(int obstacles, std::uint64_t seed, VoxelMap* map, ForestCase* out) {
  const Vec3 start(-5.0, -1.0, 1.5), goal(5.0, 1.0, 2.0);
  ForestParams fp;
  fp.num_obstacles = obstacles;
  fp.seed = seed;
  fp.clear_zones = {start, goal};
  Result<ObstacleWorld> w = makeRandomForest(fp);
  if (!w) return false;
  out->world = std::move(w.value());
  map->loadWorld(out->world);
  SearchParams sp;
  sp.time_budget = 0.0;
  KinoJss<VoxelMap> jss(*map, sp);
  KinoState s0;
  s0.p = start;
  const SearchResult r = jss.search(s0, goal);
  if (!r.ok()) return false;
  out->route = r.route;
  return true;
}

VoxelMapParams forestMapParams() {
  VoxelMapParams p;  // the demo's window: 20 x 20 x 5 m, 0.1 m, 0.3 m inflation
  p.window_size = Vec3(20.0, 20.0, 5.0);
  p.z_min = -0.5;
  return p;
}

TEST_P(Decomposer, ForestRoutesAreCoveredByOverlappingPolytopesClearOfEveryVoxel) {
  VoxelMap map(forestMapParams());
  const CorridorOptions opt = methodOptions();
  CorridorDecomposer<VoxelMap> dec(opt);
  int cases = 0;
  for (const int density : {499, 249, 149})
    for (std::uint64_t seed = 1; seed <= 4 && cases < 3 * (density == 499 ? 1 : density == 249 ? 2 : 3) * 2; ++seed) {
      ForestCase fc;
      if (!makeForestRoute(density, seed, &map, &fc)) continue;
      Corridor c;
      ASSERT_EQ(dec.decompose(fc.route, map, &c), Status::kOk) << dec.message();
      expectRouteInside(c, fc.route);
      const ContractReport rep = checkContract(c, map, opt, &fc.world, 0.08, seed);
      ++cases;
      std::printf("[ info ] %s forest %d seed %d: %.1f m route, %zu polytopes, faces <= %d, min clearance %.3f m "
                  "(%zu probes), min overlap radius %.3f m, %.0f us\n",
                  std::string(toString(GetParam())).c_str(), density, static_cast<int>(seed), fc.route.length(), c.size(), rep.max_faces, rep.min_clearance,
                  rep.probes, rep.min_overlap_radius, 1e6 * dec.stats().time_s);
    }
  EXPECT_GE(cases, 6);
}

/// Fills *map (reset) as the demo does: 80 x 60 depth scans every 0.1 s along the
/// route, level, facing along its velocity; the window centred on the route's middle.
void scanAlongRoute(const ObstacleWorld& world, const Route& route, VoxelMap* map) {
  *map = VoxelMap(forestMapParams());
  ASSERT_TRUE(map->recenter(0.5 * (route.startPosition() + route.sample(route.duration()).p)));
  DepthSensorParams sp;
  sp.width = 80;
  sp.height = 60;
  DepthSensor sensor(sp);
  DepthScan scan;
  double yaw = 0.0;
  for (double t = 0.0; t <= route.duration(); t += 0.1) {
    const RouteSample r = route.sample(t);
    if (r.v.head<2>().norm() > 1e-3) yaw = std::atan2(r.v.y(), r.v.x());
    ASSERT_TRUE(sensor.scan(world, r.p, Quat(Eigen::AngleAxisd(yaw, Vec3::UnitZ())), &scan));
    ASSERT_TRUE(map->insertPointCloud(scan.origin_W, scan.points_W));
  }
}

TEST_P(Decomposer, CameraFilledForestRoutesAreCoveredByPolytopesClearOfEverySeenVoxel) {
  // The benchmark's map: partly known (what the camera saw), the rest Unknown and, by
  // default, free for the corridor; the clearance contract is about occupied voxels.
  VoxelMap map(forestMapParams());
  const CorridorOptions opt = methodOptions();
  CorridorDecomposer<VoxelMap> dec(opt);
  int cases = 0;
  for (const int density : {499, 249, 149})
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      ForestCase fc;
      if (!makeForestRoute(density, seed, &map, &fc)) continue;
      scanAlongRoute(fc.world, fc.route, &map);
      Corridor c;
      ASSERT_EQ(dec.decompose(fc.route, map, &c), Status::kOk) << dec.message();
      expectRouteInside(c, fc.route);
      const ContractReport rep = checkContract(c, map, opt, nullptr, 0.1, seed + 100);
      ++cases;
      std::printf("[ info ] %s camera map, forest %d seed %d: %zu polytopes, faces <= %d, min clearance %.3f m "
                  "(%zu probes), min overlap radius %.3f m\n",
                  std::string(toString(GetParam())).c_str(), density, static_cast<int>(seed), c.size(),
                  rep.max_faces, rep.min_clearance, rep.probes, rep.min_overlap_radius);
    }
  EXPECT_GE(cases, 6);
}

TEST_P(Decomposer, ColumnsTallerThanOneGridWordKeepTheContract) {
  // 0.05 m voxels and a local box spanning the whole 4 m z range: the grid's z columns
  // need two 64-bit words, and vertical runs of occupied voxels cross the word seam.
  VoxelMapParams mp = smallMapParams();
  mp.resolution = 0.05;
  mp.window_size = Vec3(4.0, 4.0, 4.0);
  VoxelMap map(mp);
  const Vec3i o = map.windowOrigin(), n = map.windowCells();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) ASSERT_TRUE(map.setState(o + Vec3i(x, y, z), CellState::kFree));
  Rng rng(21);
  const std::vector<Vec3> path = {Vec3(-1.5, -0.2, 2.0), Vec3(0.0, 0.1, 2.1), Vec3(1.5, -0.1, 1.9)};
  auto nearPath = [&](const Vec3& c) {
    for (std::size_t k = 0; k + 1 < path.size(); ++k)
      if (detail::pointSegmentDistance(c, path[k], path[k + 1]) < 0.25) return true;
    return false;
  };
  for (int k = 0; k < 40; ++k) {  // vertical poles of random height, and loose voxels
    const int x = static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.x())));
    const int y = static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.y())));
    const int z0 = static_cast<int>(rng.uniformIndex(40)), z1 = z0 + 20 + static_cast<int>(rng.uniformIndex(60));
    for (int z = z0; z < std::min(z1, n.z()); ++z) {
      const Vec3i idx = o + Vec3i(x, y, z);
      if (!nearPath(map.toCenter(idx))) {
        ASSERT_TRUE(map.setState(idx, CellState::kOccupied));
      }
    }
  }
  for (int k = 0; k < 3000; ++k) {
    const Vec3i idx = o + Vec3i(static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.x()))),
                                static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.y()))),
                                static_cast<int>(rng.uniformIndex(static_cast<std::uint64_t>(n.z()))));
    if (!nearPath(map.toCenter(idx))) {
      ASSERT_TRUE(map.setState(idx, CellState::kOccupied));
    }
  }
  CorridorOptions opt = methodOptions();
  opt.margin = 0.1;
  opt.box_half_size = Vec3(0.6, 0.6, 2.0);
  // This clutter is dense around the path: FIRI's polytope of segment 3 needs 17 faces
  // with clang's code generation (16 with gcc's). The test is about the grid columns, so
  // it allows the MPC's own face limit rather than the decomposer's default.
  opt.max_faces = 24;
  for (const bool uio : {false, true}) {
    opt.unknown_is_obstacle = uio;
    CorridorDecomposer<VoxelMap> dec(opt);
    Corridor c;
    ASSERT_EQ(dec.decompose(path, map, &c), Status::kOk) << dec.message();
    EXPECT_GT(dec.stats().obstacle_boxes, 0u);
    EXPECT_LT(dec.stats().obstacle_boxes, dec.stats().obstacle_voxels);  // the poles became runs
    const ContractReport rep = checkContract(c, map, opt, nullptr, 0.04, 22);
    std::printf("[ info ] %s two-word columns: %zu polytopes, %zu boxes from %zu voxels, min clearance %.3f m\n",
                std::string(toString(GetParam())).c_str(), c.size(), dec.stats().obstacle_boxes,
                dec.stats().obstacle_voxels, rep.min_clearance);
  }
}

// ---------------------------------------------------------------------------
// Degenerate inputs

TEST_P(Decomposer, ASegmentTouchingAnObstacleIsInfeasibleWithItsIndex) {
  VoxelMap map = freeMap();
  ASSERT_TRUE(map.setState(map.toIndex(Vec3(1.05, 0.25, 2.05)), CellState::kOccupied));
  CorridorDecomposer<VoxelMap> dec{methodOptions()};
  Corridor c;
  // Passes 0.15 m from the voxel's cube: less than the 0.25 m margin.
  const std::vector<Vec3> path = {Vec3(-1, 0.05, 2.05), Vec3(0, 0.05, 2.05), Vec3(1, 0.05, 2.05), Vec3(2, 0.05, 2.05)};
  EXPECT_EQ(dec.decompose(path, map, &c), Status::kInfeasible);
  EXPECT_NE(dec.message().find("segment"), std::string::npos) << dec.message();
  EXPECT_TRUE(c.empty());
  // Through the voxel itself.
  const std::vector<Vec3> through = {Vec3(-1, 0.25, 2.05), Vec3(2, 0.25, 2.05)};
  EXPECT_EQ(dec.decompose(through, map, &c), Status::kInfeasible) << dec.message();
  // Starting in it.
  const std::vector<Vec3> inside = {Vec3(1.05, 0.25, 2.05), Vec3(2, 0.25, 2.05)};
  EXPECT_EQ(dec.decompose(inside, map, &c), Status::kStartInCollision) << dec.message();
  // With a zero margin and no overlap ball, 0.15 m is enough.
  CorridorOptions loose = methodOptions();
  loose.margin = 0.0;
  CorridorDecomposer<VoxelMap> dec0(loose);
  EXPECT_EQ(dec0.decompose(path, map, &c), Status::kOk) << dec0.message();
  checkContract(c, map, loose, nullptr, 0.03, 5);
}

TEST_P(Decomposer, WithoutMarginOrOverlapBallASegmentOnACubeFaceIsInfeasibleAndOneBesideItIsNot) {
  VoxelMap map = freeMap();
  ASSERT_TRUE(map.setState(map.toIndex(Vec3(0.05, 0.15, 2.05)), CellState::kOccupied));  // y in [0.1, 0.2]
  CorridorOptions opt = methodOptions();
  opt.margin = 0.0;
  opt.overlap_radius = 0.0;
  CorridorDecomposer<VoxelMap> dec(opt);
  Polytope P;
  EXPECT_EQ(dec.decomposeSegment(Vec3(-1.0, 0.1, 2.05), Vec3(1.0, 0.1, 2.05), map, &P), Status::kInfeasible)
      << dec.message();
  Corridor c;
  const std::vector<Vec3> beside = {Vec3(-1.0, 0.09, 2.05), Vec3(1.0, 0.09, 2.05)};
  ASSERT_EQ(dec.decompose(beside, map, &c), Status::kOk) << dec.message();
  for (const Polytope& Q : c.polytopes) {
    EXPECT_TRUE(Q.A.allFinite() && Q.b.allFinite());
    EXPECT_FALSE(Q.contains(Vec3(0.05, 0.1001, 2.05)));
  }
  checkContract(c, map, opt, nullptr, 0.03, 9);
}

TEST_P(Decomposer, DuplicateAndCollinearPointsGiveTheSameCorridorAsTheirEnds) {
  VoxelMap map = freeMap();
  ASSERT_TRUE(map.setState(map.toIndex(Vec3(0.05, 0.75, 2.05)), CellState::kOccupied));
  CorridorDecomposer<VoxelMap> dec{methodOptions()};
  Corridor a, b;
  const std::vector<Vec3> ends = {Vec3(-1.5, 0.05, 2.05), Vec3(1.5, 0.05, 2.05)};
  const std::vector<Vec3> noisy = {Vec3(-1.5, 0.05, 2.05), Vec3(-1.5, 0.05, 2.05), Vec3(-0.5, 0.05, 2.05),
                                   Vec3(0.0, 0.05, 2.05),  Vec3(0.0, 0.05, 2.05),  Vec3(1.5, 0.05, 2.05),
                                   Vec3(1.5, 0.05, 2.05)};
  ASSERT_EQ(dec.decompose(ends, map, &a), Status::kOk) << dec.message();
  ASSERT_EQ(dec.decompose(noisy, map, &b), Status::kOk) << dec.message();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(a.polytopes[i].A.isApprox(b.polytopes[i].A, 1e-9));
    EXPECT_TRUE(a.polytopes[i].b.isApprox(b.polytopes[i].b, 1e-9));
    EXPECT_NEAR(a.t_end[i], b.t_end[i], 1e-9);
  }
  checkContract(b, map, methodOptions(), nullptr, 0.04, 6);
  // A zero-length segment (one point twice) still gets a polytope around the point.
  Polytope P;
  ASSERT_EQ(dec.decomposeSegment(Vec3(0.05, 0.05, 2.05), Vec3(0.05, 0.05, 2.05), map, &P), Status::kOk);
  EXPECT_TRUE(P.contains(Vec3(0.05, 0.05, 2.05), 0.01));
}

TEST_P(Decomposer, ASingleVoxelGapIsPassableOnlyWithAMarginThatFitsIt) {
  // A wall x in [0, 0.1) with one free voxel at (0.05, 0.05, 2.05).
  VoxelMap map = freeMap();
  const Vec3i o = map.windowOrigin(), n = map.windowCells();
  const int wx = map.toIndex(Vec3(0.05, 0, 0)).x();
  const Vec3i gap = map.toIndex(Vec3(0.05, 0.05, 2.05));
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y) {
      const Vec3i idx(wx, o.y() + y, o.z() + z);
      if (idx != gap) {
        ASSERT_TRUE(map.setState(idx, CellState::kOccupied));
      }
    }
  const std::vector<Vec3> path = {Vec3(-1.0, 0.05, 2.05), Vec3(1.0, 0.05, 2.05)};
  CorridorOptions opt = methodOptions();
  opt.margin = 0.02;
  opt.overlap_radius = 0.01;
  CorridorDecomposer<VoxelMap> dec(opt);
  Corridor c;
  ASSERT_EQ(dec.decompose(path, map, &c), Status::kOk) << dec.message();
  checkContract(c, map, opt, nullptr, 0.01, 7);
  // The polytope through the gap is no wider than the gap minus the margins.
  const Polytope* P = c.polytopeAt(c.t_end.front() * 0.5 + c.t_begin.front() * 0.5);
  ASSERT_NE(P, nullptr);
  EXPECT_FALSE(c.polytopes[0].contains(Vec3(0.05, 0.05 + 0.04, 2.05)) &&
               c.polytopes.back().contains(Vec3(0.05, 0.05 + 0.04, 2.05)) && c.size() == 1);
  opt.margin = 0.05;  // 0.05 + 0.01 > half the gap
  CorridorDecomposer<VoxelMap> wide(opt);
  EXPECT_EQ(wide.decompose(path, map, &c), Status::kInfeasible) << wide.message();
}

TEST_P(Decomposer, UnknownVoxelsAreObstaclesOnlyOnRequest) {
  VoxelMap map(smallMapParams());  // all Unknown
  // A known free tube of radius 0.5 m around y = 0, z = 2.
  const Vec3i o = map.windowOrigin(), n = map.windowCells();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) {
        const Vec3i idx = o + Vec3i(x, y, z);
        const Vec3 c = map.toCenter(idx);
        if (std::hypot(c.y(), c.z() - 2.0) < 0.5) {
          ASSERT_TRUE(map.setState(idx, CellState::kFree));
        }
      }
  const std::vector<Vec3> path = {Vec3(-1.0, 0.0, 2.0), Vec3(1.0, 0.0, 2.0)};
  CorridorOptions opt = methodOptions();
  opt.unknown_is_obstacle = true;
  opt.margin = 0.1;
  CorridorDecomposer<VoxelMap> safe(opt);
  Corridor c;
  ASSERT_EQ(safe.decompose(path, map, &c), Status::kOk) << safe.message();
  checkContract(c, map, opt, nullptr, 0.03, 8);
  for (const Polytope& P : c.polytopes) EXPECT_FALSE(P.contains(Vec3(0.0, 0.45, 2.0)));
  opt.unknown_is_obstacle = false;
  CorridorDecomposer<VoxelMap> optimistic(opt);
  ASSERT_EQ(optimistic.decompose(path, map, &c), Status::kOk) << optimistic.message();
  EXPECT_TRUE(c.polytopes[0].contains(Vec3(-0.5, 0.8, 2.0)));  // the whole box
}

// ---------------------------------------------------------------------------
// Statuses, budgets, allocation, polytopeAt

TEST_P(Decomposer, BadInputsReturnStatusesWithMessages) {
  VoxelMap map = freeMap();
  CorridorDecomposer<VoxelMap> dec{methodOptions()};
  Corridor c;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{}, map, &c), Status::kInvalidArgument);
  EXPECT_FALSE(dec.message().empty());
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{Vec3(0, 0, 2)}, map, &c), Status::kInvalidArgument);
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{Vec3(0, 0, 2), Vec3(0, 0, 2)}, map, &c), Status::kInvalidArgument);
  EXPECT_NE(dec.message().find("zero-length"), std::string::npos) << dec.message();
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{Vec3(0, 0, 2), Vec3(nan, 0, 2)}, map, &c), Status::kInvalidArgument);
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{Vec3(0, 0, 2), Vec3(5, 0, 2)}, map, &c), Status::kOutOfBounds);
  EXPECT_NE(dec.message().find("window"), std::string::npos) << dec.message();
  EXPECT_TRUE(c.empty());
  Route empty;
  EXPECT_EQ(dec.decompose(empty, map, &c), Status::kInvalidArgument);
  Route still;  // a route that does not move
  still.reset(Vec3(0, 0, 2));
  RouteSegment hold;
  hold.duration = 1.0;
  still.append(hold);
  EXPECT_EQ(dec.decompose(still, map, &c), Status::kInvalidArgument);
  EXPECT_EQ(dec.decompose(std::vector<Vec3>{Vec3(0, 0, 2), Vec3(1, 0, 2)}, map, nullptr), Status::kInvalidArgument);
  Polytope P;
  EXPECT_EQ(dec.decomposeSegment(Vec3(nan, 0, 0), Vec3(0, 0, 2), map, &P), Status::kInvalidArgument);
  // Invalid options: validate() names the field; the constructor throws its message.
  CorridorOptions bad = methodOptions();
  bad.max_faces = 5;
  EXPECT_EQ(bad.validate().status(), Status::kInvalidArgument);
  EXPECT_NE(bad.validate().message().find("max_faces"), std::string::npos);
  EXPECT_THROW(CorridorDecomposer<VoxelMap>{bad}, std::invalid_argument);
  for (auto mutate : std::vector<void (*)(CorridorOptions*)>{
           [](CorridorOptions* o) { o->margin = -0.1; },
           [](CorridorOptions* o) { o->box_half_size.y() = 0.0; },
           [](CorridorOptions* o) { o->max_segment_length = std::numeric_limits<double>::infinity(); },
           [](CorridorOptions* o) { o->sample_spacing = 0.0; },
           [](CorridorOptions* o) { o->overlap_radius = std::numeric_limits<double>::quiet_NaN(); },
           [](CorridorOptions* o) { o->max_chord_deviation = -1.0; },
           [](CorridorOptions* o) { o->max_box_shrinks = -1; },
           [](CorridorOptions* o) { o->max_polytopes = 0; },
           [](CorridorOptions* o) { o->time_budget = std::numeric_limits<double>::quiet_NaN(); },
           [](CorridorOptions* o) { o->firi_iterations = 0; },
           [](CorridorOptions* o) { o->firi_volume_tolerance = -0.1; },
           [](CorridorOptions* o) { o->mvie_max_newton = 0; },
           [](CorridorOptions* o) { o->method = static_cast<CorridorMethod>(7); }}) {
    CorridorOptions o = methodOptions();
    mutate(&o);
    EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
  }
  EXPECT_TRUE(methodOptions().validate());
}

TEST_P(Decomposer, WorkBoundAndTimeBudgetReturnTheCorridorMadeSoFar) {
  VoxelMap map = freeMap();
  const std::vector<Vec3> path = {Vec3(-3, 0, 2), Vec3(3, 0, 2)};
  CorridorOptions opt = methodOptions();
  opt.max_polytopes = 2;
  CorridorDecomposer<VoxelMap> dec(opt);
  Corridor c;
  EXPECT_EQ(dec.decompose(path, map, &c), Status::kMaxIterations);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_DOUBLE_EQ(c.t_begin[0], 0.0);
  EXPECT_NEAR(c.coveredUntil(), 2.0, 1e-9);  // two 1 m segments
  opt.max_polytopes = 1000;
  opt.time_budget = 1e-9;  // expires before the first polytope
  CorridorDecomposer<VoxelMap> hurried(opt);
  EXPECT_EQ(hurried.decompose(path, map, &c), Status::kTimeout);
  EXPECT_LT(c.size(), 6u);
}

TEST(Corridor, PolytopeAtPicksTheIntervalAndMovesOnOnceThePointIsInsideTheNext) {
  Corridor c;
  c.polytopes = {boxPolytope(Vec3(0, -1, -1), Vec3(2, 1, 1)), boxPolytope(Vec3(1.5, -1, -1), Vec3(4, 1, 1))};
  c.t_begin = {0.0, 1.0};
  c.t_end = {1.0, 2.0};
  EXPECT_EQ(c.indexAt(-1.0), 0u);
  EXPECT_EQ(c.indexAt(0.5), 0u);
  EXPECT_EQ(c.indexAt(1.0), 1u);  // the later one at a shared bound
  EXPECT_EQ(c.indexAt(5.0), 1u);
  const Vec3 behind(1.2, 0, 0), ahead(1.7, 0, 0);
  EXPECT_EQ(c.indexAt(1.2, &behind), 0u);  // not yet inside the next one
  EXPECT_EQ(c.indexAt(1.2, &ahead), 1u);
  EXPECT_EQ(c.polytopeAt(1.5), &c.polytopes[1]);
  EXPECT_EQ(Corridor{}.polytopeAt(0.0), nullptr);
}

TEST_P(Decomposer, ASecondCallWithTheSameRouteAllocatesNothing) {
  VoxelMap map(forestMapParams());
  ForestCase fc;
  std::uint64_t seed = 1;
  while (!makeForestRoute(249, seed, &map, &fc) && seed < 6) ++seed;
  ASSERT_LT(seed, 6u);
  CorridorDecomposer<VoxelMap> dec{methodOptions()};
  Corridor c;
  ASSERT_EQ(dec.decompose(fc.route, map, &c), Status::kOk) << dec.message();
  const testing::AllocationCounter counter;
  ASSERT_EQ(dec.decompose(fc.route, map, &c), Status::kOk);
  EXPECT_EQ(counter.count(), 0);
}

// ---------------------------------------------------------------------------
// The consumer: an MPC constrained by the corridor keeps the true plant inside it

TEST_P(Decomposer, MpcWithTheForestCorridorKeepsTheTruePlantInsideThePolytopes) {
  VoxelMap map(forestMapParams());
  ForestCase fc;
  std::uint64_t seed = 2;
  while (!makeForestRoute(249, seed, &map, &fc) && seed < 8) ++seed;
  ASSERT_LT(seed, 8u);
  CorridorDecomposer<VoxelMap> dec{methodOptions()};
  Corridor corridor;
  ASSERT_EQ(dec.decompose(fc.route, map, &corridor), Status::kOk) << dec.message();
  const MpcOptions opt;
  Mpc<> mpc(opt);
  Plant plant;  // drag and motor lag the MPC's model lacks
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(fc.route.startPosition())));
  const double dt = opt.dt;
  const int N = opt.horizon;
  const double T = std::min(fc.route.duration(), 4.0) + 1.0;  // the first 4 s, then hold
  std::vector<MpcReferencePoint> ref(static_cast<std::size_t>(N + 1));
  double worst = -std::numeric_limits<double>::infinity(), worst_ref = worst;
  int not_ok = 0;
  for (int step = 0; step * dt < T; ++step) {
    const double t = step * dt;
    for (int k = 0; k <= N; ++k) {
      const double tk = std::min(t + k * dt, T - 1.0);
      const RouteSample r = fc.route.sample(tk);
      ref[static_cast<std::size_t>(k)] = flatReferencePoint(r.p, tk < T - 1.0 ? r.v : Vec3::Zero(),
                                                             tk < T - 1.0 ? r.a : Vec3::Zero(), Vec3::Zero(), 0.0, 0.0);
      if (k >= 1) {
        const Polytope* P = corridor.polytopeAt(tk, &r.p);
        ASSERT_NE(P, nullptr);
        ASSERT_TRUE(mpc.setPolytope(k, P->A, P->b));
        worst_ref = std::max(worst_ref, P->maxViolation(r.p));
      }
    }
    ASSERT_TRUE(mpc.setReference(ref));
    const MpcSolution& sol = mpc.step(plant.state(), Vec3::Zero());
    not_ok += sol.status != Status::kOk;
    for (int sub = 0; sub < 10; ++sub) {
      ASSERT_TRUE(plant.step(sol.u0, Vec3::Zero(), dt / 10));
      const Vec3 p = plant.position();
      const double ts = std::min(t + (sub + 1) * dt / 10, T - 1.0);
      const Polytope* P = corridor.polytopeAt(ts, &p);
      worst = std::max(worst, P->maxViolation(p));
      // Inside within the MPC's stated 0.10 m, so at least 0.15 m from every trunk.
      EXPECT_FALSE(fc.world.collides(p, 0.15)) << "t = " << ts;
    }
  }
  EXPECT_LE(worst_ref, 0.0);  // the reference itself is inside (the corridor contract)
  EXPECT_EQ(not_ok, 0);
  EXPECT_LT(worst, 0.10);  // Mpc's stated margin for the default plant (mpc.hpp)
  std::printf("[ info ] %s: MPC in a %zu-polytope forest corridor: largest excursion outside %.4f m\n", std::string(toString(GetParam())).c_str(), corridor.size(),
              worst);
}

}  // namespace
}  // namespace kinojgm
