// Kernels and the exact GaussianProcess against independent references: the
// kernel formulas written out with std::pow, dense LDLT solves of the full kernel
// matrix, central finite differences, and data drawn from known hyper-parameters.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/gp.hpp"

namespace kinojgm {

// Every member of the double instantiations compiles (STYLE.md rule 6).
template class GaussianProcess<RationalQuadraticKernel>;
template class GaussianProcess<SquaredExponentialKernel>;

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RqGp = GaussianProcess<RationalQuadraticKernel>;
using SeGp = GaussianProcess<SquaredExponentialKernel>;

// ---------------------------------------------------------------------------
// Independent references.

// The paper's formula, written out: sigma_f^2 (1 + d^T L^-2 d / (2 alpha))^-alpha.
double rqReference(const VectorXd& a, const VectorXd& b, double sf, const VectorXd& l, double alpha) {
  double r2 = 0.0;
  for (int d = 0; d < a.size(); ++d) r2 += (a(d) - b(d)) * (a(d) - b(d)) / (l(d) * l(d));
  return sf * sf * std::pow(1.0 + r2 / (2.0 * alpha), -alpha);
}

double seReference(const VectorXd& a, const VectorXd& b, double sf, const VectorXd& l) {
  double r2 = 0.0;
  for (int d = 0; d < a.size(); ++d) r2 += (a(d) - b(d)) * (a(d) - b(d)) / (l(d) * l(d));
  return sf * sf * std::exp(-0.5 * r2);
}

struct Data {
  MatrixXd X;
  VectorXd y;
};

Data randomData(int n, int dim, std::uint64_t seed, double offset = 0.0, double scale = 1.0) {
  Rng rng(seed);
  Data d{MatrixXd(n, dim), VectorXd(n)};
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim; ++k) d.X(i, k) = offset + scale * rng.uniform(-3, 3);
    d.y(i) = 5.0 + 2.0 * std::sin(d.X.row(i).sum() / scale) + 0.1 * rng.normal();
  }
  return d;
}

// Dense exact-GP prediction with LDLT of the full kernel matrix, standardising like
// the documentation says (population mean and standard deviation).
struct DenseGp {
  MatrixXd Xs;
  VectorXd ys, mu, sd;
  double ym, ysd, noise_var;
  RationalQuadraticKernel k;
  Eigen::LDLT<MatrixXd> ldlt;

