"""The ``tpdrake`` command line.

Subcommands::

    tpdrake demos     SCENARIO [--count N] [--seed S] -o DEMOS.npz
    tpdrake learn     SCENARIO [--demos DEMOS.npz] [--trials N] [--seed S]
                      [--strategy NAME] [--set KEY=VALUE ...] -o MODEL.npz
    tpdrake reproduce SCENARIO --model MODEL.npz --params V [V ...] [--record OUT.html]
                      [--save-trajectory OUT.npz [--time-scale S] [--ignore-limits]]
                      [--demos DEMOS.npz] [--set KEY=VALUE ...]
    tpdrake evaluate  SCENARIO [--runs R] [--trials N] [--tests T] [--jobs J]
                      [--demos DEMOS.npz] [--seed S] [--scheduler ADDRESS] [--no-record]
                      [--strategy NAME] [--checkpoints N,N,...]
                      [--test-region demonstrated|extended] [--set KEY=VALUE ...] -o DIR
    tpdrake compare   SCENARIO --strategies A,B,... [every evaluate option but --strategy]
                      [--record] -o DIR
    tpdrake diagram   SCENARIO -o OUT.svg

SCENARIO is a built-in name (``reaching``, ``wam``, ``push``) or a path to a YAML file.
``--set KEY=VALUE`` (repeatable) overrides a scenario field by its dotted
path (``exploration.n_trials=50``, ``task_model.n_components=auto``), checked
exactly like the same value in the YAML file; ``--strategy``,
``--checkpoints`` and ``--test-region`` are shorthands for
``exploration.strategy``, ``evaluation.checkpoints`` and
``evaluation.test_region`` (applied after the ``--set`` list).
Exit status: 0 on success; 2 with a one-line message for bad input (the
project's :class:`tpdrake.errors.UserError`; no traceback), and nothing is
written to ``-o`` then; 1 for any other exception, a bug in tpdrake: its
traceback and an ``internal error`` line on stderr.

Building the parser imports only what its help text needs (the names of the
test regions and strategies, from light modules); each command imports what
it uses inside its handler, so ``--help`` and a mistyped argument answer
before numpy's linear algebra, SciPy or Drake are loaded.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tpdrake.errors import UsageError, UserError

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
}
"""Each command's outputs: (option, argparse attribute, "file" or "folder")."""

INPUTS = (("--demos", "demos"), ("--model", "model"))
"""Files a command reads, which no output may overwrite: (option, argparse attribute)."""


def _check_output_paths(args) -> None:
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


def _load(args) -> Scenario:
    """The scenario with the command line's overrides, checked against its model files."""
    from tpdrake.config import apply_overrides, load_scenario
    from tpdrake.drake.checks import check_scenario_models

    scenario = load_scenario(args.scenario)
    overrides = _overrides(args)
    if overrides:
        scenario = apply_overrides(scenario, overrides)
    check_scenario_models(scenario, source=str(args.scenario))
    return scenario


def _load_demos(args, scenario: Scenario) -> Demonstrations | None:
    """The ``--demos`` file, checked against the scenario's robot and task; None if not
    given (then the scenario's generator must fit its task parameters)."""
    import numpy as np

    from tpdrake.config import check_generator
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
    return demos


def _check_sizes(scenario: Scenario, n_demos: int, trials: int) -> None:
    """Refuse settings that need more data than ``n_demos`` demonstrations and ``trials`` give."""
    from tpdrake.config import ScenarioError

    components = scenario.exploration.query_components
    if components > n_demos:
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


def _scenario_and_demos(args) -> tuple[Scenario, Demonstrations | None]:
    """The scenario, timed like the user's demonstrations when ``--demos`` is given."""
    from tpdrake.learner import scenario_timed_like

    scenario = _load(args)
    demos = _load_demos(args, scenario)
    return (scenario if demos is None else scenario_timed_like(scenario, demos)), demos


def _positive(name: str, value: int | None, minimum: int = 1) -> None:
    if value is not None and value < minimum:
        raise UsageError(f"{name} must be >= {minimum}, got {value}")


