"""Cost of one trial in Drake, measured side by side in one process.

One trial of each built-in scenario (1.99 s of motion + 0.5 s settle at the
plant's 2 ms step) is timed against baselines on the same plant, interleaved
(each round times every function once, so a burst of load on a shared
machine hits all alike), best of ``--repeats`` rounds:

- ``wam trial DrakeExecutor.run vs implicit-PD plant``: the whole trial as
  the learner runs it (reset, simulation, diagnostics from the logged states,
  tip path) against the plant alone advancing the same 2.49 s under Drake's
  PD-controlled actuators (implicit PD, solved by SAP with the step) with
  gravity feed-forward, a C++ ``TrajectorySource`` replaying the same desired
  states. Aims: at most 40 ms, at least 1.8x faster.
- ``<scenario> trial DrakeExecutor.run vs sampled trial``: against a trial
  under Drake's implicit PD (``plant.control: implicit``) whose diagnostics
  are sampled every 10 ms from Python between ``AdvanceTo`` calls
  (:func:`sampled_trial`), the straightforward way to run a trial. Aim for
  the point robot (reaching): at least 2.5x faster.
- ``wam trial AdvanceTo: DS-GMR LeafSystem vs C++ TrajectorySource``: the
  cost of the Python DS-GMR system in the trial's ``AdvanceTo`` (both with
  the explicit PD and the loggers). Aim: a slowdown of at most 1.3.
- ``attractor per step``: the table lookup of the DS-GMR system against the
  model's GMR in time for one time.

``ratio`` is ours / baseline. ``--profile`` also prints where the time of a
trial goes: a breakdown of ``AdvanceTo`` (the plant alone under each
control law, then the DS-GMR system and the loggers added) and of the
diagnostics, and a cProfile of ``DrakeExecutor.run``.

Usage::

    python scripts/bench_drake.py [--quick] [--repeats N] [--profile]
"""

import argparse
import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

ROW_KEYS = ("name", "ours_s", "baseline_s", "ratio", "note", "aim")
"""Keys of every row :func:`bench_drake` returns (times in seconds, ratio = ours / baseline;
``aim`` says what the row must reach and whether it did, or is empty)."""

TRIAL_TIME_AIM = 0.040  # a WAM trial through DrakeExecutor.run, at most [s]
IMPLICIT_SPEEDUP_AIM = 1.8  # implicit-PD plant time / our WAM trial time, at least
POINT_SPEEDUP_AIM = 2.5  # the sampled reaching trial / ours, at least
DS_GMR_SLOWDOWN_AIM = 1.3  # DS-GMR trial AdvanceTo / C++ replay AdvanceTo, at most
SAMPLE_PERIOD = 0.01  # period of the sampled trial's Python diagnostics [s]


def wam_model(scenario):
    """A WAM trajectory model: two minimum-jerk joint-space reaches, encoded (K of the scenario).

    Independent of the planner: the first reach turns the base by +0.6 rad and
    lowers the arm; the second mirrors it. Returns the first one's model.
    """
    from tpdrake.learner import encode
    from tpdrake.numerics.demonstrations import Demonstrations, minimum_jerk

    config = scenario.demonstrations
    t = config.dt * np.arange(config.n_samples)
    start = np.asarray(scenario.plant.start_posture, dtype=float)
    goals = start + np.array([[0.6, 0.4, 0.3, -0.5], [-0.6, 0.4, -0.3, -0.5]])
    phase = minimum_jerk(t / t[-1])
    positions = start[None, None, :] + (goals - start)[:, None, :] * phase[None, :, None]
    demos = Demonstrations(t=t, positions=positions, task_params=goals[:, :3])
    return encode(demos, scenario).model(0)


def reaching_model(scenario):
    """A reaching trajectory model (the first of 12 minimum-jerk demonstrations, seed 7)
    and its task parameters (6,)."""
    from tpdrake.learner import encode, reaching_demonstrations

    demos = reaching_demonstrations(scenario.demonstrations, np.random.default_rng(7))
    return encode(demos, scenario).model(0), demos.task_params[0]


def with_control(scenario, control: str):
    """A copy of ``scenario`` under the joint PD law ``control`` ("explicit" or "implicit")."""
    return scenario.replace(plant=dataclasses.replace(scenario.plant, control=control))


