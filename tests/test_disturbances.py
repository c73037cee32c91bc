"""Pushes and other starts of a trial in Drake, and scripts/disturbances.py at a tiny size.

The references: the undisturbed trial of an executor built without a push
source (a zero push and a zero start offset must give its logged states bit
for bit); the tip's deviation from that trial for a real push; the start
posture read back from the logged states; a closed form for the recovery time.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from tpdrake.config import load_scenario
from tpdrake.drake.disturbances import DisturbanceError, Push
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.learner import start_position

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "disturbances.py"

PUSH = Push("wam_tool", (0.0, 0.0, 50.0), 0.6, 0.1)
"""A push that moves the WAM's tip several centimetres off its path."""


def load_script():
    spec = importlib.util.spec_from_file_location("disturbances_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def wam_case(wam_run):
    """(scenario, step-3 trajectory model, query) of a tiny WAM run."""
    query = np.asarray(wam_run["record"]["queries"][0], dtype=float)
    return load_scenario("wam"), wam_run["model"].predict(query), query


@pytest.fixture(scope="module")
def executors(wam_case):
    """An executor without a push source and one with it."""
    scenario = wam_case[0]
    return DrakeExecutor(scenario), DrakeExecutor(scenario, pushes=True)


def logged_states(executor: DrakeExecutor) -> np.ndarray:
    """The robot's logged states of the executor's latest trial (every plant step)."""
    trial = executor.trial_diagram
    return trial.state_log.FindLog(executor.simulator.get_context()).data().copy()


def test_zero_push_is_the_undisturbed_trial(wam_case, executors):
    _, model, query = wam_case
    plain, pushable = executors
    reference = plain.run(model, query)
    states = logged_states(plain)
    for push in (None, Push("wam_tool", (0.0, 0.0, 0.0), 0.6, 0.1)):
        result = pushable.run(model, query, push=push)
        assert np.array_equal(logged_states(pushable), states)
        assert np.array_equal(result.measured, reference.measured)


def test_push_moves_the_tip_and_the_arm_recovers(wam_case, executors):
    scenario, model, query = wam_case
    plain, pushable = executors
    reference = plain.run(model, query)
    pushed = pushable.run(model, query, push=PUSH)
    deviation = np.linalg.norm(pushed.tip_positions - reference.tip_positions, axis=1)
    before = pushed.times < PUSH.start
    assert np.all(deviation[before] == 0.0)  # nothing acts before the pulse
    assert deviation.max() >= 0.05
    peak_time = pushed.times[deviation.argmax()]
    assert PUSH.start < peak_time < scenario.duration
    assert deviation[-1] < 1e-3  # back on the undisturbed path at the end
    error = scenario.layout.final_point_error(query, pushed.measured)
    reference_error = scenario.layout.final_point_error(query, reference.measured)
    assert abs(error - reference_error) < 1e-3
    # The next undisturbed trial of the same executor forgets the push.
    again = pushable.run(model, query)
    assert np.array_equal(again.joint_positions, reference.joint_positions)


def test_zero_offset_is_todays_trial(wam_case, executors):
    _, model, query = wam_case
    plain = executors[0]
    plain.run(model, query)
    states = logged_states(plain)
    plain.run(model, query, start_offset=np.zeros(4))
    assert np.array_equal(logged_states(plain), states)


def test_offset_start_starts_there_at_rest_and_reaches(wam_case, executors):
    scenario, model, query = wam_case
    plain = executors[0]
    reference = plain.run(model, query)
    offset = np.array([0.2, -0.2, 0.2, -0.2])
    result = plain.run(model, query, start_offset=offset)
    states = logged_states(plain)
    start = start_position(scenario, query) + offset
    np.testing.assert_array_equal(states[:4, 0], start)
    np.testing.assert_array_equal(states[4:, 0], np.zeros(4))
    desired = plain.trial_diagram.desired_log.FindLog(plain.simulator.get_context()).data()
    np.testing.assert_array_equal(desired[:, 0], np.concatenate([start, np.zeros(4)]))
    assert np.linalg.norm(result.tip_positions[0] - reference.tip_positions[0]) > 0.05
    error = scenario.layout.final_point_error(query, result.measured)
    reference_error = scenario.layout.final_point_error(query, reference.measured)
    assert abs(error - reference_error) < 1e-3


def test_bad_disturbances_are_user_errors(wam_case, executors):
    _, model, query = wam_case
    plain, pushable = executors
    with pytest.raises(DisturbanceError, match="pushes=True"):
        plain.run(model, query, push=PUSH)
    with pytest.raises(DisturbanceError, match="no link 'elbow'"):
        pushable.run(model, query, push=Push("elbow", (1.0, 0.0, 0.0), 0.1, 0.1))
    with pytest.raises(DisturbanceError, match="one value per joint"):
        plain.run(model, query, start_offset=np.zeros(3))
    with pytest.raises(DisturbanceError, match="3 finite numbers"):
        Push("wam_tool", (1.0, 0.0), 0.1, 0.1)  # type: ignore[arg-type]
    with pytest.raises(DisturbanceError, match=">= 0"):
        Push("wam_tool", (1.0, 0.0, 0.0), -0.1, 0.1)


def test_recovery_time_closed_form():
    script = load_script()
    times = np.arange(6) * 0.1
    # Above the bound at 0.2 and 0.3 s, below from 0.4 s: recovered 0.4 - 0.1 s after a 0.1 s push.
    deviation = np.array([0.0, 0.0, 0.5, 0.2, 0.05, 0.0])
    assert script.recovery_time(times, deviation, 0.1, 0.1) == pytest.approx(0.3)
    assert script.recovery_time(times, np.zeros(6), 0.1, 0.1) == 0.0
    assert script.recovery_time(times, np.full(6, 0.2), 0.1, 0.1) is None


def test_script_at_a_tiny_size(tmp_path):
    script = load_script()
    output = tmp_path / "summary.json"
    arguments = ["wam", "--runs", "1", "--queries", "1", "--trials", "2", "-o", str(output)]
    arguments += ["--coupling", "open_loop", "reset", "--coupling-bound", "0.05"]
    assert script.main(arguments) == 0
    result = json.loads(output.read_text())
    assert list(result["couplings"]) == ["open_loop", "reset"]
    for coupling in ("open_loop", "reset"):
        summary = result["couplings"][coupling]["summary"]
        assert summary["cases"] == 1
        (case,) = result["couplings"][coupling]["cases"]
        assert case["peak_deviation_m"] >= 0.05
        assert summary["pushed_enough"] == 1
        # Undisturbed, the tiny run's arm never strays 0.05 rad from its reference.
        assert case["reference_equals_open_loop"]
        assert case["push_clock_lag_s"] == pytest.approx(0.0, abs=1e-9)
    open_loop, reset = (result["couplings"][c]["cases"][0] for c in ("open_loop", "reset"))
    assert open_loop["reference_error_m"] == reset["reference_error_m"]
    assert open_loop["push_error_m"] != reset["push_error_m"]
    assert len(open_loop["push_saturated_steps"]) == 4
    assert case["recovery_time_s"] is not None and 0.0 < case["recovery_time_s"] < 2.0
    assert np.allclose(np.abs(case["start_offset_rad"]), 0.2)
    assert case["offset_start_tip_shift_m"] > 0.0
    assert summary["push_error_m"]["median"] == case["push_error_m"]
