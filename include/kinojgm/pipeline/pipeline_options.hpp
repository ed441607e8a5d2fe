#pragma once
/// @file
/// PipelineOptions: every option of the KinoJGM pipeline (map, planner, local planner,
/// corridors, controller, estimator, camera, recovery) in one plain struct, with the
/// three presets of the paper's Table II. YAML load / save: pipeline/pipeline_yaml.hpp.

#include <cmath>
#include <string>

#include "kinojgm/core/result.hpp"
#include "kinojgm/corridor/corridor_options.hpp"
#include "kinojgm/estimation/external_force_estimator_options.hpp"
#include "kinojgm/gp/residual_model.hpp"
#include "kinojgm/local/escape.hpp"
#include "kinojgm/local/local_planner_options.hpp"
#include "kinojgm/map/voxel_map_params.hpp"
#include "kinojgm/mpc/mpc_options.hpp"
#include "kinojgm/search/search_params.hpp"
#include "kinojgm/world/depth_sensor.hpp"

namespace kinojgm {

/// The route searcher the local planner runs.
enum class PlannerKind {
  kKinoJss,  ///< Kino-JSS (KinoJGM's searcher).
  kKinoRs,   ///< Kino-RS, Fast-Planner's kinodynamic A* (the baselines').
};

/// The tracking controller.
enum class ControllerKind {
  kGpMpc,  ///< Mpc<ResidualModel>: the nominal model plus the learnt residual (GP-MPC).
  kNmpc,   ///< Mpc<NoResidual>: the nominal model (NMPC).
};

/// Where the disturbance estimate e_f comes from.
enum class DisturbanceSource {
  kEstimator,  ///< ExternalForceEstimator (IMU + odometry EKF, the paper's VID-Fusion role).
  kImuFilter,  ///< A first-order low-pass of the IMU residual (the demo's former estimate).
};

/// Every option of the pipeline. Defaults: the KinoJGM preset on the demo's vehicle
/// (0.25 m radius, 20 x 20 x 5 m window at 0.1 m, 80 x 60 depth camera at 10 Hz,
/// control at 20 Hz).
struct PipelineOptions {
  // ---- composition ----
  PlannerKind planner{PlannerKind::kKinoJss};
  ControllerKind controller{ControllerKind::kGpMpc};
  DisturbanceSource disturbance{DisturbanceSource::kEstimator};
  /// e_f goes to the route search (the paper's disturbance-aware Kino-JSS); false
  /// plans as if there were no disturbance (the "Zhou + GP-MPC" baseline).
  bool disturbance_aware_planning{true};
  /// e_f goes to the MPC as a known external force.
  bool disturbance_aware_control{true};
  /// The MPC is constrained to the committed route's corridor polytopes.
  bool use_corridors{true};
  /// Run each replan (local planner and corridor) on a worker thread while the control
  /// steps go on. A replan started at t always takes effect at the first step at or after
  /// t + local.latency (the planner plans from where the committed route will be then),
  /// threaded or not, so the flight is the same bit for bit either way; the thread only
  /// takes the replan's time out of the control step. Needs local.latency >=
  /// control_period. Off: the replan runs inside the step that starts it.
  bool replan_thread{false};

  // ---- rates and vehicle ----
  double control_period{0.05};  ///< MPC period [s] (the paper's T_s), > 0.
  double scan_period{0.1};      ///< Depth camera period [s], >= control_period.
  double vehicle_radius{0.25};  ///< [m], > 0.
  /// Inflation of the second map, where an escape from inside the main margin looks
  /// for free space [m], in (vehicle_radius, map.inflation]. That map holds the main
  /// map's occupancy, copied when a rescue or an escape reads it. 0.35: at 0.3 a rescue
  /// route may skim a trunk at 0.3 m of voxel-centre distance, 5 cm over the radius,
  /// less than the 0.1 m voxels' quantisation plus the tracking error in wind (held-out
  /// seed 59 [0,2,0]: a rescue, then an escape, to a true clearance of 0.248 m;
  /// docs/BENCHMARKS.md, "The rescue inflation").
  double rescue_inflation{0.35};
  /// Altitude band every route stays in [m] (local/altitude_band.hpp), band_min < band_max.
  double band_min{1.0};
  double band_max{2.4};
  /// Time constant of the kImuFilter estimate [s], > 0.
  double imu_filter_time_constant{0.2};
  /// Yaw rate the camera turns towards the route with [rad/s], > 0.
  double yaw_rate{1.5};

  // ---- modules ----
  VoxelMapParams map{[] {
    VoxelMapParams p;
    p.inflation = 0.45;  // radius plus the MPC's tracking error
    return p;
  }()};
  SearchParams search{[] {
    SearchParams p;
    p.time_budget = 0.0;  // bounded by work: the same flight under any load
    p.max_nodes = 20000;
    p.a_max = 4.25;  // the paper's 2 m/s^2 of manoeuvre on top of cancelling a 2.24 m/s^2 wind
    // Kino-JSS's heuristic unweighted (KinoJssParams' default 5 is Fast-Planner's, for
    // search speed): routes nearer the least cost, so faster flights and fewer
    // time-outs in the closed loop (docs/BENCHMARKS.md, "The heuristic weight").
    p.kino_jss.lambda_heu = 1.0;
    return p;
  }()};
  LocalPlannerOptions local{};
  CorridorOptions corridor{};
  MpcOptions mpc{[] {
    MpcOptions m;
    // Attitude bounds for every preset: without them a corridor face the plan is
    // about to cross is kept by flipping the vehicle past 80 deg, and it falls
    // (docs/BENCHMARKS.md, "the sinking"). 0.6 rad = 34 deg (47 deg on a diagonal)
    // leaves room above the 23 deg of a_max = 4.25 m/s^2.
    m.max_tilt = 0.6;
    m.max_tilt_rate = 3.0;
    return m;
  }()};
  ResidualModelOptions residual{[] {
    ResidualModelOptions r;
    r.hyper_samples = 150;
    return r;
  }()};
  ExternalForceEstimatorOptions estimator{};
  DepthSensorParams camera{[] {
    DepthSensorParams c;
    c.width = 80;
    c.height = 60;
    return c;
  }()};
  EscapeOptions escape{[] {
    EscapeOptions e;
    e.a_max = 4.25;
    e.floor_z = 0.0;  // the ground of the world frame
    return e;
  }()};

  /// kInvalidArgument naming the first invalid field, with the module's own message
  /// for nested options.
  Check validate() const;
};

/// The presets of the paper's Table II.
/// KinoJGM: Kino-JSS with e_f, the local planner, corridors, GP-MPC.
PipelineOptions kinojgmPreset();
/// Wu et al. 2021: Kino-RS + NMPC, both with e_f: the search propagates its commanded
/// inputs under e_f (KinoRsParams::disturbance_aware), the NMPC is given e_f.
PipelineOptions wu2021Preset();
/// Zhou et al. + GP-MPC: Kino-RS + GP-MPC, neither given e_f (no disturbance awareness).
PipelineOptions zhouGpMpcPreset();

/// Stable names ("kino_jss", "kino_rs"; "gp_mpc", "nmpc"; "estimator", "imu_filter").
const char* toString(PlannerKind k);
const char* toString(ControllerKind k);
const char* toString(DisturbanceSource k);

}  // namespace kinojgm
