# Paper III-A: 3D reaching with bell-shaped paths. Task parameters are the
# start and end point (Np = 6); K = 4 gives N_t = 32 and a 38-D task space.
name: reaching
seed: 0
plant:
  model: package://tpdrake/point3.urdf
  tip_frame: point_tool
  # 2 ms: the period of the WAM's own joint controller (libbarrett runs at 500 Hz);
  # 1 ms gives the same errors to 0.01 mm (measured) at twice the cost.
  time_step: 0.002
  kp: [2500.0, 2500.0, 2500.0]
  kd: [100.0, 100.0, 100.0]
  gravity: true
  gravity_compensation: true
  # Explicit PD at the 2 ms step (see README, "Where this departs from the paper").
  control: explicit
  start_posture: []
  obstacles: []
demonstrations:
  count: 12
  n_samples: 200
  dt: 0.01
  generator: reaching
  reaching:
    start_low: [-0.1, -0.1, 0.0]
    start_high: [0.1, 0.1, 0.1]
    end_low: [0.3, -0.2, 0.0]
    end_high: [0.5, 0.2, 0.2]
    lift_gain: 1.0
trajectory:
  n_components: 4
  stiffness: 100.0
  damping: 0.0
  reg_covar: 1.0e-4
  reconstruction_covar: 1.0e-4
  max_iter: 200
  tol: 1.0e-8
exploration:
  n_trials: 50
  elite_fraction: 0.5
  elite_regularization: 1.0e-6
  query_components: 1
  query_reg_covar: 1.0e-6
  discard_contact_trials: true
task_model:
  n_components: 1
  reg_covar: 1.0e-6
  n_init: 5
  max_iter: 200
  tol: 1.0e-8
simulation:
  settle: 0.5
  ds_period: 0.0
evaluation:
  runs: 30
  tests: 10
  recorded_reproductions: 3
