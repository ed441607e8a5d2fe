#pragma once
/// @file
/// Implementation of SparseGaussianProcess (included by sparse_gaussian_process.hpp).

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/gp/detail/kernel_sums.hpp"
#include "kinojgm/gp/sparse_gaussian_process.hpp"

namespace kinojgm {

template <class Kernel>
FitReport SparseGaussianProcess<Kernel>::fit(const GaussianProcess<Kernel>& gp, const SparseOptions& options) {
  if (!gp.fitted()) {
    FitReport rep;
    rep.status = Status::kInvalidArgument;
    rep.message = "SparseGaussianProcess::fit: the exact GP is not fitted";
    return rep;
  }
  Stopwatch sw;
  FitReport rep = fitStandardized(gp.standardizedInputs(), gp.standardizedTargets(), gp.kernel(), gp.noiseSigma(),
                                  gp.standardization(), options);
  rep.seconds = sw.seconds();
  return rep;
}

template <class Kernel>
FitReport SparseGaussianProcess<Kernel>::fit(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                             const Eigen::Ref<const Eigen::VectorXd>& y, const Kernel& kernel,
                                             double noise_sigma, const Standardization& st,
                                             const SparseOptions& options) {
  Stopwatch sw;
  FitReport rep;
  auto fail = [&](Status s, std::string m) {
    rep.status = s;
    rep.message = "SparseGaussianProcess::fit: " + std::move(m);
    rep.seconds = sw.seconds();
    return rep;
  };
  if (Check c = options.validate(); !c) return fail(c.status(), c.message());
  if (X.rows() == 0 || y.size() == 0) return fail(Status::kInvalidArgument, "empty data");
  if (X.rows() != y.size())
    return fail(Status::kInvalidArgument, std::to_string(X.rows()) + " input rows but " + std::to_string(y.size()) +
                                              " targets");
  const int D = kernel.inputDim();
  if (X.cols() != D)
    return fail(Status::kInvalidArgument, "inputs have " + std::to_string(X.cols()) +
                                              " columns but the kernel has dimension " + std::to_string(D));
  if (Check c = st.validate(); !c || st.inputDim() != D)
    return fail(Status::kInvalidArgument, c ? "standardisation dimension differs from the kernel's" : c.message());
  if (!X.allFinite() || !y.allFinite()) return fail(Status::kInvalidArgument, "non-finite inputs or targets");
  if (!(noise_sigma > 0.0) || !std::isfinite(noise_sigma))
    return fail(Status::kInvalidArgument, "noise_sigma must be finite and > 0");

  const int n = static_cast<int>(X.rows());
  Eigen::MatrixXd Xs(n, D);
  for (int d = 0; d < D; ++d) Xs.col(d) = ((X.col(d).array() - st.input_mean(d)) / st.input_scale(d)).matrix();
  const Eigen::VectorXd ys = ((y.array() - st.output_mean) / st.output_scale).matrix();
  rep = fitStandardized(Xs, ys, kernel, noise_sigma, st, options);
  rep.seconds = sw.seconds();
  return rep;
}

template <class Kernel>
FitReport SparseGaussianProcess<Kernel>::fitStandardized(const Eigen::Ref<const Eigen::MatrixXd>& Xs,
                                                         const Eigen::Ref<const Eigen::VectorXd>& ys,
                                                         const Kernel& kernel, double noise_sigma,
                                                         const Standardization& st, const SparseOptions& options) {
  FitReport rep;
  auto fail = [&](Status s, std::string m) {
    rep.status = s;
    rep.message = "SparseGaussianProcess::fit: " + std::move(m);
    return rep;
  };
  if (Check c = options.validate(); !c) return fail(c.status(), c.message());
  const int n = static_cast<int>(Xs.rows());
  const int D = kernel.inputDim();
  Eigen::MatrixXd U = Xs;
  for (int d = 0; d < D; ++d) U.col(d) *= kernel.inverseLengthScales()(d);

  const int m_req = std::min(options.num_inducing, n);
  std::vector<int> sel;
  switch (options.selection) {
    case InducingSelection::kGreedyVariance: sel = selectGreedyVariance(kernel, Xs, m_req, options.seed); break;
    case InducingSelection::kKMeansPlusPlus: sel = selectKMeansPlusPlus(U, m_req, options.seed); break;
    case InducingSelection::kDistanceMaximizing: sel = selectDistanceMaximizing(U, m_req); break;
    case InducingSelection::kRandom: sel = selectRandom(n, m_req, options.seed); break;
  }
  const int m = static_cast<int>(sel.size());
  if (m < 1) return fail(Status::kInvalidArgument, "no support point could be selected");

  Eigen::MatrixXd Z(m, D);
  for (int j = 0; j < m; ++j) Z.row(j) = Xs.row(sel[j]);
  const double sf2 = kernel.signalVariance();
  const double noise_var = noise_sigma * noise_sigma;
  Eigen::MatrixXd Kmm(m, m);
  for (int j = 0; j < m; ++j)
    for (int i = j; i < m; ++i) Kmm(i, j) = Kmm(j, i) = kernel(Z.row(i), Z.row(j));

  Eigen::VectorXd w;
  Eigen::MatrixXd P;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(m, m);
  if (options.approximation == SparseApproximation::kSubsetOfData) {
    Eigen::VectorXd ym(m);
    for (int j = 0; j < m; ++j) ym(j) = ys(sel[j]);
    Kmm.diagonal().array() += noise_var + options.jitter * sf2;
    const Eigen::LLT<Eigen::MatrixXd> llt(Kmm);
    if (llt.info() != Eigen::Success) return fail(Status::kNumericalError, "K_mm + sigma_n^2 I is not positive definite");
    w = llt.solve(ym);
    P = llt.solve(I);
  } else {
    Kmm.diagonal().array() += options.jitter * sf2;
    const Eigen::LLT<Eigen::MatrixXd> llt(Kmm);
    if (llt.info() != Eigen::Success) return fail(Status::kNumericalError, "K_mm is not positive definite");
    Eigen::MatrixXd V(m, n);  // K_mn, then L^-1 K_mn.
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) V(j, i) = kernel(Z.row(j), Xs.row(i));
    llt.matrixL().solveInPlace(V);
    Eigen::VectorXd lambda = Eigen::VectorXd::Constant(n, noise_var);
    if (options.approximation == SparseApproximation::kFitc)
      lambda.array() += (sf2 - V.colwise().squaredNorm().transpose().array()).max(0.0);
    const Eigen::VectorXd isl = lambda.array().rsqrt().matrix();
    const Eigen::MatrixXd A = V * isl.asDiagonal();  // V Lambda^-1/2
    Eigen::MatrixXd B = I;
    B.noalias() += A * A.transpose();
    const Eigen::LLT<Eigen::MatrixXd> lltB(B);
    if (lltB.info() != Eigen::Success) return fail(Status::kNumericalError, "I + V Lambda^-1 V^T is not positive definite");
    const Eigen::VectorXd rhs = A * isl.cwiseProduct(ys);  // V Lambda^-1 y
    w = llt.matrixU().solve(lltB.solve(rhs));
    Eigen::MatrixXd Linv = llt.matrixL().solve(I);
    P = Linv.transpose() * (I - lltB.solve(I)) * Linv;
  }
  P = (0.5 * (P + P.transpose())).eval();
  if (!w.allFinite() || !P.allFinite()) return fail(Status::kNumericalError, "non-finite weights");

