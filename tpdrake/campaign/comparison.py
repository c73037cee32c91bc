"""Paired comparison of exploration strategies: ``tpdrake compare``.

:func:`run_comparison` runs one campaign per strategy into ``DIR/<strategy>/``
with the same seeds, demonstrations and test queries (a paired comparison),
all (strategy, run) pairs in one pool, and writes ``comparison.json``,
``learning_curves.png`` and ``summary.md``; a finished campaign of other
settings, paired with these, can stand in as the reference.
"""

import json
import os
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from tpdrake.campaign.campaign import check_arguments
from tpdrake.campaign.folder import CampaignFolder, write_json_atomic
from tpdrake.campaign.plots import plot_learning_curves
from tpdrake.campaign.pools import connect_dask, execute_runs
from tpdrake.campaign.run import CampaignError
from tpdrake.campaign.summaries import check_paired_settings, compare_results, comparison_markdown
from tpdrake.config import Scenario, ScenarioError, validate_scenario
from tpdrake.files import write_text_atomic
from tpdrake.numerics.demonstrations import Demonstrations


def _with_strategy(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` exploring with strategy ``name``, checked like the YAML."""
    changed = scenario.replace(exploration=replace(scenario.exploration, strategy=name))
    validate_scenario(changed, source="--strategies")
    return changed


def _load_reference(path: Path) -> tuple[str, dict]:
    """``(label, results.json)`` of a reference campaign (its folder or the file)."""
    file = path / "results.json" if path.is_dir() else path
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignError(
            f"--reference {path}: no results.json there; give a finished campaign's folder"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CampaignError(f"--reference {path}: not a readable results.json ({error})") from None
    if not isinstance(data, dict) or "per_run" not in data or "summary" not in data:
        raise CampaignError(f"--reference {file}: not a campaign's results.json (no per_run)")
    # The learning curve's checkpoints do not change the final errors: left out.
    overrides = " ".join(
        each
        for each in data.get("overrides", [])
        if not str(each).startswith("evaluation.checkpoints=")
    )
    label = f"{data.get('strategy', '?')}{' ' + overrides if overrides else ''} ({file.parent})"
    return label, data


def run_comparison(
    scenario: Scenario,
    out_dir: str | os.PathLike,
    *,
    strategies: Sequence[str],
    runs: int,
    trials: int,
    tests: int,
    seed: int,
    jobs: int = 1,
    demos: Demonstrations | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    record: bool = False,
    overrides: Sequence[str] = (),
    reference: str | os.PathLike | None = None,
) -> dict:
    """Run (or resume) one campaign per strategy, paired, and compare them.

    Every strategy gets the same seeds, hence the same demonstrations and
    test queries; ``out_dir/<strategy>/`` is an ordinary campaign folder (the
    format of :func:`tpdrake.campaign.campaign.run_campaign`: ``tpdrake
    evaluate --strategy NAME`` with the same arguments on it resumes or
    reproduces it). All (strategy, run)
    pairs go to one pool of ``jobs`` processes (or the Dask scheduler), run
    by run, so a worker plans a run's demonstrations once for all strategies.
    Writes ``comparison.json``, ``learning_curves.png`` (step 3, median and
    interquartile band per strategy) and ``summary.md``. ``record`` writes
    each strategy's Meshcat recording and paths plot (off by default: one
    recording per strategy costs time and says little more). ``reference``
    (a campaign folder or its results.json, e.g. the paper's settings run by
    ``tpdrake evaluate`` with the same seed, runs and tests) replaces the
    comparison's own ``demonstrated`` as the reference of the "trials to
    reach" column and the paired differences; it must be paired (same
    seed, runs, tests and test queries run by run).

    Returns
    -------
    dict
        The content of ``comparison.json``.
    """
    names = [name.strip() for name in strategies]
    if not names or any(not name for name in names):
        raise CampaignError("--strategies needs a comma-separated list of strategy names")
    if len(set(names)) != len(names):
        raise CampaignError(f"--strategies lists a strategy twice: {','.join(names)}")
    scenario = check_arguments(
        scenario, runs=runs, trials=trials, tests=tests, jobs=jobs, demos=demos
    )
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CampaignError(f"{out} exists and is not a folder; give another -o DIR")
    try:
        scenarios = {name: _with_strategy(scenario, name) for name in names}
    except ScenarioError as error:
        raise CampaignError(str(error)) from None
    folders = {
        name: CampaignFolder(
            scenarios[name],
            out / name,
            runs=runs,
            trials=trials,
            tests=tests,
            seed=seed,
            demos=demos,
            overrides=overrides,
        )
        for name in names
    }
    for folder in folders.values():
        folder.check()
    reference_result = None if reference is None else _load_reference(Path(reference))
    if reference_result is not None:  # what can be checked before the runs
        asked = {
            "scenario": scenario.name,
            "seed": seed,
            "runs": runs,
            "tests": tests,
            "test_region": scenario.evaluation.test_region,
        }
        try:
            check_paired_settings(asked, reference_result[1], f"--reference {reference}")
        except ValueError as error:
            raise CampaignError(str(error)) from None
    client = connect_dask(scheduler) if scheduler else None
    started = time.perf_counter()
    pending = {
        name: {spec.run_index: spec for spec in folder.open()} for name, folder in folders.items()
    }
    # Run-major order: the strategies of a run are neighbours in the queue.
    specs = [pending[name][i] for i in range(runs) for name in names if i in pending[name]]
    execute_runs(
        specs,
        lambda output: folders[output["record"]["strategy"]].store(output),
        total_runs=runs * len(names),
        jobs=jobs,
        client=client,
        progress=progress,
        trials=trials,
    )
    results = {
        name: folder.finish(started=started, jobs=jobs, record=record)
        for name, folder in folders.items()
    }
    try:
        comparison = compare_results(results, reference_result)
    except ValueError as error:
        raise CampaignError(str(error)) from None
    comparison.update(
        {
            "scenario": scenario.name,
            "runs": runs,
            "trials": trials,
            "tests": tests,
            "seed": seed,
            "overrides": list(overrides),
            "test_region": scenario.evaluation.test_region,
            "wall_time_s": time.perf_counter() - started,
            "jobs": jobs,
            "resumed_runs": sum(r["resumed_runs"] for r in results.values()),
        }
    )
    plot_learning_curves(results, out / "learning_curves.png")
    write_text_atomic(out / "summary.md", comparison_markdown(comparison))
    write_json_atomic(out / "comparison.json", comparison)
    return comparison
