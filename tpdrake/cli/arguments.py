"""What every command does with its arguments: outputs checked, scenario and demos loaded."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tpdrake.errors import UsageError

if TYPE_CHECKING:
    from tpdrake.config import Scenario
    from tpdrake.numerics.demonstrations import Demonstrations


def _overrides(args) -> list[str]:
    """The command line's scenario changes as KEY=VALUE: ``--set`` first, then the shorthands."""
    overrides = list(getattr(args, "set", None) or [])
    if getattr(args, "strategy", None):
        overrides.append(f"exploration.strategy={args.strategy}")
    if getattr(args, "checkpoints", None) is not None:
        text = args.checkpoints.strip()
        try:
            counts = [int(part) for part in text.split(",")] if text else []
        except ValueError:
            raise UsageError(
                f"--checkpoints takes comma-separated trial counts (e.g. 5,10,20), got {text!r}"
            ) from None
        overrides.append(f"evaluation.checkpoints={counts}")
    if getattr(args, "test_region", None):
        overrides.append(f"evaluation.test_region={args.test_region}")
    return overrides


OUTPUTS = {
    "demos": (("-o", "output", "file"),),
    "learn": (("-o", "output", "file"),),
    "reproduce": (("--record", "record", "file"), ("--save-trajectory", "save_trajectory", "file")),
    "evaluate": (("-o", "output", "folder"),),
    "compare": (("-o", "output", "folder"),),
    "diagram": (("-o", "output", "file"),),
    "init": (("-o", "output", "file"),),
}
"""Each command's outputs: (option, argparse attribute, "file" or "folder")."""

INPUTS = (("--demos", "demos"), ("--model", "model"))
"""Files a command reads, which no output may overwrite: (option, argparse attribute)."""


def check_output_paths(args) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input.

    A file output must not be a folder; a folder output must not be a file;
    the nearest existing folder above either must be a folder we may write in
    (missing folders are created). No output may be one of the inputs, nor
    two outputs the same file.
    """
    inputs = {
        Path(value).resolve(): option
        for option, attribute in INPUTS
        if (value := getattr(args, attribute, None))
    }
    seen: dict[Path, str] = {}
    for option, attribute, kind in OUTPUTS.get(args.command, ()):
        value = getattr(args, attribute, None)
        if not value:
            continue
        path = Path(value)
        if kind == "file" and path.is_dir():
            raise UsageError(f"{option} {value} is a folder; give a file name")
        if kind == "folder" and path.exists() and not path.is_dir():
            raise UsageError(f"{option} {value} exists and is not a folder; give another {option}")
        resolved = path.resolve()
        if resolved in inputs:
            raise UsageError(
                f"{option} {value} is also the {inputs[resolved]} file it reads; write elsewhere"
            )
        if resolved in seen:
            raise UsageError(f"{option} and {seen[resolved]} are the same file {value}")
        seen[resolved] = option
        folder = resolved if kind == "folder" else resolved.parent
        while not folder.exists():
            folder = folder.parent
        if not folder.is_dir():
            raise UsageError(
                f"{option} {value}: {folder} is a file, not a folder; give another path"
            )
        if not os.access(folder, os.W_OK | os.X_OK):
            raise UsageError(
                f"{option} {value}: no permission to write in {folder}; give another path"
            )


def load_scenario_of(args) -> Scenario:
    """The scenario with the command line's overrides, checked against its model files."""
    from tpdrake.config import apply_overrides, load_scenario
    from tpdrake.drake.checks import check_scenario_models

    scenario = load_scenario(args.scenario)
    overrides = _overrides(args)
    if overrides:
        scenario = apply_overrides(scenario, overrides)
    check_scenario_models(scenario, source=str(args.scenario))
    return scenario


def load_demos_of(args, scenario: Scenario) -> Demonstrations | None:
    """The ``--demos`` file, checked against the scenario's robot and task; None if not
    given (then the scenario's generator must fit its task parameters)."""
    import numpy as np

    from tpdrake.config import check_generator
    from tpdrake.drake.demonstration_checks import check_demonstrations
    from tpdrake.drake.robots import joint_limits
    from tpdrake.numerics.demonstrations import Demonstrations

    if not getattr(args, "demos", None):
        check_generator(scenario, source=str(args.scenario))
        return None
    source = str(args.demos)
    demos = Demonstrations.load(args.demos)
    demos.check_fits(scenario.n_dof, scenario.n_task_params, source=source)
    limits = joint_limits(scenario.plant)
    revolute = np.array([kind == "revolute" for kind in limits.kinds])
    demos.check_within_limits(
        limits.position_lower, limits.position_upper, limits.names, revolute, source=source
    )
    for warning in check_demonstrations(demos, scenario, source=source):
        print(f"tpdrake {args.command}: warning: {warning}", file=sys.stderr)
    return demos