def cmd_demos(args) -> int:
    import numpy as np

    from tpdrake.config import check_generator
    from tpdrake.drake.teachers import make_demonstrations

    _positive("--count", args.count, 2)
    _positive("--seed", args.seed, 0)
    scenario = _load(args)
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

    _positive("--trials", args.trials, 0)
    _positive("--seed", args.seed, 0)
    scenario, demos = _scenario_and_demos(args)
    seed = scenario.seed if args.seed is None else args.seed
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    n_demos = scenario.demonstrations.count if demos is None else demos.n_demos
    _check_sizes(scenario, n_demos, trials)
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

    from tpdrake.learner import scenario_with_timing, spring_damper_for, start_position
    from tpdrake.numerics.task_model import TaskModel

    if not (math.isfinite(args.time_scale) and args.time_scale >= 1.0):
        raise UsageError(
            f"--time-scale must be a number >= 1 (it slows the trajectory down), "
            f"got {args.time_scale}"
        )
    if not args.save_trajectory and (args.time_scale != 1.0 or args.ignore_limits):
        raise UsageError("--time-scale and --ignore-limits apply to --save-trajectory; give it")
    scenario = _load(args)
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
    if warning is not None:
        print(f"tpdrake reproduce: {warning}", file=sys.stderr)
    # The demonstrations drawn in the recording, checked before anything is written.
    demos = _load_demos(args, scenario) if args.record else None
    trajectory = model.predict(params)
    saved: dict = {}
    if args.save_trajectory:
        times, q_d, v_d = trajectory.rollout(
            spring_damper_for(scenario),
            start_position(scenario, params),
            scenario.duration,
            scenario.plant.time_step,
            hold_after=scenario.duration,
        )
        saved = _save_checked_trajectory(args, scenario, times, q_d, v_d)
    if args.record:
        from tpdrake.drake.recording import record_reproductions

        if demos is None:
            demos = _demos_for_recording(scenario)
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


def _save_checked_trajectory(args, scenario: Scenario, times, q_d, v_d) -> dict:
    """Check the reference against the robot's limits, slowed down by ``--time-scale``;
    write it unless it exceeds them (then refuse, or warn with ``--ignore-limits``).

    Returns the ``saved_trajectory`` entry of ``reproduce``'s report.
    """
    from tpdrake.drake.export import JointTrajectory, LimitError, prepare_export
    from tpdrake.files import save_npz_atomic

    export = prepare_export(JointTrajectory(times, q_d, v_d), scenario, time_scale=args.time_scale)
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
    result = export.trajectory
    save_npz_atomic(args.save_trajectory, t=result.t, q_desired=result.q, v_desired=result.v)
    return {
        "saved_trajectory": {
            "path": str(args.save_trajectory),
            "time_scale": export.time_scale,
            "duration_s": float(result.t[-1] - result.t[0]),
            "peak_fraction_of_limits": export.peak_fraction,
            "limits_exceeded": [violation.describe() for violation in export.violations],
        }
    }


def _demos_for_recording(scenario: Scenario) -> Demonstrations:
    import numpy as np

    from tpdrake.drake.teachers import make_demonstrations

    return make_demonstrations(scenario, np.random.default_rng(scenario.seed))


def _campaign_arguments(args, scenario: Scenario, demos, pairs: int) -> dict:
    for name in ("runs", "tests", "jobs"):
        _positive(f"--{name}", getattr(args, name))
    _positive("--trials", args.trials, 0)
    _positive("--seed", args.seed, 0)
    runs = scenario.evaluation.runs if args.runs is None else args.runs
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    _check_sizes(
        scenario, scenario.demonstrations.count if demos is None else demos.n_demos, trials
    )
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


def _mm(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:.1f} mm"


def cmd_evaluate(args) -> int:
    from tpdrake.campaign.campaign import run_campaign
    from tpdrake.campaign.summaries import STEPS

    scenario, demos = _scenario_and_demos(args)
    results = run_campaign(
        scenario,
        args.output,
        record=not args.no_record,
        **_campaign_arguments(args, scenario, demos, 1),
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
        )
    curve = results["learning_curve_summary"]["task_model"]
    points = ", ".join(
        f"{n}: {_mm(stats['median_m'])}"
        for n, stats in zip(results["learning_curve"]["trials"], curve, strict=True)
    )
    print(f"  learning curve, step-3 median after N trials: {points}")
    if results["test_region"] == "extended":
        for side in ("inside", "outside"):
            stats = results[f"summary_{side}"]["task_model"]
            print(
                f"  step 3 {side} the demonstrated region: median "
                f"{_mm(stats['median_m'] if stats else None)}"
            )
        print(
            f"  {results['queries_inside']} of {results['runs'] * results['tests']} test queries "
            f"inside; {results['test_candidates_dropped']} unreachable candidates dropped"
        )
    if scenario.task_model.n_components == "auto":
        print(f"  K* per run: {results['task_model_components']}")
    files = "results.json, errors.png, learning_curve.png" + (
        "" if args.no_record else ", paths.png, recording.html"
    )
    print(f"results in {args.output}: {files}")
    return 0


