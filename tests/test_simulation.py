"""Trials in Drake: the DS-GMR system against the numpy rollout, the executor's
tracking, gravity compensation, determinism, context reuse and diagnostics.

References are independent of the code under test: the numpy rollout
(:meth:`TrajectoryModel.rollout`) for the desired state, the plant's own
gravity forces (``CalcGravityGeneralizedForces``, not the InverseDynamics
system) for the PD sag, joint positions re-checked against the limits here.
"""

import dataclasses
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tpdrake.demonstrations import Demonstrations, generate_reaching
from tpdrake.learner import encode, spring_damper_of
from tpdrake.scenario import BoxObstacle, Scenario, load_scenario
from tpdrake.simulation import DrakeExecutor, TrialResult
from tpdrake.systems import DsGmrSystem
from tpdrake.trajectory import TrajectoryModel

SCRIPTS_DIR = Path(__file__).resolve().parent.parent / "scripts"

ROLLOUT_TOLERANCE = 1e-12
"""Drake's DS-GMR state vs the numpy rollout [rad or m]: the same ZOH step, rounding only."""

TRACKING_BOUND = 2e-3
"""Largest tip deviation from the desired position during a reaching motion [m]
(PD 2500/100 on 1 kg; about 0.8 mm measured on the full-length demonstration)."""

SETTLED_BOUND = 1e-4
"""Tip deviation from the desired position after the 0.5 s settle [m] (about 1.5 um measured)."""

HOLD_BOUND = 1e-3
"""Tip drift of a held WAM posture with gravity compensation [m] (0.0 measured)."""


def shortened(scenario: Scenario, n_samples: int) -> Scenario:
    """A copy whose motion lasts ``(n_samples - 1) dt`` (plus the settle)."""
    return scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, n_samples=n_samples)
    )


def reaching_demos(scenario: Scenario, seed: int = 7) -> Demonstrations:
    return generate_reaching(scenario.demonstrations, np.random.default_rng(seed))


@pytest.fixture(scope="module")
def reaching() -> Scenario:
    """Reaching with 60-sample motions: 0.59 s + 0.5 s settle per trial."""
    return shortened(load_scenario("reaching"), 60)


@pytest.fixture(scope="module")
def reaching_models(reaching) -> tuple[list[TrajectoryModel], np.ndarray]:
    """The models of the 12 demonstrations and their task parameters (12, 6)."""
    demos = reaching_demos(reaching)
    encoded = encode(demos, reaching)
    return [encoded.model(i) for i in range(demos.n_demos)], demos.task_params


@pytest.fixture(scope="module")
def reaching_executor(reaching) -> DrakeExecutor:
    return DrakeExecutor(reaching)


@pytest.fixture(scope="module")
def wam() -> Scenario:
    """The WAM with 60-sample motions (1.09 s per trial)."""
    return shortened(load_scenario("wam"), 60)


def assert_same_result(first: TrialResult, second: TrialResult) -> None:
    """Bit-for-bit equal trials."""
    for name in ("measured", "times", "tip_positions", "joint_positions"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name), err_msg=name)
    assert first.diagnostics.as_dict() == second.diagnostics.as_dict()


# --- The DS-GMR system alone against the numpy rollout ---------------------------------


