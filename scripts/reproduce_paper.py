"""Reproduce section III of the paper: both campaigns at full size, and a summary table.

Runs the reaching (III-A) and WAM (III-B) campaigns with the paper's settings
(the built-in ``reaching-paper`` and ``wam-paper`` scenarios, 30 runs each)
and writes, under ``--out`` (default ``results/paper/``): ``reaching/`` and
``wam/`` (each a campaign folder: results.json, errors.png, paths.png,
recording.html, runs/) and ``summary.md``, a markdown table of the median and
quartiles of the error per step, obstacle contacts and wall time.
Campaign folders resume: re-running after an interruption finishes the runs
that are missing.
"""

import argparse
import os
import platform
import time
from pathlib import Path

from tpdrake.campaign.campaign import run_campaign
from tpdrake.campaign.summaries import STEPS, step_title
from tpdrake.config import load_scenario
from tpdrake.files import write_text_atomic


def markdown_table(all_results: dict[str, dict]) -> str:
    """The summary table: one row per scenario and step, errors in mm."""
    lines = [
        "| scenario | step | median [mm] | q1 [mm] | q3 [mm] | max [mm] | test contacts |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for name, results in all_results.items():
        for step in STEPS:
            stats = results["summary"][step]
            lines.append(
                f"| {name} | {step_title(step)} | {stats['median_m'] * 1000:.1f} | "
                f"{stats['q1_m'] * 1000:.1f} | {stats['q3_m'] * 1000:.1f} | "
                f"{stats['max_m'] * 1000:.1f} | {results['test_contacts'][step]} |"
            )
    lines.append("")
    lines.append(
        "| scenario | runs | trials | tests | exploration contacts (discarded) | wall time [s] |"
    )
    lines.append("|---|---:|---:|---:|---:|---:|")
    for name, results in all_results.items():
        lines.append(
            f"| {name} | {results['runs']} | {results['trials']} | {results['tests']} | "
            f"{results['exploration_contacts']} of {results['exploration_trials']} "
            f"({results['exploration_discarded']}) | {results['wall_time_s']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def run(
    *,
    out: Path,
    scenarios: list[str],
    jobs: int,
    runs: int | None = None,
    trials: int | None = None,
    tests: int | None = None,
    seed: int | None = None,
) -> dict[str, dict]:
    """Run the campaigns and write ``out/summary.md``; returns each results.json."""
    all_results = {}
    started = time.perf_counter()
    for name in scenarios:
        scenario = load_scenario(f"{name}-paper")
        all_results[name] = run_campaign(
            scenario,
            out / name,
            runs=scenario.evaluation.runs if runs is None else runs,
            trials=scenario.exploration.n_trials if trials is None else trials,
            tests=scenario.evaluation.tests if tests is None else tests,
            seed=scenario.seed if seed is None else seed,
            jobs=jobs,
        )
    total = time.perf_counter() - started
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    text = (
        "# Reproduction of Bruno, Calinon & Caldwell (2014), section III\n\n"
        f"Machine: {machine}; `--jobs {jobs}`; total wall time {total:.0f} s "
        "(a resumed campaign counts only the runs it ran).\n\n"
        "Error = distance between desired and achieved final tip position, mean over the "
        "test queries of a run; statistics over runs.\n\n" + markdown_table(all_results)
    )
    write_text_atomic(out / "summary.md", text)
    print(text)
    return all_results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/paper"), help="output folder")
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=["reaching", "wam"],
        help="tasks whose NAME-paper scenario runs",
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--runs", type=int, help="override the scenario's run count")
    parser.add_argument("--trials", type=int, help="override the exploration trial count")
    parser.add_argument("--tests", type=int, help="override the test query count")
    parser.add_argument("--seed", type=int, help="override the scenario seed")
    args = parser.parse_args()
    run(
        out=args.out,
        scenarios=args.scenarios,
        jobs=args.jobs,
        runs=args.runs,
        trials=args.trials,
        tests=args.tests,
        seed=args.seed,
    )


if __name__ == "__main__":
    main()
