"""Cost of the DS-GMR LeafSystem in a WAM trial, against Drake's C++ TrajectorySource.

One WAM trial (scenario ``wam`` defaults: 1.99 s of motion + 0.5 s settle,
1 ms plant) is simulated twice in one process, on the same plant with the same
PD gains and gravity compensation:

- ours: the trial diagram of :func:`tpdrake.diagrams.build_trial_diagram`,
  whose desired state comes from the Python :class:`~tpdrake.systems.DsGmrSystem`
  (one discrete update per plant step);
- baseline: a second diagram in which a C++ ``TrajectorySource`` replays the
  same desired states ``[q_d; v_d]`` (a first-order hold through the numpy
  rollout of the same model, sampled at the plant period).

Only ``simulator.AdvanceTo(duration)`` is timed, after identical resets, best
of several repeats. A second row times the whole :meth:`DrakeExecutor.run`
(which adds the 10 ms diagnostic samples: forward kinematics, signed
distances), and a third the attractor of one step: the model's GMR in time
evaluated for one time against the lookup in the per-model table the system
uses. ``ratio`` is ours / baseline.

Usage::

    python scripts/bench_drake.py [--quick] [--repeats N] [--profile]
"""

import argparse
import time
from collections.abc import Callable

import numpy as np

ROW_KEYS = ("name", "ours_s", "baseline_s", "ratio", "note")
"""Keys of every row :func:`bench_drake` returns (times in seconds, ratio = ours / baseline)."""


def wam_model(scenario):
    """A WAM trajectory model: two minimum-jerk joint-space reaches, encoded (K of the scenario).

    Independent of the planner: the first reach turns the base by +0.6 rad and
    lowers the arm; the second mirrors it. Returns the first one's model.
    """
    from tpdrake.demonstrations import Demonstrations, minimum_jerk
    from tpdrake.learner import encode

    config = scenario.demonstrations
    t = config.dt * np.arange(config.n_samples)
    start = np.asarray(scenario.plant.start_posture, dtype=float)
    goals = start + np.array([[0.6, 0.4, 0.3, -0.5], [-0.6, 0.4, -0.3, -0.5]])
    phase = minimum_jerk(t / t[-1])
    positions = start[None, None, :] + (goals - start)[:, None, :] * phase[None, :, None]
    demos = Demonstrations(t=t, positions=positions, task_params=goals[:, :3])
    return encode(demos, scenario).model(0)


def build_replay_diagram(scenario, desired_times: np.ndarray, desired_states: np.ndarray):
    """The trial's plant driven by a C++ TrajectorySource replaying ``desired_states``.

    Parameters
    ----------
    desired_times : array, shape (T,)
    desired_states : array, shape (T, 2 n_dof)
        ``[q_d; v_d]`` at each time, joined by a first-order hold.

    Returns
    -------
    diagram, plant, robot
    """
    from pydrake.systems.controllers import InverseDynamics
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from tpdrake.diagrams import add_plant

    builder = DiagramBuilder()
    plant, _, robot = add_plant(builder, scenario)
    trajectory = PiecewisePolynomial.FirstOrderHold(desired_times, desired_states.T)
    source = builder.AddNamedSystem("replay", TrajectorySource(trajectory))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(robot))
    # Gravity feed-forward exactly as in build_trial_diagram.
    if scenario.plant.gravity_compensation:
        compensation = builder.AddNamedSystem(
            "gravity_compensation",
            InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
        )
        builder.Connect(
            plant.get_state_output_port(robot), compensation.get_input_port_estimated_state()
        )
        actuation_map = builder.AddNamedSystem(
            "actuation_map", MatrixGain(plant.MakeActuationMatrix().T)
        )
        builder.Connect(
            compensation.get_output_port_generalized_force(), actuation_map.get_input_port()
        )
        builder.Connect(actuation_map.get_output_port(), plant.get_actuation_input_port(robot))
    diagram = builder.Build()
    diagram.set_name("replay_baseline")
    return diagram, plant, robot


