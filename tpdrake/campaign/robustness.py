"""The robustness cases of a campaign run: ``tpdrake evaluate --robustness``.

Per run, on the run's step-3 model and its first ``robustness.queries`` test
queries, each case of the scenario's ``robustness`` section
(:class:`~tpdrake.config.RobustnessConfig`) is reproduced in Drake against
a paired reference on the same model and queries:

- ``target_jump``: the goal jumps by ``jump_size`` in a random direction at
  ``jump_at`` of the motion; the DS-GMR system re-conditions the task model
  online (:class:`~tpdrake.drake.online.OnlineExecutor`). Reference: the trial
  planned for the new goal from the start. Its size: the goal's jump [m].
- ``push``: a force pulse on a robot link (:class:`~tpdrake.drake.disturbances.Push`).
  Reference: the undisturbed trial. Its size: the tip's peak deviation from
  the undisturbed path [m]; also the recovery time.
- ``start_offset``: the robot and the spring-damper start at the start
  posture plus ``start_offset`` on every joint with random signs, the first
  of :data:`OFFSET_CANDIDATES` sign patterns whose start touches nothing
  (:func:`clear_offset`). Reference: the undisturbed trial. Its size: the
  largest joint offset.

The jump directions and offset signs come from the run's own robustness seed
stream (:func:`robustness_seed`), drawn for every query whatever the cases, so
the cases do not change each other's draws. A run's error of a case is the
mean final-point error over its queries, as a campaign's step errors are.
"""

import math
from collections.abc import Sequence
from dataclasses import asdict

import numpy as np

from tpdrake.config import Scenario
from tpdrake.drake.disturbances import Push, recovery_time
from tpdrake.drake.online import OnlineExecutor
from tpdrake.drake.robots import robot_plant, tip_frame
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.errors import UserError
from tpdrake.numerics.task_model import TaskModel

OFFSET_CANDIDATES = 16
"""Sign patterns drawn per query for the start offset; the first whose start is clear is run."""

SIZE_KEYS = {"target_jump": "jump_m", "push": "peak_deviation_m", "start_offset": "start_offset"}
"""The measured size of each case, as its results.json key."""


class RobustnessError(UserError, ValueError):
    """A robustness case the scenario cannot run (the message says which field to change)."""


def robustness_seed(seed: int, run_index: int) -> np.random.SeedSequence:
    """The run's robustness stream: a sixth child of the run's seed sequence.

    :func:`tpdrake.campaign.run.run_seeds` spawns the first five children of
    the same sequence, so this stream is independent of them and leaves them
    as they are.
    """
    return np.random.SeedSequence([seed, run_index]).spawn(6)[5]


def push_link(scenario: Scenario, plant=None, robot=None) -> str:
    """The link the robustness push acts on: ``robustness.push_link``, or the tip frame's body."""
    if scenario.robustness.push_link:
        return scenario.robustness.push_link
    if plant is None:
        plant, robot = robot_plant(scenario.plant)
    return tip_frame(plant, scenario.plant, robot).body().name()


def check_robustness(scenario: Scenario) -> None:
    """Refuse robustness cases the scenario cannot run, before any run starts.

    Raises
    ------
    RobustnessError
        ``target_jump`` on a task that does not measure the tip at a 3-D goal,
        or a ``push_link`` the robot does not have.
    """
    config = scenario.robustness
    if "target_jump" in config.cases and (
        scenario.measurement.body or list(scenario.measurement.dims) != [0, 1, 2]
    ):
        raise RobustnessError(
            f"robustness case target_jump needs a task that measures the tip at a 3-D goal; "
            f"scenario {scenario.name!r} measures {scenario.measurement.body or 'the tip'} in "
            f"dims {list(scenario.measurement.dims)}: leave target_jump out of robustness.cases"
        )
    if "push" in config.cases:
        plant, robot = robot_plant(scenario.plant)
        link = push_link(scenario, plant, robot)
        if not plant.HasBodyNamed(link, robot):
            names = [plant.get_body(index).name() for index in plant.GetBodyIndices(robot)]
            raise RobustnessError(
                f"robustness.push_link {link!r} is not a link of the robot; use one of "
                f"{', '.join(names)}"
            )


def the_push(scenario: Scenario, link: str) -> Push:
    """The scenario's robustness push on ``link``."""
    config = scenario.robustness
    direction = np.asarray(config.push_direction, dtype=float)
    force = config.push_force * direction / np.linalg.norm(direction)
    return Push(
        link,
        (float(force[0]), float(force[1]), float(force[2])),
        config.push_at * scenario.duration,
        config.push_duration,
    )


