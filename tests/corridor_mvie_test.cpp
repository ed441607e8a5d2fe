// Tests of the maximum-volume inscribed ellipsoid (FIRI's second step,
// corridor/detail/mvie.hpp) against closed forms (a box, the standard simplex, their
// affine images: the MVIE commutes with affine maps) and, on random polytopes, against
// brute force (no inscribed perturbation of the solution is larger).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/corridor/detail/mvie.hpp"

namespace kinojgm {
namespace {

constexpr double kPiD = 3.14159265358979323846;

struct Faces {
  std::vector<Vec3> a;
  std::vector<double> b;
  void add(const Vec3& n, double off) {
    const double s = n.norm();
    a.push_back(n / s);
    b.push_back(off / s);
  }
  int size() const { return static_cast<int>(a.size()); }
};

Faces boxFaces(const Vec3& lo, const Vec3& hi) {
  Faces f;
  for (int j = 0; j < 3; ++j) {
    f.add(Vec3::Unit(j), hi[j]);
    f.add(-Vec3::Unit(j), -lo[j]);
  }
  return f;
}

/// The faces {x : a'x <= b} mapped by x -> G x + c: a' G^-1 (y - c) <= b.
Faces mapped(const Faces& f, const Mat3& G, const Vec3& c) {
  Faces out;
  const Mat3 Gi = G.inverse();
  for (int i = 0; i < f.size(); ++i) {
    const Vec3 n = Gi.transpose() * f.a[static_cast<std::size_t>(i)];
    out.add(n, f.b[static_cast<std::size_t>(i)] + n.dot(c));
  }
  return out;
}

detail::MvieResult solveFrom(const Faces& f, const Vec3& d0, double r0, double gap = 1e-7) {
  detail::MvieOptions opt;
  opt.gap_tol = gap;
  opt.max_newton = 200;
  detail::MvieResult res;
  EXPECT_TRUE(detail::solveMvie(f.a.data(), f.b.data(), f.size(), d0, r0 * Mat3::Identity(), opt, &res));
  EXPECT_TRUE(res.converged) << res.newton << " Newton steps";
  EXPECT_LT(res.newton, 120);
  return res;
}

void expectInscribed(const Faces& f, const Vec3& d, const Mat3& L) {
  for (int i = 0; i < f.size(); ++i) {
    const Vec3& a = f.a[static_cast<std::size_t>(i)];
    EXPECT_LE((L.transpose() * a).norm() + a.dot(d), f.b[static_cast<std::size_t>(i)] + 1e-12) << "face " << i;
  }
}

TEST(Mvie, OfABoxIsTheAxisAlignedEllipsoidThroughItsFaceCentres) {
  const Vec3 lo(-1.0, 0.5, 2.0), hi(3.0, 1.5, 2.6);
  const Faces f = boxFaces(lo, hi);
  const detail::MvieResult r = solveFrom(f, Vec3(-0.5, 0.6, 2.1), 0.05);  // start in a corner
  expectInscribed(f, r.d, r.L);
  EXPECT_LT((r.d - 0.5 * (lo + hi)).norm(), 1e-4);
  const Vec3 h = 0.5 * (hi - lo);
  const Mat3 S = r.L * r.L.transpose();
  EXPECT_LT((S - Mat3(h.cwiseAbs2().asDiagonal())).norm(), 1e-4 * h.squaredNorm()) << S;
  EXPECT_NEAR(detail::ellipsoidVolume(r.L) / (4.0 / 3.0 * kPiD * h.prod()), 1.0, 1e-6);
  EXPECT_LT(r.newton, 60);
}

TEST(Mvie, OfTheStandardSimplexHasItsCentroidAndTheRegularSimplexInsphereVolumeRatio) {
  // conv{0, e1, e2, e3}: an affine image of the regular tetrahedron, whose MVIE is its
  // insphere, so the volume ratio is the regular one, pi / (6 sqrt 3), of 1/6.
  Faces f;
  for (int j = 0; j < 3; ++j) f.add(-Vec3::Unit(j), 0.0);
  f.add(Vec3::Ones(), 1.0);
  const detail::MvieResult r = solveFrom(f, Vec3(0.1, 0.1, 0.1), 0.01);
  expectInscribed(f, r.d, r.L);
  EXPECT_LT((r.d - Vec3::Constant(0.25)).norm(), 1e-4);
  EXPECT_NEAR(detail::ellipsoidVolume(r.L), kPiD / (6.0 * std::sqrt(3.0)) / 6.0, 1e-6);
  // By symmetry the shape matrix commutes with every permutation of the axes.
  const Mat3 S = r.L * r.L.transpose();
  EXPECT_NEAR(S(0, 0), S(1, 1), 1e-5);
  EXPECT_NEAR(S(1, 1), S(2, 2), 1e-5);
  EXPECT_NEAR(S(0, 1), S(1, 2), 1e-5);
  EXPECT_NEAR(S(0, 1), S(0, 2), 1e-5);
}

TEST(Mvie, CommutesWithRandomAffineMaps) {
  Rng rng(5);
  const Vec3 lo(-0.4, -1.0, 0.2), hi(0.6, 1.0, 1.0);
  Faces simplex;
  for (int j = 0; j < 3; ++j) simplex.add(-Vec3::Unit(j), 0.0);
  simplex.add(Vec3::Ones(), 1.0);
  const detail::MvieResult base_box = solveFrom(boxFaces(lo, hi), 0.5 * (lo + hi), 0.1);
  const detail::MvieResult base_simplex = solveFrom(simplex, Vec3::Constant(0.2), 0.05);
  for (int trial = 0; trial < 20; ++trial) {
    Mat3 G;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) G(i, j) = rng.uniform(-1.0, 1.0);
    G += 1.5 * Mat3::Identity();  // well conditioned
    if (std::abs(G.determinant()) < 0.2) continue;
    const Vec3 c(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5));
    for (const auto* base : {&base_box, &base_simplex}) {
      const Faces f = mapped(base == &base_box ? boxFaces(lo, hi) : simplex, G, c);
      const Vec3 d0 = G * base->d + c;  // the image of an inner point is inside
      const detail::MvieResult r = solveFrom(f, d0, 1e-3);
      expectInscribed(f, r.d, r.L);
      const Mat3 S = r.L * r.L.transpose();
      const Mat3 S_ref = G * base->L * base->L.transpose() * G.transpose();
      EXPECT_LT((S - S_ref).norm(), 1e-4 * S_ref.norm()) << "trial " << trial;
      EXPECT_LT((r.d - (G * base->d + c)).norm(), 1e-4) << "trial " << trial;
    }
  }
}

