# The paper's settings of the `wam` scenario: `tpdrake evaluate wam-paper` reproduces
# the README's paper column. It differs from `wam` (the best measured
# settings) only in the method's choices that the paper made differently
# (tests/test_presets.py lists them); every other number is the same.
# Paper III-B: a 4-DOF WAM reaching 3D targets left or right of an obstacle,
# trajectories encoded in joint space. Np = 3; K = 3 gives N_t = 30 (33-D);
# K* = 2 (one component per side).
name: wam-paper
seed: 0
plant:
  model: package://tpdrake/wam4.urdf
  tip_frame: wam_tool
  # 2 ms: the period of the WAM's own joint controller (libbarrett runs at 500 Hz);
  # a finer step costs more and changes the errors by far less than they are.
  time_step: 0.002
  # libbarrett's own joint PD gains (its PID without the integral term).
  kp: [900.0, 2500.0, 600.0, 500.0]
  kd: [10.0, 20.0, 10.0, 2.5]
  # Largest joint acceleration `tpdrake reproduce --save-trajectory` lets leave for the
  # real arm [rad/s^2]. Barrett publishes none (URDF has no acceleration limits);
  # 10 rad/s^2 leaves the reproductions of this scenario a wide margin and reaches
  # the 1.7 rad/s that libbarrett's 1.5 m/s tool-speed limit allows at the 0.9 m
  # reach in 0.17 s.
  acceleration_limits: [10.0, 10.0, 10.0, 10.0]
  gravity: true
  gravity_compensation: true
  # Explicit PD at the 2 ms step, as libbarrett runs it (docs/method.md says
  # why); "implicit" for Drake's PD-controlled actuators.
  control: explicit
  # Start: upper arm upright (tilted 0.2 rad back), elbow bent 1.5 rad so the
  # forearm points forward: tip at (0.26, 0, 1.03) m, 0.13 m above the pillar's
  # top and 0.14 m in front of it, elbow at (-0.07, 0, 0.89) m; 0.16 m from the
  # pillar, in the symmetry plane y = 0 (the same start for both sides).
  start_posture: [0.0, -0.2, 0.0, 1.5]
  # A 0.2 x 0.1 x 0.9 m pillar standing on the floor, x in [0.4, 0.6] m, |y| <=
  # 0.05 m, top at 0.9 m (0.55 m above the shoulder): it splits the target box
  # (x 0.5-0.7 m) in two, so a reach passes it with the upper arm and elbow on
  # the target's side (the elbow ends 0.12-0.30 m to that side, beside the
  # pillar). IK finds no collision-free posture with the elbow on the other
  # side, and the straight joint-space line from the start to a planned goal
  # passes through the pillar (the tip descends before the base has turned):
  # the demonstrations need the arm planner (tpdrake.drake.planning).
  obstacles:
    - center: [0.5, 0.0, 0.45]
      size: [0.2, 0.1, 0.9]
demonstrations:
  count: 10
  n_samples: 200
  dt: 0.01
  # The arm planner (tpdrake.drake.planning): IK of the final posture, then
  # B-spline trajectory optimisation, for any fixed-start arm.
  generator: planner
  # Targets 0.5-0.7 m ahead and 0.2-0.4 m to either side, at 0.3-0.5 m high
  # (about shoulder height, 0.4-0.6 m below the pillar's top so no reach goes
  # over it): 0.65-0.81 m from the shoulder, inside the 0.9 m reach, with
  # 0.15 m between the pillar's side and the nearest target. Demonstrations
  # keep every link 3 cm from the pillar (the final posture 4.5 cm).
  planner:
    target_x: [0.5, 0.7]
    target_abs_y: [0.2, 0.4]
    target_z: [0.3, 0.5]
    clearance: 0.03
    # wam4.urdf filters the arm's self-collisions: nothing to keep apart.
    self_clearance: 0.0
    target_tolerance: 1.0e-3
    # The WAM's rule: the elbow ends 5 cm or more to the target's side, as
    # the reaches pass the pillar with the upper arm on that side.
    elbow_side_margin: 0.05
    # Solver settings (PlannerSolverConfig in tpdrake.config.schema).
    solver:
      planning_margin: 0.005
      posture_margin: 0.015
      influence_distance: 0.05
      ik_initial_guesses: 6
      control_points: 10
      collision_samples: 24
      arc_length_samples: 20001
      max_attempts: 5
      major_iterations: 300
      optimality_tolerance: 0.001