def cmd_compare(args) -> int:
    from tpdrake.campaign.comparison import run_comparison

    names = [name.strip() for name in args.strategies.split(",")]
    scenario, demos = _scenario_and_demos(args)
    comparison = run_comparison(
        scenario,
        args.output,
        strategies=names,
        record=args.record,
        reference=args.reference,
        **_campaign_arguments(args, scenario, demos, len(names)),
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

    scenario = _load(args)
    write_text_atomic(args.output, render_svg(diagram_dot(scenario)))
    print(f"wrote {args.output}")
    return 0


def _set_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario field by its dotted path, e.g. exploration.n_trials=50 "
        "(repeatable; VALUE is YAML, checked like the scenario file)",
    )


def _strategy_option(parser: argparse.ArgumentParser, strategies: tuple[str, ...]) -> None:
    parser.add_argument(
        "--strategy",
        metavar="NAME",
        help=f"exploration strategy, one of {', '.join(strategies)} "
        "(= --set exploration.strategy=NAME; scenario default: demonstrated, the paper's)",
    )


def _campaign_options(parser: argparse.ArgumentParser, test_regions: tuple[str, ...]) -> None:
    """The options ``evaluate`` and ``compare`` share."""
    parser.add_argument("--runs", type=int, help="independent runs (scenario default)")
    parser.add_argument("--trials", type=int, help="exploration trials per run")
    parser.add_argument("--tests", type=int, help="test queries per run and step")
    parser.add_argument(
        "--jobs", type=int, help="worker processes (default: one per core); same results"
    )
    parser.add_argument("--demos", help="DEMOS.npz used by every run; default: generate")
    parser.add_argument("--seed", type=int, help="campaign seed (scenario default)")
    parser.add_argument(
        "--scheduler", help="address of a Dask distributed scheduler to send the runs to"
    )
    parser.add_argument(
        "--checkpoints",
        metavar="N,N,...",
        help="trial counts of the learning curve, at most the trial count (= --set "
        "evaluation.checkpoints=[N, ...]; the final trial count is always added)",
    )
    parser.add_argument(
        "--test-region",
        choices=test_regions,
        help="where test queries come from (= --set evaluation.test_region=...): the "
        "demonstrated distribution, or the demonstrated region grown by "
        "evaluation.extension, reachable targets only",
    )
    _set_option(parser)


