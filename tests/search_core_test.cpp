// The search module's building blocks against independent references: polynomial
// roots against Eigen's dense eigen-solver on the companion matrix, the OBVP heuristic
// against brute-force minimisation and numerical integration, Route's integrals
// against quadrature and dense sampling, GridAstar against a plain Dijkstra.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/search.hpp"
#include "search_test_map.hpp"

namespace kinojgm {
namespace {

// ---------------------------------------------------------------------------------
// Polynomial roots

/// Real roots of c[0] + ... + c[n] x^n from the eigenvalues of the companion matrix.
std::vector<double> companionRealRoots(const std::vector<double>& c) {
  const int n = static_cast<int>(c.size()) - 1;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, n);
  for (int i = 1; i < n; ++i) m(i, i - 1) = 1.0;
  for (int i = 0; i < n; ++i) m(i, n - 1) = -c[i] / c[n];
  Eigen::EigenSolver<Eigen::MatrixXd> es(m);
  std::vector<double> r;
  for (int i = 0; i < n; ++i)
    if (std::abs(es.eigenvalues()[i].imag()) < 1e-7 * std::max(1.0, std::abs(es.eigenvalues()[i].real())))
      r.push_back(es.eigenvalues()[i].real());
  std::sort(r.begin(), r.end());
  return r;
}

TEST(PolynomialRoots, MatchTheCompanionMatrixEigenvaluesOnRandomPolynomials) {
  Rng rng(11);
  int compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int degree = 1 + static_cast<int>(rng.uniformIndex(4));
    // Build from roots (some real, some complex pairs) so that roots are well separated.
    std::vector<double> c{1.0};
    auto mul = [&](const std::vector<double>& f) {
      std::vector<double> out(c.size() + f.size() - 1, 0.0);
      for (std::size_t i = 0; i < c.size(); ++i)
        for (std::size_t j = 0; j < f.size(); ++j) out[i + j] += c[i] * f[j];
      c = out;
    };
    std::vector<double> expected;
    int left = degree;
    while (left > 0) {
      if (left >= 2 && rng.uniform() < 0.3) {
        const double re = rng.uniform(-5, 5), im = rng.uniform(0.3, 3);
        mul({re * re + im * im, -2 * re, 1.0});
        left -= 2;
      } else {
        const double r = rng.uniform(-10, 10);
        mul({-r, 1.0});
        expected.push_back(r);
        --left;
      }
    }
    const double scale = rng.uniform(0.1, 10.0) * (rng.uniform() < 0.5 ? -1 : 1);
    for (double& x : c) x *= scale;
    std::sort(expected.begin(), expected.end());
    // Skip near-double roots: both methods are ill-conditioned there.
    bool separated = true;
    for (std::size_t i = 1; i < expected.size(); ++i) separated &= expected[i] - expected[i - 1] > 1e-2;
    if (!separated) continue;
    double roots[4];
    const int n = realPolynomialRoots(c.data(), degree, roots);
    const std::vector<double> reference = companionRealRoots(c);
    ASSERT_EQ(n, static_cast<int>(reference.size())) << "trial " << trial;
    ASSERT_EQ(n, static_cast<int>(expected.size()));
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(roots[i], reference[i], 1e-7 * std::max(1.0, std::abs(reference[i])));
      EXPECT_NEAR(roots[i], expected[i], 1e-9 * std::max(1.0, std::abs(expected[i])));
    }
    ++compared;
  }
  EXPECT_GT(compared, 2500);
}

