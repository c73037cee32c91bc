"""The DS-GMR system's task-parameter input: conditioning online, against today's trial.

A constant input must play exactly what the system plays with the model
chosen before the trial (compared bit for bit over a simulated plant), and a
changed input must leave the spring-damper's state as it is: the next update
is the zero-order-hold step of Eq. 1 from that state under the new model's
attractor, derived here from ``expm`` and plain GMR in time (not the system's
discretisation or table).
"""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
from scipy.linalg import expm

from tpdrake.config import Scenario, load_scenario
from tpdrake.drake.diagrams import add_explicit_control, add_plant
from tpdrake.drake.disturbances import DisturbanceError, Push
from tpdrake.drake.online import OnlineExecutor, compose_schedule, moving_schedule
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.drake.systems import DsGmrSystem
from tpdrake.learner import (
    encode,
    fit_step3,
    reaching_demonstrations,
    spring_damper_for,
    start_position,
)
from tpdrake.numerics.task_model import TaskModel

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    """The reaching scenario with short (60-sample, 0.59 s) demonstrations."""
    scenario = load_scenario("reaching")
    return scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, n_samples=60)
    )


@pytest.fixture(scope="module")
def learnt(scenario) -> tuple[TaskModel, np.ndarray]:
    """A step-3 model of the demonstrations (two components) and their task parameters."""
    demos = reaching_demonstrations(scenario.demonstrations, np.random.default_rng(7))
    encoded = encode(demos, scenario)
    scenario = scenario.replace(task_model=dataclasses.replace(scenario.task_model, n_components=2))
    task_model = fit_step3(encoded.task_vectors, encoded, scenario, np.random.default_rng(1))
    assert task_model.mixture.n_components == 2
    return task_model, encoded.task_vectors[:, encoded.vectors.shape[1] :]


def run_trial(scenario: Scenario, task_model: TaskModel, task_params: np.ndarray, online: bool):
    """Plant states and desired states (S, 2 n_dof) of one trial of explicit PD control.

    ``online``: the system conditions ``task_model`` on a constant source of
    ``task_params``; otherwise it plays ``task_model.predict(task_params)``
    set before the trial, as the executor does.
    """
    builder = DiagramBuilder()
    plant, _, robot = add_plant(
        builder, scenario.replace(plant=dataclasses.replace(scenario.plant, control="explicit"))
    )
    n_dof = plant.num_positions(robot)
    period = scenario.plant.time_step
    ds_gmr = DsGmrSystem(
        n_dof, spring_damper_for(scenario), period, task_model.n_params if online else None
    )
    builder.AddSystem(ds_gmr)
    if online:
        source = builder.AddSystem(ConstantVectorSource(task_params))
        builder.Connect(source.get_output_port(), ds_gmr.get_task_params_input_port())
    add_explicit_control(builder, scenario, plant, robot, ds_gmr.get_desired_state_output_port())
    state_log = LogVectorOutput(plant.get_state_output_port(robot), builder, period)
    desired_log = LogVectorOutput(ds_gmr.get_desired_state_output_port(), builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    ds_context = ds_gmr.GetMyMutableContextFromRoot(context)
    duration = scenario.duration + scenario.simulation.settle
    clock = (duration, 0.0, scenario.duration, scenario.trajectory.end_of_motion)
    if online:
        ds_gmr.SetTaskModel(ds_context, task_model, *clock)
    else:
        ds_gmr.SetModel(ds_context, task_model.predict(task_params), *clock)
    start = start_position(scenario, task_params)
    ds_gmr.SetSpringDamperState(ds_context, start)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), robot, start)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    states = state_log.FindLog(context).data().T
    desired = desired_log.FindLog(context).data().T
    if online:
        assert ds_gmr.ConditioningCount(ds_context) == 1  # once, though the source is evaluated
    return states, desired


def test_constant_input_is_the_trial_of_the_model_chosen_before(scenario, learnt):
    task_model, task_params = learnt
    query = task_params[0] + 0.01  # not a demonstrated query
    states, desired = run_trial(scenario, task_model, query, online=False)
    online_states, online_desired = run_trial(scenario, task_model, query, online=True)
    assert states.shape[0] > 100
    np.testing.assert_array_equal(online_desired, desired)
    np.testing.assert_array_equal(online_states, states)
    # The motion is a real one: the arm moves.
    assert np.linalg.norm(states[-1, :3] - states[0, :3]) > 0.1


