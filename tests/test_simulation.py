"""Trials in Drake: the DS-GMR system against the numpy rollout, the executor's
tracking, the control law, gravity compensation, determinism, context reuse and
the diagnostics from logged states.

References are independent of the code under test: the numpy rollout
(:meth:`TrajectoryModel.rollout`) for the desired state, the plant's own
gravity forces (``CalcGravityGeneralizedForces``, not the controller) for the
PD sag, the linearised closed loop of the explicit PD built here from the
plant's mass matrix, joint positions re-checked against the limits here,
signed distances queried at every logged state here, and diagnostics sampled
every 10 ms from Python (``scripts/bench_drake.py``, ``sampled_trial``).
"""

import dataclasses
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tpdrake.campaign.run import contact_filter
from tpdrake.config import BoxObstacle, Scenario, load_scenario
from tpdrake.drake.diagnostics import joint_limit_hits, min_obstacle_distance, trial_diagnostics
from tpdrake.drake.robots import robot_plant
from tpdrake.drake.simulation import DrakeExecutor, TrialResult
from tpdrake.drake.systems import DsGmrSystem
from tpdrake.learner import (
    Trial,
    TrialOutcome,
    encode,
    reaching_demonstrations,
    spring_damper_for,
)
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.trajectory import TrajectoryModel
from tpdrake.resources import builtin_scenarios

SCRIPTS_DIR = Path(__file__).resolve().parent.parent / "scripts"


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench_drake = load_script("bench_drake")

ROLLOUT_TOLERANCE = 1e-12
"""Drake's DS-GMR state vs the numpy rollout [rad or m]: the same ZOH step, rounding only."""

TRACKING_BOUND = 2e-3
"""Largest tip deviation from the desired position during a reaching motion [m]
(PD 2500/100 on 1 kg: stiff enough to follow the attractor within a few tenths of this)."""

SETTLED_BOUND = 1e-4
"""Tip deviation from the desired position after the 0.5 s settle [m] (the PD has converged)."""


def shortened(scenario: Scenario, n_samples: int) -> Scenario:
    """A copy whose motion lasts ``(n_samples - 1) dt`` (plus the settle)."""
    return scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, n_samples=n_samples)
    )


def reaching_demos(scenario: Scenario, seed: int = 7) -> Demonstrations:
    return reaching_demonstrations(scenario.demonstrations, np.random.default_rng(seed))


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
    spring_damper = spring_damper_for(reaching)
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
    spring_damper = spring_damper_for(reaching)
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
        spring_damper_for(scenario),
        query[:3],
        executor.duration,
        period,
        hold_after=scenario.duration,
        end_of_motion=scenario.trajectory.end_of_motion,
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


def test_execute_returns_the_measurement_with_its_diagnostics(reaching_executor, reaching_models):
    models, task_params = reaching_models
    outcome = reaching_executor.execute(models[1], task_params[1])
    assert isinstance(outcome, TrialOutcome) and outcome.measured.shape == (6,)
    assert not hasattr(reaching_executor, "last_result")  # no side channel
    # Reaching (start in the task parameters): the tip's first and last sample.
    tips = outcome.tip_positions
    np.testing.assert_array_equal(outcome.measured, np.concatenate([tips[0], tips[-1]]))
    assert outcome.diagnostics.failure == "" and not outcome.diagnostics.failed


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


# --- The control law: explicit PD at the 2 ms step, gravity fed forward --------------

LOADED_POSTURE = [1.57, 0.8, 0.0, 0.8]
"""Base turned to the side, shoulder 0.8 rad forward: about 11 N·m of gravity on joint 2."""

STEP = np.array([0.3, 0.3, 0.3, -0.3])
"""A step of the attractor from the WAM's start posture [rad]."""

STEP_TRACKING_BOUND = {"explicit": 8e-3, "implicit": 9.5e-3}
"""Largest |q_d - q| while the WAM follows the DS-GMR response to STEP within 1 s
[rad], libbarrett's gains; the implicit PD lags one step more than the explicit one."""

SETTLED_JOINT_BOUND = 2e-5
"""|q - target| 0.5 s after the 1 s motion [rad]: the spring-damper's own lag behind
the attractor, which the PD follows."""


def with_plant(scenario: Scenario, **changes) -> Scenario:
    return scenario.replace(plant=dataclasses.replace(scenario.plant, **changes))