  kernel_ = kernel;
  noise_sigma_ = noise_sigma;
  st_ = st;
  approximation_ = options.approximation;
  m_ = m;
  Us_ = std::move(Z);
  w_ = std::move(w);
  P_ = std::move(P);
  selected_ = std::move(sel);
  compile();
  rep.num_samples = m;
  rep.jitter = options.jitter * sf2;
  return rep;
}

template <class Kernel>
void SparseGaussianProcess<Kernel>::compile() {
  const int D = kernel_.inputDim();
  rows_ = detail::paddedSize(m_);
  Usc_.setZero(rows_, D);
  for (int d = 0; d < D; ++d) Usc_.col(d).head(m_) = Us_.col(d) * kernel_.inverseLengthScales()(d);
  a_ = kernel_.inverseLengthScales().cwiseQuotient(st_.input_scale);
  b_ = st_.input_mean.cwiseProduct(a_);
  const double s = st_.output_scale;
  wd_.setZero(rows_);
  wd_.head(m_) = s * w_;
  Pd_.setZero(rows_, rows_);
  Pd_.topLeftCorner(m_, m_) = (s * s) * P_;
  prior_var_ = s * s * kernel_.signalVariance();
  fitted_ = true;
}

template <class Kernel>
template <class Z>
double SparseGaussianProcess<Kernel>::mean(const Eigen::MatrixBase<Z>& z) const {
  KINOJGM_ASSERT(z.size() == inputDim(), "SparseGaussianProcess::mean: input dimension");
  if (!z.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  if (!fitted_) return 0.0;
  const detail::ScaledSupport s{Usc_.data(), rows_, rows_, static_cast<int>(Usc_.cols()), a_.data(), b_.data()};
  return st_.output_mean + detail::weightedKernelSum(kernel_, z, s, wd_.data(), nullptr);
}

template <class Kernel>
template <class Z, class G>
double SparseGaussianProcess<Kernel>::mean(const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<G>& dmean_dz) const {
  KINOJGM_ASSERT(z.size() == inputDim() && dmean_dz.size() == inputDim(), "SparseGaussianProcess::mean: dimensions");
  auto& g = const_cast<Eigen::MatrixBase<G>&>(dmean_dz);
  if (!z.allFinite()) {
    g.setConstant(std::numeric_limits<double>::quiet_NaN());
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (!fitted_) {
    g.setZero();
    return 0.0;
  }
  const int D = static_cast<int>(Usc_.cols());
  const detail::ScaledSupport s{Usc_.data(), rows_, rows_, D, a_.data(), b_.data()};
  double grad[64];
  std::vector<double> big;
  double* gp = grad;
  if (D > 64) {  // Only unusually wide inputs pay an allocation.
    big.assign(D, 0.0);
    gp = big.data();
  } else {
    std::fill(grad, grad + D, 0.0);
  }
  const double m = detail::weightedKernelSum(kernel_, z, s, wd_.data(), gp);
  for (int d = 0; d < D; ++d) g(d) = a_(d) * gp[d];
  return st_.output_mean + m;
}

template <class Kernel>
template <class Z>
void SparseGaussianProcess<Kernel>::kernelValues(const Eigen::MatrixBase<Z>& z, double* k) const {
  const detail::ScaledSupport s{Usc_.data(), rows_, rows_, static_cast<int>(Usc_.cols()), a_.data(), b_.data()};
  detail::kernelVector(kernel_, z, s, k);
}

template <class Kernel>
template <class Z>
double SparseGaussianProcess<Kernel>::variance(const Eigen::MatrixBase<Z>& z) const {
  double v = 0.0;
  static_cast<void>(meanAndVariance(z, &v));
  return v;
}

template <class Kernel>
template <class Z>
double SparseGaussianProcess<Kernel>::meanAndVariance(const Eigen::MatrixBase<Z>& z, double* variance) const {
  KINOJGM_ASSERT(z.size() == inputDim(), "SparseGaussianProcess::meanAndVariance: input dimension");
  if (!z.allFinite()) {
    *variance = std::numeric_limits<double>::quiet_NaN();
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (!fitted_) {
    *variance = kernel_.signalVariance();
    return 0.0;
  }
  alignas(16) double kbuf[kMaxInducing];
  kernelValues(z, kbuf);
  const Eigen::Map<const Eigen::VectorXd> k(kbuf, rows_);
  double q = 0.0;
  for (int j = 0; j < rows_; ++j) q += k(j) * Pd_.col(j).dot(k);
  *variance = std::max(0.0, prior_var_ - q);
  return st_.output_mean + wd_.dot(k);
}

template <class Kernel>
Check SparseGaussianProcess<Kernel>::predict(const Eigen::Ref<const Eigen::MatrixXd>& Z, Eigen::VectorXd* mean_out,
                                             Eigen::VectorXd* variance_out) const {
  if (!mean_out) return Error(Status::kInvalidArgument, "SparseGaussianProcess::predict: mean output is null");
  if (Z.cols() != inputDim())
    return Error(Status::kInvalidArgument, "SparseGaussianProcess::predict: queries have " + std::to_string(Z.cols()) +
                                               " columns, expected " + std::to_string(inputDim()));
  for (Eigen::Index i = 0; i < Z.rows(); ++i)
    if (!Z.row(i).allFinite())
      return Error(Status::kInvalidArgument,
                   "SparseGaussianProcess::predict: query row " + std::to_string(i) + " has a NaN or infinite entry");
  mean_out->resize(Z.rows());
  if (variance_out) variance_out->resize(Z.rows());
  for (Eigen::Index i = 0; i < Z.rows(); ++i) {
    double v = 0.0;
    (*mean_out)(i) = meanAndVariance(Z.row(i), &v);
    if (variance_out) (*variance_out)(i) = v;
  }
  return ok();
}

template <class Kernel>
Check SparseGaussianProcess<Kernel>::restore(const Kernel& kernel, double noise_sigma,
                                             const Standardization& standardization,
                                             SparseApproximation approximation,
                                             const Eigen::Ref<const Eigen::MatrixXd>& U,
                                             const Eigen::Ref<const Eigen::VectorXd>& w,
                                             const Eigen::Ref<const Eigen::MatrixXd>& P) {
  auto fail = [](std::string m) { return Check(Error(Status::kInvalidArgument, "SparseGaussianProcess::restore: " + m)); };
  const int D = kernel.inputDim();
  if (Check c = standardization.validate(); !c || standardization.inputDim() != D)
    return fail(c ? "standardisation dimension differs from the kernel's" : c.message());
  if (!(noise_sigma > 0.0) || !std::isfinite(noise_sigma)) return fail("noise_sigma must be finite and > 0");
  const Eigen::Index m = U.rows();
  if (m < 1 || m > kMaxInducing) return fail("the number of support points must be in [1, " + std::to_string(kMaxInducing) + "]");
  if (U.cols() != D || w.size() != m || P.rows() != m || P.cols() != m)
    return fail("support points, weights and variance matrix must be M x D, M and M x M");
  if (!U.allFinite() || !w.allFinite() || !P.allFinite()) return fail("non-finite values");
  for (Eigen::Index j = 0; j < m; ++j)
    for (Eigen::Index i = j + 1; i < m; ++i)
      if (std::abs(P(i, j) - P(j, i)) > 1e-10 * (1.0 + std::abs(P(i, j)))) return fail("the variance matrix is not symmetric");
  kernel_ = kernel;
  noise_sigma_ = noise_sigma;
  st_ = standardization;
  approximation_ = approximation;
  m_ = static_cast<int>(m);
  Us_ = U;
  w_ = w;
  P_ = P;
  selected_.clear();
  compile();
  return ok();
}

template <class Kernel>
Eigen::MatrixXd SparseGaussianProcess<Kernel>::supportPoints() const {
  Eigen::MatrixXd X(m_, inputDim());
  for (int d = 0; d < inputDim(); ++d)
    X.col(d) = (Us_.col(d).array() * st_.input_scale(d) + st_.input_mean(d)).matrix();
  return X;
}

}  // namespace kinojgm