TEST(PolynomialRoots, ReportsADoubleRootOnceAndHandlesDegenerateInput) {
  // (x - 2)^2 (x + 1) = x^3 - 3x^2 + 4
  const double c[4] = {4.0, 0.0, -3.0, 1.0};
  double r[4];
  ASSERT_EQ(realPolynomialRoots(c, 3, r), 2);
  EXPECT_NEAR(r[0], -1.0, 1e-12);
  EXPECT_NEAR(r[1], 2.0, 1e-7);
  // Leading zeros lower the degree: 0 x^4 + 0 x^3 + x^2 - 1.
  const double q[5] = {-1.0, 0.0, 1.0, 0.0, 0.0};
  ASSERT_EQ(realPolynomialRoots(q, 4, r), 2);
  EXPECT_NEAR(r[0], -1.0, 1e-14);
  EXPECT_NEAR(r[1], 1.0, 1e-14);
  const double zero[3] = {0.0, 0.0, 0.0};
  EXPECT_EQ(realPolynomialRoots(zero, 2, r), 0);
  const double none[3] = {1.0, 0.0, 1.0};  // x^2 + 1
  EXPECT_EQ(realPolynomialRoots(none, 2, r), 0);
}

// ---------------------------------------------------------------------------------
// OBVP

/// Integral of |a(t)|^2 over [0, T] of the cubic, by composite Simpson with n panels.
double simpsonEnergy(const ObvpCubic& c, double T, int n = 2000) {
  auto f = [&](double t) { return (c.a0 + t * c.jerk).squaredNorm(); };
  const double h = T / n;
  double s = f(0) + f(T);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * f(i * h);
  return s * h / 3.0;
}

TEST(Obvp, CubicMeetsTheBoundaryConditionsAndItsEnergyIsTheClosedFormCost) {
  Rng rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 p0 = rng.uniformVec3(Vec3::Constant(-5), Vec3::Constant(5));
    const Vec3 p1 = rng.uniformVec3(Vec3::Constant(-5), Vec3::Constant(5));
    const Vec3 v0 = rng.normalVec3(1.5), v1 = rng.normalVec3(1.5);
    const double T = rng.uniform(0.3, 8.0);
    const ObvpCubic c = obvpCubic(p0, v0, p1, v1, T);
    RouteSegment s;
    s.p0 = p0;
    s.v0 = v0;
    s.a0 = c.a0;
    s.jerk = c.jerk;
    s.duration = T;
    EXPECT_LT((s.position(T) - p1).norm(), 1e-9 * (1 + p1.norm()));
    EXPECT_LT((s.velocity(T) - v1).norm(), 1e-9 * (1 + v1.norm()));
    const double w = 10.0;
    const double energy = simpsonEnergy(c, T);
    EXPECT_NEAR(obvpCost(p1 - p0, v0, v1, T, w), energy + w * T, 1e-8 * (1 + energy));
  }
}

TEST(Obvp, CubicHasLessEnergyThanPerturbedTrajectoriesWithTheSameBoundary) {
  // Any admissible trajectory is the cubic plus a perturbation q(t) with q = q' = 0 at
  // both ends; t^2 (T - t)^2 and t^3 (T - t)^2 are such perturbations.
  Rng rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    const Vec3 dp = rng.normalVec3(3.0), v0 = rng.normalVec3(1.0), v1 = rng.normalVec3(1.0);
    const double T = rng.uniform(0.5, 5.0);
    const ObvpCubic c = obvpCubic(Vec3::Zero(), v0, dp, v1, T);
    const double base = simpsonEnergy(c, T);
    for (int k = 0; k < 5; ++k) {
      const Vec3 e1 = rng.normalVec3(0.5), e2 = rng.normalVec3(0.5);
      auto acc = [&](double t) {
        // second derivatives of t^2 (T - t)^2 and t^3 (T - t)^2 / T
        const double q1 = 2 * T * T - 12 * T * t + 12 * t * t;
        const double q2 = (6 * T * T * t - 24 * T * t * t + 20 * t * t * t) / T;
        return Vec3(c.a0 + t * c.jerk + q1 * e1 + q2 * e2);
      };
      const int n = 2000;
      const double h = T / n;
      double s = acc(0).squaredNorm() + acc(T).squaredNorm();
      for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * acc(i * h).squaredNorm();
      EXPECT_GT(s * h / 3.0, base);
    }
  }
}

