#pragma once
/// @file
/// Pipeline: the KinoJGM system composed, with no middleware and no threads (unless
/// `replan_thread` asks for one worker, see "Replan timing"):
///
///   addDepthScan -> VoxelMap (recentred on the vehicle, seen through the altitude
///   band; a second inflation for rescues, copied from it only when it is read)
///   -> LocalPlanner<Searcher> (whole / safe / committed routes, e_f-aware search)
///   -> CorridorDecomposer (polytopes along the committed route) -> Mpc<Residual>
///   (GP-MPC, or the NMPC with NoResidual) -> rotor thrusts;
///   addImu / addOdometry -> ExternalForceEstimator (state and e_f, the paper's
///   VID-Fusion role; its dynamics include the residual's prediction, so e_f is what
///   the learnt model does not explain and the two do not count drag twice).
///
/// Call order per control period: the sensor inputs as they arrive (each validated,
/// timestamped, in time order), then step(t). step() starts a replan when the local
/// planner says it is due (LocalPlanner::replanDue: near the commit point, after
/// local.max_replan_period, or at once when the committed route is blocked); a replan
/// (local planner, then the corridor of its committed route) started at t takes effect
/// at the first step at or after t + local.latency, and step() runs one MPC real-time
/// iteration on the reference sampled from the route it tracks.
///
/// **Replan timing** (FASTER's scheme, a planning thread beside the control thread):
/// the map updates and the planning decisions run in *planning cycles*. A cycle
/// started at step t inserts the depth scans that arrived since the last cycle, asks
/// the local planner whether a replan is due and runs it (with the rescue, escape and
/// brake decisions below and the corridor of the new route), all from the inputs of t
/// (state, goal, e_f); what it decided takes effect at the first step at or after
/// t + local.latency, and the next cycle starts there. The one exception: with
/// local.latency > 0, a plan that calls for a rescue or an escape has that emergency
/// route planned in the step where the cycle takes effect, from the state measured
/// then (planned from t's state it would start where the vehicle was one latency
/// earlier). That rare step pays for the rescue or escape planning on the control
/// thread, also with `replan_thread` (the rescue map's copy from the main map, 2-2.5 ms
/// once it has been copied before, is done in the cycle beforehand): on the demo flight
/// at latency 0.2 s up to 6.8 ms of control-thread CPU with the worker; inline, where
/// that step also runs the rest of the cycle's replan and the copy, 5-17 ms. After an
/// emergency route the main planner follows it (LocalPlanner::follow), so its next
/// plan starts on that route one latency ahead. With local.latency = 0 a cycle
/// runs in every step and takes effect at once (scans are inserted when they arrive).
/// With local.latency > 0 the planner plans from where the committed route will be at
/// t + latency (the new committed route keeps the old one up to there, so the switch
/// is seamless); with `replan_thread` the cycle runs on a worker thread meanwhile, which
/// takes the map and the planning out of the control step (step() then costs the
/// estimator and the MPC), and without it the cycle's work is spread over the steps
/// until it takes effect, one part per step: each queued scan goes into the maps in a
/// step of its own, then G' is chosen (LocalPlanner::prepare, the guide searches), and
/// the rest of the replan runs in the step where the cycle takes effect; what is left
/// when fewer steps remain runs there too. With scans at 10 Hz and control at 20 Hz,
/// latency = 4 control periods gives every part its own step (2 scans, the guide, the
/// rest), so no step pays for two. Both give the same
/// flight bit for bit: the cycle's inputs are fixed when it starts and nothing depends
/// on when its phases run (step() waits for the worker at the adoption time if it is
/// late). The maps and the planners belong to the cycle: read map() and planner() only
/// after waitForReplan() (or when replanInFlight() is false); plan() is the adopted
/// plan and may be read at any time.
///
/// **What the vehicle does when a stage fails** (one place, tested in pipeline_test):
/// - map: a scan that cannot be inserted (origin outside the window, NaN points) is
///   refused with its Status; the map keeps what it had.
/// - estimator: an IMU sample or fix it refuses is reported and dropped; while it is
///   not healthy (diverged, or never initialised) step() tracks with the last good
///   state and e_f = 0 and reports the estimator stage's error.
/// - planner: a failed replan keeps the committed route (it ends at rest in known free
///   space); a blocked committed route is replaced by a safe route from the plan start;
///   when the vehicle is inside the main margin (kStartInCollision), or the main
///   margins enclose it (the guide finds no path to any target: a passage it came
///   through narrowed as the map grew; seed 68 [0,2,0] held 35 s in such a pocket), the
///   same planner on the rescue map (rescue_inflation) plans from the measured state,
///   and only when neither finds a route, by an escape to the nearest free voxel in the band
///   (local/escape.hpp: never closer to an obstacle than now), else the planner's
///   emergency brake; both are counted.
/// - corridor: a decomposition that fails leaves the MPC unconstrained for that route
///   (reported); the committed route is known free at the map's inflation anyway.
/// - MPC: a step that does not converge applies its fallback command (the MPC's own
///   shifted plan or hover thrust, see MpcSolution::fallback), reported.
///
/// Determinism: with work-bounded searches (SearchParams::time_budget = 0, the
/// default here) no decision depends on wall-clock time; the same inputs give the same
/// outputs on one machine. Across machines, glibc's run-time choice of FMA / AVX2
/// variants of exp / log / sin / cos changes the last bits, which a closed loop
/// amplifies: identical flights across machines would need a fixed libm (see the
/// soak's masked runs).
///
/// Template parameters: `Map` (VoxelMap), `Searcher` (KinoJss or KinoRs on the band
/// view), `Residual` (ResidualModel, or NoResidual for the NMPC). The options' planner
/// and controller fields name the same choice for runFlight(), which instantiates the
/// matching Pipeline.

