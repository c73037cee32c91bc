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

Every case runs once per ``--coupling`` of the DS-GMR spring-damper to the
measured robot state (``simulation.coupling``: ``open_loop``, ``reset``,
``phase_stop``; bound ``--coupling-bound``, gain ``--phase-gain``), on the
same model and query: the couplings are paired. Per case and coupling, the
final-point errors of the three trials, the contacts, and for the push the
tip's peak deviation from the undisturbed path [m], the recovery time [s]:
from the push's start until the deviation stays below ``--recovered`` [m] to
the trial's end (None when it never does), the plant steps from the push on
in which a joint's commanded torque exceeds its effort limit (the plant
clamps it there), the attractor clock's lag at the trial's end [s] and
whether the undisturbed trial equals the open-loop one. The summary holds
every case and the median (q1-q3) over the cases; a table is printed.

Usage::

    python scripts/disturbances.py wam --runs 10 --queries 3 \\
        --coupling open_loop reset phase_stop -o results/disturbances/summary.json
"""

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from tpdrake.campaign.folder import write_json_atomic
from tpdrake.campaign.run import RunSpec, execute_run
from tpdrake.config import Scenario, load_scenario
from tpdrake.config.schema import COUPLINGS
from tpdrake.drake.diagrams import robot_is_alone
from tpdrake.drake.disturbances import Push, recovery_time
from tpdrake.drake.simulation import DrakeExecutor, TrialResult


def quartiles(values) -> dict:
    """Median and quartiles of the finite ``values`` (None when there are none)."""
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if values.size == 0:
        return {"median": None, "q1": None, "q3": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def offset_signs(seed: int, run: int, query: int, n_dof: int) -> np.ndarray:
    """The random signs (+1 or -1, n_dof) of one case's start offset."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, run, query, 1]))
    return rng.choice([-1.0, 1.0], size=n_dof)


def with_coupling(scenario: Scenario, coupling: str, bound: float, gain: float) -> Scenario:
    """The scenario with the DS-GMR system's coupling to the robot state set."""
    simulation = dataclasses.replace(
        scenario.simulation, coupling=coupling, coupling_bound=bound, phase_gain=gain
    )
    return dataclasses.replace(scenario, simulation=simulation)


class Saturation:
    """Plant steps of the latest trial in which a commanded joint torque exceeds its limit.

    The explicit PD law with gravity feed-forward
    (``u = kp (q_d - q) + kd (v_d - v) - tau_g(q)``, the joint controller's),
    recomputed from the logged robot and desired states of every plant step
    and compared with the actuators' effort limits.
    """

    def __init__(self, scenario: Scenario, executor: DrakeExecutor):
        trial = executor.trial_diagram
        self._executor, self._plant = executor, trial.plant
        self._robot = trial.robot
        self._context = trial.plant.CreateDefaultContext()
        self._kp = np.asarray(scenario.plant.kp, dtype=float)
        self._kd = np.asarray(scenario.plant.kd, dtype=float)
        actuators = trial.plant.GetJointActuatorIndices()
        self._effort = np.array(
            [trial.plant.get_joint_actuator(i).effort_limit() for i in actuators]
        )
        self._gravity = scenario.plant.gravity_compensation
        self.applies = scenario.plant.control == "explicit" and robot_is_alone(
            trial.plant, trial.robot
        )

    def __call__(self, start: float) -> dict:
        """Saturated steps from ``start`` [s] on, per joint, and the last saturated time."""
        if not self.applies:
            return {"saturated_steps": None, "saturated_until_s": None}
        trial = self._executor.trial_diagram
        context = self._executor.simulator.get_context()
        log = trial.state_log.FindLog(context)
        times, states = log.sample_times(), log.data().T
        desired = trial.desired_log.FindLog(context).data().T
        n = self._kp.size
        saturated = np.zeros((times.size, n), dtype=bool)
        for k in np.flatnonzero(times >= start - 1e-12):
            self._plant.SetPositionsAndVelocities(self._context, self._robot, states[k])
            torque = self._kp * (desired[k, :n] - states[k, :n])
            torque += self._kd * (desired[k, n:] - states[k, n:])
            if self._gravity:
                torque -= self._plant.CalcGravityGeneralizedForces(self._context)
            saturated[k] = np.abs(torque) > self._effort
        steps = np.flatnonzero(saturated.any(axis=1))
        return {
            "saturated_steps": saturated.sum(axis=0).tolist(),
            "saturated_until_s": float(times[steps[-1]]) if steps.size else None,
        }


def clock_lag(executor: DrakeExecutor) -> float:
    """Trial time minus the attractor's model time at the end of the latest trial [s]."""
    trial = executor.trial_diagram
    context = trial.ds_gmr.GetMyContextFromRoot(executor.simulator.get_context())
    return executor.duration - trial.ds_gmr.GetClock(context)


