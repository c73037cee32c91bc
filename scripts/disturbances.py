"""Pushes mid-reach and other starts: reproductions of learned models disturbed in Drake.

Per run (the campaign's own run: :func:`tpdrake.campaign.run.execute_run`,
seed ``--seed``), the run's step-3 model reproduces each of the run's first
``--queries`` test queries three times in the same diagram:

- *undisturbed*: today's trial;
- *pushed*: a force pulse (``--push-force`` [N] along ``--push-direction`` in
  the world, at the origin of ``--push-link``, for ``--push-duration`` s from
  ``--push-at`` of the motion's duration);
- *offset start*: the robot and the spring-damper start at rest at the start
  posture plus ``--offset`` on every joint, each with a random sign (a stream
  of its own per run and query: ``SeedSequence([seed, run, query, 1])``).

The spring-damper runs open loop: it does not see the pushed robot. Per case,
the final-point errors of the three trials, the contacts, and for the push the
tip's peak deviation from the undisturbed path [m] and the recovery time [s]:
from the push's start until the deviation stays below ``--recovered`` [m] to
the trial's end (None when it never does). The summary holds every case and
the median (q1-q3) over the cases; a table is printed.

Usage::

    python scripts/disturbances.py wam --runs 10 --queries 3 \\
        -o results/disturbances/summary.json
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from tpdrake.campaign.folder import write_json_atomic
from tpdrake.campaign.run import RunSpec, execute_run
from tpdrake.config import Scenario, load_scenario
from tpdrake.drake.disturbances import Push
from tpdrake.drake.simulation import DrakeExecutor, TrialResult


def quartiles(values) -> dict:
    """Median and quartiles of the finite ``values`` (None when there are none)."""
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if values.size == 0:
        return {"median": None, "q1": None, "q3": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def recovery_time(
    times: np.ndarray, deviation: np.ndarray, start: float, bound: float
) -> float | None:
    """Time from ``start`` until ``deviation`` stays below ``bound`` to the end (None: never)."""
    above = np.flatnonzero(deviation >= bound)
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == times.size - 1:
        return None
    return max(0.0, float(times[last + 1] - start))


def offset_signs(seed: int, run: int, query: int, n_dof: int) -> np.ndarray:
    """The random signs (+1 or -1, n_dof) of one case's start offset."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, run, query, 1]))
    return rng.choice([-1.0, 1.0], size=n_dof)


def measure_case(
    scenario: Scenario,
    executor: DrakeExecutor,
    model,
    query: np.ndarray,
    push: Push,
    offset: np.ndarray,
    recovered: float,
) -> dict:
    """The three trials of one case and what they measure."""
    layout = scenario.layout

    def error(result: TrialResult) -> float:
        return float(layout.final_point_error(query, result.measured))

    trajectory = model.predict(query)
    reference = executor.run(trajectory, query)
    pushed = executor.run(trajectory, query, push=push)
    started = executor.run(trajectory, query, start_offset=offset)
    deviation = np.linalg.norm(pushed.tip_positions - reference.tip_positions, axis=1)
    return {
        "query": query.tolist(),
        "reference_error_m": error(reference),
        "reference_contact": bool(reference.diagnostics.obstacle_contact),
        "push_error_m": error(pushed),
        "push_contact": bool(pushed.diagnostics.obstacle_contact),
        "peak_deviation_m": float(deviation.max()),
        "recovery_time_s": recovery_time(pushed.times, deviation, push.start, recovered),
        "start_offset_rad": offset.tolist(),
        "offset_error_m": error(started),
        "offset_contact": bool(started.diagnostics.obstacle_contact),
        "offset_start_tip_shift_m": float(
            np.linalg.norm(started.tip_positions[0] - reference.tip_positions[0])
        ),
    }


def summarize(cases: list[dict], min_deviation: float) -> dict:
    """Median (q1-q3) over the cases of every measured figure, and the counts."""

    def column(key: str) -> list:
        return [case[key] for case in cases]

    ratio = [c["push_error_m"] / c["reference_error_m"] for c in cases]
    offset_ratio = [c["offset_error_m"] / c["reference_error_m"] for c in cases]
    return {
        "cases": len(cases),
        "reference_error_m": quartiles(column("reference_error_m")),
        "push_error_m": quartiles(column("push_error_m")),
        "push_error_ratio": quartiles(ratio),
        "push_within_2x": int(sum(r <= 2.0 for r in ratio)),
        "push_error_change_m": quartiles(
            [c["push_error_m"] - c["reference_error_m"] for c in cases]
        ),
        "peak_deviation_m": quartiles(column("peak_deviation_m")),
        "pushed_at_least_m": min_deviation,
        "pushed_enough": int(sum(d >= min_deviation for d in column("peak_deviation_m"))),
        "recovery_time_s": quartiles(column("recovery_time_s")),
        "never_recovered": int(sum(t is None for t in column("recovery_time_s"))),
        "offset_error_m": quartiles(column("offset_error_m")),
        "offset_error_ratio": quartiles(offset_ratio),
        "offset_within_2x": int(sum(r <= 2.0 for r in offset_ratio)),
        "offset_error_change_m": quartiles(
            [c["offset_error_m"] - c["reference_error_m"] for c in cases]
        ),
        "offset_start_tip_shift_m": quartiles(column("offset_start_tip_shift_m")),
        "contacts": {
            "reference": int(sum(column("reference_contact"))),
            "push": int(sum(column("push_contact"))),
            "offset": int(sum(column("offset_contact"))),
        },
    }


