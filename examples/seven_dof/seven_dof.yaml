# Scenario for the arm of package://seven_dof/seven_dof.urdf, tip frame
# 'arm_tool', written by `tpdrake init examples/seven_dof/seven_dof.urdf --tip
# arm_tool --package seven_dof=examples/seven_dof --start-posture 0.0 0.5 0.0
# 1.6 0.0 0.6 0.0 -o examples/seven_dof/seven_dof.yaml`.
# Every field is below with its meaning; the method's settings are the schema's
# defaults (tpdrake/config/schema.py), the project's best measured ones.
# Joints, read from the model (7):
#   joint_1 (revolute): limits [-2.9, 2.9], M_ii 0.9063 at the start posture
#   joint_2 (revolute): limits [-2, 2], M_ii 1.407 at the start posture
#   joint_3 (revolute): limits [-2.9, 2.9], M_ii 0.3909 at the start posture
#   joint_4 (revolute): limits [-2, 2], M_ii 0.3883 at the start posture
#   joint_5 (revolute): limits [-2.9, 2.9], M_ii 0.005141 at the start posture
#   joint_6 (revolute): limits [-2, 2], M_ii 0.004867 at the start posture
#   joint_7 (revolute): limits [-3, 3], M_ii 0.0004 at the start posture
# The base is welded at plant.base_position / base_rpy; the tip reaches 1.27 m
# from it.

# Scenario name; a model file records it and refuses to load into another
# scenario.
name: seven_dof
# Base random seed (>= 0); runs derive their own seeds from it.
seed: 0

# The robot, its controller and the scene around it.
plant:
  # URDF or SDFormat file of the robot: a package:// URL (package "tpdrake" =
  # models/, others from package_paths or ROS_PACKAGE_PATH) or a path.
  model: "package://seven_dof/seven_dof.urdf"
  # Folder of each ROS-style package the robot's and the objects' model files
  # name in package:// URLs (package name -> folder); a relative folder is
  # resolved against the scenario file's folder. Packages on ROS_PACKAGE_PATH
  # are found too; these entries win over them.
  # tpdrake init: relative to this file's folder.
  package_paths:
    seven_dof: .
  # Where the robot's root body (its base link) is welded in the world: the
  # position of its frame [m] ...
  base_position: [0.0, 0.0, 0.0]
  # ... and its orientation, roll-pitch-yaw about the world's fixed x, y, z
  # axes [rad]. The default welds the base at the world origin, unrotated.
  base_rpy: [0.0, 0.0, 0.0]
  # Name of the frame whose origin is the measured tip.
  tip_frame: arm_tool
  # Discrete time step of the MultibodyPlant, also the joint controller's
  # period [s]; it divides the period of the trials' diagnostics.
  time_step: 0.002
  # Proportional gain of each joint's PD controller, one per joint
  # [N/m for a prismatic joint, N·m/rad for a revolute one].
  # tpdrake init: critically damped at w = 40 rad/s (lowered from the requested 50
  # rad/s: the explicit loop was unstable above), each joint with its own inertia
  # M_ii at the start posture: kp_i = M_ii w^2, kd_i = 2 M_ii w. The explicit PD
  # loop at this time_step is stable there and at the posture reaching the task
  # box's centre (spectral radius 0.9807 < 1). Raise w (tpdrake init --bandwidth)
  # for stiffer tracking, lower it if trials oscillate.
  kp: [1450.0, 2251.0, 625.4, 621.3, 8.226, 7.787, 0.64]
  # Derivative gain of each joint's PD controller, one per joint
  # [N·s/m or N·m·s/rad].
  kd: [72.5, 112.6, 31.27, 31.06, 0.4113, 0.3893, 0.032]
  # Largest acceleration of each joint in a trajectory sent to the real robot:
  # `tpdrake reproduce --save-trajectory` refuses one beyond it unless slowed
  # down. Empty: the model's own limits (drake:acceleration in the URDF's
  # <limit>, or SDFormat's axis/limit) [m/s^2 for a prismatic joint, rad/s^2
  # for a revolute one].
  # tpdrake init: empty, so the model's drake:acceleration limits apply: [8.0,
  # 8.0, 10.0, 10.0, 12.0, 15.0, 15.0].
  acceleration_limits: []
  # Gravity on (True) or off.
  gravity: true
  # Feed the plant's gravity torques forward to the actuators (Drake's
  # InverseDynamics in gravity-compensation mode), as a real WAM controller does.
  gravity_compensation: true
  # Joint PD law (CONTROL_MODES): "explicit" (computed from the state at the
  # start of each time_step and held over it, as libbarrett's joint loop does;
  # Drake's JointStiffnessController) or "implicit" (Drake's PD-controlled
  # actuators, solved together with the step: stable for any gains, and
  # costlier).
  control: explicit
  # Joint-space posture the trials start from, one entry per joint [rad or m];
  # empty when the start is a task parameter (reaching task: the first three
  # task parameters).
  # tpdrake init: as given; demonstrations start here.
  start_posture: [0.0, 0.5, 0.0, 1.6, 0.0, 0.6, 0.0]
  # Axis-aligned boxes in the world, modelled as collision geometry.
  obstacles: []
  # Other models in the world (tpdrake.drake.objects): tables, objects to
  # manipulate.
  objects: []