TEST(Obvp, DisturbedHeuristicIsTheBruteForceMinimumOfTheDisturbedEnergy) {
  // Reference: for each T, the energy of the (unchanged) OBVP cubic against a - E by
  // quadrature, plus w T; minimised over a fine grid of T above Fast-Planner's bound.
  Rng rng(13);
  const double w = 10.0, v_max = 3.0;
  for (int trial = 0; trial < 40; ++trial) {
    const Vec3 dp = rng.normalVec3(4.0), v0 = rng.normalVec3(1.0), v1 = trial % 2 ? Vec3::Zero() : rng.normalVec3(0.5);
    const Vec3 E = rng.normalVec3(1.0);
    double t_opt = 0.0;
    const double h = obvpHeuristic(dp, v0, v1, w, v_max, &t_opt, E);
    const double t_bar = dp.lpNorm<Eigen::Infinity>() / (0.5 * v_max);
    double best = std::numeric_limits<double>::infinity();
    for (double T = std::max(t_bar, 1e-2); T < 60.0; T *= 1.002) {
      ObvpCubic c = obvpCubic(Vec3::Zero(), v0, dp, v1, T);
      c.a0 -= E;  // |a(t) - E|^2 is the energy of the shifted polynomial
      best = std::min(best, simpsonEnergy(c, T, 200) + w * T);
    }
    EXPECT_NEAR(h, best, 2e-5 * best) << "trial " << trial;
    EXPECT_GE(t_opt, t_bar - 1e-12);
  }
}

TEST(Obvp, HeuristicIsTheBruteForceMinimumOverDurationsAboveFastPlannersBound) {
  Rng rng(9);
  const double w = 10.0, v_max = 3.0;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3 dp = rng.normalVec3(rng.uniform(0.2, 15.0));
    const Vec3 v0 = rng.normalVec3(1.2), v1 = trial % 3 == 0 ? Vec3::Zero() : rng.normalVec3(1.0);
    double t_opt = 0.0;
    const double h = obvpHeuristic(dp, v0, v1, w, v_max, &t_opt);
    const double t_bar = dp.lpNorm<Eigen::Infinity>() / (0.5 * v_max);
    // Brute force on a geometric grid of T in [t_bar, 200 s], refined by golden section.
    double best = std::numeric_limits<double>::infinity(), best_t = t_bar;
    for (double t = std::max(t_bar, 1e-3); t < 200.0; t *= 1.001) {
      const double j = obvpCost(dp, v0, v1, t, w);
      if (j < best) {
        best = j;
        best_t = t;
      }
    }
    double a = std::max(t_bar, best_t / 1.002), b = best_t * 1.002;
    for (int it = 0; it < 100; ++it) {
      const double m1 = b - (b - a) / 1.618033988749895, m2 = a + (b - a) / 1.618033988749895;
      (obvpCost(dp, v0, v1, m1, w) < obvpCost(dp, v0, v1, m2, w) ? b : a) = (obvpCost(dp, v0, v1, m1, w) <
                                                                             obvpCost(dp, v0, v1, m2, w))
                                                                                ? m2
                                                                                : m1;
    }
    best = std::min(best, obvpCost(dp, v0, v1, 0.5 * (a + b), w));
    EXPECT_NEAR(h, best, 1e-9 * best) << "trial " << trial;
    EXPECT_GE(t_opt, t_bar - 1e-12);
    EXPECT_NEAR(obvpCost(dp, v0, v1, t_opt, w), h, 1e-12 * h);
  }
  // At the goal and at rest the estimate is zero.
  double t = -1.0;
  EXPECT_EQ(obvpHeuristic(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), w, v_max, &t), 0.0);
  EXPECT_EQ(t, 0.0);
}

