"""The DS-GMR LeafSystem alone, against closed forms computed here.

The reference for one update is the zero-order-hold step of Eq. 1 derived in
this file (``A = expm(M h)``, ``B = M^-1 (A - I) [0, Kp]``, a different route
from the Van Loan block exponential of :meth:`SpringDamper.discretize`), under
the attractor evaluated by the model's plain GMR (``mixture.predict``), not
by the system's table or :class:`~tpdrake.numerics.trajectory.TimeGMR`.
"""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from tpdrake.config import Scenario, load_scenario
from tpdrake.drake.systems import DsGmrParameters, DsGmrSystem
from tpdrake.learner import encode, reaching_demonstrations, spring_damper_for
from tpdrake.numerics.trajectory import SpringDamper, TrajectoryModel

PERIOD = 0.01  # the paper's dt [s]; a coarse step makes the ZOH terms large


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    """The reaching scenario with short (60-sample, 0.59 s) demonstrations."""
    scenario = load_scenario("reaching")
    return scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, n_samples=60)
    )


@pytest.fixture(scope="module")
def models(scenario) -> list[TrajectoryModel]:
    """Trajectory models of the first demonstrations (K = 4, 3 DOF)."""
    config = scenario.demonstrations
    demos = reaching_demonstrations(config, np.random.default_rng(7))
    encoded = encode(demos, scenario)
    return [encoded.model(i) for i in range(3)]


def gmr(model: TrajectoryModel, t: float) -> np.ndarray:
    """The attractor y(t) by plain GMR over [t, y] (time is dimension 0), shape (n_dof,)."""
    return model.mixture.predict([0], np.array([[t]]))[0]


