# Zhou et al. + GP-MPC baseline (Table II, the paper's second row): Kino-RS without
# disturbance awareness, tracked by GP-MPC. kinojgm::zhouGpMpcPreset().
# Keys left out keep the defaults of kinojgm::PipelineOptions{}.
preset: zhou_gpmpc

planner: kino_rs                   # Kino-RS, Fast-Planner's kinodynamic A* (Zhou et al. 2019)
controller: gp_mpc                 # MPC on the nominal model plus the learnt GP residual
disturbance: estimator             # e_f is estimated (for the estimator's log) ...
disturbance_aware_planning: false  # ... but the search plans as if there were no wind
disturbance_aware_control: false   # ... and the MPC is not given it: only the GP compensates
use_corridors: false               # no corridor constraints in the MPC
