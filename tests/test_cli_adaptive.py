"""``tpdrake reproduce`` with a target schedule, a push and a start offset, end to end.

Each option runs through :func:`tpdrake.cli.main` on a model learnt at a tiny
size: a goal that jumps is reached, a zero push is the plain trial, a start
offset is where the trial starts, and bad values are one-line errors (exit 2).
"""

import json

import numpy as np
import pytest

from tpdrake.cli import main

PARAMS = [0.0, 0.0, 0.05, 0.4, 0.0, 0.1]
"""A reaching query: the start (x, y, z), then the goal [m]."""


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("adaptive") / "reaching.npz"
    assert main(["learn", "reaching-paper", "--trials", "2", "-o", str(path)]) == 0
    return path


def reproduce(capsys, model, *extra):
    code, out, err = run_cli(
        capsys, "reproduce", "reaching-paper", "--model", model, "--params", *PARAMS, *extra
    )
    assert code == 0, err
    return json.loads(out)


def test_a_scheduled_goal_jump_ends_at_the_new_goal(capsys, model):
    first, last = np.array(PARAMS[3:]), np.add(PARAMS[3:], [0.0, 0.1, 0.0])
    target = ",".join(str(v) for v in [*PARAMS[:3], *last])
    out = reproduce(capsys, model, "--target-schedule", f"0.5:{target}")
    assert out["target_schedule"] == [[0.0, PARAMS], [0.5, [*PARAMS[:3], *last]]]
    tip = np.array(out["final_tip"])
    assert out["final_error_to_last_goal_m"] == pytest.approx(np.linalg.norm(tip - last))
    assert out["final_error_to_last_goal_m"] < 0.01
    assert np.linalg.norm(tip - first) > 0.09
    # The plain trial for the first goal ends there, not at the jumped one.
    plain = np.array(reproduce(capsys, model)["final_joint_positions"])
    assert np.linalg.norm(plain - first) < 0.01
    assert len(out["peak_commanded_acceleration"]) == 3
    assert all(value > 0 for value in out["peak_commanded_acceleration"])


def test_a_zero_push_is_the_plain_trial_and_a_real_one_is_recovered(capsys, model):
    plain = reproduce(capsys, model)
    zero = reproduce(capsys, model, "--push", "point_tool:0,0,0:0.3:0.2")
    assert zero["final_joint_positions"] == plain["final_joint_positions"]
    assert zero["max_tracking_error"] == plain["max_tracking_error"]
    assert zero["push"] == {
        "link": "point_tool",
        "force_n": [0.0, 0.0, 0.0],
        "start_s": 0.3,
        "duration_s": 0.2,
    }
    assert zero["start_offset"] is None
    pushed = reproduce(capsys, model, "--push", "point_tool:0,20,0:0.3:0.2")
    # The push drags the robot off its reference, which it then reaches again.
    assert pushed["max_tracking_error"] > 5 * plain["max_tracking_error"]
    assert pushed["final_point_error_m"] < 0.01


def test_a_start_offset_starts_the_trial_there(capsys, model):
    offset = [0.05, -0.03, 0.0]
    out = reproduce(capsys, model, "--start-offset", *offset)
    assert out["start_offset"] == offset and out["push"] is None
    start = np.array(out["measured_task_params"][:3])
    np.testing.assert_allclose(start, np.add(PARAMS[:3], offset), atol=1e-9)
    assert out["final_point_error_m"] < 0.01


TARGET = ",".join(str(v) for v in PARAMS)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--target-schedule", "0.5"], "must be T:V,V,..."),
        (["--target-schedule", "x:" + TARGET], "time 'x' must be comma-separated numbers"),
        (["--target-schedule", "0.5:1,2"], "needs 6 values, got 2"),
        (["--target-schedule", "0:" + TARGET], "must be > 0 and increase"),
        (["--target-schedule", "0.5:" + TARGET, "0.4:" + TARGET], "must be > 0 and increase"),
        (["--target-schedule", "99:" + TARGET], "before the trial's end"),
        (["--push", "point_tool:0,0:0.3:0.2"], "force '0,0' needs 3 values"),
        (["--push", "point_tool:0,0,0:0.3"], "must be LINK:FX,FY,FZ:START:DURATION"),
        (["--push", "point_tool:0,0,nan:0.3:0.2"], "must be finite numbers"),
        (["--push", "point_tool:0,0,0:0.3:-1"], "must be >= 0"),
        (["--push", "elbow:0,0,0:0.3:0.2"], "the robot has no link 'elbow'"),
        (["--start-offset", "0.1", "0.2"], "needs 3 finite values (one per joint)"),
        (
            ["--target-schedule", "0.5:" + TARGET, "--save-trajectory", "{tmp}/t.npz"],
            "--save-trajectory saves the undisturbed reference",
        ),
        (
            ["--start-offset", "0", "0", "0", "--save-trajectory", "{tmp}/t.npz"],
            "drop it or --start-offset",
        ),
        (["--target-schedule", "0.5..0.5:" + TARGET], "must be > 0 and increase"),
        (["--target-schedule", "0.2..0.5:" + TARGET, "0.4:" + TARGET], "must be > 0 and increase"),
        (["--target-schedule", "0.2..x:" + TARGET], "time 'x' must be comma-separated numbers"),
        (["--target-schedule", "0.5..0.501:" + TARGET], "at least one update period"),
        (["--target-schedule", "0.2..99:" + TARGET], "before the trial's end"),
    ],
)
def test_bad_values_are_one_line_errors(capsys, model, tmp_path, extra, message):
    extra = [value.replace("{tmp}", str(tmp_path)) for value in extra]
    code, out, err = run_cli(
        capsys, "reproduce", "reaching-paper", "--model", model, "--params", *PARAMS, *extra
    )
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith("tpdrake reproduce: error: ") and message in lines[0], err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_a_schedule_on_a_task_without_a_tip_goal_is_refused(capsys, tmp_path):
    path = tmp_path / "push.npz"
    assert main(["learn", "push", "--trials", "2", "-o", str(path)]) == 0
    capsys.readouterr()
    code, out, err = run_cli(
        capsys, "reproduce", "push", "--model", path, "--params", 0, 0,
        "--target-schedule", "0.5:0.1,0",
    )  # fmt: skip
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert "does not measure the tip at a 3-D goal" in lines[0]
