"""How the reproductions of campaigns end: the desired speed over the last 20 % of the motion.

For every run of each campaign folder (``tpdrake evaluate ... -o DIR``), the
run's step-3 model (``runs/run_NNN_model.npz``) is reproduced at the run's
test queries with the campaign's own scenario (``campaign.json``): the desired
states are those its trials fed the controller
(:func:`tpdrake.drake.reference.trial_reference`, the trial's own update). Per
reproduction, with ``s(t)`` the largest desired joint speed:

- *speeds up*: after its lowest value in the last 20 % of the motion, ``s``
  rises again by more than :data:`~tpdrake.drake.reference.REST_SPEED` before
  the motion's end (the rise is reported);
- ``s`` at the motion's end and at the end of the settle phase;
- when it comes to rest after the motion's end (every joint within
  :data:`~tpdrake.drake.reference.REST_SPEED` and
  :data:`~tpdrake.drake.reference.REST_ACCELERATION` to the end), or not at all:
  the reproductions ``reproduce --save-trajectory`` would refuse.

Campaigns whose scenarios differ only in ``trajectory.end_of_motion`` are
paired (same seeds, demonstrations and test queries): per step, the per-run
mean errors of both, median (q1-q3), and how many runs the second improves.

``--demonstrations SCENARIO`` measures the same on each demonstration's own
model (the demonstrations of the campaign's first ``--runs`` runs, seed
``--seed``), under every end of motion, and how far from the demonstration's
last sample the reference rests at the end of the settle phase: the tip's
distance [m] and the largest joint's [rad or m].

Usage::

    python scripts/end_of_motion.py results/end_of_motion/wam_extrapolate \\
        results/end_of_motion/wam_brake -o results/end_of_motion/wam/summary.json
    python scripts/end_of_motion.py --demonstrations wam --runs 3

The output (written atomically) holds each campaign's statistics and the
pairs; a Markdown table is printed.
"""

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load_typed

from tpdrake.campaign.folder import model_path, run_path, write_json_atomic
from tpdrake.campaign.run import run_seeds
from tpdrake.config import Scenario, apply_overrides, load_scenario
from tpdrake.drake.reference import REST_SPEED, rest_index, trial_reference
from tpdrake.drake.simulation import TipKinematics
from tpdrake.drake.teachers import make_demonstrations
from tpdrake.errors import UserError
from tpdrake.learner import encode
from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import END_OF_MOTION

STEPS = ("demonstrations", "exploration", "task_model")
"""The campaign's steps, in the order of its results."""

WINDOW = 0.2
"""The end of the motion that is looked at, as a fraction of its duration."""


def quartiles(values) -> dict:
    """Median and quartiles of ``values`` (None when empty)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {"median": None, "q1": None, "q3": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def campaign_scenario(folder: Path) -> Scenario:
    """The scenario a campaign ran (its ``campaign.json``)."""
    manifest = folder / "campaign.json"
    if not manifest.is_file():
        raise UserError(f"{folder}: no campaign.json there (give a tpdrake evaluate folder)")
    data = json.loads(manifest.read_text())
    try:
        return yaml_load_typed(schema=Scenario, data=yaml_dump(data["scenario"]))
    except RuntimeError as error:
        raise UserError(f"{manifest}: its scenario does not load ({error})") from None


def ending(scenario: Scenario, model, query: np.ndarray, reference=None) -> dict:
    """How one reproduction ends (see the module docstring)."""
    reference = trial_reference(scenario, model, query) if reference is None else reference
    speed = np.abs(reference.v).max(axis=1)
    period = reference.t[1] - reference.t[0]
    end = round(scenario.duration / period)
    window = speed[round((1.0 - WINDOW) * end) : end + 1]
    lowest = int(np.argmin(window))
    rise = float(window[lowest:].max() - window[lowest])
    index = rest_index(reference.t, reference.v)
    return {
        "rise": rise,
        "speeds_up": rise > REST_SPEED,
        "speed_at_motion_end": float(speed[end]),
        "speed_at_settle_end": float(speed[-1]),
        "rest_after_motion_end_s": (
            None if index is None else float(reference.t[index] - reference.motion_end)
        ),
    }


def measure(folder: Path) -> dict:
    """A campaign's endings of its step-3 reproductions and its per-run errors."""
    scenario = campaign_scenario(folder)
    results_file = folder / "results.json"
    if not results_file.is_file():
        raise UserError(f"{folder}: no results.json there (the campaign has not finished)")
    results = json.loads(results_file.read_text())
    endings = []
    for index in range(results["runs"]):
        record = json.loads(run_path(folder, index).read_text())
        model = TaskModel.load(
            model_path(folder, index),
            scenario=scenario.name,
            n_dof=scenario.n_dof,
            n_params=scenario.n_task_params,
        )
        for query in np.asarray(record["queries"], dtype=float):
            endings.append(ending(scenario, model.predict(query), query))
    return {
        "folder": str(folder),
        "scenario": scenario.name,
        "end_of_motion": scenario.trajectory.end_of_motion,
        "overrides": results.get("overrides", []),
        "runs": results["runs"],
        **ending_statistics(endings),
        "errors_m": {step: results["errors_m"][step] for step in STEPS},
        "errors": {step: quartiles(results["errors_m"][step]) for step in STEPS},
    }


