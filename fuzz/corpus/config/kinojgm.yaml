# KinoJGM (the paper's method, Table II first row): kinojgm::kinojgmPreset().
# Load with kinojgm::loadPipelineOptions("kinojgm.yaml"). Keys left out keep the
# defaults of kinojgm::PipelineOptions{}; `kinojgm::toYaml()` writes every key.
preset: kinojgm

planner: kino_jss                  # Kino-JSS route search (jump space search)
controller: gp_mpc                 # MPC on the nominal model plus the learnt GP residual
disturbance: estimator             # e_f from the ExternalForceEstimator (IMU + odometry EKF)
disturbance_aware_planning: true   # the search plans with e_f (reachable v/a under the wind)
disturbance_aware_control: true    # the MPC is given e_f as a known external force
use_corridors: true                # the MPC stays inside the committed route's convex corridor