TEST(Obvp, HeuristicDurationIsAStationaryPointOrFastPlannersBoundOnSearchLikeInputs) {
  // Inputs like a search's children: far and near goals, mostly flying towards them
  // (where the root finder's fast paths apply), some away. Reference: central finite
  // differences of obvpCost (the closed form, not the root finder).
  Rng rng(31);
  const double w = 10.0, v_max = 3.0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 dp = rng.normalVec3(1.0).normalized() * rng.uniform(0.05, 40.0);
    Vec3 v0 = rng.normalVec3(1.0).normalized() * rng.uniform(0.0, v_max);
    if (trial % 3 != 0) v0 = (0.7 * dp.normalized() + 0.3 * rng.normalVec3(1.0)).normalized() * rng.uniform(0.0, v_max);
    double t = 0.0;
    const double h = obvpHeuristic(dp, v0, Vec3::Zero(), w, v_max, &t);
    const double t_bar = dp.lpNorm<Eigen::Infinity>() / (0.5 * v_max);
    ASSERT_GE(t, t_bar - 1e-12) << trial;
    EXPECT_NEAR(obvpCost(dp, v0, Vec3::Zero(), t, w), h, 1e-12 * h) << trial;
    const double e = 1e-5 * t;
    const double jp = obvpCost(dp, v0, Vec3::Zero(), t + e, w), jm = obvpCost(dp, v0, Vec3::Zero(), t - e, w);
    if (t > t_bar + 1e-9) {
      EXPECT_NEAR((jp - jm) / (2.0 * e), 0.0, 1e-6 * h / t) << trial;  // dJ/dT = 0
    } else {
      EXPECT_GE(jp, h - 1e-12 * h) << trial;  // at the bound J does not decrease
    }
  }
}

// ---------------------------------------------------------------------------------
// Route

Route randomRoute(Rng& rng, int n, bool with_shot) {
  Route r;
  r.reset(Vec3(1, 2, 3), Vec3(0.5, -0.2, 0.1));
  for (int i = 0; i < n; ++i) {
    RouteSegment s;
    s.a0 = rng.normalVec3(1.0);
    s.a_cmd0 = s.a0 - Vec3(0.0, 0.7, 0.0);
    s.duration = rng.uniform(0.1, 0.9);
    r.append(s);
  }
  if (with_shot) {
    RouteSegment s;
    s.a0 = rng.normalVec3(1.0);
    s.jerk = rng.normalVec3(0.8);
    s.a_cmd0 = s.a0 - Vec3(0.0, 0.7, 0.0);
    s.duration = 2.0;
    r.append(s);
  }
  return r;
}

TEST(Route, IsContinuousAndItsTotalsMatchQuadratureOfItsSamples) {
  Rng rng(21);
  for (int trial = 0; trial < 20; ++trial) {
    const Route r = randomRoute(rng, 12, trial % 2 == 0);
    ASSERT_GT(r.duration(), 1.0);
    // Continuity of p and v at every boundary (append re-anchors each segment).
    for (std::size_t i = 1; i < r.size(); ++i) {
      const RouteSegment& a = r.segments()[i - 1];
      const RouteSegment& b = r.segments()[i];
      EXPECT_LT((a.position(a.duration) - b.p0).norm(), 1e-12);
      EXPECT_LT((a.velocity(a.duration) - b.v0).norm(), 1e-12);
    }
    // Dense sampling references.
    const int n = 200000;
    const double dt = r.duration() / n;
    double cost = 0.0, cmd_cost = 0.0, length = 0.0, vmax = 0.0;
    Vec3 prev = r.sample(0.0).p;
    for (int i = 0; i <= n; ++i) {
      const RouteSample s = r.sample(i * dt);
      const double wgt = (i == 0 || i == n) ? 0.5 : 1.0;  // trapezoid
      cost += wgt * s.a.squaredNorm() * dt;
      cmd_cost += wgt * s.a_cmd.squaredNorm() * dt;
      vmax = std::max(vmax, s.v.norm());
      if (i > 0) length += (s.p - prev).norm();
      prev = s.p;
    }
    EXPECT_NEAR(r.controlCost(), cost, 2e-4 * cost);
    EXPECT_NEAR(r.commandedControlCost(), cmd_cost, 2e-4 * cmd_cost);
    EXPECT_NEAR(r.length(), length, 1e-6 * length);
    EXPECT_GE(r.maxSpeed(), vmax - 1e-9);
    EXPECT_LE(r.maxSpeed(), vmax + 1e-3);
    EXPECT_EQ(r.sample(0.0).p, r.startPosition());
    EXPECT_LT((r.sample(r.duration() + 5.0).p - r.endPosition()).norm(), 1e-12);
  }
}