@pytest.mark.parametrize("period", [0.001, 0.01])
def test_ds_gmr_simulation_equals_numpy_rollout(reaching, reaching_models, period):
    """Every step of a Drake simulation of the system alone equals the numpy rollout."""
    models, task_params = reaching_models
    model, start = models[3], task_params[3, :3]
    spring_damper = spring_damper_of(reaching)
    builder = DiagramBuilder()
    system = builder.AddNamedSystem("ds_gmr", DsGmrSystem(3, spring_damper, period))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = system.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    duration = reaching.duration + reaching.simulation.settle
    system.SetModel(context, model, duration, hold_after=reaching.duration)
    system.SetSpringDamperState(context, start)
    simulator.Initialize()

    times, positions, velocities = model.rollout(
        spring_damper, start, duration, period, hold_after=reaching.duration
    )
    expected = np.hstack([positions, velocities])
    port = system.get_desired_state_output_port()
    np.testing.assert_array_equal(port.Eval(context), expected[0])
    # AdvanceTo(t_k) from an earlier time leaves the state x_k: the update at t_k
    # is still pending (a second AdvanceTo(t_k) would apply it). Every 10 ms:
    stride = max(1, round(0.01 / period))
    steps = sorted({*range(stride, times.size, stride), times.size - 1})
    for k in steps:
        simulator.AdvanceTo(times[k])
        np.testing.assert_allclose(port.Eval(context), expected[k], rtol=0, atol=ROLLOUT_TOLERANCE)
    np.testing.assert_allclose(
        context.get_discrete_state(0).get_value(), expected[-1], rtol=0, atol=ROLLOUT_TOLERANCE
    )


def test_ds_gmr_simulation_from_a_later_start_time(reaching, reaching_models):
    """A trial started at context time 3 s runs the model from its time 0."""
    models, task_params = reaching_models
    model, start = models[0], task_params[0, :3]
    spring_damper = spring_damper_of(reaching)
    system = DsGmrSystem(3, spring_damper, 0.01)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    context.SetTime(3.0)
    system.SetModel(context, model, 1.0, start_time=3.0, hold_after=reaching.duration)
    system.SetSpringDamperState(context, start)
    simulator.Initialize()
    simulator.AdvanceTo(4.0)
    _, positions, velocities = model.rollout(
        spring_damper, start, 1.0, 0.01, hold_after=reaching.duration
    )
    np.testing.assert_allclose(
        context.get_discrete_state(0).get_value(),
        np.concatenate([positions[-1], velocities[-1]]),
        rtol=0,
        atol=ROLLOUT_TOLERANCE,
    )


# --- The executor on the reaching task -------------------------------------------------


def test_reaching_tip_follows_the_desired_state():
    """Full-length motion (1.99 s): the point's tip tracks the DS-GMR desired position."""
    scenario = load_scenario("reaching")
    demos = reaching_demos(scenario)
    model = encode(demos, scenario).model(0)
    query = demos.task_params[0]
    executor = DrakeExecutor(scenario)
    result = executor.run(model, query)

    period = executor.trial_diagram.ds_gmr.period
    _, desired, _ = model.rollout(
        spring_damper_of(scenario),
        query[:3],
        executor.duration,
        period,
        hold_after=scenario.duration,
    )
    steps = np.round(result.times / period).astype(int)
    deviation = np.linalg.norm(result.tip_positions - desired[steps], axis=1)
    assert deviation.max() < TRACKING_BOUND
    assert deviation[-1] < SETTLED_BOUND
    assert result.diagnostics.max_tracking_error < TRACKING_BOUND
    # measured = [start, end] of the tip; the start is the query's start point.
    np.testing.assert_allclose(result.measured[:3], query[:3], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result.measured[3:], result.tip_positions[-1])
    assert result.times[-1] == pytest.approx(scenario.duration + scenario.simulation.settle)
    # The desired state read from the diagram at the end is the rollout's last state.
    ds_context = executor.trial_diagram.ds_gmr.GetMyContextFromRoot(
        executor.simulator.get_context()
    )
    np.testing.assert_allclose(
        executor.trial_diagram.ds_gmr.get_desired_state_output_port().Eval(ds_context)[:3],
        desired[-1],
        rtol=0,
        atol=ROLLOUT_TOLERANCE,
    )


def test_execute_returns_the_measurement_and_keeps_the_result(reaching_executor, reaching_models):
    models, task_params = reaching_models
    measured = reaching_executor.execute(models[1], task_params[1])
    assert measured.shape == (6,)
    np.testing.assert_array_equal(reaching_executor.last_result.measured, measured)


