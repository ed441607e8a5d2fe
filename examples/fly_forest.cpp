// fly_forest: the main demo. A simulated quadrotor crosses an unknown random forest in
// wind, composing the library's modules in closed loop:
//
//   DepthSensor -> VoxelMap (sliding window) -> KinoJss (disturbance-aware route,
//   replanned) -> Mpc<ResidualModel> (GP-MPC, RTI at 20 Hz) -> Plant (drag, motor lag,
//   wind) -> Imu -> a disturbance estimate for the next search and MPC call.
//
// Before the forest, the vehicle flies a short identification lemniscate in still air
// with the nominal NMPC; the ResidualModel is fitted on those transitions (it learns the
// rotor and body drag the nominal model lacks). The forest flight then runs GP-MPC
// (or the nominal NMPC with --nominal), and the ground truth (FCL) checks every step.
//
//   fly_forest [--obstacles N] [--seed S] [--wind X,Y,Z] [--nominal] [--trace] [--out FILE.svg]
//
// Planning and safety: the library's LocalPlanner (local/local_planner.hpp), FASTER's
// scheme. At each replan a whole route runs from the committed route's state to the
// next goal G' through known free and unknown space; the vehicle commits to it up to a
// point H and then to a safe route that ends at rest in known free space, so it
// always has a way to stop yet flies on through space it has not seen yet. Routes
// keep 0.45 m from observed obstacles (vehicle radius 0.25 m plus tracking error) and
// safe ones 0.3 m from unknown space (local/unknown_clearance.hpp). When new
// obstacles block the committed route and no replan succeeds, the planner brakes; if
// the vehicle is then inside the 0.45 m margin it escapes to the nearest free voxel
// instead, away from the obstacle (local/escape.hpp), rather than hold position there
// under the wind.
// Exit status 0 when the goal is reached without any ground-truth collision, 1 on a
// collision (or an error), 3 when nothing collided but the goal was not reached in time.
//
// What the demo simplifies, on purpose: the vehicle state (p, v, q, w) is read from
// the simulator (no state estimator), the disturbance estimate is a low-pass filter
// of the IMU residual (the estimator module is not wired in yet), and the MPC tracks
// the route without corridors (the Pipeline issue wires both).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "kinojgm/kinojgm.hpp"
#include "kinojgm/local/altitude_band.hpp"
#include "kinojgm/local/escape.hpp"
#include "kinojgm/local/unknown_clearance.hpp"

