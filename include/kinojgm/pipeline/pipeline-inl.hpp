#pragma once
/// @file
/// Pipeline implementation (included by pipeline.hpp).

#include <algorithm>
#include <cmath>
#include <stdexcept>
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
  Stopwatch sw;
  if (!origin.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::addDepthScan: non-finite origin");
  Check result = ok();
  for (VoxelMap* m : {&main_map_, &rescue_map_}) {
    if (const Check c = m->recenter(origin); !c) {
      result = c;
      continue;
    }
    const auto ins = m->insertPointCloud(origin, points);
    if (!ins) result = Error(ins.status(), ins.message());
  }
  out_.map.status = result.status();
  out_.map.message = result.message();
  out_.map.time_s += sw.seconds();
  return result;
}

template <class Map, class Searcher, class Residual>
Check Pipeline<Map, Searcher, Residual>::setStateMeasurement(const State& x) {
  if (!x.allFinite()) return Error(Status::kInvalidArgument, "Pipeline::setStateMeasurement: non-finite state");
  state_ = x;
  have_measured_state_ = true;
  return ok();
}

template <class Map, class Searcher, class Residual>
void Pipeline<Map, Searcher, Residual>::updateCorridor() {
  corridor_ = Corridor{};
  if (!options_.use_corridors) {
    out_.corridor = StageReport{};
    return;
  }
  Stopwatch sw;
  const Status s = decomposer_.decompose(route_, main_map_, &corridor_);
  out_.corridor.status = s;
  out_.corridor.message = s == Status::kOk ? std::string() : decomposer_.message();
  out_.corridor.time_s = sw.seconds();
  if (s != Status::kOk) {
    ++counters_.corridor_failures;
    corridor_ = Corridor{};
  }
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
const PipelineStep& Pipeline<Map, Searcher, Residual>::step(double t) {
  Stopwatch total;
  PipelineStep& out = out_;
  out.replanned = out.escaped = false;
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

  // Replan when due.
  if (have_goal_ && (!have_route_ || (t >= escape_until_ && planner_.replanDue(t)))) {
    Stopwatch sw;
    const KinoState s{p, v};
    const LocalPlan& plan = planner_.replan(t, s, goal_, e_plan);
    out.replanned = true;
    ++counters_.replans;
    if (!plan.ok()) ++counters_.failed_replans;
    out.planner.status = plan.status;
    out.planner.message = plan.message;
    if (plan.replaced && !plan.emergency_brake && !planner_.checkSafe(plan.committed, p)) ++counters_.contract_violations;
    if (plan.emergency_brake) ++counters_.emergency_brakes;
    if (plan.safe_fallback) ++counters_.safe_fallbacks;
    bool adopted = false;
    if (!plan.ok() && plan.status == Status::kStartInCollision) {
      // Inside the main margin: plan out on the rescue map, from the measured state.
      rescue_planner_.reset();
      const LocalPlan& rescue = rescue_planner_.replan(t, s, goal_, e_plan);
      if (rescue.ok()) {
        route_ = rescue.committed;
        route_t0_ = rescue.t_start;
        planner_.reset();  // the main planner starts from the measured state again
        escape_until_ = t + options_.local.min_replan_period;
        ++counters_.rescues;
        adopted = true;
        look_ = rescue.look;
        updateCorridor();
      }
    }
    if (!adopted && (plan.emergency_brake || (!plan.ok() && planner_.committedIsBrake()))) {
      // No safe route: rather than the planner's straight brake, move to the nearest
      // voxel free in the band, never closer to an obstacle than now; inside the margin
      // (or outside the band) even a best-effort escape beats holding there in wind.
      EscapeResult escape = planEscape(main_band_, s, e_f_, options_.escape);
      if (escape.route.empty()) escape = planEscape(rescue_band_, s, e_f_, options_.escape);
      const bool inside = !main_band_.isFree(p, true);
      if (!escape.route.empty() && (escape.ok() || inside)) {
        route_ = escape.route;
        route_t0_ = t;
        planner_.reset();  // the next replan starts from the measured state
        escape_until_ = t + options_.escape.min_duration;
        ++counters_.escapes;
        out.escaped = adopted = true;
        corridor_ = Corridor{};  // an escape starts inside a margin by definition
      }
    }
    if (!adopted && (plan.replaced || !have_route_)) {
      route_ = plan.committed;
      route_t0_ = plan.t_start;
      out.planner.time_s = sw.seconds();
      updateCorridor();
    }
    have_route_ = true;
    if (plan.ok()) look_ = plan.look;
    if (out.planner.time_s == 0.0) out.planner.time_s = sw.seconds();
  } else if (!have_route_) {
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
  out.step_time_s = total.seconds() + out.map.time_s;
  out.map.time_s = 0.0;  // the scans since the last step were counted in this one
  have_measured_state_ = false;
  return out;
}

}  // namespace kinojgm