TEST(Mvie, NoInscribedPerturbationOfTheSolutionOfARandomPolytopeIsLarger) {
  Rng rng(11);
  for (int trial = 0; trial < 10; ++trial) {
    Faces f;
    const int n = 6 + static_cast<int>(rng.uniformIndex(14));
    for (int i = 0; i < n; ++i) {
      const Vec3 a(rng.normal(), rng.normal(), rng.normal());
      f.add(a, a.norm() * rng.uniform(0.3, 2.0));  // the origin is inside
    }
    // Bounded: add a box far out.
    for (int j = 0; j < 3; ++j) {
      f.add(Vec3::Unit(j), 3.0);
      f.add(-Vec3::Unit(j), 3.0);
    }
    const detail::MvieResult r = solveFrom(f, Vec3::Zero(), 0.01, 1e-7);
    expectInscribed(f, r.d, r.L);
    const double v = detail::ellipsoidVolume(r.L);
    int larger = 0;
    for (int k = 0; k < 3000; ++k) {
      const double scale = std::pow(10.0, rng.uniform(-4.0, -1.0));
      Mat3 dL = Mat3::Zero();
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j <= i; ++j) dL(i, j) = rng.normal();
      const Vec3 dd(rng.normal(), rng.normal(), rng.normal());
      const Mat3 L = r.L + scale * dL;
      const Vec3 d = r.d + scale * dd;
      // Shrink the perturbed ellipsoid about its centre until it is inscribed.
      const double s = detail::inscribedScale(f.a.data(), f.b.data(), f.size(), d, L);
      if (!(s > 0.0)) continue;
      larger += detail::ellipsoidVolume(s * L) > v * (1.0 + 1e-6);
    }
    EXPECT_EQ(larger, 0) << "trial " << trial;
  }
}