  DenseGp(const Data& d, const RationalQuadraticKernel& kernel, double noise, bool standardize) : k(kernel) {
    const int n = static_cast<int>(d.X.rows());
    mu = VectorXd::Zero(d.X.cols());
    sd = VectorXd::Ones(d.X.cols());
    ym = 0;
    ysd = 1;
    if (standardize) {
      for (int c = 0; c < d.X.cols(); ++c) {
        mu(c) = d.X.col(c).mean();
        sd(c) = std::sqrt((d.X.col(c).array() - mu(c)).square().sum() / n);
      }
      ym = d.y.mean();
      ysd = std::sqrt((d.y.array() - ym).square().sum() / n);
    }
    Xs = d.X;
    for (int c = 0; c < d.X.cols(); ++c) Xs.col(c) = (Xs.col(c).array() - mu(c)) / sd(c);
    ys = (d.y.array() - ym) / ysd;
    noise_var = noise * noise;
    MatrixXd K(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        K(i, j) = rqReference(Xs.row(i).transpose(), Xs.row(j).transpose(), k.sigmaF(), k.lengthScales(), k.alpha()) +
                  (i == j ? noise_var : 0.0);
    ldlt.compute(K);
  }
  VectorXd kvec(const VectorXd& z) const {
    const VectorXd zs = (z - mu).cwiseQuotient(sd);
    VectorXd kv(Xs.rows());
    for (int i = 0; i < Xs.rows(); ++i)
      kv(i) = rqReference(zs, Xs.row(i).transpose(), k.sigmaF(), k.lengthScales(), k.alpha());
    return kv;
  }
  double mean(const VectorXd& z) const { return ym + ysd * kvec(z).dot(ldlt.solve(ys)); }
  double variance(const VectorXd& z) const {
    const VectorXd kv = kvec(z);
    return ysd * ysd * (k.signalVariance() - kv.dot(ldlt.solve(kv)));
  }
  double lml() const {
    const double n = static_cast<double>(ys.size());
    return -0.5 * ys.dot(ldlt.solve(ys)) - 0.5 * ldlt.vectorD().array().log().sum() - 0.5 * n * std::log(2 * kPi);
  }
};

RationalQuadraticKernel someRq(int dim) {
  VectorXd l(dim);
  for (int d = 0; d < dim; ++d) l(d) = 0.6 + 0.4 * d;
  return RationalQuadraticKernel(1.3, l, 0.8);
}

// ---------------------------------------------------------------------------
// Kernels.

TEST(Kernels, RationalQuadraticIsThePapersFormula) {
  Rng rng(1);
  const VectorXd l = (VectorXd(3) << 0.5, 1.5, 3.0).finished();
  const RationalQuadraticKernel k(1.7, l, 0.4);
  for (int t = 0; t < 50; ++t) {
    VectorXd a(3), b(3);
    for (int d = 0; d < 3; ++d) a(d) = rng.uniform(-2, 2), b(d) = rng.uniform(-2, 2);
    EXPECT_NEAR(k(a, b), rqReference(a, b, 1.7, l, 0.4), 1e-14);
  }
  EXPECT_DOUBLE_EQ(k(l, l), 1.7 * 1.7);
  EXPECT_EQ(k.numParams(), 5);
}

TEST(Kernels, SquaredExponentialIsTheLimitOfLargeAlpha) {
  Rng rng(2);
  const VectorXd l = (VectorXd(2) << 0.7, 1.1).finished();
  const SquaredExponentialKernel se(0.9, l);
  const RationalQuadraticKernel rq(0.9, l, 1e8);
  for (int t = 0; t < 20; ++t) {
    VectorXd a(2), b(2);
    for (int d = 0; d < 2; ++d) a(d) = rng.uniform(-2, 2), b(d) = rng.uniform(-2, 2);
    EXPECT_NEAR(se(a, b), seReference(a, b, 0.9, l), 1e-15);
    EXPECT_NEAR(rq(a, b), se(a, b), 1e-7);
  }
}

template <class K>
void expectParamGradientMatchesFiniteDifferences(K k) {
  Rng rng(3);
  const int P = k.numParams();
  for (int t = 0; t < 20; ++t) {
    VectorXd a(k.inputDim()), b(k.inputDim());
    for (int d = 0; d < k.inputDim(); ++d) a(d) = rng.uniform(-2, 2), b(d) = rng.uniform(-2, 2);
    VectorXd g(P);
    const double v = k.valueAndParamGradient(a, b, g);
    EXPECT_DOUBLE_EQ(v, k(a, b));
    const VectorXd theta = k.logParams();
    for (int p = 0; p < P; ++p) {
      const double h = 1e-6;
      K kp = k, km = k;
      VectorXd tp = theta, tm = theta;
      tp(p) += h;
      tm(p) -= h;
      ASSERT_TRUE(kp.setLogParams(tp));
      ASSERT_TRUE(km.setLogParams(tm));
      const double fd = (kp(a, b) - km(a, b)) / (2 * h);
      EXPECT_NEAR(g(p), fd, 1e-8 * (1 + std::abs(fd))) << "parameter " << p;
    }
  }
}

TEST(Kernels, HyperParameterGradientsEqualCentralFiniteDifferences) {
  expectParamGradientMatchesFiniteDifferences(someRq(3));
  expectParamGradientMatchesFiniteDifferences(RationalQuadraticKernel(0.5, VectorXd::Constant(1, 2.0), 30.0));
  expectParamGradientMatchesFiniteDifferences(SquaredExponentialKernel(1.2, (VectorXd(2) << 0.4, 2.5).finished()));
}

template <class K>
void expectInputGradientMatchesFiniteDifferences(const K& k) {
  Rng rng(4);
  for (int t = 0; t < 20; ++t) {
    VectorXd a(k.inputDim()), b(k.inputDim()), g(k.inputDim());
    for (int d = 0; d < k.inputDim(); ++d) a(d) = rng.uniform(-2, 2), b(d) = rng.uniform(-2, 2);
    k.valueAndInputGradient(a, b, g);
    for (int d = 0; d < k.inputDim(); ++d) {
      VectorXd ap = a, am = a;
      ap(d) += 1e-6;
      am(d) -= 1e-6;
      const double fd = (k(ap, b) - k(am, b)) / 2e-6;
      EXPECT_NEAR(g(d), fd, 1e-8 * (1 + std::abs(fd)));
    }
  }
}

TEST(Kernels, InputGradientsEqualCentralFiniteDifferences) {
  expectInputGradientMatchesFiniteDifferences(someRq(3));
  expectInputGradientMatchesFiniteDifferences(SquaredExponentialKernel(1.2, (VectorXd(2) << 0.4, 2.5).finished()));
}

TEST(Kernels, VectorisedProfileEqualsTheScalarOne) {
  for (double alpha : {0.05, 1.0, 1e3, 1e7}) {
    const RationalQuadraticKernel k(1.4, VectorXd::Ones(1), alpha);
    const KernelChunk r2 = (KernelChunk() << 0.0, 1e-9, 0.7, 40.0).finished();
    KernelChunk v, s;
    k.profile(r2, &v, &s);
    for (int i = 0; i < kKernelChunk; ++i) {
      double si = 0.0;
      const double vi = k.profile(r2(i), &si);
      EXPECT_NEAR(v(i), vi, 1e-13 * vi) << "alpha " << alpha;
      EXPECT_NEAR(s(i), si, 1e-13 * std::abs(si)) << "alpha " << alpha;
    }
  }
}

std::int64_t ulpDistance(double a, double b) {
  if (a == b) return 0;
  std::int64_t ia = 0, ib = 0;
  std::memcpy(&ia, &a, sizeof a);
  std::memcpy(&ib, &b, sizeof b);
  return ia > ib ? ia - ib : ib - ia;
}

TEST(Kernels, VectorisedExpAndLog1pAreWithinAFewUlpOfTheStandardLibrary) {
  Rng rng(5);
  std::int64_t worst_exp = 0, worst_log = 0;
  for (int t = 0; t < 100000; ++t) {
    KernelChunk y, x, e, l;
    for (int i = 0; i < kKernelChunk; ++i) {
      const double u = rng.uniform();
      y(i) = -u * (t % 3 == 0 ? 708.0 : t % 3 == 1 ? 5.0 : 1e-3);
      x(i) = t % 4 == 0 ? std::pow(10.0, -300.0 * u) : t % 4 == 1 ? 10.0 * u : t % 4 == 2 ? 1e6 * u : 1e-6 * u;
    }
    detail::vexp(y, &e);
    detail::vlog1p(x, &l);
    for (int i = 0; i < kKernelChunk; ++i) {
      worst_exp = std::max(worst_exp, ulpDistance(e(i), std::exp(y(i))));
      worst_log = std::max(worst_log, ulpDistance(l(i), std::log1p(x(i))));
    }
  }
  EXPECT_LE(worst_exp, 2);
  EXPECT_LE(worst_log, 3);
  KernelChunk z = KernelChunk::Zero(), e, l;
  detail::vexp(z, &e);
  detail::vlog1p(z, &l);
  EXPECT_TRUE((e == 1.0).all());
  EXPECT_TRUE((l == 0.0).all());
  detail::vexp((KernelChunk() << -709.0, -1e300, -708.0, 1.0).finished(), &e);
  EXPECT_EQ(e(0), 0.0);
  EXPECT_EQ(e(1), 0.0);
  EXPECT_LE(ulpDistance(e(2), std::exp(-708.0)), 2);
  EXPECT_LE(ulpDistance(e(3), std::exp(1.0)), 2);
}

TEST(Kernels, Avx2RationalQuadraticSumIsBitForBitThePortableOne) {
  if (!detail::rqKernelSumAvx2Available()) GTEST_SKIP() << "no AVX2 on this CPU (or build)";
  Rng rng(808);
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int dim = 1 + trial % 4;
    const int rows = 4 * (1 + trial % 13);
    const int stride = rows + 4 * (trial % 2);
    const double alpha = trial % 5 == 0 ? 1e6 : std::pow(10.0, rng.uniform(-1.5, 2.0));
    const RationalQuadraticKernel k(rng.uniform(0.1, 3.0), VectorXd::Ones(dim), alpha);
    std::vector<double> pts(static_cast<std::size_t>(stride) * dim), w(rows), a(dim), b(dim);
    for (double& v : pts) v = rng.uniform(-3.0, 3.0);
    for (double& v : w) v = rng.uniform(-2.0, 2.0);
    for (int d = 0; d < dim; ++d) {
      a[d] = rng.uniform(0.2, 2.0);
      b[d] = rng.uniform(-1.0, 1.0);
    }
    const VectorXd z = VectorXd::Random(dim) * 4.0;
    const detail::ScaledSupport s{pts.data(), stride, rows, dim, a.data(), b.data()};
    double g1[4] = {0.5, -0.25, 1.0, 2.0}, g2[4] = {0.5, -0.25, 1.0, 2.0};
    const double m1 = detail::weightedKernelSumPortable(k, z, s, w.data(), g1);
    const double m2 = detail::weightedKernelSum(k, z, s, w.data(), g2);
    EXPECT_EQ(std::memcmp(&m1, &m2, sizeof m1), 0) << "trial " << trial << ": " << m1 << " vs " << m2;
    for (int d = 0; d < dim; ++d) EXPECT_EQ(std::memcmp(&g1[d], &g2[d], sizeof g1[d]), 0) << "trial " << trial;
    const double n1 = detail::weightedKernelSumPortable(k, z, s, w.data(), nullptr);
    const double n2 = detail::weightedKernelSum(k, z, s, w.data(), nullptr);
    EXPECT_EQ(std::memcmp(&n1, &n2, sizeof n1), 0) << "trial " << trial;
    ++compared;
  }
  EXPECT_EQ(compared, 400);
}

