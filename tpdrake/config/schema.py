"""The scenario schema: typed dataclasses of every setting of an experiment.

A :class:`Scenario` holds every number of an experiment: the plant, the
scene, the demonstrations, the DS-GMR trajectory encoding, the exploration,
the task model and the evaluation protocol. The dataclasses are read from
``diagrams/*.yaml`` by :func:`pydrake.common.yaml.yaml_load_typed`
(:mod:`tpdrake.config.loading`), so every field's type is its YAML type and
an unknown key is an error. "The seed is always deterministic in the
Scenario; a caller who wants randomness must populate this value."

Each field carries a comment with its unit and meaning; the checks a type
cannot express (signs, lengths, names) are :mod:`tpdrake.config.validation`.
Settings that belong to the numerics are their dataclasses, embedded here
(``exploration.strategies`` is
:class:`tpdrake.numerics.exploration.StrategyConfig`).

The module holds every section, so it runs past the usual length: a reader
looks a field up in one place, in the order a scenario file lists them.
"""

import dataclasses
import math
from dataclasses import dataclass, field

from tpdrake.errors import UserError
from tpdrake.numerics.exploration import StrategyConfig
from tpdrake.numerics.layout import START_DIMS, TaskLayout

CONTROL_MODES = ("explicit", "implicit")
"""Values of ``plant.control``."""

GENERATORS = ("reaching", "planner", "push", "none")
"""Values of ``demonstrations.generator`` ("none": the user brings demonstrations)."""

RENAMED_FIELDS = {
    "demonstrations.wam": "demonstrations.planner",
    "demonstrations.wam.planner": "demonstrations.planner.solver",
    "demonstrations.wam.planner.elbow_side_margin": "demonstrations.planner.elbow_side_margin",
}
"""Scenario fields that have a new name: old dotted path -> new one. A scenario
using an old name is refused with the new one (no alias)."""

RENAMED_GENERATORS = {"wam": "planner"}
"""Values of ``demonstrations.generator`` that have a new name."""

DEMONSTRATION_OUTCOMES = ("recorded", "measured")
"""Values of ``exploration.demonstration_outcomes``."""

TEST_REGIONS = ("demonstrated", "extended")
"""Values of ``evaluation.test_region``."""

COUPLINGS = ("open_loop", "reset", "phase_stop")
"""Values of ``simulation.coupling``."""

ROBUSTNESS_CASES = ("target_jump", "push", "start_offset")
"""Values of ``robustness.cases``: the disturbances of ``tpdrake evaluate --robustness``."""

MODELS_PACKAGE = "tpdrake"
"""The package name of the project's ``models/`` folder (``package://tpdrake/wam4.urdf``)."""


class ScenarioError(UserError, ValueError):
    """A scenario file or name that cannot be used (the message says why)."""


@dataclass
class BoxObstacle:
    """An axis-aligned box fixed in the world, used as collision geometry."""

    # Centre of the box in the world frame [m].
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Full edge lengths along world x, y, z [m].
    size: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])


@dataclass
class SceneObject:
    """A model added to the world beside the robot: a fixed table, a box to push."""

    # SDFormat or URDF file of exactly one model, a package:// URL (package
    # "tpdrake" = models/) or a path.
    model: str = ""
    # Position of the model's root body origin in the world: where it is welded
    # (fixed) or where it rests at the start of every trial (free) [m].
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Weld the model to the world (True) or leave its root body free to move.
    fixed: bool = False