def test_tip_path_is_the_forward_kinematics_of_the_trial(reaching_executor, reaching_models):
    models, task_params = reaching_models
    result = reaching_executor.run(models[2], task_params[2])
    np.testing.assert_array_equal(
        reaching_executor.tip_path(result.joint_positions), result.tip_positions
    )
    # point3: the tip is at q.
    np.testing.assert_allclose(result.tip_positions, result.joint_positions, atol=1e-12)


def test_trial_is_deterministic(reaching_executor, reaching_models):
    models, task_params = reaching_models
    first = reaching_executor.run(models[4], task_params[4])
    second = reaching_executor.run(models[4], task_params[4])
    assert_same_result(first, second)


def test_reused_executor_equals_fresh_executors(reaching, reaching_models):
    """20 trials in one executor (reset between them) give what 20 fresh executors give."""
    models, task_params = reaching_models
    trials = [
        (None if i == 13 else models[i % len(models)], task_params[(5 * i + 2) % len(models)])
        for i in range(20)
    ]
    reused = DrakeExecutor(reaching)
    reused_results = [reused.run(model, query) for model, query in trials]
    for (model, query), result in zip(trials, reused_results, strict=True):
        assert_same_result(result, DrakeExecutor(reaching).run(model, query))


# --- Gravity compensation on the WAM ---------------------------------------------------

LOADED_POSTURE = [1.57, 0.8, 0.0, 0.8]
"""Base turned to the side, shoulder 0.8 rad forward: about 11 N·m of gravity on joint 2."""


def hold(scenario: Scenario, posture, compensation: bool) -> tuple[DrakeExecutor, TrialResult]:
    """Run the WAM without a model (the DS-GMR system holds ``posture``)."""
    plant = dataclasses.replace(
        scenario.plant, start_posture=list(posture), gravity_compensation=compensation
    )
    executor = DrakeExecutor(scenario.replace(plant=plant))
    return executor, executor.run(None, np.zeros(3))


@pytest.mark.parametrize("posture", ["scenario", "loaded"])
def test_gravity_compensation_holds_the_posture(wam, posture):
    posture = wam.plant.start_posture if posture == "scenario" else LOADED_POSTURE
    _, result = hold(wam, posture, compensation=True)
    drift = np.linalg.norm(result.tip_positions - result.tip_positions[0], axis=1)
    assert drift.max() < HOLD_BOUND
    np.testing.assert_allclose(result.joint_positions, np.tile(posture, (len(drift), 1)), atol=1e-6)


def test_without_compensation_the_pd_sags_by_gravity_over_kp(wam):
    """No feed-forward: the PD alone holds the arm, deflected by tau_g / Kp per joint.

    Measured at the loaded posture: tip sag 1.2 mm (1.4 mm peak), against 0.0
    with compensation; joint 2 sags 1.07 mrad = 10.7 N·m / 10000 N·m/rad.
    """
    executor, result = hold(wam, LOADED_POSTURE, compensation=False)
    _, compensated = hold(wam, LOADED_POSTURE, compensation=True)
    plant = executor.trial_diagram.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.array(LOADED_POSTURE))
    # Generalized gravity forces tau_g (M v' = tau_g + tau): the PD balances them
    # with Kp (q - q_d) = tau_g at rest.
    gravity_forces = plant.CalcGravityGeneralizedForces(context)
    expected_sag = gravity_forces / np.asarray(wam.plant.kp)
    sag = result.joint_positions[-1] - np.asarray(LOADED_POSTURE)
    np.testing.assert_allclose(sag, expected_sag, rtol=0.01, atol=1e-8)
    tip_sag = np.linalg.norm(result.tip_positions - result.tip_positions[0], axis=1)
    tip_drift = np.linalg.norm(compensated.tip_positions - compensated.tip_positions[0], axis=1)
    assert tip_sag[-1] > 5e-4  # visibly larger than compensated ...
    assert tip_sag[-1] > 10 * tip_drift.max() + 1e-6
    assert tip_sag.max() < 3e-3  # ... but bounded by the stiff PD


