#include "kinojgm/mpc/mpc_options.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

namespace {
Check bad(const std::string& m) { return Error(Status::kInvalidArgument, "MpcOptions: " + m); }
bool finiteNonNegative(const Vec3& v) { return v.allFinite() && (v.array() >= 0.0).all(); }
}  // namespace

Check MpcWeights::validate() const {
  if (!finiteNonNegative(position) || !finiteNonNegative(velocity) || !finiteNonNegative(attitude) ||
      !finiteNonNegative(body_rate))
    return Error(Status::kInvalidArgument, "MpcWeights: weights must be finite and >= 0");
  return ok();
}

Check MpcOptions::validate() const {
  if (horizon < 1 || horizon > kMaxHorizon)
    return bad("horizon must be in [1, " + std::to_string(kMaxHorizon) + "], got " + std::to_string(horizon));
  if (!std::isfinite(dt) || dt <= 0.0 || dt > 1.0) return bad("dt must be in (0, 1] s");
  if (Check c = stage_weights.validate(); !c) return bad("stage_weights: " + c.message());
  if (Check c = terminal_weights.validate(); !c) return bad("terminal_weights: " + c.message());
  if (!std::isfinite(input_weight) || input_weight <= 0.0)
    return bad("input_weight must be finite and > 0 (the QP needs a positive definite input Hessian)");
  if (std::isnan(max_speed)) return bad("max_speed must not be NaN");
  if (!std::isfinite(max_tilt) || max_tilt < 0.0 || max_tilt >= 0.5 * kPi)
    return bad("max_tilt must be in [0, pi/2) rad (0 disables the tilt bound)");
  if (!std::isfinite(max_tilt_rate) || max_tilt_rate < 0.0)
    return bad("max_tilt_rate must be finite and >= 0 rad/s (0 disables the rate bound)");
  if (!std::isfinite(attitude_l1_penalty) || attitude_l1_penalty < 0.0) return bad("attitude_l1_penalty must be finite and >= 0");
  if (max_polytope_faces < 0 || max_polytope_faces > 1000) return bad("max_polytope_faces must be in [0, 1000]");
  if (!std::isfinite(soft_l1_penalty) || soft_l1_penalty < 0.0) return bad("soft_l1_penalty must be finite and >= 0");
  if (!std::isfinite(soft_l2_penalty) || soft_l2_penalty <= 0.0) return bad("soft_l2_penalty must be finite and > 0");
  if (Check c = qp.validate(); !c) return bad("qp: " + c.message());
  if (sqp_max_iterations < 1) return bad("sqp_max_iterations must be >= 1");
  for (double t : {sqp_tol_stat, sqp_tol_eq, sqp_tol_ineq, sqp_tol_comp})
    if (!std::isfinite(t) || t <= 0.0) return bad("SQP tolerances must be finite and > 0");
  if (!(line_search_armijo > 0.0 && line_search_armijo < 0.5)) return bad("line_search_armijo must be in (0, 0.5)");
  if (!(line_search_min_step > 0.0 && line_search_min_step < 1.0))
    return bad("line_search_min_step must be in (0, 1)");
  if (std::isnan(time_budget_s)) return bad("time_budget_s must not be NaN");
  return ok();
}

RiccatiIpmOptions MpcOptions::defaultQpOptions() {
  RiccatiIpmOptions o;
  o.max_iterations = 30;
  o.tol_stat = 1e-6;
  o.tol_eq = 1e-8;
  o.tol_ineq = 1e-8;
  o.tol_comp = 1e-8;
  return o;
}

}  // namespace kinojgm