@dataclass
class PlantConfig:
    """The simulated robot: a URDF under PD joint-position control."""

    # URDF or SDFormat file of the robot: a package:// URL (package "tpdrake" =
    # models/, others from package_paths or ROS_PACKAGE_PATH) or a path.
    model: str = "package://tpdrake/point3.urdf"
    # Folder of each ROS-style package the robot's and the objects' model files
    # name in package:// URLs (package name -> folder); a relative folder is
    # resolved against the scenario file's folder. Packages on ROS_PACKAGE_PATH
    # are found too; these entries win over them.
    package_paths: dict[str, str] = field(default_factory=dict)
    # Where the robot's root body (its base link) is welded in the world: the
    # position of its frame [m] ...
    base_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # ... and its orientation, roll-pitch-yaw about the world's fixed x, y, z
    # axes [rad]. The default welds the base at the world origin, unrotated.
    base_rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Name of the frame whose origin is the measured tip.
    tip_frame: str = "point_tool"
    # Discrete time step of the MultibodyPlant, also the joint controller's
    # period [s]; it divides the period of the trials' diagnostics.
    time_step: float = 0.001
    # Proportional gain of each joint's PD controller, one per joint
    # [N/m for a prismatic joint, N·m/rad for a revolute one].
    kp: list[float] = field(default_factory=lambda: [400.0, 400.0, 400.0])
    # Derivative gain of each joint's PD controller, one per joint
    # [N·s/m or N·m·s/rad].
    kd: list[float] = field(default_factory=lambda: [40.0, 40.0, 40.0])
    # Largest acceleration of each joint in a trajectory sent to the real robot:
    # `tpdrake reproduce --save-trajectory` refuses one beyond it unless slowed
    # down. Empty: the model's own limits (drake:acceleration in the URDF's
    # <limit>, or SDFormat's axis/limit) [m/s^2 for a prismatic joint, rad/s^2
    # for a revolute one].
    acceleration_limits: list[float] = field(default_factory=list)
    # Gravity on (True) or off.
    gravity: bool = True
    # Feed the plant's gravity torques forward to the actuators (Drake's
    # InverseDynamics in gravity-compensation mode), as a real WAM controller does.
    gravity_compensation: bool = True
    # Joint PD law (CONTROL_MODES): "explicit" (computed from the state at the
    # start of each time_step and held over it, as libbarrett's joint loop does;
    # Drake's JointStiffnessController) or "implicit" (Drake's PD-controlled
    # actuators, solved together with the step: stable for any gains, and
    # costlier).
    control: str = "explicit"
    # Joint-space posture the trials start from, one entry per joint [rad or m];
    # empty when the start is a task parameter (reaching task: the first three
    # task parameters).
    start_posture: list[float] = field(default_factory=list)
    # Axis-aligned boxes in the world, modelled as collision geometry.
    obstacles: list[BoxObstacle] = field(default_factory=list)
    # Other models in the world (tpdrake.drake.objects): tables, objects to
    # manipulate.
    objects: list[SceneObject] = field(default_factory=list)


@dataclass
class ReachingDemoConfig:
    """Bell-shaped (minimum-jerk) 3D reaches between random start and end points."""

    # Lower corner of the box start points are drawn from [m].
    start_low: list[float] = field(default_factory=lambda: [-0.1, -0.1, 0.0])
    # Upper corner of the box start points are drawn from [m].
    start_high: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1])
    # Lower corner of the box end points are drawn from [m].
    end_low: list[float] = field(default_factory=lambda: [0.3, -0.2, 0.0])
    # Upper corner of the box end points are drawn from [m].
    end_high: list[float] = field(default_factory=lambda: [0.5, 0.2, 0.2])
    # Peak upward lift of the path per squared reach distance [1/m]
    # (lift = gain * |p1 - p0|^2 at mid-motion): it makes the task family
    # non-linear in the task parameters.
    lift_gain: float = 1.0


@dataclass
class PlannerSolverConfig:
    """Settings of the arm planner's solves: IK of the final posture, trajectory optimisation."""

    # Extra distance added to the clearance while planning the path, so that the
    # samples between the constrained path parameters keep the clearance [m].
    planning_margin: float = 0.005
    # Extra distance added to the clearance for the final posture [m]: the goal
    # lies strictly inside the path's distance constraint, and the arm rests
    # further from the obstacle than it passes it.
    posture_margin: float = 0.015
    # Influence distance offset of the minimum-distance constraints [m].
    influence_distance: float = 0.05
    # Number of initial guesses of the final-posture IK (the start posture
    # turned towards the target, the start posture, then uniform within the
    # joint limits).
    ik_initial_guesses: int = 6
    # Control points of the cubic B-spline path (at least 4).
    control_points: int = 10
    # Path parameters s in (0, 1) where the minimum distance is constrained.
    collision_samples: int = 24
    # Fine samples used to re-parameterise the path by arc length: enough that
    # the finite-difference accelerations of the re-timed path have converged.
    arc_length_samples: int = 20001
    # Targets tried per demonstration before giving up.
    max_attempts: int = 5
    # SNOPT major iteration limit of each solve.
    major_iterations: int = 300
    # SNOPT major optimality tolerance (dimensionless): a feasible, nearly
    # optimal path is enough, and SNOPT's tighter default is much slower.
    optimality_tolerance: float = 1e-3


