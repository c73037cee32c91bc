"""Summaries of a campaign: results.json's summary, the strategy comparison, summary.md.

:func:`summarise` turns a campaign's run records (:mod:`tpdrake.campaign.run`)
into results.json; :func:`compare_results` and :func:`comparison_markdown`
turn one results.json per strategy into comparison.json and summary.md.
:data:`STEPS` and :data:`STEP_NUMBERS` are the one mapping between the
learner's steps 1, 2, 3 and their results.json keys. No Drake and no
matplotlib here (the figures are :mod:`tpdrake.campaign.plots`').
"""

from collections.abc import Iterable, Sequence

import numpy as np

from tpdrake.config import Scenario

STEPS = ("demonstrations", "exploration", "task_model")
"""The results.json keys of the learner's three steps, in order: ``STEPS[k - 1]`` is step
``k`` (:meth:`tpdrake.learner.LearningResult.predictor`): elitist regression on the
demonstrations, elitist regression after exploration, the task model."""

STEP_NUMBERS = {name: number for number, name in enumerate(STEPS, start=1)}
"""The learner's step number of each results.json key (``{"demonstrations": 1, ...}``)."""

CURVE_STEPS = ("exploration", "task_model")
"""Steps measured along the learning curve (step 1 does not change with trials)."""

REFERENCE_STRATEGY = "demonstrated"
"""The paper's strategy: the comparison (:func:`tpdrake.campaign.comparison.run_comparison`)
measures the others against it."""


def _statistics(values) -> dict:
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {
        "median_m": float(median),
        "q1_m": float(q1),
        "q3_m": float(q3),
        "mean_m": float(np.mean(values)),
        "max_m": float(np.max(values)),
    }


def summarise(
    scenario: Scenario, records: list[dict], *, runs: int, seed: int, trials: int, tests: int
) -> dict:
    """results.json content from the run records (without wall time and overrides)."""
    errors = {name: [record["mean_error_m"][name] for record in records] for name in STEPS}
    summary = {name: _statistics(values) for name, values in errors.items()}
    contacts = {name: int(sum(r["test_contacts"][name] for r in records)) for name in STEPS}
    exploration_contacts = int(sum(r["exploration_contacts"] for r in records))
    # Records of an earlier version (a resumed campaign) count no self-contacts.
    self_contacts = {
        name: int(sum(r.get("test_self_contacts", {}).get(name, 0) for r in records))
        for name in STEPS
    }
    exploration_trials = int(sum(len(r["exploration_trial_errors_m"]) for r in records))
    curves = [record["learning_curve"] for record in records]
    learning_curve: dict[str, list] = {"trials": curves[0]["trials"]}
    for name in CURVE_STEPS:
        learning_curve[name] = [
            [curve[name][k] for curve in curves] for k in range(len(curves[0]["trials"]))
        ]
    results = {
        "scenario": scenario.name,
        "strategy": scenario.exploration.strategy,
        "test_region": scenario.evaluation.test_region,
        "runs": runs,
        "seed": seed,
        "trials": trials,
        "tests": tests,
        "errors_m": errors,
        "summary": summary,
        "learning_curve": learning_curve,
        "learning_curve_summary": {
            name: [_statistics(values) for values in learning_curve[name]] for name in CURVE_STEPS
        },
        "task_model_components": [int(r["task_model_components"]) for r in records],
        "query_components": [r.get("query_components") for r in records],
        "test_contacts": contacts,
        "test_self_contacts": self_contacts,
        "test_candidates_dropped": int(sum(r["test_candidates_dropped"] for r in records)),
        "exploration_contacts": exploration_contacts,
        "exploration_self_contacts": int(
            sum(r.get("exploration_self_contacts", 0) for r in records)
        ),
        "exploration_discarded": int(sum(r["exploration_discarded"] for r in records)),
        "exploration_trials": exploration_trials,
        "demonstration_outcomes": scenario.exploration.demonstration_outcomes,
        "demonstration_replays": int(sum(r.get("demonstration_replays", 0) for r in records)),
        "demonstration_replay_contacts": int(
            sum(r.get("demonstration_replay_contacts", 0) for r in records)
        ),
        "exploration_failures": _merge_counts(r.get("exploration_failures", {}) for r in records),
        "test_failures": {
            name: _merge_counts(r.get("test_failures", {}).get(name, {}) for r in records)
            for name in STEPS
        },
    }
    if scenario.evaluation.test_region == "extended":
        # A run with no query on one side has null there; statistics skip it.
        for side in ("inside", "outside"):
            per_run = {name: [r[f"errors_{side}_m"][name] for r in records] for name in STEPS}
            results[f"errors_{side}_m"] = per_run
            results[f"summary_{side}"] = {
                name: _statistics([v for v in values if v is not None])
                if any(v is not None for v in values)
                else None
                for name, values in per_run.items()
            }
        results["queries_inside"] = int(sum(sum(r["queries_inside"]) for r in records))
    results["per_run"] = records
    return results


