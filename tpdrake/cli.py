"""The ``tpdrake`` command line.

Subcommands::

    tpdrake demos     SCENARIO [--count N] [--seed S] -o DEMOS.npz
    tpdrake learn     SCENARIO [--demos DEMOS.npz] [--trials N] [--seed S] -o MODEL.npz
    tpdrake reproduce SCENARIO --model MODEL.npz --params V [V ...] [--record OUT.html]
                      [--save-trajectory OUT.npz]
    tpdrake evaluate  SCENARIO [--runs R] [--trials N] [--tests T] [--jobs J]
                      [--demos DEMOS.npz] [--seed S] [--scheduler ADDRESS] -o DIR
    tpdrake diagram   SCENARIO -o OUT.svg

SCENARIO is a built-in name (``reaching``, ``wam``, ``push``) or a path to a YAML file.
Exit status: 0 on success, 2 with a one-line message for bad input (no
traceback), and nothing is written to ``-o`` then.
"""

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from tpdrake.demonstrations import DemonstrationError, Demonstrations
from tpdrake.scenario import Scenario, ScenarioError, load_scenario
from tpdrake.task_model import ModelFileError

USER_ERRORS = (ScenarioError, DemonstrationError, ModelFileError)


class UsageError(ValueError):
    """Bad command-line input."""


def _load(args) -> Scenario:
    return load_scenario(args.scenario)


def _load_demos(args, scenario: Scenario) -> Demonstrations | None:
    if not getattr(args, "demos", None):
        return None
    demos = Demonstrations.load(args.demos)
    demos.check_fits(scenario.n_dof, scenario.n_task_params, source=str(args.demos))
    return demos


def _scenario_and_demos(args) -> tuple[Scenario, Demonstrations | None]:
    """The scenario, timed like the user's demonstrations when ``--demos`` is given."""
    from tpdrake.learner import timed_like

    scenario = _load(args)
    demos = _load_demos(args, scenario)
    return (scenario if demos is None else timed_like(scenario, demos)), demos


def _positive(name: str, value: int | None, minimum: int = 1) -> None:
    if value is not None and value < minimum:
        raise UsageError(f"{name} must be >= {minimum}, got {value}")


def cmd_demos(args) -> int:
    from tpdrake.evaluation import make_demonstrations

    scenario = _load(args)
    _positive("--count", args.count, 2)
    seed = scenario.seed if args.seed is None else args.seed
    demos = make_demonstrations(scenario, np.random.default_rng(seed), args.count)
    demos.save(args.output)
    print(
        f"wrote {demos.n_demos} demonstrations ({demos.n_samples} samples, "
        f"{demos.n_dof} DOF, {demos.n_task_params} task parameters) to {args.output}"
    )
    return 0


def cmd_learn(args) -> int:
    from tpdrake.evaluation import contact_filter, make_demonstrations
    from tpdrake.learner import learn
    from tpdrake.simulation import DrakeExecutor

    _positive("--trials", args.trials, 0)
    scenario, demos = _scenario_and_demos(args)
    seed = scenario.seed if args.seed is None else args.seed
    demo_seed, learn_seed = np.random.SeedSequence(seed).spawn(2)
    if demos is None:
        demos = make_demonstrations(scenario, np.random.default_rng(demo_seed))
    executor = DrakeExecutor(scenario)
    trials = scenario.exploration.n_trials if args.trials is None else args.trials

    def report(index, trial):
        failure = executor.last_result.diagnostics.failure
        note = "" if trial.accepted else f" ({failure}: discarded)"
        print(f"trial {index + 1}/{trials}: final-point error {trial.error * 1000:.1f} mm{note}")

    result = learn(
        demos,
        scenario,
        executor,
        np.random.default_rng(learn_seed),
        n_trials=trials,
        on_trial=report,
        accept_trial=contact_filter(scenario, executor),
    )
    result.step3.save(args.output)
    errors = [trial.error for trial in result.trials]
    summary = f"median exploration error {np.median(errors) * 1000:.1f} mm; " if errors else ""
    print(
        f"{summary}task model with {result.step3.mixture.n_components} components over "
        f"{result.dataset.shape[0]} task vectors written to {args.output}"
    )
    return 0


