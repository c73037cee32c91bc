"""Targets that jump or move during the motion: final error against a trial planned for them.

Per run, a campaign run (:func:`tpdrake.campaign.run.execute_run`: the
scenario's demonstrations, exploration and step-3 model, its test queries)
gives the step-3 model and ``--tests`` queries. For each query the goal
moves by ``--jump`` metres, in a direction drawn uniformly on the sphere:
with ``--mode jump`` all at once at ``--at`` of the motion
(``scenario.duration``), with ``--mode move`` at constant velocity from
``--at`` to ``--until`` of the motion, the task parameters changing at every
update of the DS-GMR system (:func:`tpdrake.drake.online.moving_schedule`).
At each change the system re-conditions the step-3 model on the new task
parameters from the spring-damper's state of that moment
(:class:`tpdrake.drake.online.OnlineExecutor`). The reference is the trial
planned for the new target from the start (the same executor with a
constant input, which equals the campaign's own trial of a model chosen
before it). Paired: same model, query and displacement (the directions are
drawn from the same seeds in both modes).

Prints, per scenario, the final errors to the new target of both, median
(q1-q3) over the cases, and their ratio; the largest commanded joint
acceleration of each trial over the joint's limit
(:func:`tpdrake.drake.robots.acceleration_limits`); and the trials with an
obstacle contact (the executor's diagnostics over every logged state).
Writes ``OUT/moving_targets_<scenario>.json`` (jump) or
``OUT/moving_targets_move_<scenario>.json`` (move) with every case.

Usage::

    python scripts/moving_targets.py [--mode jump|move] [--scenarios wam reaching]
        [--runs 10] [--tests 3] [--trials N] [--jump 0.1] [--at 0.3] [--until 0.6]
        [--seed 0] [--out results/online]
"""

import argparse
import json
from pathlib import Path

import numpy as np

from tpdrake.campaign.run import RunSpec, execute_run
from tpdrake.config import load_scenario
from tpdrake.drake.online import OnlineExecutor, moving_schedule
from tpdrake.drake.robots import acceleration_limits, joint_limits
from tpdrake.files import write_text_atomic


def quartiles(values) -> dict:
    q1, median, q3 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def jumped(task_params: np.ndarray, layout, direction: np.ndarray, size: float) -> np.ndarray:
    """Task parameters whose goal part moved by ``size * direction``."""
    moved = np.array(task_params, dtype=float)
    moved[layout.n_start : layout.n_params] += size * direction
    return moved


def distance_or_none(trial) -> float | None:
    """The trial's smallest obstacle distance [m], None when none came within 0.2 m."""
    distance = trial.diagnostics.min_obstacle_distance
    return None if np.isinf(distance) else float(distance)