TEST(Route, EmptyRouteStaysAtItsStartAndBadSegmentsAreIgnored) {
  Route r;
  r.reset(Vec3(1, 1, 1));
  EXPECT_EQ(r.duration(), 0.0);
  EXPECT_EQ(r.sample(3.0).p, Vec3(1, 1, 1));
  RouteSegment s;
  s.duration = -1.0;
  r.append(s);
  s.duration = std::numeric_limits<double>::quiet_NaN();
  r.append(s);
  EXPECT_TRUE(r.empty());
  EXPECT_EQ(r.length(), 0.0);
  EXPECT_EQ(r.controlCost(), 0.0);
}

TEST(Route, SegmentMaxSpeedIsExactAgainstDenseSampling) {
  Rng rng(4);
  for (int trial = 0; trial < 500; ++trial) {
    RouteSegment s;
    s.v0 = rng.normalVec3(2.0);
    s.a0 = rng.normalVec3(2.0);
    s.jerk = trial % 2 ? rng.normalVec3(2.0) : Vec3::Zero();
    s.duration = rng.uniform(0.1, 4.0);
    double dense = 0.0;
    for (int i = 0; i <= 100000; ++i) dense = std::max(dense, s.velocity(s.duration * i / 100000.0).norm());
    EXPECT_GE(maxSpeed(s), dense - 1e-12);
    EXPECT_LE(maxSpeed(s), dense + 1e-6);
  }
}

// ---------------------------------------------------------------------------------
// Parameters

TEST(SearchParams, DefaultsAreValidAndEveryBadFieldIsNamed) {
  EXPECT_TRUE(SearchParams{}.validate());
  EXPECT_TRUE(GridAstarParams{}.validate());
  EXPECT_EQ(SearchParams{}.max_expansions, 0u);  // unlimited by default
  for (const std::size_t cap : {std::size_t{1}, std::size_t{1} << 40}) {
    SearchParams p;
    p.max_expansions = cap;
    EXPECT_TRUE(p.validate()) << cap;
  }
  auto expectBad = [](auto mutate, const char* word) {
    SearchParams p;
    mutate(p);
    const Check c = p.validate();
    EXPECT_EQ(c.status(), Status::kInvalidArgument) << word;
    EXPECT_NE(c.message().find(word), std::string::npos) << c.message();
  };
  expectBad([](SearchParams& p) { p.v_max = 0.0; }, "v_max");
  expectBad([](SearchParams& p) { p.a_max = std::numeric_limits<double>::quiet_NaN(); }, "a_max");
  expectBad([](SearchParams& p) { p.resolution = -0.1; }, "resolution");
  expectBad([](SearchParams& p) { p.max_nodes = 1; }, "max_nodes");
  expectBad([](SearchParams& p) { p.overspeed_decay = 2.0; }, "overspeed_decay");
  expectBad([](SearchParams& p) { p.kino_rs.max_tau = 0.0; }, "max_tau");
  expectBad([](SearchParams& p) { p.kino_rs.accel_levels = 4; }, "accel_levels");
  expectBad([](SearchParams& p) { p.kino_rs.init_durations = 0; }, "init_durations");
  expectBad([](SearchParams& p) { p.kino_jss.tau = -1.0; }, "tau");
  expectBad([](SearchParams& p) { p.kino_jss.pyramid_half_angle = 1.0; }, "pyramid_half_angle");
  expectBad([](SearchParams& p) { p.kino_jss.cruise_speed_fraction = 1.5; }, "cruise_speed_fraction");
  expectBad([](SearchParams& p) { p.kino_jss.guide_cell_voxels = 5; }, "guide_cell_voxels");
  expectBad([](SearchParams& p) { p.kino_jss.approach_deceleration = 3.0; }, "approach_deceleration");
  GridAstarParams g;
  g.heuristic_weight = 0.5;
  EXPECT_EQ(g.validate().status(), Status::kInvalidArgument);
}

