"""Cost of one exploration proposal of every built-in strategy, on the WAM's dimensions.

Each strategy is built by :func:`tpdrake.learner.scenario_strategy` (the
registry's :func:`tpdrake.numerics.exploration.make_strategy` with the ``wam``
scenario's ``exploration.strategies``) on a synthetic context with the WAM's
sizes (:func:`tpdrake.learner.exploration_context`): 10 demonstrated targets left and right of the
pillar (Np = 3), the query mixture fitted to them (2 components, as the
scenario), and task vectors of N_t = 30 (K = 3 over [t, q1..q4]) that are a
smooth function of the targets. The strategy is then driven through
``--trials`` trials (propose, a synthetic measurement a few millimetres off
the query, observe; each trial adds a task vector to the dataset) and one
``propose`` is timed ``--repeats`` times on that state (``time.perf_counter``;
median and best). ``reachable`` is a cheap numpy test of the pillar's
footprint, so the time is the strategy's own computation (the WAM's Drake IK
check is the caller's cost, one call per proposal when the first choice is
reachable). BLAS runs on one thread (``threadpoolctl``), as in a campaign
worker: on 2 shared cores its threads only add contention to these small
products. The aim: under 5 ms per proposal with 100 trials, small beside
one simulated trial.

Usage::

    python scripts/bench_exploration.py [--trials 100] [--repeats 50] [--quick]
"""

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

AIM_MS = 5.0
"""Per-proposal budget [ms]."""


def pillar_reachable(task_params: np.ndarray) -> np.ndarray:
    """Targets outside the pillar's footprint grown by 5 cm (|y| > 0.1 m or x outside 0.35-0.65)."""
    x, y = task_params[:, 0], task_params[:, 1]
    return ~((np.abs(y) < 0.1) & (x > 0.35) & (x < 0.65))


def trajectory_vectors(task_params: np.ndarray, n_traj: int) -> np.ndarray:
    """A smooth, non-linear stand-in for x[t] given x[p], shape (N, n_traj)."""
    frequencies = np.arange(1, n_traj + 1)[:, None] * np.array([[1.0, 0.7, 0.4]])
    return np.sin(task_params @ frequencies.T)


def synthetic_context(scenario, rng: np.random.Generator, n_traj: int = 30):
    """A WAM-sized ExplorationContext and its growing list of dataset rows."""
    from tpdrake.learner import exploration_context, fit_query_mixture

    config = scenario.demonstrations.planner
    count = scenario.demonstrations.count
    side = np.where(np.arange(count) < count // 2, 1.0, -1.0)
    demos = np.column_stack(
        [
            rng.uniform(*config.target_x, count),
            side * rng.uniform(*config.target_abs_y, count),
            rng.uniform(*config.target_z, count),
        ]
    )
    mixture = fit_query_mixture(demos, scenario, rng)
    rows = list(np.hstack([trajectory_vectors(demos, n_traj), demos]))
    context = exploration_context(
        scenario, demos, mixture, n_traj, lambda: np.asarray(rows), pillar_reachable
    )
    return context, rows


def bench_strategy(name: str, *, trials: int, repeats: int, seed: int = 0) -> dict:
    """Times of one proposal of strategy ``name`` after ``trials`` trials [s]."""
    from tpdrake.config import load_scenario
    from tpdrake.learner import scenario_strategy

    scenario = load_scenario("wam")
    scenario.exploration.strategy = name
    rng = np.random.default_rng(seed)
    context, rows = synthetic_context(scenario, rng)
    strategy = scenario_strategy(scenario, context)
    for _ in range(trials):
        query = strategy.propose(rng)
        measured = query + rng.normal(0.0, 0.005, size=query.shape)
        rows.append(
            np.concatenate([trajectory_vectors(measured[None], context.n_traj)[0], measured])
        )
        strategy.observe(query, measured, True)
    times = []
    for repeat in range(repeats):
        timing_rng = np.random.default_rng(1000 + repeat)
        start = time.perf_counter()
        strategy.propose(timing_rng)
        times.append(time.perf_counter() - start)
    return {
        "name": name,
        "trials": trials,
        "median_s": float(np.median(times)),
        "best_s": float(np.min(times)),
    }


def run(*, trials: int, repeats: int) -> list[dict]:
    """One row per built-in strategy."""
    from tpdrake.numerics.exploration import STRATEGY_NAMES

    return [bench_strategy(name, trials=trials, repeats=repeats) for name in STRATEGY_NAMES]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=100, help="trials gathered before timing")
    parser.add_argument("--repeats", type=int, default=50, help="timed proposals per strategy")
    parser.add_argument("--quick", action="store_true", help="10 trials, 3 repeats (for tests)")
    args = parser.parse_args(argv)
    trials, repeats = (10, 3) if args.quick else (args.trials, args.repeats)
    with threadpool_limits(limits=1):
        rows = run(trials=trials, repeats=repeats)
    print(f"One proposal after {trials} trials (WAM sizes, Np = 3, N_t = 30), {repeats} repeats")
    print("| strategy | median [ms] | best [ms] | under 5 ms |")
    print("|---|---|---|---|")
    for row in rows:
        median_ms = 1000.0 * row["median_s"]
        verdict = "yes" if median_ms < AIM_MS else "no"
        print(f"| {row['name']} | {median_ms:.3f} | {1000.0 * row['best_s']:.3f} | {verdict} |")


if __name__ == "__main__":
    main()
