# Paper III-A: 3D reaching with bell-shaped paths. Task parameters are the
# start and end point (Np = 6); K = 4 gives N_t = 32 and a 38-D task space.
# The best measured settings of this task; reaching-paper.yaml has the
# paper's (the method's choices only: tests/test_presets.py lists them).
name: reaching
seed: 0
plant:
  model: package://tpdrake/point3.urdf
  tip_frame: point_tool
  # 2 ms: the step of the WAM scenario (its controller's 500 Hz period), kept for
  # the point robot so that both tasks run under the same discrete control.
  time_step: 0.002
  # PD gains of the three prismatic joints [N/m, N*s/m]: on the 1 kg point a
  # critically damped loop (natural frequency sqrt(2500 / 1) = 50 rad/s, damping
  # ratio 100 / (2 * sqrt(2500 * 1)) = 1).
  kp: [2500.0, 2500.0, 2500.0]
  kd: [100.0, 100.0, 100.0]
  # The point's weight (9.8 N on the vertical joint) is fed forward.
  # Largest acceleration of an exported trajectory (`reproduce --save-trajectory`)
  # [m/s^2]: about 1 g, well above what this scenario's reproductions need.
  acceleration_limits: [10.0, 10.0, 10.0]
  gravity: true
  gravity_compensation: true
  # Explicit PD at the 2 ms step, as for the WAM (docs/method.md, "Where
  # tpdrake departs from the paper", says why).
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
  # brake: the attractor's clock slows to a stop at the end of the motion, so
  # a reproduction ends at rest (docs/method.md); reaching-paper extrapolates.
  end_of_motion: brake
exploration:
  n_trials: 50
  elite_fraction: 0.5
  elite_regularization: 1.0e-6
  query_components: 1
  query_reg_covar: 1.0e-6
  discard_contact_trials: true
  # How queries are chosen (tpdrake.numerics.exploration): demonstrated (the
  # paper's: drawn from the GMM over the demonstrated task parameters),
  # least_explored, max_error, uncertainty, learning_progress or frontier.
  # `tpdrake ... --strategy NAME` overrides it. Their settings are
  # exploration.strategies (StrategyConfig, each field with its unit); left
  # out here, so the defaults apply (e.g. --set
  # exploration.strategies.candidates=500).
  # least_explored learns fastest on every built-in task (docs/exploration.md);
  # the paper's is demonstrated (reaching-paper).
  strategy: least_explored
  # What the demonstrations' rows store as achieved task parameters: recorded
  # (the paper's: what they were recorded for) or measured (each one's own
  # DS-GMR model is run once before exploration and what it reached is stored).
  # measured: each demonstration's row stores what its own model reaches
  # (docs/task_model.md); the paper's is recorded (reaching-paper).
  demonstration_outcomes: measured
task_model:
  # K*: a number (the paper's 1), or auto: chosen per run between 1 and
  # max_components by the held-out GMR error of the trajectory vector
  # (selection: cv_regression, over selection_folds folds), by held-out
  # likelihood (selection: cv) or by BIC (selection: bic).
  n_components: 1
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
  # Reset the spring-damper to the measured robot state when the tracking
  # error exceeds coupling_bound (docs/disturbances.md).
  coupling: reset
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

robustness:
  # The point robot is a 1 kg body: 200 N for 0.1 s moves it well over 5 cm
  # off its path. Its joints are metres: the start offset is 5 cm per axis.
  push_force: 200.0
  start_offset: 0.05