// ---------------------------------------------------------------------------------
// GridAstar

/// A map from an explicit voxel occupancy (for small brute-force comparisons).
class BoolGridMap {
 public:
  BoolGridMap(int nx, int ny, int nz, double res) : nx_(nx), ny_(ny), nz_(nz), res_(res), free_(nx * ny * nz, 1) {}
  void set(int i, int j, int k, bool f) { free_[idx(i, j, k)] = f; }
  bool freeCell(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < nx_ && j < ny_ && k < nz_ && free_[idx(i, j, k)];
  }
  bool isFree(const Vec3& p, bool) const {
    if (!inWindow(p)) return false;
    return freeCell(static_cast<int>(std::floor(p.x() / res_)), static_cast<int>(std::floor(p.y() / res_)),
                    static_cast<int>(std::floor(p.z() / res_)));
  }
  bool inWindow(const Vec3& p) const {
    return p.allFinite() && p.x() >= 0 && p.y() >= 0 && p.z() >= 0 && p.x() < nx_ * res_ && p.y() < ny_ * res_ &&
           p.z() < nz_ * res_;
  }
  double resolution() const { return res_; }
  int nx_, ny_, nz_;

 private:
  int idx(int i, int j, int k) const { return (k * ny_ + j) * nx_ + i; }
  double res_;
  std::vector<char> free_;
};

/// Plain Dijkstra with the same move rules (26-connected, no corner cutting).
double dijkstraLength(const BoolGridMap& m, const Vec3i& s, const Vec3i& g) {
  const int n = m.nx_ * m.ny_ * m.nz_;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  auto id = [&](const Vec3i& c) { return (c.z() * m.ny_ + c.y()) * m.nx_ + c.x(); };
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> q;
  dist[id(s)] = 0.0;
  q.push({0.0, id(s)});
  while (!q.empty()) {
    const auto [d, u] = q.top();
    q.pop();
    if (d > dist[u]) continue;
    const Vec3i c(u % m.nx_, (u / m.nx_) % m.ny_, u / (m.nx_ * m.ny_));
    if (c == g) return d;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          if (!dx && !dy && !dz) continue;
          bool ok = true;
          for (int mx = 0; mx <= (dx != 0); ++mx)
            for (int my = 0; my <= (dy != 0); ++my)
              for (int mz = 0; mz <= (dz != 0); ++mz)
                if (mx || my || mz) ok &= m.freeCell(c.x() + mx * dx, c.y() + my * dy, c.z() + mz * dz);
          if (!ok) continue;
          const Vec3i nb = c + Vec3i(dx, dy, dz);
          const double nd = d + std::sqrt(static_cast<double>(dx * dx + dy * dy + dz * dz));
          if (nd < dist[id(nb)]) {
            dist[id(nb)] = nd;
            q.push({nd, id(nb)});
          }
        }
  }
  return std::numeric_limits<double>::infinity();
}

