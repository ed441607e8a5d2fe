// PipelineOptions <-> YAML: round trips (bit for bit), partial files, presets, the
// committed configs/ files, and every class of error with its key path and line.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "kinojgm/pipeline.hpp"

namespace kinojgm {
namespace {

// Every member of PipelineOptions and its nested structs, listed here by hand and
// independently of the library's schema, so that a member the library forgets to
// read or write makes the randomised round trip fail. f(name, member of each o...).
#define KF(m) f(#m, o.m...)
template <class F, class... O>
void eachField(F&& f, O&... o) {
  KF(planner);
  KF(controller);
  KF(disturbance);
  KF(disturbance_aware_planning);
  KF(disturbance_aware_control);
  KF(use_corridors);
  KF(replan_thread);
  KF(control_period);
  KF(scan_period);
  KF(vehicle_radius);
  KF(rescue_inflation);
  KF(band_min);
  KF(band_max);
  KF(imu_filter_time_constant);
  KF(yaw_rate);

  KF(map.resolution);
  KF(map.window_size);
  KF(map.z_min);
  KF(map.inflation);
  KF(map.stencil);
  KF(map.prob_hit);
  KF(map.prob_miss);
  KF(map.clamp_min);
  KF(map.clamp_max);
  KF(map.occupancy_threshold);
  KF(map.max_range);
  KF(map.distance_field);
  KF(map.distance_max);
  KF(map.ray_kernel);
  KF(map.insert_threads);

  KF(search.v_max);
  KF(search.a_max);
  KF(search.time_budget);
  KF(search.max_expansions);
  KF(search.resolution);
  KF(search.unknown_is_free);
  KF(search.max_nodes);
  KF(search.overspeed_decay);
  KF(search.kino_rs.max_tau);
  KF(search.kino_rs.init_max_tau);
  KF(search.kino_rs.init_durations);
  KF(search.kino_rs.accel_levels);
  KF(search.kino_rs.w_time);
  KF(search.kino_rs.lambda_heu);
  KF(search.kino_rs.tie_breaker);
  KF(search.kino_rs.shot_distance);
  KF(search.kino_rs.limit_norm);
  KF(search.kino_rs.primitive_samples);
  KF(search.kino_rs.disturbance_aware);
  KF(search.kino_jss.tau);
  KF(search.kino_jss.w_time);
  KF(search.kino_jss.lambda_heu);
  KF(search.kino_jss.tie_breaker);
  KF(search.kino_jss.cruise_speed_fraction);
  KF(search.kino_jss.pyramid_half_angle);
  KF(search.kino_jss.approach_deceleration);
  KF(search.kino_jss.disturbance_noise_sigma);
  KF(search.kino_jss.occupied_check_radius);
  KF(search.kino_jss.neighbor_distance);
  KF(search.kino_jss.max_jump_depth);
  KF(search.kino_jss.max_jump_length);
  KF(search.kino_jss.shot_radius);
  KF(search.kino_jss.seed);
  KF(search.kino_jss.resolution);
  KF(search.kino_jss.guide_after_expansions);
  KF(search.kino_jss.guide_cell_voxels);
  KF(search.kino_jss.guide_stretch);
  KF(search.kino_jss.guide_margin);
  KF(search.kino_jss.escape_motions);
  KF(search.kino_jss.guide_max_cells);
  KF(search.kino_jss.noise_cache_draws);

  KF(local.horizon);
  KF(local.window_margin);
  KF(local.refresh_distance);
  KF(local.goal_failures);
  KF(local.goal_switch_ratio);
  KF(local.goal_switch_whole_ratio);
  KF(local.goal_switch_margin);
  KF(local.guide.heuristic_weight);
  KF(local.guide.unknown_is_free);
  KF(local.guide.max_expansions);
  KF(local.guide.time_budget);
  KF(local.guide.dense_max_cells);
  KF(local.h_step);
  KF(local.max_h_candidates);
  KF(local.edge_rest_speed);
  KF(local.safe_goal_backoff);
  KF(local.safe_max_expansions);
  KF(local.safe_guide);
  KF(local.brake_deceleration);
  KF(local.hold_duration);
  KF(local.sample_spacing);
  KF(local.unknown_clearance);
  KF(local.unknown_blind);
  KF(local.unknown_ramp);
  KF(local.unknown_rest_clearance);
  KF(local.unknown_view_half_angle);
  KF(local.commit_lead);
  KF(local.min_replan_period);
  KF(local.max_replan_period);
  KF(local.latency);
  KF(local.max_deviation);
  KF(local.bounds.min);
  KF(local.bounds.max);

  KF(corridor.method);
  KF(corridor.max_faces);
  KF(corridor.box_half_size);
  KF(corridor.margin);
  KF(corridor.max_segment_length);
  KF(corridor.max_chord_deviation);
  KF(corridor.sample_spacing);
  KF(corridor.overlap_radius);
  KF(corridor.unknown_is_obstacle);
  KF(corridor.max_box_shrinks);
  KF(corridor.max_polytopes);
  KF(corridor.time_budget);

  KF(mpc.horizon);
  KF(mpc.dt);
  KF(mpc.stage_weights.position);
  KF(mpc.stage_weights.velocity);
  KF(mpc.stage_weights.attitude);
  KF(mpc.stage_weights.body_rate);
  KF(mpc.terminal_weights.position);
  KF(mpc.terminal_weights.velocity);
  KF(mpc.terminal_weights.attitude);
  KF(mpc.terminal_weights.body_rate);
  KF(mpc.input_weight);
  KF(mpc.max_speed);
  KF(mpc.max_tilt);
  KF(mpc.max_tilt_rate);
  KF(mpc.attitude_l1_penalty);
  KF(mpc.max_polytope_faces);
  KF(mpc.soft_l1_penalty);
  KF(mpc.soft_l2_penalty);
  KF(mpc.qp.max_iterations);
  KF(mpc.qp.tol_stat);
  KF(mpc.qp.tol_eq);
  KF(mpc.qp.tol_ineq);
  KF(mpc.qp.tol_comp);
  KF(mpc.qp.mu0);
  KF(mpc.qp.init_slack);
  KF(mpc.qp.step_fraction);
  KF(mpc.qp.adaptive_step_fraction);
  KF(mpc.qp.regularization);
  KF(mpc.qp.warm_start);
  KF(mpc.qp.warm_start_floor);
  KF(mpc.qp.time_budget_s);
  KF(mpc.qp.fused_factorisation);
  KF(mpc.qp.kernel);
  KF(mpc.qp_warm_start);
  KF(mpc.sqp_max_iterations);
  KF(mpc.sqp_tol_stat);
  KF(mpc.sqp_tol_eq);
  KF(mpc.sqp_tol_ineq);
  KF(mpc.sqp_tol_comp);
  KF(mpc.line_search_armijo);
  KF(mpc.line_search_min_step);
  KF(mpc.time_budget_s);

  KF(residual.frame);
  KF(residual.inputs);
  KF(residual.nominal.mass);
  KF(residual.nominal.inertia_diag);
  KF(residual.nominal.arm_length);
  KF(residual.nominal.min_thrust);
  KF(residual.nominal.max_thrust);
  KF(residual.nominal.moment_constant);
  KF(residual.nominal.gravity);
  KF(residual.nominal.layout);
  KF(residual.hyper_samples);
  KF(residual.seed);
  KF(residual.gp.noise_sigma);
  KF(residual.gp.standardize_inputs);
  KF(residual.gp.standardize_outputs);
  KF(residual.gp.allow_duplicate_inputs);
  KF(residual.gp.max_samples);
  KF(residual.gp.initial_jitter);
  KF(residual.gp.max_jitter_attempts);
  KF(residual.gp.max_exact_samples);
  KF(residual.hyper.algorithm);
  KF(residual.hyper.restarts);
  KF(residual.hyper.seed);
  KF(residual.hyper.restart_spread);
  KF(residual.hyper.max_evaluations);
  KF(residual.hyper.time_budget_s);
  KF(residual.hyper.ftol_rel);
  KF(residual.hyper.xtol_rel);
  KF(residual.hyper.bounds.sigma_f_min);
  KF(residual.hyper.bounds.sigma_f_max);
  KF(residual.hyper.bounds.length_scale_min);
  KF(residual.hyper.bounds.length_scale_max);
  KF(residual.hyper.bounds.alpha_min);
  KF(residual.hyper.bounds.alpha_max);
  KF(residual.hyper.bounds.noise_min);
  KF(residual.hyper.bounds.noise_max);
  KF(residual.hyper.optimize_noise);
  KF(residual.hyper.failure_retries);
  KF(residual.hyper.retry_algorithm);
  KF(residual.sparse.num_inducing);
  KF(residual.sparse.selection);
  KF(residual.sparse.approximation);
  KF(residual.sparse.seed);
  KF(residual.sparse.jitter);

  KF(estimator.accel_noise_density);
  KF(estimator.gyro_noise_density);
  KF(estimator.accel_bias_walk);
  KF(estimator.gyro_bias_walk);
  KF(estimator.external_acc_walk);
  KF(estimator.velocity_noise_density);
  KF(estimator.thrust_accel_sigma);
  KF(estimator.motor_time_constant);
  KF(estimator.initial_position_sigma);
  KF(estimator.initial_velocity_sigma);
  KF(estimator.initial_attitude_sigma);
  KF(estimator.initial_accel_bias_sigma);
  KF(estimator.initial_gyro_bias_sigma);
  KF(estimator.initial_external_acc_sigma);
  KF(estimator.innovation_gate);
  KF(estimator.max_consecutive_rejections);
  KF(estimator.max_imu_dt);
  KF(estimator.max_measurement_age);
  KF(estimator.max_measurement_lead);

  KF(camera.model);
  KF(camera.width);
  KF(camera.height);
  KF(camera.hfov);
  KF(camera.vfov);
  KF(camera.max_range);
  KF(camera.range_noise_sigma);
  KF(camera.emit_no_returns);
  KF(camera.p_B_S);
  KF(camera.q_B_S);
  KF(camera.seed);

  KF(escape.search_radius);
  KF(escape.max_candidates);
  KF(escape.v_max);
  KF(escape.a_max);
  KF(escape.min_duration);
  KF(escape.max_duration);
  KF(escape.duration_step);
  KF(escape.min_clearance);
  KF(escape.clearance_slack);
  KF(escape.hold_duration);
  KF(escape.floor_z);
}
#undef KF

bool sameDouble(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return a == b && std::signbit(a) == std::signbit(b);
}

/// Field-by-field comparison; collects the names of the fields that differ.
struct FieldDiff {
  std::vector<std::string> differing;
  void operator()(const char* name, double a, double b) { check(name, sameDouble(a, b)); }
  void operator()(const char* name, const Vec3& a, const Vec3& b) {
    check(name, sameDouble(a.x(), b.x()) && sameDouble(a.y(), b.y()) && sameDouble(a.z(), b.z()));
  }
  void operator()(const char* name, const Quat& a, const Quat& b) {
    check(name, sameDouble(a.w(), b.w()) && sameDouble(a.x(), b.x()) && sameDouble(a.y(), b.y()) &&
                    sameDouble(a.z(), b.z()));
  }
  template <class T>
  void operator()(const char* name, const T& a, const T& b) {
    check(name, a == b);
  }
  void check(const char* name, bool same) {
    if (!same) differing.emplace_back(name);
  }
};

::testing::AssertionResult sameOptions(const PipelineOptions& a, const PipelineOptions& b) {
  FieldDiff d;
  PipelineOptions ca = a, cb = b;
  eachField(d, ca, cb);
  if (d.differing.empty()) return ::testing::AssertionSuccess();
  std::string s;
  for (const auto& n : d.differing) s += " " + n;
  return ::testing::AssertionFailure() << d.differing.size() << " fields differ:" << s;
}

/// Sets every field to a value just below its default (so that the set stays valid) with
/// all 53 bits of the mantissa random, every bool and enum at random.
struct Randomiser {
  std::mt19937_64 rng;
  double unit() { return std::uniform_real_distribution<double>(0.0, 1.0)(rng); }
  void operator()(const char*, double& x) {
    if (std::isinf(x)) return;  // kept: the unbounded default is a value too
    // Shrunk by up to 1 %: a default on an upper bound (a fraction of 1) stays valid.
    x = (x == 0.0) ? 1e-3 * unit() : x * (1.0 - 0.01 * unit());
  }
  void operator()(const char* n, Vec3& v) {
    for (int i = 0; i < 3; ++i) (*this)(n, v[i]);
  }
  void operator()(const char*, Quat& q) {
    q = Quat(unit() - 0.5, unit() - 0.5, unit() - 0.5, unit() - 0.5).normalized();
  }
  void operator()(const char*, bool& b) { b = (rng() & 1u) != 0; }
  void operator()(const char*, int& i) { i += static_cast<int>(rng() % 3); }
  void operator()(const char*, std::size_t& i) { i += rng() % 1000; }
  void operator()(const char*, PlannerKind& e) { e = pick({PlannerKind::kKinoJss, PlannerKind::kKinoRs}); }
  void operator()(const char*, ControllerKind& e) { e = pick({ControllerKind::kGpMpc, ControllerKind::kNmpc}); }
  void operator()(const char*, DisturbanceSource& e) {
    e = pick({DisturbanceSource::kEstimator, DisturbanceSource::kImuFilter});
  }
  void operator()(const char*, InflationStencil& e) {
    e = pick({InflationStencil::kVoxelGap, InflationStencil::kCentreDistance});
  }
  // kAvx2 is left out: validate() refuses it on a CPU without AVX2.
  void operator()(const char*, RayKernel& e) { e = pick({RayKernel::kAuto, RayKernel::kScalar}); }
  // kAvx2 is left out for the same reason.
  void operator()(const char*, QpKernel& e) { e = pick({QpKernel::kPortable, QpKernel::kAuto}); }
  void operator()(const char*, LimitNorm& e) { e = pick({LimitNorm::kEuclidean, LimitNorm::kPerAxis}); }
  void operator()(const char*, CorridorMethod& e) { e = CorridorMethod::kLiu; }
  void operator()(const char*, ResidualFrame& e) { e = pick({ResidualFrame::kBody, ResidualFrame::kWorld}); }
  void operator()(const char*, ResidualInputs& e) {
    e = pick({ResidualInputs::kVelocity, ResidualInputs::kAxisVelocity});
  }
  void operator()(const char*, RotorLayout& e) { e = pick({RotorLayout::kX, RotorLayout::kPlus}); }
  void operator()(const char*, HyperOptimizer& e) {
    e = pick({HyperOptimizer::kLbfgs, HyperOptimizer::kSlsqp, HyperOptimizer::kMma, HyperOptimizer::kTnewton,
              HyperOptimizer::kBobyqa, HyperOptimizer::kNelderMead});
  }
  void operator()(const char*, InducingSelection& e) {
    e = pick({InducingSelection::kGreedyVariance, InducingSelection::kKMeansPlusPlus,
              InducingSelection::kDistanceMaximizing, InducingSelection::kRandom});
  }
  void operator()(const char*, SparseApproximation& e) {
    e = pick({SparseApproximation::kFitc, SparseApproximation::kDtc, SparseApproximation::kSubsetOfData});
  }
  void operator()(const char*, SensorModel& e) { e = SensorModel::kPinhole; }
  template <class E>
  E pick(std::initializer_list<E> values) {
    return *(values.begin() + static_cast<std::ptrdiff_t>(rng() % values.size()));
  }
};

PipelineOptions randomOptions(std::uint64_t seed) {
  PipelineOptions o;
  Randomiser r{std::mt19937_64(seed)};
  eachField(r, o);
  // Seeds over the whole 64-bit range (std::uint64_t is std::size_t on LP64, so the
  // loop above treated them as sizes); then the couplings validate() checks.
  o.search.kino_jss.seed = r.rng();
  o.residual.seed = r.rng();
  o.residual.hyper.seed = r.rng();
  o.residual.sparse.seed = r.rng();
  o.camera.seed = r.rng();
  o.mpc.dt = o.control_period;
  if (o.replan_thread) o.local.latency = o.control_period * (1.0 + r.unit());  // the worker needs a period
  o.search.kino_jss.guide_stretch = 1.0 + r.unit();  // >= 1
  o.local.guide.heuristic_weight = 1.0 + r.unit();   // >= 1
  o.search.kino_rs.accel_levels = 7;  // odd
  o.search.kino_jss.guide_cell_voxels = 3;  // in [1, 4]
  o.local.bounds.min = Vec3(-20.0 - r.unit(), -20.0 - r.unit(), -r.unit());
  o.local.bounds.max = Vec3(20.0 + r.unit(), 20.0 + r.unit(), 5.0 + r.unit());
  return o;
}

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "kinojgm_pipeline_yaml_" + name; }

/// The message of a failed parse, with the status checked.
std::string errorOf(const std::string& yaml, Status expected, const std::string& source = "cfg.yaml") {
  const Result<PipelineOptions> r = parsePipelineOptions(yaml, source);
  EXPECT_FALSE(r.ok()) << "parsed:\n" << yaml;
  EXPECT_EQ(r.status(), expected) << r.message();
  return r.message();
}

// ---------------------------------------------------------------------------

TEST(PipelineYaml, DefaultsRoundTripFieldByField) {
  const PipelineOptions o;
  const Result<PipelineOptions> back = parsePipelineOptions(toYaml(o));
  ASSERT_TRUE(back.ok()) << back;
  EXPECT_TRUE(sameOptions(*back, o));
  EXPECT_EQ(toYaml(*back), toYaml(o));
}

TEST(PipelineYaml, EveryPresetRoundTripsFieldByField) {
  for (const PipelineOptions& o : {kinojgmPreset(), wu2021Preset(), zhouGpMpcPreset()}) {
    const Result<PipelineOptions> back = parsePipelineOptions(toYaml(o));
    ASSERT_TRUE(back.ok()) << back;
    EXPECT_TRUE(sameOptions(*back, o));
  }
}

TEST(PipelineYaml, RandomisedOptionsRoundTripBitForBit) {
  for (std::uint64_t seed = 1; seed <= 25; ++seed) {
    const PipelineOptions o = randomOptions(seed);
    ASSERT_TRUE(o.validate()) << "seed " << seed << ": " << o.validate();
    // The randomised set differs from the defaults in (almost) every field, so the
    // round trip below would catch a field the file does not carry.
    FieldDiff d;
    PipelineOptions defaults, copy = o;
    eachField(d, defaults, copy);
    EXPECT_GT(d.differing.size(), 180u) << "seed " << seed;
    const Result<PipelineOptions> back = parsePipelineOptions(toYaml(o));
    ASSERT_TRUE(back.ok()) << "seed " << seed << ": " << back;
    EXPECT_TRUE(sameOptions(*back, o)) << "seed " << seed;
  }
}

TEST(PipelineYaml, ExtremeDoublesAndIntegersRoundTripExactly) {
  PipelineOptions o;
  o.search.kino_jss.guide_margin = 0.1 + 0.2;  // 0.30000000000000004
  o.local.goal_switch_margin = std::numeric_limits<double>::denorm_min();
  o.local.window_margin = 1e300;
  o.band_min = -0.0;
  o.camera.p_B_S = Vec3(-1e-310, 123456789.123456789, -2.5e-17);
  o.estimator.innovation_gate = std::numeric_limits<double>::infinity();
  o.local.bounds.min = Vec3(-std::numeric_limits<double>::infinity(), -1.0, 0.0);
  o.search.kino_jss.seed = std::numeric_limits<std::uint64_t>::max();
  o.local.guide.dense_max_cells = std::numeric_limits<std::size_t>::max();
  o.local.guide.max_expansions = (std::size_t{1} << 53) + 1;  // not representable as a double
  ASSERT_TRUE(o.validate()) << o.validate();
  const Result<PipelineOptions> back = parsePipelineOptions(toYaml(o));
  ASSERT_TRUE(back.ok()) << back;
  EXPECT_TRUE(sameOptions(*back, o));
  EXPECT_TRUE(std::signbit(back->band_min));
}

TEST(PipelineYaml, SavedFileDocumentsEveryKeyAndReloadsToIdenticalOptions) {
  const PipelineOptions o = randomOptions(99);
  const std::string path = tempPath("saved.yaml");
  ASSERT_TRUE(savePipelineOptions(o, path));
  const Result<PipelineOptions> back = loadPipelineOptions(path);
  ASSERT_TRUE(back.ok()) << back;
  EXPECT_TRUE(sameOptions(*back, o));

  // One "key: value" line per field of the hand-written list, and a comment header.
  std::ifstream in(path);
  std::string line;
  std::size_t leaves = 0;
  bool header = false;
  std::getline(in, line);
  header = line.rfind("# kinojgm pipeline options", 0) == 0;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#' && line.back() != ':') ++leaves;
  std::size_t fields = 0;
  PipelineOptions counted;
  eachField([&](const char*, auto&) { ++fields; }, counted);
  EXPECT_TRUE(header);
  EXPECT_EQ(leaves, fields);
  std::remove(path.c_str());
}

TEST(PipelineYaml, IntegersAreWrittenAsIntegersAndDoublesWithAPoint) {
  const std::string y = toYaml(PipelineOptions{});
  EXPECT_NE(y.find("\n  max_nodes: 20000\n"), std::string::npos);
  EXPECT_NE(y.find("\n  v_max: 3.0\n"), std::string::npos);
  EXPECT_NE(y.find("\n  soft_l1_penalty: 1000.0\n"), std::string::npos);
  EXPECT_NE(y.find("\n    tol_eq: 1.0e-08\n"), std::string::npos);
  EXPECT_NE(y.find("bounds:\n    min: [-.inf, -.inf, -.inf]\n    max: [.inf, .inf, .inf]\n"), std::string::npos);
  EXPECT_NE(y.find("\nplanner: kino_jss\n"), std::string::npos);
  EXPECT_NE(y.find("\n    selection: greedy_variance\n"), std::string::npos);
  // An integer field refuses a real number, even a whole one.
  errorOf("search:\n  max_nodes: 20000.0\n", Status::kParseError);
}

TEST(PipelineYaml, PartialFileSetsOnlyTheGivenKeys) {
  const Result<PipelineOptions> r = parsePipelineOptions(
      "# a partial file\n"
      "search:\n"
      "  v_max: 2.5\n"
      "  kino_jss: {tau: 0.4, seed: 7}\n"
      "map:\n"
      "  window_size: [16, 16, 4.5]\n"
      "planner: kino_rs\n"
      "residual: {sparse: {selection: kmeans++}}\n"
      "local:\n");
  ASSERT_TRUE(r.ok()) << r;
  PipelineOptions expected;
  expected.search.v_max = 2.5;
  expected.search.kino_jss.tau = 0.4;
  expected.search.kino_jss.seed = 7;
  expected.map.window_size = Vec3(16.0, 16.0, 4.5);
  expected.planner = PlannerKind::kKinoRs;
  expected.residual.sparse.selection = InducingSelection::kKMeansPlusPlus;
  EXPECT_TRUE(sameOptions(*r, expected));
}

TEST(PipelineYaml, PresetKeySelectsTheBaseBeforeTheOtherKeys) {
  const Result<PipelineOptions> r = parsePipelineOptions("use_corridors: true\npreset: wu2021\n");
  ASSERT_TRUE(r.ok()) << r;
  PipelineOptions expected = wu2021Preset();
  expected.use_corridors = true;
  EXPECT_TRUE(sameOptions(*r, expected));
  const std::string m = errorOf("preset: fastest\n", Status::kInvalidArgument);
  EXPECT_NE(m.find("cfg.yaml:1: preset: unknown preset 'fastest'"), std::string::npos) << m;
}

TEST(PipelineYaml, EmptyOrCommentOnlyFileGivesTheDefaults) {
  for (const char* text : {"", "\n\n", "# only a comment\n", "---\n", "~\n"}) {
    const Result<PipelineOptions> r = parsePipelineOptions(text);
    ASSERT_TRUE(r.ok()) << "'" << text << "': " << r;
    EXPECT_TRUE(sameOptions(*r, PipelineOptions{}));
  }
}

TEST(PipelineYaml, UnknownKeyNamesItsPathAndLine) {
  const std::string m = errorOf("search:\n  kino_jss:\n    tau: 0.5\n    tua: 0.5\n", Status::kInvalidArgument);
  EXPECT_NE(m.find("cfg.yaml:4: search.kino_jss.tua: unknown key (expected one of: tau, w_time,"), std::string::npos)
      << m;
  const std::string top = errorOf("contorl_period: 0.05\n", Status::kInvalidArgument);
  EXPECT_NE(top.find("cfg.yaml:1: contorl_period: unknown key"), std::string::npos) << top;
}

TEST(PipelineYaml, WrongTypeNamesItsPathAndLine) {
  struct Case {
    const char* yaml;
    const char* expected;
  };
  const std::vector<Case> cases{
      {"search:\n  kino_jss:\n    tau: fast\n", "cfg.yaml:3: search.kino_jss.tau: expected a number, got 'fast'"},
      {"search:\n  v_max: \"3.0\"\n", "cfg.yaml:2: search.v_max: expected a number, got the string '3.0'"},
      {"search:\n  v_max: {a: 1}\n", "cfg.yaml:2: search.v_max: expected a number, got a mapping"},
      {"search:\n  v_max:\n", "cfg.yaml:2: search.v_max: expected a number, got nothing (null)"},
      {"map:\n  window_size: {x: 1, y: 2, z: 3}\n",
       "cfg.yaml:2: map.window_size: expected a sequence of 3 numbers [x, y, z], got a mapping"},
      {"map:\n  window_size: [1, two, 3]\n", "cfg.yaml:2: map.window_size[1]: expected a number, got 'two'"},
      {"search: [1, 2]\n", "cfg.yaml:1: search: expected a mapping of options, got a sequence"},
      {"use_corridors: yes please\n", "cfg.yaml:1: use_corridors: expected true or false, got 'yes please'"},
      {"camera:\n  width: 80.5\n", "cfg.yaml:2: camera.width: expected an integer, got '80.5'"},
      {"camera:\n  width: 99999999999\n", "cfg.yaml:2: camera.width: integer 99999999999 out of range"},
      {"search:\n  max_nodes: -1\n", "cfg.yaml:2: search.max_nodes: integer -1 out of range"},
      {"search:\n  v_max: 1\n  v_max: 2\n", "cfg.yaml:3: search.v_max: duplicate key"},
      {"[1, 2, 3]\n", "cfg.yaml:1: the top level must be a mapping of options"},
  };
  for (const Case& c : cases) {
    const std::string m = errorOf(c.yaml, Status::kParseError);
    EXPECT_NE(m.find(c.expected), std::string::npos) << "got: " << m << "\nexpected: " << c.expected;
  }
}

TEST(PipelineYaml, WrongSequenceLengthNamesItsPathAndLine) {
  const std::string m = errorOf("\ncamera:\n  q_B_S: [1, 0, 0]\n", Status::kInvalidArgument);
  EXPECT_NE(m.find("cfg.yaml:3: camera.q_B_S: expected a sequence of 4 numbers [w, x, y, z], got 3"),
            std::string::npos)
      << m;
}

TEST(PipelineYaml, BadEnumNameListsTheValidNames) {
  const std::string m = errorOf("planner: astar\n", Status::kInvalidArgument);
  EXPECT_NE(m.find("cfg.yaml:1: planner: unknown value 'astar' (expected one of: kino_jss, kino_rs)"),
            std::string::npos)
      << m;
  const std::string nested = errorOf("search:\n  kino_rs:\n    limit_norm: Euclidean\n", Status::kInvalidArgument);
  EXPECT_NE(nested.find("cfg.yaml:3: search.kino_rs.limit_norm: unknown value 'Euclidean' (expected one of: "
                        "euclidean, per_axis)"),
            std::string::npos)
      << nested;
}

TEST(PipelineYaml, InvalidValueNamesTheKeyItsLineAndTheValidationMessage) {
  const std::string m = errorOf("search:\n  v_max: 3.0\n  kino_jss:\n    tau: -0.5\n", Status::kInvalidArgument);
  EXPECT_NE(m.find("cfg.yaml:4: search.kino_jss.tau: invalid value: PipelineOptions.search"), std::string::npos)
      << m;
  EXPECT_NE(m.find("tau"), m.rfind("tau")) << m;  // the key and validate()'s own text
  // A coupling between two keys: the one the file set is blamed.
  const std::string coupled = errorOf("vehicle_radius: 0.25\ncontrol_period: 0.1\n", Status::kInvalidArgument);
  EXPECT_NE(coupled.find("cfg.yaml:2: control_period: invalid value: PipelineOptions.mpc.dt must equal "
                         "control_period"),
            std::string::npos)
      << coupled;
  const std::string nan = errorOf("yaw_rate: .nan\n", Status::kInvalidArgument);
  EXPECT_NE(nan.find("cfg.yaml:1: yaw_rate: invalid value: PipelineOptions.yaw_rate must be > 0"),
            std::string::npos)
      << nan;
}

TEST(PipelineYaml, CameraIsValidatedByTheDepthSensorsOwnRules) {
  // A pinhole cannot see 180 deg, and the mounting must be a unit quaternion: the
  // DepthSensor built from these options would throw.
  const std::string fov = errorOf("camera:\n  hfov: 3.2\n", Status::kInvalidArgument);
  EXPECT_NE(fov.find("cfg.yaml:2: camera.hfov: invalid value: PipelineOptions.camera:"), std::string::npos) << fov;
  const std::string q = errorOf("camera:\n  q_B_S: [2, 0, 0, 0]\n", Status::kInvalidArgument);
  EXPECT_NE(q.find("cfg.yaml:2: camera.q_B_S: invalid value:"), std::string::npos) << q;
  EXPECT_TRUE(parsePipelineOptions("camera: {model: spherical, hfov: 6.2}\n").ok());
}

TEST(PipelineYaml, SeveralErrorsReportTheEarliestAndCountTheRest) {
  const std::string m =
      errorOf("map:\n  resolution: x\nsearch:\n  bogus: 1\nplanner: 3\n", Status::kParseError);
  EXPECT_EQ(m.rfind("cfg.yaml:2: map.resolution: expected a number, got 'x' (and 2 more errors)", 0), 0u) << m;
}

TEST(PipelineYaml, BrokenOrTruncatedYamlIsAParseErrorWithTheLine) {
  const std::string m = errorOf("search:\n  v_max: 3.0\n  kino_jss: {tau: 0.5\nmap:\n  resolution: 0.1\n",
                                Status::kParseError);
  EXPECT_NE(m.find("could not parse YAML"), std::string::npos) << m;
  EXPECT_EQ(m.rfind("cfg.yaml:", 0), 0u) << m;
  EXPECT_NE(m.find_first_of("0123456789"), std::string::npos) << m;

  const std::string bad_indent = errorOf("search:\n  v_max: 3.0\n bad: [\n", Status::kParseError);
  EXPECT_NE(bad_indent.find("could not parse YAML"), std::string::npos) << bad_indent;

  // Every truncation of a full file ends in a clean result, never a crash; one cut
  // inside a flow sequence is a parse error with its line.
  const std::string full = toYaml(PipelineOptions{});
  for (std::size_t n = 0; n < full.size(); n += 37) {
    const Result<PipelineOptions> r = parsePipelineOptions(full.substr(0, n), "cut.yaml");
    if (!r.ok()) {
      EXPECT_TRUE(r.status() == Status::kParseError || r.status() == Status::kInvalidArgument) << r;
      EXPECT_EQ(r.message().rfind("cut.yaml", 0), 0u) << r.message();
    }
  }
  const std::size_t cut = full.find("window_size: [") + 16;
  const std::string t = errorOf(full.substr(0, cut), Status::kParseError, "cut.yaml");
  EXPECT_EQ(t.rfind("cut.yaml:", 0), 0u) << t;
  EXPECT_NE(t.find("could not parse YAML"), std::string::npos) << t;

  const std::string two = errorOf("planner: kino_rs\n---\nplanner: kino_jss\n", Status::kParseError);
  EXPECT_NE(two.find("more than one YAML document"), std::string::npos) << two;
}

TEST(PipelineYaml, StreamsThatHangYamlCppsLoadAllAreParseErrors) {
  // yaml-cpp 0.7's LoadAll() never returns on these (jbeder/yaml-cpp#1040); the fuzz
  // target found the first inside a mutated preset file.
  for (const char* text : {",", "\n,\n", "- !+(.,.)", "# c\n, x\n"}) {
    const Result<PipelineOptions> r = parsePipelineOptions(text, "hang.yaml");
    EXPECT_EQ(r.status(), Status::kParseError) << "'" << text << "': " << r;
    EXPECT_EQ(r.message().rfind("hang.yaml:", 0), 0u) << r.message();
  }
}

TEST(PipelineYaml, MissingOrUnwritableFileIsAnIoError) {
  const Result<PipelineOptions> r = loadPipelineOptions(tempPath("does_not_exist.yaml"));
  EXPECT_EQ(r.status(), Status::kIoError);
  EXPECT_NE(r.message().find("does_not_exist.yaml"), std::string::npos) << r.message();
  EXPECT_EQ(savePipelineOptions(PipelineOptions{}, tempPath("no_such_dir/x.yaml")).status(), Status::kIoError);
  // A directory is not an empty file (which would give the defaults).
  EXPECT_EQ(loadPipelineOptions(::testing::TempDir()).status(), Status::kIoError);
  EXPECT_EQ(savePipelineOptions(PipelineOptions{}, ::testing::TempDir()).status(), Status::kIoError);
}

TEST(PipelineYaml, LoadedFileNamesItselfInMessages) {
  const std::string path = tempPath("bad.yaml");
  {
    std::ofstream out(path);
    out << "mpc:\n  horizon: many\n";
  }
  const Result<PipelineOptions> r = loadPipelineOptions(path);
  EXPECT_EQ(r.status(), Status::kParseError);
  EXPECT_EQ(r.message().rfind(path + ":2: mpc.horizon: expected an integer", 0), 0u) << r.message();
  std::remove(path.c_str());
}

TEST(PipelineYaml, CommittedPresetFilesEqualThePresetFunctions) {
  struct Preset {
    const char* file;
    PipelineOptions options;
  };
  const std::vector<Preset> presets{
      {"kinojgm.yaml", kinojgmPreset()}, {"wu2021.yaml", wu2021Preset()}, {"zhou_gpmpc.yaml", zhouGpMpcPreset()}};
  for (const std::string dir : {KINOJGM_SOURCE_CONFIGS_DIR, KINOJGM_BUILD_CONFIGS_DIR}) {
    for (const Preset& p : presets) {
      const Result<PipelineOptions> r = loadPipelineOptions(dir + "/" + p.file);
      ASSERT_TRUE(r.ok()) << r;
      EXPECT_TRUE(sameOptions(*r, p.options)) << dir << "/" << p.file;
    }
  }
  // The bounded-step variant: the KinoJGM preset with 4 control periods of latency.
  PipelineOptions bounded = kinojgmPreset();
  bounded.local.latency = 4 * bounded.control_period;
  for (const std::string dir : {KINOJGM_SOURCE_CONFIGS_DIR, KINOJGM_BUILD_CONFIGS_DIR}) {
    const Result<PipelineOptions> r = loadPipelineOptions(dir + "/kinojgm_bounded_step.yaml");
    ASSERT_TRUE(r.ok()) << r;
    EXPECT_TRUE(sameOptions(*r, bounded)) << dir;
  }
  // The presets differ where the methods do.
  EXPECT_FALSE(sameOptions(kinojgmPreset(), wu2021Preset()));
  EXPECT_FALSE(sameOptions(wu2021Preset(), zhouGpMpcPreset()));
}

}  // namespace
}  // namespace kinojgm