def zoh_step(spring_damper: SpringDamper, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``[a, a']_{k+1} = A [a, a']_k + B y_k`` for a'' = Kp (y - a) - Kv a', y held over h."""
    system = np.array([[0.0, 1.0], [-spring_damper.stiffness, -spring_damper.damping]])
    A = expm(system * h)
    B = np.linalg.solve(system, (A - np.eye(2)) @ np.array([0.0, spring_damper.stiffness]))
    return A, B


def make_system(scenario: Scenario, period: float = PERIOD) -> DsGmrSystem:
    return DsGmrSystem(scenario.n_dof, spring_damper_for(scenario), period)


def discrete_update(system: DsGmrSystem, context) -> np.ndarray:
    return system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()


def test_update_is_the_closed_form_zoh_step(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    model = models[0]
    system.SetModel(context, model, horizon=scenario.duration)
    position = np.array([0.05, -0.02, 0.07])
    velocity = np.array([0.3, -0.1, 0.2])
    system.SetSpringDamperState(context, position, velocity)
    A, B = zoh_step(spring_damper_for(scenario), PERIOD)
    for step in (0, 1, 17, 42, 59):
        t = step * PERIOD
        context.SetTime(t)
        y = gmr(model, t)
        expected = np.concatenate(
            [
                A[0, 0] * position + A[0, 1] * velocity + B[0] * y,
                A[1, 0] * position + A[1, 1] * velocity + B[1] * y,
            ]
        )
        np.testing.assert_allclose(discrete_update(system, context), expected, rtol=0, atol=1e-12)


def test_update_beyond_the_table_uses_the_model(scenario, models):
    """Past ``horizon`` the system evaluates GMR itself: the same closed-form step."""
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    model = models[1]
    system.SetModel(context, model, horizon=0.1)
    position = np.array([0.1, 0.0, 0.05])
    system.SetSpringDamperState(context, position)
    A, B = zoh_step(spring_damper_for(scenario), PERIOD)
    t = 0.37
    context.SetTime(t)
    y = gmr(model, t)
    expected = np.concatenate([A[0, 0] * position + B[0] * y, A[1, 0] * position + B[1] * y])
    np.testing.assert_allclose(discrete_update(system, context), expected, rtol=0, atol=1e-12)


def test_desired_state_output_is_the_state(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    system.SetModel(context, models[0], horizon=scenario.duration)
    position = np.array([0.01, 0.02, 0.03])
    velocity = np.array([-0.4, 0.5, 0.6])
    system.SetSpringDamperState(context, position, velocity)
    np.testing.assert_array_equal(
        system.get_desired_state_output_port().Eval(context), np.concatenate([position, velocity])
    )
    system.SetSpringDamperState(context, position)  # velocity defaults to zero
    np.testing.assert_array_equal(
        system.get_desired_state_output_port().Eval(context), np.concatenate([position, [0] * 3])
    )


def test_attractor_output_is_gmr_at_the_context_time(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    model = models[0]
    system.SetModel(context, model, horizon=scenario.duration)
    port = system.get_attractor_output_port()
    for t in (0.0, 0.13, 0.3, 0.58):
        context.SetTime(t)
        np.testing.assert_allclose(port.Eval(context), gmr(model, t), rtol=0, atol=1e-12)


def test_start_time_shifts_the_model(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    model = models[0]
    system.SetModel(context, model, horizon=scenario.duration, start_time=2.0)
    context.SetTime(2.25)
    np.testing.assert_allclose(
        system.get_attractor_output_port().Eval(context), gmr(model, 0.25), rtol=0, atol=1e-12
    )
    context.SetTime(1.5)  # before the model's time 0: its first value
    np.testing.assert_allclose(
        system.get_attractor_output_port().Eval(context), gmr(model, 0.0), rtol=0, atol=1e-12
    )


def test_model_is_a_per_context_parameter(scenario, models):
    """Two contexts of one system hold two models; replacing one needs no rebuild."""
    system = make_system(scenario)
    first, second = system.CreateDefaultContext(), system.CreateDefaultContext()
    system.SetModel(first, models[0], horizon=scenario.duration)
    system.SetModel(second, models[1], horizon=scenario.duration)
    port = system.get_attractor_output_port()
    t = 0.2
    for context in (first, second):
        context.SetTime(t)
        system.SetSpringDamperState(context, np.zeros(3))
    np.testing.assert_allclose(port.Eval(first), gmr(models[0], t), atol=1e-12)
    np.testing.assert_allclose(port.Eval(second), gmr(models[1], t), atol=1e-12)
    assert not np.allclose(port.Eval(first), port.Eval(second), atol=1e-3)

    # Replace the first context's model: its outputs and updates follow, the second's stay.
    update_second = discrete_update(system, second)
    system.SetModel(first, models[2], horizon=scenario.duration)
    np.testing.assert_allclose(port.Eval(first), gmr(models[2], t), atol=1e-12)
    np.testing.assert_allclose(port.Eval(second), gmr(models[1], t), atol=1e-12)
    np.testing.assert_array_equal(discrete_update(system, second), update_second)
    assert system.GetParameters(first).model is models[2]
    assert system.GetParameters(second).model is models[1]


def test_hold_after_holds_the_attractor(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    model = models[0]
    hold = 0.3
    system.SetModel(context, model, horizon=0.5, hold_after=hold)
    port = system.get_attractor_output_port()
    held = gmr(model, hold)
    for t in (0.31, 0.45, 0.5, 0.8):  # inside the table and beyond it
        context.SetTime(t)
        np.testing.assert_allclose(port.Eval(context), held, rtol=0, atol=1e-12)
    context.SetTime(0.29)
    np.testing.assert_allclose(port.Eval(context), gmr(model, 0.29), rtol=0, atol=1e-12)
    assert not np.allclose(gmr(model, 0.29), held, atol=1e-6)


def test_without_a_model_the_state_holds(scenario):
    """No model: the attractor is the position, so a state at rest stays put."""
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    system.SetModel(context, None, horizon=1.0)
    position = np.array([0.2, -0.1, 0.3])
    system.SetSpringDamperState(context, position)
    context.SetTime(0.5)
    np.testing.assert_allclose(
        discrete_update(system, context), np.concatenate([position, np.zeros(3)]), atol=1e-15
    )
    np.testing.assert_array_equal(system.get_attractor_output_port().Eval(context), position)


def test_parameters_tabulate_the_direct_evaluation(scenario, models):
    model = models[0]
    _, B = zoh_step(spring_damper_for(scenario), PERIOD)
    hold = 0.4
    parameters = DsGmrParameters(model, PERIOD, horizon=0.5, hold_after=hold, input_gain=B)
    n_steps = parameters.attractor_table.shape[0]
    assert n_steps == 51
    assert parameters.input_table.shape == (n_steps, 2 * model.n_dof)
    for step in range(n_steps):
        y = gmr(model, min(step * PERIOD, hold))
        np.testing.assert_allclose(parameters.attractor(step), y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            parameters.step_input(step), np.concatenate([B[0] * y, B[1] * y]), atol=1e-12
        )
    # Beyond the table (direct GMR) and before step 0 (the first value).
    np.testing.assert_allclose(parameters.attractor(80), gmr(model, hold), atol=1e-12)
    np.testing.assert_allclose(parameters.attractor(-3), gmr(model, 0.0), atol=1e-12)
    np.testing.assert_allclose(
        parameters.step_input(80), np.outer(B, gmr(model, hold)).ravel(), atol=1e-12
    )
    # The tables are read-only: a system's context cannot corrupt a shared model.
    assert not parameters.attractor_table.flags.writeable
    assert not parameters.input_table.flags.writeable


def test_parameters_without_gain_have_no_input_table(scenario, models):
    parameters = DsGmrParameters(models[0], PERIOD, horizon=0.2)
    assert parameters.input_table.size == 0
    with pytest.raises(ValueError, match="input_gain"):
        parameters.step_input(0)
    with pytest.raises(ValueError, match="shape"):
        DsGmrParameters(models[0], PERIOD, horizon=0.2, input_gain=np.ones(3))


def test_wrong_dimensions_and_period_are_rejected(scenario, models):
    system = make_system(scenario)
    context = system.CreateDefaultContext()
    wrong = TrajectoryModel(np.ones(1), np.zeros((1, 5)), np.zeros((1, 5)))
    with pytest.raises(ValueError, match="4 DOF"):
        system.SetModel(context, wrong, horizon=1.0)
    with pytest.raises(ValueError, match="period"):
        DsGmrSystem(3, spring_damper_for(scenario), 0.0)


def test_ports_and_state_are_declared(scenario):
    system = make_system(scenario)
    assert system.num_input_ports() == 0
    assert system.get_desired_state_output_port().get_name() == "desired_state"
    assert system.get_desired_state_output_port().size() == 6
    assert system.get_attractor_output_port().get_name() == "attractor"
    assert system.get_attractor_output_port().size() == 3
    context = system.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 1
    assert context.get_discrete_state(0).size() == 6
    assert system.period == PERIOD


# --- Rollout: the system's update without a simulator, and how the attractor ends -----


@pytest.mark.parametrize("end_of_motion", ["extrapolate", "hold", "brake"])
def test_rollout_is_a_simulation_of_the_system_bit_for_bit(scenario, models, end_of_motion):
    """Every state of a Drake simulation of the system alone, from a later start time too,
    is the rollout's: the same update on the same arrays."""
    from pydrake.systems.analysis import Simulator

    system = make_system(scenario, period=0.002)
    model, start = models[1], np.array([0.05, -0.02, 0.07])
    horizon, hold = scenario.duration + 0.3, scenario.duration
    times, states = system.Rollout(model, start, horizon, hold, end_of_motion)
    assert times.size == round(horizon / 0.002) + 1 and states.shape == (times.size, 6)
    np.testing.assert_array_equal(times, 0.002 * np.arange(times.size))
    for start_time in (0.0, 3.0):
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
        context.SetTime(start_time)
        system.SetModel(context, model, horizon, start_time, hold, end_of_motion)
        system.SetSpringDamperState(context, start)
        simulator.Initialize()
        for k in (1, 2, 150, 296, times.size - 1):  # AdvanceTo(t_k) leaves x_k
            simulator.AdvanceTo(start_time + times[k])
            np.testing.assert_array_equal(context.get_discrete_state(0).get_value(), states[k])


def test_parameters_evaluate_the_attractor_on_the_end_of_motion_clock(scenario, models):
    model = models[0]
    hold = scenario.duration
    for end_of_motion in ("extrapolate", "hold", "brake"):
        parameters = DsGmrParameters(model, PERIOD, 0.8, 0.0, hold, None, end_of_motion)
        times = PERIOD * np.arange(parameters.attractor_table.shape[0])
        np.testing.assert_array_equal(
            parameters.attractor_table,
            model.attractor(model.attractor_clock(times, hold, end_of_motion)),
        )
        # Beyond the table, the same clock: the held attractor.
        np.testing.assert_allclose(
            parameters.attractor(200), parameters.attractor_table[-1], rtol=0, atol=1e-15
        )
    paper = DsGmrParameters(model, PERIOD, 0.8, 0.0, hold)
    braked = DsGmrParameters(model, PERIOD, 0.8, 0.0, hold, None, "brake")
    last = int(model.last_mean_time // PERIOD)
    assert 0 < last < round(hold / PERIOD)
    np.testing.assert_array_equal(
        braked.attractor_table[: last + 1], paper.attractor_table[: last + 1]
    )
    assert not np.allclose(braked.attractor_table[-1], paper.attractor_table[-1], atol=1e-4)
