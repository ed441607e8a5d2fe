// Python bindings: the closed loop. FlightScenario (with WindParams, PlantParams,
// ImuParams, OdometryParams), PipelineOptions (the Table II presets, YAML load / save),
// run_flight and FlightResult (scalar metrics as attributes, the log as numpy arrays).
#include "common.hpp"

#include <array>
#include <exception>

#include "kinojgm/pipeline/pipeline_options.hpp"
#include "kinojgm/pipeline/pipeline_yaml.hpp"
#include "kinojgm/sim/flight_runner.hpp"

namespace kinojgm {
namespace python {

using namespace py::literals;

namespace {

/// The enumerator of `all` whose toString() is `name`, or InvalidArgument naming the field.
template <class E, std::size_t N>
E enumFromName(const std::array<E, N>& all, const std::string& name, const char* field) {
  std::string names;
  for (E e : all) {
    if (name == toString(e)) return e;
    names += (names.empty() ? "" : ", ") + std::string(toString(e));
  }
  raise(Status::kInvalidArgument,
        std::string("PipelineOptions.") + field + ": unknown value '" + name + "' (expected one of: " + names + ")");
}

constexpr std::array<PlannerKind, 2> kPlanners{PlannerKind::kKinoJss, PlannerKind::kKinoRs};
constexpr std::array<ControllerKind, 2> kControllers{ControllerKind::kGpMpc, ControllerKind::kNmpc};
constexpr std::array<DisturbanceSource, 2> kSources{DisturbanceSource::kEstimator, DisturbanceSource::kImuFilter};

PipelineOptions presetByName(const std::string& name) {
  if (name == "kinojgm") return kinojgmPreset();
  if (name == "wu2021") return wu2021Preset();
  if (name == "zhou_gpmpc") return zhouGpMpcPreset();
  raise(Status::kInvalidArgument,
        "PipelineOptions.preset: unknown preset '" + name + "' (expected one of: kinojgm, wu2021, zhou_gpmpc)");
}

py::dict toDict(const StageTimes& s) {
  return py::dict("mean"_a = s.mean, "p50"_a = s.p50, "p99"_a = s.p99, "max"_a = s.max, "count"_a = s.count);
}

/// Raises InvalidArgument naming the scenario field unless c is ok.
void checkField(const Check& c, const char* field) {
  if (!c) raise(c.status(), std::string("FlightScenario.") + field + ": " + c.message());
}

/// The log, one array per FlightLogSample field (rows: samples).
py::dict logArrays(const std::vector<FlightLogSample>& log) {
  const auto n = static_cast<py::ssize_t>(log.size());
  py::array_t<double> t(n), clearance(n), step_time(n), step_cpu(n);
  py::array_t<double> p({n, py::ssize_t{3}}), v({n, py::ssize_t{3}}), p_ref({n, py::ssize_t{3}}),
      e_true({n, py::ssize_t{3}}), e_est({n, py::ssize_t{3}}), q({n, py::ssize_t{4}});
  py::array_t<int> faces(n);
  py::array_t<bool> replanned(n);
  py::list planner;
  auto rt = t.mutable_unchecked<1>(), rc = clearance.mutable_unchecked<1>(), rs = step_time.mutable_unchecked<1>(),
       rsc = step_cpu.mutable_unchecked<1>();
  auto rp = p.mutable_unchecked<2>(), rv = v.mutable_unchecked<2>(), rr = p_ref.mutable_unchecked<2>(),
       rtr = e_true.mutable_unchecked<2>(), res = e_est.mutable_unchecked<2>(), rq = q.mutable_unchecked<2>();
  auto rf = faces.mutable_unchecked<1>();
  auto rpl = replanned.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const FlightLogSample& s = log[static_cast<std::size_t>(i)];
    rt(i) = s.t;
    rc(i) = s.clearance;
    rs(i) = s.step_time;
    rsc(i) = s.step_cpu;
    rf(i) = s.corridor_faces;
    rpl(i) = s.replanned;
    for (py::ssize_t k = 0; k < 3; ++k) {
      rp(i, k) = s.p(k);
      rv(i, k) = s.v(k);
      rr(i, k) = s.p_ref(k);
      rtr(i, k) = s.e_f_true(k);
      res(i, k) = s.e_f_est(k);
    }
    rq(i, 0) = s.q.w();
    rq(i, 1) = s.q.x();
    rq(i, 2) = s.q.y();
    rq(i, 3) = s.q.z();
    planner.append(py::str(std::string(toString(s.planner))));
  }
  return py::dict("t"_a = t, "p"_a = p, "v"_a = v, "q"_a = q, "p_ref"_a = p_ref, "e_f_true"_a = e_true,
                  "e_f_est"_a = e_est, "clearance"_a = clearance, "corridor_faces"_a = faces,
                  "planner_status"_a = py::module_::import("numpy").attr("array")(planner), "replanned"_a = replanned,
                  "step_time"_a = step_time, "step_cpu"_a = step_cpu);
}

/// A Python progress callable behind FlightScenario::progress: called with the GIL
/// taken; the first exception it raises is kept (the flight cannot be stopped from
/// the callback) and raised after the flight.
struct ProgressRelay {
  py::handle fn;
  std::exception_ptr error;
  static void call(double t, double distance_to_goal, void* user) {
    auto* relay = static_cast<ProgressRelay*>(user);
    if (relay->error) return;
    py::gil_scoped_acquire gil;
    try {
      relay->fn(t, distance_to_goal);
    } catch (...) {
      relay->error = std::current_exception();
    }
  }
};

FlightResult fly(const FlightScenario& scenario_in, const PipelineOptions& options_in, const py::object& progress) {
  // runFlight validates the options and the scenario's own fields; the simulator's
  // parameter structs are checked here so that they raise InvalidArgument rather
  // than the constructors' std::invalid_argument.
  checkField(scenario_in.wind.validate(), "wind");
  checkField(scenario_in.plant.validate(), "plant");
  checkField(scenario_in.imu.validate(), "imu");
  checkField(scenario_in.odometry.validate(), "odometry");
  // Copies: another Python thread may change the originals while the GIL is released.
  FlightScenario scenario = scenario_in;
  ProgressRelay relay{progress, nullptr};
  const bool with_progress = !progress.is_none();
  if (with_progress && !PyCallable_Check(progress.ptr())) throw py::type_error("run_flight: progress must be callable");
  scenario.progress = with_progress ? &ProgressRelay::call : nullptr;
  scenario.progress_user = with_progress ? &relay : nullptr;
  const PipelineOptions options = options_in;
  Result<FlightResult> r = Error(Status::kInvalidArgument, "not run");
  {
    py::gil_scoped_release release;
    r = runFlight(scenario, options);
  }
  if (relay.error) std::rethrow_exception(relay.error);
  return value(std::move(r));
}

}  // namespace

void bindFlight(py::module_& m) {
  py::class_<WindParams>(m, "WindParams",
                         "The wind (sim/wind.hpp): nominal n_f plus the paper's bounded Gaussian noise, held for "
                         "resample_period, and an optional slow gust; all as accelerations in the world frame.")
      .def(py::init<>())
      .def_readwrite("nominal_acc", &WindParams::nominal_acc, "n_f as an acceleration, world frame [m/s^2].")
      .def_readwrite("noise_sigma", &WindParams::noise_sigma, "Per-axis std of the Gaussian noise [m/s^2].")
      .def_readwrite("noise_bound", &WindParams::noise_bound, "The noise vector is scaled back to this norm [m/s^2].")
      .def_readwrite("resample_period", &WindParams::resample_period, "The noise is held for this long [s].")
      .def_readwrite("gust_amplitude", &WindParams::gust_amplitude,
                     "Peak of the slow gust per axis [m/s^2]; 0 disables.")
      .def_readwrite("gust_period", &WindParams::gust_period, "Period of the slowest gust component [s].")
      .def_readwrite("seed", &WindParams::seed, "Same seed, same wind history.")
      .def(
          "validate", [](const WindParams& w) { check(w.validate()); },
          "Raises kinojgm.InvalidArgument for non-finite fields, negative noise or gust, or non-positive periods.");

  py::class_<PlantParams>(m, "PlantParams", "The simulated vehicle (sim/plant.hpp): the model plus drag and motor lag.")
      .def(py::init<>())
      .def_readwrite("quad", &PlantParams::quad, "Mass, inertia, allocation, thrust limits (QuadrotorParams).")
      .def_readwrite("linear_drag", &PlantParams::linear_drag, "Linear rotor drag a_B = -D v_B [1/s].")
      .def_readwrite("quadratic_drag", &PlantParams::quadratic_drag,
                     "Quadratic body drag a_B = -K (v_B .* |v_B|) [1/m].")
      .def_readwrite("motor_time_constant", &PlantParams::motor_time_constant,
                     "First-order motor lag [s]; 0: thrust follows the command instantly.")
      .def_readwrite("integration_dt", &PlantParams::integration_dt, "Largest RK4 substep [s], in (0, 0.01].")
      .def(
          "validate", [](const PlantParams& p) { check(p.validate()); }, "Raises kinojgm.InvalidArgument if invalid.");

  py::class_<ImuParams>(m, "ImuParams", "The simulated IMU (sim/imu.hpp): white noise and bias random walks.")
      .def(py::init<>())
      .def_readwrite("accel_noise_sigma", &ImuParams::accel_noise_sigma, "White noise std per sample [m/s^2].")
      .def_readwrite("gyro_noise_sigma", &ImuParams::gyro_noise_sigma, "White noise std per sample [rad/s].")
      .def_readwrite("accel_bias_walk", &ImuParams::accel_bias_walk, "Bias random walk [m/s^2 / sqrt(s)].")
      .def_readwrite("gyro_bias_walk", &ImuParams::gyro_bias_walk, "Bias random walk [rad/s / sqrt(s)].")
      .def_readwrite("accel_bias_init", &ImuParams::accel_bias_init, "Initial accelerometer bias [m/s^2].")
      .def_readwrite("gyro_bias_init", &ImuParams::gyro_bias_init, "Initial gyroscope bias [rad/s].")
      .def_readwrite("seed", &ImuParams::seed)
      .def(
          "validate", [](const ImuParams& p) { check(p.validate()); }, "Raises kinojgm.InvalidArgument if invalid.");

  py::class_<OdometryParams>(m, "OdometryParams", "The simulated odometry (sim/odometry.hpp): noise and drift.")
      .def(py::init<>())
      .def_readwrite("position_sigma", &OdometryParams::position_sigma,
                     "White noise std of the position, per axis [m].")
      .def_readwrite("attitude_sigma", &OdometryParams::attitude_sigma,
                     "White noise std of the attitude, per body axis [rad].")
      .def_readwrite("velocity_sigma", &OdometryParams::velocity_sigma,
                     "White noise std of the velocity, per axis [m/s].")
      .def_readwrite("position_drift_walk", &OdometryParams::position_drift_walk,
                     "Position drift random walk [m / sqrt(s)]; 0: none.")
      .def_readwrite("yaw_drift_walk", &OdometryParams::yaw_drift_walk,
                     "Yaw drift random walk [rad / sqrt(s)]; 0: none.")
      .def_readwrite("with_attitude", &OdometryParams::with_attitude, "Whether fixes carry the attitude.")
      .def_readwrite("with_velocity", &OdometryParams::with_velocity, "Whether fixes carry the velocity.")
      .def_readwrite("seed", &OdometryParams::seed, "Same seed, same noise and drift.")
      .def(
          "validate", [](const OdometryParams& p) { check(p.validate()); },
          "Raises kinojgm.InvalidArgument if invalid.");

  py::class_<FlightScenario>(m, "FlightScenario",
                             "One flight's world and vehicle (sim/flight_runner.hpp): the ground-truth forest, start "
                             "and goal, wind, plant, IMU and odometry, and the time limit. Defaults: the demo's "
                             "40 x 40 m forest from (-17, -17, 1.5) to (17, 17, 1.5) m in still air, 60 s.")
      .def(py::init<>())
      .def_static("forest_scenario", &FlightScenario::forestScenario, "obstacles"_a, "seed"_a,
                  "wind_acc"_a = Vec3::Zero().eval(),
                  "A demo-style scenario: `obstacles` trunks, every seed (forest, wind, IMU, odometry) from `seed`, "
                  "nominal wind `wind_acc` [m/s^2].")
      .def_readwrite("forest", &FlightScenario::forest, "The ground truth (its clear_zones get start and goal added).")
      .def_readwrite("start", &FlightScenario::start, "[m]")
      .def_readwrite("goal", &FlightScenario::goal, "[m]")
      .def_readwrite("wind", &FlightScenario::wind, "WindParams.")
      .def_readwrite("plant", &FlightScenario::plant, "PlantParams.")
      .def_readwrite("imu", &FlightScenario::imu, "ImuParams.")
      .def_readwrite("odometry", &FlightScenario::odometry, "OdometryParams.")
      .def_readwrite("imu_period", &FlightScenario::imu_period, "[s], divides PipelineOptions.control_period.")
      .def_readwrite("odometry_period", &FlightScenario::odometry_period, "[s], a multiple of imu_period.")
      .def_readwrite("time_limit", &FlightScenario::time_limit, "The flight success limit [s].")
      .def_readwrite("goal_tolerance", &FlightScenario::goal_tolerance, "[m]")
      .def_readwrite("true_state", &FlightScenario::true_state,
                     "Track from the simulator's true state instead of the estimator's (the disturbance still comes "
                     "from the configured source).");

  py::class_<PipelineOptions>(m, "PipelineOptions",
                              "Every option of the pipeline (pipeline/pipeline_options.hpp). Defaults: the KinoJGM "
                              "preset. The nested options not exposed as attributes (local, corridor, estimator, "
                              "escape) are set through YAML (from_yaml / load_yaml; the format of "
                              "pipeline/pipeline_yaml.hpp).")
      .def(py::init<>())
      .def_static("preset", &presetByName, "name"_a,
                  "A preset of the paper's Table II: 'kinojgm' (Kino-JSS with e_f, local planner, corridors, GP-MPC), "
                  "'wu2021' (Kino-RS + NMPC, both with e_f), 'zhou_gpmpc' (Kino-RS + GP-MPC, neither given e_f). "
                  "Raises kinojgm.InvalidArgument for another name.")
      .def_static(
          "load_yaml", [](const std::string& path) { return value(loadPipelineOptions(path)); }, "path"_a,
          "Reads options from a YAML file (keys as the C++ members; optional top-level `preset`). Raises "
          "kinojgm.IoError if it cannot be read, kinojgm.ParseError (not YAML, wrong types) or "
          "kinojgm.InvalidArgument (unknown keys or values, invalid options), with the message "
          "'<path>:<line>: <key path>: <what>'.")
      .def_static(
          "from_yaml",
          [](const std::string& text, const std::string& source) { return value(parsePipelineOptions(text, source)); },
          "text"_a, "source_name"_a = "<string>", "As load_yaml, from YAML text (`source_name` prefixes messages).")
      .def(
          "save_yaml", [](const PipelineOptions& o, const std::string& path) { check(savePipelineOptions(o, path)); },
          "path"_a,
          "Writes every option to `path` (replacing it); load_yaml reads it back equal. Raises "
          "kinojgm.IoError if the file cannot be written. Does not validate.")
      .def("to_yaml", &toYaml, "Every option as YAML text (from_yaml reads it back equal).")
      .def(
          "validate", [](const PipelineOptions& o) { check(o.validate()); },
          "Raises kinojgm.InvalidArgument naming the first invalid field.")
      .def_property(
          "planner", [](const PipelineOptions& o) { return std::string(toString(o.planner)); },
          [](PipelineOptions& o, const std::string& s) { o.planner = enumFromName(kPlanners, s, "planner"); },
          "The route searcher: 'kino_jss' or 'kino_rs'.")
      .def_property(
          "controller", [](const PipelineOptions& o) { return std::string(toString(o.controller)); },
          [](PipelineOptions& o, const std::string& s) { o.controller = enumFromName(kControllers, s, "controller"); },
          "The tracking controller: 'gp_mpc' (with the residual model, identified before the flight) or 'nmpc'.")
      .def_property(
          "disturbance", [](const PipelineOptions& o) { return std::string(toString(o.disturbance)); },
          [](PipelineOptions& o, const std::string& s) { o.disturbance = enumFromName(kSources, s, "disturbance"); },
          "Where e_f comes from: 'estimator' (IMU + odometry EKF) or 'imu_filter' (a low-pass of the IMU residual).")
      .def_readwrite("disturbance_aware_planning", &PipelineOptions::disturbance_aware_planning,
                     "e_f goes to the route search.")
      .def_readwrite("disturbance_aware_control", &PipelineOptions::disturbance_aware_control,
                     "e_f goes to the MPC as a known external force.")
      .def_readwrite("use_corridors", &PipelineOptions::use_corridors,
                     "The MPC is constrained to the committed route's corridor polytopes.")
      .def_readwrite("replan_thread", &PipelineOptions::replan_thread,
                     "Planning cycles (map insertion and replans) on a worker thread; needs "
                     "local.latency >= control_period (set it through YAML). Same flight either way.")
      .def_readwrite("control_period", &PipelineOptions::control_period, "MPC period T_s [s], > 0.")
      .def_readwrite("scan_period", &PipelineOptions::scan_period, "Depth camera period [s], >= control_period.")
      .def_readwrite("vehicle_radius", &PipelineOptions::vehicle_radius, "[m], > 0.")
      .def_readwrite("rescue_inflation", &PipelineOptions::rescue_inflation,
                     "Inflation of the rescue map [m], in (vehicle_radius, map.inflation].")
      .def_readwrite("band_min", &PipelineOptions::band_min, "Lower edge of the altitude band [m].")
      .def_readwrite("band_max", &PipelineOptions::band_max, "Upper edge of the altitude band [m].")
      .def_readwrite("imu_filter_time_constant", &PipelineOptions::imu_filter_time_constant,
                     "Time constant of the 'imu_filter' estimate [s], > 0.")
      .def_readwrite("yaw_rate", &PipelineOptions::yaw_rate,
                     "Yaw rate the camera turns towards the route with [rad/s].")
      .def_readwrite("map", &PipelineOptions::map, "VoxelMapParams of the mapping stage.")
      .def_readwrite("search", &PipelineOptions::search, "SearchParams of the route search.")
      .def_readwrite("mpc", &PipelineOptions::mpc, "MpcOptions of the controller.")
      .def_readwrite("residual", &PipelineOptions::residual, "ResidualModelOptions (GP-MPC).")
      .def_readwrite("camera", &PipelineOptions::camera, "DepthSensorParams of the depth camera.");

  py::class_<FlightResult>(m, "FlightResult", "The outcome of one flight (run_flight).")
      .def_readonly("success", &FlightResult::success, "Goal reached, no collision, within the limit.")
      .def_readonly("reason", &FlightResult::reason, "'goal reached', 'collision', 'time limit', or the fault.")
      .def_readonly("flight_time", &FlightResult::flight_time, "[s]")
      .def_readonly("collision_steps", &FlightResult::collision_steps, "Plant steps in collision (vehicle radius).")
      .def_readonly("min_clearance", &FlightResult::min_clearance, "Smallest ground-truth clearance [m].")
      .def_readonly("path_length", &FlightResult::path_length, "[m]")
      .def_readonly("mean_speed", &FlightResult::mean_speed,
                    "Straight-line start-goal distance / flight time [m/s] (0 unless reached).")
      .def_readonly("error_mean", &FlightResult::error_mean, "Mean |p - p_ref| [m].")
      .def_readonly("error_rmse", &FlightResult::error_rmse, "RMS |p - p_ref| [m].")
      .def_readonly("error_max", &FlightResult::error_max, "Largest |p - p_ref| [m].")
      .def_readonly("e_f_rmse", &FlightResult::e_f_rmse, "RMS |e_f_est - e_f_true| [m/s^2].")
      .def_readonly("gp_fit_s", &FlightResult::gp_fit_s, "Identification fit time [s] (GP-MPC).")
      .def_readonly("replans", &FlightResult::replans)
      .def_readonly("failed_replans", &FlightResult::failed_replans)
      .def_readonly("emergency_brakes", &FlightResult::emergency_brakes)
      .def_readonly("escapes", &FlightResult::escapes)
      .def_readonly("safe_fallbacks", &FlightResult::safe_fallbacks)
      .def_readonly("contract_violations", &FlightResult::contract_violations)
      .def_readonly("corridor_failures", &FlightResult::corridor_failures)
      .def_readonly("mpc_failures", &FlightResult::mpc_failures)
      .def_readonly("estimator_rejections", &FlightResult::estimator_rejections)
      .def_readonly("rescues", &FlightResult::rescues, "Routes planned on the rescue map from inside the main margin.")
      .def_readonly("replan_failures", &FlightResult::replan_failures, "Failed replans by status name (dict).")
      .def_property_readonly(
          "stage_times",
          [](const FlightResult& r) {
            return py::dict("map"_a = toDict(r.map), "planner"_a = toDict(r.planner), "corridor"_a = toDict(r.corridor),
                            "mpc"_a = toDict(r.mpc), "step"_a = toDict(r.step), "step_cpu"_a = toDict(r.step_cpu));
          },
          "Wall time per stage [s]: {stage: {mean, p50, p99, max, count}} for map, planner, "
          "corridor, mpc, step, step_cpu.")
      .def_property_readonly(
          "log", [](const FlightResult& r) { return logArrays(r.log); },
          "The log, one sample per control period, as a dict of arrays (built on each access): "
          "t (n,) [s]; p, v (n, 3) true position [m] and velocity [m/s]; q (n, 4) true attitude "
          "q_W_B (w, x, y, z); p_ref (n, 3) reference [m]; e_f_true, e_f_est (n, 3) what the "
          "model does not explain and the pipeline's estimate [m/s^2]; clearance (n,) "
          "ground-truth distance to the nearest obstacle [m]; corridor_faces (n,) polytopes in "
          "the corridor (0: none); planner_status (n,) the status name of the replan in that "
          "step ('Ok' when none ran); replanned (n,) bool; step_time (n,) Pipeline.step wall "
          "time [s]; step_cpu (n,) the same in the control thread's CPU time [s].")
      .def_property_readonly(
          "path", [](const FlightResult& r) { return toArray(r.path); },
          "True positions every control period, (n, 3) [m].")
      .def_property_readonly("num_samples", [](const FlightResult& r) { return r.log.size(); })
      .def("summary_json", &FlightResult::summaryJson, "The scalar results as one JSON object (no log).")
      .def(
          "write_csv", [](const FlightResult& r, const std::string& path) { check(r.writeCsv(path)); }, "path"_a,
          "The log as CSV. Raises kinojgm.IoError if the file cannot be written.");

  m.def("run_flight", &fly, "scenario"_a, "options"_a = PipelineOptions(), "progress"_a = py::none(),
        "Flies `scenario` with `options` in the closed-loop simulator (sim/flight_runner.hpp; IMU at 200 Hz, "
        "odometry at 50 Hz, depth camera every scan_period, Pipeline.step every control_period, ground truth after "
        "every plant step) and returns a FlightResult. The GIL is released during the flight. A flight that ends "
        "in a collision or the time limit is a result (success False), not an exception. Raises "
        "kinojgm.InvalidArgument for invalid options or scenario (naming the field), kinojgm.Infeasible when the "
        "forest cannot be generated, kinojgm.NotConverged when the GP-MPC's identification fit fails. "
        "Deterministic: the same scenario and options give the same flight on one machine. `progress`, when not "
        "None, is called as progress(t [s], distance_to_goal [m]) about once per simulated second (with the GIL); "
        "the first exception it raises is raised after the flight, which it cannot stop.");
}

}  // namespace python
}  // namespace kinojgm
