# Wu et al. 2021 baseline (Table II): Kino-RS + a disturbance-aware NMPC.
# kinojgm::wu2021Preset(). Keys left out keep the defaults of kinojgm::PipelineOptions{}.
preset: wu2021

planner: kino_rs                   # Kino-RS, Fast-Planner's kinodynamic A* (Zhou et al. 2019)
controller: nmpc                   # MPC on the nominal model only (no learnt residual)
disturbance: estimator             # e_f from the ExternalForceEstimator
disturbance_aware_planning: true   # the search plans with e_f
disturbance_aware_control: true    # the NMPC is given e_f as a known external force
use_corridors: false               # no corridor constraints in the MPC
search:
  kino_rs:
    disturbance_aware: true        # Wu et al.'s search: commanded input grid, primitives move with u + e_f