@dataclass
class PlannedReachConfig:
    """Collision-free reaches of a fixed-start arm to targets on its left and right.

    Any arm with a ``plant.start_posture`` whose tip position is the goal:
    IK of the final posture, then B-spline trajectory optimisation
    (tpdrake.drake.planning).
    """

    # Target x range (ahead of the robot), [low, high] [m].
    target_x: list[float] = field(default_factory=lambda: [0.5, 0.7])
    # Target |y| range (to either side; half the targets left, half right),
    # [low, high] [m].
    target_abs_y: list[float] = field(default_factory=lambda: [0.2, 0.4])
    # Target z range, [low, high] [m].
    target_z: list[float] = field(default_factory=lambda: [0.3, 0.5])
    # Minimum distance of every arm link to the obstacles along the path [m].
    clearance: float = 0.03
    # Minimum distance between the robot's own links along the path [m]
    # (pairs the model's collision filters allow: not adjacent links).
    self_clearance: float = 0.0
    # Maximum distance of the planned final tip from its target [m].
    target_tolerance: float = 1e-3
    # Smallest |y| of the elbow (the origin of joint 4's child frame) on the
    # target's side at the final posture [m]; 0: no elbow rule. The WAM's
    # reaches pass the pillar with the elbow on the target's side.
    elbow_side_margin: float = 0.0
    # Settings of the IK and trajectory-optimisation solves.
    solver: PlannerSolverConfig = field(default_factory=PlannerSolverConfig)


@dataclass
class PushDemoConfig:
    """The pushing teacher (tpdrake.drake.pushing): goals and its closed-loop controller."""

    # Range of the goal's offset from the box's start straight ahead (world +x),
    # [low, high] [m].
    goal_forward: list[float] = field(default_factory=lambda: [0.12, 0.28])
    # Range of the goal's offset from the box's start sideways (world +y),
    # [low, high] [m].
    goal_sideways: list[float] = field(default_factory=lambda: [-0.06, 0.06])
    # Duration of the approach, from the start posture to behind the box [s].
    approach_time: float = 0.3
    # Gap between the fingertips and the box's back face at the end of the approach [m].
    approach_gap: float = 0.01
    # Height of the fingertips' centres in the world while pushing [m].
    push_height: float = 0.04
    # Duration of the push, a minimum-jerk motion from the approach's end to
    # behind the goal (the same for every distance) [s].
    push_time: float = 1.2
    # Integral feedback: the fingertips' reference moves on at this rate times
    # the box's lag (x, y) behind where the planned push would put it (the
    # compliant pusher lags while the box slides, the box slips sideways
    # along the fork) [1/s].
    feedback_gain: float = 10.0
    # Goals tried per demonstration before giving up (a failed push is redone
    # with a new goal).
    max_attempts: int = 5


@dataclass
class DemonstrationConfig:
    """How demonstrations are generated when the user brings none."""

    # Number of demonstrations P.
    count: int = 12
    # Number of samples M per demonstration.
    n_samples: int = 200
    # Sampling period of the demonstrations (and the paper's dt) [s].
    dt: float = 0.01
    # A --demos demonstration whose own model would come to rest farther than
    # this past its last sample, at the tip, gets a warning: its attractor ends
    # (Kv v + a) / Kp beyond a demonstration still moving at its end. A few mm
    # is what the one-sided finite differences at the last sample make of a
    # motion that does come to rest; one still moving settles tens of mm away [m].
    rest_tolerance: float = 5e-3
    # Generator (GENERATORS): "reaching" (minimum-jerk 3D paths), "planner"
    # (collision-free arm reaches planned in Drake), "push" (a closed-loop
    # pushing teacher in Drake) or "none" (the user brings demonstrations:
    # every command that needs them takes --demos).
    generator: str = "reaching"
    # Parameters of the reaching generator.
    reaching: ReachingDemoConfig = field(default_factory=ReachingDemoConfig)
    # Parameters of the arm planner.
    planner: PlannedReachConfig = field(default_factory=PlannedReachConfig)
    # Parameters of the pushing teacher.
    push: PushDemoConfig = field(default_factory=PushDemoConfig)


