#include "kinojgm/sim/flight_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "kinojgm/gp/residual_model.hpp"
#include "kinojgm/mpc/mpc.hpp"
#include "kinojgm/mpc/mpc_reference.hpp"
#include "kinojgm/pipeline/pipeline.hpp"
#include "kinojgm/search/kino_rs.hpp"
#include "kinojgm/world/depth_sensor.hpp"

namespace kinojgm {

FlightScenario FlightScenario::forestScenario(int obstacles, std::uint64_t seed, const Vec3& wind_acc) {
  FlightScenario s;
  s.forest.num_obstacles = obstacles;
  s.forest.seed = seed;
  s.wind.nominal_acc = wind_acc;
  s.wind.seed = seed;
  s.imu.seed = seed;
  s.odometry.seed = seed;
  return s;
}

namespace {

using State = QuadrotorModel<double>::State;

StageTimes stats(std::vector<double> v) {
  StageTimes s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0.0;
  for (double x : v) sum += x;
  s.count = static_cast<int>(v.size());
  s.mean = sum / v.size();
  s.p50 = v[v.size() / 2];
  s.p99 = v[std::min(v.size() - 1, static_cast<std::size_t>(0.99 * v.size()))];
  s.max = v.back();
  return s;
}

/// Identification flight: the nominal NMPC tracks a lemniscate (peak ~3 m/s) in still
/// air for 20 s and logs the transitions the ResidualModel learns from.
std::vector<Transition> identificationFlight(const PlantParams& pp, const MpcOptions& mo, double dt) {
  Plant plant(pp);
  static_cast<void>(plant.reset(QuadrotorModel<double>::hoverState(Vec3(0, 0, 2))));
  Mpc<> nmpc(mo, pp.quad);
  const int n = nmpc.options().horizon;
  std::vector<Transition> log;
  std::vector<MpcReferencePoint> ref;
  const double A = 4.0, w = 0.7;  // Gerono lemniscate; peak speed ~ A * w * 1.1
  auto lemniscate = [&](double t, Vec3* p, Vec3* v, Vec3* a) {
    const double s = std::sin(w * t), c = std::cos(w * t);
    *p = Vec3(A * s, A * s * c, 2.0);
    *v = Vec3(A * w * c, A * w * (c * c - s * s), 0.0);
    *a = Vec3(-A * w * w * s, -4.0 * A * w * w * s * c, 0.0);
  };
  for (int step = 0; step < static_cast<int>(20.0 / dt); ++step) {
    const double t = step * dt;
    ref.clear();
    for (int k = 0; k <= n; ++k) {
      Vec3 p, v, a;
      lemniscate(t + k * dt, &p, &v, &a);
      const double ramp = std::min(1.0, (t + k * dt) / 2.0);  // start from hover
      ref.push_back(flatReferencePoint(Vec3(ramp * p.x(), ramp * p.y(), 2.0), ramp * v, ramp * a, Vec3::Zero(),
                                       0.0, 0.0));
    }
    static_cast<void>(nmpc.setReference(ref));
    const MpcSolution& sol = nmpc.step(plant.state(), Vec3::Zero());
    Transition tr;
    tr.x = plant.state();
    tr.u = sol.u0;
    tr.e_f = Vec3::Zero();
    tr.dt = dt;
    static_cast<void>(plant.step(sol.u0, Vec3::Zero(), dt));
    tr.x_next = plant.state();
    // Transitions while the command jumps teach the GP the motor lag, not drag.
    if (step > 20) log.push_back(tr);
  }
  return log;
}

template <class Searcher, class Residual>
Result<FlightResult> fly(const FlightScenario& sc, const PipelineOptions& opt, const ObstacleWorld& world,
                         Residual residual, FlightResult result) {
  Pipeline<VoxelMap, Searcher, Residual> pipeline(opt, sc.plant.quad, std::move(residual));
  Plant plant(sc.plant);
  if (const Check c = plant.reset(QuadrotorModel<double>::hoverState(sc.start)); !c) return Error(c.status(), c.message());
  const Wind wind(sc.wind);
  Imu imu(sc.imu);
  Odometry odometry(sc.odometry);
  DepthSensor sensor(opt.camera);
  DepthScan scan;
  if (const Check c = pipeline.reset(plant.state(), 0.0); !c) return Error(c.status(), c.message());
  if (sc.record) {
    result.record.setWorld(world);
    result.record.start = sc.start;
    result.record.goal = sc.goal;
    result.record.map_resolution = opt.map.resolution;
    char buf[160];
    std::snprintf(buf, sizeof buf, "n_f = [%g, %g, %g] m/s^2 + noise <= %g", sc.wind.nominal_acc.x(),
                  sc.wind.nominal_acc.y(), sc.wind.nominal_acc.z(), sc.wind.noise_bound);
    result.record.disturbance = buf;
  }
  if (const Check c = pipeline.setGoal(sc.goal); !c) return Error(c.status(), c.message());

  const double dt = sc.imu_period;
  const int control_every = std::max(1, static_cast<int>(std::lround(opt.control_period / dt)));
  const int scan_every = std::max(1, static_cast<int>(std::lround(opt.scan_period / dt)));
  const int odo_every = std::max(1, static_cast<int>(std::lround(sc.odometry_period / dt)));
  const double mass = sc.plant.quad.mass;
  const int steps = static_cast<int>(std::ceil(sc.time_limit / dt));
  std::vector<double> t_map, t_planner, t_corridor, t_mpc, t_step, t_step_cpu;
  Eigen::Vector4d u = Eigen::Vector4d::Constant(sc.plant.quad.hoverThrust());
  double err_sum = 0.0, err_sq = 0.0, ef_sq = 0.0, next_progress = 0.0;
  int err_n = 0;
  result.min_clearance = world.distance(sc.start, 5.0);
  bool reached = false;
  Vec3 last_p = sc.start;
  int i = 0;
  for (; i < steps; ++i) {
    const double t = i * dt;
    if (i % control_every == 0) {
      if (i % scan_every == 0) {
        if (sensor.scan(world, plant.position(), plant.attitude(), &scan))
          static_cast<void>(pipeline.addDepthScan(scan.origin_W, scan.points_W));
      }
      if (sc.true_state) static_cast<void>(pipeline.setStateMeasurement(plant.state()));
      const PipelineStep& out = pipeline.step(t);
      u = out.thrusts;
      FlightLogSample s;
      s.t = t;
      s.p = plant.position();
      s.v = plant.velocity();
      s.q = plant.attitude();
      s.p_ref = out.reference.p;
      s.e_f_est = out.e_f;
      s.clearance = world.distance(s.p, 5.0);
      s.corridor_faces = static_cast<int>(pipeline.corridor().size());
      s.replanned = out.replanned;
      s.planner = out.replanned ? out.planner.status : Status::kOk;
      s.step_time = out.step_time_s;
      s.step_cpu = out.step_cpu_s;
      if (out.replanned && out.planner.status != Status::kOk) ++result.replan_failures[std::string(toString(out.planner.status))];
      if (out.map.time_s > 0.0) t_map.push_back(out.map.time_s);  // scan insertion, in whichever thread
      t_step.push_back(out.step_time_s);
      t_step_cpu.push_back(out.step_cpu_s);
      t_mpc.push_back(out.mpc.time_s);
      if (out.replanned) {
        t_planner.push_back(out.planner.time_s);
        if (opt.use_corridors) t_corridor.push_back(out.corridor.time_s);
      }
      const double e = (s.p - s.p_ref).norm();
      err_sum += e;
      err_sq += e * e;
      result.error_max = std::max(result.error_max, e);
      ++err_n;
      result.path.push_back(s.p);
      result.log.push_back(s);
      if (sc.record) {
        FlightSample r;
        r.t = t;
        r.p = s.p;
        r.v = s.v;
        r.q = s.q;
        r.p_ref = s.p_ref;
        r.tracking_error = (s.p - s.p_ref).norm();
        r.e_f_est = mass * s.e_f_est;
        r.compute = {{"planner", out.replanned ? out.planner.time_s : 0.0}, {"mpc", out.mpc.time_s},
                     {"corridor", out.replanned ? out.corridor.time_s : 0.0}};
        r.status = out.escaped ? "escape" : std::string(toString(s.planner));
        result.record.samples.push_back(std::move(r));
        if (out.replanned) {
          FlightReplan rp;
          rp.t = t;
          rp.status = std::string(toString(out.planner.status));
          auto sampled = [](const Route& route, PointCloud* pts) {
            for (double u = 0.0; u < route.duration(); u += 0.1) pts->push_back(route.sample(u).p);
            pts->push_back(route.endPosition());
          };
          const LocalPlan& plan = pipeline.plan();
          if (!plan.whole.empty()) sampled(plan.whole, &rp.whole_route);
          if (!plan.safe.empty()) sampled(plan.safe, &rp.safe_route);
          sampled(pipeline.route().slice(t - pipeline.routeStart(), pipeline.route().duration()), &rp.committed_route);
          rp.corridor = pipeline.corridor().polytopes;
          result.record.replans.push_back(std::move(rp));
          FlightMapSnapshot m;
          m.t = t;
          pipeline.waitForReplan();  // the map belongs to the planning cycle started in this step
          pipeline.map().occupiedCentres(pipeline.map().window(), &m.occupied);
          result.record.maps.push_back(std::move(m));
        }
      }
      if (sc.progress && t >= next_progress) {
        sc.progress(t, (s.p - sc.goal).norm(), sc.progress_user);
        next_progress = t + 1.0;
      }
    }
    if (const Check c = plant.step(u, wind.acceleration(t), dt); !c) {
      result.reason = "plant: " + c.message();
      break;
    }
    // The true disturbance the estimate should match: what the model, with the
    // learnt residual, does not explain.
    const Vec3 truth = plant.modelErrorForceW() / mass - pipeline.residual().mean(plant.state());
    if (!result.log.empty() && i % control_every == 0) {
      result.log.back().e_f_true = truth;
      if (sc.record) result.record.samples.back().e_f_true = mass * truth;
      ef_sq += (result.log.back().e_f_est - truth).squaredNorm();
    }
    const ImuSample sample = imu.measure(plant, dt);
    static_cast<void>(pipeline.addImu(sample));
    if ((i + 1) % odo_every == 0) static_cast<void>(pipeline.addOdometry(odometry.measure(plant, sc.odometry_period)));
    const Vec3 p = plant.position();
    result.path_length += (p - last_p).norm();
    last_p = p;
    const double clearance = world.distance(p, 5.0);
    result.min_clearance = std::min(result.min_clearance, clearance);
    if (world.collides(p, opt.vehicle_radius)) ++result.collision_steps;
    if ((p - sc.goal).norm() < sc.goal_tolerance) {
      reached = true;
      ++i;
      break;
    }
  }
  result.flight_time = i * dt;
  const auto& c = pipeline.counters();
  result.replans = c.replans;
  result.failed_replans = c.failed_replans;
  result.emergency_brakes = c.emergency_brakes;
  result.escapes = c.escapes;
  result.safe_fallbacks = c.safe_fallbacks;
  result.contract_violations = c.contract_violations;
  result.corridor_failures = c.corridor_failures;
  result.mpc_failures = c.mpc_failures;
  result.estimator_rejections = c.estimator_rejections;
  result.rescues = c.rescues;
  result.map = stats(t_map);
  result.planner = stats(t_planner);
  result.corridor = stats(t_corridor);
  result.mpc = stats(t_mpc);
  result.step = stats(t_step);
  result.step_cpu = stats(t_step_cpu);
  if (err_n > 0) {
    result.error_mean = err_sum / err_n;
    result.error_rmse = std::sqrt(err_sq / err_n);
    result.e_f_rmse = std::sqrt(ef_sq / err_n);
  }
  if (result.reason.empty()) {
    result.reason = result.collision_steps > 0 ? "collision" : reached ? "goal reached" : "time limit";
  }
  result.success = reached && result.collision_steps == 0;
  result.mean_speed = reached ? (sc.goal - sc.start).norm() / result.flight_time : 0.0;
  return result;
}

}  // namespace

namespace {

Result<FlightResult> runFlightChecked(const FlightScenario& scenario, const PipelineOptions& options) {
  if (const Check c = options.validate(); !c) return Error(c.status(), c.message());
  const FlightScenario& sc = scenario;
  if (!sc.start.allFinite() || !sc.goal.allFinite())
    return Error(Status::kInvalidArgument, "FlightScenario: start and goal must be finite");
  if (!(sc.imu_period > 0.0) || !(sc.odometry_period >= sc.imu_period) || !(sc.time_limit > 0.0) ||
      !(sc.goal_tolerance > 0.0) || !std::isfinite(sc.time_limit))
    return Error(Status::kInvalidArgument,
                 "FlightScenario: need imu_period > 0, odometry_period >= imu_period, time_limit > 0, goal_tolerance > 0");
  const double ratio = options.control_period / sc.imu_period;
  if (std::abs(ratio - std::round(ratio)) > 1e-9)
    return Error(Status::kInvalidArgument, "FlightScenario: imu_period must divide PipelineOptions::control_period");
  ForestParams fp = sc.forest;
  fp.clear_zones.push_back(sc.start);
  fp.clear_zones.push_back(sc.goal);
  auto forest = makeRandomForest(fp);
  if (!forest) return Error(Status::kInfeasible, "FlightScenario: forest: " + forest.message());
  FlightResult result;
  const bool kino_jss = options.planner == PlannerKind::kKinoJss;
  using Band = AltitudeBandMap<VoxelMap>;
  if (options.controller == ControllerKind::kNmpc) {
    return kino_jss ? fly<KinoJss<Band>, NoResidual>(sc, options, *forest, NoResidual{}, std::move(result))
                    : fly<KinoRs<Band>, NoResidual>(sc, options, *forest, NoResidual{}, std::move(result));
  }
  Stopwatch fit_clock;
  ResidualModelOptions ro = options.residual;
  ro.nominal = sc.plant.quad;
  ResidualModel gp(ro);
  const std::vector<Transition> data = identificationFlight(sc.plant, options.mpc, options.control_period);
  const ResidualFitReport rep = gp.fit(data);
  if (!rep) return Error(Status::kNotConverged, "GP fit failed: " + rep.message);
  result.gp_fit_s = fit_clock.seconds();
  return kino_jss ? fly<KinoJss<Band>, ResidualModel>(sc, options, *forest, std::move(gp), std::move(result))
                  : fly<KinoRs<Band>, ResidualModel>(sc, options, *forest, std::move(gp), std::move(result));
}

}  // namespace

Result<FlightResult> runFlight(const FlightScenario& scenario, const PipelineOptions& options) {
  // The simulator's parts (Wind, Plant, Imu, Odometry) validate their parameters in
  // their constructors and throw: turned into a Status here, at the runner's boundary.
  try {
    return runFlightChecked(scenario, options);
  } catch (const std::invalid_argument& e) {
    return Error(Status::kInvalidArgument, std::string("FlightScenario: ") + e.what());
  }
}

Check FlightResult::writeCsv(const std::string& path) const {
  std::ofstream f(path);
  if (!f) return Error(Status::kIoError, "FlightResult::writeCsv: cannot open " + path);
  f << "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,x_ref,y_ref,z_ref,ef_true_x,ef_true_y,ef_true_z,ef_est_x,ef_est_y,ef_est_z,"
       "clearance,corridor_polytopes,replanned,planner_status,step_time,step_cpu\n";
  char buf[512];
  for (const FlightLogSample& s : log) {
    std::snprintf(buf, sizeof buf,
                  "%.3f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,"
                  "%.4f,%d,%d,%s,%.6f,%.6f\n",
                  s.t, s.p.x(), s.p.y(), s.p.z(), s.v.x(), s.v.y(), s.v.z(), s.q.w(), s.q.x(), s.q.y(), s.q.z(),
                  s.p_ref.x(), s.p_ref.y(), s.p_ref.z(), s.e_f_true.x(), s.e_f_true.y(), s.e_f_true.z(), s.e_f_est.x(),
                  s.e_f_est.y(), s.e_f_est.z(), s.clearance, s.corridor_faces, s.replanned ? 1 : 0,
                  std::string(toString(s.planner)).c_str(), s.step_time, s.step_cpu);
    f << buf;
  }
  if (!f) return Error(Status::kIoError, "FlightResult::writeCsv: write failed: " + path);
  return ok();
}

std::string FlightResult::summaryJson() const {
  std::ostringstream o;
  auto st = [&](const char* name, const StageTimes& s) {
    char b[200];
    std::snprintf(b, sizeof b, "\"%s\": {\"mean\": %.6g, \"p50\": %.6g, \"p99\": %.6g, \"max\": %.6g, \"count\": %d}",
                  name, s.mean, s.p50, s.p99, s.max, s.count);
    return std::string(b);
  };
  char b[1024];
  std::snprintf(b, sizeof b,
                "{\"success\": %s, \"reason\": \"%s\", \"flight_time\": %.3f, \"collision_steps\": %d, "
                "\"min_clearance\": %.4f, \"path_length\": %.3f, \"mean_speed\": %.4f, \"error_mean\": %.4f, "
                "\"error_rmse\": %.4f, \"error_max\": %.4f, \"e_f_rmse\": %.4f, \"replans\": %d, \"failed_replans\": %d, "
                "\"emergency_brakes\": %d, \"escapes\": %d, \"safe_fallbacks\": %d, \"contract_violations\": %d, "
                "\"corridor_failures\": %d, \"mpc_failures\": %d, ",
                success ? "true" : "false", reason.c_str(), flight_time, collision_steps, min_clearance, path_length,
                mean_speed, error_mean, error_rmse, error_max, e_f_rmse, replans, failed_replans, emergency_brakes,
                escapes, safe_fallbacks, contract_violations, corridor_failures, mpc_failures);
  o << b << st("map", map) << ", " << st("planner", planner) << ", " << st("corridor", corridor) << ", "
    << st("mpc", mpc) << ", " << st("step", step) << ", " << st("step_cpu", step_cpu) << "}";
  return o.str();
}

}  // namespace kinojgm
