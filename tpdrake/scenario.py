"""Typed scenario configuration, loaded from ``diagrams/*.yaml``.

Every number of an experiment lives in a :class:`Scenario`: the plant, the
obstacle, the demonstrations, the DS-GMR trajectory encoding, the exploration,
the task model and the evaluation protocol. Files are read with
:func:`pydrake.common.yaml.yaml_load_typed`, so unknown keys and wrong types
are errors. "The seed is always deterministic in the Scenario; a caller who
wants randomness must populate this value."

This module imports only the YAML reader of pydrake (no systems), so the
numerics can be configured without building a diagram.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

DIAGRAMS_DIR = Path(__file__).resolve().parent.parent / "diagrams"
"""Folder of the built-in scenario files (``reaching.yaml``, ``wam.yaml``)."""


class ScenarioError(ValueError):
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

    # URDF of the robot, a package:// URL (package "tpdrake" = models/) or a path.
    model: str = "package://tpdrake/point3.urdf"
    # Name of the frame whose origin is the measured tip.
    tip_frame: str = "point_tool"
    # Discrete time step of the MultibodyPlant [s].
    time_step: float = 0.001
    # Proportional gain of each joint's PD controller [N/m or N·m/rad].
    kp: list[float] = field(default_factory=lambda: [400.0, 400.0, 400.0])
    # Derivative gain of each joint's PD controller [N·s/m or N·m·s/rad].
    kd: list[float] = field(default_factory=lambda: [40.0, 40.0, 40.0])
    # Gravity on (True) or off.
    gravity: bool = True
    # Feed the plant's gravity torques forward to the actuators (Drake's
    # InverseDynamics in gravity-compensation mode), as a real WAM controller does.
    gravity_compensation: bool = True
    # Joint PD law: "explicit" (computed from the state at the start of each
    # time_step and held over it, as libbarrett's 500 Hz loop does; Drake's
    # JointStiffnessController) or "implicit" (Drake's PD-controlled actuators,
    # solved together with the step; stable for any gains, about 3x the cost).
    control: str = "explicit"
    # Joint-space posture the trials start from [rad or m]; empty when the
    # start is a task parameter (reaching task: the first three parameters).
    start_posture: list[float] = field(default_factory=list)
    # Axis-aligned boxes in the world, modelled as collision geometry.
    obstacles: list[BoxObstacle] = field(default_factory=list)
    # Other models in the world (tpdrake/objects.py): tables, objects to manipulate.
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
    # (lift = gain * |p1 - p0|^2 at mid-motion): a non-linear task family.
    lift_gain: float = 1.0


@dataclass
class WamPlannerConfig:
    """Settings of the WAM demonstration planner (defaults tuned for ``wam.yaml``)."""

    # Smallest |y| of the elbow (joint-4 origin) on the target's side at the
    # final posture [m].
    elbow_side_margin: float = 0.05
    # Extra distance added to the scenario's clearance while planning the path,
    # so that the samples between the constrained path parameters keep the
    # clearance [m].
    planning_margin: float = 0.005
    # Extra distance added to the clearance for the final posture [m]: the goal
    # lies strictly inside the path's distance constraint, and the arm rests
    # further from the obstacle than it passes it.
    posture_margin: float = 0.015
    # Influence distance offset of the minimum-distance constraints [m].
    influence_distance: float = 0.05
    # Number of initial guesses of the final-posture IK (the aimed start
    # posture, the start posture, then uniform within the joint limits).
    ik_initial_guesses: int = 6
    # Control points of the cubic B-spline path.
    control_points: int = 10
    # Path parameters s in (0, 1) where the minimum distance is constrained.
    collision_samples: int = 24
    # Fine samples used to re-parameterise the path by arc length (20001 keeps
    # the finite-difference accelerations within 1e-4 rad/s^2 of their
    # converged values; 2001 gives 1.5e-2).
    arc_length_samples: int = 20001
    # Targets tried per demonstration before giving up.
    max_attempts: int = 5
    # SNOPT major iteration limit of each solve.
    major_iterations: int = 300
    # SNOPT major optimality tolerance: a feasible, nearly optimal path is
    # enough (the default 1e-6 costs about 10x the time).
    optimality_tolerance: float = 1e-3


@dataclass
class WamDemoConfig:
    """Collision-free WAM reaches to targets left and right of the obstacle."""

    # Target x range (ahead of the robot) [m].
    target_x: list[float] = field(default_factory=lambda: [0.5, 0.7])
    # Target |y| range (to either side; half the targets left, half right) [m].
    target_abs_y: list[float] = field(default_factory=lambda: [0.2, 0.4])
    # Target z range [m].
    target_z: list[float] = field(default_factory=lambda: [0.3, 0.5])
    # Minimum distance of every arm link to the obstacle along the path [m].
    clearance: float = 0.03
    # Maximum distance of the planned final tip from its target [m].
    target_tolerance: float = 1e-3
    # Settings of the IK + trajectory-optimisation planner.
    planner: WamPlannerConfig = field(default_factory=WamPlannerConfig)


@dataclass
class PushDemoConfig:
    """The pushing teacher (tpdrake/pushing.py): goals and its closed-loop controller."""

    # Range of the goal's offset from the box's start straight ahead (world +x) [m].
    goal_forward: list[float] = field(default_factory=lambda: [0.12, 0.28])
    # Range of the goal's offset from the box's start sideways (world +y) [m].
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
    # Generator: "reaching" (minimum-jerk 3D paths), "wam" (planned in Drake) or
    # "push" (a closed-loop pushing teacher in Drake, tpdrake/pushing.py).
    generator: str = "reaching"
    # Parameters of the reaching generator.
    reaching: ReachingDemoConfig = field(default_factory=ReachingDemoConfig)
    # Parameters of the WAM generator.
    wam: WamDemoConfig = field(default_factory=WamDemoConfig)
    # Parameters of the pushing teacher.
    push: PushDemoConfig = field(default_factory=PushDemoConfig)


@dataclass
class TrajectoryConfig:
    """DS-GMR encoding of each demonstration (paper II-C)."""

    # Number of Gaussian components K of the tensor GMM over [t, y].
    n_components: int = 4
    # Spring stiffness Kp of the virtual spring-damper (Eq. 1) [1/s^2].
    stiffness: float = 100.0
    # Damping Kv [1/s]; 0 selects the authors' sqrt(2 Kp).
    damping: float = 0.0
    # Regularisation added to every covariance in the tensor-GMM M-step.
    reg_covar: float = 1e-4
    # sigma_rec: isotropic term added to w w^T when a covariance is rebuilt.
    reconstruction_covar: float = 1e-4
    # EM iteration cap of the tensor GMM.
    max_iter: int = 200
    # EM stops when the mean log-likelihood gain falls below this.
    tol: float = 1e-8

    @property
    def damping_gain(self) -> float:
        """Kv actually used: ``damping`` or sqrt(2 Kp) when it is 0."""
        return self.damping if self.damping > 0 else math.sqrt(2.0 * self.stiffness)


@dataclass
class StrategyConfig:
    """Settings of the active-exploration strategies (tpdrake/exploration.py)."""

    # Candidates drawn from the demonstrated distribution per proposal
    # (least_explored, max_error, uncertainty).
    candidates: int = 200
    # Nearest past trials whose errors predict a candidate's error (max_error).
    neighbours: int = 3


@dataclass
class ExplorationConfig:
    """Step 2: elitist regression and self-guided exploration (paper II-D)."""

    # Number of exploration trials.
    n_trials: int = 50
    # Fraction of the current dataset used by elitist regression (N = P/2).
    elite_fraction: float = 0.5
    # Sigma_0 = elite_regularization * I added to the elite covariance.
    elite_regularization: float = 1e-6
    # Components of the GMM over demonstrated task parameters queries are
    # sampled from (1 for reaching; 2 for the WAM's left/right targets).
    query_components: int = 1
    # Regularisation of that query GMM.
    query_reg_covar: float = 1e-6
    # Leave out of the dataset the trials whose arm touched an obstacle (a real
    # arm would be stopped there; its resting point teaches a colliding motion).
    discard_contact_trials: bool = True
    # How queries are chosen (tpdrake/exploration.py): "demonstrated" (the
    # paper's: sampled from the GMM over the demonstrated task parameters),
    # "least_explored", "max_error", "uncertainty", "learning_progress",
    # "frontier".
    strategy: str = "demonstrated"
    # Settings of the strategies (each used only by the strategies that say so).
    strategies: StrategyConfig = field(default_factory=StrategyConfig)


@dataclass
class TaskModelConfig:
    """Step 3: GMM over task vectors and GMR x[p] -> x[t] (paper II-E)."""

    # Number of components K* of the task-space GMM, or "auto": chosen per
    # run between 1 and max_components (tpdrake/task_model.py).
    n_components: int | str = 1
    # Largest K* tried by n_components: auto.
    max_components: int = 4
    # Regularisation added to every covariance in the M-step.
    reg_covar: float = 1e-6
    # Number of EM restarts (k-means++ initialisations); the best is kept.
    n_init: int = 5
    # EM iteration cap.
    max_iter: int = 200
    # EM stops when the mean log-likelihood gain falls below this.
    tol: float = 1e-8


@dataclass
class SimulationConfig:
    """How one trial is run and measured."""

    # Time the arm is left to settle after the motion before measuring [s].
    settle: float = 0.5
    # Update period of the DS-GMR system (0 = the plant's time step) [s].
    ds_period: float = 0.0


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
    # Where test queries come from: "demonstrated" (the demonstrated
    # distribution) or "extended" (the demonstrated region grown by
    # `extension` on every side, reachable targets only).
    test_region: str = "demonstrated"
    # Growth of the demonstrated region on every side, as a fraction of its
    # width per task dimension (0.5: half its width).
    extension: float = 0.5


@dataclass
class Scenario:
    """One experiment, every number of it."""

    # Scenario name; a model file refuses to load into another scenario.
    name: str = "reaching"
    # Base random seed; runs derive their own seeds from it.
    seed: int = 0
    plant: PlantConfig = field(default_factory=PlantConfig)
    demonstrations: DemonstrationConfig = field(default_factory=DemonstrationConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    task_model: TaskModelConfig = field(default_factory=TaskModelConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    measurement: MeasurementConfig = field(default_factory=MeasurementConfig)

    @property
    def duration(self) -> float:
        """Length of the motion, (M - 1) dt [s]."""
        return (self.demonstrations.n_samples - 1) * self.demonstrations.dt

    @property
    def n_dof(self) -> int:
        """Number of actuated joints (= length of the PD gain lists)."""
        return len(self.plant.kp)

    @property
    def start_in_task_params(self) -> bool:
        """True when the start point is the first part of the task parameters."""
        return len(self.plant.start_posture) == 0

    @property
    def n_goal_params(self) -> int:
        """Number of measured goal coordinates, the last task parameters (reaching, WAM: 3)."""
        return len(self.measurement.dims)

    @property
    def n_task_params(self) -> int:
        """Np: the start point (3, when a task parameter) and the goal coordinates.

        Reaching 3 + 3 = 6, WAM 3, push (the box's final x, y) 2.
        """
        return (3 if self.start_in_task_params else 0) + self.n_goal_params

    def replace(self, **changes) -> "Scenario":
        """A copy with top-level fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def scenario_path(name_or_path: str | Path) -> Path:
    """Resolve a scenario name (``reaching``, ``wam``) or a file path."""
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        if not candidate.is_file():
            raise ScenarioError(f"scenario file {text!r} does not exist")
        return candidate
    builtin = DIAGRAMS_DIR / f"{text}.yaml"
    if not builtin.is_file():
        names = ", ".join(sorted(p.stem for p in DIAGRAMS_DIR.glob("*.yaml")))
        raise ScenarioError(
            f"unknown scenario {text!r}: give one of {names} or a path to a .yaml file"
        )
    return builtin


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by name or path.

    Raises
    ------
    ScenarioError
        Unknown name, missing file, unknown key, wrong type or an
        inconsistent value; the message names the file and the problem.
    """
    from pydrake.common.yaml import yaml_load_typed

    path = scenario_path(name_or_path)
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    except (RuntimeError, ValueError, TypeError, AssertionError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
        raise ScenarioError(f"{path}: {message}") from None
    validate_scenario(scenario, source=str(path))
    return scenario


def validate_scenario(scenario: Scenario, source: str = "scenario") -> None:
    """Check the values a YAML schema cannot (lengths, signs, ranges)."""

    def fail(key: str, what: str) -> None:
        raise ScenarioError(f"{source}: {key} {what}")

    plant = scenario.plant
    if len(plant.kd) != len(plant.kp):
        fail("plant.kd", f"has {len(plant.kd)} entries but plant.kp has {len(plant.kp)}")
    if plant.time_step <= 0:
        fail("plant.time_step", "must be > 0 (PD-controlled actuators need a discrete plant)")
    if plant.control not in ("explicit", "implicit"):
        fail("plant.control", f"is {plant.control!r}; use 'explicit' or 'implicit'")
    if plant.start_posture and len(plant.start_posture) != len(plant.kp):
        fail("plant.start_posture", f"must have {len(plant.kp)} entries (one per joint)")
    if not plant.start_posture and len(plant.kp) != 3:
        fail("plant.start_posture", "may be empty only for a 3-DOF Cartesian point robot")
    for i, box in enumerate(plant.obstacles):
        if len(box.center) != 3 or len(box.size) != 3 or min(box.size) <= 0:
            fail(f"plant.obstacles[{i}]", "needs a 3-vector center and a positive 3-vector size")
    demos = scenario.demonstrations
    if demos.count < 2:
        fail("demonstrations.count", "must be at least 2")
    if demos.n_samples < 3 or demos.dt <= 0:
        fail("demonstrations", "needs n_samples >= 3 and dt > 0")
    if demos.generator not in ("reaching", "wam", "push"):
        fail(
            "demonstrations.generator",
            f"is {demos.generator!r}; use 'reaching', 'wam' or 'push'",
        )
    traj = scenario.trajectory
    if traj.n_components < 1 or traj.stiffness <= 0 or traj.damping < 0:
        fail("trajectory", "needs n_components >= 1, stiffness > 0 and damping >= 0")
    if traj.reg_covar < 0 or traj.reconstruction_covar <= 0:
        fail("trajectory", "needs reg_covar >= 0 and reconstruction_covar > 0")
    explo = scenario.exploration
    if explo.n_trials < 0:
        fail("exploration.n_trials", "must be >= 0")
    if not 0 < explo.elite_fraction <= 1:
        fail("exploration.elite_fraction", "must be in (0, 1]")
    if explo.query_components < 1:
        fail("exploration.query_components", "must be >= 1")
    task = scenario.task_model
    if isinstance(task.n_components, str):
        if task.n_components != "auto":
            fail(
                "task_model.n_components", f"is {task.n_components!r}; use an integer >= 1 or auto"
            )
    elif task.n_components < 1:
        fail("task_model.n_components", f"is {task.n_components}; use an integer >= 1 or auto")
    if task.max_components < 1 or task.n_init < 1:
        fail("task_model", "needs max_components >= 1 and n_init >= 1")
    if scenario.simulation.settle < 0 or scenario.simulation.ds_period < 0:
        fail("simulation", "needs settle >= 0 and ds_period >= 0")
    if scenario.evaluation.runs < 1 or scenario.evaluation.tests < 1:
        fail("evaluation", "needs runs >= 1 and tests >= 1")
    _validate_objects_and_measurement(scenario, fail)


def _validate_objects_and_measurement(scenario: Scenario, fail) -> None:
    """Scene objects, the measured coordinates and the pushing teacher."""
    for i, item in enumerate(scenario.plant.objects):
        if not item.model or len(item.position) != 3:
            fail(f"plant.objects[{i}]", "needs a model file and a 3-vector position")
    dims = scenario.measurement.dims
    if not dims or len(set(dims)) != len(dims) or not set(dims) <= {0, 1, 2}:
        fail("measurement.dims", f"is {dims}; give distinct world coordinates among 0, 1, 2")
    measurement = scenario.measurement
    if min(measurement.min_displacement, measurement.max_tilt, measurement.max_drop) < 0:
        fail("measurement", "needs min_displacement, max_tilt and max_drop >= 0")
    if scenario.demonstrations.generator == "push":
        push = scenario.demonstrations.push
        if not measurement.body or scenario.start_in_task_params:
            fail(
                "demonstrations.generator",
                "push needs measurement.body (the box) and a plant.start_posture",
            )
        if len(push.goal_forward) != 2 or not 0 < push.goal_forward[0] <= push.goal_forward[1]:
            fail("demonstrations.push.goal_forward", "must be [low, high] with 0 < low <= high")
        if len(push.goal_sideways) != 2 or not push.goal_sideways[0] <= push.goal_sideways[1]:
            fail("demonstrations.push.goal_sideways", "must be [low, high] with low <= high")
        positive = (push.approach_time, push.push_time, push.max_attempts)
        if min(positive) <= 0 or push.approach_time + push.push_time > scenario.duration:
            fail(
                "demonstrations.push",
                "needs approach_time, push_time and max_attempts > 0, and "
                "approach_time + push_time within the motion's duration",
            )
