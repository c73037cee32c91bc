"""The DS-GMR spring-damper coupled to the measured robot state (``simulation.coupling``).

The references: the open-loop trial (a coupling whose bound is never
exceeded, and phase stopping with gain 0, must give its logged states bit for
bit); the system's own zero-order-hold step recomputed from the logged robot
and desired states (a reset replaces the desired state by the robot's exactly
at the updates whose tracking error exceeds the bound, and nowhere else); the
clock's closed form (the sum of its per-update rates) and the model's GMR at
the fractional times it reaches.
"""

import dataclasses

import numpy as np
import pytest

from tpdrake.config import ScenarioError, load_scenario
from tpdrake.config.validation import validate_scenario
from tpdrake.drake.diagrams import build_trial_diagram
from tpdrake.drake.disturbances import Push
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.drake.systems.ds_gmr import DsGmrParameters, DsGmrSystem
from tpdrake.numerics.trajectory import SpringDamper

PUSH = Push("wam_tool", (0.0, 0.0, 50.0), 1.6, 0.1)
"""A late push that sends the WAM's joint 2 well beyond a 0.1 rad tracking error."""


def coupled(scenario, coupling: str, bound: float = 0.1, gain: float = 20.0):
    simulation = dataclasses.replace(
        scenario.simulation, coupling=coupling, coupling_bound=bound, phase_gain=gain
    )
    return dataclasses.replace(scenario, simulation=simulation)


@pytest.fixture(scope="module")
def wam_case(wam_run):
    """(scenario, step-3 trajectory model, query) of a tiny WAM run."""
    query = np.asarray(wam_run["record"]["queries"][0], dtype=float)
    return load_scenario("wam"), wam_run["model"].predict(query), query


@pytest.fixture(scope="module")
def open_loop(wam_case):
    """The open-loop executor (with a push source) and its undisturbed and pushed logs."""
    scenario, model, query = wam_case
    executor = DrakeExecutor(coupled(scenario, "open_loop"), pushes=True)
    executor.run(model, query)
    plain = logs(executor)
    executor.run(model, query, push=PUSH)
    return executor, plain, logs(executor)


def step_matrix(scenario) -> np.ndarray:
    """The spring-damper's zero-order-hold step matrix on the WAM's 4 joints, at 2 ms."""
    damper = SpringDamper(scenario.trajectory.stiffness, scenario.trajectory.damping_gain)
    return np.kron(np.asarray(damper.discretize(0.002)[0]), np.eye(4))