def build_replay_diagram(
    scenario,
    desired_times: np.ndarray,
    desired_states: np.ndarray,
    loggers: bool = False,
):
    """The trial's plant and joint control, a C++ TrajectorySource replaying ``desired_states``.

    The plant and the control law (``scenario.plant.control``) are those of
    :func:`tpdrake.drake.diagrams.build_trial_diagram`; only the DS-GMR system is
    replaced (and, unless ``loggers``, the state loggers left out).

    Parameters
    ----------
    desired_times : array, shape (T,)
    desired_states : array, shape (T, 2 n_dof)
        ``[q_d; v_d]`` at each time, joined by a first-order hold.

    Returns
    -------
    diagram, plant, robot
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from tpdrake.drake.diagrams import add_explicit_control, add_implicit_control, add_plant

    builder = DiagramBuilder()
    plant, _, robot = add_plant(builder, scenario)
    trajectory = PiecewisePolynomial.FirstOrderHold(desired_times, desired_states.T)
    source = builder.AddNamedSystem("replay", TrajectorySource(trajectory))
    desired = source.get_output_port()
    if scenario.plant.control == "explicit":
        add_explicit_control(builder, scenario, plant, robot, desired)
    else:
        add_implicit_control(builder, scenario, plant, robot, desired)
    if loggers:
        time_step = scenario.plant.time_step
        LogVectorOutput(plant.get_state_output_port(robot), builder, time_step)
        LogVectorOutput(desired, builder, time_step)
    diagram = builder.Build()
    diagram.set_name("replay_baseline")
    return diagram, plant, robot


class Replay:
    """A replay diagram in its simulator, reset to the trial's start before each run."""

    def __init__(self, scenario, model, start: np.ndarray, duration: float, loggers=False):
        from pydrake.systems.analysis import Simulator

        from tpdrake.learner import spring_damper_for

        period = scenario.simulation.ds_period or scenario.plant.time_step
        times, positions, velocities = model.rollout(
            spring_damper_for(scenario),
            start,
            duration,
            period,
            hold_after=scenario.duration,
            end_of_motion=scenario.trajectory.end_of_motion,
        )
        self.diagram, self.plant, self.robot = build_replay_diagram(
            scenario, times, np.hstack([positions, velocities]), loggers
        )
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self._default = self.context.Clone()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self._start = start
        self.duration = duration

    def reset(self) -> None:
        self.context.SetTimeStateAndParametersFrom(self._default)
        self.plant.SetPositions(self.plant_context, self.robot, self._start)
        self.plant.SetVelocities(self.plant_context, self.robot, np.zeros(self._start.size))
        self.simulator.Initialize()

    def advance(self) -> None:
        self.simulator.AdvanceTo(self.duration)

    def positions(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context, self.robot)


def sampled_trial(executor, model, task_params: np.ndarray, period: float = SAMPLE_PERIOD):
    """A trial whose diagnostics are sampled every ``period`` from Python between ``AdvanceTo``.

    The straightforward loop, on ``executor``'s diagram: at every sample, forward kinematics of
    the tip, the desired state, joint speeds and limits, and a signed-distance
    query bounded at 0.2 m.

    Returns
    -------
    diagnostics : TrialDiagnostics
        ``joint_limit_hits`` counted like :func:`tpdrake.drake.diagnostics.joint_limit_hits`
        over the samples.
    times : array, shape (S,)
    joint_positions : array, shape (S, n_dof)
    """
    from tpdrake.drake.diagnostics import (
        JOINT_LIMIT_MARGIN,
        OBSTACLE_QUERY_DISTANCE,
        TrialDiagnostics,
        joint_limit_hits,
    )
    from tpdrake.drake.distances import obstacle_distance
    from tpdrake.drake.robots import tip_frame

    executor.reset(model, task_params)
    trial = executor.trial_diagram
    plant, robot = trial.plant, trial.robot
    simulator = executor.simulator
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    ds_context = trial.ds_gmr.GetMyContextFromRoot(simulator.get_context())
    obstacles = executor._obstacle_ids
    tip = tip_frame(plant, executor.scenario.plant, robot)
    duration = executor.duration
    n_samples = round(duration / period)
    times = np.empty(n_samples + 1)
    joints = np.empty((n_samples + 1, plant.num_positions(robot)))
    tips = np.empty((n_samples + 1, 3))
    min_distance, peak_speed, tracking = math.inf, 0.0, 0.0
    desired_port = trial.ds_gmr.get_desired_state_output_port()
    for k in range(n_samples + 1):
        if k > 0:
            simulator.AdvanceTo(min(k * period, duration))
        q = plant.GetPositions(plant_context, robot)
        v = plant.GetVelocities(plant_context, robot)
        times[k] = simulator.get_context().get_time()
        tips[k] = tip.CalcPoseInWorld(plant_context).translation()
        joints[k] = q
        desired = desired_port.Eval(ds_context)
        tracking = max(tracking, float(np.max(np.abs(desired[: q.size] - q))))
        peak_speed = max(peak_speed, float(np.max(np.abs(v))))
        if obstacles:
            distance = obstacle_distance(plant, plant_context, obstacles, OBSTACLE_QUERY_DISTANCE)
            min_distance = min(min_distance, distance)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    diagnostics = TrialDiagnostics(
        min_obstacle_distance=min_distance,
        obstacle_contact=bool(min_distance <= 0.0),
        joint_limit_hits=joint_limit_hits(joints, lower, upper, JOINT_LIMIT_MARGIN),
        peak_joint_speed=peak_speed,
        max_tracking_error=tracking,
    )
    return diagnostics, times, joints


