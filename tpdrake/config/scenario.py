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
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tpdrake.errors import UserError
from tpdrake.numerics.layout import START_DIMS, TaskLayout
from tpdrake.resources import builtin_scenarios, diagrams_dir

DEMONSTRATION_OUTCOMES = ("recorded", "measured")
"""Values of ``exploration.demonstration_outcomes``."""

DIAGRAMS_DIR = diagrams_dir()
"""Folder of the built-in scenario files (``reaching.yaml``, ``wam.yaml``): the
checkout's ``diagrams/``, or its copy inside an installed wheel."""


DIAGNOSTICS_PERIOD = 0.01
"""Period of a trial's diagnostic samples [s], ``DrakeExecutor``'s default
``sample_period``: ``plant.time_step`` must divide it."""

TEST_REGIONS = ("demonstrated", "extended")
"""Values of ``evaluation.test_region``."""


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
    # Largest acceleration of each joint in a trajectory sent to the real robot
    # (`tpdrake reproduce --save-trajectory` refuses one beyond it unless slowed
    # down; URDF has no acceleration limits) [m/s^2 for a prismatic joint, rad/s^2
    # for a revolute one]. 10 m/s^2 (about 1 g) for the point robot, 3x the peak
    # of the reaching reproductions; diagrams/wam.yaml gives the WAM 10 rad/s^2.
    acceleration_limits: list[float] = field(default_factory=lambda: [10.0, 10.0, 10.0])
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
    # Strength of the tensor GMM's covariance prior (MAP EM, tpdrake/gmm.py):
    # reg_covar * I is added to a covariance holding an equal share of the data.
    reg_covar: float = 1e-4
    # sigma_rec: isotropic term added to w w^T when a covariance is rebuilt.
    reconstruction_covar: float = 1e-4
    # EM iteration cap of the tensor GMM.
    max_iter: int = 200
    # EM stops when the gain of its objective (log-likelihood plus log-prior,
    # per datapoint) falls below this.
    tol: float = 1e-8

    @property
    def damping_gain(self) -> float:
        """Kv actually used: ``damping`` or sqrt(2 Kp) when it is 0."""
        return self.damping if self.damping > 0 else math.sqrt(2.0 * self.stiffness)