# Which targets the WAM reaches (the extended test region and every strategy
# but the paper's keep only those): an IK posture with the tip within 1 mm,
# every link 3 cm from the pillar (the demonstrations' clearance) and the
# elbow on the target's side, as in every demonstration.
reachability:
  tolerance: 1.0e-3
  clearance: 0.03
  self_clearance: 0.0
  elbow_side_margin: 0.05
  ik_initial_guesses: 6
  influence_distance: 0.05
  major_iterations: 300
  optimality_tolerance: 0.001
trajectory:
  n_components: 3
  stiffness: 100.0
  damping: 0.0
  reg_covar: 1.0e-4
  reconstruction_covar: 1.0e-4
  max_iter: 200
  tol: 1.0e-8
  # The tensor EM's covariance prior (map) and the attractor's end (extrapolate:
  # the last component's GMR slope until the motion's end) of the paper's table.
  covariance_prior: map
  end_of_motion: extrapolate
exploration:
  n_trials: 30
  elite_fraction: 0.5
  elite_regularization: 1.0e-6
  query_components: 2
  query_reg_covar: 1.0e-6
  discard_contact_trials: true
  # How queries are chosen (tpdrake.numerics.exploration): demonstrated (the
  # paper's: drawn from the GMM over the demonstrated task parameters),
  # least_explored, max_error, uncertainty, learning_progress or frontier.
  # `tpdrake ... --strategy NAME` overrides it. Their settings are
  # exploration.strategies (StrategyConfig, each field with its unit); left
  # out here, so the defaults apply (e.g. --set
  # exploration.strategies.candidates=500).
  strategy: demonstrated
  # What the demonstrations' rows store as achieved task parameters: recorded
  # (the paper's: what they were recorded for) or measured (each one's own
  # DS-GMR model is run once before exploration and what it reached is stored).
  demonstration_outcomes: recorded
task_model:
  # K*: a number (the paper's 2), or auto: chosen per run between 1 and
  # max_components by the held-out GMR error of the trajectory vector
  # (selection: cv_regression, over selection_folds folds), by held-out
  # likelihood (selection: cv) or by BIC (selection: bic).
  n_components: 2
  max_components: 4
  selection: cv_regression
  # What GMR conditions on: linear (the paper's: the task parameters),
  # quadratic (also their second-order monomials: each component's regression
  # bends with the task) or auto (per fit, the one with the smaller
  # cross-validated regression error).
  input_features: linear
  selection_folds: 5
  reg_covar: 1.0e-6
  n_init: 5
  max_iter: 200
  tol: 1.0e-8
simulation:
  settle: 0.5
  ds_period: 0.0
  # The paper's spring-damper runs open loop: it never sees the robot's state.
  coupling: open_loop
  coupling_bound: 0.1
  phase_gain: 20.0
evaluation:
  runs: 30
  tests: 10
  recorded_reproductions: 3
  # Trial counts of the learning curve (steps 2 and 3 on the same test
  # queries); the final trial count is always added. [] : the final one only.
  checkpoints: []
  # Test queries: demonstrated (the paper's: the demonstrated distribution)
  # or extended (uniform over the demonstrated region, one box per cluster,
  # grown by `extension` times its width on every side; unreachable targets
  # dropped and counted; errors also reported inside and outside).
  test_region: demonstrated
  extension: 0.5
  # Extended region: candidates drawn per test query at most before giving up.
  max_candidates_per_test: 50
