"""The ``tpdrake`` argument parser; building it imports only the light modules its help names."""

from __future__ import annotations

import argparse

from tpdrake.cli.commands import (
    cmd_compare,
    cmd_demos,
    cmd_diagram,
    cmd_evaluate,
    cmd_init,
    cmd_learn,
)
from tpdrake.cli.reproduce import cmd_reproduce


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
        help="write the trial's desired joint trajectory (t, q_desired, v_desired, and when "
        "the motion ends and the hold begins) to this .npz, from rest to rest; refused when "
        "it exceeds the robot's position, velocity, effort (URDF) or acceleration "
        "(plant.acceleration_limits) limits, or still moves at the end of simulation.settle",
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
    reproduce.add_argument(
        "--target-schedule",
        nargs="+",
        metavar="T:V,V,V",
        help="change the task parameters during the trial: T:V,V,... jumps to V,V,... T seconds "
        "after its start, T0..T1:V,V,... moves to them at constant velocity from T0 to T1 "
        "(--params hold from 0 s); reaching tasks only",
    )
    reproduce.add_argument(
        "--push",
        metavar="LINK:FX,FY,FZ:START:DURATION",
        help="push the robot's link LINK with the force FX,FY,FZ [N, world frame] from START "
        "for DURATION [s, from the trial's start]",
    )
    reproduce.add_argument(
        "--start-offset",
        nargs="+",
        type=float,
        metavar="Q",
        help="start the robot (and the spring-damper) this far from the start posture, one "
        "value per joint [rad or m]",
    )
    _set_option(reproduce)
    reproduce.set_defaults(func=cmd_reproduce)

    evaluate = commands.add_parser("evaluate", help="the paper's campaign: errors per step")
    evaluate.add_argument("scenario", help=scenario_help)
    _campaign_options(evaluate, TEST_REGIONS)
    _strategy_option(evaluate, STRATEGY_NAMES)
    evaluate.add_argument("--no-record", action="store_true", help="skip recording.html")
    evaluate.add_argument(
        "--robustness",
        action="store_true",
        help="also reproduce each run's step-3 model under the scenario's robustness cases "
        "(target jump, push, start offset; section robustness) against paired references: "
        "results.json's robustness object and robustness.png",
    )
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
    _set_option(diagram)
    diagram.add_argument("-o", "--output", required=True, help="OUT.svg to write")
    diagram.set_defaults(func=cmd_diagram)

    init = commands.add_parser(
        "init", help="write a scenario for your arm from its robot model (URDF or SDFormat)"
    )
    init.add_argument("model", help="the robot's URDF or SDFormat file, or a package:// URL")
    init.add_argument(
        "--tip", required=True, metavar="FRAME", help="the frame whose origin is the tip"
    )
    init.add_argument(
        "--package",
        action="append",
        metavar="NAME=DIR",
        help="folder of a package the model names in package:// URLs (repeatable; written "
        "relative to the scenario's folder; ROS_PACKAGE_PATH is read too)",
    )
    init.add_argument(
        "--start-posture",
        nargs="+",
        type=float,
        metavar="Q",
        help="the posture every trial and demonstration starts from, one value per joint "
        "[rad or m] (default: the middle of the joint limits)",
    )
    init.add_argument(
        "--bandwidth",
        type=float,
        metavar="W",
        help="natural frequency of the joints' critically damped PD loops [rad/s] (default "
        "50; lowered until the explicit loop at the time step is stable)",
    )
    init.add_argument(
        "--time-step", type=float, metavar="H", help="plant and controller period [s] (0.002)"
    )
    init.add_argument("--name", help="the scenario's name (default: the output file's stem)")
    _set_option(init)
    init.add_argument("-o", "--output", required=True, help="SCENARIO.yaml to write")
    init.set_defaults(func=cmd_init)
    return parser
