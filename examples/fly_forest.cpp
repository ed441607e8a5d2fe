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
// Safety, FASTER's idea in its simplest form: every route ends at rest and runs
// through known free space only (the local goal is the last known-free point of a
// grid A* path, see localGoal), so the vehicle always has a route it can finish; a
// replan replaces it only when it succeeds (partial routes are refused). The planner
// keeps 0.45 m from observed obstacles (vehicle radius 0.25 m plus tracking error) and
// 0.3 m from unknown space (which may hide an obstacle the inflation cannot see,
// local/unknown_clearance.hpp); if a gust pushes the vehicle inside the 0.45 m margin,
// it replans on a second map layer with 0.3 m, and if it is inside that too, or no
// route can start, it escapes to the nearest free voxel, away from the obstacle
// (local/escape.hpp), instead of holding position there under the wind. When new
// obstacles block the route and no replan succeeds, the vehicle brakes.
// Exit status 0 when the goal is reached without any ground-truth collision, 1 on a
// collision (or an error), 3 when nothing collided but the goal was not reached in time.
//
// What the demo simplifies, on purpose: the vehicle state (p, v, q, w) is read from
// the simulator (no state estimator), the disturbance estimate is a low-pass filter
// of the IMU residual, and the MPC tracks the route without corridors (the local
// planner and corridor issues come later).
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

/// The altitude band every route and local goal stays in [m] (the planners run on an
/// AltitudeBandMap view, see local/altitude_band.hpp for why); the top keeps clear of
/// the map window's 4.5 m ceiling.
constexpr double kFloor = 0.6, kCeiling = 4.0;

/// The route at most `v_cap` [m/s] fast, by stretching its time by k = max(1, its top
/// speed / v_cap): the same path, velocities / k, accelerations / k^2, each segment's
/// commanded acceleration still compensating its planned disturbance.
Route slowedDown(const Route& route, double v_cap) {
  const double k = std::max(1.0, route.maxSpeed() / v_cap);
  if (k == 1.0) return route;
  Route r;
  r.reset(route.startPosition(), route.startVelocity() / k);
  for (RouteSegment s : route.segments()) {
    const Vec3 e_f = s.disturbance();
    s.duration *= k;
    s.a0 /= k * k;
    s.jerk /= k * k * k;
    s.a_cmd0 = s.a0 - e_f;
    r.append(s);
  }
  return r;
}

/// A free point near `p` in the map's window (rings of growing radius), or p itself.
Vec3 freeGoalNear(const VoxelMap& map, const Vec3& p) {
  if (map.isFree(p, true)) return p;
  for (double r = 0.3; r < 4.0; r += 0.3) {
    for (int k = 0; k < 16; ++k) {
      const double th = 2.0 * kPi * k / 16;
      const Vec3 q = p + r * Vec3(std::cos(th), std::sin(th), 0.0);
      if (map.isFree(q, true)) return q;
    }
  }
  return p;
}