TEST(GridAstar, ShortestLengthsAndReachabilityEqualAPlainDijkstra) {
  Rng rng(17);
  int reachable = 0, unreachable = 0;
  for (int trial = 0; trial < 40; ++trial) {
    BoolGridMap m(24, 20, 6, 0.25);
    const double density = 0.3 + 0.4 * rng.uniform();
    for (int k = 0; k < 6; ++k)
      for (int j = 0; j < 20; ++j)
        for (int i = 0; i < 24; ++i) m.set(i, j, k, rng.uniform() >= density);
    const Vec3i s(1, 1, 1), g(22, 18, 4);
    m.set(s.x(), s.y(), s.z(), true);
    m.set(g.x(), g.y(), g.z(), true);
    GridAstar<BoolGridMap> astar(m);
    const GridPath path = astar.search((s.cast<double>().array() + 0.5).matrix() * 0.25,
                                       (g.cast<double>().array() + 0.5).matrix() * 0.25);
    const double ref = dijkstraLength(m, s, g);
    // The dense index (with its interior shortcut) and the hash table visit the same
    // cells in the same order: the same expansions and the same path.
    GridAstarParams hashed;
    hashed.dense_max_cells = 0;
    GridAstar<BoolGridMap> by_hash(m, hashed);
    const GridPath hp = by_hash.search(path.points.empty() ? (s.cast<double>().array() + 0.5).matrix() * 0.25
                                                           : path.points.front(),
                                       (g.cast<double>().array() + 0.5).matrix() * 0.25);
    EXPECT_EQ(hp.status, path.status);
    EXPECT_EQ(hp.expanded, path.expanded);
    EXPECT_EQ(hp.points, path.points);
    if (std::isfinite(ref)) {
      ++reachable;
      ASSERT_EQ(path.status, Status::kOk) << path.message;
      EXPECT_NEAR(path.length, 0.25 * ref, 1e-9);
      // Every point of the polyline lies in a free voxel (no corner cutting).
      for (std::size_t i = 1; i < path.points.size(); ++i)
        for (int t = 0; t <= 50; ++t)
          EXPECT_TRUE(m.isFree(path.points[i - 1] + (t / 50.0) * (path.points[i] - path.points[i - 1]), true));
    } else {
      ++unreachable;
      EXPECT_EQ(path.status, Status::kNoPath);
    }
    // Any heuristic weight answers reachability exactly.
    GridAstarParams gp;
    gp.heuristic_weight = 4.0;
    GridAstar<BoolGridMap> greedy(m, gp);
    EXPECT_EQ(greedy.search(path.points.empty() ? Vec3(0.375, 0.375, 0.375) : path.points.front(),
                            (g.cast<double>().array() + 0.5).matrix() * 0.25)
                  .ok(),
              std::isfinite(ref));
  }
  EXPECT_GT(reachable, 5);
  EXPECT_GT(unreachable, 5);
}

TEST(GridAstar, ReportsBlockedAndOutsideEndpoints) {
  BoolGridMap m(10, 10, 4, 0.1);
  m.set(2, 2, 1, false);
  GridAstar<BoolGridMap> astar(m);
  EXPECT_EQ(astar.search(Vec3(0.25, 0.25, 0.15), Vec3(0.85, 0.85, 0.15)).status, Status::kStartInCollision);
  EXPECT_EQ(astar.search(Vec3(0.85, 0.85, 0.15), Vec3(0.25, 0.25, 0.15)).status, Status::kGoalInCollision);
  EXPECT_EQ(astar.search(Vec3(0.85, 0.85, 0.15), Vec3(2.0, 0.25, 0.15)).status, Status::kOutOfBounds);
  EXPECT_EQ(astar.search(Vec3(0.85, 0.85, std::nan("")), Vec3(0.5, 0.5, 0.15)).status, Status::kInvalidArgument);
  EXPECT_THROW(GridAstar<BoolGridMap>(m, GridAstarParams{0.0}), std::invalid_argument);
}

}  // namespace

// Every member of the templates compiles (STYLE.md rule 6).
template class GridAstar<testing::WorldGridMap>;
template class GridAstar<VoxelMap>;

}  // namespace kinojgm
