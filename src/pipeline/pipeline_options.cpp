#include "kinojgm/pipeline/pipeline_options.hpp"

#include <string>

namespace kinojgm {

namespace {

Check nested(const char* what, const Check& c) {
  if (c) return ok();
  return Error(Status::kInvalidArgument, std::string("PipelineOptions.") + what + ": " + c.message());
}

}  // namespace

Check PipelineOptions::validate() const {
  auto bad = [](const std::string& what) { return Error(Status::kInvalidArgument, "PipelineOptions." + what); };
  auto pos = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (!pos(control_period)) return bad("control_period must be > 0");
  if (!pos(scan_period) || scan_period < control_period) return bad("scan_period must be >= control_period");
  if (!pos(vehicle_radius)) return bad("vehicle_radius must be > 0");
  if (!pos(rescue_inflation) || rescue_inflation <= vehicle_radius || rescue_inflation > map.inflation)
    return bad("rescue_inflation must be in (vehicle_radius, map.inflation]");
  if (!std::isfinite(band_min) || !std::isfinite(band_max) || !(band_min < band_max))
    return bad("band_min must be < band_max");
  if (!pos(imu_filter_time_constant)) return bad("imu_filter_time_constant must be > 0");
  if (!pos(yaw_rate)) return bad("yaw_rate must be > 0");
  if (map.inflation < vehicle_radius) return bad("map.inflation must be >= vehicle_radius");
  if (std::abs(mpc.dt - control_period) > 1e-12) return bad("mpc.dt must equal control_period");
  if (replan_thread && !(local.latency >= control_period))
    return bad("replan_thread needs local.latency >= control_period (the time the worker has)");
  if (const Check c = nested("map", map.validate()); !c) return c;
  if (const Check c = nested("search", search.validate()); !c) return c;
  if (const Check c = nested("local", local.validate()); !c) return c;
  if (const Check c = nested("corridor", corridor.validate()); !c) return c;
  if (const Check c = nested("mpc", mpc.validate()); !c) return c;
  if (const Check c = nested("residual", residual.validate()); !c) return c;
  if (const Check c = nested("estimator", estimator.validate()); !c) return c;
  if (const Check c = nested("escape", escape.validate()); !c) return c;
  // DepthSensorParams' own rules (a pinhole field of view below 180 deg, a unit mounting
  // quaternion, ...): the DepthSensor the pipeline builds from them throws otherwise.
  if (const Check c = nested("camera", camera.validate()); !c) return c;
  return ok();
}

PipelineOptions kinojgmPreset() { return PipelineOptions{}; }

PipelineOptions wu2021Preset() {
  PipelineOptions o;
  o.planner = PlannerKind::kKinoRs;
  // Wu et al.'s kinodynamic search propagates its inputs under the estimated external
  // force (commanded grid, kinematic u + e_f); Fast-Planner's (Zhou's row) does not.
  o.search.kino_rs.disturbance_aware = true;
  o.controller = ControllerKind::kNmpc;
  o.disturbance_aware_planning = true;
  o.disturbance_aware_control = true;
  o.use_corridors = false;
  return o;
}

PipelineOptions zhouGpMpcPreset() {
  PipelineOptions o;
  o.planner = PlannerKind::kKinoRs;
  o.controller = ControllerKind::kGpMpc;
  o.disturbance_aware_planning = false;
  o.disturbance_aware_control = false;
  o.use_corridors = false;
  return o;
}

const char* toString(PlannerKind k) { return k == PlannerKind::kKinoJss ? "kino_jss" : "kino_rs"; }
const char* toString(ControllerKind k) { return k == ControllerKind::kGpMpc ? "gp_mpc" : "nmpc"; }
const char* toString(DisturbanceSource k) { return k == DisturbanceSource::kEstimator ? "estimator" : "imu_filter"; }

}  // namespace kinojgm