@dataclass
class StrategyConfig:
    """Settings of the active-exploration strategies (tpdrake/exploration.py)."""

    # Candidates drawn from the demonstrated distribution per proposal
    # (least_explored, max_error, uncertainty); the best-scoring one that
    # `reachable` accepts is proposed. Few candidates keep the proposals spread
    # over the distribution: with many, the best score sits on the edge of the
    # coverage ellipsoid (WAM, 4 runs of 30 trials, step-3 median with 10 / 200
    # candidates: least_explored 8.9 / 10.7 mm, max_error 10.3 / 12.9 mm,
    # uncertainty 11.1 / 11.9 mm; the paper's strategy 9.4 mm).
    candidates: int = 10
    # Candidates are kept only inside the ellipsoid holding this probability
    # mass of their component of the demonstrated distribution, in (0, 1]
    # (1: no limit); far-tail queries extrapolate and can miss by decimetres
    # (least_explored, max_error, uncertainty).
    candidate_coverage: float = 0.95
    # Nearest past trials whose mean final-point error predicts a candidate's
    # error (max_error; with fewer trials it proposes the least explored one).
    neighbours: int = 3
    # Trials a cell holds before it splits in two, along its widest dimension
    # at the trials' median (learning_progress).
    cell_capacity: int = 8
    # Recent trials of a cell whose older and newer halves are compared: the
    # progress is |mean error (older) - mean error (newer)| [m] (learning_progress).
    progress_window: int = 8
    # Share of picks of a uniformly random cell instead of one by progress,
    # in [0, 1] (learning_progress).
    random_share: float = 0.2
    # Softmax temperature over the cells' progress, relative to the largest
    # progress (dimensionless, > 0; smaller: greedier) (learning_progress).
    progress_temperature: float = 0.25
    # Growth of the demonstrated task parameters' bounding box the cells tile,
    # on every side, as a fraction of its width per dimension (learning_progress).
    cell_margin: float = 0.1
    # Draws of the demonstrated distribution per proposal, the first inside
    # the picked cell taken; none inside: uniform in the cell (learning_progress).
    cell_draws: int = 200
    # Initial step from a reached point toward a target, in widths of the
    # demonstrated region per dimension (frontier; its target region is the
    # demonstrated region grown by evaluation.extension).
    frontier_step: float = 0.25
    # Smallest step after shrinking [demonstrated widths] (frontier).
    frontier_min_step: float = 0.02
    # Largest step after growing [demonstrated widths] (frontier).
    frontier_max_step: float = 1.0
    # Factor on an anchor's step after a bad miss, a contact or an unreachable
    # proposal, in (0, 1] (frontier).
    frontier_shrink: float = 0.5
    # Factor on an anchor's step after a trial within miss_error, >= 1 (frontier).
    frontier_grow: float = 1.5
    # Final-point error above which a trial misses badly [m] (frontier); a
    # trial within it adds its measured point to the reached ones.
    miss_error: float = 0.05
    # Targets drawn in the target region per proposal; each gives one step
    # from its nearest reached point, the first reachable one is proposed (frontier).
    frontier_targets: int = 20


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
    # What the demonstrations' rows of the dataset store as achieved task
    # parameters: "recorded" (the paper's: the task parameters they were
    # recorded for) or "measured" (each demonstration's own DS-GMR model is
    # run once, like an exploration trial, and what it achieved is stored).
    demonstration_outcomes: str = "recorded"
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
    # How n_components: auto chooses K*: "cv_regression" (the default:
    # held-out GMR error of the trajectory vector given the task parameters,
    # over selection_folds folds), "cv" (held-out log-likelihood) or "bic"
    # (Bayesian information criterion of a fit on all task vectors); see
    # tpdrake/task_model.py and the README's K* table for the measurement.
    selection: str = "cv_regression"
    # Folds of the cross-validated choice of K*.
    selection_folds: int = 5
    # What GMR conditions on: "linear" (the paper's: the task parameters),
    # "quadratic" (the task parameters and their second-order monomials, so
    # each component's regression bends with the task; README, "A task model
    # that bends") or "auto" (per fit, whichever of the two has the smaller
    # cross-validated regression error, over selection_folds folds).
    input_features: str = "linear"
    # Strength of the covariance prior (MAP EM, tpdrake/gmm.py): reg_covar * I
    # is added to a covariance holding an equal share of the data.
    reg_covar: float = 1e-6
    # Number of EM restarts (k-means++ initialisations); the best is kept.
    n_init: int = 5
    # EM iteration cap.
    max_iter: int = 200
    # EM stops when the gain of its objective (log-likelihood plus log-prior,
    # per datapoint) falls below this.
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
    # Extended test region: candidates drawn per test query at most, before
    # giving up (unreachable candidates are dropped and counted).
    max_candidates_per_test: int = 50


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