def timed(function: Callable[[], object], setup: Callable[[], object] | None = None) -> float:
    """Wall time [s] of one ``function()``, after an untimed ``setup()``."""
    if setup is not None:
        setup()
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def per_call_time(function: Callable[[], object], calls: int, repeats: int) -> float:
    """Smallest mean wall time [s] of one call over ``repeats`` batches of ``calls``."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def _row(name: str, ours: float, baseline: float, note: str) -> dict:
    return {
        "name": name,
        "ours_s": ours,
        "baseline_s": baseline,
        "ratio": ours / baseline,
        "note": note,
    }


def bench_drake(quick: bool = False, repeats: int | None = None) -> list[dict]:
    """Time the DS-GMR LeafSystem against a C++ TrajectorySource in one WAM trial.

    Parameters
    ----------
    quick : bool
        Fewer repeats (a smoke test; the figures are then noisier).
    repeats : int, optional
        Repeats per timing (default 2 if quick, else 7); the best is kept.

    Returns
    -------
    list of dict
        Rows ``{"name", "ours_s", "baseline_s", "ratio", "note"}``; times in
        seconds, ratio = ours / baseline.
    """
    from pydrake.systems.analysis import Simulator

    from tpdrake.learner import spring_damper_of
    from tpdrake.scenario import load_scenario
    from tpdrake.simulation import DrakeExecutor

    if repeats is None:
        repeats = 2 if quick else 7
    scenario = load_scenario("wam")
    model = wam_model(scenario)
    query = np.zeros(scenario.n_task_params)  # the WAM start does not depend on it
    start = np.asarray(scenario.plant.start_posture, dtype=float)

    # Ours: the trial diagram with the DS-GMR LeafSystem.
    executor = DrakeExecutor(scenario)
    duration = executor.duration
    ours_simulator = executor.simulator
    ours_trial = executor.trial_diagram
    ours_plant_context = ours_trial.plant.GetMyContextFromRoot(ours_simulator.get_context())

    # Baseline: the same plant, the same desired states from a C++ TrajectorySource.
    period = ours_trial.ds_gmr.period
    times, positions, velocities = model.rollout(
        spring_damper_of(scenario), start, duration, period, hold_after=scenario.duration
    )
    diagram, plant, robot = build_replay_diagram(
        scenario, times, np.hstack([positions, velocities])
    )
    replay_simulator = Simulator(diagram)
    replay_context = replay_simulator.get_mutable_context()
    replay_default = replay_context.Clone()
    replay_plant_context = plant.GetMyMutableContextFromRoot(replay_context)

    def reset_replay() -> None:
        replay_context.SetTimeStateAndParametersFrom(replay_default)
        plant.SetPositions(replay_plant_context, robot, start)
        plant.SetVelocities(replay_plant_context, robot, np.zeros(start.size))
        replay_simulator.Initialize()

    def advance_ours() -> None:
        ours_simulator.AdvanceTo(duration)

    def advance_replay() -> None:
        replay_simulator.AdvanceTo(duration)

    def reset_ours() -> None:
        executor.reset(model, query)

    # Interleaved, so that a drifting machine load hits both alike; best of the repeats.
    ours_best = baseline_best = float("inf")
    for _ in range(repeats):
        ours_best = min(ours_best, timed(advance_ours, reset_ours))
        baseline_best = min(baseline_best, timed(advance_replay, reset_replay))
    final_gap = float(
        np.max(
            np.abs(
                ours_trial.plant.GetPositions(ours_plant_context, ours_trial.robot)
                - plant.GetPositions(replay_plant_context, robot)
            )
        )
    )
    n_steps = round(duration / scenario.plant.time_step)
    rows = [
        _row(
            "wam trial AdvanceTo: DS-GMR LeafSystem vs C++ TrajectorySource",
            ours_best,
            baseline_best,
            f"{duration:.2f} s, {n_steps} plant steps, best of {repeats}; "
            f"final joint gap {final_gap:.1e} rad",
        )
    ]

    # The whole trial as the learner runs it (diagnostic samples every 10 ms).
    run_best = min(timed(lambda: executor.run(model, query)) for _ in range(repeats))
    n_samples = round(duration / 0.01) + 1
    rows.append(
        _row(
            "wam trial DrakeExecutor.run vs C++ TrajectorySource AdvanceTo",
            run_best,
            baseline_best,
            f"run adds reset + {n_samples} diagnostic samples (FK, signed distance); "
            f"min obstacle distance {executor.last_result.diagnostics.min_obstacle_distance:.3f} m",
        )
    )

    # The attractor of one step: GMR in time for one time vs the tabulated lookup.
    parameters = ours_trial.ds_gmr.GetParameters(
        ours_trial.ds_gmr.GetMyContextFromRoot(ours_simulator.get_context())
    )
    gmr = model.time_gmr
    step = n_steps // 3
    one_time = np.array([step * period])
    calls = 2000 if quick else 20000
    table_call = per_call_time(lambda: parameters.attractor(step), calls, repeats)
    gmr_call = per_call_time(lambda: gmr(one_time), calls, max(1, repeats // 2))
    rows.append(
        _row(
            "attractor per step: table lookup vs TimeGMR(one time)",
            table_call,
            gmr_call,
            f"K = {model.n_components}, n_dof = {model.n_dof}; {calls} calls, "
            f"table of {parameters.attractor_table.shape[0]} steps",
        )
    )
    return rows


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width text table."""
    lines = [f"{'benchmark':<66} {'ours':>11} {'baseline':>11} {'ratio':>7}  note"]
    for row in rows:
        lines.append(
            f"{row['name']:<66} {_seconds(row['ours_s']):>11} "
            f"{_seconds(row['baseline_s']):>11} {row['ratio']:>7.3g}  {row['note']}"
        )
    return "\n".join(lines)


def _seconds(value: float) -> str:
    if value >= 0.1:
        return f"{value:.3f} s"
    if value >= 1e-4:
        return f"{value * 1e3:.2f} ms"
    return f"{value * 1e6:.2f} us"


def profile_trial(n_lines: int = 12) -> str:
    """cProfile of one WAM trial's AdvanceTo.

    The C++ work (plant, SceneGraph, simulator) is the ``tottime`` of the
    ``<lambda>`` line; every other line is a Python callback of the DS-GMR system.
    """
    import cProfile
    import io
    import pstats

    from tpdrake.scenario import load_scenario
    from tpdrake.simulation import DrakeExecutor

    scenario = load_scenario("wam")
    model = wam_model(scenario)
    executor = DrakeExecutor(scenario)
    executor.reset(model, np.zeros(scenario.n_task_params))
    profiler = cProfile.Profile()
    profiler.runcall(lambda: executor.simulator.AdvanceTo(executor.duration))
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(n_lines)
    return stream.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke test)")
    parser.add_argument("--repeats", type=int, help="repeats per timing (best kept)")
    parser.add_argument(
        "--profile", action="store_true", help="also print a cProfile of one DS-GMR trial"
    )
    args = parser.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        parser.error("--repeats must be >= 1")
    print(format_table(bench_drake(quick=args.quick, repeats=args.repeats)))
    if args.profile:
        print(profile_trial())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