# How demonstrations are generated when the user brings none.
demonstrations:
  # Number of demonstrations P.
  count: 12
  # Number of samples M per demonstration.
  n_samples: 200
  # Sampling period of the demonstrations (and the paper's dt) [s].
  dt: 0.01
  # A --demos demonstration whose own model would come to rest farther than
  # this past its last sample, at the tip, gets a warning: its attractor ends
  # (Kv v + a) / Kp beyond a demonstration still moving at its end. A few mm
  # is what the one-sided finite differences at the last sample make of a
  # motion that does come to rest; one still moving settles tens of mm away [m].
  rest_tolerance: 0.005
  # Generator (GENERATORS): "reaching" (minimum-jerk 3D paths), "planner"
  # (collision-free arm reaches planned in Drake), "push" (a closed-loop
  # pushing teacher in Drake) or "none" (the user brings demonstrations:
  # every command that needs them takes --demos).
  # tpdrake init: none: bring demonstrations (--demos) that start at
  # plant.start_posture and rest at the end; set it to planner to plan them.
  generator: none
  # Parameters of the arm planner.
  planner:
    # Target x range (ahead of the robot), [low, high] [m].
    # tpdrake init: a box of targets in front of the start tip ([0.593, 0.0, 0.359]
    # m): centre [0.745, 0.0, 0.359] m, edges 0.153 m, reachable by IK at its centre
    # and corners. The planner generator (generator: planner) draws its targets
    # here, to either side in y.
    target_x: [0.6689, 0.8217]
    # Target |y| range (to either side; half the targets left, half right),
    # [low, high] [m].
    target_abs_y: [0.0, 0.07638]
    # Target z range, [low, high] [m].
    target_z: [0.2822, 0.4349]
    # Minimum distance of every arm link to the obstacles along the path [m].
    clearance: 0.03
    # Minimum distance between the robot's own links along the path [m]
    # (pairs the model's collision filters allow: not adjacent links).
    self_clearance: 0.0
    # Maximum distance of the planned final tip from its target [m].
    target_tolerance: 0.001
    # Smallest |y| of the elbow (the origin of joint 4's child frame) on the
    # target's side at the final posture [m]; 0: no elbow rule. The WAM's
    # reaches pass the pillar with the elbow on the target's side.
    elbow_side_margin: 0.0
    # Settings of the IK and trajectory-optimisation solves.
    solver:
      # Extra distance added to the clearance while planning the path, so that the
      # samples between the constrained path parameters keep the clearance [m].
      planning_margin: 0.005
      # Extra distance added to the clearance for the final posture [m]: the goal
      # lies strictly inside the path's distance constraint, and the arm rests
      # further from the obstacle than it passes it.
      posture_margin: 0.015
      # Influence distance offset of the minimum-distance constraints [m].
      influence_distance: 0.05
      # Number of initial guesses of the final-posture IK (the start posture
      # turned towards the target, the start posture, then uniform within the
      # joint limits).
      ik_initial_guesses: 6
      # Control points of the cubic B-spline path (at least 4).
      control_points: 10
      # Path parameters s in (0, 1) where the minimum distance is constrained.
      collision_samples: 24
      # Fine samples used to re-parameterise the path by arc length: enough that
      # the finite-difference accelerations of the re-timed path have converged.
      arc_length_samples: 20001
      # Targets tried per demonstration before giving up.
      max_attempts: 5
      # SNOPT major iteration limit of each solve.
      major_iterations: 300
      # SNOPT major optimality tolerance (dimensionless): a feasible, nearly
      # optimal path is enough, and SNOPT's tighter default is much slower.
      optimality_tolerance: 0.001