def scenario_path(name_or_path: str | Path) -> Path:
    """Resolve a scenario name (``reaching``, ``wam``) or a file path.

    A file of that name wins over a built-in scenario; a folder does not (the
    ``-o push`` folder of an earlier ``tpdrake evaluate push``).
    """
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix in (".yaml", ".yml") or candidate.is_file():
        if not candidate.is_file():
            raise ScenarioError(f"scenario file {text!r} does not exist")
        return candidate
    builtin = DIAGRAMS_DIR / f"{text}.yaml"
    if not builtin.is_file() and candidate.exists():
        raise ScenarioError(
            f"scenario file {text!r} does not exist (that is a folder); give a .yaml file or "
            "the name of a built-in scenario"
        )
    if not builtin.is_file():
        names = ", ".join(builtin_scenarios())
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

    not_finite = _non_finite_field(scenario)
    if not_finite is not None:
        fail(not_finite, "is not a finite number (NaN or inf); give a number")
    if not scenario.name:
        fail("name", "is empty; name the scenario (a model file records it)")
    if scenario.seed < 0:
        fail("seed", f"is {scenario.seed}; give an integer >= 0")
    plant = scenario.plant
    if not plant.model or not plant.tip_frame:
        fail("plant", "needs a model (a URDF or SDFormat file) and its tip_frame")
    if not plant.kp or min(plant.kp) <= 0 or min(plant.kd, default=0.0) < 0:
        fail("plant.kp", "needs one gain > 0 per joint, and plant.kd one gain >= 0 per joint")
    if len(plant.acceleration_limits) != len(plant.kp) or min(plant.acceleration_limits) <= 0:
        fail(
            "plant.acceleration_limits",
            f"needs {len(plant.kp)} entries > 0, one per joint [rad/s^2 or m/s^2]",
        )
    if len(plant.kd) != len(plant.kp):
        fail("plant.kd", f"has {len(plant.kd)} entries but plant.kp has {len(plant.kp)}")
    if plant.time_step <= 0:
        fail("plant.time_step", "must be > 0 (PD-controlled actuators need a discrete plant)")
    steps = round(DIAGNOSTICS_PERIOD / plant.time_step)
    if steps < 1 or not math.isclose(steps * plant.time_step, DIAGNOSTICS_PERIOD):
        fail(
            "plant.time_step",
            f"is {plant.time_step} s; give one that divides {DIAGNOSTICS_PERIOD} s "
            "(the period of the trials' diagnostics), e.g. 0.002 or 0.005",
        )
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
    _validate_generators(scenario, fail)
    traj = scenario.trajectory
    if traj.n_components < 1 or traj.stiffness <= 0 or traj.damping < 0:
        fail("trajectory", "needs n_components >= 1, stiffness > 0 and damping >= 0")
    if traj.reg_covar < 0 or traj.reconstruction_covar <= 0:
        fail("trajectory", "needs reg_covar >= 0 and reconstruction_covar > 0")
    if traj.max_iter < 0 or traj.tol < 0:
        fail("trajectory", "needs max_iter >= 0 and tol >= 0")
    if traj.n_components > demos.n_samples:
        fail(
            "trajectory.n_components",
            f"is {traj.n_components}, more than the {demos.n_samples} samples of a "
            "demonstration (demonstrations.n_samples)",
        )
    explo = scenario.exploration
    if explo.n_trials < 0:
        fail("exploration.n_trials", "must be >= 0")
    if not 0 < explo.elite_fraction <= 1:
        fail("exploration.elite_fraction", "must be in (0, 1]")
    if explo.query_components < 1:
        fail("exploration.query_components", "must be >= 1")
    if explo.query_components > demos.count:
        fail(
            "exploration.query_components",
            f"is {explo.query_components}, more than the {demos.count} demonstrations "
            "(demonstrations.count)",
        )
    if not explo.elite_regularization > 0 or explo.query_reg_covar < 0:
        fail("exploration", "needs elite_regularization > 0 and query_reg_covar >= 0")
    strat = explo.strategies
    if strat.candidates < 1:
        fail("exploration.strategies.candidates", "must be >= 1")
    if not 0 < strat.candidate_coverage <= 1:
        fail("exploration.strategies.candidate_coverage", "must be in (0, 1]")
    if strat.neighbours < 1:
        fail("exploration.strategies.neighbours", "must be >= 1")
    if strat.cell_capacity < 2:
        fail("exploration.strategies.cell_capacity", "must be >= 2 (a cell splits its trials)")
    if strat.progress_window < 2:
        fail("exploration.strategies.progress_window", "must be >= 2 (two halves are compared)")
    if not 0 <= strat.random_share <= 1:
        fail("exploration.strategies.random_share", "must be in [0, 1]")
    if not strat.progress_temperature > 0:
        fail("exploration.strategies.progress_temperature", "must be > 0")
    if not strat.cell_margin >= 0:
        fail("exploration.strategies.cell_margin", "must be >= 0")
    if strat.cell_draws < 1:
        fail("exploration.strategies.cell_draws", "must be >= 1")
    if not 0 < strat.frontier_min_step <= strat.frontier_step <= strat.frontier_max_step:
        fail("exploration.strategies.frontier_step", "needs 0 < frontier_min_step <= it <= max")
    if not 0 < strat.frontier_shrink <= 1:
        fail("exploration.strategies.frontier_shrink", "must be in (0, 1]")
    if not strat.frontier_grow >= 1:
        fail("exploration.strategies.frontier_grow", "must be >= 1")
    if not strat.miss_error > 0:
        fail("exploration.strategies.miss_error", "must be > 0 (metres)")
    if strat.frontier_targets < 1:
        fail("exploration.strategies.frontier_targets", "must be >= 1")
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
    if task.selection not in ("cv", "cv_regression", "bic"):
        fail("task_model.selection", f"is {task.selection!r}; use cv, cv_regression or bic")
    if task.selection_folds < 2:
        fail("task_model.selection_folds", f"is {task.selection_folds}; use 2 or more")
    from tpdrake.numerics.task_model import INPUT_FEATURES

    if task.input_features not in INPUT_FEATURES:
        fail(
            "task_model.input_features",
            f"is {task.input_features!r}; use {', '.join(INPUT_FEATURES[:-1])} or "
            f"{INPUT_FEATURES[-1]}",
        )
    if (
        task.input_features == "auto"
        and task.n_components == "auto"
        and task.selection != "cv_regression"
    ):
        fail(
            "task_model.input_features",
            "is auto, which compares held-out regression errors; with n_components auto "
            "set task_model.selection to cv_regression",
        )
    if isinstance(task.n_components, int) and task.n_components > demos.count + explo.n_trials:
        fail(
            "task_model.n_components",
            f"is {task.n_components}, more than the {demos.count + explo.n_trials} task "
            "vectors (demonstrations.count + exploration.n_trials)",
        )
    if task.reg_covar < 0 or task.max_iter < 0 or task.tol < 0:
        fail("task_model", "needs reg_covar >= 0, max_iter >= 0 and tol >= 0")
    if scenario.simulation.settle < 0 or scenario.simulation.ds_period < 0:
        fail("simulation", "needs settle >= 0 and ds_period >= 0")
    from tpdrake.numerics.exploration import STRATEGY_NAMES

    if explo.strategy not in STRATEGY_NAMES:
        fail(
            "exploration.strategy", f"is {explo.strategy!r}; use one of {', '.join(STRATEGY_NAMES)}"
        )
    if explo.demonstration_outcomes not in DEMONSTRATION_OUTCOMES:
        fail(
            "exploration.demonstration_outcomes",
            f"is {explo.demonstration_outcomes!r}; use one of {', '.join(DEMONSTRATION_OUTCOMES)}",
        )
    evaluation = scenario.evaluation
    if evaluation.runs < 1 or evaluation.tests < 1 or evaluation.recorded_reproductions < 0:
        fail("evaluation", "needs runs >= 1, tests >= 1 and recorded_reproductions >= 0")
    if any(n < 0 for n in evaluation.checkpoints):
        fail("evaluation.checkpoints", f"are {evaluation.checkpoints}; trial counts must be >= 0")
    if evaluation.test_region not in TEST_REGIONS:
        fail(
            "evaluation.test_region",
            f"is {evaluation.test_region!r}; use one of {', '.join(TEST_REGIONS)}",
        )
    if not (math.isfinite(evaluation.extension) and evaluation.extension >= 0):
        fail("evaluation.extension", f"is {evaluation.extension}; use a fraction >= 0")
    if evaluation.max_candidates_per_test < 1:
        fail("evaluation.max_candidates_per_test", "must be >= 1")
    _validate_objects_and_measurement(scenario, fail)