TEST(Kernels, InvalidHyperParametersThrowOrAreRejected) {
  EXPECT_THROW(RationalQuadraticKernel(0.0, VectorXd::Ones(1), 1.0), std::invalid_argument);
  EXPECT_THROW(RationalQuadraticKernel(1.0, VectorXd::Ones(1), -1.0), std::invalid_argument);
  EXPECT_THROW(RationalQuadraticKernel(1.0, VectorXd::Zero(1), 1.0), std::invalid_argument);
  EXPECT_THROW(SquaredExponentialKernel(1.0, VectorXd()), std::invalid_argument);
  EXPECT_THROW(RationalQuadraticKernel(0), std::invalid_argument);
  RationalQuadraticKernel k(2);
  const VectorXd before = k.logParams();
  EXPECT_EQ(k.setLogParams(VectorXd::Zero(3)).status(), Status::kInvalidArgument);
  EXPECT_EQ(k.setLogParams(VectorXd::Constant(4, std::nan(""))).status(), Status::kInvalidArgument);
  EXPECT_EQ(k.logParams(), before);
  EXPECT_EQ(parseKernelKind("rq").value(), KernelKind::kRationalQuadratic);
  EXPECT_EQ(parseKernelKind("squared_exponential").value(), KernelKind::kSquaredExponential);
  EXPECT_FALSE(parseKernelKind("matern"));
}

// ---------------------------------------------------------------------------
// Exact GP against a dense LDLT of the full kernel matrix.

void expectMatchesDense(const Data& d, bool standardize) {
  GpOptions o;
  o.standardize_inputs = o.standardize_outputs = standardize;
  o.noise_sigma = standardize ? 0.2 : 0.3;
  RqGp gp(someRq(2), o);
  const FitReport r = gp.fit(d.X, d.y);
  ASSERT_TRUE(r) << r.message;
  EXPECT_EQ(r.jitter, 0.0);
  const DenseGp ref(d, someRq(2), o.noise_sigma, standardize);
  const double ysd = std::sqrt((d.y.array() - d.y.mean()).square().mean());
  Rng rng(11);
  RqGp::Workspace ws;
  for (int t = 0; t < 40; ++t) {
    VectorXd z = d.X.row(static_cast<int>(rng.uniformIndex(d.X.rows()))).transpose();
    if (t % 2) z += 0.3 * VectorXd::Random(2);
    const double m = gp.mean(z), m_ref = ref.mean(z);
    EXPECT_NEAR(m, m_ref, 1e-9 * std::max(std::abs(m_ref), ysd));
    const double v = gp.variance(z, &ws), v_ref = ref.variance(z);
    EXPECT_NEAR(v, v_ref, 1e-9 * v_ref);
    EXPECT_EQ(gp.variance(z), v);
  }
  EXPECT_NEAR(gp.logMarginalLikelihood(), ref.lml(), 1e-9 * std::abs(ref.lml()));
}