#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/timing.hpp"
#include "kinojgm/corridor/corridor.hpp"
#include "kinojgm/corridor/corridor_decomposer.hpp"
#include "kinojgm/estimation/external_force_estimator.hpp"
#include "kinojgm/estimation/odometry_measurement.hpp"
#include "kinojgm/local/altitude_band.hpp"
#include "kinojgm/local/escape.hpp"
#include "kinojgm/local/local_planner.hpp"
#include "kinojgm/map/voxel_map.hpp"
#include "kinojgm/model/quadrotor_model.hpp"
#include "kinojgm/mpc/mpc.hpp"
#include "kinojgm/pipeline/pipeline_options.hpp"
#include "kinojgm/search/kino_jss.hpp"
#include "kinojgm/sim/imu.hpp"

namespace kinojgm {

/// One stage's outcome in a step.
struct StageReport {
  Status status{Status::kOk};
  std::string message;
  double time_s{0.0};  ///< Wall time [s] (reported, never decided on).
};

/// What step() returns.
struct PipelineStep {
  Eigen::Vector4d thrusts{Eigen::Vector4d::Zero()};  ///< Rotor thrusts to apply [N].
  MpcReferencePoint reference{};                     ///< The reference of the current stage.
  Vec3 e_f{Vec3::Zero()};                            ///< Disturbance estimate used [m/s^2].
  bool replanned{false};                             ///< A replan took effect in this step.
  bool escaped{false};                               ///< An escape route was adopted.
  /// map: the scans inserted for this step (latency 0: since the last step; otherwise
  /// those of the cycle that took effect here); planner, corridor: the replan that took
  /// effect here.
  StageReport map, estimator, planner, corridor, mpc;
  double step_time_s{0.0};                           ///< Wall time of step() [s], with the scans inserted since the last one.
  double step_cpu_s{0.0};                            ///< The same, CPU time of the calling thread [s].
};

template <class Map = VoxelMap, class Searcher = KinoJss<AltitudeBandMap<Map>>, class Residual = ResidualModel>
class Pipeline {
 public:
  using Band = AltitudeBandMap<Map>;
  using State = QuadrotorModel<double>::State;
  using Thrusts = Eigen::Vector4d;

  /// @throws std::invalid_argument with PipelineOptions::validate()'s message (as the
  /// modules' constructors).
  Pipeline(const PipelineOptions& options, const QuadrotorParams& quad, Residual residual = Residual{});
  Pipeline(const Pipeline&) = delete;  // the planners point at the maps
  Pipeline& operator=(const Pipeline&) = delete;
  ~Pipeline() { waitForReplan(); }