def _non_finite_field(node, path: str = "") -> str | None:
    """The dotted path of the first NaN or infinite number in a scenario, or None."""
    if dataclasses.is_dataclass(node):
        for item in dataclasses.fields(node):
            found = _non_finite_field(getattr(node, item.name), f"{path}.{item.name}".lstrip("."))
            if found is not None:
                return found
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found = _non_finite_field(value, f"{path}[{index}]")
            if found is not None:
                return found
    elif isinstance(node, float) and not math.isfinite(node):
        return path
    return None


def _check_range(fail, key: str, values: list[float], minimum: float | None = None) -> None:
    """``values`` must be ``[low, high]`` with ``low <= high`` (and ``low >= minimum``)."""
    if len(values) != 2 or values[0] > values[1]:
        fail(key, f"is {values}; give [low, high] with low <= high")
    if minimum is not None and values[0] < minimum:
        fail(key, f"is {values}; its low end must be >= {minimum}")


def _validate_generators(scenario: Scenario, fail) -> None:
    """The demonstration generator's settings, and that it fits the task parameters."""
    demos = scenario.demonstrations
    if demos.generator == "reaching":
        ranges = demos.reaching
        corners = (ranges.start_low, ranges.start_high, ranges.end_low, ranges.end_high)
        if any(len(c) != 3 for c in corners) or any(
            low > high
            for pair in ((ranges.start_low, ranges.start_high), (ranges.end_low, ranges.end_high))
            for low, high in zip(*pair, strict=True)
        ):
            fail(
                "demonstrations.reaching",
                "needs 3-vector start_low <= start_high and end_low <= end_high",
            )
    if demos.generator == "wam":
        wam = demos.wam
        _check_range(fail, "demonstrations.wam.target_x", wam.target_x)
        _check_range(fail, "demonstrations.wam.target_abs_y", wam.target_abs_y, minimum=0.0)
        _check_range(fail, "demonstrations.wam.target_z", wam.target_z)
        if wam.clearance < 0 or not wam.target_tolerance > 0:
            fail("demonstrations.wam", "needs clearance >= 0 and target_tolerance > 0 [m]")
        planner = wam.planner
        margins = (planner.elbow_side_margin, planner.planning_margin, planner.posture_margin)
        if min(margins) < 0 or not planner.influence_distance > 0:
            fail(
                "demonstrations.wam.planner",
                "needs elbow_side_margin, planning_margin, posture_margin >= 0 and "
                "influence_distance > 0 [m]",
            )
        counts = {
            "ik_initial_guesses": (planner.ik_initial_guesses, 1),
            "control_points": (planner.control_points, 4),  # a cubic B-spline needs 4
            "collision_samples": (planner.collision_samples, 1),
            "arc_length_samples": (planner.arc_length_samples, 2),
            "max_attempts": (planner.max_attempts, 1),
            "major_iterations": (planner.major_iterations, 1),
        }
        for name, (value, minimum) in counts.items():
            if value < minimum:
                fail(f"demonstrations.wam.planner.{name}", f"is {value}; use {minimum} or more")
        if not planner.optimality_tolerance > 0:
            fail("demonstrations.wam.planner.optimality_tolerance", "must be > 0")
    if demos.generator == "push":
        push = demos.push
        if push.approach_gap < 0 or push.feedback_gain < 0:
            fail("demonstrations.push", "needs approach_gap >= 0 [m] and feedback_gain >= 0 [1/s]")


