#pragma once
/// @file
/// Options and reports of GP hyper-parameter optimisation, and the non-template
/// bounded minimiser (NLopt, linked privately) that GaussianProcess calls.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/gp/stationary_kernel.hpp"

namespace kinojgm {

/// The NLopt algorithms offered for the type-II maximum-likelihood fit.
enum class HyperOptimizer {
  kLbfgs,        ///< NLOPT_LD_LBFGS: limited-memory BFGS with bounds (the default).
  kSlsqp,        ///< NLOPT_LD_SLSQP: sequential quadratic programming.
  kMma,          ///< NLOPT_LD_MMA: method of moving asymptotes.
  kTnewton,      ///< NLOPT_LD_TNEWTON_PRECOND_RESTART: truncated Newton.
  kBobyqa,       ///< NLOPT_LN_BOBYQA: derivative-free (no gradient evaluations).
  kNelderMead,   ///< NLOPT_LN_NELDERMEAD: derivative-free simplex.
};

/// Stable name ("lbfgs", "slsqp", "mma", "tnewton", "bobyqa", "nelder_mead").
std::string_view toString(HyperOptimizer a) noexcept;

/// Where optimizeHyperparameters() is, for HyperOptOptions::progress.
struct HyperOptProgress {
  int start{0};            ///< Current start, 0-based (0: the current hyper-parameters).
  int num_starts{1};       ///< restarts + 1.
  int attempt{0};          ///< 0, or the retry of a failed start (1..failure_retries).
  int evaluations{0};      ///< Likelihood evaluations so far, over all starts.
  /// Upper bound on the evaluations of the whole call without retries:
  /// num_starts * max_evaluations.
  int max_evaluations{0};
  double best_log_marginal_likelihood{-std::numeric_limits<double>::infinity()};  ///< So far.
  double seconds{0.0};     ///< Since the call began.
};

/// How GaussianProcess::optimizeHyperparameters() maximises the log marginal
/// likelihood over theta = [kernel log parameters, log sigma_n].
struct HyperOptOptions {
  HyperOptimizer algorithm{HyperOptimizer::kLbfgs};  ///< NLopt algorithm.
  /// Random restarts in addition to the first start at the current
  /// hyper-parameters (clamped into the bounds).
  int restarts{2};
  /// Seed of the restart points: each is uniform in log space within
  /// +-restart_spread of the first start, clipped to the bounds.
  std::uint64_t seed{1};
  double restart_spread{2.302585092994046};  ///< Half-width in log space (ln 10: one decade).
  int max_evaluations{200};                  ///< Per start (objective + gradient evaluations).
  /// Wall-time budget over all starts [s]; <= 0 means none. NLopt checks it between
  /// evaluations, so a run ends at most one evaluation past the budget.
  double time_budget_s{0.0};
  double ftol_rel{1e-9};  ///< NLopt relative tolerance on the objective.
  double xtol_rel{1e-7};  ///< NLopt relative tolerance on theta.
  HyperBounds bounds{};   ///< Natural-unit bounds (the kernel's space).
  bool optimize_noise{true};  ///< false keeps sigma_n fixed.
  /// A start whose NLopt run ends in a failure (any negative NLopt code: FAILURE,
  /// ROUNDOFF_LIMITED, OUT_OF_MEMORY, ...) is never accepted: it is re-run with
  /// retry_algorithm from the best point of the failed run perturbed uniformly by
  /// +-restart_spread / 20 in log space (clipped to the bounds, from a generator
  /// seeded by `seed` apart from the restart points), at most this many times, and
  /// rejected if every run failed.
  int failure_retries{2};
  /// Algorithm of the retries: derivative-free BOBYQA by default, since L-BFGS's
  /// usual failure is its line search stalling where the likelihood is not smooth
  /// (jitter escalation, an optimum on a bound).
  HyperOptimizer retry_algorithm{HyperOptimizer::kBobyqa};
  /// Called (when set) after every likelihood evaluation, so that long fits can show
  /// progress; it must not throw. Not called by the library otherwise.
  std::function<void(const HyperOptProgress&)> progress;