TEST(GaussianProcess, MeanAndVarianceEqualADenseLdltSolveStandardised) {
  expectMatchesDense(randomData(60, 2, 5, 10.0, 4.0), true);
}

TEST(GaussianProcess, MeanAndVarianceEqualADenseLdltSolveInDataUnits) {
  expectMatchesDense(randomData(60, 2, 6), false);
}

TEST(GaussianProcess, BatchPredictionEqualsPointPredictions) {
  const Data d = randomData(37, 3, 8);
  RqGp gp(someRq(3));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const Data q = randomData(9, 3, 9);
  VectorXd m, v;
  ASSERT_TRUE(gp.predict(q.X, &m, &v));
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(m(i), gp.mean(q.X.row(i)));
    EXPECT_EQ(v(i), gp.variance(q.X.row(i)));
  }
  EXPECT_EQ(gp.predict(MatrixXd::Zero(2, 2), &m).status(), Status::kInvalidArgument);
}

TEST(GaussianProcess, MeanGradientEqualsCentralFiniteDifferences) {
  const Data d = randomData(50, 3, 12, 1.0, 2.0);
  RqGp gp(someRq(3));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  SeGp se(SquaredExponentialKernel(1.0, VectorXd::Constant(3, 0.8)));
  ASSERT_TRUE(se.fit(d.X, d.y));
  Rng rng(13);
  for (int t = 0; t < 20; ++t) {
    VectorXd z(3);
    for (int k = 0; k < 3; ++k) z(k) = rng.uniform(-5, 7);
    Eigen::Vector3d g, gse;
    const double m = gp.mean(z, g);
    EXPECT_NEAR(m, gp.mean(z), 1e-14 * (1 + std::abs(m)));
    se.mean(z, gse);
    for (int k = 0; k < 3; ++k) {
      VectorXd zp = z, zm = z;
      zp(k) += 1e-5;
      zm(k) -= 1e-5;
      EXPECT_NEAR(g(k), (gp.mean(zp) - gp.mean(zm)) / 2e-5, 1e-6 * (1 + std::abs(g(k))));
      EXPECT_NEAR(gse(k), (se.mean(zp) - se.mean(zm)) / 2e-5, 1e-6 * (1 + std::abs(gse(k))));
    }
  }
}

TEST(GaussianProcess, UnfittedPredictsThePrior) {
  const RqGp gp(someRq(2));
  EXPECT_FALSE(gp.fitted());
  EXPECT_EQ(gp.mean(Eigen::Vector2d(1, 2)), 0.0);
  EXPECT_DOUBLE_EQ(gp.variance(Eigen::Vector2d(1, 2)), 1.3 * 1.3);
  EXPECT_TRUE(std::isnan(gp.logMarginalLikelihood()));
  EXPECT_EQ(gp.logMarginalLikelihood(gp.logHyperparameters(), nullptr).status(), Status::kInvalidArgument);
}

TEST(DenseLinalg, BlockedInverseAndGramEqualADenseInverse) {
  for (int n : {1, 2, 7, 48, 49, 100, 203}) {
    const MatrixXd G = MatrixXd::Random(n, n);
    const MatrixXd K = G * G.transpose() + n * MatrixXd::Identity(n, n);
    const MatrixXd L = K.llt().matrixL();
    MatrixXd M = L;
    M.triangularView<Eigen::StrictlyUpper>().setConstant(std::nan(""));  // Never read.
    detail::invertLowerInPlace(M);
    const MatrixXd Linv = L.inverse();
    EXPECT_LT((MatrixXd(M.triangularView<Eigen::Lower>()) - MatrixXd(Linv.triangularView<Eigen::Lower>())).norm(),
              1e-12 * Linv.norm())
        << "n = " << n;
    EXPECT_TRUE(M.triangularView<Eigen::StrictlyUpper>().toDenseMatrix().hasNaN() || n == 1);
    detail::lowerGramInPlace(M);
    const MatrixXd Kinv = K.inverse();
    EXPECT_LT((MatrixXd(M.triangularView<Eigen::Lower>()) - MatrixXd(Kinv.triangularView<Eigen::Lower>())).norm(),
              1e-12 * Kinv.norm())
        << "n = " << n;
  }
}

// ---------------------------------------------------------------------------
// Log marginal likelihood.

template <class Gp>
void expectLmlGradientMatchesFiniteDifferences(Gp& gp, const Data& d) {
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const VectorXd theta = gp.logHyperparameters();
  Rng rng(21);
  for (int t = 0; t < 3; ++t) {
    VectorXd th = theta;
    for (int p = 0; p < th.size(); ++p) th(p) += rng.uniform(-0.5, 0.5);
    VectorXd g;
    const Result<double> f = gp.logMarginalLikelihood(th, &g);
    ASSERT_TRUE(f);
    EXPECT_EQ(f.value(), gp.logMarginalLikelihood(th, nullptr).value());
    for (int p = 0; p < th.size(); ++p) {
      VectorXd tp = th, tm = th;
      tp(p) += 1e-5;
      tm(p) -= 1e-5;
      const double fd = (gp.logMarginalLikelihood(tp, nullptr).value() - gp.logMarginalLikelihood(tm, nullptr).value()) / 2e-5;
      EXPECT_NEAR(g(p), fd, 1e-5 * (1 + std::abs(fd))) << "parameter " << p;
    }
  }
}