def check_generator(scenario: Scenario, source: str = "scenario") -> None:
    """Raise unless ``demonstrations.generator`` makes the scenario's task parameters.

    Checked only where demonstrations are generated: a scenario whose user
    brings recorded demonstrations may leave the generator at any value.
    (The push generator's needs are checked by :func:`validate_scenario`.)

    Raises
    ------
    ScenarioError
    """
    generator = scenario.demonstrations.generator
    tip_xyz = not scenario.measurement.body and list(scenario.measurement.dims) == [0, 1, 2]
    if generator == "reaching" and not (scenario.start_in_task_params and tip_xyz):
        raise ScenarioError(
            f"{source}: demonstrations.generator reaching makes task parameters [start (3), "
            "end (3)]: it needs an empty plant.start_posture, no measurement.body and "
            "measurement.dims [0, 1, 2] (or bring demonstrations with --demos)"
        )
    if generator == "wam" and (scenario.start_in_task_params or not tip_xyz):
        raise ScenarioError(
            f"{source}: demonstrations.generator wam makes task parameters [target (3)]: it "
            "needs a plant.start_posture, no measurement.body and measurement.dims [0, 1, 2] "
            "(or bring demonstrations with --demos)"
        )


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


def _override_target(data: dict, key: str) -> tuple[dict | list, str | int]:
    """The container and the name (or index) in ``data`` that the dotted ``key`` names."""
    node: dict | list = data
    parts = key.split(".")
    target: tuple[dict | list, str | int] | None = None
    for depth, part in enumerate(parts):
        match = re.fullmatch(r"([A-Za-z_]\w*)((?:\[\d+\])*)", part)
        if match is None or not isinstance(node, dict) or match[1] not in node:
            where = ".".join([*parts[:depth], match[1] if match else part])
            raise ScenarioError(f"--set {key}: unknown scenario field {where!r}")
        container: dict | list = node
        name: str | int = match[1]
        for index_text in re.findall(r"\[(\d+)\]", match[2]):
            value = container[name]  # type: ignore[index]
            index = int(index_text)
            if not isinstance(value, list) or index >= len(value):
                raise ScenarioError(f"--set {key}: {match[1]} has no entry [{index}]")
            container, name = value, index
        target = (container, name)
        node = container[name]  # type: ignore[index]
    assert target is not None
    return target


