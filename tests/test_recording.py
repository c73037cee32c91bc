"""Meshcat recordings: a self-contained HTML file that really draws the robot."""

import base64
import dataclasses
import math
import re
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.image import imread
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tpdrake.campaign.plots import plot_paths
from tpdrake.config import BoxObstacle, PlantConfig, Scenario, load_scenario
from tpdrake.drake import recording
from tpdrake.drake.recording import (
    CAMERA_DIRECTION,
    CAMERA_FIELD_OF_VIEW_DEG,
    camera_pose,
    draw_growing_trace,
    draw_paths,
    draw_targets,
    finish_recording,
    is_listening,
    local_meshcat,
    record_reproductions,
    save_recording_html,
)
from tpdrake.drake.robots import add_obstacles, add_robot, tip_frame
from tpdrake.drake.teachers import make_demonstrations
from tpdrake.learner import reaching_demonstrations

WAM = PlantConfig(
    model="package://tpdrake/wam4.urdf",
    tip_frame="wam_tool",
    kp=[1.0] * 4,
    kd=[1.0] * 4,
    start_posture=[0.0, -0.6, 0.0, 2.2],
    obstacles=[BoxObstacle(center=[0.45, 0.0, 0.45], size=[0.2, 0.1, 0.9])],
)
TRACE_SAMPLES = 201  # more than the 100-piece cap of draw_growing_trace
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--window-size=800,600",
    "--timeout=10000",
]


def record_wam(path, *, show_robot: bool = True):
    """Simulate the unactuated WAM for 0.2 s with recording; save the HTML.

    Returns the tip positions (M, 3) of the trace. With ``show_robot=False``
    the robot's visual geometry is hidden (everything else identical), as
    the background for the screenshot comparison.
    """
    with local_meshcat() as meshcat:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
        add_robot(plant, WAM)
        add_obstacles(plant, WAM)
        plant.Finalize()
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams()
        )
        diagram = builder.Build()
        simulator = Simulator(diagram)
        plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        plant.SetPositions(plant_context, WAM.start_posture)
        plant.get_actuation_input_port().FixValue(plant_context, np.zeros(4))
        tool = tip_frame(plant, WAM)

        visualizer.StartRecording()
        times = np.linspace(0.0, 0.2, TRACE_SAMPLES)
        tip = []
        for t in times:
            simulator.AdvanceTo(t)
            tip.append(tool.CalcPoseInWorld(plant_context).translation())
        tip = np.array(tip)

        meshcat.SetCameraPose(camera_in_world=[1.3, -1.5, 1.1], target_in_world=[0.2, 0.0, 0.6])
        if not show_robot:
            meshcat.SetProperty("visualizer/wam4", "visible", False)
        draw_targets(meshcat, [[0.6, 0.3, 0.4], [0.6, -0.3, 0.4]])
        offset = np.array([0.0, 0.1, 0.0])
        draw_paths(meshcat, [tip + offset, tip - offset])
        draw_growing_trace(meshcat, "trial_0", times, tip)
        written = finish_recording(visualizer, meshcat, path)
        assert written == path
        del meshcat, visualizer, diagram, simulator, plant, scene_graph, plant_context, tool
    return tip