def interleaved(
    functions: Sequence[Callable[[], object]],
    setups: Sequence[Callable[[], object] | None],
    repeats: int,
) -> list[float]:
    """Best wall time [s] of each function over ``repeats`` rounds, each after its setup.

    Every round times each function once (after an untimed setup), so that a
    drifting machine load hits all of them alike. One untimed warm-up round.
    """
    best = [math.inf] * len(functions)
    for round_index in range(repeats + 1):
        for index, (function, setup) in enumerate(zip(functions, setups, strict=True)):
            if setup is not None:
                setup()
            start = time.perf_counter()
            function()
            elapsed = time.perf_counter() - start
            if round_index > 0:
                best[index] = min(best[index], elapsed)
    return best


def per_call_time(function: Callable[[], object], calls: int, repeats: int) -> float:
    """Smallest mean wall time [s] of one call over ``repeats`` batches of ``calls``."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def _row(name: str, ours: float, baseline: float, note: str, aim: str = "") -> dict:
    return {
        "name": name,
        "ours_s": ours,
        "baseline_s": baseline,
        "ratio": ours / baseline,
        "note": note,
        "aim": aim,
    }


def _verdict(met: bool) -> str:
    return "met" if met else "MISSED"


def bench_drake(quick: bool = False, repeats: int | None = None) -> list[dict]:
    """Time a WAM and a reaching trial against their baselines (see the module docstring).

    Parameters
    ----------
    quick : bool
        Fewer repeats (a smoke test; the figures are then noisier).
    repeats : int, optional
        Rounds per timing (default 2 if quick, else 9); the best is kept.

    Returns
    -------
    list of dict
        Rows with the keys :data:`ROW_KEYS`; times in seconds, ratio = ours / baseline.
    """
    from tpdrake.config import load_scenario
    from tpdrake.drake.simulation import DrakeExecutor

    if repeats is None:
        repeats = 2 if quick else 9
    rows = []

    # WAM: ours, the sampled trial, the implicit-PD plant alone and the explicit-PD replay.
    wam = load_scenario("wam")
    model = wam_model(wam)
    query = np.zeros(wam.n_task_params)  # the WAM start does not depend on it
    start = np.asarray(wam.plant.start_posture, dtype=float)
    ours = DrakeExecutor(wam)
    sampled_executor = DrakeExecutor(with_control(wam, "implicit"))
    duration = ours.duration
    implicit = Replay(with_control(wam, "implicit"), model, start, duration)
    explicit = Replay(wam, model, start, duration, loggers=True)
    run_s, sampled_s, implicit_s, advance_s, replay_s = interleaved(
        [
            lambda: ours.run(model, query),
            lambda: sampled_trial(sampled_executor, model, query),
            implicit.advance,
            lambda: ours.simulator.AdvanceTo(duration),
            explicit.advance,
        ],
        [None, None, implicit.reset, lambda: ours.reset(model, query), explicit.reset],
        repeats,
    )
    trial = ours.run(model, query)
    n_steps = round(duration / wam.plant.time_step)
    diagnostics = trial.diagnostics
    speedup = implicit_s / run_s
    rows.append(
        _row(
            "wam trial DrakeExecutor.run vs implicit-PD plant",
            run_s,
            implicit_s,
            f"{duration:.2f} s, {n_steps} plant steps, best of {repeats}; ours: explicit PD, "
            f"DS-GMR LeafSystem, diagnostics from {n_steps + 1} logged states "
            f"({ours.last_distance_queries} distance queries, min obstacle distance "
            f"{diagnostics.min_obstacle_distance:.3f} m); baseline: the plant alone "
            "(PD-controlled actuators + gravity feed-forward, C++ TrajectorySource)",
            f"<= {1e3 * TRIAL_TIME_AIM:.0f} ms: {_verdict(run_s <= TRIAL_TIME_AIM)}; "
            f">= {IMPLICIT_SPEEDUP_AIM}x faster: {_verdict(speedup >= IMPLICIT_SPEEDUP_AIM)}",
        )
    )
    rows.append(
        _row(
            "wam trial DrakeExecutor.run vs sampled trial",
            run_s,
            sampled_s,
            f"sampled: implicit PD, diagnostics every {1e3 * SAMPLE_PERIOD:.0f} ms from Python "
            f"({round(duration / SAMPLE_PERIOD) + 1} samples, FK and signed distance each)",
        )
    )
    final_gap = float(np.max(np.abs(trial.joint_positions[-1] - explicit.positions())))
    slowdown = advance_s / replay_s
    rows.append(
        _row(
            "wam trial AdvanceTo: DS-GMR LeafSystem vs C++ TrajectorySource",
            advance_s,
            replay_s,
            f"both explicit PD with the state loggers; final joint gap {final_gap:.1e} rad",
            f"slowdown <= {DS_GMR_SLOWDOWN_AIM}: {_verdict(slowdown <= DS_GMR_SLOWDOWN_AIM)}",
        )
    )

    # Reaching (the point robot): ours against the sampled trial.
    reaching = load_scenario("reaching")
    point_model, point_query = reaching_model(reaching)
    point = DrakeExecutor(reaching)
    point_sampled = DrakeExecutor(with_control(reaching, "implicit"))
    point_s, point_sampled_s = interleaved(
        [
            lambda: point.run(point_model, point_query),
            lambda: sampled_trial(point_sampled, point_model, point_query),
        ],
        [None, None],
        repeats,
    )
    point_speedup = point_sampled_s / point_s
    rows.append(
        _row(
            "reaching trial DrakeExecutor.run vs sampled trial",
            point_s,
            point_sampled_s,
            f"{point.duration:.2f} s, no obstacle; sampled: implicit PD, diagnostics every "
            f"{1e3 * SAMPLE_PERIOD:.0f} ms from Python",
            f">= {POINT_SPEEDUP_AIM}x faster: {_verdict(point_speedup >= POINT_SPEEDUP_AIM)}",
        )
    )

    # The attractor of one step: GMR in time for one time vs the tabulated lookup.
    ds_gmr = ours.trial_diagram.ds_gmr
    parameters = ds_gmr.GetParameters(ds_gmr.GetMyContextFromRoot(ours.simulator.get_context()))
    step = n_steps // 3
    one_time = np.array([step * ds_gmr.period])
    calls = 2000 if quick else 20000
    table_call = per_call_time(lambda: parameters.attractor(step), calls, repeats)
    gmr_call = per_call_time(lambda: model.time_gmr(one_time), calls, max(1, repeats // 2))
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


def breakdown(repeats: int = 9) -> list[tuple[str, float]]:
    """Where the time of a WAM trial goes: best times [s] of its parts, interleaved.

    ``AdvanceTo`` of the plant alone (desired states replayed in C++) under
    the implicit and the explicit PD, with the loggers, with the DS-GMR
    system instead of the replay (the trial diagram); then the parts of
    ``DrakeExecutor.run`` after the simulation.
    """
    from tpdrake.config import load_scenario
    from tpdrake.drake.diagnostics import trial_diagnostics
    from tpdrake.drake.simulation import DrakeExecutor

    scenario = load_scenario("wam")
    model = wam_model(scenario)
    query = np.zeros(scenario.n_task_params)
    start = np.asarray(scenario.plant.start_posture, dtype=float)
    executor = DrakeExecutor(scenario)
    duration = executor.duration
    implicit = Replay(with_control(scenario, "implicit"), model, start, duration)
    explicit = Replay(scenario, model, start, duration)
    logged = Replay(scenario, model, start, duration, loggers=True)
    advance = interleaved(
        [
            implicit.advance,
            explicit.advance,
            logged.advance,
            lambda: executor.simulator.AdvanceTo(duration),
            lambda: executor.run(model, query),
        ],
        [implicit.reset, explicit.reset, logged.reset, lambda: executor.reset(model, query), None],
        repeats,
    )
    executor.run(model, query)
    _, states, desired = executor._logged_states()
    n_dof = states.shape[1] // 2
    positions = states[:, :n_dof]
    bounds = executor._distance_bound(positions)
    post = interleaved(
        [
            lambda: executor.reset(model, query),
            executor._logged_states,
            lambda: executor._distance_bound(positions),
            lambda: trial_diagnostics(
                positions,
                states[:, n_dof:],
                desired[:, :n_dof],
                executor._lower,
                executor._upper,
                lambda k: executor._obstacle_distance(positions[k]),
                bounds,
                executor._speed_bounds,
            ),
            lambda: executor.tip_path(positions[:: executor._stride]),
        ],
        [None] * 5,
        repeats,
    )
    n_steps = round(duration / scenario.plant.time_step)
    return [
        (f"AdvanceTo, implicit-PD plant alone ({n_steps} steps)", advance[0]),
        ("AdvanceTo, explicit-PD plant alone", advance[1]),
        ("AdvanceTo, explicit-PD plant + the two loggers", advance[2]),
        ("AdvanceTo, the trial diagram (DS-GMR LeafSystem instead of the replay)", advance[3]),
        ("DrakeExecutor.run, the whole trial", advance[4]),
        ("  reset (context, model table, start state, logs)", post[0]),
        ("  read the logs", post[1]),
        ("  distance lower bounds at every logged state", post[2]),
        (f"  diagnostics ({executor.last_distance_queries} distance queries)", post[3]),
        ("  tip path (forward kinematics every 10 ms)", post[4]),
    ]


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width text table."""
    lines = [f"{'benchmark':<66} {'ours':>11} {'baseline':>11} {'ratio':>7}  note"]
    for row in rows:
        aim = f" [aim {row['aim']}]" if row["aim"] else ""
        lines.append(
            f"{row['name']:<66} {_seconds(row['ours_s']):>11} "
            f"{_seconds(row['baseline_s']):>11} {row['ratio']:>7.3g}  {row['note']}{aim}"
        )
    return "\n".join(lines)