def logs(executor: DrakeExecutor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (S,), robot states (S, 2n) and desired states (S, 2n) of the latest trial."""
    trial, context = executor.trial_diagram, executor.simulator.get_context()
    state_log = trial.state_log.FindLog(context)
    desired = trial.desired_log.FindLog(context).data().T.copy()
    return state_log.sample_times().copy(), state_log.data().T.copy(), desired


def tracking_errors(states: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """The tracking error each update sees, max_i |q_i - q_d,i|, shape (S - 1,).

    The update of time ``t_k`` reads the spring-damper's state logged at
    ``t_k`` and the plant's state output, which at that update is the robot
    state logged at ``t_{k+1}`` (the discrete plant's step from ``t_k``).
    """
    return np.abs(states[1:, :4] - desired[:-1, :4]).max(axis=1)


def ds_context(executor: DrakeExecutor):
    return executor.trial_diagram.ds_gmr.GetMyContextFromRoot(executor.simulator.get_context())


def test_open_loop_has_no_robot_state_input(wam_case):
    scenario = wam_case[0]
    assert scenario.simulation.coupling in ("open_loop", "reset", "phase_stop")
    trial = build_trial_diagram(coupled(scenario, "open_loop"))
    assert trial.ds_gmr.num_input_ports() == 0
    assert trial.ds_gmr.num_discrete_state_groups() == 1
    with pytest.raises(ValueError, match="open loop"):
        trial.ds_gmr.get_robot_state_input_port()
    for coupling, groups in (("reset", 1), ("phase_stop", 2)):
        trial = build_trial_diagram(coupled(scenario, coupling))
        port = trial.ds_gmr.get_robot_state_input_port()
        assert port.size() == 8
        assert trial.ds_gmr.num_discrete_state_groups() == groups
        source = trial.diagram.connection_map()[(trial.ds_gmr, port.get_index())]
        assert source[0] is trial.plant
        assert source[1] == trial.plant.get_state_output_port(trial.robot).get_index()


def test_open_loop_plays_the_rollout_whatever_the_robot_does(wam_case, open_loop):
    """Open loop, a push changes the robot's states and none of the desired ones."""
    scenario, model, _ = wam_case
    _, (_, states, desired), (_, pushed_states, pushed_desired) = open_loop
    assert np.abs(pushed_states - states).max() > 0.1
    assert np.array_equal(pushed_desired, desired)
    system = DsGmrSystem(
        4, SpringDamper(scenario.trajectory.stiffness, scenario.trajectory.damping_gain), 0.002
    )
    start = states[0, :4]
    _, rollout = system.Rollout(
        model, start, scenario.duration + scenario.simulation.settle, scenario.duration, "brake"
    )
    assert np.array_equal(desired, rollout[: desired.shape[0]])


@pytest.mark.parametrize("coupling", ["reset", "phase_stop"])
def test_a_bound_never_exceeded_is_open_loop(wam_case, open_loop, coupling):
    scenario, model, query = wam_case
    _, plain, _ = open_loop
    executor = DrakeExecutor(coupled(scenario, coupling, bound=0.1, gain=100.0))
    executor.run(model, query)
    times, states, desired = logs(executor)
    assert tracking_errors(states, desired).max() < 0.1  # never exceeded
    for got, expected in zip((times, states, desired), plain, strict=True):
        assert np.array_equal(got, expected)
    assert executor.trial_diagram.ds_gmr.GetClock(ds_context(executor)) == pytest.approx(
        executor.duration, abs=1e-12
    )


def test_phase_stop_with_zero_gain_is_open_loop_under_a_push(wam_case, open_loop):
    scenario, model, query = wam_case
    _, _, pushed = open_loop
    executor = DrakeExecutor(coupled(scenario, "phase_stop", bound=0.01, gain=0.0), pushes=True)
    executor.run(model, query, push=PUSH)
    for got, expected in zip(logs(executor), pushed, strict=True):
        assert np.array_equal(got, expected)


def test_reset_sets_the_desired_state_to_the_robot_state_where_the_bound_is_crossed(
    wam_case, open_loop
):
    scenario, model, query = wam_case
    bound = 0.1
    executor = DrakeExecutor(coupled(scenario, "reset", bound=bound), pushes=True)
    executor.run(model, query, push=PUSH)
    times, states, desired = logs(executor)
    system = executor.trial_diagram.ds_gmr
    parameters = system.GetParameters(ds_context(executor))
    errors = tracking_errors(states, desired)
    resets = np.flatnonzero(errors > bound)
    assert resets.size > 0
    assert times[resets[0]] > PUSH.start  # nothing before the push exceeds the bound
    # Up to the first reset the desired states are the open-loop ones, from it on not.
    _, _, (_, _, open_desired) = open_loop
    first = resets[0]
    assert np.array_equal(desired[: first + 1], open_desired[: first + 1])
    assert not np.array_equal(desired[first + 1], open_desired[first + 1])
    # Every update: the step from the robot's state where the error exceeds the bound,
    # from the desired state elsewhere (the system's own arithmetic, bit for bit).
    transition = step_matrix(scenario)
    for k in range(desired.shape[0] - 1):
        start = states[k + 1] if errors[k] > bound else desired[k]
        expected = transition @ start + parameters.step_input(k)
        assert np.array_equal(desired[k + 1], expected), k
    # The reset pulls the arm back: it ends on the goal, where open loop does not.
    final = np.abs(states[-1, :4] - desired[-1, :4]).max()
    assert final < 1e-3
    assert errors.max() > 0.1


def test_phase_stop_clock_slows_by_its_closed_form(wam_case):
    scenario, model, query = wam_case
    bound, gain = 0.02, 50.0
    executor = DrakeExecutor(coupled(scenario, "phase_stop", bound, gain), pushes=True)
    executor.run(model, query, push=PUSH)
    times, states, desired = logs(executor)
    system = executor.trial_diagram.ds_gmr
    context = ds_context(executor)
    parameters = system.GetParameters(context)
    errors = tracking_errors(states, desired)
    rates = 1.0 / (1.0 + gain * np.maximum(0.0, errors - bound))
    clocks = np.concatenate([[0.0], np.cumsum(rates)])  # in update periods, at each log time
    assert np.all(rates[times[:-1] < PUSH.start] == 1.0)
    # The final state is the last log's: the clock has taken one update per logged step.
    assert system.GetClock(context) == pytest.approx(0.002 * clocks[-1], abs=1e-9)
    lag = executor.duration - system.GetClock(context)
    assert lag > 0.01
    # Each step plays the model's GMR at the clock's (fractional) model time.
    transition = step_matrix(scenario)
    gain_b = parameters.input_gain
    for k in range(desired.shape[0] - 1):
        clock = model.attractor_clock(np.array([0.002 * clocks[k]]), scenario.duration, "brake")
        attractor = model.attractor(clock)[0]
        expected = transition @ desired[k] + np.outer(gain_b, attractor).reshape(-1)
        np.testing.assert_allclose(desired[k + 1], expected, rtol=0, atol=1e-9)


def test_attractor_at_clock_is_the_table_on_steps_and_gmr_between(wam_case):
    scenario, model, _ = wam_case
    parameters = DsGmrParameters(model, 0.002, 2.0, 0.0, scenario.duration, None, "brake")
    assert np.array_equal(parameters.attractor_at_clock(300.0), parameters.attractor_table[300])
    between = parameters.attractor_at_clock(300.25)
    expected = model.attractor(
        model.attractor_clock(np.array([0.6005]), scenario.duration, "brake")
    )
    np.testing.assert_allclose(between, expected[0], rtol=0, atol=1e-12)
    low, high = parameters.attractor_table[300], parameters.attractor_table[301]
    assert np.all((between - np.minimum(low, high)) >= -1e-9)
    assert np.all((np.maximum(low, high) - between) >= -1e-9)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("coupling", "closed_loop", "simulation.coupling is 'closed_loop'"),
        ("coupling_bound", 0.0, "simulation.coupling_bound is 0.0"),
        ("phase_gain", -1.0, "simulation.phase_gain is -1.0"),
    ],
)
def test_bad_coupling_settings_are_scenario_errors(field, value, match):
    scenario = load_scenario("wam")
    simulation = dataclasses.replace(scenario.simulation, **{field: value})
    with pytest.raises(ScenarioError, match=match) as error:
        validate_scenario(dataclasses.replace(scenario, simulation=simulation))
    assert "\n" not in str(error.value)


