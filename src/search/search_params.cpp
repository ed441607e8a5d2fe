#include "kinojgm/search/search_params.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

namespace {
Check bad(const char* who, const std::string& msg) {
  return Error(Status::kInvalidArgument, std::string(who) + ": " + msg);
}
bool positive(double x) { return std::isfinite(x) && x > 0.0; }
bool nonNegative(double x) { return std::isfinite(x) && x >= 0.0; }
}  // namespace

Check KinoRsParams::validate() const {
  constexpr const char* who = "KinoRsParams";
  if (!positive(max_tau)) return bad(who, "max_tau must be finite and > 0");
  if (!positive(init_max_tau)) return bad(who, "init_max_tau must be finite and > 0");
  if (init_durations < 1 || init_durations > 100) return bad(who, "init_durations must be in [1, 100]");
  if (accel_levels < 3 || accel_levels % 2 == 0 || accel_levels > 21)
    return bad(who, "accel_levels must be odd and in [3, 21]");
  if (!nonNegative(w_time)) return bad(who, "w_time must be finite and >= 0");
  if (!nonNegative(lambda_heu)) return bad(who, "lambda_heu must be finite and >= 0");
  if (!nonNegative(tie_breaker)) return bad(who, "tie_breaker must be finite and >= 0");
  if (!nonNegative(shot_distance)) return bad(who, "shot_distance must be finite and >= 0");
  if (limit_norm != LimitNorm::kEuclidean && limit_norm != LimitNorm::kPerAxis)
    return bad(who, "limit_norm is not a LimitNorm");
  if (primitive_samples < 0 || primitive_samples > 1000)
    return bad(who, "primitive_samples must be in [0, 1000] (0: dense, half a voxel apart)");
  return ok();
}

Check KinoJssParams::validate() const {
  constexpr const char* who = "KinoJssParams";
  if (!positive(tau)) return bad(who, "tau must be finite and > 0");
  if (!nonNegative(w_time)) return bad(who, "w_time must be finite and >= 0");
  if (!nonNegative(lambda_heu)) return bad(who, "lambda_heu must be finite and >= 0");
  if (!nonNegative(tie_breaker)) return bad(who, "tie_breaker must be finite and >= 0");
  if (!positive(cruise_speed_fraction) || cruise_speed_fraction > 1.0)
    return bad(who, "cruise_speed_fraction must be in (0, 1]");
  if (!positive(pyramid_half_angle) || pyramid_half_angle > 0.25 * kPi + 1e-12)
    return bad(who, "pyramid_half_angle must be in (0, pi/4]");
  if (!positive(approach_deceleration)) return bad(who, "approach_deceleration must be finite and > 0");
  if (!nonNegative(disturbance_noise_sigma)) return bad(who, "disturbance_noise_sigma must be finite and >= 0");
  if (!positive(occupied_check_radius)) return bad(who, "occupied_check_radius must be finite and > 0");
  if (!positive(neighbor_distance)) return bad(who, "neighbor_distance must be finite and > 0");
  if (max_jump_depth < 0 || max_jump_depth > 1000) return bad(who, "max_jump_depth must be in [0, 1000]");
  if (!positive(max_jump_length)) return bad(who, "max_jump_length must be finite and > 0");
  if (!nonNegative(shot_radius)) return bad(who, "shot_radius must be finite and >= 0");
  if (!nonNegative(resolution)) return bad(who, "resolution must be finite and >= 0");
  if (guide_after_expansions < 0) return bad(who, "guide_after_expansions must be >= 0");
  if (guide_cell_voxels < 0 || guide_cell_voxels > 4) return bad(who, "guide_cell_voxels must be in [0, 4]");
  if (!std::isfinite(guide_stretch) || guide_stretch < 1.0) return bad(who, "guide_stretch must be finite and >= 1");
  if (!nonNegative(guide_margin)) return bad(who, "guide_margin must be finite and >= 0");
  if (guide_max_cells < 1 || guide_max_cells > (std::size_t{1} << 31))
    return bad(who, "guide_max_cells must be in [1, 2^31]");
  if (noise_cache_draws > (std::size_t{1} << 24)) return bad(who, "noise_cache_draws must be in [0, 2^24]");
  return ok();
}

Check SearchParams::validate() const {
  constexpr const char* who = "SearchParams";
  if (!positive(v_max)) return bad(who, "v_max must be finite and > 0");
  if (!positive(a_max)) return bad(who, "a_max must be finite and > 0");
  if (std::isnan(time_budget)) return bad(who, "time_budget must not be NaN");
  if (!positive(resolution)) return bad(who, "resolution must be finite and > 0");
  if (max_nodes < 2 || max_nodes > (std::size_t{1} << 31)) return bad(who, "max_nodes must be in [2, 2^31]");
  if (!nonNegative(overspeed_decay) || overspeed_decay > 1.0) return bad(who, "overspeed_decay must be in [0, 1]");
  if (Check c = kino_rs.validate(); !c) return c;
  if (Check c = kino_jss.validate(); !c) return c;
  if (kino_jss.approach_deceleration > a_max)
    return bad(who, "kino_jss.approach_deceleration must not exceed a_max");
  return ok();
}

}  // namespace kinojgm
