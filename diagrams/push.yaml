# Pushing a box to a goal on a table (issue 12): the same learner as the two
# reaching tasks, but the measured task parameters are an object's final
# position, the outcome of contact and friction. The pusher is the reaching
# task's point robot with a spherical fingertip (models/pusher3.urdf); the box
# a 0.1 m cube of 0.5 kg, friction 0.5 (models/push_box.sdf), on a table
# (models/push_table.sdf). Task parameters: the box centre's final x, y after
# the motion and the settling (Np = 2). K = 4 gives N_t = 32 and a 34-D task
# space.
name: push
seed: 0
plant:
  model: package://tpdrake/pusher3.urdf
  tip_frame: pusher_tool
  # 4 ms: half the cost of 2 ms (a trial with contact costs about twice a
  # reaching trial); a straight 0.28 m push ends 0.04 mm from where it ends
  # at 2 ms (measured).
  time_step: 0.005
  kp: [100.0, 100.0, 100.0]
  kd: [20.0, 20.0, 20.0]
  gravity: true
  gravity_compensation: true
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
  body: push_box
  dims: [0, 1]
  min_displacement: 0.002
  max_tilt: 20.0
  max_drop: 0.02
demonstrations:
  count: 10
  n_samples: 150
  dt: 0.01
  generator: push
  push:
    # Goals 0.12-0.28 m ahead of the box's start and up to 0.06 m to either
    # side: pushes of 0.12-0.29 m within 27 degrees of straight ahead (+x).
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
  max_iter: 200
  tol: 1.0e-8
exploration:
  n_trials: 30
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