# Which task parameters the robot can reach (strategies and test regions
# that keep only reachable ones).
reachability:
  # Largest distance of the posture's tip from the target [m].
  tolerance: 0.001
  # Smallest signed distance of the robot to every obstacle [m] (0: no penetration).
  clearance: 0.0
  # Smallest signed distance between the robot's own links [m], over the
  # pairs its model's collision filters allow (never adjacent links).
  self_clearance: 0.0
  # Smallest |y| of the elbow (the origin of joint 4's child frame) on the
  # target's side [m]; 0: no elbow rule. An arm-specific rule: the WAM's
  # demonstrations pass the pillar with the elbow on the target's side.
  elbow_side_margin: 0.0
  # Initial guesses of the IK per target (the start posture turned towards
  # the target, the start posture, then uniform within the joint limits, the
  # same for every target); the first feasible posture ends the search.
  ik_initial_guesses: 6
  # Influence distance offset of the IK's minimum-distance constraints [m].
  influence_distance: 0.05
  # SNOPT major iteration limit of each IK solve.
  major_iterations: 300
  # SNOPT major optimality tolerance of each IK solve (dimensionless).
  optimality_tolerance: 0.001

# The DS-GMR encoding of each demonstration (step 1's trajectory models).
trajectory:
  # Number of Gaussian components K of the tensor GMM over [t, y].
  n_components: 4
  # Spring stiffness Kp of the virtual spring-damper (Eq. 1) [1/s^2].
  stiffness: 100.0
  # Damping Kv [1/s]; 0 selects the authors' sqrt(2 Kp).
  damping: 0.0
  # Strength of the tensor GMM's covariance prior (MAP EM,
  # tpdrake.numerics.gmm): reg_covar * I is added to a covariance holding an
  # equal share of the data [units of the data squared].
  reg_covar: 0.0001
  # sigma_rec: isotropic term added to w w^T when a covariance is rebuilt
  # from a trajectory-model vector [units of the data squared].
  reconstruction_covar: 0.0001
  # EM iteration cap of the tensor GMM.
  max_iter: 200
  # EM stops when the gain of its objective (log-likelihood plus log-prior,
  # per datapoint) falls below this [nats].
  tol: 1.0e-08
  # How reg_covar regularises the tensor GMM's covariances: "map" (a prior:
  # reg_covar * I weighs as an equal share of the data, and EM climbs the
  # posterior) or "additive" (PbDlib's EM_tensorGMM, the authors' code:
  # reg_covar * I added after every M-step, with its stopping rule).
  covariance_prior: map
  # M-steps the stopping rule cannot stop before (PbDlib's nbMinSteps; 0:
  # none).
  min_iter: 0
  # How a reproduction's attractor ends after the last component's mean time,
  # one of END_OF_MOTION (tpdrake.numerics.trajectory): "extrapolate" (the
  # paper's: that component's line up to the end of the motion, then held),
  # "hold" (held from the last mean time) or "brake" (the clock slowed down
  # to a stop at the end of the motion: the attractor ends at rest; the
  # default, since a reproduction then ends at rest and nearer its target).
  end_of_motion: brake