def _figure(stats: dict, scale: float = 1000.0, unit: str = "mm") -> str:
    if stats["median"] is None:
        return "-"
    return (
        f"{scale * stats['median']:.2f} ({scale * stats['q1']:.2f}-{scale * stats['q3']:.2f}) "
        f"{unit}"
    )


def table(summary: dict) -> str:
    """The summary as a Markdown table."""
    rows = [
        ("undisturbed final error", _figure(summary["reference_error_m"])),
        ("pushed final error", _figure(summary["push_error_m"])),
        ("pushed / undisturbed", _figure(summary["push_error_ratio"], 1.0, "")),
        ("pushed - undisturbed", _figure(summary["push_error_change_m"], 1e6, "um")),
        ("peak deviation of the tip", _figure(summary["peak_deviation_m"])),
        ("recovery time", _figure(summary["recovery_time_s"], 1.0, "s")),
        ("offset-start final error", _figure(summary["offset_error_m"])),
        ("offset / nominal start", _figure(summary["offset_error_ratio"], 1.0, "")),
        ("offset - nominal start", _figure(summary["offset_error_change_m"], 1e6, "um")),
        ("tip shift of the offset start", _figure(summary["offset_start_tip_shift_m"])),
    ]
    lines = ["| figure | median (q1-q3) |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in rows]
    contacts = summary["contacts"]
    lines.append(
        f"\n{summary['cases']} cases; pushed >= {1000 * summary['pushed_at_least_m']:.0f} mm: "
        f"{summary['pushed_enough']}; never recovered: {summary['never_recovered']}; "
        f"push within 2x: {summary['push_within_2x']}; offset within 2x: "
        f"{summary['offset_within_2x']}; contacts undisturbed/push/offset: "
        f"{contacts['reference']}/{contacts['push']}/{contacts['offset']}"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> dict:
    """Learn per run, reproduce every case three times; the summary."""
    scenario = load_scenario(args.scenario)
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    direction = np.asarray(args.push_direction, dtype=float)
    direction = direction / np.linalg.norm(direction)
    push = Push(
        args.push_link,
        tuple(float(f) for f in args.push_force * direction),  # type: ignore[arg-type]
        args.push_at * scenario.duration,
        args.push_duration,
    )
    executor = DrakeExecutor(scenario, pushes=True)
    n_dof = executor.trial_diagram.plant.num_positions(executor.trial_diagram.robot)
    cases = []
    for index in range(args.runs):
        output = execute_run(RunSpec(scenario, index, args.seed, trials, args.queries))
        queries = np.asarray(output["record"]["queries"], dtype=float)
        for k, query in enumerate(queries):
            offset = args.offset * offset_signs(args.seed, index, k, n_dof)
            case = measure_case(
                scenario, executor, output["model"], query, push, offset, args.recovered
            )
            case.update(run=index, query_index=k)
            cases.append(case)
    return {
        "scenario": scenario.name,
        "seed": args.seed,
        "runs": args.runs,
        "trials": trials,
        "queries_per_run": args.queries,
        "push": {
            "link": push.link,
            "force_n": list(push.force),
            "start_s": push.start,
            "duration_s": push.duration,
        },
        "recovered_below_m": args.recovered,
        "start_offset": {"size": args.offset, "signs": "uniform +-1 per joint"},
        "coupling": "none: the spring-damper runs open loop ahead of a pushed arm",
        "summary": summarize(cases, args.min_deviation),
        "cases": cases,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="built-in scenario name or YAML path")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--trials", type=int, default=None, help="default: the scenario's")
    parser.add_argument("--queries", type=int, default=3, help="test queries per run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--push-link", default="wam_tool")
    parser.add_argument("--push-force", type=float, default=50.0, help="[N]")
    parser.add_argument("--push-direction", type=float, nargs=3, default=[0.0, 0.0, 1.0])
    parser.add_argument("--push-at", type=float, default=0.3, help="fraction of the motion")
    parser.add_argument("--push-duration", type=float, default=0.1, help="[s]")
    parser.add_argument("--offset", type=float, default=0.2, help="per joint [rad or m]")
    parser.add_argument("--recovered", type=float, default=0.01, help="deviation bound [m]")
    parser.add_argument("--min-deviation", type=float, default=0.05, help="[m]")
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args(argv)
    result = run(args)
    print(table(result["summary"]))
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.output, result)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
