# kinojgm pipeline options (kinojgm::PipelineOptions), every key with its value.
# Written by kinojgm::toYaml(); read with kinojgm::loadPipelineOptions().
# Keys are the C++ member names; their meaning, units and ranges are documented in
# include/kinojgm/pipeline/pipeline_options.hpp and the module headers it includes.
# A key left out keeps the default of PipelineOptions{} (or of `preset: NAME`).
planner: kino_jss
controller: gp_mpc
disturbance: estimator
disturbance_aware_planning: true
disturbance_aware_control: true
use_corridors: true
control_period: 0.05
scan_period: 0.1
vehicle_radius: 0.25
rescue_inflation: 0.35
band_min: 1.0
band_max: 2.4
imu_filter_time_constant: 0.2
yaw_rate: 1.5
map:
  resolution: 0.1
  window_size: [20.0, 20.0, 5.0]
  z_min: -0.5
  inflation: 0.45
  stencil: voxel_gap
  prob_hit: 0.7
  prob_miss: 0.4
  clamp_min: 0.12
  clamp_max: 0.97
  occupancy_threshold: 0.5
  max_range: 5.0
  distance_field: false
  distance_max: 2.0
  ray_kernel: auto
  insert_threads: 1
search:
  v_max: 3.0
  a_max: 4.25
  time_budget: 0.0
  max_expansions: 0
  resolution: 0.1
  unknown_is_free: true
  max_nodes: 20000
  overspeed_decay: 0.25
  kino_rs:
    max_tau: 0.6
    init_max_tau: 0.8
    init_durations: 4
    accel_levels: 5
    w_time: 10.0
    lambda_heu: 5.0
    tie_breaker: 1.0001
    shot_distance: 1.0
    limit_norm: euclidean
  kino_jss:
    tau: 0.5
    w_time: 10.0
    lambda_heu: 1.0
    tie_breaker: 1.0001
    cruise_speed_fraction: 1.0
    pyramid_half_angle: 0.6
    approach_deceleration: 1.0
    disturbance_noise_sigma: 0.05
    occupied_check_radius: 1.0
    neighbor_distance: 0.8
    max_jump_depth: 8
    max_jump_length: 6.0
    shot_radius: 4.0
    seed: 1
    resolution: 0.2
    guide_after_expansions: 1000
    guide_cell_voxels: 4
    guide_stretch: 1.0
    guide_margin: 5.0
    escape_motions: true
    guide_max_cells: 4000000
    noise_cache_draws: 524288
local:
  horizon: 8.5
  window_margin: 1.0
  refresh_distance: 4.5
  goal_failures: 2
  goal_switch_ratio: 0.1
  goal_switch_margin: 1.0
  guide:
    heuristic_weight: 2.0
    unknown_is_free: true
    max_expansions: 300000
    time_budget: 0.0
    dense_max_cells: 33554432
  h_step: 0.1
  max_h_candidates: 10
  edge_rest_speed: 0.5
  safe_goal_backoff: 0.3
  safe_max_expansions: 800
  safe_guide: false
  brake_deceleration: 2.0
  hold_duration: 0.5
  sample_spacing: 0.05
  unknown_clearance: 0.3
  unknown_blind: 0.5
  unknown_ramp: 1.0
  unknown_rest_clearance: 0.25
  unknown_view_half_angle: 0.7853981633974483
  commit_lead: 0.75
  min_replan_period: 0.25
  max_replan_period: 1.0
  latency: 0.0
  max_deviation: 0.6
  bounds:
    min: [-.inf, -.inf, -.inf]
    max: [.inf, .inf, .inf]
corridor:
  method: liu
  max_faces: 16
  box_half_size: [1.0, 1.0, 0.8]
  margin: 0.25
  max_segment_length: 1.0
  max_chord_deviation: 0.03
  sample_spacing: 0.05
  overlap_radius: 0.01
  unknown_is_obstacle: false
  max_box_shrinks: 3
  max_polytopes: 1000
  time_budget: 0.0
