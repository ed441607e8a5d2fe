#pragma once
/// @file
/// Exact Gaussian-process regression with a stationary ARD kernel: Cholesky fit
/// with bounded jitter escalation, predictive mean / variance / mean gradient, the
/// log marginal likelihood and its gradient, NLopt hyper-parameter optimisation,
/// standardisation, and online use (rank-one Cholesky updates on a bounded buffer).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <string>

#include "kinojgm/core/result.hpp"
#include "kinojgm/gp/hyper_optimizer.hpp"
#include "kinojgm/gp/standardization.hpp"
#include "kinojgm/gp/stationary_kernel.hpp"

namespace kinojgm {

/// Options of GaussianProcess.
struct GpOptions {
  /// Initial noise standard deviation sigma_n of the Gaussian likelihood
  /// y = f(z) + eps, eps ~ N(0, sigma_n^2), in the units the kernel sees
  /// (standardised units by default). optimizeHyperparameters() changes it.
  double noise_sigma{0.1};
  bool standardize_inputs{true};   ///< Fit on (z - mean) ./ std per input column.
  bool standardize_outputs{true};  ///< Fit on (y - mean) / std.
  /// Exact duplicate input rows make the problem ill-posed without noise and are
  /// usually a logging bug, so fit() and addSample() reject them with
  /// kInvalidArgument unless this is true (then sigma_n > 0 regularises them).
  bool allow_duplicate_inputs{false};
  /// Capacity of the online buffer: with max_samples > 0, addSample() on a full
  /// buffer first drops the oldest sample, and fit() keeps the last max_samples
  /// rows. All storage is then allocated by fit(), so addSample() never allocates.
  /// 0 means unbounded (addSample() grows the storage geometrically).
  int max_samples{0};
  /// First jitter tried when K + sigma_n^2 I is not positive definite, relative to
  /// sigma_f^2; each further attempt multiplies it by 10.
  double initial_jitter{1e-10};
  int max_jitter_attempts{8};  ///< Bound on the escalation (8: up to 1e-3 sigma_f^2).
  /// Resource limit: the most samples fit(), restore() (model files) and addSample()
  /// accept. The exact GP stores an N x N factor (8 N^2 bytes: 800 MB at the
  /// default 10000) and factorises it in O(N^3) (tens of seconds at 10000), so a
  /// larger N is refused with kInvalidArgument before anything is allocated; use
  /// SparseGaussianProcess (kinojgm-gp --inducing M) for more data, or raise the
  /// limit up to kMaxExactSamplesLimit.
  int max_exact_samples{10000};
  /// Upper bound of max_exact_samples (a 20 GB factor).
  static constexpr int kMaxExactSamplesLimit = 50000;