def ending_statistics(endings: list[dict]) -> dict:
    """The statistics of many reproductions' endings."""
    rests = [each["rest_after_motion_end_s"] for each in endings]
    rises = [each["rise"] for each in endings if each["speeds_up"]]
    return {
        "reproductions": len(endings),
        "speed_up": {"count": len(rises), "rise": quartiles(rises)},
        "speed_at_motion_end": quartiles([each["speed_at_motion_end"] for each in endings]),
        "speed_at_settle_end": quartiles([each["speed_at_settle_end"] for each in endings]),
        "rest_after_motion_end_s": quartiles([each for each in rests if each is not None]),
        "not_at_rest": sum(each is None for each in rests),
    }


def measure_demonstrations(name: str, runs: int, seed: int) -> dict:
    """Each demonstration's own model reproduced under every end of motion (the module
    docstring): how it ends, and how far from the demonstration's end it rests."""
    base = load_scenario(name)
    tips = TipKinematics(base)
    demo_sets = [
        make_demonstrations(base, np.random.default_rng(run_seeds(seed, run)[0]))
        for run in range(runs)
    ]
    modes = {}
    for mode in END_OF_MOTION:
        scenario = apply_overrides(base, [f"trajectory.end_of_motion={mode}"])
        endings, tip_distances, joint_distances = [], [], []
        for demos in demo_sets:
            encoded = encode(demos, scenario)
            for j in range(demos.n_demos):
                query = demos.task_params[j]
                reference = trial_reference(scenario, encoded.model(j), query)
                endings.append(ending(scenario, encoded.model(j), query, reference))
                last = demos.positions[j, -1]
                tip_distances.append(
                    float(np.linalg.norm(np.subtract(*tips(np.stack([reference.q[-1], last])))))
                )
                joint_distances.append(float(np.abs(reference.q[-1] - last).max()))
        modes[mode] = {
            **ending_statistics(endings),
            "rest_to_demonstrated_end_tip_m": quartiles(tip_distances),
            "rest_to_demonstrated_end_joint": quartiles(joint_distances),
        }
    return {"scenario": name, "runs": runs, "seed": seed, "modes": modes}


def demonstrations_table(measured: dict) -> str:
    """The Markdown table of :func:`measure_demonstrations`."""
    lines = [
        "| task | end | speed up (rise) | speed at motion end | at rest after [s] "
        "| rest to demonstrated end, tip [mm] |",
        "|---|---|---|---|---|---|",
    ]
    for mode, each in measured["modes"].items():
        lines.append(
            f"| {measured['scenario']} | {mode} | {each['speed_up']['count']}/"
            f"{each['reproductions']} ({_speed(each['speed_up']['rise'])}) | "
            f"{_speed(each['speed_at_motion_end'])} | {_speed(each['rest_after_motion_end_s'])} "
            f"| {_mm(each['rest_to_demonstrated_end_tip_m'])} |"
        )
    return "\n".join(lines)


def pairing_key(folder: Path) -> str:
    """A campaign's fingerprint without ``trajectory.end_of_motion``."""
    data = json.loads((folder / "campaign.json").read_text())
    data["scenario"]["trajectory"].pop("end_of_motion", None)
    return json.dumps(data, sort_keys=True)