def check_sizes(scenario: Scenario, n_demos: int, trials: int) -> None:
    """Refuse settings that need more data than ``n_demos`` demonstrations and ``trials`` give."""
    from tpdrake.config import ScenarioError

    components = scenario.exploration.query_components
    if isinstance(components, int) and components > n_demos:
        raise ScenarioError(
            f"exploration.query_components is {components}, more than the {n_demos} "
            "demonstrations: lower it or give more demonstrations"
        )
    k_star = scenario.task_model.n_components
    if isinstance(k_star, int) and k_star > n_demos + trials:
        raise ScenarioError(
            f"task_model.n_components is {k_star}, more than the {n_demos + trials} task "
            "vectors of the demonstrations and trials: lower it or run more trials"
        )


def scenario_and_demos(args) -> tuple[Scenario, Demonstrations | None]:
    """The scenario, timed like the user's demonstrations when ``--demos`` is given."""
    from tpdrake.learner import scenario_timed_like

    scenario = load_scenario_of(args)
    demos = load_demos_of(args, scenario)
    return (scenario if demos is None else scenario_timed_like(scenario, demos)), demos


def check_positive(name: str, value: int | None, minimum: int = 1) -> None:
    if value is not None and value < minimum:
        raise UsageError(f"{name} must be >= {minimum}, got {value}")


def campaign_arguments(args, scenario: Scenario, demos, pairs: int) -> dict:
    for name in ("runs", "tests", "jobs"):
        check_positive(f"--{name}", getattr(args, name))
    check_positive("--trials", args.trials, 0)
    check_positive("--seed", args.seed, 0)
    runs = scenario.evaluation.runs if args.runs is None else args.runs
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    check_sizes(scenario, scenario.demonstrations.count if demos is None else demos.n_demos, trials)
    return {
        "runs": runs,
        "trials": trials,
        "tests": scenario.evaluation.tests if args.tests is None else args.tests,
        "seed": scenario.seed if args.seed is None else args.seed,
        "jobs": args.jobs or min(os.cpu_count() or 1, runs * pairs),
        "demos": demos,
        "scheduler": args.scheduler,
        "overrides": _overrides(args),
    }


def format_mm(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:.1f} mm"


def _numbers(text: str, what: str, option: str, count: int | None = None) -> list[float]:
    """Comma-separated finite numbers, ``count`` of them when given."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise UsageError(f"{option}: {what} {text!r} must be comma-separated numbers") from None
    if not all(math.isfinite(value) for value in values):
        raise UsageError(f"{option}: {what} {text!r} must be finite numbers")
    if count is not None and len(values) != count:
        raise UsageError(f"{option}: {what} {text!r} needs {count} values, got {len(values)}")
    return values


def parse_target_schedule(
    texts: list[str], n_params: int
) -> list[tuple[float, float, list[float]]]:
    """``T:V,V,...`` (a jump at T) and ``T0..T1:V,V,...`` (a move from T0 to T1) entries.

    Returns (start [s], end [s], task parameters) per entry, the end equal to
    the start for a jump; a jump after 0 s and after the previous entry's end,
    a move from there on (from 0 s for the first). The time 0 entry is
    ``--params``; the caller adds it and checks the trial's end.
    """
    schedule: list[tuple[float, float, list[float]]] = []
    for text in texts:
        time_text, sep, values_text = text.partition(":")
        if not sep:
            raise UsageError(
                f"--target-schedule entry {text!r} must be T:V,V,... or T0..T1:V,V,... (a time "
                "or a move's start and end in seconds, a colon, the task parameters)"
            )
        first_text, move, last_text = time_text.partition("..")
        (start,) = _numbers(first_text, "time", "--target-schedule", 1)
        (end,) = _numbers(last_text, "time", "--target-schedule", 1) if move else (start,)
        values = _numbers(values_text, "task parameters", "--target-schedule", n_params)
        previous = schedule[-1][1] if schedule else 0.0
        if not (end > start >= previous if move else start > previous):
            raise UsageError(
                f"--target-schedule times must be > 0 and increase (--params holds at 0 s; a "
                f"move T0..T1 may start where the previous entry ends), got {time_text} s in "
                f"{text!r}"
            )
        schedule.append((start, end, values))
    return schedule


def parse_push(text: str) -> tuple[str, tuple[float, float, float], float, float]:
    """``LINK:FX,FY,FZ:START:DURATION`` as (link, force [N], start [s], duration [s])."""
    parts = text.split(":")
    if len(parts) != 4 or not parts[0]:
        raise UsageError(
            f"--push {text!r} must be LINK:FX,FY,FZ:START:DURATION (newtons in the world "
            "frame, seconds from the trial's start)"
        )
    fx, fy, fz = _numbers(parts[1], "force", "--push", 3)
    (start,) = _numbers(parts[2], "start", "--push", 1)
    (duration,) = _numbers(parts[3], "duration", "--push", 1)
    return parts[0], (fx, fy, fz), start, duration
