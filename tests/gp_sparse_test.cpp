// SparseGaussianProcess (FITC, DTC, subset of data) against dense formulas and
// the exact GP, inducing-point selection, and online rank-one updates.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/gp.hpp"

namespace kinojgm {

template class SparseGaussianProcess<RationalQuadraticKernel>;
template class SparseGaussianProcess<SquaredExponentialKernel>;

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RqGp = GaussianProcess<RationalQuadraticKernel>;
using RqSparse = SparseGaussianProcess<RationalQuadraticKernel>;

struct Data {
  MatrixXd X;
  VectorXd y;
};

Data smoothData(int n, int dim, std::uint64_t seed) {
  Rng rng(seed);
  Data d{MatrixXd(n, dim), VectorXd(n)};
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim; ++k) d.X(i, k) = rng.uniform(-3, 3);
    d.y(i) = 1.0 + std::sin(1.3 * d.X(i, 0)) + (dim > 1 ? 0.5 * std::cos(d.X(i, 1)) : 0.0) + 0.05 * rng.normal();
  }
  return d;
}

RationalQuadraticKernel kernelFor(int dim) {
  return RationalQuadraticKernel(1.1, VectorXd::Constant(dim, 0.7), 2.0);
}

// Dense FITC / DTC (Quinonero-Candela & Rasmussen 2005, Eq. (20)-(22)) with
// explicit inverses, on standardised data Xs, ys and support rows Z.
struct DenseSparse {
  MatrixXd Kmm_inv, Sigma, Z;
  VectorXd wy;
  RationalQuadraticKernel k;
  DenseSparse(const MatrixXd& Xs, const VectorXd& ys, const MatrixXd& Zs, const RationalQuadraticKernel& kern,
              double noise, bool fitc, double jitter)
      : Z(Zs), k(kern) {
    const int n = static_cast<int>(Xs.rows()), m = static_cast<int>(Zs.rows());
    MatrixXd Kmm(m, m), Kmn(m, n);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) Kmm(i, j) = k(Zs.row(i), Zs.row(j)) + (i == j ? jitter : 0.0);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j) Kmn(i, j) = k(Zs.row(i), Xs.row(j));
    Kmm_inv = Kmm.inverse();
    VectorXd lambda = VectorXd::Constant(n, noise * noise);
    if (fitc) {
      const MatrixXd Q = Kmn.transpose() * Kmm_inv * Kmn;
      for (int i = 0; i < n; ++i) lambda(i) += k.signalVariance() - Q(i, i);
    }
    const MatrixXd Li = lambda.cwiseInverse().asDiagonal();
    Sigma = (Kmm + Kmn * Li * Kmn.transpose()).inverse();
    wy = Sigma * Kmn * Li * ys;
  }
  VectorXd kv(const VectorXd& zs) const {
    VectorXd v(Z.rows());
    for (int i = 0; i < Z.rows(); ++i) v(i) = k(zs, Z.row(i).transpose());
    return v;
  }
  double mean(const VectorXd& zs) const { return kv(zs).dot(wy); }
  double variance(const VectorXd& zs) const {
    const VectorXd v = kv(zs);
    return k.signalVariance() - v.dot(Kmm_inv * v) + v.dot(Sigma * v);
  }
};

MatrixXd standardizeRows(const MatrixXd& X, const Standardization& st) {
  MatrixXd Xs = X;
  for (int c = 0; c < X.cols(); ++c) Xs.col(c) = (X.col(c).array() - st.input_mean(c)) / st.input_scale(c);
  return Xs;
}

// ---------------------------------------------------------------------------

