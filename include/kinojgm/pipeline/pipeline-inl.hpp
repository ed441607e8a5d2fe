#pragma once
/// @file
/// Pipeline implementation (included by pipeline.hpp).

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <system_error>
#include <type_traits>

namespace kinojgm {

namespace detail {

inline const PipelineOptions& validatedPipelineOptions(const PipelineOptions& o) {
  if (const Check c = o.validate(); !c) throw std::invalid_argument(c.message());
  return o;
}

inline VoxelMapParams withInflation(VoxelMapParams p, double inflation) {
  p.inflation = inflation;
  return p;
}

}  // namespace detail

template <class Map, class Searcher, class Residual>
Pipeline<Map, Searcher, Residual>::Pipeline(const PipelineOptions& options, const QuadrotorParams& quad,
                                            Residual residual)
    : options_(detail::validatedPipelineOptions(options)),
      quad_(quad),
      main_map_(options.map),
      rescue_map_(detail::withInflation(options.map, options.rescue_inflation)),
      main_band_(main_map_, options.band_min, options.band_max),
      rescue_band_(rescue_map_, options.band_min, options.band_max),
      planner_(main_band_, options.search, options.local),
      rescue_planner_(rescue_band_, options.search, options.local),
      decomposer_(options.corridor),
      mpc_(options.mpc, quad, std::move(residual)),
      estimator_(options.estimator, quad) {}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::reset(const State& x0, double t) {
  if (!x0.allFinite() || !std::isfinite(t)) return Error(Status::kInvalidArgument, "Pipeline::reset: non-finite state or time");
  waitForReplan();  // a cycle in flight is discarded
  cycle_ = Cycle{};
  scans_.clear();
  plan_ = LocalPlan{};
  planned_route_ = false;
  map_time_s_ = map_cpu_s_ = 0.0;
  direct_map_ = StageReport{};
  state_ = x0;
  have_measured_state_ = false;
  last_u_ = Thrusts::Constant(quad_.hoverThrust());
  if (options_.disturbance == DisturbanceSource::kEstimator) {
    if (const Check c = estimator_.initialize(x0, t, last_u_); !c) return c;
  }
  const Quat q(x0(6), x0(7), x0(8), x0(9));
  const Vec3 fwd = q.toRotationMatrix().col(0);
  yaw_ = std::atan2(fwd.y(), fwd.x());
  yaw_rate_ = 0.0;
  e_f_ = e_f_plan_ = e_f_filter_ = Vec3::Zero();
  last_imu_t_ = t;
  planner_.reset();
  rescue_planner_.reset();
  have_route_ = false;
  escape_until_ = -std::numeric_limits<double>::infinity();
  route_.reset(x0.template head<3>());
  route_t0_ = t;
  corridor_ = Corridor{};
  counters_ = Counters{};
  solution_ = nullptr;
  return ok();
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::setGoal(const Vec3& goal) {
  if (!goal.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::setGoal: non-finite goal");
  goal_ = goal;
  have_goal_ = true;
  look_ = goal;
  return ok();
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::addImu(const ImuSample& imu) {
  if (!std::isfinite(imu.t) || !imu.acc_B.allFinite() || !imu.gyro_B.allFinite())
    return Error(Status::kInvalidArgument, "Pipeline::addImu: non-finite sample");
  const State& x = options_.disturbance == DisturbanceSource::kEstimator && !have_measured_state_ &&
                           estimator_.initialized()
                       ? estimator_.state()
                       : state_;
  const Vec3 mu = mpc_.residual().mean(x);  // what the learnt model already explains [m/s^2, world]
  if (options_.disturbance == DisturbanceSource::kEstimator) {
    const Check c = estimator_.propagate(imu, last_u_, mu);
    if (!c) ++counters_.estimator_rejections;
    return c;
  }
  // kImuFilter: the accelerometer minus what the model explains, low-passed.
  const double dt = imu.t - last_imu_t_;
  if (!(dt > 0.0)) return Error(Status::kInvalidArgument, "Pipeline::addImu: samples must be in time order");
  last_imu_t_ = imu.t;
  const Quat q(x(6), x(7), x(8), x(9));
  const Mat3 R = q.normalized().toRotationMatrix();
  const Vec3 measured = R * imu.acc_B - R.col(2) * (last_u_.sum() / quad_.mass) - mu;
  e_f_filter_ += std::min(1.0, dt / options_.imu_filter_time_constant) * (measured - e_f_filter_);
  return ok();
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::addOdometry(const OdometryMeasurement& z) {
  if (options_.disturbance != DisturbanceSource::kEstimator) return z.validate();
  const Check c = estimator_.update(z);
  if (!c) ++counters_.estimator_rejections;
  return c;
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::addDepthScan(const Vec3& origin, const std::vector<Vec3>& points) {
  if (!origin.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::addDepthScan: non-finite origin");
  if (options_.local.latency > 0.0) {
    for (const Vec3& q : points)
      if (!q.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::addDepthScan: non-finite point");
    scans_.push_back(QueuedScan{origin, points});
    return ok();
  }
  Stopwatch sw;
  ThreadCpuStopwatch cpu;
  StageReport r;
  insertScan(origin, points, &r);
  map_time_s_ += sw.seconds();
  map_cpu_s_ += cpu.seconds();
  direct_map_.status = r.status;
  direct_map_.message = r.message;
  direct_map_.time_s += r.time_s;
  return r.status == Status::kOk ? ok() : Error(r.status, r.message);
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::insertScan(const Vec3& origin, const std::vector<Vec3>& points,
                                                   StageReport* report) {
  Stopwatch sw;
  Check result = ok();
  if (const Check c = main_map_.recenter(origin); !c) {
    result = c;
  } else {
    const auto ins = main_map_.insertPointCloud(origin, points);
    if (!ins) result = Error(ins.status(), ins.message());
  }
  rescue_stale_ = true;  // brought up to date when read (syncRescueMap)
  report->status = result.status();
  report->message = result.message();
  report->time_s += sw.seconds();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::syncRescueMap() {
  if (!rescue_stale_) return;
  // Same grid and probabilities by construction (only the inflation differs), so the
  // copy cannot fail; the rescue map is then the map the same scans would have built.
  static_cast<void>(rescue_map_.copyOccupancyFrom(main_map_));
  rescue_stale_ = false;
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::setStateMeasurement(const State& x) {
  if (!x.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::setStateMeasurement: non-finite state");
  state_ = x;
  have_measured_state_ = true;
  return ok();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::decompose(const Route& route, Corridor* corridor, StageReport* report) {
  *corridor = Corridor{};
  *report = StageReport{};
  if (!options_.use_corridors) return;
  Stopwatch sw;
  const Status s = decomposer_.decompose(route, main_map_, corridor);
  report->status = s;
  report->message = s == Status::kOk ? std::string() : decomposer_.message();
  report->time_s = sw.seconds();
  if (s != Status::kOk) *corridor = Corridor{};
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::reference(double t) {
  const int n = mpc_.horizon();
  const double dt = options_.control_period;
  const Vec3 a_ext = e_f_;
  ref_.clear();
  const double t0 = t - route_t0_;
  const double end = route_.duration();
  for (int k = 0; k <= n; ++k) {
    const double tk = std::min(t0 + k * dt, end);
    const RouteSample s = route_.sample(tk);
    const RouteSample s2 = route_.sample(std::min(tk + 0.01, end));
    const Vec3 jerk = tk + 0.01 <= end ? Vec3((s2.a - s.a) / 0.01) : Vec3::Zero();
    const Vec3 v = tk < end ? s.v : Vec3::Zero();
    const Vec3 a = tk < end ? s.a : Vec3::Zero();
    if (k == 0) {
      // Turn the camera towards the look-ahead point at a bounded rate.
      const Vec3 to_look = look_ - s.p;
      if (to_look.head<2>().norm() > 0.5) {
        const double target = std::atan2(to_look.y(), to_look.x());
        const double d = std::remainder(target - yaw_, 2.0 * kPi);
        yaw_rate_ = std::clamp(d / dt, -options_.yaw_rate, options_.yaw_rate);
      } else {
        yaw_rate_ = 0.0;
      }
      yaw_ += yaw_rate_ * dt;
    }
    ref_.push_back(flatReferencePoint(s.p, v, a, jerk, yaw_ + yaw_rate_ * k * dt, yaw_rate_, a_ext));
  }
}

template <class Map, class Searcher, class Residual>
double Pipeline<Map, Searcher, Residual>::measuredHeading() const {
  const Mat3 R = Quat(state_(6), state_(7), state_(8), state_(9)).normalized().toRotationMatrix();
  return std::atan2(R(1, 0), R(0, 0));
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::startCycle(double t, const KinoState& s, const Vec3& e_plan) {
  Cycle& c = cycle_;
  c.active = true;
  c.heading = measuredHeading();
  c.t = t;
  c.t_adopt = t + options_.local.latency;
  c.s = s;
  c.goal = goal_;
  c.have_goal = have_goal_;
  c.e_plan = e_plan;
  c.e_f = e_f_;
  c.scans.swap(scans_);
  scans_.clear();
  c.replanned = c.escaped = c.new_route = c.new_look = c.emergency = c.first_plan = false;
  c.map = c.planner = c.corridor_report = StageReport{};
  c.counters = Counters{};
  c.phase = 0;
  c.next_scan = 0;
  if (options_.replan_thread) {
    try {
      worker_ = std::thread([this] { runCycle(); });
      return;
    } catch (const std::system_error&) {
      // No thread to be had: the same cycle in the steps (the flight does not change).
    }
  }
  // Inline with latency > 0: the phases run in the following steps (advanceCycle).
  if (options_.local.latency <= 0.0) runCycle();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::advanceCycle(bool finish) {
  Cycle& c = cycle_;
  if (worker_.joinable()) return;  // the worker runs the whole cycle
  while (c.phase == 0) {
    cycleInsert(1);  // one scan per step
    if (!finish) return;
  }
  if (c.phase == 1) {
    cycleGoal();
    if (!finish) return;
  }
  if (c.phase == 2) cyclePlan();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::runCycle() {
  cycleInsert(cycle_.scans.size());
  cycleGoal();
  cyclePlan();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::cycleInsert(std::size_t count) {
  // Runs on the worker with replan_thread (as cycleGoal and cyclePlan): touches the
  // maps, the planners, the decomposer, escape_until_, planned_route_ and cycle_'s
  // outputs only.
  Cycle& c = cycle_;
  for (; count > 0 && c.next_scan < c.scans.size(); --count, ++c.next_scan) {
    const QueuedScan& q = c.scans[c.next_scan];
    insertScan(q.origin, q.points, &c.map);
  }
  if (c.next_scan < c.scans.size()) return;
  c.scans.clear();
  c.next_scan = 0;
  c.phase = 1;
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::cycleGoal() {
  Cycle& c = cycle_;
  c.phase = 2;
  c.plan_due = c.have_goal && (!planned_route_ || (c.t >= escape_until_ && planner_.replanDue(c.t)));
  c.prepare_time_s = 0.0;
  if (!c.plan_due) return;
  Stopwatch sw;
  planner_.setCameraHeading(c.heading);
  planner_.prepare(c.t, c.s, c.goal);  // G', for the replan in cyclePlan
  c.prepare_time_s = sw.seconds();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::cyclePlan() {
  Cycle& c = cycle_;
  c.phase = 3;
  if (!c.plan_due) return;
  Stopwatch sw;
  const double t = c.t;
  const KinoState& s = c.s;
  const Vec3& p = s.p;
  planner_.setCameraHeading(c.heading);
  const LocalPlan& plan = planner_.replan(t, s, c.goal, c.e_plan);
  c.replanned = true;
  ++c.counters.replans;
  if (!plan.ok()) ++c.counters.failed_replans;
  c.planner.status = plan.status;
  c.planner.message = plan.message;
  // The planner's contract, checked independently of how it got there (counted).
  if (plan.replaced && !plan.emergency_brake && !planner_.checkSafe(plan.committed, p)) ++c.counters.contract_violations;
  if (plan.emergency_brake) ++c.counters.emergency_brakes;
  if (plan.safe_fallback) ++c.counters.safe_fallbacks;
  c.plan = plan;
  c.first_plan = !planned_route_;
  c.emergency = needsEmergency(plan);
  // With latency > 0 an emergency (a rescue or an escape) is planned when the cycle
  // takes effect, from the state measured then (adoptCycle): planned from the cycle's
  // start state it would begin where the vehicle was one latency ago.
  if (!(c.emergency && options_.local.latency > 0.0)) {
    chooseRoute(t, s, c.e_f, &c);
  } else {
    // The rescue map is read by most emergencies and the maps do not change before the
    // cycle takes effect: bring it up to date here (on the worker, if there is one).
    syncRescueMap();
  }
  planned_route_ = true;
  if (plan.ok()) {
    c.look = plan.look;
    c.new_look = true;
  }
  c.planner.time_s = c.prepare_time_s + sw.seconds();
}

template <class Map, class Searcher, class Residual>
bool Pipeline<Map, Searcher, Residual>::needsEmergency(const LocalPlan& plan) const {
  return needsRescue(plan) || plan.emergency_brake ||
         (!plan.ok() && planner_.committedIsBrake());
}

template <class Map, class Searcher, class Residual>
bool Pipeline<Map, Searcher, Residual>::needsRescue(const LocalPlan& plan) {
  return !plan.ok() && (plan.status == Status::kStartInCollision ||
                        (plan.status == Status::kNoPath && plan.stats.guide_status == Status::kNoPath));
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::chooseRoute(double t, const KinoState& s, const Vec3& e_f, Cycle* cycle) {
  Cycle& c = *cycle;
  auto useRoute = [&](const Route& route, double t0, bool with_corridor) {
    c.route = route;
    c.route_t0 = t0;
    c.new_route = true;
    c.corridor = Corridor{};
    if (!with_corridor) return;
    decompose(c.route, &c.corridor, &c.corridor_report);
    if (c.corridor_report.status != Status::kOk) ++c.counters.corridor_failures;
  };
  bool adopted = false;
  const LocalPlan& plan = c.plan;
  const Vec3& p = s.p;
  if (needsRescue(plan)) {
    // Inside the main margin, or enclosed by it: plan out on the rescue map, from the
    // measured state.
    syncRescueMap();
    rescue_planner_.reset();
    rescue_planner_.setCameraHeading(c.heading);
    const LocalPlan& rescue = rescue_planner_.replan(t, s, c.goal, c.e_plan);
    if (rescue.ok()) {
      useRoute(rescue.committed, rescue.t_start, true);
      restartPlanner(c);
      escape_until_ = t + options_.local.min_replan_period;
      ++c.counters.rescues;
      adopted = true;
      c.look = rescue.look;
      c.new_look = true;
    }
  }
  if (!adopted && (plan.emergency_brake || (!plan.ok() && planner_.committedIsBrake()))) {
    // No safe route: rather than the planner's emergency brake (along the blocked route
    // or straight), move to the nearest voxel free in the band, never closer to an
    // obstacle than now; inside the margin (or outside the band) even a best-effort
    // escape beats holding there in wind.
    EscapeResult escape = planEscape(main_band_, s, e_f, options_.escape);
    if (escape.route.empty()) {
      syncRescueMap();
      escape = planEscape(rescue_band_, s, e_f, options_.escape);
    }
    const bool inside = !main_band_.isFree(p, true);
    if (!escape.route.empty() && (escape.ok() || inside)) {
      useRoute(escape.route, t, false);  // an escape starts inside a margin by definition: no corridor
      restartPlanner(c);
      escape_until_ = t + options_.escape.min_duration;
      ++c.counters.escapes;
      c.escaped = adopted = true;
    }
  }
  if (!adopted && (plan.replaced || c.first_plan)) useRoute(plan.committed, plan.t_start, true);
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::restartPlanner(const Cycle& c) {
  // After an escape or a rescue the main planner starts afresh. At latency 0 its next
  // plan starts from the state measured then, where it takes effect; with a latency it
  // starts on the emergency route one latency ahead, where the vehicle will be.
  if (options_.local.latency > 0.0)
    planner_.follow(c.route, c.route_t0);
  else
    planner_.reset();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::adoptCycle(double t, const KinoState& s) {
  waitForReplan();
  Cycle& c = cycle_;
  c.active = false;
  if (c.emergency && options_.local.latency > 0.0) {
    // The rescue or escape this cycle's plan calls for, from the state measured now.
    Stopwatch sw;
    c.heading = measuredHeading();
    chooseRoute(t, s, e_f_, &c);
    c.planner.time_s += sw.seconds();
  }
  PipelineStep& out = out_;
  if (options_.local.latency > 0.0) out.map = c.map;
  if (c.replanned) {
    out.replanned = true;
    out.planner = c.planner;
    out.escaped = c.escaped;
    plan_ = c.plan;
    have_route_ = true;
  }
  if (c.new_route) {
    route_ = c.route;
    route_t0_ = c.route_t0;
    corridor_ = c.corridor;
    out.corridor = c.corridor_report;
  }
  if (c.new_look) look_ = c.look;
  const Counters& d = c.counters;
  Counters& n = counters_;
  n.replans += d.replans;
  n.failed_replans += d.failed_replans;
  n.emergency_brakes += d.emergency_brakes;
  n.escapes += d.escapes;
  n.safe_fallbacks += d.safe_fallbacks;
  n.contract_violations += d.contract_violations;
  n.corridor_failures += d.corridor_failures;
  n.mpc_failures += d.mpc_failures;
  n.estimator_rejections += d.estimator_rejections;
  n.rescues += d.rescues;
}

template <class Map, class Searcher, class Residual>
const PipelineStep& Pipeline<Map, Searcher, Residual>::step(double t) {
  Stopwatch total;
  ThreadCpuStopwatch total_cpu;
  PipelineStep& out = out_;
  out.replanned = out.escaped = false;
  out.map = direct_map_;  // the scans inserted since the last step (latency 0)
  direct_map_ = StageReport{};
  out.planner = StageReport{};
  out.mpc = StageReport{};
  out.estimator = StageReport{};

  // The state and the disturbance.
  Vec3 e = Vec3::Zero();
  if (options_.disturbance == DisturbanceSource::kEstimator) {
    const Check h = estimator_.health();
    out.estimator.status = h.status();
    out.estimator.message = h.message();
    if (h) {
      if (!have_measured_state_) state_ = estimator_.state();
      e = estimator_.externalAcceleration();
    }
  } else {
    e = e_f_filter_;
  }
  e_f_ = options_.disturbance_aware_control ? e : Vec3::Zero();
  e_f_plan_ += std::min(1.0, options_.control_period / 0.5) * (e - e_f_plan_);
  const Vec3 e_plan = options_.disturbance_aware_planning ? e_f_plan_ : Vec3::Zero();
  out.e_f = e_f_;
  const Vec3 p = state_.template head<3>();
  const Vec3 v = state_.template segment<3>(3);

  // The planning cycle: adopt the one in flight when it takes effect, start the next.
  if (cycle_.active) {
    const bool due = t >= cycle_.t_adopt - 1e-9;
    advanceCycle(due);  // inline: the cycle's next phase, all that is left when due
    if (due) adoptCycle(t, KinoState{p, v});
  }
  if (!cycle_.active) {
    startCycle(t, KinoState{p, v}, e_plan);
    if (options_.local.latency <= 0.0) adoptCycle(t, KinoState{p, v});  // takes effect at once
  }
  if (!have_route_) {  // no route yet: hover where it is
    route_.reset(p);
    route_t0_ = t;
  }

  // Track.
  Stopwatch sw;
  reference(t);
  out.reference = ref_.front();
  static_cast<void>(mpc_.setReference(ref_));
  mpc_.clearPolytopes();
  if (!corridor_.empty()) {
    for (int k = 1; k <= mpc_.horizon(); ++k) {
      const double tk = t + k * options_.control_period - route_t0_;
      const Vec3 pk = ref_[static_cast<std::size_t>(k)].p;
      const Polytope* poly = corridor_.polytopeAt(tk, &pk);
      if (poly) static_cast<void>(mpc_.setPolytope(k, poly->A, poly->b));
    }
  }
  const MpcSolution& sol = mpc_.step(state_, quad_.mass * e_f_);
  solution_ = &sol;
  out.mpc.status = sol.status;
  out.mpc.message = sol.message;
  out.mpc.time_s = sw.seconds();
  if (sol.status != Status::kOk) ++counters_.mpc_failures;
  out.thrusts = sol.u0;
  last_u_ = sol.u0;
  out.step_time_s = total.seconds() + map_time_s_;  // with the scans inserted since the last step
  out.step_cpu_s = total_cpu.seconds() + map_cpu_s_;
  map_time_s_ = map_cpu_s_ = 0.0;
  have_measured_state_ = false;
  return out;
}

}  // namespace kinojgm