@dataclass
class ReachabilityConfig:
    """Which task parameters the robot can reach (tpdrake.drake.reachability).

    Asked by the strategies that keep only reachable queries (least_explored,
    max_error, uncertainty, frontier) and by the extended test region. A
    fixed-start arm (a ``plant.start_posture``, the tip's x, y, z measured)
    reaches a target when Drake's IK finds a posture within the joint limits
    with the tip within ``tolerance`` of it, every link ``clearance`` from the
    obstacles, its non-adjacent links ``self_clearance`` from each other and,
    when ``elbow_side_margin`` > 0, the elbow on the target's side. The
    Cartesian point robot (the start in the task parameters) reaches both of
    its points when they are within its joint limits and ``clearance`` from
    the obstacles. A measured body's goals are all admitted.
    """

    # Largest distance of the posture's tip from the target [m].
    tolerance: float = 1e-3
    # Smallest signed distance of the robot to every obstacle [m] (0: no penetration).
    clearance: float = 0.0
    # Smallest signed distance between the robot's own links [m], over the
    # pairs its model's collision filters allow (never adjacent links).
    self_clearance: float = 0.0
    # Smallest |y| of the elbow (the origin of joint 4's child frame) on the
    # target's side [m]; 0: no elbow rule. An arm-specific rule: the WAM's
    # demonstrations pass the pillar with the elbow on the target's side.
    elbow_side_margin: float = 0.0
    # Initial guesses of the IK per target (the start posture turned towards
    # the target, the start posture, then uniform within the joint limits, the
    # same for every target); the first feasible posture ends the search.
    ik_initial_guesses: int = 6
    # Influence distance offset of the IK's minimum-distance constraints [m].
    influence_distance: float = 0.05
    # SNOPT major iteration limit of each IK solve.
    major_iterations: int = 300
    # SNOPT major optimality tolerance of each IK solve (dimensionless).
    optimality_tolerance: float = 1e-3


@dataclass
class TrajectoryConfig:
    """DS-GMR encoding of each demonstration (paper II-C)."""

    # Number of Gaussian components K of the tensor GMM over [t, y].
    n_components: int = 4
    # Spring stiffness Kp of the virtual spring-damper (Eq. 1) [1/s^2].
    stiffness: float = 100.0
    # Damping Kv [1/s]; 0 selects the authors' sqrt(2 Kp).
    damping: float = 0.0
    # Strength of the tensor GMM's covariance prior (MAP EM,
    # tpdrake.numerics.gmm): reg_covar * I is added to a covariance holding an
    # equal share of the data [units of the data squared].
    reg_covar: float = 1e-4
    # sigma_rec: isotropic term added to w w^T when a covariance is rebuilt
    # from a trajectory-model vector [units of the data squared].
    reconstruction_covar: float = 1e-4
    # EM iteration cap of the tensor GMM.
    max_iter: int = 200
    # EM stops when the gain of its objective (log-likelihood plus log-prior,
    # per datapoint) falls below this [nats].
    tol: float = 1e-8
    # How reg_covar regularises the tensor GMM's covariances: "map" (a prior:
    # reg_covar * I weighs as an equal share of the data, and EM climbs the
    # posterior) or "additive" (PbDlib's EM_tensorGMM, the authors' code:
    # reg_covar * I added after every M-step, with its stopping rule).
    covariance_prior: str = "map"
    # M-steps the stopping rule cannot stop before (PbDlib's nbMinSteps; 0:
    # none).
    min_iter: int = 0
    # How a reproduction's attractor ends after the last component's mean time,
    # one of END_OF_MOTION (tpdrake.numerics.trajectory): "extrapolate" (the
    # paper's: that component's line up to the end of the motion, then held),
    # "hold" (held from the last mean time) or "brake" (the clock slowed down
    # to a stop at the end of the motion: the attractor ends at rest; the
    # default, since a reproduction then ends at rest and nearer its target).
    end_of_motion: str = "brake"

    @property
    def damping_gain(self) -> float:
        """Kv actually used: ``damping`` or sqrt(2 Kp) when it is 0 [1/s]."""
        return self.damping if self.damping > 0 else math.sqrt(2.0 * self.stiffness)