  /// kInvalidArgument for negative restarts or failure_retries (or above 100),
  /// non-positive max_evaluations, a non-finite or negative spread, non-positive
  /// tolerances or invalid bounds.
  Check validate() const;
};

/// Outcome of one start of the optimiser.
struct HyperOptStart {
  int nlopt_result{0};   ///< NLopt's code of its last run (1..6 success, negative failure).
  double log_marginal_likelihood{std::numeric_limits<double>::quiet_NaN()};  ///< At its end point.
  int evaluations{0};    ///< Objective evaluations of this start, retries included.
  int failed_runs{0};    ///< Runs that ended in an NLopt failure (then retried or rejected).
  /// The last run ended with an NLopt success code (MAXEVAL/MAXTIME reached
  /// included) and a finite value (see detail::MinimizeResult::usable).
  bool usable{false};
};

/// What optimizeHyperparameters() did.
struct HyperOptReport {
  /// kOk; kTimeout when the time budget stopped a start or skipped the rest (the
  /// best result so far is installed and usable); kNotConverged when no start gave
  /// a usable result, e.g. every start (and its retries) ended in an NLopt failure
  /// (hyper-parameters unchanged); kInvalidArgument for bad options or an unfitted
  /// GP; kNumericalError when the final factorisation failed.
  Status status{Status::kOk};
  std::string message;               ///< Empty on kOk.
  double initial_log_marginal_likelihood{std::numeric_limits<double>::quiet_NaN()};
  double log_marginal_likelihood{std::numeric_limits<double>::quiet_NaN()};  ///< At the result.
  Eigen::VectorXd log_hyperparameters;  ///< The result, [kernel theta, log sigma_n].
  std::vector<HyperOptStart> starts;    ///< One entry per start run.
  int evaluations{0};                   ///< Over all starts.
  double seconds{0.0};                  ///< Wall time.
  /// kOk or kTimeout: the GP holds the best hyper-parameters found.
  bool usable() const { return status == Status::kOk || status == Status::kTimeout; }
};

namespace detail {

/// Objective of minimizeBounded(): returns f(x); when grad is not null, also writes
/// df/dx into it (already sized). Must not throw.
using BoundedObjective = std::function<double(const Eigen::VectorXd& x, Eigen::VectorXd* grad)>;

/// Termination controls of minimizeBounded().
struct MinimizeOptions {
  HyperOptimizer algorithm{HyperOptimizer::kLbfgs};
  int max_evaluations{200};  ///< > 0.
  double max_time_s{0.0};    ///< <= 0: none.
  double ftol_rel{1e-9};
  double xtol_rel{1e-7};
};

/// Result of minimizeBounded().
struct MinimizeResult {
  /// The best point the objective was evaluated at (never an extrapolation), and
  /// its value; NLopt's own result is one of the evaluated points.
  Eigen::VectorXd x;
  double f{std::numeric_limits<double>::quiet_NaN()};  ///< f(x), finite when usable.
  int nlopt_result{0};     ///< NLopt return code.
  int evaluations{0};      ///< Objective calls.
  /// The result can be used: NLopt ended with a success code (including MAXEVAL and
  /// MAXTIME reached) and some evaluation gave a finite value. Every failure code
  /// (FAILURE, ROUNDOFF_LIMITED, INVALID_ARGS, OUT_OF_MEMORY, FORCED_STOP) and runs
  /// whose every evaluation was NaN or infinite are not usable: a failed line search
  /// can end anywhere, and its point moves with small changes of the data.
  bool usable{false};
  bool time_reached{false};  ///< NLOPT_MAXTIME_REACHED.
  std::string message;       ///< NLopt's message for failures.
};

/// Minimises f over the box [lower, upper] from x0 (clamped into the box) with
/// NLopt, catching every NLopt exception. Non-template so that nlopt.hpp stays out
/// of the public headers (it is included only in src/gp/hyper_optimizer.cpp).
MinimizeResult minimizeBounded(const BoundedObjective& f, const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                               const Eigen::VectorXd& upper, const MinimizeOptions& options);

}  // namespace detail
}  // namespace kinojgm
