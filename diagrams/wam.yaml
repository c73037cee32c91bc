# Paper III-B: a 4-DOF WAM reaching 3D targets left or right of an obstacle,
# trajectories encoded in joint space. Np = 3; K = 3 gives N_t = 30 (33-D);
# K* = 2 (one component per side).
name: wam
seed: 0
plant:
  model: package://tpdrake/wam4.urdf
  tip_frame: wam_tool
  time_step: 0.001
  # About 4x libbarrett's joint PID gains.
  kp: [3600.0, 10000.0, 2400.0, 2000.0]
  kd: [40.0, 80.0, 40.0, 10.0]
  gravity: true
  gravity_compensation: true
  start_posture: [0.0, -0.6, 0.0, 2.2]
  obstacles:
    - center: [0.45, 0.0, 0.45]
      size: [0.2, 0.1, 0.9]
demonstrations:
  count: 10
  n_samples: 200
  dt: 0.01
  generator: wam
  wam:
    target_x: [0.5, 0.7]
    target_abs_y: [0.2, 0.4]
    target_z: [0.3, 0.5]
    clearance: 0.03
    target_tolerance: 1.0e-3
trajectory:
  n_components: 3
  stiffness: 100.0
  damping: 0.0
  reg_covar: 1.0e-4
  reconstruction_covar: 1.0e-4
  max_iter: 200
  tol: 1.0e-8
exploration:
  n_trials: 30
  elite_fraction: 0.5
  elite_regularization: 1.0e-6
  query_components: 2
  query_reg_covar: 1.0e-6
task_model:
  n_components: 2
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