def zoh_step(stiffness: float, damping: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``[a, a']_{k+1} = A [a, a']_k + B y_k`` for a'' = Kp (y - a) - Kv a', y held over h."""
    system = np.array([[0.0, 1.0], [-stiffness, -damping]])
    A = expm(system * h)
    B = np.linalg.solve(system, (A - np.eye(2)) @ np.array([0.0, stiffness]))
    return A, B


def test_a_target_jump_continues_from_the_current_state(scenario, learnt):
    task_model, task_params = learnt
    before, after = task_params[0], task_params[1]
    period = 0.01
    spring_damper = spring_damper_for(scenario)
    system = DsGmrSystem(scenario.n_dof, spring_damper, period, task_model.n_params)
    context = system.CreateDefaultContext()
    system.SetTaskModel(context, task_model, 1.0)
    system.SetSpringDamperState(context, start_position(scenario, before))
    port = system.get_task_params_input_port()
    port.FixValue(context, before)
    simulator = Simulator(system, context)
    simulator.Initialize()
    jump = 20
    simulator.AdvanceTo(jump * period)
    x_before = context.get_discrete_state_vector().CopyToVector()
    # The same input from the start plays its own model up to the jump.
    reference = DsGmrSystem(scenario.n_dof, spring_damper, period)
    _, states = reference.Rollout(
        task_model.predict(before), start_position(scenario, before), jump * period
    )
    np.testing.assert_array_equal(x_before, states[-1])

    port.FixValue(context, after)
    # Changing the input changes neither the commanded position nor its velocity.
    np.testing.assert_array_equal(system.get_desired_state_output_port().Eval(context), x_before)
    simulator.AdvanceTo((jump + 1) * period)
    x_after = context.get_discrete_state_vector().CopyToVector()
    assert system.ConditioningCount(context) == 2

    # Closed form: one ZOH step from the state at the jump under the new attractor.
    model = task_model.predict(after)
    y = model.mixture.predict([0], np.array([[jump * period]]))[0]
    A, B = zoh_step(spring_damper.stiffness, spring_damper.damping, period)
    n = scenario.n_dof
    a, v = x_before[:n], x_before[n:]
    expected = np.concatenate(
        [A[0, 0] * a + A[0, 1] * v + B[0] * y, A[1, 0] * a + A[1, 1] * v + B[1] * y]
    )
    np.testing.assert_allclose(x_after, expected, rtol=1e-9, atol=1e-12)
    # The attractor jumps; the commanded state moves by one step of a continuous motion.
    old_y = task_model.predict(before).mixture.predict([0], np.array([[jump * period]]))[0]
    assert np.linalg.norm(y - old_y) > 0.01
    step = np.abs(x_after - x_before)
    assert np.all(
        step[:n] <= np.abs(v) * period + spring_damper.stiffness * period**2 * np.abs(y - a)
    )


def test_bench_reconditioning_script_runs_tiny(tmp_path):
    path = tmp_path / "bench.json"
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench_reconditioning.py"),
         "--repeats", "2", "--calls", "2", "--json", str(path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "re-conditioning" in result.stdout
    summary = json.loads(path.read_text())
    times = summary["times"]
    assert set(times) == {
        "re-conditioning",
        "GMR alone",
        "update step, model set before",
        "update step, input unchanged",
    }
    for row in times.values():
        assert 0 < row["q1_us"] <= row["median_us"] <= row["q3_us"]
    # The WAM's step-3 model: 4 DOF, a 3-D target, the scenario's quadratic inputs.
    assert summary["model"]["n_params"] == 3
    assert summary["model"]["input_features"] == "quadratic"
    baseline = times["update step, model set before"]["median_us"]
    expected = 1e6 / (times["re-conditioning"]["median_us"] + baseline)
    assert summary["sustained_rate_hz"] == pytest.approx(expected)


def test_online_executor_with_a_constant_schedule_is_the_executors_trial(scenario, learnt):
    task_model, task_params = learnt
    query = task_params[2] + 0.01
    trial = DrakeExecutor(scenario).run(task_model.predict(query), query)
    goal = scenario.layout.goal(query)
    expected = float(np.linalg.norm(scenario.layout.goal(trial.measured) - goal))
    online = OnlineExecutor(scenario)
    constant = online.run(task_model, [(0.0, query)])
    assert constant.final_error == expected
    np.testing.assert_array_equal(constant.final_tip, trial.tip_positions[-1])
    # The commanded accelerations are those of the system's own rollout of the model.
    period = scenario.plant.time_step
    _, desired = DsGmrSystem(scenario.n_dof, spring_damper_for(scenario), period).Rollout(
        task_model.predict(query),
        start_position(scenario, query),
        online.duration,
        scenario.duration,
        scenario.trajectory.end_of_motion,
    )
    velocities = desired[:, scenario.n_dof :]
    peak = np.abs(np.diff(velocities, axis=0)).max(axis=0) / period
    np.testing.assert_allclose(constant.peak_acceleration, peak, rtol=1e-12)
    # A jumped goal ends where the trial planned for it from the start ends, not
    # where the unmoved one does: the attractor's end is the new model's.
    target = query.copy()
    target[scenario.layout.n_start :] += [0.0, 0.1, 0.0]
    moving = online.run(task_model, [(0.0, query), (0.3 * scenario.duration, target)])
    planned = online.run(task_model, [(0.0, target)])
    assert np.linalg.norm(moving.final_tip - planned.final_tip) < 0.001
    assert np.linalg.norm(moving.final_tip - constant.final_tip) > 0.05
    # The jump adds Kp times the attractor's jump to the commanded acceleration of
    # the point robot's y joint, along which the goal jumped.
    assert moving.peak_acceleration[1] > 2 * planned.peak_acceleration[1]


def test_online_executor_refuses_bad_schedules(scenario, learnt):
    task_model, task_params = learnt
    online = OnlineExecutor(scenario)
    with pytest.raises(ValueError, match="starts with"):
        online.run(task_model, [(0.1, task_params[0])])
    with pytest.raises(ValueError, match="increase"):
        online.run(task_model, [(0.0, task_params[0]), (0.0, task_params[1])])
    with pytest.raises(ValueError, match="reaching task"):
        OnlineExecutor(load_scenario("push"))


def test_moving_targets_script_runs_tiny(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "moving_targets.py"), "--scenarios", "reaching",
         "--runs", "1", "--tests", "2", "--trials", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "moving_targets_reaching.json").read_text())
    assert summary["cases"] == 2 and len(summary["per_case"]) == 2
    assert summary["unmoved_equals_campaign"] is True
    for case in summary["per_case"]:
        jump = np.subtract(case["target"], case["query"])[3:]
        assert np.linalg.norm(jump) == pytest.approx(0.1)
        assert case["ratio"] == pytest.approx(case["moving_error_m"] / case["planned_error_m"])