# Step 2: elitist regression and the exploration trials.
exploration:
  # Number of exploration trials.
  n_trials: 50
  # Fraction of the current dataset used by elitist regression (N = P/2),
  # in (0, 1].
  elite_fraction: 0.5
  # Sigma_0 = elite_regularization * I added to the elite covariance
  # [units of the task vectors squared].
  elite_regularization: 1.0e-06
  # Components of the GMM over demonstrated task parameters queries are
  # sampled from: one per cluster of demonstrated tasks (the WAM's targets
  # lie left and right of the obstacle), or "auto" (the default): chosen per
  # fit by BIC between 1 and max_query_components, at most one component
  # per Np + 1 demonstrations (tpdrake.numerics.selection).
  query_components: auto
  # Largest count tried by query_components: auto.
  max_query_components: 4
  # Regularisation of that query GMM [task-parameter units squared].
  query_reg_covar: 1.0e-06
  # Leave out of the dataset the trials whose arm touched an obstacle (a real
  # arm would be stopped there; its resting point teaches a colliding motion).
  discard_contact_trials: true
  # How queries are chosen, one of STRATEGY_NAMES (tpdrake.numerics.exploration):
  # "least_explored" (the default: the candidate farthest from every task
  # already in the dataset, the strategy that learns fastest on the built-in
  # tasks) or "demonstrated" (the paper's: sampled from the GMM over the
  # demonstrated task parameters).
  strategy: least_explored
  # What the demonstrations' rows of the dataset store as achieved task
  # parameters (DEMONSTRATION_OUTCOMES): "recorded" (the paper's: the task
  # parameters they were recorded for) or "measured" (each demonstration's
  # own DS-GMR model is run once, like an exploration trial, and what it
  # achieved is stored: the default, since a model rarely reaches exactly
  # what its demonstration did).
  demonstration_outcomes: measured
  # Settings of the strategies, the numerics' own dataclass (each field is
  # used only by the strategies its comment names).
  strategies:
    # Candidates drawn from the demonstrated distribution per proposal
    # (least_explored, max_error, uncertainty); the best-scoring one that
    # `reachable` accepts is proposed. Few candidates keep the proposals spread
    # over the distribution: with many, the best score sits on the edge of the
    # coverage ellipsoid.
    candidates: 10
    # Candidates are kept only inside the ellipsoid holding this probability
    # mass of their component of the demonstrated distribution, in (0, 1]
    # (1: no limit); far-tail queries extrapolate the regression and miss
    # widely (least_explored, max_error, uncertainty).
    candidate_coverage: 0.95
    # Nearest past trials whose mean final-point error predicts a candidate's
    # error (max_error; with fewer trials it proposes the least explored one).
    neighbours: 3
    # Trials a cell holds before it splits in two, along its widest dimension
    # at the trials' median (learning_progress).
    cell_capacity: 8
    # Recent trials of a cell whose older and newer halves are compared: the
    # progress is |mean error (older) - mean error (newer)| [m] (learning_progress).
    progress_window: 8
    # Share of picks of a uniformly random cell instead of one by progress,
    # in [0, 1] (learning_progress).
    random_share: 0.2
    # Softmax temperature over the cells' progress, relative to the largest
    # progress (dimensionless, > 0; smaller: greedier) (learning_progress).
    progress_temperature: 0.25
    # Growth of the demonstrated task parameters' bounding box the cells tile,
    # on every side, as a fraction of its width per dimension (learning_progress).
    cell_margin: 0.1
    # Draws of the demonstrated distribution per proposal, the first inside
    # the picked cell taken; none inside: uniform in the cell (learning_progress).
    cell_draws: 200
    # Initial step from a reached point toward a target, in widths of the
    # demonstrated region per dimension (frontier; its target region is the
    # demonstrated region grown by evaluation.extension).
    frontier_step: 0.25
    # Smallest step after shrinking [demonstrated widths] (frontier).
    frontier_min_step: 0.02
    # Largest step after growing [demonstrated widths] (frontier).
    frontier_max_step: 1.0
    # Factor on an anchor's step after a bad miss, a contact or an unreachable
    # proposal, in (0, 1] (frontier).
    frontier_shrink: 0.5
    # Factor on an anchor's step after a trial within miss_error, >= 1 (frontier).
    frontier_grow: 1.5
    # Final-point error above which a trial misses badly [m] (frontier); a
    # trial within it adds its measured point to the reached ones.
    miss_error: 0.05
    # Targets drawn in the target region per proposal; each gives one step
    # from its nearest reached point, the first reachable one is proposed (frontier).
    frontier_targets: 20

# Step 3: the task-space GMM and its GMR.
task_model:
  # Number of components K* of the task-space GMM, or "auto" (the default):
  # chosen per run between 1 and max_components, by `selection`.
  n_components: auto
  # Largest K* tried by n_components: auto.
  max_components: 4
  # How n_components: auto chooses K*, one of SELECTION_CRITERIA
  # (tpdrake.numerics.selection): "cv_regression" (held-out GMR error of the
  # trajectory vector given the task parameters, over selection_folds folds:
  # the criterion that scores what the task model is used for), "cv"
  # (held-out log-likelihood) or "bic" (Bayesian information criterion of a
  # fit on all task vectors).
  selection: cv_regression
  # Folds of the cross-validated choices (K*, input features), >= 2.
  selection_folds: 5
  # What GMR conditions on, one of INPUT_FEATURES (tpdrake.numerics.features):
  # "linear" (the paper's: the task parameters), "quadratic" (the task
  # parameters and their second-order monomials, so each component's
  # regression bends with the task) or "auto" (per fit, whichever of the two
  # has the smaller cross-validated regression error, over selection_folds
  # folds: the default, since which one wins depends on the task).
  input_features: auto
  # How a query's trajectory is read from the conditional mixture, one of
  # RETRIEVALS (tpdrake.numerics.model_file): "mean" (GMR, the paper's) or
  # "mode" (the conditional mean of the component most responsible for the
  # query: one demonstrated solution where the mean would average two
  # incompatible ones, e.g. both elbow sides of an obstacle).
  retrieval: mean
  # Strength of the covariance prior (MAP EM, tpdrake.numerics.gmm):
  # reg_covar * I is added to a covariance holding an equal share of the
  # data [units of the task vectors squared].
  reg_covar: 1.0e-06
  # Number of EM restarts (k-means++ initialisations); the best is kept.
  n_init: 5
  # EM iteration cap.
  max_iter: 200
  # EM stops when the gain of its objective (log-likelihood plus log-prior,
  # per datapoint) falls below this [nats].
  tol: 1.0e-08