def paired(before: dict, after: dict) -> dict:
    """Per step, the runs' mean errors of two paired campaigns and how many improve."""
    steps = {}
    for step in STEPS:
        first = np.asarray(before["errors_m"][step])
        second = np.asarray(after["errors_m"][step])
        steps[step] = {
            "before": quartiles(first),
            "after": quartiles(second),
            "difference": quartiles(second - first),
            "improved": int(np.sum(second < first)),
            "runs": int(first.size),
        }
    return {
        "scenario": before["scenario"],
        "before": before["end_of_motion"],
        "after": after["end_of_motion"],
        "overrides": [
            each for each in before["overrides"] if not each.startswith("trajectory.end_of_motion")
        ],
        "steps": steps,
    }


def _mm(stats: dict) -> str:
    if stats["median"] is None:
        return "-"
    return f"{stats['median'] * 1e3:.2f} ({stats['q1'] * 1e3:.2f}-{stats['q3'] * 1e3:.2f})"


def _speed(stats: dict) -> str:
    if stats["median"] is None:
        return "-"
    return f"{stats['median']:.3f} ({stats['q1']:.3f}-{stats['q3']:.3f})"


def table(campaigns: list[dict], pairs: list[dict]) -> str:
    """The Markdown tables of the endings and of the paired errors."""
    lines = [
        "| campaign | end | speed up (rise) | speed at motion end | speed after settle "
        "| at rest after [s] | not at rest |",
        "|---|---|---|---|---|---|---|",
    ]
    for each in campaigns:
        rise = _speed(each["speed_up"]["rise"])
        lines.append(
            f"| {each['folder']} | {each['end_of_motion']} | "
            f"{each['speed_up']['count']}/{each['reproductions']} ({rise}) | "
            f"{_speed(each['speed_at_motion_end'])} | {_speed(each['speed_at_settle_end'])} | "
            f"{_speed(each['rest_after_motion_end_s'])} | {each['not_at_rest']} |"
        )
    if pairs:
        lines += [
            "",
            "| task | settings | step | before [mm] | after [mm] | paired difference [mm] "
            "| improved |",
        ]
        lines.append("|---|---|---|---|---|---|---|")
    for pair in pairs:
        settings = " ".join(pair["overrides"]) or "scenario"
        for step, stats in pair["steps"].items():
            lines.append(
                f"| {pair['scenario']} | {settings} | {step} | {_mm(stats['before'])} "
                f"({pair['before']}) | {_mm(stats['after'])} ({pair['after']}) | "
                f"{_mm(stats['difference'])} | {stats['improved']}/{stats['runs']} |"
            )
    return "\n".join(lines)


def run(
    *,
    folders: list[Path],
    output: Path | None,
    demonstrations: str | None = None,
    runs: int = 3,
    seed: int = 0,
) -> dict:
    """Measure every campaign, pair those that differ only in how the motion ends; with
    ``demonstrations``, that scenario's demonstrations' own models too."""
    campaigns = [measure(folder) for folder in folders]
    keys = [pairing_key(folder) for folder in folders]
    pairs = []
    for i, j in itertools.combinations(range(len(folders)), 2):
        if keys[i] == keys[j] and campaigns[i]["end_of_motion"] != campaigns[j]["end_of_motion"]:
            pairs.append(paired(campaigns[i], campaigns[j]))
    summary: dict = {
        "command": "python scripts/end_of_motion.py " + " ".join(map(str, folders)),
        "window": WINDOW,
        "speed_up_threshold": REST_SPEED,
        "campaigns": campaigns,
        "pairs": pairs,
    }
    if campaigns:
        print(table(campaigns, pairs))
    if demonstrations is not None:
        summary["command"] += f" --demonstrations {demonstrations} --runs {runs} --seed {seed}"
        summary["demonstrations"] = measure_demonstrations(demonstrations, runs, seed)
        print(demonstrations_table(summary["demonstrations"]))
    if output is not None:
        write_json_atomic(output, summary)
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("folders", nargs="*", type=Path, help="tpdrake evaluate output folders")
    parser.add_argument(
        "--demonstrations", metavar="SCENARIO", help="also its demonstrations' own models"
    )
    parser.add_argument("--runs", type=int, default=3, help="runs whose demonstrations are used")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed of those runs")
    parser.add_argument("-o", "--output", type=Path, help="write the summary JSON here")
    args = parser.parse_args(argv)
    if not args.folders and args.demonstrations is None:
        parser.error("give campaign folders or --demonstrations SCENARIO")
    try:
        run(
            folders=args.folders,
            output=args.output,
            demonstrations=args.demonstrations,
            runs=args.runs,
            seed=args.seed,
        )
    except UserError as error:
        print(f"end_of_motion.py: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