def embedded_commands(html: str) -> list[bytes]:
    """The msgpack-encoded Meshcat commands StaticHtml embeds as data: URLs."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', html)
    return [base64.b64decode(blob) for blob in blobs]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recording")
    with_robot, without_robot = folder / "wam.html", folder / "no_robot.html"
    tip = record_wam(with_robot)
    record_wam(without_robot, show_robot=False)
    return with_robot, without_robot, tip


def test_recording_is_one_self_contained_html_file(recordings):
    path, _, _ = recordings
    html = path.read_text(encoding="utf-8")
    assert html.lstrip().lower().startswith("<!doctype html") or html.lstrip().startswith("<html")
    assert html.rstrip().endswith("</html>")
    assert not re.search(r"<script[^>]*\ssrc\s*=", html, re.IGNORECASE)
    assert not re.search(r"<link[^>]*\shref\s*=\s*[\"']https?://", html, re.IGNORECASE)
    # Atomic write: no temporary file left beside it; readable permissions.
    assert sorted(p.name for p in path.parent.iterdir()) == ["no_robot.html", "wam.html"]
    assert path.stat().st_mode & 0o044


def test_recording_holds_the_animation_and_the_extras(recordings):
    path, _, _ = recordings
    commands = embedded_commands(path.read_text(encoding="utf-8"))
    animations = [c for c in commands if b"set_animation" in c]
    assert len(animations) == 1
    animation = animations[0]
    # The robot's links move in the recording.
    for link in ("wam_link_1", "wam_link_4"):
        assert f"/drake/visualizer/wam4/{link}".encode() in animation
    # The growing trace: at most 100 pieces, each with "visible" keyframes.
    pieces = set(re.findall(rb"/drake/traces/trial_0/(\d{3})", animation))
    assert len(pieces) == 100
    assert animation.count(b"visible") == 100
    objects = b"".join(c for c in commands if b"set_object" in c)
    for extra in (b"/drake/targets/0", b"/drake/targets/1", b"/drake/demonstrations/1"):
        assert extra in objects
    assert b"/drake/visualizer/obstacle_0" in objects


def test_trace_validates_its_input():
    with local_meshcat() as meshcat:
        with pytest.raises(ValueError, match="shape"):
            draw_growing_trace(meshcat, "bad", np.zeros(3), np.zeros((4, 3)))
        with pytest.raises(ValueError, match="non-decreasing"):
            draw_growing_trace(meshcat, "bad", [0.0, 1.0, 0.5], np.zeros((3, 3)))
        with pytest.raises(ValueError, match=r"\(N, 3\)"):
            draw_targets(meshcat, np.zeros((2, 2)))
        del meshcat


def screenshots(jobs, folder, extra_flags=()) -> dict:
    """Render each ``{name: html_path}`` with headless Chromium, in parallel.

    Returns ``{name: image (H, W, 3) floats in [0, 1]}``.
    """
    running = {}
    for name, html_path in jobs.items():
        png = folder / f"{name}.png"
        command = [
            shutil.which("chromium"),
            *CHROMIUM_FLAGS,
            *extra_flags,
            f"--user-data-dir={folder / f'profile_{name}'}",
            f"--screenshot={png}",
            html_path.resolve().as_uri(),
        ]
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        running[name] = (png, process)
    images = {}
    for name, (png, process) in running.items():
        try:
            process.wait(timeout=90)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            pytest.fail(f"chromium did not write {png.name} within 90 s")
        assert png.is_file(), f"chromium exited with {process.returncode}, wrote no {png.name}"
        images[name] = imread(png)[..., :3]
    return images


needs_chromium = pytest.mark.skipif(
    shutil.which("chromium") is None or sys.platform != "linux",
    reason="chromium is not installed (Debian package 'chromium'; .ci/run installs it)",
)


@needs_chromium
def test_headless_chromium_draws_the_robot(recordings, tmp_path):
    with_robot, without_robot, _ = recordings
    images = screenshots({"wam": with_robot, "no_robot": without_robot}, tmp_path)
    image, background = images["wam"], images["no_robot"]
    assert image.shape == background.shape == (600, 800, 3)

    # Pixels that change when only the robot's visual geometry is hidden.
    robot = np.abs(image - background).max(axis=2) > 0.1
    count = int(robot.sum())
    assert count > 3000, f"only {count} pixels show the robot"
    rows, cols = np.nonzero(robot)
    # The camera looks at the arm: it is drawn in the middle of the image.
    assert 150 < rows.mean() < 450 and 200 < cols.mean() < 600
    # Both the light links and the dark joints are drawn.
    brightness = image[robot].mean(axis=1)
    assert (brightness > 0.75).sum() > 500
    assert (brightness < 0.3).sum() > 200


def record_circle_trace(path, duration: float) -> None:
    """A red circle trace drawn over ``duration`` seconds, seen from above."""
    with local_meshcat() as meshcat:
        meshcat.StartRecording()
        times = np.linspace(0.0, duration, 200)
        angle = 2.0 * np.pi * times / duration
        points = np.column_stack([0.5 * np.cos(angle), 0.5 * np.sin(angle), 0.3 + 0.0 * angle])
        meshcat.SetCameraPose(camera_in_world=[0.0, -0.01, 2.0], target_in_world=[0.0, 0.0, 0.0])
        draw_growing_trace(meshcat, "circle", times, points, line_width=5.0)
        meshcat.StopRecording()
        meshcat.PublishRecording()
        save_recording_html(meshcat, path)
        del meshcat


@needs_chromium
def test_trace_grows_during_playback(tmp_path):
    """3 s (virtual) into playback, an 8 s trace is partly drawn, a 0.1 s one fully."""
    record_circle_trace(tmp_path / "short.html", 0.1)
    record_circle_trace(tmp_path / "long.html", 8.0)
    images = screenshots(
        {"short": tmp_path / "short.html", "long": tmp_path / "long.html"},
        tmp_path,
        extra_flags=["--virtual-time-budget=3000"],
    )

    def red_pixels(image):
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        return int(((r > 0.45) & (r > g + 0.2) & (r > b + 0.2)).sum())

    full, partial = red_pixels(images["short"]), red_pixels(images["long"])
    assert full > 300, f"the finished trace shows only {full} red pixels"
    assert 0.1 * full < partial < 0.8 * full, (partial, full)


def _open_and_close_meshcat() -> int:
    with local_meshcat() as meshcat:
        port = meshcat.port()
        assert is_listening(port)
        assert meshcat.web_url().startswith("http://localhost:")
    return port


def test_server_is_closed_after_the_block():
    with local_meshcat() as meshcat:
        port = meshcat.port()
        assert is_listening(port)
        del meshcat
    assert not is_listening(port)
    # Used inside a function: the names die on return, so does the server.
    assert not is_listening(_open_and_close_meshcat())


def listening_addresses(port: int) -> set[str]:
    """Hex local addresses (``/proc/net/tcp*`` notation) listening on ``port``."""
    addresses = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            with open(table) as stream:
                rows = [line.split() for line in stream.read().splitlines()[1:]]
        except FileNotFoundError:
            continue
        for row in rows:
            address, hex_port = row[1].split(":")
            if row[3] == "0A" and int(hex_port, 16) == port:  # 0A = LISTEN
                addresses.add(address)
    return addresses


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc/net/tcp")
def test_server_listens_on_localhost_only():
    loopback = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1
    with local_meshcat() as meshcat:
        addresses = listening_addresses(meshcat.port())
        del meshcat
    assert addresses and addresses <= loopback, addresses


def test_save_recording_html_creates_folders(tmp_path):
    with local_meshcat() as meshcat:
        draw_targets(meshcat, [[0.0, 0.0, 0.0]])
        path = save_recording_html(meshcat, tmp_path / "deep" / "scene.html")
        del meshcat
    assert path.read_text(encoding="utf-8").rstrip().endswith("</html>")
    assert [p.name for p in path.parent.iterdir()] == ["scene.html"]


# --- Reproductions recorded: the camera framed on the robot and its targets ---------------


def shortened(scenario: Scenario, n_samples: int = 60) -> Scenario:
    """A copy whose motion lasts ``(n_samples - 1) dt`` (plus the settle)."""
    return scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, n_samples=n_samples)
    )


class Holding:
    """A predictor without a trajectory: the robot holds its start (a cheap trial)."""

    def predict(self, task_params):
        return None


def in_view(camera, target, points) -> np.ndarray:
    """Angle [rad] (N,) of each point from the camera's line of sight."""
    sight = (target - camera) / np.linalg.norm(target - camera)
    rays = points - camera
    cosine = rays @ sight / np.linalg.norm(rays, axis=1)
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def test_camera_pose_sees_every_point_and_fills_the_view():
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.2, -0.5, 0.0], [0.8, 0.5, 1.0], size=(200, 3))
    camera, target = camera_pose(points)
    np.testing.assert_allclose(target, 0.5 * (points.min(axis=0) + points.max(axis=0)))
    direction = np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    np.testing.assert_allclose((camera - target) / np.linalg.norm(camera - target), direction)
    half = math.radians(CAMERA_FIELD_OF_VIEW_DEG / 2)
    angles = in_view(camera, target, points)
    assert angles.max() < half  # everything inside the vertical field of view
    assert angles.max() > 0.4 * half  # and not a speck in its middle
    with pytest.raises(ValueError, match="at least one point"):
        camera_pose(np.zeros((0, 3)))


