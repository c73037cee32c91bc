"""The handlers of the ``tpdrake`` subcommands but reproduce; each imports what it uses to run.

``reproduce`` has a module of its own, :mod:`tpdrake.cli.reproduce`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tpdrake.errors import UsageError

if TYPE_CHECKING:
    pass


from tpdrake.cli.arguments import (
    campaign_arguments,
    check_positive,
    check_sizes,
    format_mm,
    load_scenario_of,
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
