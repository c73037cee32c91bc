"""Mean against mode retrieval (``task_model.retrieval``) on the same step-3 models and queries.

Per run (seed ``--seed``, default the scenario's, run indices ``0 .. --runs - 1``)
the run learns the scenario's step-3 model exactly as a campaign run does
(:func:`tpdrake.campaign.run.execute_run`: the same demonstrations, exploration
and fit for that seed and run). Two sets of goal queries are drawn from the
run's test stream, uniform in x and z over the planner's demonstrated target
ranges (``demonstrations.planner``):

- ``centre``: ``|y|`` in ``--centre`` (default 0-0.1 m), in front of the
  pillar, where both sides' components can share the responsibility;
- ``between``: ``|y|`` in ``--between`` (default 0.1-0.2 m), between the
  two demonstrated sides of the pillar, the sign of y drawn at random;
- ``demonstrated``: ``|y|`` in the demonstrated ``target_abs_y`` range.

Each query is reproduced in Drake twice, by the model's GMR mean and by its
mode (the most responsible component's conditional mean): obstacle contacts,
the nearest approach to an obstacle and the final error of each, with the
mode's component and its responsibility ``max_i h_i``. Per run and
query set the mean final error and the contact count of each retrieval;
over runs the median (q1-q3) of the per-run means, the total contacts and in
how many runs the mode's mean error is the smaller.

Usage::

    python scripts/retrieval_modes.py --runs 10 -o results/retrieval/summary.json

The output (written atomically) holds every query's outcome and the summary;
a Markdown table is printed.
"""

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from tpdrake.campaign.folder import write_json_atomic
from tpdrake.campaign.run import RunSpec, execute_run, executor_for, run_seeds
from tpdrake.config import apply_overrides, load_scenario
from tpdrake.numerics.model_file import RETRIEVALS

QUERY_SETS = ("centre", "between", "demonstrated")


def draw_queries(planner, abs_y: tuple[float, float], count: int, rng) -> np.ndarray:
    """``count`` goals (x, y, z): x, z uniform in the planner's ranges, ``|y|`` in ``abs_y``."""
    x = rng.uniform(*planner.target_x, size=count)
    y = rng.uniform(*abs_y, size=count) * rng.choice([-1.0, 1.0], size=count)
    z = rng.uniform(*planner.target_z, size=count)
    return np.column_stack([x, y, z])


def quartiles(values) -> dict:
    """Median and quartiles of per-run values."""
    q1, median, q3 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def measure_run(
    scenario, run_index: int, seed: int, trials: int, count: int, centre, between
) -> dict:
    """One run's step-3 model and both retrievals on both query sets."""
    learnt = execute_run(RunSpec(scenario, run_index, seed, trials, tests=1, recorded=0))
    model = learnt["model"]
    executor = executor_for(scenario)
    layout = scenario.layout
    planner = scenario.demonstrations.planner
    rng = np.random.default_rng(run_seeds(seed, run_index)[2])
    queries = {
        "centre": draw_queries(planner, centre, count, rng),
        "between": draw_queries(planner, between, count, rng),
        "demonstrated": draw_queries(planner, tuple(planner.target_abs_y), count, rng),
    }
    record: dict = {
        "run": run_index,
        "task_model_components": int(model.mixture.n_components),
        "task_model_input_features": model.input_features,
    }
    for name, points in queries.items():
        outcomes: dict = {"queries": points.tolist()}
        for retrieval in RETRIEVALS:
            predictor = dataclasses.replace(model, retrieval=retrieval)
            errors, contacts, distances = [], [], []
            for query in points:
                outcome = executor.execute(predictor.predict(query), query)
                errors.append(float(layout.final_point_error(query, outcome.measured)))
                contacts.append(bool(outcome.diagnostics.obstacle_contact))
                distances.append(float(outcome.diagnostics.min_obstacle_distance))
            outcomes[retrieval] = {
                "errors_m": errors,
                "contacts": contacts,
                "min_obstacle_distance_m": distances,
                "mean_error_m": float(np.mean(errors)),
                "contact_count": int(sum(contacts)),
            }
        conditionals = [model.mixture.condition(model.input_dims, x) for x in model.inputs(points)]
        outcomes["mode_components"] = [int(np.argmax(c.priors)) for c in conditionals]
        outcomes["max_responsibility"] = [float(c.priors.max()) for c in conditionals]
        record[name] = outcomes
    return record


