// Tests of pipeline/pipeline.hpp and sim/flight_runner.hpp: closed-loop flights with
// the ground truth as the reference (success, no collision, the planner's contract),
// determinism (the same flight twice gives the same log bit for bit), the failure
// handling and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "kinojgm/pipeline/pipeline.hpp"
#include "kinojgm/sim/flight_runner.hpp"

namespace kinojgm {
namespace {

/// A short flight: 20 m through 149 trunks in the paper's first wind.
FlightScenario shortScenario(std::uint64_t seed) {
  FlightScenario s = FlightScenario::forestScenario(149, seed, Vec3(0.0, 2.0, 0.0));
  s.start = Vec3(-10, -10, 1.5);
  s.goal = Vec3(4, 4, 1.5);
  s.time_limit = 40.0;
  return s;
}

TEST(Pipeline, NmpcFliesAShortForestFlightWithoutCollisionOrContractViolation) {
  PipelineOptions o = kinojgmPreset();
  o.controller = ControllerKind::kNmpc;
  const Result<FlightResult> r = runFlight(shortScenario(2), o);
  ASSERT_TRUE(r) << r.message();
  EXPECT_TRUE(r->success) << r->reason << " after " << r->flight_time << " s";
  EXPECT_EQ(r->collision_steps, 0);
  EXPECT_GT(r->min_clearance, o.vehicle_radius);
  EXPECT_EQ(r->contract_violations, 0);
  EXPECT_LT(r->error_rmse, 0.2) << "the MPC tracks the committed route";
  ASSERT_FALSE(r->log.empty());
  EXPECT_NEAR(r->log.front().t, 0.0, 1e-12);
}

TEST(Pipeline, KinojgmPresetWithCorridorsAndTheEstimatorReachesTheGoal) {
  const Result<FlightResult> r = runFlight(shortScenario(3), kinojgmPreset());
  ASSERT_TRUE(r) << r.message();
  EXPECT_TRUE(r->success) << r->reason;
  EXPECT_EQ(r->contract_violations, 0);
  int with_corridor = 0;
  for (const FlightLogSample& s : r->log) with_corridor += s.corridor_faces > 0;
  EXPECT_GT(with_corridor, static_cast<int>(r->log.size()) / 2) << "the MPC is constrained most of the flight";
  // The estimate follows what the model does not explain (truth includes the 20 Hz noise).
  EXPECT_LT(r->e_f_rmse, 0.8);
}

TEST(Pipeline, TheSameFlightTwiceGivesTheSameLogBitForBit) {
  FlightScenario s = shortScenario(4);
  s.time_limit = 8.0;
  const PipelineOptions o = wu2021Preset();
  const Result<FlightResult> a = runFlight(s, o), b = runFlight(s, o);
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->log.size(), b->log.size());
  for (std::size_t i = 0; i < a->log.size(); ++i) {
    ASSERT_EQ(a->log[i].p, b->log[i].p) << "sample " << i;
    ASSERT_EQ(a->log[i].p_ref, b->log[i].p_ref) << "sample " << i;
    ASSERT_EQ(a->log[i].e_f_est, b->log[i].e_f_est) << "sample " << i;
  }
  EXPECT_EQ(a->replans, b->replans);
}

TEST(Pipeline, AReplanOnTheWorkerThreadGivesTheSameFlightAsInTheStep) {
  // The replan timing contract: a replan started at t takes effect at t + latency
  // whether it ran on the worker or, spread over the steps, inline, so the flights
  // agree bit for bit (the cycle's inputs are fixed at its start, scans are queued
  // meanwhile).
  FlightScenario s = shortScenario(3);
  s.time_limit = 12.0;
  s.record = true;  // the runner reads plan() and map() on replan steps
  PipelineOptions in_step = kinojgmPreset();
  in_step.local.latency = 0.1;
  PipelineOptions threaded = in_step;
  threaded.replan_thread = true;
  const Result<FlightResult> a = runFlight(s, in_step), b = runFlight(s, threaded);
  ASSERT_TRUE(a && b) << a.message() << b.message();
  ASSERT_EQ(a->log.size(), b->log.size());
  int replanned = 0;
  for (std::size_t i = 0; i < a->log.size(); ++i) {
    ASSERT_EQ(a->log[i].p, b->log[i].p) << "sample " << i;
    ASSERT_EQ(a->log[i].p_ref, b->log[i].p_ref) << "sample " << i;
    ASSERT_EQ(a->log[i].replanned, b->log[i].replanned) << "sample " << i;
    replanned += a->log[i].replanned;
  }
  EXPECT_EQ(a->replans, b->replans);
  EXPECT_GT(replanned, 5);
  EXPECT_EQ(a->record.replans.size(), b->record.replans.size());
  // A replan takes effect one latency after it starts: never in the step that starts it.
  const double period = in_step.control_period;
  const std::size_t lag = static_cast<std::size_t>(std::lround(in_step.local.latency / period));
  for (std::size_t i = 0; i + lag < a->log.size() && i < lag; ++i) EXPECT_FALSE(a->log[i].replanned) << "sample " << i;
}

TEST(Pipeline, InlineCyclesInsertTheScansAndPlanInDifferentSteps) {
  // Without the worker, a cycle with latency two periods inserts its scans in the step
  // after it starts and plans in the step where it takes effect, so no step pays for
  // both (the flight is the worker's, bit for bit: the test above).
  PipelineOptions o = wu2021Preset();
  o.local.latency = 0.1;
  Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual> p(o, QuadrotorParams{});
  ASSERT_TRUE(p.reset(QuadrotorModel<double>::hoverState(Vec3(0, 0, 1.5)), 0.0));
  ASSERT_TRUE(p.setGoal(Vec3(8, 0, 1.5)));
  std::vector<Vec3> wall;
  for (double y = -1.0; y <= 1.0; y += 0.05)
    for (double z = 1.0; z <= 2.0; z += 0.05) wall.emplace_back(3.02, y, z);
  const Vec3 in_wall(3.02, 0.0, 1.5);
  ASSERT_TRUE(p.addDepthScan(Vec3(0, 0, 1.5), wall));
  EXPECT_TRUE(p.map().isFree(in_wall, true));  // queued for the next cycle

  EXPECT_FALSE(p.step(0.0).replanned);  // the cycle starts: nothing done yet
  EXPECT_TRUE(p.replanInFlight());
  EXPECT_TRUE(p.map().isFree(in_wall, true));
  EXPECT_FALSE(p.planner().hasCommitted());

  EXPECT_FALSE(p.step(0.05).replanned);  // its scans go in, no planning
  EXPECT_FALSE(p.map().isFree(in_wall, true));
  EXPECT_FALSE(p.planner().hasCommitted());

  const PipelineStep& out = p.step(0.1);  // it plans and takes effect
  EXPECT_TRUE(out.replanned);
  EXPECT_TRUE(p.planner().hasCommitted());
  EXPECT_EQ(out.map.status, Status::kOk);
  EXPECT_GT(p.counters().replans, 0);
}

/// A depth scan from (0, 0, 1.5): a wall 0.38 m away in +x (inside the main margin,
/// 0.45 m) and returns 6 m away in every direction the wall leaves open (known free
/// space around it).
std::vector<Vec3> wallBesideTheStart() {
  std::vector<Vec3> wall;
  for (double y = -1.5; y <= 1.5; y += 0.05)
    for (double z = 0.8; z <= 2.2; z += 0.05) wall.emplace_back(0.38, y, z);
  for (double az = 80.0; az <= 280.0; az += 2.0)
    for (double el = -20.0; el <= 20.0; el += 4.0) {
      const double a = az * kPi / 180.0, e = el * kPi / 180.0;
      wall.push_back(Vec3(0, 0, 1.5) + 6.0 * Vec3(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)));
    }
  return wall;
}