@dataclass
class ExplorationConfig:
    """Step 2: elitist regression and self-guided exploration (paper II-D)."""

    # Number of exploration trials.
    n_trials: int = 50
    # Fraction of the current dataset used by elitist regression (N = P/2),
    # in (0, 1].
    elite_fraction: float = 0.5
    # Sigma_0 = elite_regularization * I added to the elite covariance
    # [units of the task vectors squared].
    elite_regularization: float = 1e-6
    # Components of the GMM over demonstrated task parameters queries are
    # sampled from: one per cluster of demonstrated tasks (the WAM's targets
    # lie left and right of the obstacle), or "auto" (the default): chosen per
    # fit by BIC between 1 and max_query_components, at most one component
    # per Np + 1 demonstrations (tpdrake.numerics.selection).
    query_components: int | str = "auto"
    # Largest count tried by query_components: auto.
    max_query_components: int = 4
    # Regularisation of that query GMM [task-parameter units squared].
    query_reg_covar: float = 1e-6
    # Leave out of the dataset the trials whose arm touched an obstacle (a real
    # arm would be stopped there; its resting point teaches a colliding motion).
    discard_contact_trials: bool = True
    # How queries are chosen, one of STRATEGY_NAMES (tpdrake.numerics.exploration):
    # "least_explored" (the default: the candidate farthest from every task
    # already in the dataset, the strategy that learns fastest on the built-in
    # tasks) or "demonstrated" (the paper's: sampled from the GMM over the
    # demonstrated task parameters).
    strategy: str = "least_explored"
    # What the demonstrations' rows of the dataset store as achieved task
    # parameters (DEMONSTRATION_OUTCOMES): "recorded" (the paper's: the task
    # parameters they were recorded for) or "measured" (each demonstration's
    # own DS-GMR model is run once, like an exploration trial, and what it
    # achieved is stored: the default, since a model rarely reaches exactly
    # what its demonstration did).
    demonstration_outcomes: str = "measured"
    # Settings of the strategies, the numerics' own dataclass (each field is
    # used only by the strategies its comment names).
    strategies: StrategyConfig = field(default_factory=StrategyConfig)


@dataclass
class TaskModelConfig:
    """Step 3: GMM over task vectors and GMR x[p] -> x[t] (paper II-E)."""

    # Number of components K* of the task-space GMM, or "auto" (the default):
    # chosen per run between 1 and max_components, by `selection`.
    n_components: int | str = "auto"
    # Largest K* tried by n_components: auto.
    max_components: int = 4
    # How n_components: auto chooses K*, one of SELECTION_CRITERIA
    # (tpdrake.numerics.selection): "cv_regression" (held-out GMR error of the
    # trajectory vector given the task parameters, over selection_folds folds:
    # the criterion that scores what the task model is used for), "cv"
    # (held-out log-likelihood) or "bic" (Bayesian information criterion of a
    # fit on all task vectors).
    selection: str = "cv_regression"
    # Folds of the cross-validated choices (K*, input features), >= 2.
    selection_folds: int = 5
    # What GMR conditions on, one of INPUT_FEATURES (tpdrake.numerics.features):
    # "linear" (the paper's: the task parameters), "quadratic" (the task
    # parameters and their second-order monomials, so each component's
    # regression bends with the task) or "auto" (per fit, whichever of the two
    # has the smaller cross-validated regression error, over selection_folds
    # folds: the default, since which one wins depends on the task).
    input_features: str = "auto"
    # How a query's trajectory is read from the conditional mixture, one of
    # RETRIEVALS (tpdrake.numerics.model_file): "mean" (GMR, the paper's) or
    # "mode" (the conditional mean of the component most responsible for the
    # query: one demonstrated solution where the mean would average two
    # incompatible ones, e.g. both elbow sides of an obstacle).
    retrieval: str = "mean"
    # Strength of the covariance prior (MAP EM, tpdrake.numerics.gmm):
    # reg_covar * I is added to a covariance holding an equal share of the
    # data [units of the task vectors squared].
    reg_covar: float = 1e-6
    # Number of EM restarts (k-means++ initialisations); the best is kept.
    n_init: int = 5
    # EM iteration cap.
    max_iter: int = 200
    # EM stops when the gain of its objective (log-likelihood plus log-prior,
    # per datapoint) falls below this [nats].
    tol: float = 1e-8


