"""Scenario validation: the checks a YAML schema cannot express.

The typed loader already rejects unknown keys and wrong types; here the
values are checked against each other and against the choices the numerics
offer (signs, lengths, ranges, names). Every failure is a
:class:`~tpdrake.config.schema.ScenarioError` whose one-line message names
the source, the dotted key and what to give instead. Names are checked
against the numerics' own registries, so a strategy or input-feature map
added there is accepted here without a second list.
"""

import dataclasses
import math
from collections.abc import Callable

from tpdrake.config.campaign_checks import validate_evaluation, validate_robustness
from tpdrake.config.plant_checks import validate_plant
from tpdrake.config.schema import (
    COUPLINGS,
    DEMONSTRATION_OUTCOMES,
    GENERATORS,
    RENAMED_FIELDS,
    RENAMED_GENERATORS,
    Scenario,
    ScenarioError,
)
from tpdrake.numerics.exploration import STRATEGY_NAMES
from tpdrake.numerics.features import INPUT_FEATURES
from tpdrake.numerics.gmm import COVARIANCE_PRIORS
from tpdrake.numerics.model_file import RETRIEVALS
from tpdrake.numerics.selection import SELECTION_CRITERIA
from tpdrake.numerics.trajectory import END_OF_MOTION

Fail = Callable[[str, str], None]
"""``fail(key, what)`` raises a :class:`ScenarioError` naming the source and ``key``."""


def validate_scenario(scenario: Scenario, source: str = "scenario") -> None:
    """Check the values a YAML schema cannot (lengths, signs, ranges, names).

    Parameters
    ----------
    scenario : Scenario
        The scenario to check, e.g. as loaded from a file.
    source : str
        Where the scenario comes from (a file path, ``--set ...``): the
        first word of every message.

    Raises
    ------
    ScenarioError
        The first value that cannot be used; the message names the key.
    """

    def fail(key: str, what: str) -> None:
        raise ScenarioError(f"{source}: {key} {what}")

    not_finite = _non_finite_field(scenario)
    if not_finite is not None:
        fail(not_finite, "is not a finite number (NaN or inf); give a number")
    if not scenario.name:
        fail("name", "is empty; name the scenario (a model file records it)")
    if scenario.seed < 0:
        fail("seed", f"is {scenario.seed}; give an integer >= 0")
    validate_plant(scenario, fail)
    _validate_demonstrations(scenario, fail)
    _validate_generators(scenario, fail)
    _validate_trajectory(scenario, fail)
    _validate_exploration(scenario, fail)
    _validate_strategies(scenario, fail)
    _validate_task_model(scenario, fail)
    if scenario.simulation.settle < 0 or scenario.simulation.ds_period < 0:
        fail("simulation", "needs settle >= 0 and ds_period >= 0")
    _validate_coupling(scenario, fail)
    validate_evaluation(scenario, fail)
    _validate_objects_and_measurement(scenario, fail)
    _validate_reachability(scenario, fail)
    validate_robustness(scenario, fail)


def _validate_coupling(scenario: Scenario, fail: Fail) -> None:
    """The DS-GMR system's coupling to the measured robot state."""
    simulation = scenario.simulation
    if simulation.coupling not in COUPLINGS:
        fail(
            "simulation.coupling", f"is {simulation.coupling!r}; use one of {', '.join(COUPLINGS)}"
        )
    if simulation.coupling_bound <= 0:
        fail("simulation.coupling_bound", f"is {simulation.coupling_bound}; give a bound > 0")
    if simulation.phase_gain < 0:
        fail("simulation.phase_gain", f"is {simulation.phase_gain}; give a gain >= 0")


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


def _check_range(fail: Fail, key: str, values: list[float], minimum: float | None = None) -> None:
    """``values`` must be ``[low, high]`` with ``low <= high`` (and ``low >= minimum``)."""
    if len(values) != 2 or values[0] > values[1]:
        fail(key, f"is {values}; give [low, high] with low <= high")
    if minimum is not None and values[0] < minimum:
        fail(key, f"is {values}; its low end must be >= {minimum}")