TEST(Pipeline, WithLatencyAnEmergencyRouteStartsFromTheStateMeasuredWhenItTakesEffect) {
  // The vehicle starts 0.38 m from a wall: inside the main margin (0.45 m), so the
  // cycle started at t = 0 plans a rescue or an escape. With latency 0.2 s it takes
  // effect at t = 0.2 s, when the vehicle is measured elsewhere: the emergency route
  // must start there, not where the vehicle was when the cycle started.
  PipelineOptions o = wu2021Preset();
  o.local.latency = 0.2;
  Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual> p(o, QuadrotorParams{});
  const auto start = QuadrotorModel<double>::hoverState(Vec3(0, 0, 1.5));
  ASSERT_TRUE(p.reset(start, 0.0));
  ASSERT_TRUE(p.setGoal(Vec3(0, 8, 1.5)));
  ASSERT_TRUE(p.addDepthScan(Vec3(0, 0, 1.5), wallBesideTheStart()));
  for (double t : {0.0, 0.05, 0.1, 0.15}) {
    ASSERT_TRUE(p.setStateMeasurement(start));
    EXPECT_FALSE(p.step(t).replanned) << "t " << t;
  }
  auto moved = start;
  moved.head<3>() = Vec3(-0.12, 0.25, 1.45);
  moved.segment<3>(3) = Vec3(-0.2, 0.4, 0.0);
  ASSERT_TRUE(p.setStateMeasurement(moved));
  const PipelineStep& out = p.step(0.2);
  ASSERT_TRUE(out.replanned);
  EXPECT_EQ(p.counters().rescues + p.counters().escapes, 1)
      << "one emergency route; the plan: " << toString(out.planner.status) << " " << out.planner.message;
  const RouteSample r = p.route().sample(0.2 - p.routeStart());
  EXPECT_LT((r.p - moved.head<3>()).norm(), 1e-6) << "the route starts at " << r.p.transpose();
  EXPECT_LT((r.v - moved.segment<3>(3)).norm(), 1e-6) << "with the velocity measured then";
}