def three_js(p) -> list[float]:
    """Drake's z-up world point in Meshcat's three.js (y-up) frame: (x, z, -y)."""
    return [p[0], p[2], -p[1]]


def msgpack_vector(command: bytes, after: bytes) -> list[float]:
    """The three float64s of the msgpack array that follows ``after`` in a command."""
    start = command.index(after) + len(after)
    assert command[start] == 0x93, "a msgpack array of 3"
    values = []
    for k in range(3):
        offset = start + 1 + 9 * k
        assert command[offset] == 0xCB, "a msgpack float64"
        values.append(struct.unpack(">d", command[offset + 1 : offset + 9])[0])
    return values


def test_recorded_reproductions_open_framed_on_the_robot_and_its_targets(tmp_path, monkeypatch):
    scenario = shortened(load_scenario("reaching"))
    demos = reaching_demonstrations(scenario.demonstrations, np.random.default_rng(1), 4)
    queries = demos.task_params[:2] + np.array([0.0, 0.0, 0.0, 0.05, -0.05, 0.02])
    poses = []
    frame_camera = recording.frame_camera

    def spy(meshcat, points):
        poses.append(frame_camera(meshcat, points))
        return poses[-1]

    monkeypatch.setattr(recording, "frame_camera", spy)
    html_path = tmp_path / "recording.html"
    results = record_reproductions(scenario, Holding(), demos, queries, html_path=html_path)
    assert len(results) == 2
    ((camera, target),) = poses
    commands = embedded_commands(html_path.read_text(encoding="utf-8"))
    (set_target,) = [c for c in commands if b"set_target" in c]
    np.testing.assert_allclose(msgpack_vector(set_target, b"value"), three_js(target))
    (position,) = [c for c in commands if b"/Cameras/default/rotated/<object>" in c]
    assert b"position" in position
    np.testing.assert_allclose(msgpack_vector(position, b"value"), three_js(camera))
    # What the camera frames: the targets, the demonstrations and the robot at its start.
    half = math.radians(CAMERA_FIELD_OF_VIEW_DEG / 2)
    framed = np.vstack([queries[:, 3:], queries[:, :3], *demos.positions])
    assert in_view(camera, target, framed).max() < half
    # Close to them: the default camera stood 3.2 m from the origin.
    assert np.linalg.norm(camera - target) < 2.0


def test_wam_paths_plot_has_the_pillar(tmp_path):
    """record_reproductions hands its paths over; the campaign's plot draws them with the pillar."""
    scenario = load_scenario("wam")
    demos = make_demonstrations(scenario, np.random.default_rng(0), 2)
    handed = []
    queries = demos.task_params[:1]
    (trial,) = record_reproductions(
        scenario, Holding(), demos, queries, html_path=None, on_paths=handed.append
    )
    (paths,) = handed
    assert len(paths.demonstrated) == 2 and paths.bodies == []  # the WAM measures its tip
    np.testing.assert_array_equal(paths.reproduced[0], trial.tip_positions)
    np.testing.assert_allclose(paths.targets, queries)  # the targets are the task parameters
    plot_path = tmp_path / "paths.png"
    figure = plot_paths(
        paths.demonstrated,
        paths.reproduced,
        paths.targets,
        plot_path,
        paths.bodies,
        scenario.plant.obstacles,
    )
    assert plot_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pillars = [a for a in figure.findobj() if a.get_gid() == "obstacle_0"]
    assert len(pillars) == 1 and len(scenario.plant.obstacles) == 1
    assert len(pillars[0].get_paths()) == 6  # the box's faces