def _validate_demonstrations(scenario: Scenario, fail: Fail) -> None:
    """The demonstrations' count, sampling and generator name."""
    demos = scenario.demonstrations
    if demos.count < 2:
        fail("demonstrations.count", "must be at least 2")
    if demos.n_samples < 3 or demos.dt <= 0:
        fail("demonstrations", "needs n_samples >= 3 and dt > 0")
    if not demos.rest_tolerance > 0:
        fail("demonstrations.rest_tolerance", "must be > 0 [m]")
    if demos.generator in RENAMED_GENERATORS:
        fail(
            "demonstrations.generator",
            f"{demos.generator!r} is now called {RENAMED_GENERATORS[demos.generator]!r} "
            "(the arm planner, any fixed-start arm); rename it",
        )
    if demos.generator not in GENERATORS:
        fail(
            "demonstrations.generator",
            f"is {demos.generator!r}; use {_alternatives(GENERATORS, quote=True)}",
        )


def _validate_generators(scenario: Scenario, fail: Fail) -> None:
    """The demonstration generator's settings."""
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
    if demos.generator == "planner":
        planned = demos.planner
        _check_range(fail, "demonstrations.planner.target_x", planned.target_x)
        _check_range(fail, "demonstrations.planner.target_abs_y", planned.target_abs_y, minimum=0.0)
        _check_range(fail, "demonstrations.planner.target_z", planned.target_z)
        if min(planned.clearance, planned.self_clearance, planned.elbow_side_margin) < 0:
            fail(
                "demonstrations.planner",
                "needs clearance, self_clearance and elbow_side_margin >= 0 [m]",
            )
        if not planned.target_tolerance > 0:
            fail("demonstrations.planner.target_tolerance", "must be > 0 [m]")
        solver = planned.solver
        if min(solver.planning_margin, solver.posture_margin) < 0 or not (
            solver.influence_distance > 0
        ):
            fail(
                "demonstrations.planner.solver",
                "needs planning_margin, posture_margin >= 0 and influence_distance > 0 [m]",
            )
        counts = {
            "ik_initial_guesses": (solver.ik_initial_guesses, 1),
            "control_points": (solver.control_points, 4),  # a cubic B-spline needs 4
            "collision_samples": (solver.collision_samples, 1),
            "arc_length_samples": (solver.arc_length_samples, 2),
            "max_attempts": (solver.max_attempts, 1),
            "major_iterations": (solver.major_iterations, 1),
        }
        for name, (value, minimum) in counts.items():
            if value < minimum:
                fail(f"demonstrations.planner.solver.{name}", f"is {value}; use {minimum} or more")
        if not solver.optimality_tolerance > 0:
            fail("demonstrations.planner.solver.optimality_tolerance", "must be > 0")
    if demos.generator == "push":
        push = demos.push
        if push.approach_gap < 0 or push.feedback_gain < 0:
            fail("demonstrations.push", "needs approach_gap >= 0 [m] and feedback_gain >= 0 [1/s]")


def _validate_trajectory(scenario: Scenario, fail: Fail) -> None:
    """The DS-GMR encoding: K, the spring-damper and the tensor EM."""
    traj = scenario.trajectory
    if traj.n_components < 1 or traj.stiffness <= 0 or traj.damping < 0:
        fail("trajectory", "needs n_components >= 1, stiffness > 0 and damping >= 0")
    if traj.reg_covar < 0 or traj.reconstruction_covar <= 0:
        fail("trajectory", "needs reg_covar >= 0 and reconstruction_covar > 0")
    if traj.max_iter < 0 or traj.tol < 0 or traj.min_iter < 0:
        fail("trajectory", "needs max_iter >= 0, tol >= 0 and min_iter >= 0")
    if traj.covariance_prior not in COVARIANCE_PRIORS:
        fail(
            "trajectory.covariance_prior",
            f"is {traj.covariance_prior!r}; use one of {', '.join(COVARIANCE_PRIORS)}",
        )
    if traj.end_of_motion not in END_OF_MOTION:
        fail(
            "trajectory.end_of_motion",
            f"is {traj.end_of_motion!r}; use one of {', '.join(END_OF_MOTION)}",
        )
    n_samples = scenario.demonstrations.n_samples
    if traj.n_components > n_samples:
        fail(
            "trajectory.n_components",
            f"is {traj.n_components}, more than the {n_samples} samples of a "
            "demonstration (demonstrations.n_samples)",
        )


