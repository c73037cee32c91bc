"""``tpdrake reproduce --record`` with a target schedule, a push and a start offset.

Each recording is read back from the HTML (the msgpack commands StaticHtml
embeds): the goal marker's keyframes follow the schedule (held, jumped at the
jump's time, on the straight line of a move), the push's arrow is shown
exactly while the pulse acts, at the pushed link's origin and along the
force, and the robot's first recorded pose is the offset start.
"""

import base64
import json
import re

import msgpack
import numpy as np
import pytest

from tpdrake.cli import main
from tpdrake.drake.adaptive_recording import PUSH_ARROW_METRES_PER_NEWTON

PARAMS = [0.0, 0.0, 0.05, 0.4, 0.0, 0.1]
"""A reaching query: the start (x, y, z), then the goal [m]."""
MOVED = [0.0, 0.0, 0.05, 0.4, 0.1, 0.1]
"""The same start, the goal 0.1 m along y."""
FPS = 32.0
"""Frames per second of the recordings (the visualizer's publish period 1/32 s)."""


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("adaptive_recording") / "reaching.npz"
    assert main(["learn", "reaching-paper", "--trials", "2", "-o", str(path)]) == 0
    return path


def record(capsys, model, html, *extra) -> dict:
    """Run ``reproduce --record html`` with ``extra``; its JSON output."""
    code = main(
        ["reproduce", "reaching-paper", "--model", str(model), "--params"]
        + [str(v) for v in PARAMS]
        + ["--record", str(html), *extra]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err
    assert html.is_file()
    return json.loads(captured.out)


def commands(html) -> list[dict]:
    """The Meshcat commands StaticHtml embeds in ``html`` (msgpack in data: URLs), decoded."""
    text = html.read_text(encoding="utf-8")
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', text)
    return [
        msgpack.unpackb(base64.b64decode(blob), raw=False, strict_map_key=False) for blob in blobs
    ]


def tracks(html) -> dict:
    """``{(path, property): [(frame, value), ...]}`` of the recording's animation."""
    (decoded,) = [c for c in commands(html) if c["type"] == "set_animation"]
    result = {}
    for clip in decoded["animations"]:
        assert clip["clip"]["fps"] == FPS
        for track in clip["clip"]["tracks"]:
            keys = [(key["time"], key["value"]) for key in track["keys"]]
            result[(clip["path"], track["name"].lstrip("."))] = keys
    return result


GOAL = ("/drake/targets/goal", "position")


def test_the_goal_jumps_in_the_recording_at_the_schedules_time(capsys, model, tmp_path):
    html = tmp_path / "jump.html"
    out = record(capsys, model, html, "--target-schedule", "0.5:" + ",".join(map(str, MOVED)))
    assert out["schedule_changes"] == 1 and out["final_error_to_last_goal_m"] < 0.01
    keys = dict(tracks(html)[GOAL])
    jump_frame = int(np.floor(0.5 * FPS))  # the frame of a time is its floor
    assert min(keys) == 0 and max(keys) >= jump_frame + 10
    for frame, position in keys.items():
        expected = MOVED[3:] if frame >= jump_frame else PARAMS[3:]
        np.testing.assert_allclose(position, expected, atol=1e-12)


def test_the_goal_follows_a_moving_target_in_the_recording(capsys, model, tmp_path):
    html = tmp_path / "move.html"
    out = record(capsys, model, html, "--target-schedule", "0.2..0.5:" + ",".join(map(str, MOVED)))
    assert out["target_schedule"][1] == [[0.2, 0.5], MOVED]
    assert out["schedule_changes"] == round(0.3 / 0.002)  # one per update of the system
    keys = dict(tracks(html)[GOAL])
    start, goal = np.array(PARAMS[3:]), np.array(MOVED[3:])
    inside = 0
    for frame, position in keys.items():
        # The schedule's goal at the frame's time, on the line at the move's fraction
        # (its entries hold one 2 ms update each).
        fraction = float(np.clip((frame / FPS - 0.2) / 0.3, 0.0, 1.0))
        np.testing.assert_allclose(
            position, start + fraction * (goal - start), atol=0.1 * 0.002 / 0.3
        )
        inside += 0.0 < fraction < 1.0
    assert inside >= 8  # the frames of the 0.3 s move


def test_the_push_is_an_arrow_at_the_link_while_it_acts(capsys, model, tmp_path):
    html = tmp_path / "push.html"
    out = record(capsys, model, html, "--push", "point_tool:0,20,0:0.3:0.2")
    assert out["push"]["force_n"] == [0.0, 20.0, 0.0]
    animation = tracks(html)
    on, off = int(np.floor(0.3 * FPS)), int(np.floor(0.5 * FPS))
    for part in ("head", "shaft"):
        assert animation[(f"/drake/pushes/push/{part}", "visible")] == [
            (0, False),
            (on, True),
            (off, False),
        ]
    positions = dict(animation[("/drake/pushes/push", "position")])
    assert sorted(positions) == list(range(on, off + 1))
    # At the pushed point's origin: the point robot's body, drawn by the visualizer.
    body = dict(animation[("/drake/visualizer/point3/point_body", "position")])
    for frame, position in positions.items():
        np.testing.assert_allclose(position, body[frame], atol=0.01)
    # Pointing along the force: the arrow frame's +z (back along the shaft) is -y.
    quaternions = dict(animation[("/drake/pushes/push", "quaternion")])
    x, y, z, w = quaternions[on]
    z_axis = [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)]
    np.testing.assert_allclose(z_axis, [0.0, -1.0, 0.0], atol=1e-12)
    # As long as the force says: the shaft's far end is PUSH_ARROW_METRES_PER_NEWTON |F| away.
    shaft = "/drake/pushes/push/shaft"
    (cylinder,) = [c for c in commands(html) if c["type"] == "set_object" and c["path"] == shaft]
    (placed,) = [c for c in commands(html) if c["type"] == "set_transform" and c["path"] == shaft]
    height = cylinder["object"]["geometries"][0]["height"]
    assert placed["matrix"][14] + 0.5 * height == pytest.approx(PUSH_ARROW_METRES_PER_NEWTON * 20)


def test_a_schedule_with_a_push_and_an_offset_start_is_recorded(capsys, model, tmp_path):
    html = tmp_path / "all.html"
    offset = [0.05, 0.0, 0.0]
    out = record(
        capsys,
        model,
        html,
        "--target-schedule",
        "0.5:" + ",".join(map(str, MOVED)),
        "--push",
        "point_tool:0,0,20:0.3:0.1",
        "--start-offset",
        *map(str, offset),
    )
    assert out["start_offset"] == offset and out["push"]["link"] == "point_tool"
    assert out["final_error_to_last_goal_m"] < 0.01
    animation = tracks(html)
    assert GOAL in animation and ("/drake/pushes/push", "position") in animation
    # The robot's first recorded pose is the offset start.
    (first, *_) = animation[("/drake/visualizer/point3/point_body", "position")]
    np.testing.assert_allclose(first[1], np.add(PARAMS[:3], offset), atol=1e-9)


def test_an_unknown_link_is_one_line_before_anything_is_drawn(capsys, model, tmp_path):
    html = tmp_path / "r.html"
    code = main(
        ["reproduce", "reaching-paper", "--model", str(model), "--params"]
        + [str(v) for v in PARAMS]
        + ["--record", str(html), "--push", "elbow:0,0,1:0.1:0.1"]
    )
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "the robot has no link 'elbow'" in lines[0], err
    assert not html.exists()
