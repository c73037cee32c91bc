"""Write a campaign's summary.json: what results/ keeps of a campaign folder.

A campaign's ``results.json`` holds every run's errors, queries and datasets
(megabytes); ``summary.json`` keeps what the docs quote: per step the median,
quartiles, extremes and mean over runs in mm, the learning curve, contacts
and failures, the demonstrations replayed, K* per run, the robustness cases
(``evaluate --robustness``) and the command that produced the folder. Usage::

    python scripts/campaign_summary.py results/wam --command "tpdrake evaluate wam -o results/wam"
"""

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from tpdrake.files import write_text_atomic

STEPS = ("demonstrations", "exploration", "task_model")
NOTE = (
    "errors: per step, statistics over runs of each run's mean final-point error over "
    "its test queries [mm]"
)
COPIED = (
    "exploration_trials",
    "exploration_contacts",
    "exploration_self_contacts",
    "exploration_discarded",
    "exploration_failures",
    "test_contacts",
    "test_self_contacts",
    "test_failures",
    "test_candidates_dropped",
    "demonstration_replays",
    "demonstration_replay_contacts",
)


def _mm(values) -> float:
    return round(float(values) * 1000.0, 4)


def step_statistics(errors_m) -> dict:
    """Median, quartiles, extremes and mean of one step's per-run errors, in mm."""
    errors = np.asarray(errors_m, dtype=float)
    q1, median, q3 = np.percentile(errors, [25, 50, 75])
    return {
        "median_mm": _mm(median),
        "q1_mm": _mm(q1),
        "q3_mm": _mm(q3),
        "min_mm": _mm(errors.min()),
        "max_mm": _mm(errors.max()),
        "mean_mm": _mm(errors.mean()),
        "n": int(errors.size),
    }


def summarize(results: dict, command: str) -> dict:
    """The summary of one campaign's results.json."""
    summary = {
        key: results[key]
        for key in ("scenario", "strategy", "test_region", "runs", "seed", "trials", "tests")
    }
    summary["overrides"] = results.get("overrides", [])
    summary["demonstration_outcomes"] = results.get("demonstration_outcomes")
    summary["command"] = command
    summary["note"] = NOTE
    summary["errors_mm"] = {step: step_statistics(results["errors_m"][step]) for step in STEPS}
    curve = results["learning_curve"]
    summary["learning_curve_mm"] = {"trials": curve["trials"]}
    for step in ("exploration", "task_model"):
        per_count = [step_statistics(errors) for errors in curve[step]]
        summary["learning_curve_mm"][step] = {
            key: [stats[key] for stats in per_count] for key in ("median_mm", "q1_mm", "q3_mm")
        }
    for key in COPIED:
        if key in results:
            summary[key] = results[key]
    components = Counter(str(k) for k in results["task_model_components"])
    summary["task_model_components"] = dict(sorted(components.items()))
    if "robustness" in results:
        # Small (a few numbers per run and case): kept whole, per-run lists included.
        summary["robustness"] = results["robustness"]
    summary["wall_time_s"] = round(float(results["wall_time_s"]), 1)
    summary["jobs"] = results.get("jobs")
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a campaign folder holding results.json")
    parser.add_argument("--command", required=True, help="the command that made the folder")
    args = parser.parse_args(argv)
    source = args.folder / "results.json"
    if not source.is_file():
        print(f"campaign_summary: {source} does not exist: give a campaign folder", file=sys.stderr)
        return 2
    summary = summarize(json.loads(source.read_text()), args.command)
    write_text_atomic(args.folder / "summary.json", json.dumps(summary, indent=1) + "\n")
    print(f"wrote {args.folder / 'summary.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
