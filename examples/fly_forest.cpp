// fly_forest: the main demo. A simulated quadrotor crosses an unknown random forest in
// wind with the KinoJGM pipeline (pipeline/pipeline.hpp), flown by the library's
// closed-loop runner (sim/flight_runner.hpp):
//
//   DepthSensor -> VoxelMap (sliding window) -> LocalPlanner<KinoJss> (whole / safe /
//   committed routes, disturbance-aware) -> corridors -> Mpc<ResidualModel> (GP-MPC,
//   RTI at 20 Hz) -> Plant (drag, motor lag, wind) -> Imu + Odometry ->
//   ExternalForceEstimator (state and e_f for the next search and MPC step).
//
// GP-MPC first flies a short identification lemniscate in still air with the nominal
// NMPC and fits the ResidualModel on it. The ground truth (FCL) checks every step.
//
//   fly_forest [--obstacles N] [--seed S] [--wind X,Y,Z] [--preset kinojgm|wu2021|zhou_gpmpc]
//              [--config FILE.yaml] [--nominal] [--true-state] [--out FILE.svg] [--out-dir DIR] [--quiet]
//
// --config loads every pipeline option from a YAML file (pipeline/pipeline_yaml.hpp;
// the presets are configs/*.yaml, installed with the library); it replaces --preset.
//
// --nominal flies the nominal NMPC instead of GP-MPC (everything else as the preset);
// --true-state tracks from the simulator's state instead of the estimator's;
// --out FILE.svg writes the top view (io/flight_svg.hpp: forest and the flown path
// coloured by tracking error); --out-dir replaces it by DIR/flight.svg (the same with
// the known map, committed routes and corridors), and writes DIR/timeseries.svg (n_f
// true and estimated, position error, speed, as in the paper's Fig. 8), DIR/flight.csv (the log) and
// DIR/summary.json, DIR/flight.json (the FLIGHT.json format of io/flight_json.hpp) and
// DIR/flight.html (the 3-D viewer, io/flight_html.hpp).
// Exit status 0 when the goal is reached without any ground-truth collision, 1 on a
// collision (or an error), 2 on bad arguments, 3 when nothing collided but the goal
// was not reached in time.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/stat.h>

#include "kinojgm/kinojgm.hpp"
#include "kinojgm_cli.hpp"

