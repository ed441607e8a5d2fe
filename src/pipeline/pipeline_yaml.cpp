#include "kinojgm/pipeline/pipeline_yaml.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <utility>
#include <vector>

namespace kinojgm {
namespace {

// ---------------------------------------------------------------------------
// Enum names. Where the module has a lower-case toString() it is the name; the
// others get a table here (CorridorMethod's toString() is "Liu", for messages).

template <class E>
struct EnumTable;

#define KINOJGM_ENUM_TABLE(E, ...)                                          \
  template <>                                                               \
  struct EnumTable<E> {                                                     \
    static const std::vector<std::pair<E, std::string>>& get() {           \
      static const std::vector<std::pair<E, std::string>> table{__VA_ARGS__}; \
      return table;                                                         \
    }                                                                       \
  }

template <class E, class... Es>
std::vector<std::pair<E, std::string>> fromToString(E first, Es... rest) {
  std::vector<std::pair<E, std::string>> t;
  for (E e : {first, rest...}) t.emplace_back(e, std::string(toString(e)));
  return t;
}

template <>
struct EnumTable<PlannerKind> {
  static const std::vector<std::pair<PlannerKind, std::string>>& get() {
    static const auto t = fromToString(PlannerKind::kKinoJss, PlannerKind::kKinoRs);
    return t;
  }
};
template <>
struct EnumTable<ControllerKind> {
  static const std::vector<std::pair<ControllerKind, std::string>>& get() {
    static const auto t = fromToString(ControllerKind::kGpMpc, ControllerKind::kNmpc);
    return t;
  }
};
template <>
struct EnumTable<DisturbanceSource> {
  static const std::vector<std::pair<DisturbanceSource, std::string>>& get() {
    static const auto t = fromToString(DisturbanceSource::kEstimator, DisturbanceSource::kImuFilter);
    return t;
  }
};
template <>
struct EnumTable<ResidualFrame> {
  static const std::vector<std::pair<ResidualFrame, std::string>>& get() {
    static const auto t = fromToString(ResidualFrame::kBody, ResidualFrame::kWorld);
    return t;
  }
};
template <>
struct EnumTable<ResidualInputs> {
  static const std::vector<std::pair<ResidualInputs, std::string>>& get() {
    static const auto t = fromToString(ResidualInputs::kVelocity, ResidualInputs::kAxisVelocity);
    return t;
  }
};
template <>
struct EnumTable<HyperOptimizer> {
  static const std::vector<std::pair<HyperOptimizer, std::string>>& get() {
    static const auto t = fromToString(HyperOptimizer::kLbfgs, HyperOptimizer::kSlsqp, HyperOptimizer::kMma,
                                       HyperOptimizer::kTnewton, HyperOptimizer::kBobyqa, HyperOptimizer::kNelderMead);
    return t;
  }
};
template <>
struct EnumTable<InducingSelection> {
  static const std::vector<std::pair<InducingSelection, std::string>>& get() {
    static const auto t = fromToString(InducingSelection::kGreedyVariance, InducingSelection::kKMeansPlusPlus,
                                       InducingSelection::kDistanceMaximizing, InducingSelection::kRandom);
    return t;
  }
};
template <>
struct EnumTable<SparseApproximation> {
  static const std::vector<std::pair<SparseApproximation, std::string>>& get() {
    static const auto t =
        fromToString(SparseApproximation::kFitc, SparseApproximation::kDtc, SparseApproximation::kSubsetOfData);
    return t;
  }
};
KINOJGM_ENUM_TABLE(CorridorMethod, {CorridorMethod::kLiu, "liu"});
KINOJGM_ENUM_TABLE(InflationStencil, {InflationStencil::kVoxelGap, "voxel_gap"},
                   {InflationStencil::kCentreDistance, "centre_distance"});
KINOJGM_ENUM_TABLE(RayKernel, {RayKernel::kAuto, "auto"}, {RayKernel::kScalar, "scalar"},
                   {RayKernel::kAvx2, "avx2"}, {RayKernel::kAvx512, "avx512"});
KINOJGM_ENUM_TABLE(QpKernel, {QpKernel::kPortable, "portable"}, {QpKernel::kAuto, "auto"},
                   {QpKernel::kAvx2, "avx2"});
KINOJGM_ENUM_TABLE(LimitNorm, {LimitNorm::kEuclidean, "euclidean"}, {LimitNorm::kPerAxis, "per_axis"});
KINOJGM_ENUM_TABLE(RotorLayout, {RotorLayout::kX, "x"}, {RotorLayout::kPlus, "plus"});
KINOJGM_ENUM_TABLE(SensorModel, {SensorModel::kPinhole, "pinhole"}, {SensorModel::kSpherical, "spherical"});

#undef KINOJGM_ENUM_TABLE

// ---------------------------------------------------------------------------
// The schema: one function per struct, listing its keys in declaration order. The
// reader, the writer and the key lister all walk these, so a key exists in the file
// iff it is listed here (tests/pipeline_yaml_test.cpp sets every member by hand to
// catch a member missing from this list).

template <class V>
void describe(V& v, VoxelMapParams& p) {
  v("resolution", p.resolution);
  v("window_size", p.window_size);
  v("z_min", p.z_min);
  v("inflation", p.inflation);
  v("stencil", p.stencil);
  v("prob_hit", p.prob_hit);
  v("prob_miss", p.prob_miss);
  v("clamp_min", p.clamp_min);
  v("clamp_max", p.clamp_max);
  v("occupancy_threshold", p.occupancy_threshold);
  v("max_range", p.max_range);
  v("distance_field", p.distance_field);
  v("distance_max", p.distance_max);
  v("ray_kernel", p.ray_kernel);
  v("insert_threads", p.insert_threads);
}

template <class V>
void describe(V& v, KinoRsParams& p) {
  v("max_tau", p.max_tau);
  v("init_max_tau", p.init_max_tau);
  v("init_durations", p.init_durations);
  v("accel_levels", p.accel_levels);
  v("w_time", p.w_time);
  v("lambda_heu", p.lambda_heu);
  v("tie_breaker", p.tie_breaker);
  v("shot_distance", p.shot_distance);
  v("limit_norm", p.limit_norm);
  v("primitive_samples", p.primitive_samples);
  v("disturbance_aware", p.disturbance_aware);
}

template <class V>
void describe(V& v, KinoJssParams& p) {
  v("tau", p.tau);
  v("w_time", p.w_time);
  v("lambda_heu", p.lambda_heu);
  v("tie_breaker", p.tie_breaker);
  v("cruise_speed_fraction", p.cruise_speed_fraction);
  v("pyramid_half_angle", p.pyramid_half_angle);
  v("approach_deceleration", p.approach_deceleration);
  v("disturbance_noise_sigma", p.disturbance_noise_sigma);
  v("occupied_check_radius", p.occupied_check_radius);
  v("neighbor_distance", p.neighbor_distance);
  v("max_jump_depth", p.max_jump_depth);
  v("max_jump_length", p.max_jump_length);
  v("shot_radius", p.shot_radius);
  v("seed", p.seed);
  v("resolution", p.resolution);
  v("guide_after_expansions", p.guide_after_expansions);
  v("guide_cell_voxels", p.guide_cell_voxels);
  v("guide_stretch", p.guide_stretch);
  v("guide_margin", p.guide_margin);
  v("escape_motions", p.escape_motions);
  v("guide_max_cells", p.guide_max_cells);
  v("noise_cache_draws", p.noise_cache_draws);
}

template <class V>
void describe(V& v, SearchParams& p) {
  v("v_max", p.v_max);
  v("a_max", p.a_max);
  v("time_budget", p.time_budget);
  v("max_expansions", p.max_expansions);
  v("resolution", p.resolution);
  v("unknown_is_free", p.unknown_is_free);
  v("max_nodes", p.max_nodes);
  v("overspeed_decay", p.overspeed_decay);
  v("kino_rs", p.kino_rs);
  v("kino_jss", p.kino_jss);
}

template <class V>
void describe(V& v, GridAstarParams& p) {
  v("heuristic_weight", p.heuristic_weight);
  v("unknown_is_free", p.unknown_is_free);
  v("max_expansions", p.max_expansions);
  v("time_budget", p.time_budget);
  v("dense_max_cells", p.dense_max_cells);
}

template <class V>
void describe(V& v, Aabb& b) {
  v("min", b.min);
  v("max", b.max);
}

template <class V>
void describe(V& v, LocalPlannerOptions& p) {
  v("horizon", p.horizon);
  v("window_margin", p.window_margin);
  v("refresh_distance", p.refresh_distance);
  v("goal_failures", p.goal_failures);
  v("goal_switch_ratio", p.goal_switch_ratio);
  v("goal_switch_whole_ratio", p.goal_switch_whole_ratio);
  v("goal_switch_margin", p.goal_switch_margin);
  v("guide", p.guide);
  v("h_step", p.h_step);
  v("max_h_candidates", p.max_h_candidates);
  v("edge_rest_speed", p.edge_rest_speed);
  v("safe_goal_backoff", p.safe_goal_backoff);
  v("safe_max_expansions", p.safe_max_expansions);
  v("safe_guide", p.safe_guide);
  v("brake_deceleration", p.brake_deceleration);
  v("hold_duration", p.hold_duration);
  v("sample_spacing", p.sample_spacing);
  v("unknown_clearance", p.unknown_clearance);
  v("unknown_blind", p.unknown_blind);
  v("unknown_ramp", p.unknown_ramp);
  v("unknown_rest_clearance", p.unknown_rest_clearance);
  v("unknown_view_half_angle", p.unknown_view_half_angle);
  v("commit_lead", p.commit_lead);
  v("min_replan_period", p.min_replan_period);
  v("max_replan_period", p.max_replan_period);
  v("latency", p.latency);
  v("max_deviation", p.max_deviation);
  v("bounds", p.bounds);
}

template <class V>
void describe(V& v, CorridorOptions& p) {
  v("method", p.method);
  v("max_faces", p.max_faces);
  v("box_half_size", p.box_half_size);
  v("margin", p.margin);
  v("max_segment_length", p.max_segment_length);
  v("max_chord_deviation", p.max_chord_deviation);
  v("sample_spacing", p.sample_spacing);
  v("overlap_radius", p.overlap_radius);
  v("unknown_is_obstacle", p.unknown_is_obstacle);
  v("max_box_shrinks", p.max_box_shrinks);
  v("max_polytopes", p.max_polytopes);
  v("time_budget", p.time_budget);
}

template <class V>
void describe(V& v, MpcWeights& w) {
  v("position", w.position);
  v("velocity", w.velocity);
  v("attitude", w.attitude);
  v("body_rate", w.body_rate);
}

template <class V>
void describe(V& v, RiccatiIpmOptions& p) {
  v("max_iterations", p.max_iterations);
  v("tol_stat", p.tol_stat);
  v("tol_eq", p.tol_eq);
  v("tol_ineq", p.tol_ineq);
  v("tol_comp", p.tol_comp);
  v("mu0", p.mu0);
  v("init_slack", p.init_slack);
  v("step_fraction", p.step_fraction);
  v("adaptive_step_fraction", p.adaptive_step_fraction);
  v("regularization", p.regularization);
  v("warm_start", p.warm_start);
  v("warm_start_floor", p.warm_start_floor);
  v("time_budget_s", p.time_budget_s);
  v("fused_factorisation", p.fused_factorisation);
  v("kernel", p.kernel);
}

template <class V>
void describe(V& v, MpcOptions& p) {
  v("horizon", p.horizon);
  v("dt", p.dt);
  v("stage_weights", p.stage_weights);
  v("terminal_weights", p.terminal_weights);
  v("input_weight", p.input_weight);
  v("max_speed", p.max_speed);
  v("max_tilt", p.max_tilt);
  v("max_tilt_rate", p.max_tilt_rate);
  v("attitude_l1_penalty", p.attitude_l1_penalty);
  v("max_polytope_faces", p.max_polytope_faces);
  v("soft_l1_penalty", p.soft_l1_penalty);
  v("soft_l2_penalty", p.soft_l2_penalty);
  v("qp", p.qp);
  v("qp_warm_start", p.qp_warm_start);
  v("sqp_max_iterations", p.sqp_max_iterations);
  v("sqp_tol_stat", p.sqp_tol_stat);
  v("sqp_tol_eq", p.sqp_tol_eq);
  v("sqp_tol_ineq", p.sqp_tol_ineq);
  v("sqp_tol_comp", p.sqp_tol_comp);
  v("line_search_armijo", p.line_search_armijo);
  v("line_search_min_step", p.line_search_min_step);
  v("time_budget_s", p.time_budget_s);
}

template <class V>
void describe(V& v, QuadrotorParams& p) {
  v("mass", p.mass);
  v("inertia_diag", p.inertia_diag);
  v("arm_length", p.arm_length);
  v("min_thrust", p.min_thrust);
  v("max_thrust", p.max_thrust);
  v("moment_constant", p.moment_constant);
  v("gravity", p.gravity);
  v("layout", p.layout);
}

template <class V>
void describe(V& v, GpOptions& p) {
  v("noise_sigma", p.noise_sigma);
  v("standardize_inputs", p.standardize_inputs);
  v("standardize_outputs", p.standardize_outputs);
  v("allow_duplicate_inputs", p.allow_duplicate_inputs);
  v("max_samples", p.max_samples);
  v("initial_jitter", p.initial_jitter);
  v("max_jitter_attempts", p.max_jitter_attempts);
  v("max_exact_samples", p.max_exact_samples);
}

template <class V>
void describe(V& v, HyperBounds& b) {
  v("sigma_f_min", b.sigma_f_min);
  v("sigma_f_max", b.sigma_f_max);
  v("length_scale_min", b.length_scale_min);
  v("length_scale_max", b.length_scale_max);
  v("alpha_min", b.alpha_min);
  v("alpha_max", b.alpha_max);
  v("noise_min", b.noise_min);
  v("noise_max", b.noise_max);
}

template <class V>
void describe(V& v, HyperOptOptions& p) {
  // `progress` is a callback, not an option a file can hold.
  v("algorithm", p.algorithm);
  v("restarts", p.restarts);
  v("seed", p.seed);
  v("restart_spread", p.restart_spread);
  v("max_evaluations", p.max_evaluations);
  v("time_budget_s", p.time_budget_s);
  v("ftol_rel", p.ftol_rel);
  v("xtol_rel", p.xtol_rel);
  v("bounds", p.bounds);
  v("optimize_noise", p.optimize_noise);
  v("failure_retries", p.failure_retries);
  v("retry_algorithm", p.retry_algorithm);
}

template <class V>
void describe(V& v, SparseOptions& p) {
  v("num_inducing", p.num_inducing);
  v("selection", p.selection);
  v("approximation", p.approximation);
  v("seed", p.seed);
  v("jitter", p.jitter);
}

template <class V>
void describe(V& v, ResidualModelOptions& p) {
  v("frame", p.frame);
  v("inputs", p.inputs);
  v("nominal", p.nominal);
  v("hyper_samples", p.hyper_samples);
  v("seed", p.seed);
  v("gp", p.gp);
  v("hyper", p.hyper);
  v("sparse", p.sparse);
}

template <class V>
void describe(V& v, ExternalForceEstimatorOptions& p) {
  v("accel_noise_density", p.accel_noise_density);
  v("gyro_noise_density", p.gyro_noise_density);
  v("accel_bias_walk", p.accel_bias_walk);
  v("gyro_bias_walk", p.gyro_bias_walk);
  v("external_acc_walk", p.external_acc_walk);
  v("velocity_noise_density", p.velocity_noise_density);
  v("thrust_accel_sigma", p.thrust_accel_sigma);
  v("motor_time_constant", p.motor_time_constant);
  v("initial_position_sigma", p.initial_position_sigma);
  v("initial_velocity_sigma", p.initial_velocity_sigma);
  v("initial_attitude_sigma", p.initial_attitude_sigma);
  v("initial_accel_bias_sigma", p.initial_accel_bias_sigma);
  v("initial_gyro_bias_sigma", p.initial_gyro_bias_sigma);
  v("initial_external_acc_sigma", p.initial_external_acc_sigma);
  v("innovation_gate", p.innovation_gate);
  v("max_consecutive_rejections", p.max_consecutive_rejections);
  v("max_imu_dt", p.max_imu_dt);
  v("max_measurement_age", p.max_measurement_age);
  v("max_measurement_lead", p.max_measurement_lead);
}

template <class V>
void describe(V& v, DepthSensorParams& p) {
  v("model", p.model);
  v("width", p.width);
  v("height", p.height);
  v("hfov", p.hfov);
  v("vfov", p.vfov);
  v("max_range", p.max_range);
  v("range_noise_sigma", p.range_noise_sigma);
  v("emit_no_returns", p.emit_no_returns);
  v("p_B_S", p.p_B_S);
  v("q_B_S", p.q_B_S);
  v("seed", p.seed);
}

template <class V>
void describe(V& v, EscapeOptions& p) {
  v("search_radius", p.search_radius);
  v("max_candidates", p.max_candidates);
  v("v_max", p.v_max);
  v("a_max", p.a_max);
  v("min_duration", p.min_duration);
  v("max_duration", p.max_duration);
  v("duration_step", p.duration_step);
  v("min_clearance", p.min_clearance);
  v("clearance_slack", p.clearance_slack);
  v("hold_duration", p.hold_duration);
  v("floor_z", p.floor_z);
}

template <class V>
void describe(V& v, PipelineOptions& o) {
  v("planner", o.planner);
  v("controller", o.controller);
  v("disturbance", o.disturbance);
  v("disturbance_aware_planning", o.disturbance_aware_planning);
  v("disturbance_aware_control", o.disturbance_aware_control);
  v("use_corridors", o.use_corridors);
  v("replan_thread", o.replan_thread);
  v("control_period", o.control_period);
  v("scan_period", o.scan_period);
  v("vehicle_radius", o.vehicle_radius);
  v("rescue_inflation", o.rescue_inflation);
  v("band_min", o.band_min);
  v("band_max", o.band_max);
  v("imu_filter_time_constant", o.imu_filter_time_constant);
  v("yaw_rate", o.yaw_rate);
  v("map", o.map);
  v("search", o.search);
  v("local", o.local);
  v("corridor", o.corridor);
  v("mpc", o.mpc);
  v("residual", o.residual);
  v("estimator", o.estimator);
  v("camera", o.camera);
  v("escape", o.escape);
}

/// Leaf types (one YAML scalar or sequence); every other member type is a section.
template <class T>
constexpr bool kIsLeaf = std::is_arithmetic_v<T> || std::is_enum_v<T> || std::is_same_v<T, Vec3> ||
                         std::is_same_v<T, Quat>;

/// The keys of one section, in schema order.
struct KeyLister {
  std::vector<const char*> keys;
  template <class T>
  void operator()(const char* key, T&) {
    keys.push_back(key);
  }
};

// ---------------------------------------------------------------------------
// Scalars.

/// Shortest decimal that reads back to the same double, always with a '.' or an
/// exponent so that the file shows it is a real number; YAML's .inf / .nan spellings.
std::string formatDouble(double x) {
  if (std::isnan(x)) return ".nan";
  if (std::isinf(x)) return x > 0 ? ".inf" : "-.inf";
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), x);
  std::string s(buf.data(), r.ptr);
  const std::size_t e = s.find_first_of("eE");
  const std::string mantissa = s.substr(0, e);
  if (mantissa.find('.') == std::string::npos) s.insert(e == std::string::npos ? s.size() : e, ".0");
  return s;
}