TEST(GaussianProcess, LogMarginalLikelihoodGradientEqualsCentralFiniteDifferences) {
  RqGp rq(someRq(2));
  expectLmlGradientMatchesFiniteDifferences(rq, randomData(40, 2, 22));
  SeGp se(SquaredExponentialKernel(3));
  expectLmlGradientMatchesFiniteDifferences(se, randomData(40, 3, 23));
}

TEST(GaussianProcess, LogMarginalLikelihoodAtAnyThetaEqualsADenseComputation) {
  const Data d = randomData(45, 2, 24);
  RqGp gp(someRq(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const RationalQuadraticKernel other(0.7, (VectorXd(2) << 2.0, 0.3).finished(), 5.0);
  VectorXd theta(5);
  theta << other.logParams(), std::log(0.05);
  const DenseGp ref(d, other, 0.05, true);
  EXPECT_NEAR(gp.logMarginalLikelihood(theta, nullptr).value(), ref.lml(), 1e-9 * std::abs(ref.lml()));
  // The GP itself is unchanged.
  EXPECT_EQ(gp.kernel().alpha(), 0.8);
}

// ---------------------------------------------------------------------------
// Hyper-parameter optimisation.

// n samples of a zero-mean GP prior with the SE kernel (sf, l) plus noise sn, drawn
// with a dense Cholesky of the test's own kernel matrix.
Data drawFromPrior(int n, double sf, const VectorXd& l, double sn, std::uint64_t seed) {
  Rng rng(seed);
  const int dim = static_cast<int>(l.size());
  Data d{MatrixXd(n, dim), VectorXd(n)};
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < dim; ++k) d.X(i, k) = rng.uniform(-4, 4);
  MatrixXd K(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) K(i, j) = seReference(d.X.row(i).transpose(), d.X.row(j).transpose(), sf, l) + (i == j ? sn * sn : 0.0);
  const Eigen::LLT<MatrixXd> llt(K);
  VectorXd e(n);
  for (int i = 0; i < n; ++i) e(i) = rng.normal();
  d.y = llt.matrixL() * e;
  return d;
}

TEST(GaussianProcess, FittingDataFromKnownHyperParametersRecoversThem) {
  const VectorXd l_true = (VectorXd(2) << 0.8, 2.0).finished();
  const double sf_true = 1.5, sn_true = 0.1;
  const Data d = drawFromPrior(250, sf_true, l_true, sn_true, 31);
  GpOptions o;
  o.standardize_inputs = o.standardize_outputs = false;  // Hyper-parameters in data units.
  o.noise_sigma = 0.5;
  SeGp gp(SquaredExponentialKernel(2), o);
  ASSERT_TRUE(gp.fit(d.X, d.y));
  HyperOptOptions h;
  h.restarts = 1;
  const HyperOptReport rep = gp.optimizeHyperparameters(h);
  ASSERT_TRUE(rep.usable()) << rep.message;
  EXPECT_EQ(rep.status, Status::kOk);
  EXPECT_GT(rep.log_marginal_likelihood, rep.initial_log_marginal_likelihood + 10.0);
  // The maximum-likelihood estimate must explain the data at least as well as the truth.
  VectorXd theta_true(4);
  theta_true << std::log(sf_true), l_true.array().log().matrix(), std::log(sn_true);
  EXPECT_GE(rep.log_marginal_likelihood, gp.logMarginalLikelihood(theta_true, nullptr).value() - 1e-6);
  // Tolerances: ~3 sampling standard deviations of the estimates for N = 250 points
  // and ~25 correlation lengths of data (sigma_f: 50 %, length scales: 30 %, noise: 20 %).
  EXPECT_NEAR(gp.kernel().sigmaF(), sf_true, 0.5 * sf_true);
  EXPECT_NEAR(gp.kernel().lengthScales()(0), l_true(0), 0.3 * l_true(0));
  EXPECT_NEAR(gp.kernel().lengthScales()(1), l_true(1), 0.3 * l_true(1));
  EXPECT_NEAR(gp.noiseSigma(), sn_true, 0.2 * sn_true);
  EXPECT_EQ(rep.log_marginal_likelihood, gp.logMarginalLikelihood());
  EXPECT_EQ(rep.log_hyperparameters, gp.logHyperparameters());
}

TEST(GaussianProcess, RationalQuadraticFitRaisesTheLikelihoodAndFindsTheNoise) {
  const Data d = drawFromPrior(200, 1.0, VectorXd::Constant(1, 0.6), 0.2, 32);
  GpOptions o;
  o.standardize_inputs = o.standardize_outputs = false;
  RqGp gp(RationalQuadraticKernel(1), o);
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const HyperOptReport rep = gp.optimizeHyperparameters();
  ASSERT_EQ(rep.status, Status::kOk) << rep.message;
  EXPECT_GT(rep.log_marginal_likelihood, rep.initial_log_marginal_likelihood);
  EXPECT_NEAR(gp.noiseSigma(), 0.2, 0.2 * 0.2);
  // Every start's end point is at most the reported optimum.
  for (const HyperOptStart& s : rep.starts) {
    if (s.usable) {
      EXPECT_LE(s.log_marginal_likelihood, rep.log_marginal_likelihood + 1e-9);
    }
  }
  EXPECT_EQ(rep.starts.size(), 3u);
}

TEST(GaussianProcess, OptimisationIsDeterministicForASeed) {
  const Data d = randomData(60, 2, 33);
  HyperOptOptions h;
  h.restarts = 2;
  h.seed = 77;
  RqGp a(someRq(2)), b(someRq(2));
  ASSERT_TRUE(a.fit(d.X, d.y));
  ASSERT_TRUE(b.fit(d.X, d.y));
  const HyperOptReport ra = a.optimizeHyperparameters(h);
  const HyperOptReport rb = b.optimizeHyperparameters(h);
  EXPECT_EQ(ra.log_hyperparameters, rb.log_hyperparameters);
  EXPECT_EQ(a.mean(Eigen::Vector2d(0.1, 0.2)), b.mean(Eigen::Vector2d(0.1, 0.2)));
}

TEST(GaussianProcess, EveryOptimiserImprovesTheLikelihoodWithinTheBounds) {
  const Data d = randomData(50, 1, 34);
  for (HyperOptimizer alg : {HyperOptimizer::kLbfgs, HyperOptimizer::kSlsqp, HyperOptimizer::kMma,
                             HyperOptimizer::kTnewton, HyperOptimizer::kBobyqa, HyperOptimizer::kNelderMead}) {
    RqGp gp(RationalQuadraticKernel(1));
    ASSERT_TRUE(gp.fit(d.X, d.y));
    HyperOptOptions h;
    h.algorithm = alg;
    h.restarts = 0;
    h.max_evaluations = 300;
    h.bounds.alpha_max = 50.0;
    const HyperOptReport rep = gp.optimizeHyperparameters(h);
    ASSERT_TRUE(rep.usable()) << toString(alg) << ": " << rep.message;
    EXPECT_GT(rep.log_marginal_likelihood, rep.initial_log_marginal_likelihood + 1.0) << toString(alg);
    EXPECT_LE(gp.kernel().alpha(), 50.0 * (1 + 1e-12)) << toString(alg);
  }
}

TEST(GaussianProcess, ATimeBudgetGivesTimeoutWithTheBestResultSoFarInstalled) {
  const Data d = randomData(400, 2, 35);
  RqGp gp(someRq(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  const double lml0 = gp.logMarginalLikelihood();
  const HyperOptReport rep = gp.refit(1e-3);  // Far less than one evaluation at N = 400.
  EXPECT_EQ(rep.status, Status::kTimeout) << rep.message;
  EXPECT_TRUE(rep.usable());
  EXPECT_GE(gp.logMarginalLikelihood(), lml0);
  EXPECT_TRUE(gp.fitted());
  EXPECT_EQ(rep.starts.size(), 1u);
}

TEST(GaussianProcess, OptimiserOptionsAreValidated) {
  const Data d = randomData(20, 1, 36);
  RqGp gp(RationalQuadraticKernel(1));
  HyperOptOptions h;
  EXPECT_EQ(gp.optimizeHyperparameters(h).status, Status::kInvalidArgument);  // Not fitted.
  ASSERT_TRUE(gp.fit(d.X, d.y));
  h.restarts = -1;
  EXPECT_EQ(gp.optimizeHyperparameters(h).status, Status::kInvalidArgument);
  h = {};
  h.bounds.length_scale_min = 2.0;
  h.bounds.length_scale_max = 1.0;
  EXPECT_EQ(gp.optimizeHyperparameters(h).status, Status::kInvalidArgument);
  h = {};
  h.max_evaluations = 0;
  EXPECT_EQ(gp.optimizeHyperparameters(h).status, Status::kInvalidArgument);
}

TEST(GaussianProcess, FixedNoiseStaysFixed) {
  const Data d = randomData(40, 1, 37);
  RqGp gp(RationalQuadraticKernel(1));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  HyperOptOptions h;
  h.optimize_noise = false;
  ASSERT_TRUE(gp.optimizeHyperparameters(h).usable());
  EXPECT_EQ(gp.noiseSigma(), 0.1);
}

// ---------------------------------------------------------------------------
// Conditioning and bad input.

TEST(GaussianProcess, JitterEscalatesWhenTheMatrixIsSingularAndIsReported) {
  // Duplicated inputs with (almost) no noise make K + sigma_n^2 I singular.
  Data d = randomData(30, 1, 41);
  d.X.bottomRows(10) = d.X.topRows(10);
  GpOptions o;
  o.allow_duplicate_inputs = true;
  o.noise_sigma = 1e-12;
  RqGp gp(RationalQuadraticKernel(0.5, VectorXd::Constant(1, 3.0), 1.0), o);
  const FitReport r = gp.fit(d.X, d.y);
  ASSERT_TRUE(r) << r.message;
  EXPECT_GT(r.jitter, 0.0);
  EXPECT_GT(r.jitter_attempts, 0);
  EXPECT_EQ(gp.jitter(), r.jitter);
  EXPECT_TRUE(std::isfinite(gp.mean(d.X.row(0))));
  o.max_jitter_attempts = 0;
  RqGp strict(RationalQuadraticKernel(0.5, VectorXd::Constant(1, 3.0), 1.0), o);
  const FitReport s = strict.fit(d.X, d.y);
  EXPECT_EQ(s.status, Status::kNumericalError);
  EXPECT_FALSE(strict.fitted());
}

TEST(GaussianProcess, BadDataGivesInvalidArgumentAndChangesNothing) {
  const Data good = randomData(20, 2, 42);
  RqGp gp(someRq(2));
  ASSERT_TRUE(gp.fit(good.X, good.y));
  const double m0 = gp.mean(Eigen::Vector2d(0.3, 0.4));
  auto expectBad = [&](const MatrixXd& X, const VectorXd& y, const char* what) {
    const FitReport r = gp.fit(X, y);
    EXPECT_EQ(r.status, Status::kInvalidArgument) << what;
    EXPECT_FALSE(r.message.empty()) << what;
    EXPECT_EQ(gp.mean(Eigen::Vector2d(0.3, 0.4)), m0) << what;
    EXPECT_EQ(gp.numSamples(), 20) << what;
  };
  expectBad(MatrixXd(0, 2), VectorXd(0), "empty");
  MatrixXd X = good.X;
  X(4, 1) = std::nan("");
  expectBad(X, good.y, "NaN input");
  VectorXd y = good.y;
  y(3) = std::numeric_limits<double>::infinity();
  expectBad(good.X, y, "inf target");
  expectBad(good.X.leftCols(1), good.y, "wrong dimension");
  expectBad(good.X, good.y.head(19), "mismatched sizes");
  X = good.X;
  X.row(7) = X.row(2);
  expectBad(X, good.y, "duplicate inputs");
  X = good.X;
  X.col(1).setConstant(3.0);
  expectBad(X, good.y, "zero-variance input");
  expectBad(good.X, VectorXd::Constant(20, 2.5), "zero-variance output");
  // Without output standardisation a constant target is a valid (if dull) problem.
  GpOptions o;
  o.standardize_outputs = false;
  RqGp plain(someRq(2), o);
  EXPECT_TRUE(plain.fit(good.X, VectorXd::Constant(20, 2.5)));
}

TEST(GaussianProcess, InvalidOptionsThrowFromTheConstructor) {
  GpOptions o;
  o.noise_sigma = 0.0;
  EXPECT_THROW(RqGp(RationalQuadraticKernel(1), o), std::invalid_argument);
  o = {};
  o.max_samples = -1;
  EXPECT_THROW(RqGp(RationalQuadraticKernel(1), o), std::invalid_argument);
  o = {};
  o.max_jitter_attempts = 50;
  EXPECT_THROW(RqGp(RationalQuadraticKernel(1), o), std::invalid_argument);
}

TEST(GaussianProcess, SetHyperparametersRefactorises) {
  const Data d = randomData(30, 2, 43);
  RqGp a(someRq(2)), b(RationalQuadraticKernel(2));
  ASSERT_TRUE(a.fit(d.X, d.y));
  ASSERT_TRUE(b.fit(d.X, d.y));
  ASSERT_TRUE(b.setHyperparameters(someRq(2), 0.1));
  EXPECT_NEAR(a.mean(Eigen::Vector2d(0.5, 0.5)), b.mean(Eigen::Vector2d(0.5, 0.5)), 1e-13);
  ASSERT_TRUE(b.setLogHyperparameters(a.logHyperparameters()));
  EXPECT_NEAR(a.logMarginalLikelihood(), b.logMarginalLikelihood(), 1e-12);
  EXPECT_EQ(b.setHyperparameters(RationalQuadraticKernel(3), 0.1).status, Status::kInvalidArgument);
  EXPECT_EQ(b.setHyperparameters(someRq(2), -1.0).status, Status::kInvalidArgument);
}

TEST(Standardization, UsesThePopulationMeanAndStandardDeviation) {
  const MatrixXd X = (MatrixXd(4, 2) << 1, 10, 2, 20, 3, 30, 4, 40).finished();
  const VectorXd y = (VectorXd(4) << 2, 4, 6, 8).finished();
  const Result<Standardization> s = Standardization::fromData(X, y, true, true);
  ASSERT_TRUE(s);
  EXPECT_DOUBLE_EQ(s->input_mean(0), 2.5);
  EXPECT_DOUBLE_EQ(s->input_scale(0), std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s->input_scale(1), 10 * std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s->output_mean, 5.0);
  EXPECT_DOUBLE_EQ(s->output_scale, 2 * std::sqrt(1.25));
  const Result<Standardization> id = Standardization::fromData(X, y, false, false);
  ASSERT_TRUE(id);
  EXPECT_TRUE(id->isIdentity());
  EXPECT_FALSE(Standardization::fromData(X, VectorXd::Constant(4, 1e9), true, true));
  EXPECT_FALSE(Standardization::fromData(X, y.head(3), true, true));
}


// ---------------------------------------------------------------------------
// Issue 10: resource limits, non-finite queries, failed optimiser runs.

TEST(GaussianProcess, MoreSamplesThanTheExactLimitAreRefusedBeforeAllocating) {
  const Data d = randomData(41, 1, 51);
  GpOptions o;
  o.max_exact_samples = 40;
  RqGp gp(RationalQuadraticKernel(1), o);
  const FitReport r = gp.fit(d.X, d.y);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_NE(r.message.find("41 samples exceed GpOptions::max_exact_samples = 40"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("--inducing"), std::string::npos) << r.message;
  EXPECT_FALSE(gp.fitted());
  // A sliding window of at most the limit is fine: the last 40 rows are kept.
  o.max_samples = 40;
  RqGp windowed(RationalQuadraticKernel(1), o);
  ASSERT_TRUE(windowed.fit(d.X, d.y));
  EXPECT_EQ(windowed.numSamples(), 40);
  // The online buffer stops at the limit too (unbounded buffer).
  o.max_samples = 0;
  RqGp online(RationalQuadraticKernel(1), o);
  ASSERT_TRUE(online.fit(d.X.topRows(40), d.y.head(40)));
  const Check c = online.addSample(d.X.row(40), d.y(40));
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("max_exact_samples"), std::string::npos) << c.message();
  EXPECT_EQ(online.numSamples(), 40);
}

TEST(GaussianProcess, TheExactSampleLimitIsValidated) {
  GpOptions o;
  EXPECT_EQ(o.max_exact_samples, 10000);
  EXPECT_TRUE(o.validate());
  o.max_exact_samples = 0;
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
  o.max_exact_samples = GpOptions::kMaxExactSamplesLimit + 1;
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
  o.max_exact_samples = 100;
  o.max_samples = 101;  // A window larger than the limit could never be filled.
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
  EXPECT_THROW(RqGp(RationalQuadraticKernel(1), o), std::invalid_argument);
}

template <class Gp, class Kernel>
void expectNonFiniteQueriesAreInvalid(const Kernel& kernel) {
  const Data d = randomData(30, 2, 52);
  Gp gp(kernel);
  ASSERT_TRUE(gp.fit(d.X, d.y));
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    const Eigen::Vector2d z(0.3, bad);
    // Never the prior mean and variance, never variance 0: NaN.
    EXPECT_TRUE(std::isnan(gp.mean(z)));
    EXPECT_TRUE(std::isnan(gp.variance(z)));
    Eigen::Vector2d g;
    EXPECT_TRUE(std::isnan(gp.mean(z, g)));
    EXPECT_TRUE(g.array().isNaN().all());
    MatrixXd Z(3, 2);
    Z << 0.1, 0.2, 0.3, bad, 0.5, 0.6;
    VectorXd m, v;
    const Check c = gp.predict(Z, &m, &v);
    EXPECT_EQ(c.status(), Status::kInvalidArgument);
    EXPECT_NE(c.message().find("query row 1"), std::string::npos) << c.message();
  }
}

TEST(GaussianProcess, NonFiniteQueriesAreInvalidNotThePrior) {
  expectNonFiniteQueriesAreInvalid<RqGp>(someRq(2));
  expectNonFiniteQueriesAreInvalid<SeGp>(SquaredExponentialKernel(2));
}

// A quadratic bowl with a gradient of the wrong sign: every line search along the
// "descent" direction goes uphill, so L-BFGS ends in an NLopt failure code.
TEST(HyperOptimizer, ARunEndingInAnNloptFailureIsNotUsable) {
  const detail::BoundedObjective wrong = [](const VectorXd& x, VectorXd* g) {
    if (g) *g = -2.0 * x;  // The true gradient is +2 x.
    return x.squaredNorm();
  };
  const VectorXd x0 = VectorXd::Constant(2, 1.0);
  const VectorXd lo = VectorXd::Constant(2, -5.0), hi = VectorXd::Constant(2, 5.0);
  const detail::MinimizeResult r = detail::minimizeBounded(wrong, x0, lo, hi, detail::MinimizeOptions());
  EXPECT_LT(r.nlopt_result, 0) << r.message;
  EXPECT_FALSE(r.usable);
  EXPECT_FALSE(r.message.empty());
  // The same bowl with its true gradient converges and is usable.
  const detail::BoundedObjective right = [](const VectorXd& x, VectorXd* g) {
    if (g) *g = 2.0 * x;
    return x.squaredNorm();
  };
  const detail::MinimizeResult ok_run = detail::minimizeBounded(right, x0, lo, hi, detail::MinimizeOptions());
  EXPECT_GT(ok_run.nlopt_result, 0);
  EXPECT_TRUE(ok_run.usable);
  EXPECT_LT(ok_run.x.norm(), 1e-4);
}

TEST(GaussianProcess, RetriesAndProgressAreReportedPerStart) {
  const Data d = randomData(60, 2, 53);
  RqGp gp(someRq(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  HyperOptOptions h;
  h.restarts = 2;
  int calls = 0, last_evaluations = 0;
  bool monotone = true;
  h.progress = [&](const HyperOptProgress& p) {
    ++calls;
    monotone = monotone && p.evaluations == last_evaluations + 1 && p.num_starts == 3 && p.start < 3;
    last_evaluations = p.evaluations;
  };
  const HyperOptReport rep = gp.optimizeHyperparameters(h);
  ASSERT_TRUE(rep.usable()) << rep.message;
  EXPECT_EQ(calls, rep.evaluations);
  EXPECT_TRUE(monotone);
  int sum = 0;
  for (const HyperOptStart& s : rep.starts) {
    sum += s.evaluations;
    // Accepted starts ended with an NLopt success code; a failure was retried.
    if (s.usable) {
      EXPECT_GT(s.nlopt_result, 0);
    }
    EXPECT_LE(s.failed_runs, h.failure_retries + 1);
  }
  EXPECT_EQ(sum, rep.evaluations);
  h.failure_retries = -1;
  EXPECT_EQ(gp.optimizeHyperparameters(h).status, Status::kInvalidArgument);
}


TEST(GaussianProcess, AFitWhoseEveryStartFailsIsNotConvergedAndChangesNothing) {
  // Exact duplicates, no jitter and a noise bound of 1e-9: K + sigma_n^2 I is
  // singular at every hyper-parameter the optimiser may try, so no run can succeed.
  Data d = randomData(20, 1, 54);
  d.X.bottomRows(10) = d.X.topRows(10);
  GpOptions o;
  o.allow_duplicate_inputs = true;
  o.max_jitter_attempts = 0;
  RqGp gp(RationalQuadraticKernel(1), o);
  ASSERT_TRUE(gp.fit(d.X, d.y));  // sigma_n = 0.1 makes the fit itself regular.
  const VectorXd theta0 = gp.logHyperparameters();
  HyperOptOptions h;
  h.restarts = 2;
  h.bounds.noise_min = 1e-10;
  h.bounds.noise_max = 1e-9;
  const HyperOptReport rep = gp.optimizeHyperparameters(h);
  EXPECT_EQ(rep.status, Status::kNotConverged);
  EXPECT_FALSE(rep.usable());
  EXPECT_NE(rep.message.find("no start gave a usable result"), std::string::npos) << rep.message;
  ASSERT_EQ(rep.starts.size(), 3u);
  for (const HyperOptStart& s : rep.starts) EXPECT_FALSE(s.usable);
  EXPECT_EQ(gp.logHyperparameters(), theta0);
  EXPECT_TRUE(gp.fitted());
}

}  // namespace
}  // namespace kinojgm