namespace {

using namespace kinojgm;

struct Args {
  int obstacles{249};
  std::uint64_t seed{1};
  Vec3 wind{0.0, 2.0, 0.0};
  std::string preset{"kinojgm"};
  std::string config;
  bool nominal{false};
  bool true_state{false};
  bool quiet{false};
  std::string out{"fly_forest.svg"};
  std::string out_dir;
};

void progress(double t, double d, void* /*user*/) {
  std::fprintf(stderr, "\r  flying: t %5.1f s, %5.1f m to the goal ", t, d);
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app{"The main demo: a quadrotor crosses an unknown random forest in wind with the KinoJGM pipeline",
               "fly_forest"};
  cli::addVersion(app);
  app.add_option("--obstacles", a.obstacles, "trunks in the 40 x 40 m forest")
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  cli::addSeedOption(app, "--seed", &a.seed, "seed of the forest, wind, IMU and odometry noise");
  cli::addVec3Option(app, "--wind", &a.wind, "nominal disturbance n_f [m/s^2], world frame");
  app.add_option("--preset", a.preset, "pipeline preset")
      ->capture_default_str()
      ->check(CLI::IsMember({"kinojgm", "wu2021", "zhou_gpmpc"}));
  app.add_option("--config", a.config, "pipeline options from a YAML file (configs/*.yaml); replaces --preset")
      ->check(CLI::ExistingFile);
  app.add_flag("--nominal", a.nominal, "fly the nominal NMPC instead of GP-MPC");
  app.add_flag("--true-state", a.true_state, "track from the simulator's state instead of the estimator's");
  app.add_flag("--quiet", a.quiet, "no progress line");
  app.add_option("--out", a.out, "SVG top view")->capture_default_str();
  app.add_option("--out-dir", a.out_dir, "directory for flight.svg, flight.csv, summary.json, flight.json, flight.html");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;
  PipelineOptions options = a.preset == "wu2021"       ? wu2021Preset()
                            : a.preset == "zhou_gpmpc" ? zhouGpMpcPreset()
                                                       : kinojgmPreset();
  if (!a.config.empty()) {
    const Result<PipelineOptions> loaded = loadPipelineOptions(a.config);
    if (!loaded) {
      std::fprintf(stderr, "fly_forest: %s\n", loaded.message().c_str());
      return 2;
    }
    options = *loaded;
    a.preset = a.config;
  }
  if (a.nominal) options.controller = ControllerKind::kNmpc;
  FlightScenario scenario = FlightScenario::forestScenario(a.obstacles, a.seed, a.wind);
  scenario.true_state = a.true_state;
  scenario.record = !a.out_dir.empty();
  if (!a.quiet && isatty(STDERR_FILENO)) scenario.progress = progress;

  const Result<FlightResult> flown = runFlight(scenario, options);
  if (scenario.progress) std::fprintf(stderr, "\r%60s\r", "");
  if (!flown) {
    std::fprintf(stderr, "fly_forest: %s\n", flown.message().c_str());
    return 1;
  }
  const FlightResult& r = *flown;
  const char* mpc = options.controller == ControllerKind::kGpMpc ? "GP-MPC" : "NMPC";
  if (r.gp_fit_s > 0.0) std::printf("identification: GP fitted in %.2f s\n", r.gp_fit_s);
  std::printf("flight: %s, %d obstacles, wind [%.1f %.1f %.1f] m/s^2, preset %s, %s, %s\n", r.reason.c_str(),
              a.obstacles, a.wind.x(), a.wind.y(), a.wind.z(), a.preset.c_str(), toString(options.planner), mpc);
  std::printf("  time              %.2f s (mean speed %.2f m/s, path %.1f m)\n", r.flight_time, r.mean_speed,
              r.path_length);
  std::printf("  collisions        %d steps (vehicle radius %.2f m; min clearance to obstacles %.3f m)\n",
              r.collision_steps, options.vehicle_radius, r.min_clearance);
  std::printf("  tracking error    mean %.3f m, RMSE %.3f m, max %.3f m\n", r.error_mean, r.error_rmse, r.error_max);
  std::printf("  e_f estimate      RMSE %.3f m/s^2 against the truth\n", r.e_f_rmse);
  std::printf("  replans           %d (%d failed: the committed route was kept)\n", r.replans, r.failed_replans);
  for (const auto& [what, count] : r.replan_failures) std::printf("    failed: %-16s %d\n", what.c_str(), count);
  std::printf("  safety            %d emergency brakes, %d escapes, %d rescue routes, %d safe fallback routes, %d "
              "contract violations\n",
              r.emergency_brakes, r.escapes, r.rescues, r.safe_fallbacks, r.contract_violations);
  std::printf("  corridors         %d decompositions failed; MPC: %d steps not converged\n", r.corridor_failures,
              r.mpc_failures);
  std::printf("  step time         p50 %.2f ms, p99 %.2f ms, max %.1f ms (planner p99 %.1f ms, MPC p99 %.2f ms)\n",
              1e3 * r.step.p50, 1e3 * r.step.p99, 1e3 * r.step.max, 1e3 * r.planner.p99, 1e3 * r.mpc.p99);
  std::printf("  step CPU time     p50 %.2f ms, p99 %.2f ms, max %.1f ms (control thread; %s)\n", 1e3 * r.step_cpu.p50,
              1e3 * r.step_cpu.p99, 1e3 * r.step_cpu.max,
              options.replan_thread ? "the map and the replans run on the worker" : "scans and replans included");

  // Pictures and logs.
  auto forest = makeRandomForest([&] {
    ForestParams fp = scenario.forest;
    fp.clear_zones.push_back(scenario.start);
    fp.clear_zones.push_back(scenario.goal);
    return fp;
  }());
  char name[160];
  std::snprintf(name, sizeof name, "fly_forest %s seed %llu, %d trunks, wind %g,%g,%g", a.preset.c_str(),
                static_cast<unsigned long long>(a.seed), a.obstacles, a.wind.x(), a.wind.y(), a.wind.z());
  // The record of the flight (filled by the runner with --out-dir); without it, the
  // pictures show the world and the flown path only (from the log).
  FlightRecord record = r.record;
  record.name = name;
  if (record.samples.empty()) {
    if (forest) record.setWorld(*forest);
    record.start = scenario.start;
    record.goal = scenario.goal;
    for (const FlightLogSample& l : r.log) {
      FlightSample s;
      s.t = l.t;
      s.p = l.p;
      s.v = l.v;
      s.q = l.q;
      s.p_ref = l.p_ref;
      s.tracking_error = (l.p - l.p_ref).norm();
      record.samples.push_back(s);
    }
  }
  std::string svg_path = a.out;
  if (!a.out_dir.empty()) {
    ::mkdir(a.out_dir.c_str(), 0755);
    svg_path = a.out_dir + "/flight.svg";
    if (const Check c = r.writeCsv(a.out_dir + "/flight.csv"); !c) std::fprintf(stderr, "fly_forest: %s\n", c.message().c_str());
    if (FILE* f = std::fopen((a.out_dir + "/summary.json").c_str(), "w")) {
      std::fprintf(f, "%s\n", r.summaryJson().c_str());
      std::fclose(f);
    }
    if (const Check c = writeFlightJson(record, a.out_dir + "/flight.json"); !c)
      std::fprintf(stderr, "fly_forest: %s\n", c.message().c_str());
    if (flightViewerAvailable()) {
      if (const Check c = writeFlightHtml(record, a.out_dir + "/flight.html"); c)
        std::printf("  3-D viewer        %s/flight.html (open it in a browser)\n", a.out_dir.c_str());
      else
        std::fprintf(stderr, "fly_forest: %s\n", c.message().c_str());
    }
    FlightTimeSeriesOptions ts;
    ts.title = name;
    const std::string ts_path = a.out_dir + "/timeseries.svg";
    if (const Check c = writeFlightTimeSeriesSvg(r.log, ts_path, ts); c)
      std::printf("  time series       %s\n", ts_path.c_str());
    else
      std::fprintf(stderr, "fly_forest: %s\n", c.message().c_str());
  }
  if (const Check c = writeFlightTopViewSvg(record, svg_path); c)
    std::printf("  top view          %s\n", svg_path.c_str());
  else
    std::fprintf(stderr, "fly_forest: %s\n", c.message().c_str());
  if (!a.out_dir.empty()) std::printf("  log               %s/flight.csv, %s/summary.json\n", a.out_dir.c_str(), a.out_dir.c_str());
  // One machine-readable line for scripts/soak.
  const bool reached = r.reason == "goal reached" || (r.mean_speed > 0.0);
  std::printf("result: seed=%llu obstacles=%d wind=%g,%g,%g mpc=%s reached=%d collisions=%d time=%.2f "
              "min_clearance=%.3f rmse=%.3f replans=%d failed=%d fallbacks=%d escapes=%d brakes=%d mean_speed=%.2f "
              "preset=%s\n",
              static_cast<unsigned long long>(a.seed), a.obstacles, a.wind.x(), a.wind.y(), a.wind.z(),
              options.controller == ControllerKind::kGpMpc ? "gpmpc" : "nmpc", reached ? 1 : 0, r.collision_steps,
              r.flight_time, r.min_clearance, r.error_rmse, r.replans, r.failed_replans, r.safe_fallbacks, r.escapes,
              r.emergency_brakes, r.mean_speed, a.preset.c_str());
  if (r.collision_steps > 0 || r.contract_violations > 0) return 1;
  return reached ? 0 : 3;
}
