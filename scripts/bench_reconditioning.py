"""Cost of one re-conditioning of the DS-GMR system on the WAM's step-3 model.

The WAM's step-3 model here is fit (``fit_step3``, the scenario's task-model
settings: K*, quadratic inputs) on the task vectors of the WAM's
demonstrations (the planner's, seed ``--seed``): the dimensions of a
campaign's step-3 model (N_t, Np, K*), which set the cost, without the
exploration that a campaign runs first. Timed in one process, interleaved
(each round times every function once, so a burst of load on the shared
machine hits all alike), as the median (q1-q3) over ``--repeats`` rounds of
the mean of ``--calls`` calls:

- ``re-conditioning``: :meth:`DsGmrSystem.Condition`, what the system does
  when its input changes: GMR of the task model at a new query (Eq. 15-17),
  then the attractor table of the new trajectory model over the trial
  (motion + settle at the plant's step);
- ``GMR alone``: ``TaskModel.predict`` (the predictor call of step 3);
- ``update step, model set before`` (the baseline): one update step of
  today's system, simulated alone (``Simulator.AdvanceTo`` by one period);
- ``update step, input unchanged``: the same with the task-parameter input
  (the cached conditioning is reused).

The rate it sustains is ``1 / (re-conditioning + update step)``: how often
per second the input can change while the system still updates every step.

Usage::

    python scripts/bench_reconditioning.py [--repeats N] [--calls N] [--json PATH]
"""

import argparse
import json
import time
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import Simulator

from tpdrake.config import load_scenario
from tpdrake.drake.systems import DsGmrSystem, TaskConditioning
from tpdrake.drake.teachers import make_demonstrations
from tpdrake.files import write_text_atomic
from tpdrake.learner import encode, fit_step3, spring_damper_for


def interleaved(functions: dict[str, Callable[[], object]], calls: int, repeats: int) -> dict:
    """Mean time per call [s] of each function in each of ``repeats`` rounds."""
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            start = time.perf_counter()
            for _ in range(calls):
                function()
            times[name].append((time.perf_counter() - start) / calls)
    return times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21, help="rounds (default 21)")
    parser.add_argument("--calls", type=int, default=50, help="calls per round (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="demonstrations' seed (default 0)")
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)

    scenario = load_scenario("wam")
    rng = np.random.default_rng(args.seed)
    demos = make_demonstrations(scenario, rng)
    encoded = encode(demos, scenario)
    task_model = fit_step3(encoded.task_vectors, encoded, scenario, rng)
    queries = demos.task_params + rng.normal(scale=0.02, size=demos.task_params.shape)

    period = scenario.simulation.ds_period or scenario.plant.time_step
    horizon = scenario.duration + scenario.simulation.settle
    spring_damper = spring_damper_for(scenario)
    conditioning = TaskConditioning(
        task_model, horizon, 0.0, scenario.duration, scenario.trajectory.end_of_motion
    )
    online = DsGmrSystem(scenario.n_dof, spring_damper, period, task_model.n_params)
    online_context = online.CreateDefaultContext()
    online.SetTaskModel(online_context, task_model, *_clock(conditioning))
    online.get_task_params_input_port().FixValue(online_context, queries[0])
    today = DsGmrSystem(scenario.n_dof, spring_damper, period)
    today_context = today.CreateDefaultContext()
    today.SetModel(today_context, task_model.predict(queries[0]), *_clock(conditioning))
    cycle = iter(np.resize(np.arange(len(queries)), 10**7))

    functions = {
        "re-conditioning": lambda: online.Condition(conditioning, queries[next(cycle)]),
        "GMR alone": lambda: task_model.predict(queries[next(cycle)]),
        "update step, model set before": _stepper(today, today_context, period, horizon),
        "update step, input unchanged": _stepper(online, online_context, period, horizon),
    }
    times = interleaved(functions, args.calls, args.repeats)
    rows = {}
    for name, samples in times.items():
        q1, median, q3 = np.percentile(1e6 * np.array(samples), [25, 50, 75])
        rows[name] = {"median_us": median, "q1_us": q1, "q3_us": q3}
    baseline = rows["update step, model set before"]["median_us"]
    recondition = rows["re-conditioning"]["median_us"]
    rate = 1e6 / (recondition + baseline)
    summary = {
        "scenario": scenario.name,
        "model": {
            "n_components": task_model.mixture.n_components,
            "n_traj": task_model.n_traj,
            "n_params": task_model.n_params,
            "input_features": task_model.input_features,
            "table_steps": round(horizon / period) + 1,
        },
        "repeats": args.repeats,
        "calls": args.calls,
        "times": rows,
        "reconditioning_over_update_step": recondition / baseline,
        "sustained_rate_hz": rate,
        "plant_rate_hz": 1.0 / scenario.plant.time_step,
    }
    print(
        f"{scenario.name}: step-3 model K* = {task_model.mixture.n_components}, "
        f"N_t = {task_model.n_traj}, Np = {task_model.n_params} "
        f"({task_model.input_features} inputs), table of {summary['model']['table_steps']} steps"
    )
    for name, row in rows.items():
        print(f"  {name:32s} {row['median_us']:9.1f} us ({row['q1_us']:.1f}-{row['q3_us']:.1f})")
    print(
        f"  re-conditioning / update step: {recondition / baseline:.1f}x; sustains "
        f"{rate:.0f} changes/s with an update every step (plant: {summary['plant_rate_hz']:.0f} Hz)"
    )
    if args.json:
        write_text_atomic(args.json, json.dumps(summary, indent=2) + "\n")
    return summary


def _stepper(system: DsGmrSystem, context, period: float, horizon: float) -> Callable[[], None]:
    """One simulated update step of ``system`` alone, restarting within the attractor table."""
    simulator = Simulator(system, context)
    simulator.Initialize()

    def step() -> None:
        if context.get_time() + period > horizon:
            context.SetTime(0.0)
            simulator.Initialize()
        simulator.AdvanceTo(context.get_time() + period)

    return step


def _clock(conditioning: TaskConditioning) -> tuple:
    return (
        conditioning.horizon,
        conditioning.start_time,
        conditioning.hold_after,
        conditioning.end_of_motion,
    )


if __name__ == "__main__":
    main()