TEST(Pipeline, WithLatencyThePlanAfterAnEmergencyRouteContinuesItWhereItTakesEffect) {
  // As above, then the vehicle flies the emergency route exactly. The main planner
  // plans its next route from where that route will be one latency later, so the
  // reference does not jump when the plan takes effect (from the state measured at the
  // cycle's start it would be one latency into a route that began there).
  PipelineOptions o = wu2021Preset();
  o.local.latency = 0.2;
  Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual> p(o, QuadrotorParams{});
  auto state = QuadrotorModel<double>::hoverState(Vec3(0, 0, 1.5));
  ASSERT_TRUE(p.reset(state, 0.0));
  ASSERT_TRUE(p.setGoal(Vec3(0, 8, 1.5)));
  ASSERT_TRUE(p.addDepthScan(Vec3(0, 0, 1.5), wallBesideTheStart()));
  int emergencies = 0, continued = 0;
  for (int k = 0; k <= 80; ++k) {
    const double t = 0.05 * k;
    const bool have = k > 0;
    const RouteSample before = have ? p.route().sample(t - p.routeStart()) : RouteSample{};
    const double t0_before = have ? p.routeStart() : 0.0;
    if (have) {
      state.head<3>() = before.p;
      state.segment<3>(3) = before.v;
    }
    ASSERT_TRUE(p.setStateMeasurement(state));
    const PipelineStep& out = p.step(t);
    const int e = p.counters().rescues + p.counters().escapes;
    if (e > emergencies) {
      emergencies = e;
      continue;
    }
    if (emergencies == 0 || !out.replanned || p.routeStart() == t0_before) continue;
    // A plan of the main planner took effect now.
    ++continued;
    const RouteSample after = p.route().sample(t - p.routeStart());
    EXPECT_LT((after.p - before.p).norm(), 1e-6) << "t " << t << ": the reference jumps from " << before.p.transpose()
                                                 << " to " << after.p.transpose();
    EXPECT_LT((after.v - before.v).norm(), 1e-6) << "t " << t << ": the reference velocity jumps from "
                                                 << before.v.transpose() << " to " << after.v.transpose();
  }
  EXPECT_GE(emergencies, 1);
  EXPECT_GE(continued, 1) << "no plan of the main planner took effect after the emergency route";
}