def _validate_exploration(scenario: Scenario, fail: Fail) -> None:
    """Step 2: trial count, elitist regression, query GMM, strategy and outcomes."""
    explo = scenario.exploration
    count = scenario.demonstrations.count
    if explo.n_trials < 0:
        fail("exploration.n_trials", "must be >= 0")
    if not 0 < explo.elite_fraction <= 1:
        fail("exploration.elite_fraction", "must be in (0, 1]")
    if isinstance(explo.query_components, str):
        if explo.query_components != "auto":
            fail(
                "exploration.query_components",
                f"is {explo.query_components!r}; use an integer >= 1 or auto",
            )
    elif explo.query_components < 1:
        fail(
            "exploration.query_components",
            f"is {explo.query_components}; use an integer >= 1 or auto",
        )
    elif explo.query_components > count:
        fail(
            "exploration.query_components",
            f"is {explo.query_components}, more than the {count} demonstrations "
            "(demonstrations.count)",
        )
    if explo.max_query_components < 1:
        fail(
            "exploration.max_query_components",
            f"is {explo.max_query_components}; use an integer >= 1",
        )
    if not explo.elite_regularization > 0 or explo.query_reg_covar < 0:
        fail("exploration", "needs elite_regularization > 0 and query_reg_covar >= 0")
    if explo.strategy not in STRATEGY_NAMES:
        fail(
            "exploration.strategy", f"is {explo.strategy!r}; use one of {', '.join(STRATEGY_NAMES)}"
        )
    if explo.demonstration_outcomes not in DEMONSTRATION_OUTCOMES:
        fail(
            "exploration.demonstration_outcomes",
            f"is {explo.demonstration_outcomes!r}; use one of {', '.join(DEMONSTRATION_OUTCOMES)}",
        )


def _validate_strategies(scenario: Scenario, fail: Fail) -> None:
    """The strategies' settings (``exploration.strategies``)."""
    strat = scenario.exploration.strategies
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


def _validate_task_model(scenario: Scenario, fail: Fail) -> None:
    """Step 3: K* (or auto and its criterion), input features and the EM."""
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
    if task.selection not in SELECTION_CRITERIA:
        fail(
            "task_model.selection",
            f"is {task.selection!r}; use {_alternatives(SELECTION_CRITERIA)}",
        )
    if task.selection_folds < 2:
        fail("task_model.selection_folds", f"is {task.selection_folds}; use 2 or more")
    if task.input_features not in INPUT_FEATURES:
        fail(
            "task_model.input_features",
            f"is {task.input_features!r}; use {_alternatives(INPUT_FEATURES)}",
        )
    if task.retrieval not in RETRIEVALS:
        fail("task_model.retrieval", f"is {task.retrieval!r}; use {_alternatives(RETRIEVALS)}")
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
    vectors = scenario.demonstrations.count + scenario.exploration.n_trials
    if isinstance(task.n_components, int) and task.n_components > vectors:
        fail(
            "task_model.n_components",
            f"is {task.n_components}, more than the {vectors} task "
            "vectors (demonstrations.count + exploration.n_trials)",
        )
    if task.reg_covar < 0 or task.max_iter < 0 or task.tol < 0:
        fail("task_model", "needs reg_covar >= 0, max_iter >= 0 and tol >= 0")


def _validate_objects_and_measurement(scenario: Scenario, fail: Fail) -> None:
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


def _validate_reachability(scenario: Scenario, fail: Fail) -> None:
    """The reachability check's settings, and that the scenario can give one when asked."""
    config = scenario.reachability
    if not config.tolerance > 0:
        fail("reachability.tolerance", "must be > 0 [m]")
    if min(config.clearance, config.self_clearance, config.elbow_side_margin) < 0:
        fail("reachability", "needs clearance, self_clearance and elbow_side_margin >= 0 [m]")
    if config.ik_initial_guesses < 1 or config.major_iterations < 1:
        fail("reachability", "needs ik_initial_guesses >= 1 and major_iterations >= 1")
    if not (config.influence_distance > 0 and config.optimality_tolerance > 0):
        fail("reachability", "needs influence_distance > 0 and optimality_tolerance > 0")
    problem = reachability_problem(scenario)
    if problem is not None:
        key, what = problem
        fail(key, what)