bool parseDouble(const std::string& s, double* out) {
  std::string_view v(s);
  bool negative = false;
  std::string_view body = v;
  if (!body.empty() && (body[0] == '+' || body[0] == '-')) {
    negative = body[0] == '-';
    body.remove_prefix(1);
  }
  if (body == ".inf" || body == ".Inf" || body == ".INF") {
    *out = negative ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return true;
  }
  if (v == ".nan" || v == ".NaN" || v == ".NAN") {
    *out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  // YAML's float syntax: digits with an optional point and exponent; std::from_chars
  // would also take "inf", "nan" and "infinity", which YAML does not.
  if (body.empty() || !(std::isdigit(static_cast<unsigned char>(body[0])) || body[0] == '.')) return false;
  double x = 0.0;
  const auto r = std::from_chars(body.data(), body.data() + body.size(), x, std::chars_format::general);
  if (r.ec != std::errc() || r.ptr != body.data() + body.size()) return false;
  *out = negative ? -x : x;
  return true;
}

enum class IntParse { kOk, kNotInteger, kOutOfRange };

template <class I>
IntParse parseInteger(const std::string& s, I* out) {
  std::string_view body(s);
  if (!body.empty() && body[0] == '+') {
    body.remove_prefix(1);
    if (!body.empty() && body[0] == '-') return IntParse::kNotInteger;
  }
  if (body.empty() || !(std::isdigit(static_cast<unsigned char>(body[0])) || body[0] == '-')) return IntParse::kNotInteger;
  if (std::is_unsigned_v<I> && body[0] == '-') {
    // A negative number is an integer, just not one this field can hold.
    long long probe = 0;
    const auto r = std::from_chars(body.data(), body.data() + body.size(), probe);
    const bool integral = (r.ec == std::errc() || r.ec == std::errc::result_out_of_range) &&
                          r.ptr == body.data() + body.size();
    return integral ? IntParse::kOutOfRange : IntParse::kNotInteger;
  }
  I x{};
  const auto r = std::from_chars(body.data(), body.data() + body.size(), x);
  if (r.ptr != body.data() + body.size()) return IntParse::kNotInteger;
  if (r.ec == std::errc::result_out_of_range) return IntParse::kOutOfRange;
  if (r.ec != std::errc()) return IntParse::kNotInteger;
  *out = x;
  return IntParse::kOk;
}

/// What a node is, for "expected ..., got ..." messages.
std::string describeNode(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "nothing (null)";
    case YAML::NodeType::Scalar: return (n.Tag() == "!" ? "the string '" : "'") + n.Scalar() + "'";
    case YAML::NodeType::Sequence: return "a sequence";
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Undefined: break;
  }
  return "nothing";
}