  /// Starts at state x0 (hover thrusts assumed) at time t with the estimator initialised
  /// there. kInvalidArgument for a non-finite state.
  Check reset(const State& x0, double t);
  /// The terminal goal G. kInvalidArgument when not finite.
  Check setGoal(const Vec3& goal);
  /// An IMU sample (propagates the estimator with the last commanded thrusts).
  Check addImu(const ImuSample& imu);
  /// A pose (and optionally velocity) fix for the estimator.
  Check addOdometry(const OdometryMeasurement& z);
  /// A depth scan in the world frame: the maps recentre on `origin` and insert it. With
  /// local.latency > 0 the scan is queued (copied) for the next planning cycle and its
  /// insertion status is reported in the map stage of the step where that cycle takes
  /// effect; kInvalidArgument at once for a non-finite origin or point.
  Check addDepthScan(const Vec3& origin, const std::vector<Vec3>& points);
  /// A full-state measurement (motion capture, or the simulator's truth): step() then
  /// tracks from it instead of the estimator's state (e_f still comes from the source
  /// chosen in the options).
  Check setStateMeasurement(const State& x);
  /// One control period at time t.
  const PipelineStep& step(double t);
  /// A planning cycle was started and has not taken effect yet.
  bool replanInFlight() const { return cycle_.active; }
  /// Waits until the worker (if any) has finished the cycle in flight; its result
  /// still takes effect at its adoption time. After this, planner() and map() may be
  /// read until the next step().
  void waitForReplan() {
    if (worker_.joinable()) worker_.join();
  }

  // ---- what it holds ----
  const PipelineOptions& options() const { return options_; }
  const VoxelMap& map() const { return main_map_; }
  const LocalPlanner<Band, Searcher>& planner() const { return planner_; }
  const LocalPlan& plan() const { return plan_; }  ///< The last replan that took effect.
  const Route& route() const { return route_; }  ///< What the MPC tracks now.
  double routeStart() const { return route_t0_; }
  const Corridor& corridor() const { return corridor_; }
  const MpcSolution* lastSolution() const { return solution_; }
  const ExternalForceEstimator& estimator() const { return estimator_; }
  const State& state() const { return state_; }  ///< The state step() tracked from.
  const Residual& residual() const { return mpc_.residual(); }  ///< The learnt model (or NoResidual).
  const Vec3& disturbance() const { return e_f_; }

  /// Counters over the flight.
  struct Counters {
    int replans{0}, failed_replans{0}, emergency_brakes{0}, escapes{0}, safe_fallbacks{0}, contract_violations{0};
    int corridor_failures{0}, mpc_failures{0}, estimator_rejections{0}, rescues{0};
  };
  const Counters& counters() const { return counters_; }

 private:
  void reference(double t);
  /// Decomposes `route` into `*corridor` (empty unless use_corridors), reporting to `*report`.
  void decompose(const Route& route, Corridor* corridor, StageReport* report);
  void insertScan(const Vec3& origin, const std::vector<Vec3>& points, StageReport* report);
  /// Brings rescue_map_ up to date from main_map_ (VoxelMap::copyOccupancyFrom) if a
  /// scan went in since; the cycle's part, called before the rescue map is read.
  void syncRescueMap();
  /// Yaw of the measured attitude's x axis (the camera's optical axis) [rad].
  double measuredHeading() const;
  void startCycle(double t, const KinoState& s, const Vec3& e_plan);
  void runCycle();  // the worker's part: maps, planners, decomposer, nothing of the control side
  /// The cycle's phases: the queued scans into the maps (`count` of them, the next
  /// ones); whether a replan is due and, if so, its G' (LocalPlanner::prepare); the rest
  /// of the replan.
  void cycleInsert(std::size_t count);
  void cycleGoal();
  void cyclePlan();
  /// Inline (no worker): runs the cycle's next phase, or every phase left when `finish`.
  void advanceCycle(bool finish);
  /// Applies the cycle's decisions at time t (state s): with latency > 0 this is also
  /// where an emergency route (rescue or escape) is planned, from s.
  void adoptCycle(double t, const KinoState& s);
  /// True when `plan` calls for a rescue (needsRescue) or an escape (the planner's
  /// emergency brake, or a failed replan on a braking route).
  bool needsEmergency(const LocalPlan& plan) const;
  /// True when `plan` failed because the main map has no way out of where the vehicle
  /// is: its start is inside the main margin (kStartInCollision, also on the margin's
  /// edge, LocalPlannerOptions::edge_rest_speed), or the guide found no path to any
  /// target (kNoPath with guide_status kNoPath: the main margins enclose the vehicle).
  static bool needsRescue(const LocalPlan& plan);
  /// The route a plan leads to (a rescue, an escape or the plan's committed route),
  /// decided at time t from state s with disturbance e_f, into *cycle.
  struct Cycle;
  void chooseRoute(double t, const KinoState& s, const Vec3& e_f, Cycle* cycle);
  /// The main planner after an escape or a rescue route (c.route): reset, or with a
  /// latency, following that route (LocalPlanner::follow).
  void restartPlanner(const Cycle& c);