@pytest.fixture(scope="module")
def wam_case(wam_run):
    """(scenario, step-3 task model, its test queries) of a tiny WAM campaign run."""
    queries = np.asarray(wam_run["record"]["queries"], dtype=float)
    return load_scenario("wam"), wam_run["model"], queries


def test_online_trials_have_the_executors_diagnostics(wam_case):
    scenario, task_model, queries = wam_case
    query = queries[0]
    online = OnlineExecutor(scenario)
    trial = DrakeExecutor(scenario).run(task_model.predict(query), query)
    constant = online.run(task_model, [(0.0, query)])
    assert constant.diagnostics.as_dict() == trial.diagnostics.as_dict()
    assert 0.0 < constant.diagnostics.min_obstacle_distance < 0.2  # the pillar is near
    # The logged tip path: forward kinematics of every logged state, ending at the final tip.
    assert constant.tip_positions.shape == (constant.times.size, 3)
    np.testing.assert_array_equal(constant.tip_positions[-1], constant.final_tip)
    np.testing.assert_allclose(constant.tip_positions[::5], trial.tip_positions, atol=1e-12)


def test_a_jump_across_the_pillar_reports_the_contact_of_its_path(wam_case):
    scenario, task_model, queries = wam_case
    query = queries[0]
    across = query.copy()
    across[1] = -across[1]  # the target mirrored to the pillar's other side
    online = OnlineExecutor(scenario)
    trial = online.run(task_model, [(0.0, query), (0.3 * scenario.duration, across)])
    # Against a signed-distance query at every logged state (no bounds, no search).
    checks = online.path_diagnostics
    distances = np.array([checks.obstacle_distance(q) for q in trial.joint_positions])
    assert trial.diagnostics.obstacle_contact and distances.min() < 0.0
    assert trial.diagnostics.min_obstacle_distance == distances.min()
    assert trial.diagnostics.failure == "obstacle contact"