  /// kInvalidArgument for a non-positive or non-finite noise_sigma or
  /// initial_jitter, negative max_samples, max_jitter_attempts outside [0, 20],
  /// max_exact_samples outside [1, kMaxExactSamplesLimit] or a max_samples above it.
  Check validate() const;
};

/// Outcome of a factorisation (fit(), setHyperparameters(), load).
struct FitReport {
  /// kOk; kInvalidArgument for bad data (empty, NaN, mismatched sizes, duplicate
  /// inputs, zero variance); kNumericalError when no jitter of the schedule made the
  /// matrix positive definite.
  Status status{Status::kOk};
  std::string message;     ///< Empty on success.
  int num_samples{0};      ///< N (exact GP) or the number of inducing points (sparse).
  /// Jitter added to the diagonal on top of sigma_n^2 (kernel units^2); 0 when the
  /// first factorisation succeeded.
  double jitter{0.0};
  int jitter_attempts{0};  ///< Factorisations that failed before the one that succeeded.
  /// Log marginal likelihood of the (standardised) targets at the fitted
  /// hyper-parameters; NaN for sparse fits.
  double log_marginal_likelihood{std::numeric_limits<double>::quiet_NaN()};
  double seconds{0.0};     ///< Wall time.
  bool ok() const noexcept { return status == Status::kOk; }
  explicit operator bool() const noexcept { return ok(); }
};

/// Exact GP regression (Rasmussen & Williams 2006, Alg. 2.1) with a zero-mean prior
/// on the standardised targets and a Kernel of the StationaryArdKernel family
/// (RationalQuadraticKernel as in the KinoJGM paper, or SquaredExponentialKernel).
///
/// Hyper-parameters are theta = [kernel.logParams(), log sigma_n]. The kernel and
/// sigma_n live in the standardised space when standardisation is on (the
/// default); predictions are always in data units:
///
///     mean(z)     = m_y + s_y k_s(z)^T (K + sigma_n^2 I)^-1 y_s
///     variance(z) = s_y^2 (sigma_f^2 - k_s(z)^T (K + sigma_n^2 I)^-1 k_s(z))
///
/// variance() is that of the latent f(z), without the noise (add noiseVariance()
/// for the variance of a new observation y). Cost: fit O(N^3); mean and its
/// gradient O(N D), allocation-free and vectorised; variance O(N^2).
///
/// Not thread-safe for concurrent mutation; const members may be called
/// concurrently (variance() with separate workspaces).
template <class Kernel>
class GaussianProcess {
 public:
  using KernelType = Kernel;

  /// Caller-owned scratch for allocation-free variance() (Pinocchio's Data idea).
  struct Workspace {
    Eigen::VectorXd k;  ///< k_s(z) and then L^-1 k_s(z).
  };

  /// An unfitted GP with `kernel` (its dimension fixes the input dimension D).
  /// @throws std::invalid_argument with GpOptions::validate()'s message.
  explicit GaussianProcess(const Kernel& kernel = Kernel(), const GpOptions& options = GpOptions());

  /// Fits to inputs X (N x D, one sample per row) and targets y (N): computes the
  /// standardisation, then the Cholesky factor of K + sigma_n^2 I (escalating the
  /// jitter when it is not positive definite) and alpha = (K + sigma_n^2 I)^-1 y_s.
  /// Bad data (empty, NaN/inf, D != kernel dimension, X.rows() != y.size(),
  /// duplicate rows, zero variance, more rows than GpOptions::max_exact_samples once
  /// max_samples is applied) gives kInvalidArgument and changes nothing; a failed
  /// factorisation, or memory that cannot be allocated, gives kNumericalError and
  /// leaves the GP unfitted. O(N^3).
  FitReport fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::VectorXd>& y);

  /// Replaces kernel hyper-parameters and sigma_n (standardised units) and, when
  /// fitted, refactorises. kInvalidArgument (nothing changed) for a kernel of
  /// another dimension or a non-positive noise.
  FitReport setHyperparameters(const Kernel& kernel, double noise_sigma);
  /// Same with theta = [kernel log parameters, log sigma_n].
  FitReport setLogHyperparameters(const Eigen::Ref<const Eigen::VectorXd>& theta);
  /// theta = [kernel.logParams(), log sigma_n] (numHyperparameters() entries).
  Eigen::VectorXd logHyperparameters() const;
  /// kernel.numParams() + 1.
  int numHyperparameters() const { return kernel_.numParams() + 1; }