/// A plain (unquoted) scalar: numbers and booleans must be plain.
bool isPlainScalar(const YAML::Node& n) { return n.IsScalar() && n.Tag() != "!"; }

// ---------------------------------------------------------------------------
// Reading.

struct Diagnostic {
  int line{0};    // 1-based, 0 when unknown
  int column{0};  // 1-based
  Status status{Status::kParseError};
  std::string path;
  std::string what;
};

struct LeafSite {
  std::string path;
  int line{0};
  int column{0};
};

/// Applies a YAML tree to an options struct through the schema. Collects every
/// problem (each with the line of its key or value) rather than stopping at the
/// first, so that the caller can report the earliest in the file.
class Reader {
 public:
  /// `skip`: a leaf path to leave at its base value (the culprit search), or null.
  explicit Reader(const std::string* skip = nullptr) : skip_(skip) {}

  std::vector<Diagnostic> errors;
  std::vector<LeafSite> leaves;  // every leaf the tree sets, in schema order

  /// Reads `node` (a mapping or null) into `s`. `extra` names keys allowed here that
  /// the caller handles itself (the top-level `preset`).
  template <class S>
  void section(const YAML::Node& node, const std::string& path, S& s, const std::vector<std::string>& extra = {}) {
    if (!node.IsDefined() || node.IsNull()) return;
    if (!node.IsMap()) {
      fail(node, Status::kParseError, path, "expected a mapping of options, got " + describeNode(node));
      return;
    }
    KeyLister lister;
    describe(lister, s);
    std::vector<Entry> entries;
    std::set<std::string> seen;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const YAML::Node key = it->first;
      if (!key.IsScalar()) {
        fail(key, Status::kParseError, path, "a key must be a name, got " + describeNode(key));
        continue;
      }
      const std::string& name = key.Scalar();
      const std::string key_path = join(path, name);
      if (!seen.insert(name).second) {
        fail(key, Status::kParseError, key_path, "duplicate key");
        continue;
      }
      if (std::find(extra.begin(), extra.end(), name) != extra.end()) continue;
      const bool known = std::any_of(lister.keys.begin(), lister.keys.end(), [&](const char* k) { return name == k; });
      if (!known) {
        fail(key, Status::kInvalidArgument, key_path, "unknown key (expected one of: " + joinKeys(lister.keys) + ")");
        continue;
      }
      entries.push_back(Entry{name, key, it->second});
    }
    const std::vector<Entry>* saved_entries = entries_;
    const std::string saved_path = path_;
    entries_ = &entries;
    path_ = path;
    describe(*this, s);
    entries_ = saved_entries;
    path_ = saved_path;
  }

  template <class T>
  void operator()(const char* key, T& x) {
    const Entry* e = find(key);
    if (e == nullptr) return;
    const std::string p = join(path_, key);
    if constexpr (kIsLeaf<T>) {
      const YAML::Mark m = e->key.Mark();
      leaves.push_back(LeafSite{p, m.line + 1, m.column + 1});
      if (skip_ != nullptr && *skip_ == p) return;
      leaf(e->value, e->key, p, x);
    } else {
      section(e->value, p, x);
    }
  }

  void fail(const YAML::Node& at, Status status, const std::string& path, std::string what) {
    const YAML::Mark m = at.Mark();
    errors.push_back(Diagnostic{m.is_null() ? 0 : m.line + 1, m.is_null() ? 0 : m.column + 1, status, path,
                                std::move(what)});
  }

 private:
  struct Entry {
    std::string name;
    YAML::Node key;
    YAML::Node value;
  };

  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }
  static std::string joinKeys(const std::vector<const char*>& keys) {
    std::string s;
    for (const char* k : keys) s += (s.empty() ? "" : ", ") + std::string(k);
    return s;
  }

  const Entry* find(const char* key) const {
    if (entries_ == nullptr) return nullptr;
    for (const Entry& e : *entries_)
      if (e.name == key) return &e;
    return nullptr;
  }

  // A value's own mark, or its key's for an empty value (whose mark yaml-cpp puts
  // at the next token, often on the next line).
  static const YAML::Node& site(const YAML::Node& value, const YAML::Node& key) {
    return value.IsNull() || value.Mark().is_null() ? key : value;
  }

  bool number(const YAML::Node& v, const YAML::Node& key, const std::string& path, double* out) {
    if (!isPlainScalar(v) || !parseDouble(v.Scalar(), out)) {
      fail(site(v, key), Status::kParseError, path, "expected a number, got " + describeNode(v));
      return false;
    }
    return true;
  }

  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, double& x) {
    double d = 0.0;
    if (number(v, key, path, &d)) x = d;
  }

  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, bool& x) {
    if (isPlainScalar(v)) {
      const std::string& s = v.Scalar();
      if (s == "true" || s == "True" || s == "TRUE") {
        x = true;
        return;
      }
      if (s == "false" || s == "False" || s == "FALSE") {
        x = false;
        return;
      }
    }
    fail(site(v, key), Status::kParseError, path, "expected true or false, got " + describeNode(v));
  }

  template <class I, std::enable_if_t<std::is_integral_v<I> && !std::is_same_v<I, bool>, int> = 0>
  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, I& x) {
    I value{};
    const IntParse r = isPlainScalar(v) ? parseInteger(v.Scalar(), &value) : IntParse::kNotInteger;
    if (r == IntParse::kOk) {
      x = value;
    } else if (r == IntParse::kOutOfRange) {
      fail(site(v, key), Status::kParseError, path,
           "integer " + v.Scalar() + " out of range [" + std::to_string(std::numeric_limits<I>::min()) + ", " +
               std::to_string(std::numeric_limits<I>::max()) + "]");
    } else {
      fail(site(v, key), Status::kParseError, path, "expected an integer, got " + describeNode(v));
    }
  }

  template <class E, std::enable_if_t<std::is_enum_v<E>, int> = 0>
  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, E& x) {
    const auto& table = EnumTable<E>::get();
    std::string names;
    for (const auto& [value, name] : table) names += (names.empty() ? "" : ", ") + name;
    if (!v.IsScalar()) {
      fail(site(v, key), Status::kParseError, path, "expected one of " + names + ", got " + describeNode(v));
      return;
    }
    for (const auto& [value, name] : table) {
      if (v.Scalar() == name) {
        x = value;
        return;
      }
    }
    fail(v, Status::kInvalidArgument, path, "unknown value '" + v.Scalar() + "' (expected one of: " + names + ")");
  }

  /// A sequence of exactly n numbers; false (with the error recorded) otherwise.
  bool numbers(const YAML::Node& v, const YAML::Node& key, const std::string& path, std::size_t n,
               const char* layout, double* out) {
    if (!v.IsSequence()) {
      fail(site(v, key), Status::kParseError, path,
           "expected a sequence of " + std::to_string(n) + " numbers " + layout + ", got " + describeNode(v));
      return false;
    }
    if (v.size() != n) {
      fail(v, Status::kInvalidArgument, path,
           "expected a sequence of " + std::to_string(n) + " numbers " + layout + ", got " + std::to_string(v.size()));
      return false;
    }
    bool good = true;
    for (std::size_t i = 0; i < n; ++i)
      good = number(v[i], v, path + "[" + std::to_string(i) + "]", &out[i]) && good;
    return good;
  }

  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, Vec3& x) {
    std::array<double, 3> a{};
    if (numbers(v, key, path, 3, "[x, y, z]", a.data())) x = Vec3(a[0], a[1], a[2]);
  }

  void leaf(const YAML::Node& v, const YAML::Node& key, const std::string& path, Quat& x) {
    std::array<double, 4> a{};
    if (numbers(v, key, path, 4, "[w, x, y, z]", a.data())) x = Quat(a[0], a[1], a[2], a[3]);
  }

  const std::string* skip_{nullptr};
  const std::vector<Entry>* entries_{nullptr};
  std::string path_;
};