def summarise(records: list[dict]) -> dict:
    """Per query set: per-run statistics of both retrievals and the paired comparison."""
    summary: dict = {}
    for name in QUERY_SETS:
        means = {r: [rec[name][r]["mean_error_m"] for rec in records] for r in RETRIEVALS}
        contacts = {r: [rec[name][r]["contact_count"] for rec in records] for r in RETRIEVALS}
        summary[name] = {
            **{
                retrieval: {
                    "mean_error_m": quartiles(means[retrieval]),
                    "contacts": int(sum(contacts[retrieval])),
                    "runs_with_contacts": int(sum(c > 0 for c in contacts[retrieval])),
                }
                for retrieval in RETRIEVALS
            },
            "queries": int(sum(len(rec[name]["queries"]) for rec in records)),
            # Queries whose conditional mixture is not one component's alone.
            "queries_shared_responsibility": int(
                sum(h < 0.99 for rec in records for h in rec[name]["max_responsibility"])
            ),
            # Paired: per run, the mode's mean error minus the mean's [m].
            "mode_minus_mean_error_m": quartiles(np.subtract(means["mode"], means["mean"])),
            "runs_mode_error_smaller": int(
                sum(b < a for a, b in zip(means["mean"], means["mode"], strict=True))
            ),
            "runs_mode_error_larger": int(
                sum(b > a for a, b in zip(means["mean"], means["mode"], strict=True))
            ),
            "runs_mode_fewer_contacts": int(
                sum(b < a for a, b in zip(contacts["mean"], contacts["mode"], strict=True))
            ),
            "runs_mode_more_contacts": int(
                sum(b > a for a, b in zip(contacts["mean"], contacts["mode"], strict=True))
            ),
        }
    return summary


def table(summary: dict) -> str:
    """A Markdown table of the summary (errors in mm)."""

    def mm(stats: dict) -> str:
        return f"{1e3 * stats['median']:.1f} ({1e3 * stats['q1']:.1f}-{1e3 * stats['q3']:.1f})"

    lines = [
        "| queries | retrieval | final error [mm], median (q1-q3) of run means | contacts "
        "| runs with contacts |",
        "|---|---|---|---|---|",
    ]
    for name in QUERY_SETS:
        for retrieval in RETRIEVALS:
            stats = summary[name][retrieval]
            lines.append(
                f"| {name} ({summary[name]['queries']}) | {retrieval} | "
                f"{mm(stats['mean_error_m'])} | {stats['contacts']} | "
                f"{stats['runs_with_contacts']} |"
            )
    for name in QUERY_SETS:
        stats = summary[name]
        lines.append(
            f"\n{name}: mode minus mean error {mm(stats['mode_minus_mean_error_m'])} mm; "
            f"mode's error smaller in {stats['runs_mode_error_smaller']} runs, larger in "
            f"{stats['runs_mode_error_larger']}; mode fewer contacts in "
            f"{stats['runs_mode_fewer_contacts']}, more in {stats['runs_mode_more_contacts']}; "
            f"{stats['queries_shared_responsibility']} queries with max h < 0.99"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="wam")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--trials", type=int, help="exploration trials (the scenario's)")
    parser.add_argument("--queries", type=int, default=10, help="per query set and run")
    parser.add_argument("--seed", type=int, help="the scenario's seed unless given")
    parser.add_argument(
        "--centre", type=float, nargs=2, default=(0.0, 0.1), metavar=("LOW", "HIGH")
    )
    parser.add_argument(
        "--between", type=float, nargs=2, default=(0.1, 0.2), metavar=("LOW", "HIGH")
    )
    parser.add_argument("-o", "--output", type=Path, default=Path("results/retrieval/summary.json"))
    args = parser.parse_args(argv)
    scenario = apply_overrides(load_scenario(args.scenario), args.set)
    if scenario.demonstrations.generator != "planner":
        parser.error("the query sets need a scenario whose demonstrations the planner makes")
    seed = scenario.seed if args.seed is None else args.seed
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    records = []
    for run_index in range(args.runs):
        records.append(
            measure_run(
                scenario,
                run_index,
                seed,
                trials,
                args.queries,
                tuple(args.centre),
                tuple(args.between),
            )
        )
        print(f"run {run_index} done", file=sys.stderr)
    summary = summarise(records)
    command = "python scripts/retrieval_modes.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    write_json_atomic(
        args.output,
        {
            "command": command.strip(),
            "scenario": scenario.name,
            "overrides": list(args.set),
            "seed": seed,
            "runs": args.runs,
            "trials": trials,
            "queries_per_set": args.queries,
            "centre_abs_y_m": list(args.centre),
            "between_abs_y_m": list(args.between),
            "summary": summary,
            "per_run": records,
        },
    )
    print(table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