namespace {

using namespace kinojgm;
using State = QuadrotorModel<double>::State;

struct Options {
  int obstacles{249};
  std::uint64_t seed{1};
  Vec3 wind{0.0, 2.0, 0.0};
  bool nominal{false};
  bool trace{false};
  std::string out{"fly_forest.svg"};
};

bool parseVec3(const char* s, Vec3* out) {
  double x, y, z;
  char tail;
  if (std::sscanf(s, "%lf,%lf,%lf%c", &x, &y, &z, &tail) != 3) return false;
  *out = Vec3(x, y, z);
  return out->allFinite();
}

bool parseArgs(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const bool v = i + 1 < argc;
    if (!std::strcmp(argv[i], "--obstacles") && v) {
      o->obstacles = std::atoi(argv[++i]);
      if (o->obstacles < 0) return false;
    } else if (!std::strcmp(argv[i], "--seed") && v) {
      o->seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (!std::strcmp(argv[i], "--wind") && v) {
      if (!parseVec3(argv[++i], &o->wind)) return false;
    } else if (!std::strcmp(argv[i], "--nominal")) {
      o->nominal = true;
    } else if (!std::strcmp(argv[i], "--trace")) {
      o->trace = true;
    } else if (!std::strcmp(argv[i], "--out") && v) {
      o->out = argv[++i];
    } else {
      return false;
    }
  }
  return true;
}

/// N + 1 MPC reference points from a route, starting `t0` into it, with the yaw
/// turning towards `look` (so the camera looks where the vehicle will go).
void routeReference(const Route& route, double t0, int n, double dt, const Vec3& a_ext, const Vec3& look,
                    double* yaw, double* yaw_rate, std::vector<MpcReferencePoint>* ref) {
  constexpr double kYawRate = 1.5;  // [rad/s]
  ref->clear();
  const double end = route.duration();
  for (int k = 0; k <= n; ++k) {
    const double t = std::min(t0 + k * dt, end);
    const RouteSample s = route.sample(t);
    const RouteSample s2 = route.sample(std::min(t + 0.01, end));
    const Vec3 jerk = t + 0.01 <= end ? Vec3((s2.a - s.a) / 0.01) : Vec3::Zero();
    const Vec3 v = t < end ? s.v : Vec3::Zero();
    const Vec3 a = t < end ? s.a : Vec3::Zero();
    const Vec3 to_look = look - s.p;
    if (k == 0 && to_look.head<2>().norm() > 0.5) {
      // Turn towards the look-ahead point at a bounded rate.
      const double target = std::atan2(to_look.y(), to_look.x());
      const double d = std::remainder(target - *yaw, 2.0 * kPi);
      *yaw_rate = std::clamp(d / dt, -kYawRate, kYawRate);
    } else if (k == 0) {
      *yaw_rate = 0.0;
    }
    if (k == 0) *yaw += *yaw_rate * dt;
    ref->push_back(flatReferencePoint(s.p, v, a, jerk, *yaw + *yaw_rate * k * dt, *yaw_rate, a_ext));
  }
}

/// The altitude band every route and local goal stays in [m] (the planner runs on an
/// AltitudeBandMap view, see local/altitude_band.hpp): trunks are vertical, so
/// climbing never helps, and the whole route, which runs through unknown space, stays
/// where the forward camera (60 deg vertical field of view at 1.5 m) will see it
/// before the vehicle commits to it.
constexpr double kFloor = 1.0, kCeiling = 2.4;

/// A sliding-window map seen through the altitude band, with the local planner that
/// runs on it. The demo keeps two maps, which differ in their inflation only: the
/// main one plans; the rescue one (the bare radius plus 5 cm) is where an escape from
/// inside the main margin looks for free space when the main map has none nearby.
struct PlanningLayer {
  PlanningLayer(double inflation, const SearchParams& sp, const LocalPlannerOptions& lo)
      : map(params(inflation)), band(map, kFloor, kCeiling), planner(band, sp, lo) {}
  PlanningLayer(const PlanningLayer&) = delete;  // the planner points at `map`
  PlanningLayer& operator=(const PlanningLayer&) = delete;
  static VoxelMapParams params(double inflation) {
    VoxelMapParams mp;
    mp.inflation = inflation;
    return mp;
  }
  VoxelMap map;
  AltitudeBandMap<VoxelMap> band;  ///< What the planner sees: the map within [kFloor, kCeiling].
  LocalPlanner<AltitudeBandMap<VoxelMap>> planner;
};

/// Identification flight: the NMPC tracks a lemniscate (peak ~3 m/s) in still air and
/// logs the transitions the ResidualModel learns from.
std::vector<Transition> identificationFlight(const PlantParams& pp, double dt) {
  Plant plant(pp);
  static_cast<void>(plant.reset(QuadrotorModel<double>::hoverState(Vec3(0, 0, 2))));
  Mpc<> nmpc;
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
  for (int step = 0; step < 400; ++step) {
    const double t = step * dt;
    ref.clear();
    for (int k = 0; k <= n; ++k) {
      Vec3 p, v, a;
      lemniscate(t + k * dt, &p, &v, &a);
      // Ramp in over the first 2 s so the vehicle starts from hover.
      const double ramp = std::min(1.0, (t + k * dt) / 2.0);
      ref.push_back(flatReferencePoint(Vec3(ramp * p.x(), ramp * p.y(), 2.0), ramp * v, ramp * a,
                                       Vec3::Zero(), 0.0, 0.0));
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
    // Commanded thrust differs from the lagged actual thrust mostly while the command
    // jumps; those transitions teach the GP the lag, not drag, so keep steady ones.
    if (step > 20) log.push_back(tr);
  }
  return log;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (!parseArgs(argc, argv, &opt)) {
    std::fprintf(stderr,
                 "usage: fly_forest [--obstacles N] [--seed S] [--wind X,Y,Z] [--nominal] [--trace] [--out FILE.svg]\n");
    return 2;
  }
  const double dt = 0.05;  // control period, the MPC's T_s (the paper's)
  const Vec3 start(-17.0, -17.0, 1.5), goal(17.0, 17.0, 1.5);

  // The ground truth.
  ForestParams fp;
  fp.num_obstacles = opt.obstacles;
  fp.seed = opt.seed;
  fp.clear_zones = {start, goal};
  auto forest = makeRandomForest(fp);
  if (!forest) {
    std::fprintf(stderr, "fly_forest: %s\n", forest.message().c_str());
    return 1;
  }
  const ObstacleWorld& world = *forest;

  // Learn the model error first.
  const PlantParams pp;
  const double mass = pp.quad.mass;
  // The hyper-parameters are fitted on 150 of the ~380 transitions (the likelihood
  // costs O(n^3)): the drag law is smooth in the velocity and 150 points cover the
  // lemniscate's +-3 m/s, at an eighth of the 300-point default's fit time.
  ResidualModelOptions gp_options;
  gp_options.hyper_samples = 150;
  ResidualModel gp(gp_options);
  Stopwatch fit_clock;
  if (!opt.nominal) {
    const std::vector<Transition> data = identificationFlight(pp, dt);
    const ResidualFitReport rep = gp.fit(data);
    if (!rep) {
      std::fprintf(stderr, "fly_forest: GP fit failed: %s\n", rep.message.c_str());
      return 1;
    }
    std::printf("identification: %zu transitions, GP fitted in %.2f s (residual rms %.3f %.3f %.3f m/s^2)\n",
                data.size(), fit_clock.seconds(), rep.residual_rms.x(), rep.residual_rms.y(), rep.residual_rms.z());
  }

  // The flight.
  Plant plant(pp);
  if (!plant.reset(QuadrotorModel<double>::hoverState(start))) return 1;
  WindParams wp;
  wp.nominal_acc = opt.wind;
  wp.seed = opt.seed;
  const Wind wind(wp);
  Imu imu{ImuParams{}};
  // 80 x 60 pixels over 90 x 60 deg: 1.1 deg per pixel, one 0.1 m voxel at the 5 m
  // range, so every voxel of the frustum is still crossed by a ray, at a quarter of
  // the 160 x 120 default's cost (ray casting and map insertion were half the demo's
  // run time).
  DepthSensorParams sensor_params;
  sensor_params.width = 80;
  sensor_params.height = 60;
  DepthSensor sensor(sensor_params);
  // The planners keep their searches bounded by work, not wall-clock budgets, so that
  // the same seed gives the same flight on the same machine whatever its load (a real
  // vehicle would use SearchParams::time_budget). Across machines flights differ: glibc
  // picks FMA/AVX2 variants of exp/log/sin/cos at run time and the closed loop
  // amplifies the last bit, which is why the soak flies many seeds with both variants.
  SearchParams sp;
  sp.time_budget = 0.0;
  sp.max_nodes = 20000;
  // The searcher bounds the commanded acceleration |a - e_f / m|, which must also
  // cancel the wind: keep the paper's 2 m/s^2 for manoeuvring on top of it.
  sp.a_max = 2.0 + opt.wind.norm();
  // The local planner (FASTER's whole / safe / committed routes, local/local_planner.hpp)
  // with its defaults: G' 8.5 m along the guide, safe routes 0.3 m from unknown space.
  const LocalPlannerOptions lo;
  // 20 x 20 x 5 m windows at 0.1 m. The main layer's clearance covers the vehicle
  // radius (0.25 m) plus the MPC's tracking error (about 0.15 m at worst here).
  PlanningLayer main_layer(0.45, sp, lo), rescue_layer(0.3, sp, lo);
  Mpc<ResidualModel> gpmpc(MpcOptions{}, pp.quad, gp);
  Mpc<> nmpc(MpcOptions{}, pp.quad);
  const int horizon = gpmpc.options().horizon;

  Route route;  // what the MPC tracks: the planner's committed route, or an escape
  bool have_route = false;
  double route_t0 = 0.0, yaw = kPi / 4, yaw_rate = 0.0;
  double escape_until = -1.0;  // an escape route is flown this long before the next replan
  Vec3 e_f = Vec3::Zero();  // estimated external force [N], world
  Vec3 look = goal;
  DepthScan scan;
  std::vector<MpcReferencePoint> ref;
  std::vector<Vec2> flown;
  double err_sq = 0.0, err_max = 0.0, min_clearance = 1e9, mpc_time = 0.0, plan_time = 0.0, plan_time_max = 0.0;
  int steps = 0, plans = 0, failed_plans = 0, collisions = 0;
  std::map<std::string, int> failures;
  int brakes = 0, escapes = 0, escapes_best_effort = 0, fallbacks = 0, contract_violations = 0;
  EscapeOptions escape_options;
  escape_options.a_max = sp.a_max;
  bool reached = false;
  const double vehicle_radius = 0.25;
  LocalPlanner<AltitudeBandMap<VoxelMap>>& planner = main_layer.planner;

  for (int step = 0; step < static_cast<int>(120.0 / dt); ++step) {
    const double t = step * dt;
    const State x = plant.state();
    const Vec3 p = plant.position();
    flown.push_back(p.head<2>());

    // Sense at 10 Hz into the body-centred window.
    if (step % 2 == 0) {
      const bool scanned = static_cast<bool>(sensor.scan(world, p, plant.attitude(), &scan));
      for (PlanningLayer* layer : {&main_layer, &rescue_layer}) {
        static_cast<void>(layer->map.recenter(p));
        if (scanned) static_cast<void>(layer->map.insertPointCloud(scan.origin_W, scan.points_W));
      }
    }

    // Replan at 4 Hz, or at once when new obstacles block the committed route (an
    // escape route starts inside a margin by definition: it is replaced at the next
    // replan, not checked).
    const bool blocked = step % 2 == 0 && !planner.committedIsFree(t);
    if (!have_route || (t >= escape_until && (blocked || planner.replanDue(t)))) {
      const KinoState s{p, plant.velocity()};
      Stopwatch sw;
      const LocalPlan& plan = planner.replan(t, s, goal, e_f / mass);
      ++plans;
      if (!plan.ok()) {
        ++failed_plans;
        ++failures[std::string(toString(plan.status))];
      }
      if (plan.replaced && !plan.emergency_brake) {
        // The planner's contract, checked here too: a violation would be a bug.
        if (!planner.checkSafe(plan.committed, p)) ++contract_violations;
      }
      if (plan.emergency_brake) ++brakes;
      if (plan.emergency_brake || (!plan.ok() && planner.committedIsBrake())) {
        // No safe route: rather than the planner's straight brake, move to the nearest
        // voxel free in the band, never closer to an obstacle than now (local/escape.hpp;
        // on the main map, else the rescue map). Inside the margin (or outside the
        // band) a best-effort escape beats braking and holding there under the wind,
        // which drifts into the obstacle.
        EscapeResult escape = planEscape(main_layer.band, s, e_f / mass, escape_options);
        if (escape.route.empty()) escape = planEscape(rescue_layer.band, s, e_f / mass, escape_options);
        const bool inside = !main_layer.band.isFree(p, true);
        if (!escape.route.empty() && (escape.ok() || inside)) {
          route = escape.route;
          route_t0 = t;
          planner.reset();  // the next replan starts from the measured state
          escape_until = t + escape_options.min_duration;
          ++escapes;
          if (!escape.ok()) ++escapes_best_effort;
        } else {
          route = plan.committed;
          route_t0 = plan.t_start;
        }
      } else if (plan.replaced || !have_route) {
        route = plan.committed;
        route_t0 = plan.t_start;
        if (plan.safe_fallback) ++fallbacks;
      }
      have_route = true;
      if (plan.ok()) look = plan.look;
      const double ms = sw.seconds();
      plan_time += ms;
      plan_time_max = std::max(plan_time_max, ms);
      if (opt.trace) {
        std::printf("t %6.2f p %6.2f %6.2f %5.2f |v| %4.2f clear %.3f G' %6.2f %6.2f %s%s H +%.2f s, %d H tried, "
                    "%zu expanded%s%s\n",
                    t, p.x(), p.y(), p.z(), plant.velocity().norm(), world.distance(p, 5.0), plan.local_goal.x(),
                    plan.local_goal.y(), toString(plan.status).data(), plan.replaced ? " new" : " kept",
                    plan.t_commit_end - t, plan.stats.h_candidates, plan.stats.expanded, blocked ? " BLOCKED" : "",
                    plan.ok() ? "" : (": " + plan.message).c_str());
      }
    }

    // Track with the MPC (reference from the route, the estimate as e_f).
    if (have_route) {
      routeReference(route, t - route_t0, horizon, dt, e_f / mass, look, &yaw, &yaw_rate, &ref);
    } else {
      ref.assign(horizon + 1, flatReferencePoint(p, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), yaw, 0.0, e_f / mass));
    }
    const Vec3 p_ref = ref[1].p;  // where the reference is one period from now
    Stopwatch sw;
    const MpcSolution* sol = nullptr;
    if (opt.nominal) {
      static_cast<void>(nmpc.setReference(ref));
      sol = &nmpc.step(x, e_f);
    } else {
      static_cast<void>(gpmpc.setReference(ref));
      sol = &gpmpc.step(x, e_f);
    }
    mpc_time += sw.seconds();

    // The plant, the ground truth, the IMU.
    if (!plant.step(sol->u0, wind.acceleration(t), dt)) return 1;
    const ImuSample imu_sample = imu.measure(plant, dt);
    const Vec3 pn = plant.position();
    const double clearance = world.distance(pn, 5.0);
    min_clearance = std::min(min_clearance, clearance);
    if (world.collides(pn, vehicle_radius)) ++collisions;
    const double e = (pn - p_ref).norm();
    err_sq += e * e;
    err_max = std::max(err_max, e);
    ++steps;

    // Disturbance estimate: what the accelerometer measures minus what the model
    // (with the GP's drag) explains, low-pass filtered with a 0.2 s time constant.
    const Mat3 R = plant.attitude().toRotationMatrix();
    const Vec3 thrust_W = R * Vec3(0, 0, sol->u0.sum());
    const Vec3 drag_W = opt.nominal ? Vec3::Zero() : Vec3(mass * gp.mean(plant.state()));
    const Vec3 measured = mass * (R * imu_sample.acc_B) - thrust_W - drag_W;
    e_f += (dt / 0.2) * (measured - e_f);

    if ((pn - goal).norm() < 0.5) {
      reached = true;
      break;
    }
  }

  const double flight_time = steps * dt;
  std::printf("flight: %s, %d obstacles, wind [%.1f %.1f %.1f] m/s^2, %s\n",
              reached ? "goal reached" : "goal NOT reached", opt.obstacles, opt.wind.x(), opt.wind.y(), opt.wind.z(),
              opt.nominal ? "NMPC" : "GP-MPC");
  std::printf("  time              %.2f s\n", flight_time);
  std::printf("  collisions        %d (vehicle radius %.2f m; min clearance to obstacles %.3f m)\n", collisions,
              vehicle_radius, min_clearance);
  std::printf("  tracking error    RMSE %.3f m, max %.3f m\n", std::sqrt(err_sq / std::max(steps, 1)), err_max);
  std::printf("  replans           %d (%d failed: the committed route was kept), local planner mean %.2f ms, max %.1f ms\n",
              plans, failed_plans, 1e3 * plan_time / std::max(plans, 1), 1e3 * plan_time_max);
  std::printf("  safety            %d emergency brakes (%d escapes to free space, %d best effort), %d safe "
              "fallback routes, %d contract violations\n",
              brakes, escapes, escapes_best_effort, fallbacks, contract_violations);
  for (const auto& [what, count] : failures) std::printf("    failed: %-16s %d\n", what.c_str(), count);
  std::printf("  MPC step          mean %.3f ms\n", 1e3 * mpc_time / std::max(steps, 1));
  std::printf("  wind estimate     [%.2f %.2f %.2f] m/s^2 at the end\n", e_f.x() / mass, e_f.y() / mass,
              e_f.z() / mass);

  SvgWriter svg(world.bounds().min.head<2>(), world.bounds().max.head<2>(), 20.0);
  drawWorldTopView(svg, world);
  svg.polyline(flown, "#c0392b", 0.08);
  svg.circle(start.head<2>(), 0.3, "#2e86c1");
  svg.circle(goal.head<2>(), 0.3, "#28b463");
  if (const Check saved = svg.save(opt.out); saved) std::printf("  top view          %s\n", opt.out.c_str());
  // One machine-readable line for scripts/soak.
  std::printf("result: seed=%llu obstacles=%d wind=%g,%g,%g mpc=%s reached=%d collisions=%d time=%.2f "
              "min_clearance=%.3f rmse=%.3f replans=%d failed=%d fallbacks=%d escapes=%d brakes=%d mean_speed=%.2f\n",
              static_cast<unsigned long long>(opt.seed), opt.obstacles, opt.wind.x(), opt.wind.y(), opt.wind.z(),
              opt.nominal ? "nmpc" : "gpmpc", reached ? 1 : 0, collisions, flight_time, min_clearance,
              std::sqrt(err_sq / std::max(steps, 1)), plans, failed_plans, fallbacks, escapes, brakes,
              reached ? (goal - start).norm() / flight_time : 0.0);
  // 0: goal reached without a collision; 1: a ground-truth collision (a safety
  // failure) or an error; 3: no collision but the goal not reached in the time limit
  // (a liveness failure; ctest reports such a flight as skipped, see examples/CMakeLists.txt).
  if (collisions > 0 || contract_violations > 0) return 1;
  return reached ? 0 : 3;
}