def reachability_user(scenario: Scenario) -> str | None:
    """What in the scenario asks which task parameters are reachable, or None.

    Every built-in strategy but the paper's ``demonstrated`` keeps only
    reachable queries (:mod:`tpdrake.numerics.exploration`), and the
    ``extended`` test region only reachable test queries.
    """
    if scenario.exploration.strategy != "demonstrated":
        return f"exploration.strategy {scenario.exploration.strategy}"
    if scenario.evaluation.test_region == "extended":
        return "evaluation.test_region extended"
    return None


def reachability_problem(scenario: Scenario, user: str | None = None) -> tuple[str, str] | None:
    """Why the scenario cannot give the reachability check it asks for, as (key, what), or None.

    The check (:mod:`tpdrake.drake.reachability`) admits a measured body's
    goals, and otherwise tests the tip's x, y, z: IK for a fixed-start arm,
    the joint limits for the Cartesian point robot (the start in the task
    parameters). ``user`` names what asks for the check; None: what in the
    scenario does (:func:`reachability_user`; nothing asks, no problem).
    """
    user = user or reachability_user(scenario)
    measurement = scenario.measurement
    if user is None or (measurement.body and not scenario.start_in_task_params):
        return None
    if measurement.body:
        return (
            "measurement.body",
            f"is {measurement.body!r} with an empty plant.start_posture, but {user} needs a "
            "reachability check, which tests the start and goal of the tip (measurement.body "
            '"") or a measured body\'s goals from a plant.start_posture; change them, or use '
            "exploration.strategy demonstrated and evaluation.test_region demonstrated",
        )
    if list(measurement.dims) != [0, 1, 2]:
        return (
            "measurement.dims",
            f"is {list(measurement.dims)}, but {user} needs a reachability check, which tests "
            "the tip's x, y, z (measurement.dims [0, 1, 2]) or admits a measured body's goals "
            "(measurement.body); change measurement, or use exploration.strategy demonstrated "
            "and evaluation.test_region demonstrated",
        )
    return None


def renamed_fields_message(data: object) -> str | None:
    """One line naming the old field names in raw scenario data and their new names, or None.

    ``data`` is the scenario as untyped YAML (nested dicts). An old name is an
    unknown key to the typed loader; this says what it is called now.
    """
    found = []
    for old, new in RENAMED_FIELDS.items():
        node = data
        for part in old.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None:
            found.append(f"{old} is now {new}")
    if not found:
        return None
    return "renamed fields: " + "; ".join(found) + " (and demonstrations.generator wam is planner)"


def _alternatives(names: tuple[str, ...], quote: bool = False) -> str:
    """``"a, b or c"`` (``"'a', 'b' or 'c'"`` with ``quote``) for an error message."""
    shown = [repr(name) if quote else name for name in names]
    return shown[0] if len(shown) == 1 else f"{', '.join(shown[:-1])} or {shown[-1]}"


def check_generator(scenario: Scenario, source: str = "scenario") -> None:
    """Raise unless ``demonstrations.generator`` makes the scenario's task parameters.

    Checked only where demonstrations are generated: a scenario whose user
    brings recorded demonstrations may leave the generator at any value
    (``none`` included). (The push generator's needs are checked by
    :func:`validate_scenario`.)

    Raises
    ------
    ScenarioError
    """
    generator = scenario.demonstrations.generator
    tip_xyz = not scenario.measurement.body and list(scenario.measurement.dims) == [0, 1, 2]
    if generator == "none":
        raise ScenarioError(
            f"{source}: demonstrations.generator is none, so the scenario generates no "
            "demonstrations: give yours with --demos DEMOS.npz (learn, evaluate, compare, "
            "reproduce), or name a generator (reaching, planner or push)"
        )
    if generator == "reaching" and not (scenario.start_in_task_params and tip_xyz):
        raise ScenarioError(
            f"{source}: demonstrations.generator reaching makes task parameters [start (3), "
            "end (3)]: it needs an empty plant.start_posture, no measurement.body and "
            "measurement.dims [0, 1, 2] (or bring demonstrations with --demos)"
        )
    if generator == "planner" and (scenario.start_in_task_params or not tip_xyz):
        raise ScenarioError(
            f"{source}: demonstrations.generator planner makes task parameters [target (3)]: "
            "it needs a plant.start_posture, no measurement.body and measurement.dims "
            "[0, 1, 2] (or bring demonstrations with --demos)"
        )