mpc:
  horizon: 20
  dt: 0.05
  stage_weights:
    position: [200.0, 200.0, 300.0]
    velocity: [5.0, 5.0, 5.0]
    attitude: [2.0, 2.0, 10.0]
    body_rate: [0.5, 0.5, 0.5]
  terminal_weights:
    position: [600.0, 600.0, 900.0]
    velocity: [15.0, 15.0, 15.0]
    attitude: [6.0, 6.0, 30.0]
    body_rate: [1.5, 1.5, 1.5]
  input_weight: 1.0
  max_speed: 0.0
  max_polytope_faces: 24
  soft_l1_penalty: 1000.0
  soft_l2_penalty: 100.0
  qp:
    max_iterations: 30
    tol_stat: 1.0e-06
    tol_eq: 1.0e-08
    tol_ineq: 1.0e-08
    tol_comp: 1.0e-08
    mu0: 1.0
    init_slack: 1.0
    step_fraction: 0.995
    adaptive_step_fraction: true
    regularization: 1.0e-10
    warm_start: false
    warm_start_floor: 0.001
    time_budget_s: 0.0
    fused_factorisation: false
    kernel: portable
  qp_warm_start: false
  sqp_max_iterations: 100
  sqp_tol_stat: 1.0e-06
  sqp_tol_eq: 1.0e-08
  sqp_tol_ineq: 1.0e-08
  sqp_tol_comp: 1.0e-07
  line_search_armijo: 1.0e-04
  line_search_min_step: 1.0e-04
  time_budget_s: 0.0
residual:
  frame: body
  inputs: velocity
  nominal:
    mass: 0.716
    inertia_diag: [0.007, 0.007, 0.012]
    arm_length: 0.17
    min_thrust: 0.0
    max_thrust: 6.0
    moment_constant: 0.016
    gravity: 9.81
    layout: x
  hyper_samples: 150
  seed: 1
  gp:
    noise_sigma: 0.1
    standardize_inputs: true
    standardize_outputs: true
    allow_duplicate_inputs: true
    max_samples: 0
    initial_jitter: 1.0e-10
    max_jitter_attempts: 8
    max_exact_samples: 10000
  hyper:
    algorithm: lbfgs
    restarts: 2
    seed: 1
    restart_spread: 2.302585092994046
    max_evaluations: 200
    time_budget_s: 0.0
    ftol_rel: 1.0e-09
    xtol_rel: 1.0e-07
    bounds:
      sigma_f_min: 0.001
      sigma_f_max: 1000.0
      length_scale_min: 0.001
      length_scale_max: 1000.0
      alpha_min: 0.001
      alpha_max: 1000.0
      noise_min: 1.0e-04
      noise_max: 10.0
    optimize_noise: true
    failure_retries: 2
    retry_algorithm: bobyqa
  sparse:
    num_inducing: 20
    selection: greedy_variance
    approximation: fitc
    seed: 1
    jitter: 1.0e-08
estimator:
  accel_noise_density: 0.0014142
  gyro_noise_density: 0.00014142
  accel_bias_walk: 1.0e-04
  gyro_bias_walk: 1.0e-05
  external_acc_walk: 1.6
  velocity_noise_density: 0.002
  thrust_accel_sigma: 0.01
  motor_time_constant: 0.03
  initial_position_sigma: 0.05
  initial_velocity_sigma: 0.1
  initial_attitude_sigma: 0.05
  initial_accel_bias_sigma: 0.1
  initial_gyro_bias_sigma: 0.01
  initial_external_acc_sigma: 1.0
  innovation_gate: 30.66
  max_consecutive_rejections: 10
  max_imu_dt: 0.1
  max_measurement_age: 0.2
  max_measurement_lead: 0.01
camera:
  model: pinhole
  width: 80
  height: 60
  hfov: 1.5707963267948966
  vfov: 1.0471975511965976
  max_range: 5.0
  range_noise_sigma: 0.0
  emit_no_returns: true
  p_B_S: [0.0, 0.0, 0.0]
  q_B_S: [1.0, 0.0, 0.0, 0.0]
  seed: 1
escape:
  search_radius: 1.5
  max_candidates: 24
  v_max: 3.0
  a_max: 4.25
  min_duration: 0.4
  max_duration: 4.0
  duration_step: 0.1
  min_clearance: 0.35
  clearance_slack: 0.01
  hold_duration: 1.0