@dataclass
class SimulationConfig:
    """How one trial is run and measured."""

    # Time the arm is left to settle after the motion before measuring [s]:
    # an arm still lagging its attractor at the motion's end would hide the
    # model's error.
    settle: float = 0.5
    # Update period of the DS-GMR system (0 = the plant's time step) [s].
    ds_period: float = 0.0
    # How the DS-GMR spring-damper sees the measured robot state (COUPLINGS):
    # open_loop (not at all), reset (to the robot's state when the tracking
    # error exceeds coupling_bound) or phase_stop (the attractor's clock slows
    # by 1 / (1 + phase_gain * (error - coupling_bound)) beyond the bound).
    coupling: str = "reset"
    # Tracking error max_i |q_i - q_d,i| beyond which the coupling acts [rad or m].
    coupling_bound: float = 0.1
    # Phase stopping's gain [1/rad or 1/m].
    phase_gain: float = 20.0


@dataclass
class MeasurementConfig:
    """What a trial measures: the goal part of the task parameters it achieved.

    The task parameters are ``[start (3), goal]`` when the start is a task
    parameter (``plant.start_posture`` empty: the reaching task) and
    ``[goal]`` otherwise; the goal is the measured point's world coordinates
    ``dims`` after the motion and the settling. Errors are distances over the
    goal part only. A measured free body is checked at the end of each trial:
    a trial that did not move it, tipped it over or dropped it fails
    (``TrialDiagnostics.failure``) and is left out of the dataset.
    """

    # Body whose origin is measured; "" measures the robot's tip frame
    # (plant.tip_frame).
    body: str = ""
    # World coordinates of the measured point that are the goal (0 = x, 1 = y, 2 = z).
    dims: list[int] = field(default_factory=lambda: [0, 1, 2])
    # A measured body that moved less than this in the horizontal plane was
    # never pushed (never touched) [m].
    min_displacement: float = 0.002
    # A measured body whose z axis ends tilted more than this from the world's
    # tipped over [deg].
    max_tilt: float = 20.0
    # A measured body that ends lower than its start by more than this left
    # the table [m].
    max_drop: float = 0.02


@dataclass
class EvaluationConfig:
    """The paper's campaign (section III)."""

    # Number of independent runs of the whole procedure.
    runs: int = 30
    # Number of test queries per run and step.
    tests: int = 10
    # Number of step-3 reproductions drawn in the recording.
    recorded_reproductions: int = 3
    # Trial counts at which the learning curve is measured (steps 2 and 3 on
    # the run's test queries); the final trial count is always added.
    checkpoints: list[int] = field(default_factory=list)
    # Where test queries come from (TEST_REGIONS): "demonstrated" (the
    # demonstrated distribution) or "extended" (the demonstrated region grown
    # by `extension` on every side, reachable targets only).
    test_region: str = "demonstrated"
    # Growth of the demonstrated region on every side, as a fraction of its
    # width per task dimension (0.5: half its width).
    extension: float = 0.5
    # Extended test region: candidates drawn per test query at most, before
    # giving up (unreachable candidates are dropped and counted).
    max_candidates_per_test: int = 50
    # Components of the GMM over the demonstrated task parameters that test
    # queries come from: "exploration" (exploration.query_components' count),
    # "auto" or an integer; fixing it scores campaigns that differ in
    # exploration.query_components on the same test queries.
    test_query_components: int | str = "exploration"