  struct QueuedScan {
    Vec3 origin;
    std::vector<Vec3> points;
  };
  /// One planning cycle (see "Replan timing"): its inputs, fixed when it starts, and
  /// what it decided, applied when it takes effect.
  struct Cycle {
    bool active{false};
    int phase{0};  ///< 0 started, 1 scans inserted, 2 G' chosen, 3 planned.
    std::size_t next_scan{0};  ///< Scans inserted so far (phase 0).
    bool plan_due{false};
    double prepare_time_s{0.0};
    double t{0.0}, t_adopt{0.0};
    KinoState s{};
    Vec3 goal{Vec3::Zero()};
    bool have_goal{false};
    Vec3 e_plan{Vec3::Zero()}, e_f{Vec3::Zero()};
    double heading{0.0};  ///< The camera's yaw (the measured attitude's) for the planners.
    std::vector<QueuedScan> scans;
    // What it decided.
    bool replanned{false}, escaped{false}, new_route{false}, new_look{false};
    bool emergency{false};   ///< The plan calls for a rescue or an escape (needsEmergency).
    bool first_plan{false};  ///< No route had been planned before this plan.
    Route route;
    double route_t0{0.0};
    Corridor corridor;
    Vec3 look{Vec3::Zero()};
    LocalPlan plan;
    StageReport map, planner, corridor_report;
    Counters counters;
  };

  PipelineOptions options_;
  QuadrotorParams quad_;
  VoxelMap main_map_;
  /// The main map's occupancy at the rescue inflation; only read on a rescue or an
  /// escape, so it is copied from the main map then instead of fed every scan.
  VoxelMap rescue_map_;
  bool rescue_stale_{true};
  Band main_band_;
  Band rescue_band_;
  LocalPlanner<Band, Searcher> planner_;
  /// The same planner on the rescue map: when a gust or a newly seen obstacle puts the
  /// vehicle inside the main margin, it plans a safe way out with the bare clearance.
  LocalPlanner<Band, Searcher> rescue_planner_;
  CorridorDecomposer<Map> decomposer_;
  Mpc<Residual> mpc_;
  ExternalForceEstimator estimator_;
  PipelineStep out_;
  Counters counters_;
  Corridor corridor_;
  Route route_;
  double route_t0_{0.0};
  bool have_route_{false};
  Vec3 goal_{Vec3::Zero()};
  bool have_goal_{false};
  State state_{State::Zero()};
  bool have_measured_state_{false};
  Thrusts last_u_{Thrusts::Zero()};
  Vec3 e_f_{Vec3::Zero()};        ///< For the MPC [m/s^2].
  Vec3 e_f_plan_{Vec3::Zero()};   ///< Low-passed, for the planner [m/s^2].
  Vec3 e_f_filter_{Vec3::Zero()}; ///< kImuFilter's estimate [m/s^2].
  double last_imu_t_{-1.0};
  double yaw_{0.0}, yaw_rate_{0.0};
  double map_time_s_{0.0}, map_cpu_s_{0.0};  ///< Scans inserted since the last step (latency 0) [s].
  StageReport direct_map_;                   ///< Their report.
  Vec3 look_{Vec3::Zero()};
  std::vector<MpcReferencePoint> ref_;
  const MpcSolution* solution_{nullptr};
  Cycle cycle_;
  std::thread worker_;
  std::vector<QueuedScan> scans_;  ///< For the next cycle.
  LocalPlan plan_;
  // The cycle's own state (see runCycle).
  bool planned_route_{false};
  double escape_until_{-std::numeric_limits<double>::infinity()};
};

}  // namespace kinojgm

#include "kinojgm/pipeline/pipeline-inl.hpp"