def test_a_moving_schedule_moves_at_constant_velocity_between_its_times():
    start, end = np.array([0.0, 1.0, 2.0]), np.array([1.0, -1.0, 2.0])
    period = 0.002
    schedule = moving_schedule(start, end, 0.1, 0.3, period)
    times = np.array([time for time, _ in schedule])
    values = np.array([value for _, value in schedule])
    # Held at 0, then one entry per period from the first update after t0 to t1.
    np.testing.assert_array_equal(values[0], start)
    assert times[0] == 0.0 and len(schedule) == 1 + 100
    np.testing.assert_allclose(np.diff(times[1:]), period, rtol=1e-9)
    np.testing.assert_allclose(times[[1, -1]], [0.1 + period, 0.3], rtol=1e-12)
    # On the straight line from start to end, at the time's fraction of the move.
    fraction = (times[1:] - 0.1) / 0.2
    np.testing.assert_allclose(values[1:], start + fraction[:, None] * (end - start), atol=1e-12)
    np.testing.assert_array_equal(values[-1], end)
    with pytest.raises(ValueError, match="t0 < t1"):
        moving_schedule(start, end, 0.3, 0.3, period)
    # A jump, then a move from the jumped values; a change inside the previous one is refused.
    chained = compose_schedule(start, [(0.05, 0.05, end), (0.1, 0.2, start)], period)
    assert chained[1][0] == 0.05 and np.array_equal(chained[1][1], end)
    np.testing.assert_allclose(chained[2][1], end + (start - end) / 50, atol=1e-12)
    np.testing.assert_array_equal(chained[-1][1], start)
    with pytest.raises(ValueError, match="before the previous one ends"):
        compose_schedule(start, [(0.1, 0.2, end), (0.15, 0.15, start)], period)


def test_a_moving_goal_is_followed_smoothly_to_its_end(scenario, learnt):
    task_model, task_params = learnt
    query = task_params[2] + 0.01
    target = query.copy()
    target[scenario.layout.n_start :] += [0.0, 0.1, 0.0]
    online = OnlineExecutor(scenario)
    t0, t1 = 0.3 * scenario.duration, 0.6 * scenario.duration
    schedule = moving_schedule(query, target, t0, t1, online.period)
    moving = online.run(task_model, schedule)
    # Re-conditioned at every update of the move (and once at the start).
    assert online.ds_gmr.ConditioningCount(online._ds_context) == len(schedule)
    planned = online.run(task_model, [(0.0, target)])
    jump = online.run(task_model, [(0.0, query), (t0, target)])
    assert np.linalg.norm(moving.final_tip - planned.final_tip) < 0.001
    # The attractor moves by small steps: far less added acceleration than the jump.
    assert moving.peak_acceleration[1] < 0.5 * jump.peak_acceleration[1]
    # The tip follows: at t1 it has left the first goal's path towards the second.
    at_t1 = np.searchsorted(moving.times, t1)
    unmoved = online.run(task_model, [(0.0, query)])
    y_planned, y_unmoved = planned.tip_positions[at_t1, 1], unmoved.tip_positions[at_t1, 1]
    assert y_unmoved < moving.tip_positions[at_t1, 1] < y_planned


def test_moving_targets_script_moves_tiny(tmp_path):
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "moving_targets.py"), "--mode", "move",
         "--scenarios", "reaching", "--runs", "1", "--tests", "1", "--trials", "2",
         "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "move 0.1 m from 30% to 60% of the motion" in result.stdout
    summary = json.loads((tmp_path / "moving_targets_move_reaching.json").read_text())
    (case,) = summary["per_case"]
    # One change per 2 ms update of the DS-GMR system during the move.
    expected = round(summary["move_end_s"] / 0.002) - round(summary["jump_time_s"] / 0.002)
    assert case["schedule_changes"] == expected > 10
    assert summary["moving_contacts"] == 0 and case["moving_contact"] is False


def test_a_zero_push_and_a_zero_offset_leave_a_scheduled_trial_as_it_is(scenario, learnt):
    task_model, task_params = learnt
    query, target = task_params[0] + 0.01, task_params[1]
    schedule = [(0.0, query), (0.2, target)]
    plain = OnlineExecutor(scenario).run(task_model, schedule)
    pushing = OnlineExecutor(scenario, pushes=True)
    zero = pushing.run(task_model, schedule, Push("point_tool", (0.0, 0.0, 0.0), 0.1, 0.2))
    np.testing.assert_array_equal(zero.joint_positions, plain.joint_positions)
    at_rest = pushing.run(task_model, schedule, start_offset=np.zeros(3))
    np.testing.assert_array_equal(at_rest.joint_positions, plain.joint_positions)
    # A real push moves the arm off the plain path; an offset start starts there.
    pushed = pushing.run(task_model, schedule, Push("point_tool", (0.0, 0.0, 20.0), 0.1, 0.2))
    assert np.abs(pushed.joint_positions - plain.joint_positions).max() > 0.005
    offset = pushing.run(task_model, schedule, start_offset=np.array([0.05, 0.0, 0.0]))
    np.testing.assert_allclose(offset.joint_positions[0], plain.joint_positions[0] + [0.05, 0, 0])
    with pytest.raises(DisturbanceError, match="build it with pushes=True"):
        OnlineExecutor(scenario).run(task_model, schedule, Push("point_tool", (0, 0, 1.0), 0, 1))