/// The local goal, FASTER's safe-route idea in its simplest form: a geometric grid
/// path (GridAstar, unknown space optimistic) towards the global goal, followed from
/// the vehicle while it stays in known free space (at most 6 m); its last such point
/// is the local goal, so that every route the planner returns (to it, at rest, through
/// known free space only) is a safe route the vehicle can always finish. `look` is
/// the path point about 4 m on, known or not: the camera turns to it. The grid
/// search targets the goal if it lies within 8.5 m, else the point 8.5 m towards it;
/// when that target is enclosed it tries directions turned by up to +-120 deg.
/// Returns false when nothing is reachable.
bool localGoal(const VoxelMap& map, GridAstar<AltitudeBandMap<VoxelMap>>& grid, const UnknownClearance* unknown,
               const Vec3& p, const Vec3& goal, double* preferred_turn, GridPath* path, Vec3* out, Vec3* look) {
  Vec3 d = goal - p;
  d.z() = 0.0;
  const double dist = d.norm();
  const double reach = 8.5;
  // A grid path may leave known space right at the vehicle (often through the voxel
  // under it, which the camera never sees): points within this distance of the vehicle
  // that are not known free are passed over instead of ending the walk.
  constexpr double kBlind = 0.5;
  bool have_fallback = false;
  Vec3 fallback_goal = p, fallback_look = *look;
  // The direction that worked last time is tried first (while it still leads towards
  // the goal, |turn| <= 1 rad), so that the local goal does not dither between two ways
  // around a blocked stretch (seed 23 shuttled 95 s between them).
  const double first = std::abs(*preferred_turn) <= 1.0 ? *preferred_turn : 0.0;
  const double turns[] = {first, 0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.1, -2.1};
  for (std::size_t k = 0; k < std::size(turns); ++k) {
    const double turn = turns[k];
    if (k > 0 && turn == first) continue;
    if (dist <= reach && k > 0) break;
    Vec3 target = goal;
    if (dist > reach) {
      const Vec3 dir = Eigen::AngleAxisd(turn, Vec3::UnitZ()) * (d / dist);
      target = p + reach * dir;
      target.z() = goal.z();
    }
    target = freeGoalNear(map, target);
    if (grid.search(p, target, path) != Status::kOk || path->points.empty()) continue;
    double along = 0.0;
    bool known = true, have_look = false;
    *out = path->points.front();
    for (std::size_t i = 1; i < path->points.size(); ++i) {
      const Vec3& q = path->points[i];
      along += (q - path->points[i - 1]).norm();
      const double from_vehicle = (q - p).norm();
      if (along <= 6.0 && map.isFree(q, false) && (!unknown || unknown->isClearAt(map, q, from_vehicle))) {
        *out = q;
      } else if (along <= 6.0 && from_vehicle < kBlind) {
        continue;
      } else {
        // The frontier: look at it (from at least 3 m back, for a bearing).
        if (!have_look) *look = p + std::max(3.0, from_vehicle) * (q - p).normalized();
        known = false;
        break;
      }
      if (!have_look && along >= 4.0) {
        *look = q;
        have_look = true;
      }
    }
    if (known && !have_look) *look = path->points.back();
    // A local goal at the vehicle while the path goes on makes no progress: remember
    // it and try the next direction.
    if (!known && (*out - p).norm() < kBlind) {
      if (!have_fallback) {
        have_fallback = true;
        fallback_goal = *out;
        fallback_look = *look;
      }
      continue;
    }
    *preferred_turn = dist > reach ? turn : 0.0;
    return true;
  }
  // With the unknown-space check, being stuck means: try again without it.
  if (!have_fallback || unknown) return false;
  // Every direction is stuck at the edge of known space: hold there and turn the camera
  // a quarter turn from the frontier, to see more of the surroundings.
  *out = fallback_goal;
  Vec3 side = fallback_look - p;
  side.z() = 0.0;
  *look = p + Eigen::AngleAxisd(0.5 * kPi, Vec3::UnitZ()) * side;
  return true;
}

/// The fallback when the route ahead is blocked and no new one is found: brake along
/// the current velocity at `decel` [m/s^2] (kinematic), then hover.
Route brakingRoute(const Vec3& p, const Vec3& v, const Vec3& e_f_acc, double decel) {
  Route r;
  r.reset(p, v);
  const double speed = v.norm();
  RouteSegment s;
  s.p0 = p;
  s.v0 = v;
  if (speed > 1e-3) {
    s.a0 = -v * (decel / speed);
    s.a_cmd0 = s.a0 - e_f_acc;
    s.duration = speed / decel;
    r.append(s);
    s.p0 = s.position(s.duration);
  }
  s.v0 = Vec3::Zero();
  s.a0 = Vec3::Zero();
  s.a_cmd0 = -e_f_acc;
  s.duration = 1.0;
  r.append(s);
  return r;
}

/// How far [m] the rest of the route (from t0) runs before its first sample that is
/// not free in the map; infinity when it is free to its end.
double freeDistance(const VoxelMap& map, const Route& route, double t0) {
  double along = 0.0;
  Vec3 last = route.sample(t0).p;
  for (double t = t0; t <= route.duration(); t += 0.02) {
    const Vec3 q = route.sample(t).p;
    along += (q - last).norm();
    last = q;
    if (!map.isFree(q, true)) return along;
  }
  return std::numeric_limits<double>::infinity();
}