def measure(name: str, args) -> dict:
    scenario = load_scenario(name)
    trials = scenario.exploration.n_trials if args.trials is None else args.trials
    executor = OnlineExecutor(scenario)
    limits = acceleration_limits(scenario.plant, joint_limits(scenario.plant))
    jump_time = args.at * scenario.duration
    end_time = args.until * scenario.duration
    cases = []
    for run in range(args.runs):
        out = execute_run(RunSpec(scenario, run, args.seed, trials, args.tests))
        model = out["model"]
        record = out["record"]
        rng = np.random.default_rng([args.seed, run, 1])
        for query, campaign_error in zip(
            record["queries"], record["errors_m"]["task_model"], strict=True
        ):
            query = np.asarray(query, dtype=float)
            direction = rng.normal(size=scenario.layout.n_goal)
            direction /= np.linalg.norm(direction)
            target = jumped(query, scenario.layout, direction, args.jump)
            if args.mode == "jump":
                schedule = [(0.0, query), (jump_time, target)]
            else:
                schedule = moving_schedule(query, target, jump_time, end_time, executor.period)
            moving = executor.run(model, schedule)
            planned = executor.run(model, [(0.0, target)])
            unmoved = executor.run(model, [(0.0, query)])
            cases.append(
                {
                    "run": run,
                    "query": query.tolist(),
                    "target": target.tolist(),
                    "schedule_changes": len(schedule) - 1,
                    "moving_error_m": moving.final_error,
                    "planned_error_m": planned.final_error,
                    "ratio": moving.final_error / planned.final_error,
                    # Largest commanded acceleration over the joints' limits.
                    "moving_peak_acceleration": float(np.max(moving.peak_acceleration / limits)),
                    "planned_peak_acceleration": float(np.max(planned.peak_acceleration / limits)),
                    # Obstacle contacts and the smallest distances (inf: none within 0.2 m).
                    "moving_contact": moving.diagnostics.obstacle_contact,
                    "planned_contact": planned.diagnostics.obstacle_contact,
                    "unmoved_contact": unmoved.diagnostics.obstacle_contact,
                    "moving_min_obstacle_distance_m": distance_or_none(moving),
                    "planned_min_obstacle_distance_m": distance_or_none(planned),
                    # The constant input is the campaign's trial of the model set before it.
                    "unmoved_equals_campaign": unmoved.final_error == campaign_error,
                }
            )
    moving_errors = [case["moving_error_m"] for case in cases]
    planned_errors = [case["planned_error_m"] for case in cases]
    ratios = [case["ratio"] for case in cases]
    return {
        "scenario": scenario.name,
        "mode": args.mode,
        "runs": args.runs,
        "tests": args.tests,
        "trials": trials,
        "seed": args.seed,
        "jump_m": args.jump,
        "jump_at_fraction": args.at,
        "jump_time_s": round(jump_time / executor.period) * executor.period,
        "move_end_fraction": args.until if args.mode == "move" else None,
        "move_end_s": round(end_time / executor.period) * executor.period
        if args.mode == "move"
        else None,
        "cases": len(cases),
        "moving_error_m": quartiles(moving_errors),
        "planned_error_m": quartiles(planned_errors),
        "ratio": quartiles(ratios),
        "within_2x": int(sum(ratio <= 2.0 for ratio in ratios)),
        "acceleration_limits": limits.tolist(),
        "moving_peak_acceleration": quartiles([c["moving_peak_acceleration"] for c in cases]),
        "planned_peak_acceleration": quartiles([c["planned_peak_acceleration"] for c in cases]),
        "moving_beyond_acceleration_limits": int(
            sum(c["moving_peak_acceleration"] > 1.0 for c in cases)
        ),
        "planned_beyond_acceleration_limits": int(
            sum(c["planned_peak_acceleration"] > 1.0 for c in cases)
        ),
        "moving_contacts": int(sum(c["moving_contact"] for c in cases)),
        "planned_contacts": int(sum(c["planned_contact"] for c in cases)),
        "unmoved_contacts": int(sum(c["unmoved_contact"] for c in cases)),
        "unmoved_equals_campaign": all(case["unmoved_equals_campaign"] for case in cases),
        "per_case": cases,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=["jump", "move"], default="jump")
    parser.add_argument("--scenarios", nargs="+", default=["wam", "reaching"])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--tests", type=int, default=3, help="queries per run (default 3)")
    parser.add_argument("--trials", type=int, help="exploration trials (default: scenario's)")
    parser.add_argument("--jump", type=float, default=0.1, help="jump of the goal [m]")
    parser.add_argument(
        "--at", type=float, default=0.3, help="jump (or move start) time / motion duration"
    )
    parser.add_argument(
        "--until", type=float, default=0.6, help="--mode move: end of the move / motion duration"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/online")
    args = parser.parse_args(argv)
    if not 0.0 < args.at < 1.0:
        parser.error("--at must be in (0, 1)")
    if args.mode == "move" and not args.at < args.until <= 1.0:
        parser.error("--until must be in (--at, 1]")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.scenarios:
        summary = measure(name, args)
        stem = "moving_targets" if args.mode == "jump" else "moving_targets_move"
        write_text_atomic(out / f"{stem}_{name}.json", json.dumps(summary, indent=2) + "\n")

        def mm(stats: dict) -> str:
            return (
                f"{1e3 * stats['median']:.2f} mm ({1e3 * stats['q1']:.2f}-{1e3 * stats['q3']:.2f})"
            )

        ratio = summary["ratio"]
        change = (
            f"jump {args.jump} m at {args.at:.0%} of the motion"
            if args.mode == "jump"
            else f"move {args.jump} m from {args.at:.0%} to {args.until:.0%} of the motion"
        )
        print(
            f"{name}: {summary['cases']} cases, {change}; final error to the new target: "
            f"{args.mode} {mm(summary['moving_error_m'])}, "
            f"planned from the start {mm(summary['planned_error_m'])}; ratio "
            f"{ratio['median']:.2f} ({ratio['q1']:.2f}-{ratio['q3']:.2f}), within 2x in "
            f"{summary['within_2x']} of {summary['cases']}; constant input = campaign trial: "
            f"{summary['unmoved_equals_campaign']}"
        )
        moving = summary["moving_peak_acceleration"]
        planned = summary["planned_peak_acceleration"]
        print(
            f"  peak commanded acceleration / limit: {args.mode} {moving['median']:.2f} "
            f"({moving['q1']:.2f}-{moving['q3']:.2f}), planned {planned['median']:.2f} "
            f"({planned['q1']:.2f}-{planned['q3']:.2f}); beyond the limits in "
            f"{summary['moving_beyond_acceleration_limits']} and "
            f"{summary['planned_beyond_acceleration_limits']} of {summary['cases']}"
        )
        print(
            f"  obstacle contacts: {args.mode} {summary['moving_contacts']}, planned "
            f"{summary['planned_contacts']}, unmoved {summary['unmoved_contacts']} of "
            f"{summary['cases']}"
        )


if __name__ == "__main__":
    main()