// ---------------------------------------------------------------------------
// Writing.

class Writer {
 public:
  std::string out;

  template <class T>
  void operator()(const char* key, T& x) {
    out.append(indent_, ' ').append(key).append(":");
    if constexpr (kIsLeaf<T>) {
      out.append(" ").append(format(x)).append("\n");
    } else {
      out.append("\n");
      indent_ += 2;
      describe(*this, x);
      indent_ -= 2;
    }
  }

 private:
  static std::string format(double x) { return formatDouble(x); }
  static std::string format(bool x) { return x ? "true" : "false"; }
  template <class I, std::enable_if_t<std::is_integral_v<I> && !std::is_same_v<I, bool>, int> = 0>
  static std::string format(I x) {
    return std::to_string(x);
  }
  template <class E, std::enable_if_t<std::is_enum_v<E>, int> = 0>
  static std::string format(E x) {
    for (const auto& [value, name] : EnumTable<E>::get())
      if (value == x) return name;
    // Not a named enumerator (a cast integer): written so that reading it fails loudly.
    return "invalid_" + std::to_string(static_cast<long long>(x));
  }
  static std::string format(const Vec3& v) {
    return "[" + formatDouble(v.x()) + ", " + formatDouble(v.y()) + ", " + formatDouble(v.z()) + "]";
  }
  static std::string format(const Quat& q) {
    return "[" + formatDouble(q.w()) + ", " + formatDouble(q.x()) + ", " + formatDouble(q.y()) + ", " +
           formatDouble(q.z()) + "]";
  }