@dataclass
class RobustnessConfig:
    """The disturbed reproductions of ``tpdrake evaluate --robustness``.

    Per run, the run's step-3 model reproduces its first ``queries`` test
    queries once per case of ``cases`` (ROBUSTNESS_CASES), each against the
    same queries undisturbed: the goal jumps during the motion, the robot is
    pushed, or it starts away from its start posture.
    """

    # Cases run, a subset of ROBUSTNESS_CASES ("target_jump" needs a task that
    # measures the tip at a 3-D goal).
    cases: list[str] = field(default_factory=lambda: list(ROBUSTNESS_CASES))
    # Test queries of each run reproduced per case (0 = all of the run's).
    queries: int = 0
    # Fraction of the motion at which the goal jumps.
    jump_at: float = 0.3
    # Distance the goal jumps [m], in a direction drawn uniformly on the sphere
    # per query (the run's robustness stream).
    jump_size: float = 0.1
    # Robot link pushed ("" = the body of plant.tip_frame).
    push_link: str = ""
    # Size of the push [N], a constant force at the link's origin.
    push_force: float = 50.0
    # Direction of the push in the world (normalised).
    push_direction: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    # Fraction of the motion at which the push starts.
    push_at: float = 0.3
    # Length of the push [s].
    push_duration: float = 0.1
    # Offset of every joint of the start posture, each with a random sign
    # [rad or m]: the robot and the spring-damper start there, at rest.
    start_offset: float = 0.2
    # A pushed tip has recovered once it stays this close to its undisturbed
    # path to the trial's end [m].
    recovered: float = 0.01


@dataclass
class Scenario:
    """One experiment, every number of it."""

    # Scenario name; a model file records it and refuses to load into another
    # scenario.
    name: str = "reaching"
    # Base random seed (>= 0); runs derive their own seeds from it.
    seed: int = 0
    # The robot, its controller and the scene around it.
    plant: PlantConfig = field(default_factory=PlantConfig)
    # How demonstrations are generated when the user brings none.
    demonstrations: DemonstrationConfig = field(default_factory=DemonstrationConfig)
    # Which task parameters the robot can reach (strategies and test regions
    # that keep only reachable ones).
    reachability: ReachabilityConfig = field(default_factory=ReachabilityConfig)
    # The DS-GMR encoding of each demonstration (step 1's trajectory models).
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    # Step 2: elitist regression and the exploration trials.
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    # Step 3: the task-space GMM and its GMR.
    task_model: TaskModelConfig = field(default_factory=TaskModelConfig)
    # How one trial is run before it is measured.
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    # The campaign: runs, test queries and learning-curve checkpoints.
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    # What a trial measures as the task parameters it achieved.
    measurement: MeasurementConfig = field(default_factory=MeasurementConfig)
    # The disturbed reproductions of `tpdrake evaluate --robustness`.
    robustness: RobustnessConfig = field(default_factory=RobustnessConfig)

    @property
    def duration(self) -> float:
        """Length of the motion, (M - 1) dt [s]."""
        return (self.demonstrations.n_samples - 1) * self.demonstrations.dt

    @property
    def n_dof(self) -> int:
        """Number of actuated joints (= length of the PD gain lists)."""
        return len(self.plant.kp)

    @property
    def layout(self) -> TaskLayout:
        """The task-parameter layout: the start point when no start posture is given, then the goal.

        The goal coordinates are the measured ones (``measurement.dims``).
        """
        n_start = 0 if self.plant.start_posture else START_DIMS
        return TaskLayout(n_start=n_start, n_goal=len(self.measurement.dims))

    @property
    def start_in_task_params(self) -> bool:
        """True when the start point is the first part of the task parameters."""
        return self.layout.start_in_params

    @property
    def n_task_params(self) -> int:
        """Np, the number of task parameters (:attr:`layout`)."""
        return self.layout.n_params

    def replace(self, **changes) -> "Scenario":
        """A copy with top-level fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)