TEST(SparseGaussianProcess, FitcAndDtcEqualTheDenseFormulas) {
  const Data d = smoothData(120, 2, 1);
  RqGp gp(kernelFor(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const Standardization& st = gp.standardization();
  const MatrixXd Xs = standardizeRows(d.X, st);
  const VectorXd ys = (d.y.array() - st.output_mean) / st.output_scale;
  for (SparseApproximation a : {SparseApproximation::kFitc, SparseApproximation::kDtc}) {
    SparseOptions o;
    o.approximation = a;
    o.num_inducing = 15;
    RqSparse sp;
    ASSERT_TRUE(sp.fit(gp, o));
    MatrixXd Z(15, 2);
    for (int j = 0; j < 15; ++j) Z.row(j) = Xs.row(sp.selectedIndices()[static_cast<std::size_t>(j)]);
    EXPECT_LT((Z - sp.supportStandardized()).norm(), 1e-15);
    const DenseSparse ref(Xs, ys, Z, gp.kernel(), gp.noiseSigma(), a == SparseApproximation::kFitc,
                          o.jitter * gp.kernel().signalVariance());
    Rng rng(2);
    for (int t = 0; t < 30; ++t) {
      const VectorXd z = (VectorXd(2) << rng.uniform(-4, 4), rng.uniform(-4, 4)).finished();
      const VectorXd zs = (z - st.input_mean).cwiseQuotient(st.input_scale);
      const double m_ref = st.output_mean + st.output_scale * ref.mean(zs);
      const double v_ref = st.output_scale * st.output_scale * ref.variance(zs);
      EXPECT_NEAR(sp.mean(z), m_ref, 1e-8 * st.output_scale) << toString(a);
      EXPECT_NEAR(sp.variance(z), v_ref, 1e-8 * st.output_scale * st.output_scale) << toString(a);
    }
  }
}

TEST(SparseGaussianProcess, SubsetOfDataIsTheExactGpOnTheSubset) {
  const Data d = smoothData(200, 2, 3);
  RqGp gp(kernelFor(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  SparseOptions o;
  o.approximation = SparseApproximation::kSubsetOfData;
  o.selection = InducingSelection::kDistanceMaximizing;
  o.num_inducing = 25;
  o.jitter = 0.0;
  RqSparse sod;
  ASSERT_TRUE(sod.fit(gp, o));
  // The reference: an exact GP restored on the 25 selected standardised points.
  const MatrixXd Xs = standardizeRows(d.X, gp.standardization());
  const VectorXd ys = (d.y.array() - gp.standardization().output_mean) / gp.standardization().output_scale;
  MatrixXd Xm(25, 2);
  VectorXd ym(25);
  for (int j = 0; j < 25; ++j) {
    Xm.row(j) = Xs.row(sod.selectedIndices()[static_cast<std::size_t>(j)]);
    ym(j) = ys(sod.selectedIndices()[static_cast<std::size_t>(j)]);
  }
  RqGp sub(gp.kernel());
  ASSERT_TRUE(sub.restore(gp.kernel(), gp.noiseSigma(), gp.standardization(), Xm, ym, 0.0));
  Rng rng(4);
  for (int t = 0; t < 30; ++t) {
    const Eigen::Vector2d z(rng.uniform(-3, 3), rng.uniform(-3, 3));
    EXPECT_NEAR(sod.mean(z), sub.mean(z), 1e-10);
    EXPECT_NEAR(sod.variance(z), sub.variance(z), 1e-10);
  }
}

TEST(SparseGaussianProcess, PredictionsConvergeToTheExactGpAsMGrowsToN) {
  const Data d = smoothData(80, 2, 5);
  RqGp gp(kernelFor(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  for (SparseApproximation a : {SparseApproximation::kFitc, SparseApproximation::kDtc}) {
    std::vector<double> mean_err, var_err;
    for (int m : {5, 10, 20, 40, 80}) {
      SparseOptions o;
      o.num_inducing = m;
      o.approximation = a;
      o.jitter = 1e-10;
      RqSparse sp;
      ASSERT_TRUE(sp.fit(gp, o));
      double em = 0.0, ev = 0.0;
      Rng rng(6);
      for (int t = 0; t < 100; ++t) {
        const Eigen::Vector2d z(rng.uniform(-3, 3), rng.uniform(-3, 3));
        em = std::max(em, std::abs(sp.mean(z) - gp.mean(z)));
        ev = std::max(ev, std::abs(sp.variance(z) - gp.variance(z)));
      }
      mean_err.push_back(em);
      var_err.push_back(ev);
    }
    EXPECT_LT(mean_err.back(), 1e-6) << toString(a);
    EXPECT_LT(var_err.back(), 1e-6) << toString(a);
    EXPECT_LT(mean_err[3], 0.1 * mean_err[0]) << toString(a);
    EXPECT_LT(var_err[3], 0.1 * var_err[0]) << toString(a);
    for (std::size_t i = 1; i < mean_err.size(); ++i) EXPECT_LE(mean_err[i], 1.5 * mean_err[i - 1]) << toString(a);
  }
}

TEST(SparseGaussianProcess, MeanGradientEqualsCentralFiniteDifferences) {
  const Data d = smoothData(150, 3, 7);
  RqGp gp(kernelFor(3));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  RqSparse sp;
  ASSERT_TRUE(sp.fit(gp, SparseOptions{}));
  Rng rng(8);
  for (int t = 0; t < 20; ++t) {
    const Eigen::Vector3d z(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3));
    Eigen::Vector3d g;
    const double m = sp.mean(z, g);
    EXPECT_NEAR(m, sp.mean(z), 1e-14);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d zp = z, zm = z;
      zp(k) += 1e-5;
      zm(k) -= 1e-5;
      EXPECT_NEAR(g(k), (sp.mean(zp) - sp.mean(zm)) / 2e-5, 1e-7 * (1 + std::abs(g(k))));
    }
    double v = 0.0;
    EXPECT_EQ(sp.meanAndVariance(z, &v), sp.mean(z));
    EXPECT_EQ(v, sp.variance(z));
  }
}

TEST(SparseGaussianProcess, FitsDirectlyFromDataWithGivenHyperParameters) {
  const Data d = smoothData(100, 1, 9);
  RqGp gp(kernelFor(1));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  RqSparse a, b;
  ASSERT_TRUE(a.fit(gp));
  ASSERT_TRUE(b.fit(d.X, d.y, gp.kernel(), gp.noiseSigma(), gp.standardization()));
  EXPECT_EQ(a.weights(), b.weights());
  EXPECT_EQ(a.mean(VectorXd::Constant(1, 0.3)), b.mean(VectorXd::Constant(1, 0.3)));
  EXPECT_LT((b.supportPoints() - d.X(b.selectedIndices(), Eigen::all)).norm(), 1e-13);
}

TEST(SparseGaussianProcess, BadInputGivesAStatus) {
  const Data d = smoothData(30, 2, 10);
  RqSparse sp;
  const RationalQuadraticKernel k = kernelFor(2);
  const Standardization id = Standardization::identity(2);
  EXPECT_EQ(sp.fit(MatrixXd(0, 2), VectorXd(0), k, 0.1, id).status, Status::kInvalidArgument);
  EXPECT_EQ(sp.fit(d.X, d.y.head(10), k, 0.1, id).status, Status::kInvalidArgument);
  EXPECT_EQ(sp.fit(d.X.leftCols(1), d.y, k, 0.1, id).status, Status::kInvalidArgument);
  EXPECT_EQ(sp.fit(d.X, d.y, k, 0.0, id).status, Status::kInvalidArgument);
  EXPECT_EQ(sp.fit(d.X, d.y, k, 0.1, Standardization::identity(3)).status, Status::kInvalidArgument);
  MatrixXd X = d.X;
  X(2, 0) = std::nan("");
  EXPECT_EQ(sp.fit(X, d.y, k, 0.1, id).status, Status::kInvalidArgument);
  SparseOptions o;
  o.num_inducing = 0;
  EXPECT_EQ(sp.fit(d.X, d.y, k, 0.1, id, o).status, Status::kInvalidArgument);
  o.num_inducing = RqSparse::kMaxInducing + 1;
  EXPECT_EQ(sp.fit(d.X, d.y, k, 0.1, id, o).status, Status::kInvalidArgument);
  const RqGp unfitted(k);
  EXPECT_EQ(sp.fit(unfitted).status, Status::kInvalidArgument);
  EXPECT_FALSE(sp.fitted());
  // More inducing points than data are clipped to N.
  o.num_inducing = 100;
  ASSERT_TRUE(sp.fit(d.X, d.y, k, 0.1, id, o));
  EXPECT_EQ(sp.numInducing(), 30);
}

TEST(SparseGaussianProcess, RestoreValidatesItsInput) {
  const RationalQuadraticKernel k = kernelFor(2);
  const Standardization id = Standardization::identity(2);
  RqSparse sp;
  const MatrixXd U = MatrixXd::Random(3, 2);
  const VectorXd w = VectorXd::Random(3);
  const MatrixXd P = MatrixXd::Identity(3, 3);
  EXPECT_TRUE(sp.restore(k, 0.1, id, SparseApproximation::kFitc, U, w, P));
  EXPECT_EQ(sp.restore(k, 0.1, id, SparseApproximation::kFitc, U, w.head(2), P).status(), Status::kInvalidArgument);
  MatrixXd Pa = P;
  Pa(0, 1) = 1.0;
  EXPECT_EQ(sp.restore(k, 0.1, id, SparseApproximation::kFitc, U, w, Pa).status(), Status::kInvalidArgument);
  MatrixXd Un = U;
  Un(1, 1) = std::nan("");
  EXPECT_EQ(sp.restore(k, 0.1, id, SparseApproximation::kFitc, Un, w, P).status(), Status::kInvalidArgument);
  EXPECT_EQ(sp.restore(k, 0.1, id, SparseApproximation::kFitc, U.leftCols(1), w, P).status(), Status::kInvalidArgument);
}

// ---------------------------------------------------------------------------
// Inducing-point selection.

TEST(InducingPoints, EveryRuleGivesDistinctSeededIndices) {
  const Data d = smoothData(300, 2, 11);
  const RationalQuadraticKernel k = kernelFor(2);
  for (int seed : {1, 2}) {
    const std::vector<std::vector<int>> sets = {
        selectGreedyVariance(k, d.X, 40, static_cast<std::uint64_t>(seed)), selectKMeansPlusPlus(d.X, 40, static_cast<std::uint64_t>(seed)),
        selectDistanceMaximizing(d.X, 40), selectRandom(300, 40, static_cast<std::uint64_t>(seed))};
    for (const auto& s : sets) {
      EXPECT_EQ(s.size(), 40u);
      EXPECT_EQ(std::set<int>(s.begin(), s.end()).size(), 40u);
      for (int i : s) EXPECT_TRUE(i >= 0 && i < 300);
    }
    EXPECT_EQ(selectKMeansPlusPlus(d.X, 40, static_cast<std::uint64_t>(seed)), sets[1]);
    EXPECT_EQ(selectGreedyVariance(k, d.X, 40, static_cast<std::uint64_t>(seed)), sets[0]);
  }
  EXPECT_NE(selectRandom(300, 40, 1), selectRandom(300, 40, 2));
}

TEST(InducingPoints, KMeansPlusPlusFindsEveryCluster) {
  Rng rng(12);
  MatrixXd X(300, 2);
  const MatrixXd centres = (MatrixXd(3, 2) << 0, 0, 10, 0, 0, 10).finished();
  for (int i = 0; i < 300; ++i) X.row(i) = centres.row(i % 3) + 0.1 * Eigen::RowVector2d(rng.normal(), rng.normal());
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    std::set<int> clusters;
    for (int i : selectKMeansPlusPlus(X, 3, seed)) clusters.insert(i % 3);
    EXPECT_EQ(clusters.size(), 3u) << "seed " << seed;
  }
}

TEST(InducingPoints, DistanceMaximizingSpreadsOverTheRangeLikeDataDrivenMpc) {
  // 1-D: one point per histogram bin, nearest each bin's median.
  Rng rng(13);
  MatrixXd X(1000, 1);
  for (int i = 0; i < 1000; ++i) X(i, 0) = rng.uniform(0, 1);
  const std::vector<int> s = selectDistanceMaximizing(X, 10);
  ASSERT_EQ(s.size(), 10u);
  std::set<int> bins;
  for (int i : s) bins.insert(std::min(9, static_cast<int>(X(i, 0) * 10)));
  EXPECT_EQ(bins.size(), 10u);
  // 2-D: farthest-point sampling reaches the corners of a square first.
  MatrixXd G(121, 2);
  for (int i = 0; i < 11; ++i)
    for (int j = 0; j < 11; ++j) G.row(11 * i + j) = Eigen::RowVector2d(i, j);
  const std::vector<int> c = selectDistanceMaximizing(G, 5);
  EXPECT_EQ(c[0], 60);  // The centre, nearest the mean.
  std::set<int> corners(c.begin() + 1, c.end());
  EXPECT_EQ(corners, (std::set<int>{0, 10, 110, 120}));
}

TEST(InducingPoints, GreedyVarianceStopsWhenTheDataAreExplained) {
  MatrixXd X(50, 1);
  for (int i = 0; i < 50; ++i) X(i, 0) = i % 5;  // Five distinct inputs.
  const std::vector<int> s = selectGreedyVariance(kernelFor(1), X, 20, 1);
  EXPECT_EQ(s.size(), 5u);
  std::set<double> values;
  for (int i : s) values.insert(X(i, 0));
  EXPECT_EQ(values.size(), 5u);
}

// ---------------------------------------------------------------------------
// Online use.

GpOptions rawOptions(int max_samples) {
  GpOptions o;
  o.standardize_inputs = o.standardize_outputs = false;
  o.max_samples = max_samples;
  o.noise_sigma = 0.1;
  return o;
}

void expectSameGp(const RqGp& a, const RqGp& b) {
  ASSERT_EQ(a.numSamples(), b.numSamples());
  EXPECT_LT((a.trainingInputs() - b.trainingInputs()).norm(), 1e-15);
  EXPECT_NEAR(a.logMarginalLikelihood(), b.logMarginalLikelihood(), 1e-10 * std::abs(b.logMarginalLikelihood()));
  Rng rng(14);
  for (int t = 0; t < 30; ++t) {
    const Eigen::Vector2d z(rng.uniform(-3, 3), rng.uniform(-3, 3));
    EXPECT_NEAR(a.mean(z), b.mean(z), 1e-10);
    EXPECT_NEAR(a.variance(z), b.variance(z), 1e-10);
  }
}

TEST(OnlineGaussianProcess, RankOneUpdatesEqualARefit) {
  const Data d = smoothData(60, 2, 15);
  RqGp online(kernelFor(2), rawOptions(0));
  ASSERT_TRUE(online.fit(d.X.topRows(20), d.y.head(20)));
  for (int i = 20; i < 60; ++i) ASSERT_TRUE(online.addSample(d.X.row(i), d.y(i)));
  RqGp batch(kernelFor(2), rawOptions(0));
  ASSERT_TRUE(batch.fit(d.X, d.y));
  expectSameGp(online, batch);
}

TEST(OnlineGaussianProcess, TheBoundedBufferDropsTheOldestAndEqualsARefitOnTheWindow) {
  const Data d = smoothData(70, 2, 16);
  RqGp online(kernelFor(2), rawOptions(25));
  ASSERT_TRUE(online.fit(d.X.topRows(25), d.y.head(25)));
  for (int i = 25; i < 70; ++i) {
    ASSERT_TRUE(online.addSample(d.X.row(i), d.y(i)));
    EXPECT_EQ(online.numSamples(), 25);
  }
  RqGp window(kernelFor(2), rawOptions(0));
  ASSERT_TRUE(window.fit(d.X.bottomRows(25), d.y.tail(25)));
  expectSameGp(online, window);
  EXPECT_LT((online.trainingTargets() - d.y.tail(25)).norm(), 1e-15);
  // fit() with more rows than the buffer keeps the newest ones.
  RqGp clipped(kernelFor(2), rawOptions(25));
  ASSERT_TRUE(clipped.fit(d.X, d.y));
  expectSameGp(clipped, window);
}

TEST(OnlineGaussianProcess, UpdatesKeepTheStandardisationOfTheLastFit) {
  const Data d = smoothData(40, 2, 17);
  GpOptions o;
  RqGp online(kernelFor(2), o);
  ASSERT_TRUE(online.fit(d.X.topRows(20), d.y.head(20)));
  const Standardization st = online.standardization();
  for (int i = 20; i < 40; ++i) ASSERT_TRUE(online.addSample(d.X.row(i), d.y(i)));
  EXPECT_EQ(online.standardization().input_mean, st.input_mean);
  RqGp ref(kernelFor(2), o);
  ASSERT_TRUE(ref.restore(online.kernel(), online.noiseSigma(), st, standardizeRows(d.X, st),
                          (d.y.array() - st.output_mean) / st.output_scale, 0.0));
  expectSameGp(online, ref);
}

TEST(OnlineGaussianProcess, BadSamplesGiveAStatusAndChangeNothing) {
  const Data d = smoothData(20, 2, 18);
  RqGp gp(kernelFor(2), rawOptions(0));
  EXPECT_EQ(gp.addSample(Eigen::Vector2d(0, 0), 1.0).status(), Status::kInvalidArgument);  // Not fitted.
  ASSERT_TRUE(gp.fit(d.X, d.y));
  EXPECT_EQ(gp.addSample(Eigen::Vector3d(0, 0, 0), 1.0).status(), Status::kInvalidArgument);
  EXPECT_EQ(gp.addSample(Eigen::Vector2d(0, std::nan("")), 1.0).status(), Status::kInvalidArgument);
  EXPECT_EQ(gp.addSample(Eigen::Vector2d(0, 0), std::nan("")).status(), Status::kInvalidArgument);
  EXPECT_EQ(gp.addSample(d.X.row(3), 0.0).status(), Status::kInvalidArgument);  // Duplicate.
  EXPECT_EQ(gp.numSamples(), 20);
  // A numerically singular update (duplicates allowed, no noise) is refused.
  GpOptions o = rawOptions(0);
  o.allow_duplicate_inputs = true;
  o.noise_sigma = 1e-9;
  RqGp tight(kernelFor(2), o);
  ASSERT_TRUE(tight.fit(d.X, d.y));
  const double m = tight.mean(Eigen::Vector2d(0.1, 0.1));
  EXPECT_EQ(tight.addSample(d.X.row(3), d.y(3)).status(), Status::kNumericalError);
  EXPECT_EQ(tight.numSamples(), 20);
  EXPECT_EQ(tight.mean(Eigen::Vector2d(0.1, 0.1)), m);
}


// ---------------------------------------------------------------------------
// Issue 10: non-finite queries and undefined casts.

TEST(SparseGaussianProcess, NonFiniteQueriesAreInvalidNotThePrior) {
  const Data d = smoothData(40, 2, 21);
  RqGp gp(kernelFor(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  RqSparse sp;
  ASSERT_TRUE(sp.fit(gp));
  const Eigen::Vector2d z(std::nan(""), 0.5);
  EXPECT_TRUE(std::isnan(sp.mean(z)));
  EXPECT_TRUE(std::isnan(sp.variance(z)));
  Eigen::Vector2d g = Eigen::Vector2d::Zero();
  EXPECT_TRUE(std::isnan(sp.mean(z, g)));
  EXPECT_TRUE(g.array().isNaN().all());
  MatrixXd Z(2, 2);
  Z << 0.1, 0.2, std::numeric_limits<double>::infinity(), 0.0;
  VectorXd m, v;
  const Check c = sp.predict(Z, &m, &v);
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("query row 1"), std::string::npos) << c.message();
  // Finite queries: predict() is the point-wise mean and variance.
  Z(1, 0) = -0.4;
  ASSERT_TRUE(sp.predict(Z, &m, &v));
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(m(i), sp.mean(Z.row(i)));
    EXPECT_EQ(v(i), sp.variance(Z.row(i)));
  }
}

TEST(InducingPoints, DistanceMaximizingOnARangeThatOverflowsStaysDefined) {
  // hi - lo = 2e308 overflows to inf; the old bin index was inf / inf = NaN cast to
  // int (undefined; clang's -fsanitize=float-cast-overflow reports it).
  MatrixXd X(5, 1);
  X << -1e308, -5e307, 0.0, 5e307, 1e308;
  const std::vector<int> s = selectDistanceMaximizing(X, 3);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(std::set<int>(s.begin(), s.end()).size(), 3u);
  // The extremes land in the first and last of the three bins.
  EXPECT_EQ(s.front(), 0);
  // A single distinct value: one point, no division by a zero width.
  const std::vector<int> one = selectDistanceMaximizing(MatrixXd::Constant(4, 1, 2.0), 3);
  EXPECT_EQ(one.size(), 1u);
}

}  // namespace
}  // namespace kinojgm