# --- Diagnostics -----------------------------------------------------------------------


def with_box(scenario: Scenario, center: np.ndarray, size: float = 0.1) -> Scenario:
    box = BoxObstacle(center=[float(c) for c in center], size=[size] * 3)
    return scenario.replace(plant=dataclasses.replace(scenario.plant, obstacles=[box]))


def test_obstacle_in_the_path_is_reported(reaching, reaching_models):
    models, task_params = reaching_models
    model, query = models[0], task_params[0]
    _, positions, _ = model.rollout(spring_damper_of(reaching), query[:3], reaching.duration, 0.001)
    midway = positions[positions.shape[0] // 2]

    blocked = DrakeExecutor(with_box(reaching, midway)).run(model, query)
    assert blocked.diagnostics.obstacle_contact
    assert blocked.diagnostics.min_obstacle_distance <= 0.0
    assert blocked.diagnostics.as_dict()["obstacle_contact"] is True

    # The same box 0.2 m to the side: no contact, a positive finite distance.
    beside = DrakeExecutor(with_box(reaching, midway + np.array([0.0, 0.2, 0.0]))).run(model, query)
    assert not beside.diagnostics.obstacle_contact
    assert 0.0 < beside.diagnostics.min_obstacle_distance < 0.2
    # The box is collision geometry: it pushes the point off its path (which then
    # slides round the box to the same end point).
    assert blocked.diagnostics.max_tracking_error > 0.05
    assert blocked.diagnostics.max_tracking_error > 10 * beside.diagnostics.max_tracking_error

    free = DrakeExecutor(reaching).run(model, query)
    assert free.diagnostics.min_obstacle_distance == np.inf
    assert free.diagnostics.as_dict()["min_obstacle_distance_m"] is None


def constant_attractor(target) -> TrajectoryModel:
    """One component whose covariance has no time-position coupling: y(t) = target."""
    target = np.asarray(target, dtype=float)
    means = np.concatenate([[0.5], target])[None, :]
    directions = np.zeros_like(means)
    directions[0, 0] = 1.0
    return TrajectoryModel(np.ones(1), means, directions)


def test_joint_limit_hits_are_counted(reaching_executor):
    """The point is pulled to x = 2.5 m, past its 2 m joint limit."""
    start = np.array([1.5, 0.0, 0.1])
    target = np.array([2.5, 0.0, 0.1])
    result = reaching_executor.run(constant_attractor(target), np.concatenate([start, target]))
    upper = reaching_executor.trial_diagram.plant.GetPositionUpperLimits()
    at_limit = np.any(result.joint_positions > upper - 1e-3, axis=1)
    assert upper[0] == 2.0
    assert result.diagnostics.joint_limit_hits == np.count_nonzero(at_limit) > 50
    # Well inside the limits nothing is counted.
    inside = reaching_executor.run(constant_attractor(start), np.concatenate([start, start]))
    assert inside.diagnostics.joint_limit_hits == 0


# --- The benchmark script at a tiny size ------------------------------------------------


def test_bench_drake_script_runs():
    spec = importlib.util.spec_from_file_location("bench_drake", SCRIPTS_DIR / "bench_drake.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rows = module.bench_drake(quick=True, repeats=1)
    assert len(rows) == 3
    for row in rows:
        assert tuple(row) == module.ROW_KEYS == ("name", "ours_s", "baseline_s", "ratio", "note")
        assert row["ours_s"] > 0 and row["baseline_s"] > 0
        assert row["ratio"] == pytest.approx(row["ours_s"] / row["baseline_s"])
    # The C++ replay drives the plant along the same trial (0.0 measured).
    gap = re.search(r"final joint gap (\S+) rad", rows[0]["note"])
    assert gap is not None and float(gap.group(1)) < 1e-9
    assert "benchmark" in module.format_table(rows)
    with pytest.raises(SystemExit) as exit_info:
        module.main(["--repeats", "0"])
    assert exit_info.value.code == 2