  std::size_t indent_{0};
};

// ---------------------------------------------------------------------------

std::string where(const std::string& source, int line) {
  return line > 0 ? source + ":" + std::to_string(line) + ": " : source + ": ";
}

Error report(const std::string& source, std::vector<Diagnostic> errors) {
  std::stable_sort(errors.begin(), errors.end(), [](const Diagnostic& a, const Diagnostic& b) {
    return std::make_pair(a.line, a.column) < std::make_pair(b.line, b.column);
  });
  const Diagnostic& d = errors.front();
  std::string msg = where(source, d.line) + (d.path.empty() ? "" : d.path + ": ") + d.what;
  if (errors.size() > 1)
    msg += " (and " + std::to_string(errors.size() - 1) + " more error" + (errors.size() > 2 ? "s" : "") + ")";
  return Error(d.status, msg);
}

/// `name` occurs in `text` as a whole identifier (not inside a longer one).
bool mentions(const std::string& text, const std::string& name) {
  auto ident = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_'; };
  for (std::size_t at = text.find(name); at != std::string::npos; at = text.find(name, at + 1)) {
    const bool starts = at == 0 || !ident(text[at - 1]);
    const bool ends = at + name.size() == text.size() || !ident(text[at + name.size()]);
    if (starts && ends) return true;
  }
  return false;
}