TEST(Mvie, FirisLooseSettingsGetWithinTheirGapOfTheTightSolution) {
  // What CorridorDecomposer's FIRI asks for: a 1e-2 log-det gap, t0 = 4 nu, mu = 30.
  detail::MvieOptions loose;
  loose.gap_tol = 1e-2;
  loose.mu = 30.0;
  loose.t0_factor = 4.0;
  loose.max_newton = 60;
  Rng rng(17);
  for (int trial = 0; trial < 30; ++trial) {
    Faces f;
    const int n = 6 + static_cast<int>(rng.uniformIndex(14));
    for (int i = 0; i < n; ++i) {
      const Vec3 a(rng.normal(), rng.normal(), rng.normal());
      f.add(a, a.norm() * rng.uniform(0.3, 2.0));
    }
    for (int j = 0; j < 3; ++j) {
      f.add(Vec3::Unit(j), 3.0);
      f.add(-Vec3::Unit(j), 3.0);
    }
    const detail::MvieResult tight = solveFrom(f, Vec3::Zero(), 0.01);
    detail::MvieResult r;
    ASSERT_TRUE(detail::solveMvie(f.a.data(), f.b.data(), f.size(), Vec3::Zero(), 0.01 * Mat3::Identity(), loose, &r));
    EXPECT_TRUE(r.converged) << "trial " << trial;
    EXPECT_LE(r.newton, 40) << "trial " << trial;
    expectInscribed(f, r.d, r.L);
    const double ratio = detail::ellipsoidVolume(r.L) / detail::ellipsoidVolume(tight.L);
    EXPECT_LE(ratio, 1.0 + 1e-6) << "trial " << trial;
    EXPECT_GE(ratio, std::exp(-1e-2)) << "trial " << trial;  // the log-det gap bound
  }
}

TEST(Mvie, AnIterationBoundStillGivesAnInscribedEllipsoidAndBadStartsAreRefused) {
  const Faces f = boxFaces(Vec3(0, 0, 0), Vec3(4, 1, 1));
  detail::MvieOptions opt;
  opt.max_newton = 3;
  detail::MvieResult r;
  ASSERT_TRUE(detail::solveMvie(f.a.data(), f.b.data(), f.size(), Vec3(0.5, 0.5, 0.5), 0.1 * Mat3::Identity(), opt,
                                &r));
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.newton, 3);
  expectInscribed(f, r.d, r.L);
  EXPECT_GT(detail::ellipsoidVolume(r.L), detail::ellipsoidVolume(0.1 * Mat3::Identity()));
  // A start outside, or not strictly inside, or with too many faces, is refused.
  EXPECT_FALSE(detail::solveMvie(f.a.data(), f.b.data(), f.size(), Vec3(5, 0.5, 0.5), 0.1 * Mat3::Identity(), opt, &r));
  EXPECT_FALSE(detail::solveMvie(f.a.data(), f.b.data(), f.size(), Vec3(0.5, 0.5, 0.5), Mat3::Identity(), opt, &r));
  EXPECT_FALSE(detail::solveMvie(f.a.data(), f.b.data(), detail::kMvieMaxFaces + 1, Vec3(0.5, 0.5, 0.5),
                                 0.1 * Mat3::Identity(), opt, &r));
  EXPECT_EQ(detail::inscribedScale(f.a.data(), f.b.data(), f.size(), Vec3(5, 0.5, 0.5), Mat3::Identity()), 0.0);
  EXPECT_NEAR(detail::inscribedScale(f.a.data(), f.b.data(), f.size(), Vec3(0.5, 0.5, 0.5), Mat3::Identity()), 0.5,
              1e-15);
}

}  // namespace
}  // namespace kinojgm
