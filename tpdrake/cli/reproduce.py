"""The ``tpdrake reproduce`` handler: one reproduction simulated, recorded, disturbed or exported.

Kept apart from the other handlers (:mod:`tpdrake.cli.commands`) because
reproduce has the most options: a recording, a trajectory export checked
against the robot's limits, and a target schedule, a push or an offset start
run through the online executor. Each function imports what it uses when it
runs.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tpdrake.errors import UsageError

if TYPE_CHECKING:
    from tpdrake.config import Scenario
    from tpdrake.numerics.demonstrations import Demonstrations


from tpdrake.cli.arguments import (
    load_demos_of,
    load_scenario_of,
    parse_push,
    parse_target_schedule,
)


def cmd_reproduce(args) -> int:
    import json
    import math

    import numpy as np

    from tpdrake.config import check_generator
    from tpdrake.learner import scenario_with_timing
    from tpdrake.numerics.task_model import TaskModel

    if not (math.isfinite(args.time_scale) and args.time_scale >= 1.0):
        raise UsageError(
            f"--time-scale must be a number >= 1 (it slows the trajectory down), "
            f"got {args.time_scale}"
        )
    if not args.save_trajectory and (args.time_scale != 1.0 or args.ignore_limits):
        raise UsageError("--time-scale and --ignore-limits apply to --save-trajectory; give it")
    scenario = load_scenario_of(args)
    model = TaskModel.load(
        args.model,
        scenario=scenario.name,
        n_dof=scenario.n_dof,
        n_params=scenario.n_task_params,
    )
    # The motion lasts as long as the demonstrations the model was learnt from.
    scenario = scenario_with_timing(scenario, model.motion_samples, model.motion_dt)
    params = np.asarray(args.params, dtype=float)
    if params.size != scenario.n_task_params:
        raise UsageError(
            f"--params needs {scenario.n_task_params} values for scenario {scenario.name!r}, "
            f"got {params.size}"
        )
    if not np.all(np.isfinite(params)):
        raise UsageError("--params must be finite numbers")
    # Beyond the training data GMR extrapolates linearly: say so, then reproduce.
    warning = model.out_of_distribution_warning(params)
    if args.target_schedule or args.push or args.start_offset:
        return _reproduce_adaptive(args, scenario, model, params)
    if warning is not None:
        print(f"tpdrake reproduce: {warning}", file=sys.stderr)
    # The demonstrations drawn in the recording, checked before anything is written:
    # the user's (--demos), else the scenario's generated ones, else none.
    demos = None
    if args.record and args.demos:
        demos = load_demos_of(args, scenario)
    elif args.record and scenario.demonstrations.generator != "none":
        check_generator(scenario, source=str(args.scenario))
    trajectory = model.predict(params)
    saved: dict = {}
    if args.save_trajectory:
        saved = _save_checked_trajectory(args, scenario, trajectory, params)
    if args.record:
        from tpdrake.drake.recording import record_reproductions

        if demos is None:
            demos = _demos_for_recording(scenario, args.scenario)
        (trial,) = record_reproductions(
            scenario, model, demos, params[None, :], html_path=Path(args.record)
        )
    else:
        from tpdrake.drake.simulation import DrakeExecutor

        trial = DrakeExecutor(scenario).run(trajectory, params)
    error = scenario.layout.final_point_error(params, trial.measured)
    print(
        json.dumps(
            {
                "measured_task_params": trial.measured.tolist(),
                "final_point_error_m": error,
                "final_joint_positions": trial.joint_positions[-1].tolist(),
                **trial.diagnostics.as_dict(),
                **saved,
            }
        )
    )
    return 0


def _reproduce_adaptive(args, scenario: Scenario, model, params) -> int:
    """``reproduce`` with a target schedule, a push and/or a start offset.

    A schedule runs in :class:`~tpdrake.drake.online.OnlineExecutor`, which
    re-conditions the task model when the parameters change (and pushes or
    offsets the start when asked); a push or a start offset alone runs the
    model's trajectory for ``--params`` in a
    :class:`~tpdrake.drake.simulation.DrakeExecutor` that can push. ``--record``
    records the trial with the goal following the schedule and the push as an
    arrow (:mod:`tpdrake.drake.adaptive_recording`). ``--save-trajectory`` is
    refused: the saved trajectory is one model's undisturbed reference from the
    start posture, which a schedule, a push or an offset start are not.
    """
    import json

    import numpy as np

    from tpdrake.drake.disturbances import Push

    flags = " and ".join(
        option
        for option, value in (
            ("--target-schedule", args.target_schedule),
            ("--push", args.push),
            ("--start-offset", args.start_offset),
        )
        if value
    )
    if args.save_trajectory:
        raise UsageError(
            f"--save-trajectory saves the undisturbed reference from the start posture; drop it "
            f"or {flags}"
        )
    push = None if args.push is None else Push(*parse_push(args.push))
    offset = None
    if args.start_offset:
        offset = np.asarray(args.start_offset, dtype=float)
        if offset.size != scenario.n_dof or not np.all(np.isfinite(offset)):
            raise UsageError(
                f"--start-offset needs {scenario.n_dof} finite values (one per joint) for "
                f"scenario {scenario.name!r}, got {args.start_offset}"
            )
    disturbance = {
        "push": None
        if push is None
        else {
            "link": push.link,
            "force_n": list(push.force),
            "start_s": push.start,
            "duration_s": push.duration,
        },
        "start_offset": None if offset is None else offset.tolist(),
    }
    if args.target_schedule:
        from tpdrake.drake.adaptive_recording import record_online_trial
        from tpdrake.drake.online import OnlineExecutor, compose_schedule

        changes = parse_target_schedule(args.target_schedule, scenario.n_task_params)
        try:
            online = OnlineExecutor(scenario, pushes=push is not None)
        except ValueError as error:
            raise UsageError(f"--target-schedule: {error}") from None
        if changes[-1][1] >= online.duration:
            raise UsageError(
                f"--target-schedule times must be before the trial's end, {online.duration:g} s "
                f"(motion and settle), got {changes[-1][1]:g} s"
            )
        try:
            schedule = compose_schedule(
                params, [(t0, t1, np.asarray(v)) for t0, t1, v in changes], online.period
            )
            online.check_schedule(schedule)
        except ValueError as error:  # two times within one update period of the system
            raise UsageError(f"--target-schedule: {error}") from None
        demos = _recording_demos(args, scenario, push)
        if args.record:
            trial = record_online_trial(
                scenario, model, schedule, demos, Path(args.record), push, offset
            )
        else:
            trial = online.run(model, schedule, push, offset)
        queries = [params] + [np.asarray(v) for _, _, v in changes]
        output = {
            # A jump as [time, values], a move as [[start, end], values].
            "target_schedule": [[0.0, params.tolist()]]
            + [[t0 if t0 == t1 else [t0, t1], list(v)] for t0, t1, v in changes],
            "schedule_changes": len(schedule) - 1,
            "final_tip": trial.final_tip.tolist(),
            "final_error_to_last_goal_m": trial.final_error,
            "final_joint_positions": trial.joint_positions[-1].tolist(),
            "peak_commanded_acceleration": trial.peak_acceleration.tolist(),
            **trial.diagnostics.as_dict(),
            **disturbance,
        }
    else:
        from tpdrake.drake.adaptive_recording import record_disturbed_trial
        from tpdrake.drake.simulation import DrakeExecutor

        queries = [params]
        trajectory = model.predict(params)
        demos = _recording_demos(args, scenario, push)
        if args.record:
            result = record_disturbed_trial(
                scenario, trajectory, params, demos, Path(args.record), push, offset
            )
        else:
            executor = DrakeExecutor(scenario, pushes=push is not None)
            result = executor.run(trajectory, params, push=push, start_offset=offset)
        output = {
            "measured_task_params": result.measured.tolist(),
            "final_point_error_m": scenario.layout.final_point_error(params, result.measured),
            "final_joint_positions": result.joint_positions[-1].tolist(),
            **result.diagnostics.as_dict(),
            **disturbance,
        }
    # After the trial, so that a bad option's error is the only line on stderr.
    _warn_out_of_distribution(model, queries)
    print(json.dumps(output))
    return 0


def _recording_demos(args, scenario: Scenario, push) -> Demonstrations | None:
    """The demonstrations a recording draws: ``--demos``, else the scenario's generated
    ones (said on stderr), else none; None without ``--record``. The push's link is
    checked first, so that a bad one's error is the only line on stderr."""
    from tpdrake.config import check_generator
    from tpdrake.drake.adaptive_recording import check_push_link

    if not args.record:
        return None
    if push is not None:
        check_push_link(scenario, push)
    if args.demos:
        return load_demos_of(args, scenario)
    if scenario.demonstrations.generator != "none":
        check_generator(scenario, source=str(args.scenario))
    return _demos_for_recording(scenario, args.scenario)