def build_parser() -> argparse.ArgumentParser:
    """The ``tpdrake`` parser; it imports only the light modules its help text names."""
    from tpdrake.campaign.summaries import REFERENCE_STRATEGY
    from tpdrake.config import TEST_REGIONS
    from tpdrake.numerics.exploration import STRATEGY_NAMES
    from tpdrake.resources import builtin_scenarios

    parser = argparse.ArgumentParser(
        prog="tpdrake",
        description="Learn a task-parameterized movement from demonstrations and "
        "self-guided exploration in a Drake simulation (Bruno, Calinon & Caldwell 2014).",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    scenario_help = (
        f"built-in scenario name ({', '.join(builtin_scenarios())}) or a path to a scenario YAML"
    )

    demos = commands.add_parser("demos", help="generate demonstrations")
    demos.add_argument("scenario", help=scenario_help)
    demos.add_argument("--count", type=int, help="number of demonstrations (scenario default)")
    demos.add_argument("--seed", type=int, help="random seed (scenario default)")
    demos.add_argument("-o", "--output", required=True, help="DEMOS.npz to write")
    demos.set_defaults(func=cmd_demos)

    learn = commands.add_parser("learn", help="run the three steps, save the task model")
    learn.add_argument("scenario", help=scenario_help)
    learn.add_argument("--demos", help="DEMOS.npz (t, positions, task_params); default: generate")
    learn.add_argument("--trials", type=int, help="exploration trials (scenario default)")
    learn.add_argument("--seed", type=int, help="random seed (scenario default)")
    _strategy_option(learn, STRATEGY_NAMES)
    _set_option(learn)
    learn.add_argument("-o", "--output", required=True, help="MODEL.npz to write")
    learn.set_defaults(func=cmd_learn)

    reproduce = commands.add_parser("reproduce", help="reproduce a model for task parameters")
    reproduce.add_argument("scenario", help=scenario_help)
    reproduce.add_argument("--model", required=True, help="MODEL.npz from `tpdrake learn`")
    reproduce.add_argument(
        "--params", required=True, nargs="+", type=float, metavar="V", help="task parameters"
    )
    reproduce.add_argument("--record", help="write a Meshcat recording to this HTML file")
    reproduce.add_argument("--demos", help="demonstrations drawn in grey in the recording")
    reproduce.add_argument(
        "--save-trajectory",
        help="write the desired joint trajectory (t, q_desired, v_desired) to this .npz, "
        "refused when it exceeds the robot's position, velocity, effort (URDF) or "
        "acceleration (plant.acceleration_limits) limits",
    )
    reproduce.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="slow the saved trajectory down S >= 1 times (velocities / S, accelerations "
        "/ S^2), resampled at the plant's period",
    )
    reproduce.add_argument(
        "--ignore-limits",
        action="store_true",
        help="write the saved trajectory even when it exceeds the robot's limits (a warning)",
    )
    _set_option(reproduce)
    reproduce.set_defaults(func=cmd_reproduce)

    evaluate = commands.add_parser("evaluate", help="the paper's campaign: errors per step")
    evaluate.add_argument("scenario", help=scenario_help)
    _campaign_options(evaluate, TEST_REGIONS)
    _strategy_option(evaluate, STRATEGY_NAMES)
    evaluate.add_argument("--no-record", action="store_true", help="skip recording.html")
    evaluate.add_argument("-o", "--output", required=True, help="output folder DIR")
    evaluate.set_defaults(func=cmd_evaluate)

    compare = commands.add_parser(
        "compare", help="exploration strategies side by side on the same (paired) runs"
    )
    compare.add_argument("scenario", help=scenario_help)
    compare.add_argument(
        "--strategies",
        required=True,
        help=f"comma-separated strategy names (of {', '.join(STRATEGY_NAMES)}); "
        f"{REFERENCE_STRATEGY!r} is the paper's, the reference of summary.md",
    )
    _campaign_options(compare, TEST_REGIONS)
    recording = compare.add_mutually_exclusive_group()
    recording.add_argument(
        "--record", action="store_true", help="write each strategy's recording.html and paths.png"
    )
    recording.add_argument(
        "--no-record", action="store_true", help="skip the recordings (the default for compare)"
    )
    compare.add_argument(
        "--reference",
        metavar="DIR",
        help="a finished campaign (folder or results.json) run with the same --seed, --runs "
        "and --tests, e.g. the paper's settings: the reference of summary.md instead of the "
        "comparison's own 'demonstrated'",
    )
    compare.add_argument("-o", "--output", required=True, help="output folder DIR")
    compare.set_defaults(func=cmd_compare)

    diagram = commands.add_parser("diagram", help="render the trial diagram as SVG")
    diagram.add_argument("scenario", help=scenario_help)
    diagram.add_argument("-o", "--output", required=True, help="OUT.svg to write")
    diagram.set_defaults(func=cmd_diagram)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tpdrake`` console script.

    Exit status 0 on success; 2 for the project's user errors
    (:class:`tpdrake.errors.UserError`: one line ``tpdrake CMD: error: ...``
    on stderr, no traceback); 1 for any other exception, which is a bug in
    tpdrake: its full traceback on stderr, then one ``internal error`` line;
    130 when interrupted.
    """
    args = build_parser().parse_args(argv)
    try:
        _check_output_paths(args)
        return args.func(args)
    except UserError as error:
        message = " ".join(str(error).split())
        print(f"tpdrake {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tpdrake: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        # Not the user's input: a bug. The traceback goes to stderr (not to a log file):
        # it reaches the terminal, CI logs and Dask worker logs alike, and nothing is
        # left behind to clean up. The last line says what it is and what to do.
        import traceback

        traceback.print_exc(file=sys.stderr)
        summary = " ".join(f"{type(error).__name__}: {error}".split())
        print(
            f"tpdrake {args.command}: internal error (a bug in tpdrake, not in your input): "
            f"{summary}; please report it with the traceback above",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