  /// Predictive mean at z (D entries, data units). Before fit(): 0. NaN when z has
  /// a NaN or infinite entry (never the prior). O(N D), allocation-free.
  /// Precondition: z.size() == inputDim() (asserted).
  template <class Z>
  double mean(const Eigen::MatrixBase<Z>& z) const;
  /// Predictive mean and its gradient d mean / d z (written to the D entries of
  /// dmean_dz, which may be a Vec3, a VectorXd, or a row or column block). A
  /// non-finite z gives NaN and a NaN gradient.
  template <class Z, class G>
  double mean(const Eigen::MatrixBase<Z>& z, const Eigen::MatrixBase<G>& dmean_dz) const;
  /// Variance of the latent f(z) (data units). Before fit(): the prior
  /// sigma_f^2. NaN for a non-finite z. O(N^2); allocates an N-vector (use the
  /// Workspace overload in loops).
  template <class Z>
  double variance(const Eigen::MatrixBase<Z>& z) const;
  /// variance() using `ws` (resized on first use, then allocation-free).
  template <class Z>
  double variance(const Eigen::MatrixBase<Z>& z, Workspace* ws) const;
  /// Means (and, when `variance` is not null, variances) at the rows of Z.
  /// kInvalidArgument when Z has the wrong number of columns, a row with a NaN or
  /// infinite entry (named in the message; the outputs are then unspecified), or
  /// `mean` is null.
  Check predict(const Eigen::Ref<const Eigen::MatrixXd>& Z, Eigen::VectorXd* mean,
                Eigen::VectorXd* variance = nullptr) const;

  /// log p(y_s | X, theta) at the current hyper-parameters (R&W Eq. (2.30)),
  /// including the jitter if one was needed; NaN before fit().
  double logMarginalLikelihood() const { return lml_; }
  /// log p(y_s | X, theta) on the stored data at any theta, and, when `grad` is not
  /// null, its gradient d/dtheta (R&W Eq. (5.9)): 1/2 tr((a a^T - K^-1) dK/dtheta).
  /// Does not change the GP. kInvalidArgument before fit() or for a bad theta;
  /// kNumericalError when K is not positive definite within the jitter schedule.
  /// O(N^3) (with grad: plus an inverse and O(N^2 D) kernel gradients).
  Result<double> logMarginalLikelihood(const Eigen::Ref<const Eigen::VectorXd>& theta,
                                       Eigen::VectorXd* grad) const;

  /// Type-II maximum likelihood: maximises logMarginalLikelihood(theta) with NLopt
  /// (LD_LBFGS by default) in log space within the bounds, from the current
  /// hyper-parameters and then `restarts` seeded random starts; installs the best
  /// usable result (see HyperOptStart::usable) and refactorises (reusing the
  /// factorisation of the best evaluation). See HyperOptReport for the statuses.
  HyperOptReport optimizeHyperparameters(const HyperOptOptions& options = HyperOptOptions());

  /// Online update: appends (z, y) with a rank-one extension of the Cholesky factor
  /// in O(N^2), after dropping the oldest sample (a rank-one update of the
  /// remaining factor, O(N^2)) when the buffer holds max_samples. The
  /// standardisation and hyper-parameters stay those of the last fit. Allocation-free
  /// when max_samples > 0. kInvalidArgument (nothing changed) before fit(), for a
  /// wrong size, non-finite values, a duplicate input or an unbounded buffer that
  /// already holds max_exact_samples; kNumericalError (nothing changed) when the new
  /// point makes the matrix numerically singular or the buffer cannot grow.
  template <class Z>
  Check addSample(const Eigen::MatrixBase<Z>& z, double y);

  /// Re-optimises the hyper-parameters on the current buffer within
  /// `time_budget_s` seconds: one warm start from the current hyper-parameters
  /// (options.restarts and options.time_budget_s are overridden). Returns kTimeout,
  /// with the best hyper-parameters so far installed, when the budget ran out; the
  /// call ends at most one likelihood evaluation past the budget.
  HyperOptReport refit(double time_budget_s, const HyperOptOptions& options = HyperOptOptions());

  /// Installs a fitted state read from a model file: hyper-parameters, the
  /// standardisation, standardised inputs (N x D) and targets, and the jitter that
  /// was used (so that the factor is bit-identical). Validates everything, including
  /// N <= GpOptions::max_exact_samples before allocating; kInvalidArgument or
  /// kNumericalError otherwise (GP unchanged on kInvalidArgument).
  FitReport restore(const Kernel& kernel, double noise_sigma, const Standardization& standardization,
                    const Eigen::Ref<const Eigen::MatrixXd>& inputs_standardized,
                    const Eigen::Ref<const Eigen::VectorXd>& targets_standardized, double jitter);

