"""The handlers of the ``tpdrake`` subcommands; each imports what it uses when it runs."""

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
    campaign_arguments,
    check_positive,
    check_sizes,
    format_mm,
    load_demos_of,
    load_scenario_of,
    parse_push,
    parse_target_schedule,
    scenario_and_demos,
)


def cmd_demos(args) -> int:
    import numpy as np

    from tpdrake.config import check_generator
    from tpdrake.drake.teachers import make_demonstrations

    check_positive("--count", args.count, 2)
    check_positive("--seed", args.seed, 0)
    scenario = load_scenario_of(args)
    check_generator(scenario, source=str(args.scenario))
    seed = scenario.seed if args.seed is None else args.seed
    demos = make_demonstrations(scenario, np.random.default_rng(seed), args.count)
    demos.save(args.output)
    print(
        f"wrote {demos.n_demos} demonstrations ({demos.n_samples} samples, "
        f"{demos.n_dof} DOF, {demos.n_task_params} task parameters) to {args.output}"
    )
    return 0


def cmd_learn(args) -> int:
    import numpy as np

    from tpdrake.campaign.run import LazyReachable, contact_filter
    from tpdrake.drake.simulation import DrakeExecutor
    from tpdrake.drake.teachers import make_demonstrations
    from tpdrake.learner import learn

    check_positive("--trials", args.trials, 0)
    check_positive("--seed", args.seed, 0)
    scenario, demos = scenario_and_demos(args)
    seed = scenario.seed if args.seed is None else args.seed
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    n_demos = scenario.demonstrations.count if demos is None else demos.n_demos
    check_sizes(scenario, n_demos, trials)
    demo_seed, learn_seed = np.random.SeedSequence(seed).spawn(2)
    if demos is None:
        demos = make_demonstrations(scenario, np.random.default_rng(demo_seed))
    executor = DrakeExecutor(scenario)

    def report(index, trial):
        failure = trial.diagnostics.failure
        note = "" if trial.accepted else f" ({failure}: discarded)"
        print(f"trial {index + 1}/{trials}: final-point error {trial.error * 1000:.1f} mm{note}")

    result = learn(
        demos,
        scenario,
        executor,
        np.random.default_rng(learn_seed),
        n_trials=trials,
        on_trial=report,
        accept_trial=contact_filter(scenario),
        reachable=LazyReachable(scenario),
    )
    result.step3.save(args.output)
    errors = [trial.error for trial in result.trials]
    summary = f"median exploration error {np.median(errors) * 1000:.1f} mm; " if errors else ""
    sizing = " (K* chosen from the data)" if scenario.task_model.n_components == "auto" else ""
    n_components = result.step3.mixture.n_components
    components = f"{n_components} component" + ("" if n_components == 1 else "s")
    print(
        f"{summary}task model with {components}{sizing} "
        f"and {result.step3.input_features} inputs over "
        f"{result.dataset.shape[0]} task vectors written to {args.output} "
        f"(strategy {scenario.exploration.strategy})"
    )
    return 0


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


def cmd_evaluate(args) -> int:
    from tpdrake.campaign.campaign import run_campaign
    from tpdrake.campaign.summaries import STEPS

    scenario, demos = scenario_and_demos(args)
    results = run_campaign(
        scenario,
        args.output,
        record=not args.no_record,
        robustness=args.robustness,
        **campaign_arguments(args, scenario, demos, 1),
    )
    print(
        f"{results['scenario']} ({results['strategy']}, {results['test_region']} test region): "
        f"{results['runs']} runs in {results['wall_time_s']:.1f} s"
    )
    for step, name in enumerate(STEPS, start=1):
        stats = results["summary"][name]
        print(
            f"  step {step} ({name}): median {stats['median_m'] * 1000:.1f} mm "
            f"[{stats['q1_m'] * 1000:.1f}, {stats['q3_m'] * 1000:.1f}], "
            f"{results['test_contacts'][name]} obstacle contacts"
            + _self_contacts_note(results["test_self_contacts"][name])
        )
    curve = results["learning_curve_summary"]["task_model"]
    points = ", ".join(
        f"{n}: {format_mm(stats['median_m'])}"
        for n, stats in zip(results["learning_curve"]["trials"], curve, strict=True)
    )
    print(f"  learning curve, step-3 median after N trials: {points}")
    if results["test_region"] == "extended":
        for side in ("inside", "outside"):
            stats = results[f"summary_{side}"]["task_model"]
            print(
                f"  step 3 {side} the demonstrated region: median "
                f"{format_mm(stats['median_m'] if stats else None)}"
            )
        print(
            f"  {results['queries_inside']} of {results['runs'] * results['tests']} test queries "
            f"inside; {results['test_candidates_dropped']} unreachable candidates dropped"
        )
    if scenario.task_model.n_components == "auto":
        print(f"  K* per run: {results['task_model_components']}")
    if args.robustness:
        _print_robustness(results["robustness"])
    files = (
        "results.json, errors.png, learning_curve.png"
        + (", robustness.png" if args.robustness else "")
        + ("" if args.no_record else ", paths.png, recording.html")
    )
    print(f"results in {args.output}: {files}")
    return 0