def trials_to_reach(trials: Sequence[int], medians: Sequence[float], target: float) -> int | None:
    """The first trial count whose median is at or below ``target`` (None: never)."""
    for count, median in zip(trials, medians, strict=True):
        if median <= target:
            return int(count)
    return None


PAIRING_KEYS = ("scenario", "seed", "runs", "tests", "test_region")
"""The campaign settings two paired campaigns share (see :func:`check_paired`)."""


def check_paired_settings(settings: dict, reference: dict, label: str) -> None:
    """Refuse a reference whose :data:`PAIRING_KEYS` differ from ``settings``
    (ValueError naming the first that differs); cheap, so callers check it
    before running anything."""
    for key in PAIRING_KEYS:
        if settings.get(key) != reference.get(key):
            raise ValueError(
                f"{label} is not paired with this comparison: its {key} is "
                f"{reference.get(key)!r}, here {settings.get(key)!r}"
            )


def check_paired(results: dict, reference: dict, label: str) -> None:
    """Refuse a reference campaign that is not paired with ``results``.

    Paired: the same scenario, seed, number of runs and test queries, run by
    run (hence the same demonstrations and test queries whatever the other
    settings). Raises ValueError naming what differs.
    """
    check_paired_settings(results, reference, label)
    ours = [record["queries"] for record in results["per_run"]]
    theirs = [record["queries"] for record in reference["per_run"]]
    if not np.array_equal(np.asarray(ours), np.asarray(theirs)):
        raise ValueError(
            f"{label} is not paired with this comparison: its runs' test queries differ "
            "(other demonstrations?); run it with the same --seed, --runs, --tests and --demos"
        )


def compare_results(results: dict[str, dict], reference: tuple[str, dict] | None = None) -> dict:
    """comparison.json content from each strategy's results.json (paired by run).

    For every strategy: the step-3 (and step-2) learning-curve medians, the
    trials it needs to reach the final step-3 median of the reference, exploration
    contacts, and the paired per-run difference of its final step-3 error from
    the reference's. The reference is the paper's strategy (``demonstrated``)
    of the comparison, or ``reference = (label, results.json of another
    campaign)``, e.g. the paper's settings when the comparison runs with other
    ones; it must be paired (:func:`check_paired`). No reference: those
    entries are None.
    """
    ref: dict | None
    if reference is not None:
        reference_name, ref = reference
        for result in results.values():
            check_paired(result, ref, reference_name)
    else:
        reference_name, ref = REFERENCE_STRATEGY, results.get(REFERENCE_STRATEGY)
    target = ref["summary"]["task_model"]["median_m"] if ref else None
    strategies = {}
    for name, result in results.items():
        curve = result["learning_curve_summary"]
        medians = [stats["median_m"] for stats in curve["task_model"]]
        entry = {
            "summary": result["summary"],
            "trials": result["learning_curve"]["trials"],
            "learning_curve_median_m": {
                step: [stats["median_m"] for stats in curve[step]] for step in CURVE_STEPS
            },
            "trials_to_reference": (
                None
                if target is None
                else trials_to_reach(result["learning_curve"]["trials"], medians, target)
            ),
            "exploration_contacts": result["exploration_contacts"],
            "exploration_discarded": result["exploration_discarded"],
            "exploration_trials": result["exploration_trials"],
            "test_contacts": result["test_contacts"],
            "task_model_components": result["task_model_components"],
            "demonstration_replays": result.get("demonstration_replays", 0),
            "demonstration_replay_contacts": result.get("demonstration_replay_contacts", 0),
            "more_contacts_than_reference": (
                ref is not None and result["exploration_contacts"] > ref["exploration_contacts"]
            ),
        }
        if ref is not None:
            difference = np.subtract(
                result["errors_m"]["task_model"], ref["errors_m"]["task_model"]
            )
            entry["paired_task_model_difference_m"] = {
                "median_m": float(np.median(difference)),
                "runs_better": int(np.sum(difference < 0)),
                "runs_worse": int(np.sum(difference > 0)),
            }
        if "summary_inside" in result:
            for side in ("inside", "outside"):
                entry[f"summary_{side}"] = result[f"summary_{side}"]
            entry["queries_inside"] = result["queries_inside"]
            entry["test_queries"] = result["runs"] * result["tests"]
            entry["test_candidates_dropped"] = result["test_candidates_dropped"]
        strategies[name] = entry
    return {
        "strategies": list(results),
        "reference": reference_name if ref else None,
        "reference_exploration_contacts": ref["exploration_contacts"] if ref else None,
        "reference_final_task_model_median_m": target,
        "per_strategy": strategies,
    }