  bool fitted() const { return fitted_; }
  int numSamples() const { return n_; }
  int inputDim() const { return kernel_.inputDim(); }
  const Kernel& kernel() const { return kernel_; }
  /// sigma_n in the kernel's (standardised) units.
  double noiseSigma() const { return noise_sigma_; }
  /// Observation noise variance in data units, s_y^2 sigma_n^2.
  double noiseVariance() const { return st_.output_scale * st_.output_scale * noise_sigma_ * noise_sigma_; }
  /// Jitter of the current factorisation (kernel units^2).
  double jitter() const { return jitter_; }
  const Standardization& standardization() const { return st_; }
  const GpOptions& options() const { return options_; }
  /// Standardised training inputs (N x D) and targets (N), oldest first.
  Eigen::MatrixXd standardizedInputs() const { return Xs_.topRows(n_); }
  Eigen::VectorXd standardizedTargets() const { return ys_.head(n_); }
  /// Training inputs and targets in data units, oldest first.
  Eigen::MatrixXd trainingInputs() const;
  Eigen::VectorXd trainingTargets() const;

 private:
  struct LmlWorkspace {
    Eigen::MatrixXd L;
    Eigen::MatrixXd Kinv;
    Eigen::VectorXd alpha;
    double jitter{0.0};
    int attempts{0};
  };

  // Fills the lower triangle of K(kernel) + (noise_var + jitter) I over the first n
  // rows of Xs into the top-left n x n block of M.
  template <class MatrixType>
  void buildCovariance(const Kernel& kernel, double noise_var, double jitter, MatrixType& M) const;
  // Cholesky of K + noise_var I into M with the jitter schedule; false on failure.
  template <class MatrixType>
  bool factorizeWithJitter(const Kernel& kernel, double noise_var, MatrixType& M, double* jitter,
                           int* attempts) const;
  Result<double> evaluateLml(const Eigen::VectorXd& theta, Eigen::VectorXd* grad, LmlWorkspace& ws) const;
  // Re-factorises at the current hyper-parameters (fills rep).
  void refactorize(FitReport* rep);
  // Solves for alpha and the LML from L_ (first n_ rows).
  void updateAlphaAndLml();
  // Recomputes the scaled inputs and the folded query map after a change of
  // hyper-parameters or data.
  void updateScaledInputs();
  // Grows the storage to at least `rows` rows; false (storage unchanged) when the
  // memory cannot be allocated.
  bool ensureCapacity(int rows);
  void removeOldest();
  int findDuplicate(const Eigen::Ref<const Eigen::MatrixXd>& X) const;

  Kernel kernel_;
  GpOptions options_;
  double noise_sigma_{0.1};
  Standardization st_;
  bool fitted_{false};
  int n_{0};
  int cap_{0};                 // Allocated rows (multiple of kKernelChunk).
  Eigen::MatrixXd Xs_;         // cap_ x D standardised inputs; rows >= n_ are zero.
  Eigen::MatrixXd Xsc_;        // cap_ x D scaled inputs Xs_ ./ l; rows >= n_ are zero.
  Eigen::VectorXd ys_;         // cap_ standardised targets.
  Eigen::MatrixXd L_;          // cap_ x cap_; lower n_ x n_ block is the Cholesky factor.
  Eigen::VectorXd alpha_;      // cap_; entries >= n_ are zero.
  Eigen::VectorXd a_, b_;      // Folded query map u = z .* a - b.
  Eigen::VectorXd work_;       // cap_ scratch for addSample.
  Eigen::VectorXd work2_;      // cap_ scratch for addSample.
  double jitter_{0.0};
  double lml_{std::numeric_limits<double>::quiet_NaN()};
};

}  // namespace kinojgm

#include "kinojgm/gp/gaussian_process-inl.hpp"