# How one trial is run before it is measured.
simulation:
  # Time the arm is left to settle after the motion before measuring [s]:
  # an arm still lagging its attractor at the motion's end would hide the
  # model's error.
  settle: 0.5
  # Update period of the DS-GMR system (0 = the plant's time step) [s].
  ds_period: 0.0
  # How the DS-GMR spring-damper sees the measured robot state (COUPLINGS):
  # open_loop (not at all), reset (to the robot's state when the tracking
  # error exceeds coupling_bound) or phase_stop (the attractor's clock slows
  # by 1 / (1 + phase_gain * (error - coupling_bound)) beyond the bound).
  coupling: reset
  # Tracking error max_i |q_i - q_d,i| beyond which the coupling acts [rad or m].
  coupling_bound: 0.1
  # Phase stopping's gain [1/rad or 1/m].
  phase_gain: 20.0

# The campaign: runs, test queries and learning-curve checkpoints.
evaluation:
  # Number of independent runs of the whole procedure.
  runs: 30
  # Number of test queries per run and step.
  tests: 10
  # Number of step-3 reproductions drawn in the recording.
  recorded_reproductions: 3
  # Trial counts at which the learning curve is measured (steps 2 and 3 on
  # the run's test queries); the final trial count is always added.
  checkpoints: []
  # Where test queries come from (TEST_REGIONS): "demonstrated" (the
  # demonstrated distribution) or "extended" (the demonstrated region grown
  # by `extension` on every side, reachable targets only).
  test_region: demonstrated
  # Growth of the demonstrated region on every side, as a fraction of its
  # width per task dimension (0.5: half its width).
  extension: 0.5
  # Extended test region: candidates drawn per test query at most, before
  # giving up (unreachable candidates are dropped and counted).
  max_candidates_per_test: 50
  # Components of the GMM over the demonstrated task parameters that test
  # queries come from: "exploration" (exploration.query_components' count),
  # "auto" or an integer; fixing it scores campaigns that differ in
  # exploration.query_components on the same test queries.
  test_query_components: exploration

# What a trial measures as the task parameters it achieved.
measurement:
  # Body whose origin is measured; "" measures the robot's tip frame
  # (plant.tip_frame).
  body: ""
  # World coordinates of the measured point that are the goal (0 = x, 1 = y, 2 = z).
  dims: [0, 1, 2]
  # A measured body that moved less than this in the horizontal plane was
  # never pushed (never touched) [m].
  min_displacement: 0.002
  # A measured body whose z axis ends tilted more than this from the world's
  # tipped over [deg].
  max_tilt: 20.0
  # A measured body that ends lower than its start by more than this left
  # the table [m].
  max_drop: 0.02

# The disturbed reproductions of `tpdrake evaluate --robustness`.
robustness:
  # Cases run, a subset of ROBUSTNESS_CASES ("target_jump" needs a task that
  # measures the tip at a 3-D goal).
  cases: [target_jump, push, start_offset]
  # Test queries of each run reproduced per case (0 = all of the run's).
  queries: 0
  # Fraction of the motion at which the goal jumps.
  jump_at: 0.3
  # Distance the goal jumps [m], in a direction drawn uniformly on the sphere
  # per query (the run's robustness stream).
  jump_size: 0.1
  # Robot link pushed ("" = the body of plant.tip_frame).
  push_link: ""
  # Size of the push [N], a constant force at the link's origin.
  push_force: 50.0
  # Direction of the push in the world (normalised).
  push_direction: [0.0, 0.0, 1.0]
  # Fraction of the motion at which the push starts.
  push_at: 0.3
  # Length of the push [s].
  push_duration: 0.1
  # Offset of every joint of the start posture, each with a random sign
  # [rad or m]: the robot and the spring-damper start there, at rest.
  start_offset: 0.2
  # A pushed tip has recovered once it stays this close to its undisturbed
  # path to the trial's end [m].
  recovered: 0.01