/// A sliding-window map with the planners that run on it; the demo keeps two, which
/// differ in their inflation only.
struct PlanningLayer {
  PlanningLayer(double inflation, const SearchParams& sp, const GridAstarParams& gap)
      : map(params(inflation)), band(map, kFloor, kCeiling), planner(band, sp), grid(band, gap) {}
  PlanningLayer(const PlanningLayer&) = delete;  // the planners point at `map`
  PlanningLayer& operator=(const PlanningLayer&) = delete;
  static VoxelMapParams params(double inflation) {
    VoxelMapParams mp;
    mp.inflation = inflation;
    return mp;
  }
  VoxelMap map;
  AltitudeBandMap<VoxelMap> band;  ///< What the planners see: the map within [kFloor, kCeiling].
  KinoJss<AltitudeBandMap<VoxelMap>> planner;
  GridAstar<AltitudeBandMap<VoxelMap>> grid;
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
  sp.unknown_is_free = false;  // routes through known free space only (see localGoal)
  GridAstarParams gap;
  gap.heuristic_weight = 2.0;
  gap.max_expansions = 300000;
  // 20 x 20 x 5 m windows at 0.1 m. The main layer's clearance covers the vehicle
  // radius (0.25 m) plus the MPC's tracking error (about 0.15 m at worst here); when a
  // gust has pushed the vehicle inside that margin, the planners run on the rescue
  // layer (the bare radius plus 5 cm) to get out again.
  PlanningLayer main_layer(0.45, sp, gap), rescue_layer(0.3, sp, gap);
  GridPath grid_path;
  Mpc<ResidualModel> gpmpc(MpcOptions{}, pp.quad, gp);
  Mpc<> nmpc(MpcOptions{}, pp.quad);
  const int horizon = gpmpc.options().horizon;

  SearchResult search;
  Route route;
  bool have_route = false;
  const PlanningLayer* route_layer = &main_layer;  // the layer the route is checked on
  double route_t0 = 0.0, last_plan = -1e9, yaw = kPi / 4, yaw_rate = 0.0;
  Vec3 e_f = Vec3::Zero();  // estimated external force [N], world
  Vec3 look = goal;
  double preferred_turn = 0.0;  // see localGoal
  DepthScan scan;
  std::vector<MpcReferencePoint> ref;
  std::vector<Vec2> flown;
  double err_sq = 0.0, err_max = 0.0, min_clearance = 1e9, mpc_time = 0.0, plan_time = 0.0;
  int steps = 0, plans = 0, failed_plans = 0, collisions = 0;
  std::map<std::string, int> failures;
  int rescues = 0, brakes = 0, escapes = 0, escapes_best_effort = 0, relaxed = 0;
  EscapeOptions escape_options;
  escape_options.a_max = sp.a_max;
  bool reached = false;
  const double vehicle_radius = 0.25;
  const UnknownClearance unknown_clearance(vehicle_radius + 0.05, main_layer.map.resolution());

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