def _print_robustness(robustness: dict) -> None:
    """One line per robustness case: its error against its reference's, medians over runs."""
    from tpdrake.campaign.robustness import SIZE_KEYS

    for case, size_key in SIZE_KEYS.items():
        if case not in robustness:
            continue
        entry = robustness[case]
        size = entry["size"]["median"]
        size_text = f"{size:.3g}" if case == "start_offset" else f"{size * 1000:.1f} mm"
        print(
            f"  robustness {case} ({size_key.removesuffix('_m')} {size_text}): median "
            f"{entry['errors']['median'] * 1000:.2f} mm against "
            f"{entry['reference_errors']['median'] * 1000:.2f} mm, "
            f"{entry['runs_within_2x']} of {len(entry['errors_m'])} runs within 2x, "
            f"{entry['contacts']} contacts (reference {entry['reference_contacts']}), "
            f"{entry['failures']} failed trials"
            + (
                f", {entry['never_recovered']} never recovered"
                if entry.get("never_recovered")
                else ""
            )
        )


def _self_contacts_note(count: int) -> str:
    """``", N self-contacts"`` when the robot touched itself, else nothing (most robots cannot)."""
    return f", {count} self-contacts" if count else ""


def cmd_compare(args) -> int:
    from tpdrake.campaign.comparison import run_comparison

    names = [name.strip() for name in args.strategies.split(",")]
    scenario, demos = scenario_and_demos(args)
    comparison = run_comparison(
        scenario,
        args.output,
        strategies=names,
        record=args.record,
        reference=args.reference,
        **campaign_arguments(args, scenario, demos, len(names)),
    )
    print((Path(args.output) / "summary.md").read_text(), end="")
    print(
        f"{len(names)} strategies x {comparison['runs']} runs in "
        f"{comparison['wall_time_s']:.1f} s; results in {args.output}: comparison.json, "
        f"summary.md, learning_curves.png, and <strategy>/results.json"
        + (" with recordings" if args.record else " (recordings skipped; --record to add them)")
    )
    return 0


def cmd_diagram(args) -> int:
    from tpdrake.drake.diagrams import diagram_dot, render_svg
    from tpdrake.files import write_text_atomic

    scenario = load_scenario_of(args)
    write_text_atomic(args.output, render_svg(diagram_dot(scenario)))
    print(f"wrote {args.output}")
    return 0


def cmd_init(args) -> int:
    import shlex

    from tpdrake.config import apply_overrides, load_scenario
    from tpdrake.config.writing import scenario_yaml
    from tpdrake.drake.arm_scenario import DEFAULT_BANDWIDTH, DEFAULT_TIME_STEP, arm_scenario
    from tpdrake.drake.checks import check_scenario_models
    from tpdrake.files import atomic_path

    output = Path(args.output)
    if output.suffix not in (".yaml", ".yml"):
        raise UsageError(f"-o {args.output}: give a scenario file name ending in .yaml")
    packages = {}
    for text in args.package or []:
        name, equals, folder = text.partition("=")
        if not equals or not name.strip() or not folder.strip():
            raise UsageError(f"--package {text!r}: give NAME=DIR, e.g. my_arm=./my_arm")
        if not Path(folder).expanduser().is_dir():
            raise UsageError(f"--package {text!r}: {folder} is not a folder")
        packages[name.strip()] = Path(folder).expanduser()
    bandwidth = DEFAULT_BANDWIDTH if args.bandwidth is None else args.bandwidth
    time_step = DEFAULT_TIME_STEP if args.time_step is None else args.time_step
    if not (bandwidth > 0 and time_step > 0):
        raise UsageError("--bandwidth and --time-step must be > 0")
    command = ["tpdrake", "init", args.model, "--tip", args.tip]
    for text in args.package or []:
        command += ["--package", text]
    if args.start_posture:
        command += ["--start-posture", *map(str, args.start_posture)]
    for option, value in (("--bandwidth", args.bandwidth), ("--time-step", args.time_step)):
        if value is not None:
            command += [option, str(value)]
    for text in args.set or []:
        command += ["--set", text]
    command += ["-o", args.output]
    result = arm_scenario(
        args.model,
        args.tip,
        output=output,
        packages=packages,
        start_posture=args.start_posture,
        bandwidth=bandwidth,
        time_step=time_step,
        name=args.name or "",
        command=shlex.join(command),
    )
    scenario = result.scenario
    if args.set:
        scenario = apply_overrides(scenario, args.set)
    with atomic_path(output) as temporary:
        temporary.write_text(scenario_yaml(scenario, result.notes), encoding="utf-8")
        # Read back as every command will read it (packages relative to its folder).
        check_scenario_models(load_scenario(temporary), source=str(output))
    for message in result.messages:
        print(f"tpdrake init: {message}", file=sys.stderr)
    plant = scenario.plant
    print(
        f"wrote {output}: {scenario.name}, {scenario.n_dof} joints, tip {plant.tip_frame!r}, "
        f"kp {plant.kp}, kd {plant.kd}"
    )
    return 0
