#pragma once
/// @file
/// runFlight: the closed-loop simulation of one flight of the Pipeline through an
/// unknown random forest in wind, with the ground truth checking every step.
///
/// The loop, at the IMU period (5 ms; the plant integrates at 1 kHz inside):
/// sim/Plant (drag, motor lag) under sim/Wind (nominal n_f plus the paper's bounded
/// Gaussian noise) -> sim/Imu at 200 Hz and sim/Odometry at 50 Hz into the Pipeline's
/// estimator; the depth camera (world/DepthSensor, at the pose of the vehicle) every
/// scan_period into its maps; Pipeline::step() every control_period; the thrusts it
/// returns are held until the next step. Ground truth (FCL) after every plant step:
/// collisions at the vehicle radius, minimum clearance. Ends on the goal reached
/// (within goal_tolerance), the time limit, or a pipeline fault.
///
/// GP-MPC (ControllerKind::kGpMpc) first flies an identification lemniscate in still air
/// with the nominal NMPC (20 s) and fits the ResidualModel on its transitions; the
/// forest flight then uses it (in the MPC and in the estimator's dynamics).
///
/// Determinism: the scenario's seeds fix the forest, the wind, the IMU and odometry
/// noise; with the default work-bounded searches a flight is a function of the
/// scenario and the options on one machine (runFlight twice gives identical logs, see
/// pipeline_test). Across machines see pipeline.hpp (libm variants).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/io/flight_record.hpp"
#include "kinojgm/pipeline/pipeline_options.hpp"
#include "kinojgm/sim/imu.hpp"
#include "kinojgm/sim/odometry.hpp"
#include "kinojgm/sim/plant.hpp"
#include "kinojgm/sim/wind.hpp"
#include "kinojgm/world/forest.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// One flight's world and vehicle.
struct FlightScenario {
  ForestParams forest{};  ///< The ground truth (its clear_zones get start and goal added).
  Vec3 start{-17.0, -17.0, 1.5};
  Vec3 goal{17.0, 17.0, 1.5};
  WindParams wind{};
  PlantParams plant{};
  ImuParams imu{};
  OdometryParams odometry{};
  double imu_period{0.005};       ///< [s], divides PipelineOptions::control_period.
  double odometry_period{0.02};   ///< [s], a multiple of imu_period.
  double time_limit{60.0};        ///< The design's flight success limit [s].
  double goal_tolerance{0.5};     ///< [m].
  /// The pipeline tracks from the simulator's true state instead of the estimator's
  /// (the disturbance still comes from the configured source).
  bool true_state{false};
  /// Record the flight for the 3-D viewer (FlightResult::record: samples, every
  /// replan's whole / committed / safe routes and corridor, a map snapshot per replan).
  bool record{false};
  /// Called with a short progress line (sim time, distance to goal) about once per
  /// simulated second when not null.
  void (*progress)(double t, double distance_to_goal, void* user){nullptr};
  void* progress_user{nullptr};

  /// A demo-style scenario: `obstacles` trunks, every seed (forest, wind, IMU,
  /// odometry) from `seed`, nominal wind `wind_acc` [m/s^2].
  static FlightScenario forestScenario(int obstacles, std::uint64_t seed, const Vec3& wind_acc);
};

/// Time statistics of one stage [s].
struct StageTimes {
  double mean{0.0}, p50{0.0}, p99{0.0}, max{0.0};
  int count{0};
};

/// One log row, every control period.
struct FlightLogSample {
  double t{0.0};
  Vec3 p{Vec3::Zero()};          ///< True position [m].
  Vec3 v{Vec3::Zero()};          ///< True velocity [m/s].
  Quat q{Quat::Identity()};      ///< True attitude q_W_B.
  Vec3 p_ref{Vec3::Zero()};      ///< Reference of the current stage [m].
  Vec3 e_f_true{Vec3::Zero()};   ///< What the model (with the residual) does not explain [m/s^2].
  Vec3 e_f_est{Vec3::Zero()};    ///< The pipeline's estimate [m/s^2].
  double clearance{0.0};         ///< Ground-truth distance to the nearest obstacle [m].
  int corridor_faces{0};         ///< Polytopes in the current corridor (0: none).
  Status planner{Status::kOk};   ///< Status of the replan in this step (kOk when none ran).
  bool replanned{false};
  double step_time{0.0};         ///< Pipeline::step wall time [s].
  double step_cpu{0.0};          ///< Pipeline::step CPU time of the control thread [s].
};

/// The outcome of one flight.
struct FlightResult {
  bool success{false};           ///< Goal reached, no collision, within the limit.
  std::string reason;            ///< "goal reached", "collision", "time limit", or the fault.
  double flight_time{0.0};       ///< [s].
  int collision_steps{0};        ///< Plant steps in collision (vehicle radius).
  double min_clearance{0.0};     ///< Smallest ground-truth clearance [m].
  double path_length{0.0};       ///< [m].
  double mean_speed{0.0};        ///< Straight-line start-goal distance / flight time [m/s] (0 unless reached).
  double error_mean{0.0}, error_rmse{0.0}, error_max{0.0};  ///< |p - p_ref| [m].
  double e_f_rmse{0.0};          ///< |e_f_est - e_f_true| RMS [m/s^2].
  double gp_fit_s{0.0};          ///< Identification fit time [s] (GP-MPC).
  int replans{0}, failed_replans{0}, emergency_brakes{0}, escapes{0}, safe_fallbacks{0};
  int contract_violations{0}, corridor_failures{0}, mpc_failures{0}, estimator_rejections{0};
  int rescues{0};                ///< Routes planned on the rescue map from inside the main margin.
  std::map<std::string, int> replan_failures;  ///< By status name.
  /// Wall times of the pipeline's stages: `map` the insertion of each batch of scans (the
  /// simulated camera's rendering is not in it), `planner` and `corridor` per replan
  /// (in whichever thread ran them); `step` is the whole Pipeline::step() (with the scans
  /// inserted since the last one), `step_cpu` the same in the control thread's CPU time
  /// (with `replan_thread`, the map and the replans run on the worker and are not in it).
  StageTimes map, planner, corridor, mpc, step, step_cpu;
  std::vector<FlightLogSample> log;
  std::vector<Vec3> path;        ///< True positions, every control period.
  FlightRecord record;           ///< Filled when FlightScenario::record (io/flight_json.hpp, io/flight_html.hpp).

  /// The log as CSV (one header row, one row per sample). kIoError naming the path.
  Check writeCsv(const std::string& path) const;
  /// The scalar results as one JSON object (no log).
  std::string summaryJson() const;
};

/// Flies `scenario` with `options`. kInvalidArgument for invalid options or scenario
/// (naming the field), kInfeasible when the forest cannot be generated, kNotConverged
/// when the GP fit fails; a flight that ends in a collision or the time limit is a
/// successful call with FlightResult::success false.
Result<FlightResult> runFlight(const FlightScenario& scenario, const PipelineOptions& options);

}  // namespace kinojgm