def measure_case(
    scenario: Scenario,
    executor: DrakeExecutor,
    model,
    query: np.ndarray,
    push: Push,
    offset: np.ndarray,
    recovered: float,
    saturation: "Saturation | None" = None,
    open_loop: TrialResult | None = None,
) -> dict:
    """The three trials of one case and what they measure.

    ``open_loop``, the same query's undisturbed trial open loop, is what the
    undisturbed trial of a coupled ``executor`` is compared with.
    """
    layout = scenario.layout

    def error(result: TrialResult) -> float:
        return float(layout.final_point_error(query, result.measured))

    trajectory = model.predict(query)
    reference = executor.run(trajectory, query)
    pushed = executor.run(trajectory, query, push=push)
    extra = {"push_clock_lag_s": clock_lag(executor)}
    if saturation is not None:
        extra.update({f"push_{k}": v for k, v in saturation(push.start).items()})
    started = executor.run(trajectory, query, start_offset=offset)
    deviation = np.linalg.norm(pushed.tip_positions - reference.tip_positions, axis=1)
    if open_loop is not None:
        extra["reference_equals_open_loop"] = bool(
            np.array_equal(reference.joint_positions, open_loop.joint_positions)
            and np.array_equal(reference.measured, open_loop.measured)
        )
    return extra | {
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
        "push_clock_lag_s": quartiles([c.get("push_clock_lag_s") for c in cases]),
        "saturated_cases": int(sum(bool(c.get("push_saturated_until_s")) for c in cases)),
        "saturated_until_s": quartiles([c.get("push_saturated_until_s") for c in cases]),
        "undisturbed_equal_open_loop": int(
            sum(c.get("reference_equals_open_loop", True) for c in cases)
        ),
    }


def _figure(stats: dict, scale: float = 1000.0, unit: str = "mm") -> str:
    if stats["median"] is None:
        return "-"
    return (
        f"{scale * stats['median']:.2f} ({scale * stats['q1']:.2f}-{scale * stats['q3']:.2f}) "
        f"{unit}"
    )


def table(summaries: dict[str, dict]) -> str:
    """The summaries, one per coupling, as a Markdown table (median (q1-q3), counts)."""
    names = list(summaries)
    figures = [
        ("undisturbed final error", "reference_error_m", 1000.0, "mm"),
        ("pushed final error", "push_error_m", 1000.0, "mm"),
        ("pushed / undisturbed", "push_error_ratio", 1.0, ""),
        ("pushed - undisturbed", "push_error_change_m", 1e6, "um"),
        ("peak deviation of the tip", "peak_deviation_m", 1000.0, "mm"),
        ("recovery time", "recovery_time_s", 1.0, "s"),
        ("clock lag at the end", "push_clock_lag_s", 1.0, "s"),
        ("torque saturated until", "saturated_until_s", 1.0, "s"),
        ("offset-start final error", "offset_error_m", 1000.0, "mm"),
        ("offset / nominal start", "offset_error_ratio", 1.0, ""),
        ("offset - nominal start", "offset_error_change_m", 1e6, "um"),
        ("tip shift of the offset start", "offset_start_tip_shift_m", 1000.0, "mm"),
    ]
    counts = [
        ("pushed >= min deviation", lambda s: s["pushed_enough"]),
        ("never recovered", lambda s: s["never_recovered"]),
        ("push within 2x", lambda s: s["push_within_2x"]),
        ("torque saturated after the push", lambda s: s["saturated_cases"]),
        ("contacts undisturbed/push/offset", lambda s: "/".join(map(str, s["contacts"].values()))),
        ("undisturbed = open loop", lambda s: s["undisturbed_equal_open_loop"]),
        ("offset within 2x", lambda s: s["offset_within_2x"]),
    ]
    lines = ["| figure | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for label, key, scale, unit in figures:
        cells = [_figure(summaries[name][key], scale, unit) for name in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for label, count in counts:
        cells = [str(count(summaries[name])) for name in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    first = summaries[names[0]]
    lines.append(f"\n{first['cases']} cases per coupling (median (q1-q3) over the cases)")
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
    simulation = scenario.simulation
    couplings = list(dict.fromkeys(args.coupling or [simulation.coupling]))
    bound = simulation.coupling_bound if args.coupling_bound is None else args.coupling_bound
    gain = simulation.phase_gain if args.phase_gain is None else args.phase_gain
    scenarios = {c: with_coupling(scenario, c, bound, gain) for c in couplings}
    executors = {c: DrakeExecutor(scenarios[c], pushes=True) for c in couplings}
    saturations = {c: Saturation(scenarios[c], executors[c]) for c in couplings}
    open_loop = DrakeExecutor(with_coupling(scenario, "open_loop", 1.0, 0.0))
    trial = open_loop.trial_diagram
    n_dof = trial.plant.num_positions(trial.robot)
    cases: dict[str, list[dict]] = {c: [] for c in couplings}
    for index in range(args.runs):
        output = execute_run(RunSpec(scenario, index, args.seed, trials, args.queries))
        queries = np.asarray(output["record"]["queries"], dtype=float)
        for k, query in enumerate(queries):
            offset = args.offset * offset_signs(args.seed, index, k, n_dof)
            plain = open_loop.run(output["model"].predict(query), query)
            for c in couplings:
                case = measure_case(
                    scenarios[c],
                    executors[c],
                    output["model"],
                    query,
                    push,
                    offset,
                    args.recovered,
                    saturations[c],
                    plain,
                )
                case.update(run=index, query_index=k)
                cases[c].append(case)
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
        "coupling_bound": bound,
        "phase_gain": gain,
        "couplings": {
            c: {"summary": summarize(cases[c], args.min_deviation), "cases": cases[c]}
            for c in couplings
        },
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
    parser.add_argument(
        "--coupling",
        nargs="+",
        choices=COUPLINGS,
        default=None,
        help="couplings of the DS state to the robot state, each run on every case "
        "(default: the scenario's simulation.coupling)",
    )
    parser.add_argument(
        "--coupling-bound", type=float, default=None, help="[rad or m]; default: the scenario's"
    )
    parser.add_argument(
        "--phase-gain", type=float, default=None, help="[1/rad or 1/m]; default: the scenario's"
    )
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args(argv)
    result = run(args)
    print(table({c: entry["summary"] for c, entry in result["couplings"].items()}))
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.output, result)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