/// A depth scan from (0, 0, 1.5): a ring of returns 1.6 m around it, from z = 0.5 to
/// 2.9 m, with four gaps 1 m wide (at 45, 135, 225 and 315 deg), closed by the main
/// margin (0.45 m, with the voxels' quantisation) and open at the rescue inflation
/// (0.35 m); returns 6 m away through the gaps (every 1 deg across, every 2 deg from
/// 60 deg below the horizon to 60 deg above) make them and the space beyond known
/// free: dense enough that no voxel beside the way out stays unknown, since a route
/// may not head for unknown space beside the vehicle (UnknownClearance::isClearAround()).
/// The map is not rescanned on the way.
std::vector<Vec3> ringWithNarrowGaps() {
  std::vector<Vec3> pts;
  const double r = 1.6, half_gap = 0.5;
  for (double arc = 0.0; arc < 2.0 * kPi * r; arc += 0.05) {
    const double a = arc / r;
    bool in_gap = false;
    for (int g = 0; g < 4; ++g) {
      const double c = kPi / 4.0 + g * kPi / 2.0;
      in_gap = in_gap || 2.0 * r * std::abs(std::sin(0.5 * std::remainder(a - c, 2.0 * kPi))) < half_gap;
    }
    if (in_gap) continue;
    for (double z = 0.5; z <= 2.9; z += 0.05) pts.emplace_back(r * std::cos(a), r * std::sin(a), z);
  }
  for (int g = 0; g < 4; ++g)
    for (double d = -16.0; d <= 16.0; d += 1.0)
      for (double el = -60.0; el <= 60.0; el += 2.0) {
        const double a = kPi / 4.0 + g * kPi / 2.0 + d * kPi / 180.0, e = el * kPi / 180.0;
        pts.push_back(Vec3(0, 0, 1.5) + 6.0 * Vec3(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)));
      }
  return pts;
}

TEST(Pipeline, AVehicleThatTheMainMarginsEncloseIsRescuedOutOnTheRescueMap) {
  // Inside the ring no guide finds a way out on the main map (the passage a vehicle
  // came through can narrow as the map grows: seed 68 [0,2,0] held 35 s so). The plan
  // fails with kNoPath from the guide; the rescue planner, on the less inflated map,
  // takes the vehicle out through a gap (flown perfectly here: the state is the route).
  PipelineOptions o = wu2021Preset();
  Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual> p(o, QuadrotorParams{});
  auto state = QuadrotorModel<double>::hoverState(Vec3(0, 0, 1.5));
  ASSERT_TRUE(p.reset(state, 0.0));
  ASSERT_TRUE(p.setGoal(Vec3(0, 15, 1.5)));  // beyond the horizon: G' comes from the guide
  ASSERT_TRUE(p.addDepthScan(Vec3(0, 0, 1.5), ringWithNarrowGaps()));
  ASSERT_TRUE(p.setStateMeasurement(state));
  const PipelineStep& first = p.step(0.0);
  ASSERT_TRUE(first.replanned);
  EXPECT_EQ(first.planner.status, Status::kNoPath) << first.planner.message;
  EXPECT_EQ(p.plan().stats.guide_status, Status::kNoPath) << "enclosed: the guide finds no way out";
  EXPECT_GE(p.counters().rescues, 1) << "the enclosed vehicle is rescued, not held";
  // It creeps out through a gap (each rescue route starts inside the main margin, so
  // the next main replan fails again): 9.2 s here, so 16 s are given.
  double farthest = 0.0;
  for (int k = 1; k <= 320; ++k) {
    const double t = 0.05 * k;
    const RouteSample r = p.route().sample(t - p.routeStart());
    state.head<3>() = r.p;
    state.segment<3>(3) = r.v;
    farthest = std::max(farthest, r.p.head<2>().norm());
    ASSERT_TRUE(p.setStateMeasurement(state));
    p.step(t);
  }
  EXPECT_GT(farthest, 1.6 + 0.3) << "the vehicle left the ring; rescues " << p.counters().rescues;
}