def hold(scenario: Scenario, posture, compensation: bool) -> tuple[DrakeExecutor, TrialResult]:
    """Run the WAM without a model (the DS-GMR system holds ``posture``)."""
    held = with_plant(scenario, start_posture=list(posture), gravity_compensation=compensation)
    executor = DrakeExecutor(held)
    return executor, executor.run(None, np.zeros(3))


def closed_loop_spectral_radius(plant, posture, kp, kd, time_step: float) -> float:
    """Spectral radius of the explicit PD's closed loop at ``posture``, linearised.

    Gravity is compensated and the velocity small, so one plant step is
    ``v+ = v + h M^-1 (-Kp e - Kd v)``, ``e+ = e + h v+`` (semi-implicit Euler).
    """
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(posture, dtype=float))
    inverse_mass = np.linalg.inv(plant.CalcMassMatrix(context))
    h, identity = time_step, np.eye(len(kp))
    stiffness = h * inverse_mass @ np.diag(kp)
    damping = h * inverse_mass @ np.diag(kd)
    transition = np.block(
        [[identity - h * stiffness, h * (identity - damping)], [-stiffness, identity - damping]]
    )
    return float(np.abs(np.linalg.eigvals(transition)).max())


@pytest.mark.parametrize("name", builtin_scenarios())
def test_every_scenarios_explicit_pd_is_stable_at_its_plant_step(name):
    """The linearised closed loop of each built-in scenario's own gains, at its own plant
    step, contracts at the start posture, and for the WAM also at a loaded posture and at
    the end of the test step: the explicit PD (the shipped control law) needs that."""
    scenario = load_scenario(name)
    assert scenario.plant.control == "explicit"
    plant, _ = robot_plant(scenario.plant)
    kp, kd = np.asarray(scenario.plant.kp), np.asarray(scenario.plant.kd)
    start = np.asarray(scenario.plant.start_posture or np.zeros(plant.num_positions()))
    postures = [start]
    if name == "wam":
        postures += [np.asarray(LOADED_POSTURE), start + STEP]
    for posture in postures:
        radius = closed_loop_spectral_radius(plant, posture, kp, kd, scenario.plant.time_step)
        assert radius < 1.0, (name, posture, radius)


@pytest.mark.parametrize("control", ["explicit", "implicit"])
@pytest.mark.parametrize("posture", ["scenario", "loaded"])
def test_gravity_compensation_holds_the_posture(wam, posture, control):
    posture = wam.plant.start_posture if posture == "scenario" else LOADED_POSTURE
    _, result = hold(with_plant(wam, control=control), posture, compensation=True)
    drift = np.linalg.norm(result.tip_positions - result.tip_positions[0], axis=1)
    assert drift.max() < 1e-9  # the feed-forward cancels gravity exactly at rest
    np.testing.assert_allclose(result.joint_positions, np.tile(posture, (len(drift), 1)), atol=1e-9)


@pytest.fixture(scope="module")
def step_trials() -> dict[str, TrialResult]:
    """The DS-GMR response to STEP, 1 s + 0.5 s settle, under each control law."""
    trials = {}
    for control in ("explicit", "implicit"):
        scenario = with_plant(shortened(load_scenario("wam"), 101), control=control)
        start = np.asarray(scenario.plant.start_posture)
        trials[control] = DrakeExecutor(scenario).run(constant_attractor(start + STEP), np.zeros(3))
    return trials


@pytest.mark.parametrize("control", ["explicit", "implicit"])
def test_the_pd_tracks_a_step_and_settles(step_trials, wam, control):
    result = step_trials[control]
    bound = STEP_TRACKING_BOUND[control]
    assert bound / 4 < result.diagnostics.max_tracking_error < bound
    target = np.asarray(wam.plant.start_posture) + STEP
    np.testing.assert_allclose(result.joint_positions[-1], target, atol=SETTLED_JOINT_BOUND)


def test_explicit_pd_tracks_better_than_implicit_with_the_same_gains(step_trials):
    """The implicit PD acts on the state at the end of the step: one step of lag."""
    explicit = step_trials["explicit"].diagnostics.max_tracking_error
    implicit = step_trials["implicit"].diagnostics.max_tracking_error
    assert explicit < 0.9 * implicit


def test_explicit_pd_recovers_from_a_saturating_step(wam):
    """The arm starts 0.05 rad off the held posture on every joint: the PD saturates
    at the effort limits (kp 0.05 > 25, 20, 15, 15 N·m on joints 1-4) and converges."""
    executor = DrakeExecutor(wam)
    trial = executor.trial_diagram
    start = np.asarray(wam.plant.start_posture)
    executor.reset(None, np.zeros(3))
    trial.plant.SetPositions(executor._plant_context, trial.robot, start - 0.05)
    executor.simulator.Initialize()
    executor.simulator.AdvanceTo(executor.duration)
    q = trial.plant.GetPositions(executor._plant_context, trial.robot)
    np.testing.assert_allclose(q, start, atol=1e-7)