def jumped(scenario: Scenario, query: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The query with its goal moved by ``robustness.jump_size`` along ``direction`` (unit)."""
    layout = scenario.layout
    moved = np.array(query, dtype=float)
    moved[layout.n_start : layout.n_params] += scenario.robustness.jump_size * direction
    return moved


class RobustnessExecutors:
    """The diagrams of the cases, built once per process and trial setup.

    A Drake executor with a push source runs the pushed, offset and
    reference trials (undisturbed, it gives the campaign's own trials); an
    online executor runs the target jumps.
    """

    def __init__(self, scenario: Scenario):
        self.drake = DrakeExecutor(scenario, pushes=True)
        trial = self.drake.trial_diagram
        self.push_link = push_link(scenario, trial.plant, trial.robot)
        jumps = "target_jump" in scenario.robustness.cases
        self.online = OnlineExecutor(scenario) if jumps else None


def run_cases(
    scenario: Scenario,
    executors: RobustnessExecutors,
    model: TaskModel,
    queries: np.ndarray,
    seed: np.random.SeedSequence,
) -> dict:
    """The run record's ``robustness`` entry: per case and query, errors, contacts and sizes.

    Parameters
    ----------
    model : TaskModel
        The run's step-3 model.
    queries : array, shape (T, Np)
        The run's test queries; the first ``robustness.queries`` (0: all) are used.
    seed : numpy.random.SeedSequence
        The run's robustness stream (:func:`robustness_seed`).
    """
    config = scenario.robustness
    layout = scenario.layout
    count = len(queries) if config.queries == 0 else min(config.queries, len(queries))
    queries = np.asarray(queries, dtype=float)[:count]
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, layout.n_goal))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    n_dof = scenario.n_dof
    signs = rng.choice([-1.0, 1.0], size=(count, OFFSET_CANDIDATES, n_dof))
    push = the_push(scenario, executors.push_link)
    drake = executors.drake
    record: dict = {"queries": count}
    cases: dict[str, dict] = {
        case: {
            "errors_m": [],
            "reference_errors_m": [],
            "contacts": 0,
            "reference_contacts": 0,
            "failures": 0,
            SIZE_KEYS[case]: [],
        }
        for case in config.cases
    }
    if "push" in cases:
        cases["push"]["recovery_time_s"] = []
    if "start_offset" in cases:
        cases["start_offset"]["tip_shift_m"] = []
        cases["start_offset"]["redraws"] = []
    for k, query in enumerate(queries):
        trajectory = model.predict(query)
        undisturbed = None
        if "push" in cases or "start_offset" in cases:
            undisturbed = drake.run(trajectory, query)
        if "target_jump" in cases:
            assert executors.online is not None
            new_query = jumped(scenario, query, directions[k])
            planned = drake.run(model.predict(new_query), new_query)
            online = executors.online.run(
                model, [(0.0, query), (config.jump_at * scenario.duration, new_query)]
            )
            entry = cases["target_jump"]
            entry["errors_m"].append(online.final_error)
            reference = layout.final_point_error(new_query, planned.measured)
            entry["reference_errors_m"].append(reference)
            entry["contacts"] += int(online.diagnostics.obstacle_contact)
            entry["failures"] += int(online.diagnostics.failed)
            entry["reference_contacts"] += int(planned.diagnostics.obstacle_contact)
            entry["jump_m"].append(
                float(np.linalg.norm(layout.goal(new_query) - layout.goal(query)))
            )
        if "push" in cases:
            assert undisturbed is not None
            pushed = drake.run(trajectory, query, push=push)
            deviation = np.linalg.norm(pushed.tip_positions - undisturbed.tip_positions, axis=1)
            entry = cases["push"]
            _add_pair(entry, layout, query, pushed, undisturbed)
            entry["peak_deviation_m"].append(float(deviation.max()))
            entry["recovery_time_s"].append(
                recovery_time(pushed.times, deviation, push.start, config.recovered)
            )
        if "start_offset" in cases:
            assert undisturbed is not None
            start = undisturbed.joint_positions[0]
            redraws, offset = clear_offset(drake, start, config.start_offset * signs[k])
            started = drake.run(trajectory, query, start_offset=offset)
            entry = cases["start_offset"]
            _add_pair(entry, layout, query, started, undisturbed)
            entry["redraws"].append(redraws)
            entry["start_offset"].append(float(np.abs(offset).max()))
            entry["tip_shift_m"].append(
                float(np.linalg.norm(started.tip_positions[0] - undisturbed.tip_positions[0]))
            )
    record.update(cases)
    return record


def clear_offset(
    executor: DrakeExecutor, start: np.ndarray, candidates: np.ndarray
) -> tuple[int, np.ndarray]:
    """The first candidate offset (n_dof) whose start posture touches neither an obstacle nor
    the robot itself, and how many were passed over.

    A real arm cannot start inside an obstacle: such a start would count the
    contact it begins with against the reproduction. When every candidate
    touches, the last one is returned (and its trial fails as a contact).
    """
    checks = executor.path_diagnostics
    for index, offset in enumerate(candidates):
        q = start + offset
        clear = not checks.obstacle_ids or checks.obstacle_distance(q) > 0.0
        if clear and (not checks.self_pairs or checks.self_distance(q) > 0.0):
            return index, offset
    return len(candidates) - 1, candidates[-1]


def _add_pair(entry: dict, layout, query: np.ndarray, disturbed, reference) -> None:
    """Append a disturbed trial and its undisturbed reference to a case's record."""
    entry["errors_m"].append(layout.final_point_error(query, disturbed.measured))
    entry["reference_errors_m"].append(layout.final_point_error(query, reference.measured))
    entry["contacts"] += int(disturbed.diagnostics.obstacle_contact)
    entry["failures"] += int(disturbed.diagnostics.failed)
    entry["reference_contacts"] += int(reference.diagnostics.obstacle_contact)


def _quartiles(values: Sequence[float]) -> dict | None:
    """Median, quartiles and extremes of ``values`` (None when empty)."""
    if len(values) == 0:
        return None
    q1, median, q3 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return {
        "median": float(median),
        "q1": float(q1),
        "q3": float(q3),
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def summarise_robustness(scenario: Scenario, records: list[dict]) -> dict:
    """results.json's ``robustness`` object from the run records' entries.

    Per case: ``errors_m`` and ``reference_errors_m`` (per run, the mean over
    its queries), ``contacts`` and ``reference_contacts`` (counts over all
    runs), ``failures`` (disturbed trials that failed: a contact, or a
    measured box not pushed, tipped over or dropped), the measured size per
    run (mean over its queries), and their statistics; ``ratio`` is the
    per-run error over the reference error.
    """
    entries = [record["robustness"] for record in records]
    summary: dict = {
        "settings": asdict(scenario.robustness),
        "queries_per_run": [entry["queries"] for entry in entries],
    }
    for case in scenario.robustness.cases:
        size_key = SIZE_KEYS[case]
        per_run = [entry[case] for entry in entries]
        errors = [float(np.mean(run["errors_m"])) for run in per_run]
        references = [float(np.mean(run["reference_errors_m"])) for run in per_run]
        ratios = [e / r if r > 0 else math.inf for e, r in zip(errors, references, strict=True)]
        sizes = [float(np.mean(run[size_key])) for run in per_run]
        result = {
            "errors_m": errors,
            "reference_errors_m": references,
            "contacts": int(sum(run["contacts"] for run in per_run)),
            "reference_contacts": int(sum(run["reference_contacts"] for run in per_run)),
            "failures": int(sum(run["failures"] for run in per_run)),
            size_key: sizes,
            "errors": _quartiles(errors),
            "reference_errors": _quartiles(references),
            "ratio": _quartiles(ratios),
            "runs_within_2x": int(sum(ratio <= 2.0 for ratio in ratios)),
            "size": _quartiles([value for run in per_run for value in run[size_key]]),
        }
        if case == "push":
            times = [t for run in per_run for t in run["recovery_time_s"]]
            recovered = [t for t in times if t is not None]
            result["recovery_time"] = _quartiles(recovered)
            result["never_recovered"] = len(times) - len(recovered)
            result["under_5cm"] = int(
                sum(value < 0.05 for run in per_run for value in run[size_key])
            )
        if case == "start_offset":
            result["tip_shift"] = _quartiles(
                [value for run in per_run for value in run["tip_shift_m"]]
            )
            result["redrawn"] = int(sum(n > 0 for run in per_run for n in run.get("redraws", [])))
        summary[case] = result
    return summary