TEST(Pipeline, AWorkerThreadWithoutLatencyIsRejected) {
  PipelineOptions o = kinojgmPreset();
  o.replan_thread = true;
  o.local.latency = 0.0;
  const Check c = o.validate();
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("replan_thread"), std::string::npos) << c.message();
  o.local.latency = o.control_period;
  EXPECT_TRUE(o.validate()) << o.validate().message();
}

TEST(Pipeline, BadInputGivesAStatusAndChangesNothing) {
  Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual> p(wu2021Preset(), QuadrotorParams{});
  const auto hover = QuadrotorModel<double>::hoverState(Vec3(0, 0, 1.5));
  ASSERT_TRUE(p.reset(hover, 0.0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(p.setGoal(Vec3(nan, 0, 0)).status(), Status::kInvalidArgument);
  ImuSample bad;
  bad.t = 0.005;
  bad.acc_B = Vec3(nan, 0, 0);
  EXPECT_EQ(p.addImu(bad).status(), Status::kInvalidArgument);
  EXPECT_EQ(p.addDepthScan(Vec3(nan, 0, 0), {}).status(), Status::kInvalidArgument);
  auto x = hover;
  x(0) = nan;
  EXPECT_EQ(p.setStateMeasurement(x).status(), Status::kInvalidArgument);
  EXPECT_EQ(p.reset(x, 0.0).status(), Status::kInvalidArgument);
  // Without a goal the pipeline hovers where it is.
  const PipelineStep& out = p.step(0.0);
  EXPECT_TRUE(out.thrusts.allFinite());
  EXPECT_FALSE(out.replanned);
  EXPECT_NEAR((out.reference.p - Vec3(0, 0, 1.5)).norm(), 0.0, 1e-9);

  PipelineOptions invalid = kinojgmPreset();
  invalid.band_min = 3.0;
  EXPECT_THROW((Pipeline<VoxelMap, KinoJss<AltitudeBandMap<VoxelMap>>, NoResidual>(invalid, QuadrotorParams{})),
               std::invalid_argument);
  const Result<FlightResult> r = runFlight(shortScenario(1), invalid);
  EXPECT_EQ(r.status(), Status::kInvalidArgument);
  EXPECT_NE(r.message().find("band_min"), std::string::npos) << r.message();
  FlightScenario s = shortScenario(1);
  s.imu_period = 0.007;  // does not divide the 50 ms control period
  EXPECT_EQ(runFlight(s, wu2021Preset()).status(), Status::kInvalidArgument);
  // The simulator parts' own parameter checks come back as a Status, not an exception.
  FlightScenario windy = shortScenario(1);
  windy.wind.nominal_acc = Vec3(nan, 0.0, 0.0);
  Status windy_status = Status::kOk;
  EXPECT_NO_THROW(windy_status = runFlight(windy, wu2021Preset()).status());
  EXPECT_EQ(windy_status, Status::kInvalidArgument);
}

TEST(Pipeline, TheKinoRsBaselineFliesSafely) {
  const Result<FlightResult> r = runFlight(shortScenario(5), wu2021Preset());
  ASSERT_TRUE(r) << r.message();
  EXPECT_EQ(r->collision_steps, 0) << r->reason;
  EXPECT_EQ(r->contract_violations, 0);
  EXPECT_GT(r->path_length, 5.0) << "it makes progress";
}

TEST(Pipeline, PresetsDifferWhereTheirMethodsDo) {
  const PipelineOptions k = kinojgmPreset(), w = wu2021Preset(), z = zhouGpMpcPreset();
  EXPECT_EQ(k.planner, PlannerKind::kKinoJss);
  EXPECT_EQ(w.planner, PlannerKind::kKinoRs);
  EXPECT_EQ(z.planner, PlannerKind::kKinoRs);
  EXPECT_EQ(w.controller, ControllerKind::kNmpc);
  EXPECT_EQ(z.controller, ControllerKind::kGpMpc);
  EXPECT_TRUE(w.disturbance_aware_planning);
  EXPECT_FALSE(z.disturbance_aware_planning);
  EXPECT_FALSE(z.disturbance_aware_control);
  EXPECT_TRUE(k.validate() && w.validate() && z.validate());
}

}  // namespace
}  // namespace kinojgm