def _seconds(value: float) -> str:
    if value >= 0.1:
        return f"{value:.3f} s"
    if value >= 1e-4:
        return f"{value * 1e3:.2f} ms"
    return f"{value * 1e6:.2f} us"


def profile_trial(scenario_name: str = "wam", trials: int = 10, n_lines: int = 14) -> str:
    """cProfile of ``trials`` WAM (or reaching) trials through ``DrakeExecutor.run``.

    The C++ work inside ``AdvanceTo`` (plant, SceneGraph, simulator, loggers)
    is the ``tottime`` of ``run``; the other lines are Python: the DS-GMR
    update, the distance bounds and queries, the diagnostics.
    """
    import cProfile
    import io
    import pstats

    from tpdrake.config import load_scenario
    from tpdrake.drake.simulation import DrakeExecutor

    scenario = load_scenario(scenario_name)
    if scenario_name == "wam":
        model, query = wam_model(scenario), np.zeros(scenario.n_task_params)
    else:
        model, query = reaching_model(scenario)
    executor = DrakeExecutor(scenario)
    executor.run(model, query)
    profiler = cProfile.Profile()
    profiler.runcall(lambda: [executor.run(model, query) for _ in range(trials)])
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(n_lines)
    return stream.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke test)")
    parser.add_argument("--repeats", type=int, help="rounds per timing (best kept)")
    parser.add_argument(
        "--profile",
        action="store_true",
        help="also print the breakdown of a WAM trial and a cProfile of 10 trials",
    )
    args = parser.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        parser.error("--repeats must be >= 1")
    print(format_table(bench_drake(quick=args.quick, repeats=args.repeats)))
    if args.profile:
        print()
        for name, seconds in breakdown(args.repeats or (2 if args.quick else 9)):
            print(f"{name:<74} {_seconds(seconds):>10}")
        print()
        print(profile_trial("wam", trials=2 if args.quick else 10))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