def test_without_compensation_the_pd_sags_by_gravity_over_kp(wam):
    """No feed-forward: the PD alone holds the arm, deflected by tau_g / Kp per joint
    (the plant's own gravity forces over the gains), visibly more than with it."""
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
    assert tip_sag[-1] > 3e-3  # visibly larger than compensated ...
    assert tip_sag[-1] > 10 * tip_drift.max() + 1e-6
    assert tip_sag.max() < 1e-2  # ... but bounded by the PD


# --- Diagnostics -----------------------------------------------------------------------


def with_box(scenario: Scenario, center: np.ndarray, size: float = 0.1) -> Scenario:
    box = BoxObstacle(center=[float(c) for c in center], size=[size] * 3)
    return scenario.replace(plant=dataclasses.replace(scenario.plant, obstacles=[box]))


def test_obstacle_in_the_path_is_reported(reaching, reaching_models):
    models, task_params = reaching_models
    model, query = models[0], task_params[0]
    _, positions, _ = model.rollout(
        spring_damper_for(reaching), query[:3], reaching.duration, 0.001
    )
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


def test_a_contact_comes_back_from_execute_as_a_failed_outcome(reaching, reaching_models):
    """What ``last_result`` used to carry: execute's diagnostics are those of run, so
    the campaign's filter rejects the trial that touched the box."""
    models, task_params = reaching_models
    model, query = models[0], task_params[0]
    _, positions, _ = model.rollout(
        spring_damper_for(reaching), query[:3], reaching.duration, 0.001
    )
    blocked = with_box(reaching, positions[positions.shape[0] // 2])
    outcome = DrakeExecutor(blocked).execute(model, query)
    assert_same_result(outcome, DrakeExecutor(blocked).run(model, query))
    assert outcome.diagnostics.obstacle_contact and outcome.diagnostics.failed
    assert outcome.diagnostics.failure == "obstacle contact"
    accept = contact_filter(blocked)
    trial = Trial(
        query, model.to_vector(), outcome.measured, reaching.layout, diagnostics=outcome.diagnostics
    )
    assert accept is not None and not accept(trial)
    free = DrakeExecutor(reaching).execute(model, query)
    free_trial = Trial(
        query, model.to_vector(), free.measured, reaching.layout, diagnostics=free.diagnostics
    )
    assert accept(free_trial)


def constant_attractor(target) -> TrajectoryModel:
    """One component whose covariance has no time-position coupling: y(t) = target."""
    target = np.asarray(target, dtype=float)
    means = np.concatenate([[0.5], target])[None, :]
    directions = np.zeros_like(means)
    directions[0, 0] = 1.0
    return TrajectoryModel(np.ones(1), means, directions)


def test_joint_limit_hits_are_counted(reaching_executor):
    """The point is pulled to x = 2.5 m, past its 2 m joint limit: it reaches the
    limit once and stays there."""
    start = np.array([1.5, 0.0, 0.1])
    target = np.array([2.5, 0.0, 0.1])
    result = reaching_executor.run(constant_attractor(target), np.concatenate([start, target]))
    upper = reaching_executor.trial_diagram.plant.GetPositionUpperLimits()
    at_limit = result.joint_positions[:, 0] > upper[0] - 1e-3
    assert upper[0] == 2.0
    assert np.count_nonzero(at_limit) > 50 and at_limit[-1]  # many samples, one entry
    assert result.diagnostics.joint_limit_hits == 1
    # Well inside the limits nothing is counted.
    inside = reaching_executor.run(constant_attractor(start), np.concatenate([start, start]))
    assert inside.diagnostics.joint_limit_hits == 0


def test_joint_limit_hits_count_entries_per_joint():
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    positions = np.array(
        [[-0.9995, 0.0], [0.0, 0.0], [0.9995, 0.9999], [0.9995, 0.5], [0.0, 0.9991], [0.998, 0.0]]
    )
    # joint 0: inside at 0 (counts), enters at 2; joint 1: enters at 2 and at 4.
    assert joint_limit_hits(positions, lower, upper, 1e-3) == 4
    assert joint_limit_hits(positions[1:2], lower, upper, 1e-3) == 0


# --- Diagnostics from the logged states against 10 ms samples -------------------------


def short_contact_scenario() -> tuple[Scenario, TrajectoryModel, np.ndarray]:
    """The point crosses the face of a thin box, 0.3 mm deep, at 1.9 m/s, between two
    10 ms samples.

    A constant attractor pulls the point from (0, 0, 0.1) to (0.4, 0, 0.1); the
    box (2 mm thick along x, its face at y = 0.0197 m) is centred on x midway
    between the two 10 ms samples around the peak speed of the contact-free
    trial (samples 55 and 60 of the 2 ms log).
    """
    scenario = shortened(load_scenario("reaching"), 31)  # 0.3 s + 0.5 s settle
    start, target = np.array([0.0, 0.0, 0.1]), np.array([0.4, 0.0, 0.1])
    model = constant_attractor(target)
    query = np.concatenate([start, target])
    free = DrakeExecutor(scenario)
    free.run(model, query)
    _, states, _ = free._logged_states()
    midway = 0.5 * (states[55, 0] + states[60, 0])
    depth, radius = 3e-4, 0.02  # the point's collision sphere has radius 0.02 m
    box = BoxObstacle(center=[midway, radius - depth + 0.05, 0.1], size=[0.002, 0.1, 0.2])
    return with_plant(scenario, obstacles=[box]), model, query


def test_a_contact_shorter_than_10_ms_is_caught_and_10_ms_sampling_misses_it():
    scenario, model, query = short_contact_scenario()
    executor = DrakeExecutor(scenario)
    result = executor.run(model, query)
    # Independent check, every logged state queried: the contact lasts 3 states (6 ms).
    _, states, _ = executor._logged_states()
    distances = np.array([executor._obstacle_distance(q) for q in states[:, :3]])
    inside = np.flatnonzero(distances <= 0.0)
    assert 1 <= inside.size <= 4 and np.all(np.diff(inside) == 1)
    assert (inside.size + 1) * scenario.plant.time_step <= 0.01  # shorter than 10 ms
    # Caught, with its exact depth, by a few queries only.
    assert result.diagnostics.obstacle_contact
    assert result.diagnostics.min_obstacle_distance == distances.min() < 0.0
    assert executor.last_distance_queries <= 2 * inside.size
    # Samples every 10 ms miss it.
    sampled, _, _ = bench_drake.sampled_trial(executor, model, query)
    assert not sampled.obstacle_contact and sampled.min_obstacle_distance > 0.0


def assert_logged_matches_sampled(executor: DrakeExecutor, model, query):
    """On the 10 ms samples the logged states are the sampled ones, bit for bit,
    and the diagnostics over them are the sampled trial's; over all logged states they can
    only be worse (closer, faster, farther off). Returns both diagnostics."""
    result = executor.run(model, query)
    times, states, desired = executor._logged_states()
    sampled, sample_times, sample_positions = bench_drake.sampled_trial(executor, model, query)
    scenario = executor.scenario
    n_dof = scenario.n_dof
    on_grid = np.arange(0, times.size, round(0.01 / scenario.plant.time_step))
    np.testing.assert_array_equal(times[on_grid], sample_times)
    np.testing.assert_array_equal(states[on_grid, :n_dof], sample_positions)
    plant = executor.trial_diagram.plant
    on_grid_diagnostics, _ = trial_diagnostics(
        states[on_grid, :n_dof],
        states[on_grid, n_dof:],
        desired[on_grid, :n_dof],
        plant.GetPositionLowerLimits(),
        plant.GetPositionUpperLimits(),
        lambda k: executor._obstacle_distance(states[on_grid[k], :n_dof]),
    )
    assert on_grid_diagnostics.as_dict() == sampled.as_dict()
    logged = result.diagnostics
    assert logged.obstacle_contact == sampled.obstacle_contact
    assert logged.min_obstacle_distance <= sampled.min_obstacle_distance
    assert logged.peak_joint_speed >= sampled.peak_joint_speed
    assert logged.max_tracking_error >= sampled.max_tracking_error
    return logged, sampled


def test_logged_diagnostics_equal_the_sampled_ones_on_the_wam(wam):
    """The WAM passes the pillar at 0.140 m: a smooth closest approach, seen by both."""
    logged, sampled = assert_logged_matches_sampled(
        DrakeExecutor(wam), bench_drake.wam_model(wam), np.zeros(3)
    )
    assert not sampled.obstacle_contact
    assert logged.min_obstacle_distance == pytest.approx(sampled.min_obstacle_distance, abs=1e-4)


def test_logged_diagnostics_equal_the_sampled_ones_in_a_long_contact(reaching, reaching_models):
    """The reaching point pushed round a box in its path: both see the contact."""
    models, task_params = reaching_models
    model, query = models[0], task_params[0]
    _, positions, _ = model.rollout(
        spring_damper_for(reaching), query[:3], reaching.duration, 0.002
    )
    executor = DrakeExecutor(with_box(reaching, positions[positions.shape[0] // 2]))
    logged, sampled = assert_logged_matches_sampled(executor, model, query)
    assert logged.obstacle_contact and sampled.obstacle_contact


def test_min_obstacle_distance_queries_only_where_needed():
    """Closed-form distances along a path: d_k = |k - 40| / 1000 + 0.05 (a V with its
    minimum at state 40), every state moving 1 mm; bounds 1 mm below."""
    positions = np.arange(100, dtype=float)[:, None] * 1e-3
    distances = np.abs(np.arange(100) - 40) / 1000 + 0.05
    queried = []

    def distance_at(k: int) -> float:
        queried.append(k)
        return float(distances[k])

    best, queries = min_obstacle_distance(positions, distances - 1e-3, distance_at, np.ones(1))
    assert best == distances.min() == 0.05
    assert queries == len(queried) < 10 and 40 in queried
    # Without bounds every state is queried.
    queried.clear()
    best, queries = min_obstacle_distance(
        positions, np.full(100, -np.inf), distance_at, np.full(1, np.inf)
    )
    assert best == 0.05 and queries == 100
    # Above the cutoff: inf, after one query.
    far = min_obstacle_distance(positions, distances + 0.2, lambda k: 0.3, np.ones(1))
    assert far == (np.inf, 0)


def test_min_obstacle_distance_queries_every_state_that_can_touch():
    """A bound <= 0 (it can be in contact) forces a query, whatever else is known."""
    positions = np.zeros((50, 1))
    bounds = np.full(50, 0.1)
    bounds[[7, 31]] = 0.0
    distances = np.full(50, 0.1)
    distances[31] = -1e-4  # in contact
    queried = []

    def distance_at(k: int) -> float:
        queried.append(k)
        return float(distances[k])

    best, _ = min_obstacle_distance(positions, bounds, distance_at, np.ones(1))
    assert best == -1e-4 and {7, 31} <= set(queried)


def test_trials_with_an_obstacle_are_deterministic_and_equal_across_reuse(wam):
    model = bench_drake.wam_model(wam)
    fresh = DrakeExecutor(wam).run(model, np.zeros(3))
    reused = DrakeExecutor(wam)
    reused.run(constant_attractor(np.add(wam.plant.start_posture, STEP)), np.zeros(3))
    reused.run(None, np.zeros(3))
    assert_same_result(reused.run(model, np.zeros(3)), fresh)
    assert_same_result(reused.run(model, np.zeros(3)), fresh)
    assert fresh.diagnostics.min_obstacle_distance < 0.2  # the pillar is within reach


# --- The benchmark script at a tiny size ------------------------------------------------


def test_bench_drake_script_runs():
    rows = bench_drake.bench_drake(quick=True, repeats=1)
    assert [row["name"] for row in rows] == [
        "wam trial DrakeExecutor.run vs implicit-PD plant",
        "wam trial DrakeExecutor.run vs sampled trial",
        "wam trial AdvanceTo: DS-GMR LeafSystem vs C++ TrajectorySource",
        "reaching trial DrakeExecutor.run vs sampled trial",
        "attractor per step: table lookup vs TimeGMR(one time)",
    ]
    for row in rows:
        assert tuple(row) == bench_drake.ROW_KEYS
        assert row["ours_s"] > 0 and row["baseline_s"] > 0
        assert row["ratio"] == pytest.approx(row["ours_s"] / row["baseline_s"])
    assert "<= 40 ms" in rows[0]["aim"] and ">= 1.8x faster" in rows[0]["aim"]
    assert ">= 2.5x faster" in rows[3]["aim"]
    # The C++ replay drives the plant along the same trial.
    gap = re.search(r"final joint gap (\S+) rad", rows[2]["note"])
    assert gap is not None and float(gap.group(1)) < 1e-9
    assert "benchmark" in bench_drake.format_table(rows)
    with pytest.raises(SystemExit) as exit_info:
        bench_drake.main(["--repeats", "0"])
    assert exit_info.value.code == 2