Result<PipelineOptions> presetByName(const std::string& name) {
  if (name == "kinojgm") return kinojgmPreset();
  if (name == "wu2021") return wu2021Preset();
  if (name == "zhou_gpmpc") return zhouGpMpcPreset();
  return Error(Status::kInvalidArgument, "unknown preset '" + name + "' (expected one of: kinojgm, wu2021, zhou_gpmpc)");
}

Result<PipelineOptions> parseTree(const YAML::Node& root, const std::string& source) {
  if (!root.IsDefined() || root.IsNull()) {
    const PipelineOptions o;
    if (const Check c = o.validate(); !c) return Error(c.status(), where(source, 0) + c.message());
    return o;
  }
  if (!root.IsMap()) {
    Reader r;
    r.fail(root, Status::kParseError, "",
           "the top level must be a mapping of options (key: value), got " + describeNode(root));
    return report(source, r.errors);
  }

  PipelineOptions base;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const YAML::Node key = it->first;
    const YAML::Node v = it->second;
    if (!key.IsScalar() || key.Scalar() != "preset") continue;
    if (!v.IsScalar()) {
      Reader r;
      r.fail(v.IsNull() || v.Mark().is_null() ? key : v, Status::kParseError, "preset",
             "expected a preset name (kinojgm, wu2021, zhou_gpmpc), got " + describeNode(v));
      return report(source, r.errors);
    }
    Result<PipelineOptions> p = presetByName(v.Scalar());
    if (!p) return Error(p.status(), where(source, v.Mark().line + 1) + "preset: " + p.message());
    base = std::move(*p);
    break;  // a duplicate `preset` is reported by the reader
  }

  Reader reader;
  PipelineOptions options = base;
  reader.section(root, "", options, {"preset"});
  if (!reader.errors.empty()) return report(source, reader.errors);

  const Check valid = options.validate();
  if (valid) return options;

  // Which key is to blame: one the file sets and without which validate() no longer
  // fails the same way. Reverting a key can also expose another failure (control_period
  // back at its default no longer equals the file's mpc.dt), so the keys that
  // validate()'s message names are tried first, then all, each group in file order.
  std::vector<LeafSite> leaves = reader.leaves;
  std::stable_sort(leaves.begin(), leaves.end(), [](const LeafSite& a, const LeafSite& b) {
    return std::make_pair(a.line, a.column) < std::make_pair(b.line, b.column);
  });
  std::vector<const LeafSite*> order;
  for (const LeafSite& leaf : leaves)
    if (mentions(valid.message(), leaf.path.substr(leaf.path.rfind('.') + 1))) order.push_back(&leaf);
  for (const LeafSite& leaf : leaves)
    if (std::find(order.begin(), order.end(), &leaf) == order.end()) order.push_back(&leaf);
  for (const LeafSite* leaf : order) {
    Reader without(&leaf->path);
    PipelineOptions o = base;
    without.section(root, "", o, {"preset"});
    const Check c = o.validate();
    if (c.ok() || c.message() != valid.message())
      return Error(valid.status(), where(source, leaf->line) + leaf->path + ": invalid value: " + valid.message());
  }
  return Error(valid.status(), where(source, 0) + "invalid options: " + valid.message());
}