def _mm(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:.1f}"


def comparison_markdown(comparison: dict) -> str:
    """summary.md: step-3 medians per checkpoint, trials to the paper's median, contacts."""
    per = comparison["per_strategy"]
    first = per[comparison["strategies"][0]]
    trials = first["trials"]
    target = comparison["reference_final_task_model_median_m"]
    lines = [
        f"# Exploration strategies on {comparison['scenario']}: {comparison['runs']} paired runs, "
        f"{comparison['trials']} trials, {comparison['tests']} test queries "
        f"({comparison['test_region']} region)",
        "",
        "Step-3 (task model) median over runs of the mean final-point error [mm] at each trial "
        "count; every strategy with the same seeds, demonstrations and test queries.",
        "",
    ]
    reach_header = (
        f"trials to {comparison['reference']}'s final median ({_mm(target)} mm)"
        if target is not None
        else f"trials to {REFERENCE_STRATEGY}'s final median (not compared)"
    )
    replays = {per[name]["demonstration_replays"] for name in comparison["strategies"]}
    if replays != {0}:
        per_run = max(replays) // max(comparison["runs"], 1)
        lines[-1:-1] = [
            "",
            f"Every run first replays its {per_run} demonstrations' own models "
            "(exploration.demonstration_outcomes: measured) and stores what they achieved: "
            f"{per_run} executions before the first trial, not counted in the trial counts "
            "below.",
        ]
    header = ["strategy", *[f"{n} trials" for n in trials], reach_header]
    header += ["exploration contacts (discarded)", "note"]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|---|" + "---:|" * (len(trials) + 2) + "---|")
    for name in comparison["strategies"]:
        entry = per[name]
        medians = [_mm(v) for v in entry["learning_curve_median_m"]["task_model"]]
        if target is None:
            reached = "n/a"
        else:
            reached = (
                "not reached"
                if entry["trials_to_reference"] is None
                else str(entry["trials_to_reference"])
            )
        note = ""
        if entry["more_contacts_than_reference"]:
            note = (
                f"touches the obstacle more often than {comparison['reference']} "
                f"({entry['exploration_contacts']} vs "
                f"{comparison['reference_exploration_contacts']})"
            )
        contacts = (
            f"{entry['exploration_contacts']} of {entry['exploration_trials']} "
            f"({entry['exploration_discarded']})"
        )
        lines.append("| " + " | ".join([name, *medians, reached, contacts, note]) + " |")
    if any("summary_inside" in per[name] for name in comparison["strategies"]):
        lines += [
            "",
            "Extended test region, final step-3 median [mm] over the runs' mean errors on the "
            "queries inside / outside the demonstrated region (runs without a query on a side "
            "left out there):",
            "",
            "| strategy | inside | outside | queries inside | unreachable candidates dropped |",
            "|---|---:|---:|---:|---:|",
        ]
        for name in comparison["strategies"]:
            entry = per[name]
            sides = [entry.get(f"summary_{side}") for side in ("inside", "outside")]
            cells = [
                _mm(s["task_model"]["median_m"]) if s and s["task_model"] else "n/a" for s in sides
            ]
            lines.append(
                f"| {name} | {cells[0]} | {cells[1]} | {entry.get('queries_inside', 0)} of "
                f"{entry.get('test_queries', 0)} | {entry.get('test_candidates_dropped', 0)} |"
            )
    return "\n".join(lines) + "\n"


def _merge_counts(counts: Iterable[dict[str, int]]) -> dict[str, int]:
    """Sum of failure counts by reason."""
    total: dict[str, int] = {}
    for count in counts:
        for reason, number in count.items():
            total[reason] = total.get(reason, 0) + number
    return total


def step_title(name: str) -> str:
    """A step's number and name in words from its results.json key:
    ``step_title("task_model") == "step 3 (task model)"``."""
    return f"step {STEP_NUMBERS[name]} ({name.replace('_', ' ')})"