    // Replan at 4 Hz, or at once when new obstacles block the route (an escape route
    // starts inside a margin by definition: it is not checked, only replaced).
    const double free_ahead = have_route && route_layer && step % 2 == 0
                                  ? freeDistance(route_layer->map, route, t - route_t0)
                                  : std::numeric_limits<double>::infinity();
    const bool blocked = std::isfinite(free_ahead);
    if (!have_route || t - last_plan >= 0.25 || blocked) {
      KinoState s{p, plant.velocity()};
      Stopwatch sw;
      Vec3 g = goal;
      const bool inside_main = !main_layer.map.isFree(p, true);
      const bool inside_rescue = !rescue_layer.map.isFree(p, true);
      bool have_goal = false, near_unknown = false;
      search.status = Status::kStartInCollision;
      // The main layer first; the rescue layer when the vehicle is inside the main
      // margin, or when the main layer finds nothing (a pocket the vehicle entered on
      // the rescue layer can be closed at the main inflation).
      PlanningLayer* layer = nullptr;
      // On each layer, local goal and route first keep 0.3 m from unknown space; when
      // that finds nothing (at the edge of what the camera can see, or near the
      // window's top), without that margin, as the last resort.
      for (PlanningLayer* candidate : {&main_layer, &rescue_layer}) {
        if (!candidate->map.isFree(p, true)) continue;
        if (candidate == &rescue_layer) ++rescues;
        layer = candidate;
        for (const UnknownClearance* uc : {&unknown_clearance, static_cast<const UnknownClearance*>(nullptr)}) {
          near_unknown = false;
          have_goal = localGoal(layer->map, layer->grid, uc, p, goal, &preferred_turn, &grid_path, &g, &look);
          if (have_goal) layer->planner.search(s, KinoState{g, Vec3::Zero()}, e_f / mass, &search);
          // A route must keep a vehicle radius from unknown space too (it may hide an
          // obstacle the inflation cannot see): refuse it otherwise.
          if (uc && have_goal && search.ok() && !uc->routeIsClear(layer->map, search.route, 0.0)) {
            search.status = Status::kInfeasible;
            near_unknown = true;
          }
          if (have_goal && search.ok()) {
            if (!uc) ++relaxed;
            // Without the unknown margin, or on the rescue layer, obstacles can appear
            // close ahead: fly slowly enough to stop for them (1 m/s: 0.25 m at 2 m/s^2).
            if (!uc || layer == &rescue_layer) search.route = slowedDown(search.route, 1.0);
            break;
          }
        }
        if (have_goal && search.ok()) break;
      }
      ++plans;
      // Only complete routes (ending at rest in known free space) replace the current
      // one: a partial route ends in motion and is not safe to follow to its end.
      if (have_goal && search.ok()) {
        route = search.route;
        route_t0 = t;
        have_route = true;
        route_layer = layer;
      } else {
        ++failed_plans;
        ++failures[inside_rescue  ? std::string("InsideMargin")
                   : near_unknown ? std::string("NearUnknown")
                   : have_goal    ? std::string(toString(search.status))
                                 : std::string("NoLocalGoal")];
        // Keep a blocked route while it is free on the rescue layer for the braking
        // distance (plus 0.5 m): it curves around what it was planned around, a
        // straight brake may not, and the next replan, 0.1 s on, may find a way.
        const double speed = plant.velocity().norm();
        const double free_rescue = blocked ? freeDistance(rescue_layer.map, route, t - route_t0) : free_ahead;
        const bool keep =
            have_route && t - route_t0 < route.duration() && free_rescue >= speed * speed / 4.0 + 0.5;
        EscapeResult escape;
        if (!keep && inside_main) {
          // No route to keep and none can start here, and holding position next to an
          // obstacle under the wind drifts into it: move out to the nearest voxel free
          // on the main layer (else on the rescue layer), away from the obstacle.
          escape = planEscape(main_layer.map, s, e_f / mass, escape_options);
          if (escape.route.empty()) escape = planEscape(rescue_layer.map, s, e_f / mass, escape_options);
          if (opt.trace) {
            std::printf("    escape %s: target %.2f %.2f %.2f, map clearance %.3f -> min %.3f, %d candidates\n",
                        toString(escape.status).data(), escape.target.x(), escape.target.y(), escape.target.z(),
                        escape.start_clearance, escape.min_clearance, escape.candidates);
          }
        }
        if (keep) {
          // Follow the current route on.
        } else if (!escape.route.empty()) {
          route = escape.route;
          route_t0 = t;
          have_route = true;
          route_layer = nullptr;
          ++escapes;
          if (!escape.ok()) ++escapes_best_effort;
        } else {
          route = brakingRoute(p, plant.velocity(), e_f / mass, 2.0);
          route_t0 = t;
          have_route = true;
          route_layer = &rescue_layer;  // the brake only has to keep off the obstacles
          ++brakes;
        }
      }
      plan_time += sw.seconds();
      last_plan = t;
      if (opt.trace) {
        std::printf("t %6.2f p %6.2f %6.2f %5.2f |v| %4.2f clear %.3f inside %d%d %s%s\n", t, p.x(), p.y(), p.z(),
                    plant.velocity().norm(), world.distance(p, 5.0), inside_main, inside_rescue,
                    route_t0 == t ? "new route " : "kept ", (have_goal && search.ok()) ? "planned" : toString(search.status).data());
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
  std::printf("  replans           %d (%d failed), mean search %.2f ms\n", plans, failed_plans,
              1e3 * plan_time / std::max(plans, 1));
  std::printf("  safety            %d replans on the rescue layer, %d escapes from inside a margin (%d best effort), "
              "%d emergency brakes, %d routes without the unknown-space margin\n",
              rescues, escapes, escapes_best_effort, brakes, relaxed);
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
              "min_clearance=%.3f rmse=%.3f replans=%d failed=%d rescues=%d escapes=%d brakes=%d relaxed=%d\n",
              static_cast<unsigned long long>(opt.seed), opt.obstacles, opt.wind.x(), opt.wind.y(), opt.wind.z(),
              opt.nominal ? "nmpc" : "gpmpc", reached ? 1 : 0, collisions, flight_time, min_clearance,
              std::sqrt(err_sq / std::max(steps, 1)), plans, failed_plans, rescues, escapes, brakes, relaxed);
  // 0: goal reached without a collision; 1: a ground-truth collision (a safety
  // failure) or an error; 3: no collision but the goal not reached in the time limit
  // (a liveness failure; ctest reports such a flight as skipped, see examples/CMakeLists.txt).
  if (collisions > 0) return 1;
  return reached ? 0 : 3;
}