def test_online_trials_follow_the_coupling(wam_run):
    """The online executor wires the same coupling: with one schedule entry it is the
    campaign's trial under the same push; phase stopping with gain 0 re-conditions
    exactly as open loop does."""
    from tpdrake.drake.online import OnlineExecutor

    scenario, task_model = load_scenario("wam"), wam_run["model"]
    query = np.asarray(wam_run["record"]["queries"][0], dtype=float)
    moved = query + np.array([0.05, 0.0, 0.0])
    jump = [(0.0, query), (0.6, moved)]

    def online(coupling: str, schedule, **settings):
        executor = OnlineExecutor(coupled(scenario, coupling, **settings), pushes=True)
        return executor.run(task_model, schedule, push=PUSH)

    reset = online("reset", [(0.0, query)])
    trial = DrakeExecutor(coupled(scenario, "reset"), pushes=True).run(
        task_model.predict(query), query, push=PUSH
    )
    assert np.array_equal(reset.final_tip, trial.tip_positions[-1])
    # The reset fired: open loop ends elsewhere under the same push.
    assert not np.array_equal(online("open_loop", [(0.0, query)]).final_tip, reset.final_tip)
    open_loop = online("open_loop", jump)
    stopped = online("phase_stop", jump, bound=0.01, gain=0.0)
    assert np.array_equal(stopped.joint_positions, open_loop.joint_positions)