/// Records where each document starts; the rest of the events are not needed.
struct DocumentStarts : YAML::EventHandler {
  std::vector<YAML::Mark> marks;
  void OnDocumentStart(const YAML::Mark& mark) override { marks.push_back(mark); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// The character at `pos` for a message ("end of input" past the end).
std::string charAt(const std::string& text, int pos) {
  if (pos < 0 || static_cast<std::size_t>(pos) >= text.size()) return "end of input";
  return std::string(1, text[static_cast<std::size_t>(pos)]);
}

}  // namespace

Result<PipelineOptions> parsePipelineOptions(const std::string& yaml_text, const std::string& source_name) {
  try {
    // yaml-cpp 0.7's LoadAll() loops for ever (allocating a null document per turn) on
    // some malformed streams, e.g. a lone ',' (jbeder/yaml-cpp#1040, fixed upstream by
    // #1319 in 0.8.1): count the documents with the event parser instead, stopping at
    // the second, and at a document that starts where the last one did.
    try {
      std::istringstream in(yaml_text);
      YAML::Parser parser(in);
      DocumentStarts starts;
      const std::vector<YAML::Mark>& m = starts.marks;
      for (int call = 0; call < 2 && parser.HandleNextDocument(starts); ++call) {
        if (m.size() < 2) continue;
        const YAML::Mark& second = m[1];
        const std::string at = where(source_name, second.is_null() ? 0 : second.line + 1);
        if (second.pos == m[0].pos)
          return Error(Status::kParseError, at + "could not parse YAML: unexpected '" + charAt(yaml_text, second.pos) + "'");
        return Error(Status::kParseError, at + "more than one YAML document (one set of options per file)");
      }
    } catch (const YAML::Exception& e) {
      return Error(Status::kParseError,
                   where(source_name, e.mark.is_null() ? 0 : e.mark.line + 1) + "could not parse YAML: " + e.msg);
    }
    YAML::Node root;
    try {
      root = YAML::Load(yaml_text);
    } catch (const YAML::Exception& e) {
      return Error(Status::kParseError,
                   where(source_name, e.mark.is_null() ? 0 : e.mark.line + 1) + "could not parse YAML: " + e.msg);
    }
    return parseTree(root, source_name);
  } catch (const std::exception& e) {
    return Error(Status::kParseError, where(source_name, 0) + "could not read the options: " + e.what());
  } catch (...) {
    return Error(Status::kParseError, where(source_name, 0) + "could not read the options");
  }
}

Result<PipelineOptions> loadPipelineOptions(const std::string& path) {
  // A directory opens as a stream on Linux and reads as empty: that would be the defaults.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return Error(Status::kIoError, path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error(Status::kIoError, path + ": cannot open the file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return Error(Status::kIoError, path + ": read error");
  return parsePipelineOptions(text.str(), path);
}

std::string toYaml(const PipelineOptions& options) {
  Writer w;
  w.out =
      "# kinojgm pipeline options (kinojgm::PipelineOptions), every key with its value.\n"
      "# Written by kinojgm::toYaml(); read with kinojgm::loadPipelineOptions().\n"
      "# Keys are the C++ member names; their meaning, units and ranges are documented in\n"
      "# include/kinojgm/pipeline/pipeline_options.hpp and the module headers it includes.\n"
      "# A key left out keeps the default of PipelineOptions{} (or of `preset: NAME`).\n";
  PipelineOptions copy = options;
  describe(w, copy);
  return w.out;
}

Check savePipelineOptions(const PipelineOptions& options, const std::string& path) {
  const std::string text = toYaml(options);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Error(Status::kIoError, path + ": cannot open the file for writing");
  out << text;
  out.close();
  if (!out) return Error(Status::kIoError, path + ": write error");
  return ok();
}

}  // namespace kinojgm