def cmd_reproduce(args) -> int:
    from tpdrake.learner import final_point_error, spring_damper_of, start_position, timed
    from tpdrake.task_model import TaskModel

    scenario = _load(args)
    model = TaskModel.load(
        args.model,
        scenario=scenario.name,
        n_dof=scenario.n_dof,
        n_params=scenario.n_task_params,
    )
    # The motion lasts as long as the demonstrations the model was learnt from.
    scenario = timed(scenario, model.motion_samples, model.motion_dt)
    params = np.asarray(args.params, dtype=float)
    if params.size != scenario.n_task_params:
        raise UsageError(
            f"--params needs {scenario.n_task_params} values for scenario {scenario.name!r}, "
            f"got {params.size}"
        )
    if not np.all(np.isfinite(params)):
        raise UsageError("--params must be finite numbers")
    trajectory = model.predict(params)
    if args.save_trajectory:
        from tpdrake.files import save_npz_atomic

        dt = scenario.plant.time_step
        times, q_d, v_d = trajectory.rollout(
            spring_damper_of(scenario),
            start_position(scenario, params),
            scenario.duration,
            dt,
            hold_after=scenario.duration,
        )
        save_npz_atomic(args.save_trajectory, t=times, q_desired=q_d, v_desired=v_d)
    if args.record:
        from tpdrake.evaluation import record_reproductions

        demos = _load_demos(args, scenario)
        if demos is None:
            demos = _demos_for_recording(scenario)
        (trial,) = record_reproductions(
            scenario, model, demos, params[None, :], html_path=Path(args.record)
        )
    else:
        from tpdrake.simulation import DrakeExecutor

        trial = DrakeExecutor(scenario).run(trajectory, params)
    error = final_point_error(params, trial.measured, scenario.n_goal_params)
    print(
        json.dumps(
            {
                "measured_task_params": trial.measured.tolist(),
                "final_point_error_m": error,
                "final_joint_positions": trial.joint_positions[-1].tolist(),
                **trial.diagnostics.as_dict(),
            }
        )
    )
    return 0


def _demos_for_recording(scenario: Scenario) -> Demonstrations:
    from tpdrake.evaluation import make_demonstrations

    return make_demonstrations(scenario, np.random.default_rng(scenario.seed))


def cmd_evaluate(args) -> int:
    from tpdrake.evaluation import STEPS, run_campaign

    for name in ("runs", "tests", "jobs"):
        _positive(f"--{name}", getattr(args, name))
    _positive("--trials", args.trials, 0)
    scenario, demos = _scenario_and_demos(args)
    runs = scenario.evaluation.runs if args.runs is None else args.runs
    results = run_campaign(
        scenario,
        args.output,
        runs=runs,
        trials=scenario.exploration.n_trials if args.trials is None else args.trials,
        tests=scenario.evaluation.tests if args.tests is None else args.tests,
        seed=scenario.seed if args.seed is None else args.seed,
        jobs=args.jobs or min(os.cpu_count() or 1, runs),
        demos=demos,
        scheduler=args.scheduler,
        record=not args.no_record,
    )
    print(f"{results['scenario']}: {results['runs']} runs in {results['wall_time_s']:.1f} s")
    for step, name in enumerate(STEPS, start=1):
        stats = results["summary"][name]
        print(
            f"  step {step} ({name}): median {stats['median_m'] * 1000:.1f} mm "
            f"[{stats['q1_m'] * 1000:.1f}, {stats['q3_m'] * 1000:.1f}], "
            f"{results['test_contacts'][name]} obstacle contacts"
        )
    files = "results.json, errors.png" + ("" if args.no_record else ", paths.png, recording.html")
    print(f"results in {args.output}: {files}")
    return 0


def cmd_diagram(args) -> int:
    from tpdrake.diagrams import diagram_dot, render_svg
    from tpdrake.files import write_text_atomic

    scenario = _load(args)
    write_text_atomic(args.output, render_svg(diagram_dot(scenario)))
    print(f"wrote {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tpdrake",
        description="Learn a task-parameterized movement from demonstrations and "
        "self-guided exploration in a Drake simulation (Bruno, Calinon & Caldwell 2014).",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    scenario_help = "built-in scenario name (reaching, wam, push) or a path to a scenario YAML"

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
        help="write the desired joint trajectory (t, q_desired, v_desired) to this .npz",
    )
    reproduce.set_defaults(func=cmd_reproduce)

    evaluate = commands.add_parser("evaluate", help="the paper's campaign: errors per step")
    evaluate.add_argument("scenario", help=scenario_help)
    evaluate.add_argument("--runs", type=int, help="independent runs (scenario default)")
    evaluate.add_argument("--trials", type=int, help="exploration trials per run")
    evaluate.add_argument("--tests", type=int, help="test queries per run and step")
    evaluate.add_argument(
        "--jobs", type=int, help="worker processes (default: one per core); same results"
    )
    evaluate.add_argument("--demos", help="DEMOS.npz used by every run; default: generate")
    evaluate.add_argument("--seed", type=int, help="campaign seed (scenario default)")
    evaluate.add_argument(
        "--scheduler", help="address of a Dask distributed scheduler to send the runs to"
    )
    evaluate.add_argument("--no-record", action="store_true", help="skip recording.html")
    evaluate.add_argument("-o", "--output", required=True, help="output folder DIR")
    evaluate.set_defaults(func=cmd_evaluate)

    diagram = commands.add_parser("diagram", help="render the trial diagram as SVG")
    diagram.add_argument("scenario", help=scenario_help)
    diagram.add_argument("-o", "--output", required=True, help="OUT.svg to write")
    diagram.set_defaults(func=cmd_diagram)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tpdrake`` console script."""
    from tpdrake.evaluation import CampaignError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (*USER_ERRORS, CampaignError, UsageError, ValueError) as error:
        message = " ".join(str(error).split())
        print(f"tpdrake {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tpdrake: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
