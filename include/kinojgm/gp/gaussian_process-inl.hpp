#pragma once
/// @file
/// Implementation of GaussianProcess (included by gaussian_process.hpp).

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <numeric>
#include <stdexcept>
#include <utility>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/core/timing.hpp"
#include "kinojgm/gp/detail/dense_linalg.hpp"
#include "kinojgm/gp/detail/kernel_sums.hpp"
#include "kinojgm/gp/gaussian_process.hpp"

namespace kinojgm {

namespace detail {
inline constexpr double kLog2Pi = 1.8378770664093454835606594728112;

/// Index of the first row of X with a non-finite entry, or -1.
inline int firstNonFiniteRow(const Eigen::Ref<const Eigen::MatrixXd>& X) {
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    if (!X.row(i).allFinite()) return static_cast<int>(i);
  return -1;
}
}  // namespace detail

template <class Kernel>
GaussianProcess<Kernel>::GaussianProcess(const Kernel& kernel, const GpOptions& options)
    : kernel_(kernel), options_(options), noise_sigma_(options.noise_sigma) {
  const Check c = options.validate();
  if (!c) throw std::invalid_argument(c.message());
  st_ = Standardization::identity(kernel_.inputDim());
}

template <class Kernel>
int GaussianProcess<Kernel>::findDuplicate(const Eigen::Ref<const Eigen::MatrixXd>& X) const {
  const int n = static_cast<int>(X.rows());
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  auto less = [&](int a, int b) {
    for (Eigen::Index d = 0; d < X.cols(); ++d) {
      if (X(a, d) < X(b, d)) return true;
      if (X(a, d) > X(b, d)) return false;
    }
    return a < b;
  };
  std::sort(idx.begin(), idx.end(), less);
  for (int i = 1; i < n; ++i)
    if ((X.row(idx[i]).array() == X.row(idx[i - 1]).array()).all()) return idx[i];
  return -1;
}

template <class Kernel>
FitReport GaussianProcess<Kernel>::fit(const Eigen::Ref<const Eigen::MatrixXd>& X,
                                       const Eigen::Ref<const Eigen::VectorXd>& y) {
  Stopwatch sw;
  FitReport rep;
  auto fail = [&](Status s, std::string m) {
    rep.status = s;
    rep.message = "GaussianProcess::fit: " + std::move(m);
    rep.seconds = sw.seconds();
    return rep;
  };
  if (X.rows() == 0 || y.size() == 0) return fail(Status::kInvalidArgument, "empty data");
  if (X.rows() != y.size())
    return fail(Status::kInvalidArgument, std::to_string(X.rows()) + " input rows but " + std::to_string(y.size()) +
                                              " targets");
  if (X.cols() != inputDim())
    return fail(Status::kInvalidArgument, "inputs have " + std::to_string(X.cols()) +
                                              " columns but the kernel has dimension " + std::to_string(inputDim()));
  if (const int r = detail::firstNonFiniteRow(X); r >= 0)
    return fail(Status::kInvalidArgument, "input row " + std::to_string(r) + " is not finite");
  for (Eigen::Index i = 0; i < y.size(); ++i)
    if (!std::isfinite(y(i))) return fail(Status::kInvalidArgument, "target " + std::to_string(i) + " is not finite");
  int first = 0;
  int n = static_cast<int>(X.rows());
  if (options_.max_samples > 0 && n > options_.max_samples) {
    first = n - options_.max_samples;
    n = options_.max_samples;
  }
  if (n > options_.max_exact_samples)
    return fail(Status::kInvalidArgument,
                std::to_string(n) + " samples exceed GpOptions::max_exact_samples = " +
                    std::to_string(options_.max_exact_samples) +
                    " (the exact GP needs 8 N^2 bytes and O(N^3) time); use SparseGaussianProcess "
                    "(kinojgm-gp --inducing M), a random subset, or raise the limit");
  const auto Xw = X.middleRows(first, n);
  const auto yw = y.segment(first, n);
  if (!options_.allow_duplicate_inputs) {
    if (const int r = findDuplicate(Xw); r >= 0)
      return fail(Status::kInvalidArgument,
                  "input row " + std::to_string(r + first) +
                      " duplicates another row; merge duplicates or set GpOptions::allow_duplicate_inputs");
  }
  Result<Standardization> st =
      Standardization::fromData(Xw, yw, options_.standardize_inputs, options_.standardize_outputs);
  if (!st) return fail(st.status(), st.message());

  st_ = std::move(st.value());
  n_ = 0;
  cap_ = 0;  // Fresh, zeroed storage (rows >= n_ must be zero).
  fitted_ = false;
  if (!ensureCapacity(std::max(n, options_.max_samples)))
    return fail(Status::kNumericalError, "cannot allocate the " + std::to_string(n) + " x " + std::to_string(n) +
                                             " factor; use SparseGaussianProcess for this much data");
  n_ = n;
  for (int d = 0; d < inputDim(); ++d)
    Xs_.col(d).head(n) = ((Xw.col(d).array() - st_.input_mean(d)) / st_.input_scale(d)).matrix();
  ys_.head(n) = ((yw.array() - st_.output_mean) / st_.output_scale).matrix();
  refactorize(&rep);
  if (!rep.ok()) rep.message = "GaussianProcess::fit: " + rep.message;
  rep.seconds = sw.seconds();
  return rep;
}

template <class Kernel>
bool GaussianProcess<Kernel>::ensureCapacity(int rows) {
  const int want = detail::paddedSize(std::max(rows, 1));
  if (want <= cap_) return true;
  const int D = inputDim();
  // Grow geometrically so that unbounded online use allocates O(log N) times, but
  // never past the padded sample limit.
  const int limit = detail::paddedSize(options_.max_exact_samples);
  const int cap = std::max(want, cap_ > 0 ? std::min(detail::paddedSize(2 * cap_), limit) : want);
  Eigen::MatrixXd Xs, Xsc, L;
  Eigen::VectorXd ys, alpha, work, work2;
  try {
    Xs.setZero(cap, D);
    Xsc.setZero(cap, D);
    ys.setZero(cap);
    alpha.setZero(cap);
    work.setZero(cap);
    work2.setZero(cap);
    L.setZero(cap, cap);
  } catch (const std::bad_alloc&) {
    return false;
  }
  if (n_ > 0) {
    Xs.topRows(n_) = Xs_.topRows(n_);
    Xsc.topRows(n_) = Xsc_.topRows(n_);
    ys.head(n_) = ys_.head(n_);
    alpha.head(n_) = alpha_.head(n_);
    L.topLeftCorner(n_, n_) = L_.topLeftCorner(n_, n_);
  }
  Xs_.swap(Xs);
  Xsc_.swap(Xsc);
  ys_.swap(ys);
  alpha_.swap(alpha);
  L_.swap(L);
  work_.swap(work);
  work2_.swap(work2);
  cap_ = cap;
  return true;
}

template <class Kernel>
void GaussianProcess<Kernel>::updateScaledInputs() {
  const int D = inputDim();
  const Eigen::VectorXd& il = kernel_.inverseLengthScales();
  Xsc_.setZero();
  for (int d = 0; d < D; ++d) Xsc_.col(d).head(n_) = Xs_.col(d).head(n_) * il(d);
  a_ = il.cwiseQuotient(st_.input_scale);
  b_ = st_.input_mean.cwiseProduct(a_);
}

template <class Kernel>
template <class MatrixType>
void GaussianProcess<Kernel>::buildCovariance(const Kernel& kernel, double noise_var, double jitter,
                                              MatrixType& M) const {
  const int D = inputDim();
  const Eigen::VectorXd& il = kernel.inverseLengthScales();
  const double diag = kernel.signalVariance() + noise_var + jitter;
  for (int j = 0; j < n_; ++j) {
    M(j, j) = diag;
    for (int i = j + 1; i < n_; ++i) {
      double r2 = 0.0;
      for (int d = 0; d < D; ++d) {
        const double s = (Xs_(i, d) - Xs_(j, d)) * il(d);
        r2 += s * s;
      }
      M(i, j) = kernel.profile(r2, nullptr);
    }
  }
}

template <class Kernel>
template <class MatrixType>
bool GaussianProcess<Kernel>::factorizeWithJitter(const Kernel& kernel, double noise_var, MatrixType& M,
                                                  double* jitter, int* attempts) const {
  *attempts = 0;
  for (int t = 0; t <= options_.max_jitter_attempts; ++t) {
    const double j =
        t == 0 ? 0.0 : options_.initial_jitter * kernel.signalVariance() * std::pow(10.0, static_cast<double>(t - 1));
    buildCovariance(kernel, noise_var, j, M);
    auto block = M.topLeftCorner(n_, n_);
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(block);
    if (llt.info() == Eigen::Success && block.diagonal().allFinite() && (block.diagonal().array() > 0.0).all()) {
      *jitter = j;
      return true;
    }
    ++*attempts;
  }
  return false;
}

template <class Kernel>
void GaussianProcess<Kernel>::updateAlphaAndLml() {
  const auto L = L_.topLeftCorner(n_, n_);
  auto a = alpha_.head(n_);
  a = ys_.head(n_);
  L.template triangularView<Eigen::Lower>().solveInPlace(a);
  lml_ = -0.5 * a.squaredNorm();
  L.transpose().template triangularView<Eigen::Upper>().solveInPlace(a);
  lml_ -= L.diagonal().array().log().sum() + 0.5 * n_ * detail::kLog2Pi;
  alpha_.tail(cap_ - n_).setZero();
}

template <class Kernel>
void GaussianProcess<Kernel>::refactorize(FitReport* rep) {
  rep->num_samples = n_;
  updateScaledInputs();
  double jitter = 0.0;
  int attempts = 0;
  if (!factorizeWithJitter(kernel_, noise_sigma_ * noise_sigma_, L_, &jitter, &attempts)) {
    fitted_ = false;
    lml_ = std::numeric_limits<double>::quiet_NaN();
    rep->status = Status::kNumericalError;
    rep->message = "K + sigma_n^2 I is not positive definite even with jitter " +
                   std::to_string(options_.initial_jitter * std::pow(10.0, options_.max_jitter_attempts - 1)) +
                   " sigma_f^2";
    rep->jitter_attempts = attempts;
    return;
  }
  jitter_ = jitter;
  updateAlphaAndLml();
  fitted_ = true;
  rep->jitter = jitter;
  rep->jitter_attempts = attempts;
  rep->log_marginal_likelihood = lml_;
}

template <class Kernel>
Eigen::VectorXd GaussianProcess<Kernel>::logHyperparameters() const {
  Eigen::VectorXd theta(numHyperparameters());
  theta.head(kernel_.numParams()) = kernel_.logParams();
  theta(kernel_.numParams()) = std::log(noise_sigma_);
  return theta;
}

template <class Kernel>
FitReport GaussianProcess<Kernel>::setHyperparameters(const Kernel& kernel, double noise_sigma) {
  FitReport rep;
  if (kernel.inputDim() != inputDim() || !(noise_sigma > 0.0) || !std::isfinite(noise_sigma)) {
    rep.status = Status::kInvalidArgument;
    rep.message = "GaussianProcess::setHyperparameters: kernel dimension must stay " + std::to_string(inputDim()) +
                  " and noise_sigma must be finite and > 0";
    return rep;
  }
  kernel_ = kernel;
  noise_sigma_ = noise_sigma;
  if (n_ > 0) {
    Stopwatch sw;
    refactorize(&rep);
    rep.seconds = sw.seconds();
  }
  return rep;
}

template <class Kernel>
FitReport GaussianProcess<Kernel>::setLogHyperparameters(const Eigen::Ref<const Eigen::VectorXd>& theta) {
  FitReport rep;
  Kernel k = kernel_;
  const int P = kernel_.numParams();
  Check c = theta.size() == numHyperparameters()
                ? k.setLogParams(theta.head(P))
                : Check(Error(Status::kInvalidArgument, "expected " + std::to_string(numHyperparameters()) + " values"));
  if (!c || !std::isfinite(theta(P)) || std::abs(theta(P)) > 700.0) {
    rep.status = Status::kInvalidArgument;
    rep.message = "GaussianProcess::setLogHyperparameters: " + (c ? std::string("bad log noise") : c.message());
    return rep;
  }
  return setHyperparameters(k, std::exp(theta(P)));
}

template <class Kernel>
template <class Z>
double GaussianProcess<Kernel>::mean(const Eigen::MatrixBase<Z>& z) const {
  KINOJGM_ASSERT(z.size() == inputDim(), "GaussianProcess::mean: input dimension");
  if (!z.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  if (!fitted_) return 0.0;
  const detail::ScaledSupport s{Xsc_.data(), static_cast<int>(Xsc_.rows()), detail::paddedSize(n_), inputDim(),
                                a_.data(), b_.data()};
  return st_.output_mean + st_.output_scale * detail::weightedKernelSum(kernel_, z, s, alpha_.data(), nullptr);
}

template <class Kernel>
template <class Z, class G>
double GaussianProcess<Kernel>::mean(const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<G>& dmean_dz) const {
  KINOJGM_ASSERT(z.size() == inputDim() && dmean_dz.size() == inputDim(), "GaussianProcess::mean: dimensions");
  auto& g = const_cast<Eigen::MatrixBase<G>&>(dmean_dz);
  if (!z.allFinite()) {
    g.setConstant(std::numeric_limits<double>::quiet_NaN());
    return std::numeric_limits<double>::quiet_NaN();
  }
  g.setZero();
  if (!fitted_) return 0.0;
  const int D = inputDim();
  const detail::ScaledSupport s{Xsc_.data(), static_cast<int>(Xsc_.rows()), detail::paddedSize(n_), D, a_.data(),
                                b_.data()};
  double grad[64];
  double* gp = grad;
  std::vector<double> big;
  if (D > 64) {  // Only unusually wide inputs pay an allocation.
    big.assign(D, 0.0);
    gp = big.data();
  } else {
    std::fill(grad, grad + D, 0.0);
  }
  const double m = detail::weightedKernelSum(kernel_, z, s, alpha_.data(), gp);
  for (int d = 0; d < D; ++d) g(d) = st_.output_scale * a_(d) * gp[d];
  return st_.output_mean + st_.output_scale * m;
}

template <class Kernel>
template <class Z>
double GaussianProcess<Kernel>::variance(const Eigen::MatrixBase<Z>& z) const {
  Workspace ws;
  return variance(z, &ws);
}

template <class Kernel>
template <class Z>
double GaussianProcess<Kernel>::variance(const Eigen::MatrixBase<Z>& z, Workspace* ws) const {
  KINOJGM_ASSERT(z.size() == inputDim(), "GaussianProcess::variance: input dimension");
  if (!z.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const double s2 = st_.output_scale * st_.output_scale;
  if (!fitted_) return s2 * kernel_.signalVariance();
  const int rows = detail::paddedSize(n_);
  if (ws->k.size() < rows) ws->k.resize(cap_);
  const detail::ScaledSupport s{Xsc_.data(), static_cast<int>(Xsc_.rows()), rows, inputDim(), a_.data(), b_.data()};
  detail::kernelVector(kernel_, z, s, ws->k.data());
  auto v = ws->k.head(n_);
  L_.topLeftCorner(n_, n_).template triangularView<Eigen::Lower>().solveInPlace(v);
  return s2 * std::max(0.0, kernel_.signalVariance() - v.squaredNorm());
}

template <class Kernel>
Check GaussianProcess<Kernel>::predict(const Eigen::Ref<const Eigen::MatrixXd>& Z, Eigen::VectorXd* mean_out,
                                       Eigen::VectorXd* variance_out) const {
  if (!mean_out) return Error(Status::kInvalidArgument, "GaussianProcess::predict: mean output is null");
  if (Z.cols() != inputDim())
    return Error(Status::kInvalidArgument, "GaussianProcess::predict: queries have " + std::to_string(Z.cols()) +
                                               " columns, expected " + std::to_string(inputDim()));
  if (const int r = detail::firstNonFiniteRow(Z); r >= 0)
    return Error(Status::kInvalidArgument,
                 "GaussianProcess::predict: query row " + std::to_string(r) + " has a NaN or infinite entry");
  mean_out->resize(Z.rows());
  if (variance_out) variance_out->resize(Z.rows());
  Workspace ws;
  for (Eigen::Index i = 0; i < Z.rows(); ++i) {
    (*mean_out)(i) = mean(Z.row(i));
    if (variance_out) (*variance_out)(i) = variance(Z.row(i), &ws);
  }
  return ok();
}

template <class Kernel>
Result<double> GaussianProcess<Kernel>::evaluateLml(const Eigen::VectorXd& theta, Eigen::VectorXd* grad,
                                                    LmlWorkspace& ws) const {
  const int P = kernel_.numParams();
  Kernel kern = kernel_;
  if (theta.size() != P + 1) return Error(Status::kInvalidArgument, "logMarginalLikelihood: wrong theta size");
  if (Check c = kern.setLogParams(theta.head(P)); !c) return Error(c.status(), c.message());
  if (!std::isfinite(theta(P)) || std::abs(theta(P)) > 700.0)
    return Error(Status::kInvalidArgument, "logMarginalLikelihood: bad log noise");
  const double noise_var = std::exp(2.0 * theta(P));
  const int n = n_;
  ws.L.resize(n, n);
  if (!factorizeWithJitter(kern, noise_var, ws.L, &ws.jitter, &ws.attempts))
    return Error(Status::kNumericalError, "logMarginalLikelihood: K is not positive definite");
  const Eigen::MatrixXd& Lc = ws.L;
  const auto Lt = Lc.template triangularView<Eigen::Lower>();
  const auto Ut = Lc.transpose().template triangularView<Eigen::Upper>();
  ws.alpha = ys_.head(n);
  Lt.solveInPlace(ws.alpha);
  double lml = -0.5 * ws.alpha.squaredNorm();
  Ut.solveInPlace(ws.alpha);
  lml -= ws.L.diagonal().array().log().sum() + 0.5 * n * detail::kLog2Pi;
  if (grad) {
    // W = a a^T - K^-1; dLML/dtheta = 1/2 sum_ij W_ij dK_ij/dtheta.
    // Lower triangle of K^-1 = L^-T L^-1 in 2/3 n^3 flops.
    ws.Kinv = ws.L;
    detail::invertLowerInPlace(ws.Kinv);
    detail::lowerGramInPlace(ws.Kinv);
    grad->setZero(P + 1);
    Eigen::VectorXd dk(P);
    double trace_w = 0.0;
    const auto& a = ws.alpha;
    for (int j = 0; j < n; ++j) {
      trace_w += a(j) * a(j) - ws.Kinv(j, j);
      for (int i = j + 1; i < n; ++i) {
        const double w = a(i) * a(j) - ws.Kinv(i, j);
        kern.valueAndParamGradient(Xs_.row(i), Xs_.row(j), dk);
        grad->head(P) += w * dk;
      }
    }
    // Diagonal: dk_ii/dlog sigma_f = 2 sigma_f^2 (the other kernel terms vanish at
    // r = 0); the noise enters as 2 sigma_n^2 I.
    (*grad)(0) += trace_w * kern.signalVariance();
    (*grad)(P) = trace_w * noise_var;
  }
  return lml;
}

template <class Kernel>
Result<double> GaussianProcess<Kernel>::logMarginalLikelihood(const Eigen::Ref<const Eigen::VectorXd>& theta,
                                                              Eigen::VectorXd* grad) const {
  if (!fitted_) return Error(Status::kInvalidArgument, "logMarginalLikelihood: the GP is not fitted");
  LmlWorkspace ws;
  return evaluateLml(theta, grad, ws);
}

template <class Kernel>
HyperOptReport GaussianProcess<Kernel>::optimizeHyperparameters(const HyperOptOptions& options) {
  Stopwatch sw;
  HyperOptReport rep;
  rep.log_hyperparameters = logHyperparameters();
  rep.initial_log_marginal_likelihood = lml_;
  rep.log_marginal_likelihood = lml_;
  auto finish = [&](Status s, std::string m) {
    rep.status = s;
    rep.message = std::move(m);
    rep.seconds = sw.seconds();
    return rep;
  };
  if (!fitted_) return finish(Status::kInvalidArgument, "optimizeHyperparameters: fit() first");
  if (Check c = options.validate(); !c) return finish(c.status(), c.message());

  const int P = kernel_.numParams();
  const int nx = P + (options.optimize_noise ? 1 : 0);
  Eigen::VectorXd lo, hi;
  kernel_.logParamBounds(options.bounds, &lo, &hi);
  if (options.optimize_noise) {
    lo.conservativeResize(nx);
    hi.conservativeResize(nx);
    lo(P) = std::log(options.bounds.noise_min);
    hi(P) = std::log(options.bounds.noise_max);
  }
  Eigen::VectorXd full = logHyperparameters();
  const Eigen::VectorXd x0 = full.head(nx).cwiseMax(lo).cwiseMin(hi);

  LmlWorkspace eval_ws, best_ws;
  double best_f = HUGE_VAL;
  Eigen::VectorXd best_x;
  Eigen::VectorXd gfull(P + 1);
  HyperOptProgress progress;
  progress.num_starts = options.restarts + 1;
  progress.max_evaluations = progress.num_starts * options.max_evaluations;
  double progress_best = -HUGE_VAL;  // Best finite LML of any evaluation so far.
  const detail::BoundedObjective objective = [&](const Eigen::VectorXd& x, Eigen::VectorXd* g) -> double {
    full.head(nx) = x;
    const Result<double> r = evaluateLml(full, g ? &gfull : nullptr, eval_ws);
    ++progress.evaluations;
    double f = HUGE_VAL;
    if (r && std::isfinite(r.value())) {
      f = -r.value();
      if (g) *g = -gfull.head(nx);
      if (f < best_f) {
        best_f = f;
        best_x = x;
        best_ws.L.swap(eval_ws.L);
        best_ws.alpha.swap(eval_ws.alpha);
        best_ws.jitter = eval_ws.jitter;
      }
      progress_best = std::max(progress_best, -f);
    }
    if (options.progress) {
      progress.best_log_marginal_likelihood = progress_best;
      progress.seconds = sw.seconds();
      options.progress(progress);
    }
    return f;
  };

  Rng rng(options.seed);
  // Retries of failed starts draw from their own stream, so that the restart points
  // are the same whether or not a start failed.
  Rng retry_rng(options.seed ^ 0x9E3779B97F4A7C15ULL);
  constexpr double kRetrySpreadFraction = 0.05;  // Of restart_spread (about +-0.1 in log space by default).
  
  const bool budgeted = options.time_budget_s > 0.0 && std::isfinite(options.time_budget_s);
  bool timed_out = false;
  double chosen_f = HUGE_VAL;
  Eigen::VectorXd chosen;
  for (int s = 0; s <= options.restarts; ++s) {
    Eigen::VectorXd start = x0;
    if (s > 0)
      for (int i = 0; i < nx; ++i)
        start(i) = std::clamp(x0(i) + rng.uniform(-options.restart_spread, options.restart_spread), lo(i), hi(i));
    detail::MinimizeOptions mo;
    mo.algorithm = options.algorithm;
    mo.max_evaluations = options.max_evaluations;
    mo.ftol_rel = options.ftol_rel;
    mo.xtol_rel = options.xtol_rel;
    HyperOptStart st;
    detail::MinimizeResult res;
    progress.start = s;
    for (int attempt = 0; attempt <= options.failure_retries; ++attempt) {
      if (budgeted) {
        mo.max_time_s = options.time_budget_s - sw.seconds();
        if (mo.max_time_s <= 0.0) {
          timed_out = true;
          break;
        }
      }
      // A retry starts near where the failed run got to (its best point), with
      // retry_algorithm (derivative-free by default: the usual failure is a
      // gradient line search stalling where the jitter or a bound makes the
      // likelihood non-smooth), so that a run that stalled close to an optimum is
      // finished there with a success code and one that stalled elsewhere goes on.
      Eigen::VectorXd x_start = start;
      if (attempt > 0) {
        const Eigen::VectorXd from = res.x.size() == nx && res.x.allFinite() ? res.x : start;
        const double half = kRetrySpreadFraction * options.restart_spread;
        for (int i = 0; i < nx; ++i) x_start(i) = std::clamp(from(i) + retry_rng.uniform(-half, half), lo(i), hi(i));
      }
      progress.attempt = attempt;
      mo.algorithm = attempt == 0 ? options.algorithm : options.retry_algorithm;
      res = detail::minimizeBounded(objective, x_start, lo, hi, mo);
      st.nlopt_result = res.nlopt_result;
      st.evaluations += res.evaluations;
      st.usable = res.usable;
      st.log_marginal_likelihood = -res.f;
      if (res.time_reached) timed_out = true;
      // Only a failure code is retried: a run that merely found nothing finite (or
      // ran out of time) would fail again.
      if (res.usable || res.nlopt_result >= 0 || timed_out) break;
      ++st.failed_runs;
    }
    if (st.evaluations == 0 && timed_out) break;  // The budget was gone before this start.
    rep.starts.push_back(st);
    rep.evaluations += st.evaluations;
    if (res.usable && res.f < chosen_f) {
      chosen_f = res.f;
      chosen = res.x;
    }
    if (timed_out) break;
  }
  if (chosen.size() == 0) {
    int failed = 0;
    for (const HyperOptStart& st : rep.starts) failed += st.failed_runs;
    return finish(Status::kNotConverged,
                  "optimizeHyperparameters: no start gave a usable result (" + std::to_string(rep.starts.size()) +
                      " starts, " + std::to_string(failed) + " runs ended in an NLopt failure, last NLopt code " +
                      std::to_string(rep.starts.empty() ? 0 : rep.starts.back().nlopt_result) +
                      "); hyper-parameters unchanged");
  }

  full = logHyperparameters();
  full.head(nx) = chosen;
  if (best_x.size() == nx && (best_x.array() == chosen.array()).all() && best_ws.L.rows() == n_) {
    // Install the factorisation of the best evaluation instead of recomputing it.
    Kernel k = kernel_;
    static_cast<void>(k.setLogParams(full.head(P)));
    kernel_ = k;
    if (options.optimize_noise) noise_sigma_ = std::exp(full(P));
    updateScaledInputs();
    L_.topLeftCorner(n_, n_).template triangularView<Eigen::Lower>() = best_ws.L.template triangularView<Eigen::Lower>();
    jitter_ = best_ws.jitter;
    updateAlphaAndLml();
    fitted_ = true;
  } else {
    Kernel k = kernel_;
    static_cast<void>(k.setLogParams(full.head(P)));
    const FitReport fr = setHyperparameters(k, options.optimize_noise ? std::exp(full(P)) : noise_sigma_);
    if (!fr) return finish(fr.status, "optimizeHyperparameters: " + fr.message);
  }
  rep.log_hyperparameters = logHyperparameters();
  rep.log_marginal_likelihood = lml_;
  if (timed_out) return finish(Status::kTimeout, "optimizeHyperparameters: time budget reached; best result so far installed");
  return finish(Status::kOk, "");
}

template <class Kernel>
HyperOptReport GaussianProcess<Kernel>::refit(double time_budget_s, const HyperOptOptions& options) {
  HyperOptOptions o = options;
  o.restarts = 0;
  o.time_budget_s = time_budget_s;
  return optimizeHyperparameters(o);
}

template <class Kernel>
void GaussianProcess<Kernel>::removeOldest() {
  // L = [l11 0; l21 L22]  =>  K22 = L22 L22^T + l21 l21^T: a rank-one update of L22.
  const int m = n_ - 1;
  auto x = work_.head(m);
  x = L_.col(0).segment(1, m);
  for (int j = 0; j < m; ++j)
    for (int i = j; i < m; ++i) L_(i, j) = L_(i + 1, j + 1);
  for (int k = 0; k < m; ++k) {
    const double lkk = L_(k, k);
    const double r = std::hypot(lkk, x(k));
    const double c = r / lkk;
    const double s = x(k) / lkk;
    L_(k, k) = r;
    for (int i = k + 1; i < m; ++i) {
      L_(i, k) = (L_(i, k) + s * x(i)) / c;
      x(i) = c * x(i) - s * L_(i, k);
    }
  }
  for (int i = 0; i < n_; ++i) L_(m, i) = 0.0;
  const int D = inputDim();
  for (int d = 0; d < D; ++d) {
    double* xs = Xs_.col(d).data();
    double* xsc = Xsc_.col(d).data();
    std::copy(xs + 1, xs + n_, xs);
    std::copy(xsc + 1, xsc + n_, xsc);
    xs[m] = 0.0;
    xsc[m] = 0.0;
  }
  std::copy(ys_.data() + 1, ys_.data() + n_, ys_.data());
  ys_(m) = 0.0;
  n_ = m;
}

template <class Kernel>
template <class Z>
Check GaussianProcess<Kernel>::addSample(const Eigen::MatrixBase<Z>& z, double y) {
  if (!fitted_) return Error(Status::kInvalidArgument, "addSample: fit() first");
  if (z.size() != inputDim())
    return Error(Status::kInvalidArgument, "addSample: input has " + std::to_string(z.size()) + " entries, expected " +
                                               std::to_string(inputDim()));
  if (!z.allFinite() || !std::isfinite(y)) return Error(Status::kInvalidArgument, "addSample: non-finite sample");
  const int D = inputDim();
  if (!options_.allow_duplicate_inputs) {
    for (int i = 0; i < n_; ++i) {
      bool same = true;
      for (int d = 0; d < D && same; ++d)
        same = Xs_(i, d) == (z(d) - st_.input_mean(d)) / st_.input_scale(d);
      if (same) return Error(Status::kInvalidArgument, "addSample: duplicate of sample " + std::to_string(i));
    }
  }
  const bool full = options_.max_samples > 0 && n_ >= options_.max_samples;
  if (!full && n_ + 1 > options_.max_exact_samples)
    return Error(Status::kInvalidArgument, "addSample: the GP already holds GpOptions::max_exact_samples = " +
                                               std::to_string(options_.max_exact_samples) +
                                               " samples; set max_samples for a sliding window");
  if (!full && n_ + 1 > cap_ && !ensureCapacity(n_ + 1))
    return Error(Status::kNumericalError, "addSample: cannot grow the sample buffer");

  // l = L^-1 k, d^2 = k(z, z) + sigma_n^2 + jitter - |l|^2 on the current set. Dropping
  // a sample can only increase d^2, so checking here guarantees success below.
  const double noise_var = noise_sigma_ * noise_sigma_;
  const double kss = kernel_.signalVariance() + noise_var + jitter_;
  auto compute_l = [&](int n, Eigen::Ref<Eigen::VectorXd> l) -> double {
    const detail::ScaledSupport s{Xsc_.data(), static_cast<int>(Xsc_.rows()), detail::paddedSize(n), D, a_.data(),
                                  b_.data()};
    detail::kernelVector(kernel_, z, s, work2_.data());
    l = work2_.head(n);
    L_.topLeftCorner(n, n).template triangularView<Eigen::Lower>().solveInPlace(l);
    return kss - l.squaredNorm();
  };
  const double d2 = compute_l(n_, work_.head(n_));
  if (!(d2 > 1e-14 * kss))
    return Error(Status::kNumericalError,
                 "addSample: the new point makes K numerically singular (conditional variance " + std::to_string(d2) +
                     "); raise sigma_n or refit");
  double d2_final = d2;
  if (full) {
    removeOldest();
    d2_final = compute_l(n_, work_.head(n_));
  }
  const int n = n_;
  L_.row(n).head(n) = work_.head(n).transpose();
  L_(n, n) = std::sqrt(d2_final > 0.0 ? d2_final : d2);
  for (int d = 0; d < D; ++d) {
    Xs_(n, d) = (z(d) - st_.input_mean(d)) / st_.input_scale(d);
    Xsc_(n, d) = Xs_(n, d) * kernel_.inverseLengthScales()(d);
  }
  ys_(n) = (y - st_.output_mean) / st_.output_scale;
  n_ = n + 1;
  updateAlphaAndLml();
  return ok();
}

template <class Kernel>
FitReport GaussianProcess<Kernel>::restore(const Kernel& kernel, double noise_sigma,
                                           const Standardization& standardization,
                                           const Eigen::Ref<const Eigen::MatrixXd>& Xs,
                                           const Eigen::Ref<const Eigen::VectorXd>& ys, double jitter) {
  FitReport rep;
  auto fail = [&](std::string m) {
    rep.status = Status::kInvalidArgument;
    rep.message = "GaussianProcess::restore: " + std::move(m);
    return rep;
  };
  if (kernel.inputDim() != inputDim()) return fail("kernel dimension differs from the GP's");
  if (Check c = standardization.validate(); !c || standardization.inputDim() != inputDim())
    return fail(c ? "standardisation dimension differs" : c.message());
  if (!(noise_sigma > 0.0) || !std::isfinite(noise_sigma)) return fail("noise_sigma must be finite and > 0");
  if (!(jitter >= 0.0) || !std::isfinite(jitter)) return fail("jitter must be finite and >= 0");
  if (Xs.rows() < 1 || Xs.rows() != ys.size() || Xs.cols() != inputDim())
    return fail("inputs and targets must be N x D and N with N >= 1");
  if (!Xs.allFinite() || !ys.allFinite()) return fail("non-finite inputs or targets");
  if (options_.max_samples > 0 && Xs.rows() > options_.max_samples) return fail("more samples than max_samples");
  if (Xs.rows() > options_.max_exact_samples)
    return fail("the model holds " + std::to_string(Xs.rows()) + " training points, more than GpOptions::max_exact_samples = " +
                std::to_string(options_.max_exact_samples) +
                " (an exact GP of that size needs 8 N^2 bytes and O(N^3) time to load); refit it as a sparse model "
                "(kinojgm-gp fit --inducing M) or raise the limit");
  const int n = static_cast<int>(Xs.rows());
  n_ = 0;
  cap_ = 0;  // Fresh, zeroed storage (rows >= n_ must be zero).
  fitted_ = false;
  if (!ensureCapacity(std::max(n, options_.max_samples))) {
    rep.status = Status::kNumericalError;
    rep.message = "GaussianProcess::restore: cannot allocate the " + std::to_string(n) + " x " + std::to_string(n) +
                  " factor";
    return rep;
  }
  kernel_ = kernel;
  noise_sigma_ = noise_sigma;
  st_ = standardization;
  n_ = n;
  Xs_.topRows(n) = Xs;
  ys_.head(n) = ys;
  updateScaledInputs();
  rep.num_samples = n;
  buildCovariance(kernel_, noise_sigma_ * noise_sigma_, jitter, L_);
  auto block = L_.topLeftCorner(n_, n_);
  Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(block);
  if (llt.info() != Eigen::Success) {
    fitted_ = false;
    rep.status = Status::kNumericalError;
    rep.message = "GaussianProcess::restore: the stored model is not positive definite";
    return rep;
  }
  jitter_ = jitter;
  updateAlphaAndLml();
  fitted_ = true;
  rep.jitter = jitter;
  rep.log_marginal_likelihood = lml_;
  return rep;
}

template <class Kernel>
Eigen::MatrixXd GaussianProcess<Kernel>::trainingInputs() const {
  Eigen::MatrixXd X(n_, inputDim());
  for (int d = 0; d < inputDim(); ++d)
    X.col(d) = (Xs_.col(d).head(n_).array() * st_.input_scale(d) + st_.input_mean(d)).matrix();
  return X;
}

template <class Kernel>
Eigen::VectorXd GaussianProcess<Kernel>::trainingTargets() const {
  return (ys_.head(n_).array() * st_.output_scale + st_.output_mean).matrix();
}

}  // namespace kinojgm
