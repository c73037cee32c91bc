"""Step-3 settings compared on the same explored datasets (paired by construction).

Each run is the campaign's own run (:func:`tpdrake.campaign.run.execute_run`,
the seeds, demonstrations, exploration and test queries of ``tpdrake evaluate``
with the same scenario, ``--set`` and ``--seed``); then, on the dataset that
run gathered, the task model is fitted again for every ``--variant`` (task-model
fields only: the exploration, hence the dataset, does not depend on them) and
scored on the run's test queries in Drake. A variant costs its fits and 10
reproductions per run instead of a whole campaign, and every variant sees the
same datasets, so the differences between them are the task model's alone.
``campaign`` is the run's own step 3 (the scenario's task-model settings).

Usage::

    python scripts/sweep_task_model.py wam --set exploration.demonstration_outcomes=measured \\
        --variant linear2=task_model.n_components=2 \\
        --variant quadratic2=task_model.input_features=quadratic \\
        --runs 30 --jobs 2 -o sweep.json

A variant is ``NAME=KEY=VALUE[;KEY=VALUE...]`` with ``task_model.*`` keys, parsed
and checked like ``--set``. The output (written atomically) holds, per variant,
the per-run mean errors [m] and their median and quartiles; a Markdown table
is printed.
"""

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from tpdrake.campaign.folder import write_json_atomic
from tpdrake.campaign.run import RunSpec, execute_run, executor_for, score_predictor
from tpdrake.config import Scenario, apply_overrides, load_scenario
from tpdrake.errors import UserError
from tpdrake.learner import fit_task_model_for


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``NAME=KEY=VALUE;KEY=VALUE`` -> (NAME, [KEY=VALUE, ...]); task_model keys only."""
    name, sep, rest = text.partition("=")
    if not sep or not name or not rest:
        raise UserError(f"--variant {text!r}: give NAME=KEY=VALUE[;KEY=VALUE...]")
    overrides = [each.strip() for each in rest.split(";") if each.strip()]
    for each in overrides:
        if not each.startswith("task_model."):
            raise UserError(
                f"--variant {name}: {each.partition('=')[0]!r} is not a task_model field; "
                "a variant refits step 3 only (use --set for the rest)"
            )
    return name, overrides


def fit_variant(scenario: Scenario, output: dict, rng: np.random.Generator):
    """Step 3 with ``scenario``'s task-model settings on the run's dataset."""
    model = output["model"]
    return fit_task_model_for(
        scenario,
        output["dataset"],
        model.n_traj,
        model.trajectory_priors,
        model.reconstruction_covar,
        rng,
    )


def sweep_run(job: tuple) -> dict:
    """One run: the campaign's run, then every variant's step 3 scored on its test queries."""
    spec, variants = job
    output = execute_run(spec)
    record = output["record"]
    queries = np.asarray(record["queries"])
    executor = executor_for(spec.scenario)
    errors = {"campaign": float(np.mean(record["errors_m"]["task_model"]))}
    components = {"campaign": int(record["task_model_components"])}
    for index, (name, scenario) in enumerate(variants):
        # Its own stream per run and variant: adding a variant changes no other's numbers.
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, spec.run_index, 7, index]))
        model = fit_variant(scenario, output, rng)
        errors[name] = float(np.mean(score_predictor(executor, model, queries)[0]))
        components[name] = int(model.mixture.n_components)
    return {"run": spec.run_index, "errors_m": errors, "components": components}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME=KEY=VALUE")
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--trials", type=int, default=None)
    parser.add_argument("--tests", type=int, default=None)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("-o", "--output", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        scenario = apply_overrides(load_scenario(args.scenario), args.set)
        if args.seed is not None:
            scenario = scenario.replace(seed=args.seed)
        parsed = [parse_variant(text) for text in args.variant]
        variants = []
        for name, overrides in parsed:
            if name == "campaign" or name in dict(variants):
                raise UserError(f"--variant {name}: the name is taken; use another")
            variants.append((name, apply_overrides(scenario, overrides)))
        runs = scenario.evaluation.runs if args.runs is None else args.runs
        trials = scenario.exploration.n_trials if args.trials is None else args.trials
        tests = scenario.evaluation.tests if args.tests is None else args.tests
        if runs < 1 or tests < 1 or trials < 0 or args.jobs < 1:
            raise UserError("need --runs >= 1, --tests >= 1, --trials >= 0 and --jobs >= 1")
        if args.output.is_dir():
            raise UserError(f"-o {args.output}: is a folder; give a .json file")
    except UserError as error:
        print(f"sweep_task_model: {error}", file=sys.stderr)
        return 2
    jobs = [
        (RunSpec(scenario, index, scenario.seed, trials, tests, recorded=0), variants)
        for index in range(runs)
    ]
    if args.jobs == 1:
        results = [sweep_run(job) for job in jobs]
    else:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(sweep_run, jobs))
    names = ["campaign", *(name for name, _ in variants)]
    summary = {}
    campaign = np.array([each["errors_m"]["campaign"] for each in results])
    for name in names:
        values = np.array([each["errors_m"][name] for each in results])
        summary[name] = {
            "median_m": float(np.median(values)),
            "q1_m": float(np.percentile(values, 25)),
            "q3_m": float(np.percentile(values, 75)),
            "runs_better_than_campaign": int(np.sum(values < campaign)),
            "components": sorted({each["components"][name] for each in results}),
        }
    write_json_atomic(
        args.output,
        {
            "scenario": scenario.name,
            "seed": scenario.seed,
            "overrides": list(args.set),
            "variants": dict(parsed),
            "runs": runs,
            "trials": trials,
            "tests": tests,
            "summary": summary,
            "per_run": results,
        },
    )
    print("| variant | step-3 median [mm] | q1-q3 [mm] | runs better than campaign | K* |")
    print("|---|---:|---:|---:|---|")
    for name in names:
        s = summary[name]
        components = ", ".join(map(str, s["components"]))
        print(
            f"| {name} | {s['median_m'] * 1e3:.2f} | {s['q1_m'] * 1e3:.2f}-{s['q3_m'] * 1e3:.2f} "
            f"| {s['runs_better_than_campaign']} of {runs} | {components} |"
        )
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