def _warn_out_of_distribution(model, queries) -> None:
    """Say which task parameters lie beyond the training data (GMR extrapolates there)."""
    for query in queries:
        warning = model.out_of_distribution_warning(query)
        if warning is not None:
            print(f"tpdrake reproduce: {warning}", file=sys.stderr)


def _save_checked_trajectory(args, scenario: Scenario, trajectory, params) -> dict:
    """The trial's reference for ``params`` up to rest, checked against the robot's limits
    slowed down by ``--time-scale``; write it unless it exceeds them (then refuse, or warn
    with ``--ignore-limits``) or is still moving at the end of the settle phase (refuse).

    Returns the ``saved_trajectory`` entry of ``reproduce``'s report.
    """
    from tpdrake.drake.export import LimitError, NotAtRestError, export_reproduction
    from tpdrake.drake.robots import acceleration_limits, joint_limits
    from tpdrake.files import save_npz_atomic

    # An empty plant.acceleration_limits: the model's drake:acceleration limits.
    limits = acceleration_limits(scenario.plant, joint_limits(scenario.plant))
    plant = dataclasses.replace(scenario.plant, acceleration_limits=limits.tolist())
    scenario = scenario.replace(plant=plant)
    try:
        export = export_reproduction(scenario, trajectory, params, time_scale=args.time_scale)
    except NotAtRestError as error:
        raise NotAtRestError(
            f"--save-trajectory {args.save_trajectory}: {error}; nothing written"
        ) from None
    if not export.passes:
        if not args.ignore_limits:
            raise LimitError(
                f"--save-trajectory {args.save_trajectory}: {export.summary()}; nothing written"
            )
        print(
            f"tpdrake reproduce: warning: {export.problem()}; written anyway (--ignore-limits): "
            "the real arm would not follow it",
            file=sys.stderr,
        )
    result, ending = export.trajectory, export.ending
    assert ending is not None
    save_npz_atomic(
        args.save_trajectory,
        t=result.t,
        q_desired=result.q,
        v_desired=result.v,
        **ending.arrays(),
    )
    return {
        "saved_trajectory": {
            "path": str(args.save_trajectory),
            "time_scale": export.time_scale,
            "duration_s": float(result.t[-1] - result.t[0]),
            "motion_end_s": ending.motion_end,
            "at_rest_s": ending.hold_start,
            "final_speed": ending.final_speed,
            "peak_fraction_of_limits": export.peak_fraction,
            "limits_exceeded": [violation.describe() for violation in export.violations],
        }
    }


def _demos_for_recording(scenario: Scenario, source) -> Demonstrations | None:
    """The scenario's generated demonstrations for a recording without ``--demos`` (said
    so on stderr), or None when it generates none (``demonstrations.generator: none``)."""
    import numpy as np

    from tpdrake.drake.teachers import make_demonstrations

    generator = scenario.demonstrations.generator
    if generator == "none":
        print(
            f"tpdrake reproduce: {source} generates no demonstrations (demonstrations.generator "
            "none): the recording draws none; give --demos to draw yours",
            file=sys.stderr,
        )
        return None
    demos = make_demonstrations(scenario, np.random.default_rng(scenario.seed))
    print(
        f"tpdrake reproduce: the recording draws {demos.n_demos} demonstrations generated by "
        f"demonstrations.generator {generator} (seed {scenario.seed}), not recorded ones; give "
        "--demos to draw yours",
        file=sys.stderr,
    )
    return demos