def apply_overrides(scenario: Scenario, overrides: Sequence[str]) -> Scenario:
    """A copy of ``scenario`` with fields set by ``KEY=VALUE`` strings (CLI ``--set``).

    ``KEY`` is the dotted path of a field (``exploration.strategy``,
    ``evaluation.checkpoints``, ``plant.obstacles[0].size``); ``VALUE`` is
    parsed as YAML (``0.5``, ``auto``, ``[5, 10]``). The whole scenario is
    then read again with the typed loader of the scenario files and
    validated, so an override is checked exactly like the same value in a
    YAML file.

    Raises
    ------
    ScenarioError
        ``KEY=VALUE`` malformed, an unknown key, a value of the wrong type, or
        an inconsistent result; the message names the key.
    """
    from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

    data = dataclasses.asdict(scenario)
    for text in overrides:
        key, equals, value_text = text.partition("=")
        key = key.strip()
        if not equals or not key or not value_text.strip():
            raise ScenarioError(f"--set {text!r}: give KEY=VALUE, e.g. exploration.n_trials=50")
        try:
            value = yaml_load(data=value_text)
        except Exception as error:  # the YAML parser's own error types
            raise ScenarioError(f"--set {key}: {value_text!r} is not a YAML value") from error
        container, name = _override_target(data, key)
        container[name] = value  # type: ignore[index]
        try:
            yaml_load_typed(schema=Scenario, data=yaml_dump(data))
        except (RuntimeError, ValueError, TypeError, AssertionError) as error:
            message = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
            raise ScenarioError(f"--set {key}: {value_text!r} does not fit ({message})") from None
    result = yaml_load_typed(schema=Scenario, data=yaml_dump(data))
    validate_scenario(result, source="--set " + " ".join(overrides))
    return result
