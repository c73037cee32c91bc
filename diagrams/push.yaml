# Pushing a box to a goal on a table: the learner of the two
# reaching tasks, unchanged, on a task whose measured parameters are an
# object's final position, the outcome of contact and friction. The pusher is
# the reaching task's point robot carrying a fork of two spherical fingertips
# (models/pusher3.urdf, which says why two); the box a 0.1 m cube of 0.5 kg,
# friction 0.5 (models/push_box.sdf), on a table (models/push_table.sdf).
# Task parameters: the box centre's final x, y after the motion and the
# settling (Np = 2, `measurement`). K = 4 gives N_t = 32 and a 34-D task space.
# The best measured settings of this task; push-paper.yaml has the
# paper's (the method's choices only: tests/test_presets.py lists them).
name: push
seed: 0
plant:
  model: package://tpdrake/pusher3.urdf
  tip_frame: pusher_tool
  # 5 ms: a teacher's push ends where it ends at a finer step, to far less than
  # the task's errors, at a fraction of the cost.
  time_step: 0.005
  # A compliant position controller (100 N/m, critically damped for the 1 kg
  # fork), as an impedance-controlled arm in contact: while the box slides,
  # the fork lags its reference by friction / kp (2.45 N / 100 N/m = 2.5 cm).
  # The teacher closes the loop on the box, but its demonstration records the
  # fork's actual path, and a reproduction of that path lags again: a
  # demonstration reproduced from its own DS-GMR model leaves the box short of
  # its goal. Exploration measures where the box goes and learns to push
  # further.
  kp: [100.0, 100.0, 100.0]
  kd: [20.0, 20.0, 20.0]
  # Largest acceleration of an exported trajectory (`reproduce --save-trajectory`)
  # [m/s^2]: about 1 g, well above what this scenario's reproductions need.
  acceleration_limits: [10.0, 10.0, 10.0]
  gravity: true
  gravity_compensation: true
  # The PD law computed at the start of each step and held over it (Drake's
  # JointStiffnessController), as in the reaching tasks.
  control: explicit
  # The fork starts 0.085 m behind the box's back face and 0.06 m above the
  # table; it pushes at 0.04 m, below the box centre (0.05 m), so a push never
  # tips the box (a cube pushed at height h tips only if h > a / (2 mu) = 0.1 m).
  start_posture: [0.25, 0.0, 0.06]
  obstacles: []
  objects:
    # The table's top surface at z = 0, x 0.1-0.9 m, |y| <= 0.4 m.
    - model: package://tpdrake/push_table.sdf
      position: [0.5, 0.0, 0.0]
      fixed: true
    # The box resting on it, centre at (0.4, 0, 0.05) m, faces along x and y.
    - model: package://tpdrake/push_box.sdf
      position: [0.4, 0.0, 0.05]
      fixed: false
measurement:
  # The box's centre, x and y; the start is no task parameter (fixed posture).
  body: push_box
  dims: [0, 1]
  # A trial fails (left out of the dataset) when the box moved less than
  # 2 mm (never touched), ends tilted more than 20 degrees (tipped over) or
  # 2 cm lower than it started (left the table).
  min_displacement: 0.002
  max_tilt: 20.0
  max_drop: 0.02
demonstrations:
  count: 10
  # 1.49 s: the approach (0.3 s) and the push (1.1 s), then a short hold.
  n_samples: 150
  dt: 0.01
  generator: push
  push:
    # Goals 0.12-0.28 m ahead of the box's start and up to 0.05 m to either
    # side: pushes of 0.12-0.28 m within 23 degrees of straight ahead (+x);
    # the Gaussian fitted to their outcomes, which queries come from, reaches
    # about 30 degrees. Why a rectangle, not a wedge of 0.1-0.3 m and +-30
    # degrees: one Gaussian over a wedge puts queries at short pushes 40-50
    # degrees to the side, which no demonstration shows. Why +-0.05 m: the
    # fork moves the box sideways only through friction, and a short push far
    # to the side turns the box.
    goal_forward: [0.12, 0.28]
    goal_sideways: [-0.05, 0.05]
    approach_time: 0.3
    approach_gap: 0.01
    push_height: 0.04
    push_time: 1.1
    feedback_gain: 10.0
    max_attempts: 5
trajectory:
  n_components: 4
  stiffness: 100.0
  damping: 0.0
  reg_covar: 1.0e-4
  reconstruction_covar: 1.0e-4
  # 5 EM iterations: the push demonstrations' encodings reproduce their pushes
  # best when EM stops early (docs/push.md); 200 in push-paper. tol 0 runs
  # exactly max_iter iterations: the early stop is chosen, so no fit warns
  # that it did not converge.
  max_iter: 5
  tol: 0.0
  # brake: the attractor's clock slows to a stop at the end of the motion, so
  # a reproduction ends at rest (docs/method.md); push-paper extrapolates.
  end_of_motion: brake
exploration:
  # 40 trials: with the 30 test reproductions, 70 trials per run keep the
  # 30-run campaign short.
  n_trials: 40
  elite_fraction: 0.5
  elite_regularization: 1.0e-6
  query_components: 1
  query_reg_covar: 1.0e-6
  # Trials whose box failed (never touched, tipped over, left the table) are
  # left out of the dataset.
  discard_contact_trials: true
  # least_explored learns fastest on every built-in task (docs/exploration.md);
  # the paper's is demonstrated (push-paper).
  strategy: least_explored
  # measured: each demonstration's row stores what its own model reaches
  # (docs/task_model.md); the paper's is recorded (push-paper).
  demonstration_outcomes: measured
task_model:
  # K* = 2, as the WAM's. In this 2-D task space the step-3 model and step 2's
  # elitist regression over the nearest half of the data are about equally
  # accurate whatever K* (docs/task_model.md gives the study); many
  # components make a few runs' step 3 much worse.
  n_components: 2
  # What GMR conditions on: linear (the paper's: the task parameters),
  # quadratic (also their second-order monomials) or auto (per fit, by
  # cross-validated regression error).
  # quadratic: the best measured on this task (docs/push.md); the paper's is
  # linear (push-paper).
  input_features: quadratic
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

robustness:
  # The task's goal is where the box ends, not a point the tip reaches: the
  # goal cannot jump during the motion.
  cases: [push, start_offset]
  # The pusher is a compliant 1 kg Cartesian robot: 20 N for 0.1 s moves its
  # tool over 5 cm off its path. Its joints are metres: 5 cm per axis.
  push_force: 20.0
  start_offset: 0.05
