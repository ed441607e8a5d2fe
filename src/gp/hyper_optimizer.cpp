#include "kinojgm/gp/hyper_optimizer.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <exception>
#include <vector>

namespace kinojgm {

std::string_view toString(HyperOptimizer a) noexcept {
  switch (a) {
    case HyperOptimizer::kLbfgs: return "lbfgs";
    case HyperOptimizer::kSlsqp: return "slsqp";
    case HyperOptimizer::kMma: return "mma";
    case HyperOptimizer::kTnewton: return "tnewton";
    case HyperOptimizer::kBobyqa: return "bobyqa";
    case HyperOptimizer::kNelderMead: return "nelder_mead";
  }
  return "unknown";
}

Check HyperOptOptions::validate() const {
  if (restarts < 0) return Error(Status::kInvalidArgument, "HyperOptOptions: restarts must be >= 0");
  if (failure_retries < 0 || failure_retries > 100)
    return Error(Status::kInvalidArgument, "HyperOptOptions: failure_retries must be in [0, 100]");
  if (max_evaluations < 1) return Error(Status::kInvalidArgument, "HyperOptOptions: max_evaluations must be >= 1");
  if (!std::isfinite(restart_spread) || restart_spread < 0.0)
    return Error(Status::kInvalidArgument, "HyperOptOptions: restart_spread must be finite and >= 0");
  if (std::isnan(time_budget_s)) return Error(Status::kInvalidArgument, "HyperOptOptions: time_budget_s is NaN");
  if (!(ftol_rel > 0.0) || !(xtol_rel > 0.0) || !std::isfinite(ftol_rel) || !std::isfinite(xtol_rel))
    return Error(Status::kInvalidArgument, "HyperOptOptions: tolerances must be finite and > 0");
  return bounds.validate();
}

namespace detail {
namespace {

nlopt::algorithm toNlopt(HyperOptimizer a) {
  switch (a) {
    case HyperOptimizer::kLbfgs: return nlopt::LD_LBFGS;
    case HyperOptimizer::kSlsqp: return nlopt::LD_SLSQP;
    case HyperOptimizer::kMma: return nlopt::LD_MMA;
    case HyperOptimizer::kTnewton: return nlopt::LD_TNEWTON_PRECOND_RESTART;
    case HyperOptimizer::kBobyqa: return nlopt::LN_BOBYQA;
    case HyperOptimizer::kNelderMead: return nlopt::LN_NELDERMEAD;
  }
  return nlopt::LD_LBFGS;
}

struct CallbackData {
  const BoundedObjective* f{nullptr};
  Eigen::VectorXd x;
  Eigen::VectorXd g;
  int evaluations{0};
  Eigen::VectorXd best_x;
  double best_f{HUGE_VAL};
};

double callback(unsigned n, const double* x, double* grad, void* data) {
  auto* d = static_cast<CallbackData*>(data);
  ++d->evaluations;
  for (unsigned i = 0; i < n; ++i) d->x(i) = x[i];
  double f = 0.0;
  if (grad) {
    d->g.setZero();
    f = (*d->f)(d->x, &d->g);
    for (unsigned i = 0; i < n; ++i) grad[i] = d->g(i);
  } else {
    f = (*d->f)(d->x, nullptr);
  }
  // NLopt's line searches cope with +inf (a rejected step) but not with NaN.
  if (std::isnan(f)) f = HUGE_VAL;
  if (f < d->best_f) {
    d->best_f = f;
    d->best_x = d->x;
  }
  return f;
}

}  // namespace

MinimizeResult minimizeBounded(const BoundedObjective& f, const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                               const Eigen::VectorXd& upper, const MinimizeOptions& options) {
  MinimizeResult out;
  const unsigned n = static_cast<unsigned>(x0.size());
  out.x = x0.cwiseMax(lower).cwiseMin(upper);
  if (n == 0 || lower.size() != x0.size() || upper.size() != x0.size() || !(lower.array() <= upper.array()).all()) {
    out.nlopt_result = NLOPT_INVALID_ARGS;
    out.message = "minimizeBounded: inconsistent sizes or bounds";
    return out;
  }
  CallbackData data;
  data.f = &f;
  data.x.resize(n);
  data.g.resize(n);
  std::vector<double> x(out.x.data(), out.x.data() + n);
  double fx = HUGE_VAL;
  nlopt::result code = nlopt::FAILURE;
  try {
    nlopt::opt opt(toNlopt(options.algorithm), n);
    opt.set_lower_bounds(std::vector<double>(lower.data(), lower.data() + n));
    opt.set_upper_bounds(std::vector<double>(upper.data(), upper.data() + n));
    opt.set_min_objective(&callback, &data);
    opt.set_maxeval(options.max_evaluations);
    if (options.max_time_s > 0.0 && std::isfinite(options.max_time_s)) opt.set_maxtime(options.max_time_s);
    opt.set_ftol_rel(options.ftol_rel);
    opt.set_xtol_rel(options.xtol_rel);
    if (options.algorithm == HyperOptimizer::kBobyqa || options.algorithm == HyperOptimizer::kNelderMead) {
      // Initial simplex / trust region of a tenth of the box (at most one unit in log space).
      std::vector<double> step(n);
      for (unsigned i = 0; i < n; ++i) step[i] = std::min(1.0, 0.1 * std::max(upper(i) - lower(i), 1e-6));
      opt.set_initial_step(step);
    }
    try {
      code = opt.optimize(x, fx);
    } catch (const nlopt::roundoff_limited&) {
      code = nlopt::ROUNDOFF_LIMITED;
      fx = opt.last_optimum_value();
    } catch (const nlopt::forced_stop&) {
      code = nlopt::FORCED_STOP;
    } catch (const std::exception& e) {
      code = opt.last_optimize_result();
      if (code > 0) code = nlopt::FAILURE;
      out.message = e.what();
    }
  } catch (const std::exception& e) {
    code = nlopt::FAILURE;
    out.message = e.what();
  }
  static_cast<void>(fx);  // NLopt's optimum is one of the evaluations tracked in data.
  out.nlopt_result = static_cast<int>(code);
  out.evaluations = data.evaluations;
  out.time_reached = code == nlopt::MAXTIME_REACHED;
  const bool good_code = code > 0;
  if (std::isfinite(data.best_f) && data.best_x.allFinite()) {
    out.x = data.best_x;
    out.f = data.best_f;
  }
  out.usable = good_code && std::isfinite(out.f);
  if (!out.usable && out.message.empty())
    out.message = "NLopt returned " + std::to_string(out.nlopt_result) +
                  (std::isfinite(out.f) ? "" : " without a finite objective value");
  return out;
}

}  // namespace detail
}  // namespace kinojgm
