"""Meshcat scene extras and recordings saved as self-contained HTML.

Only Drake's own :class:`~pydrake.geometry.Meshcat` is used (never the
separate ``meshcat`` PyPI client). The server listens on localhost only, on a
port the operating system picks.

Recording workflow::

    with local_meshcat() as meshcat:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
        ...  # robots.add_robot, robots.add_obstacles, controllers
        plant.Finalize()
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams()
        )
        diagram = builder.Build()
        simulator = Simulator(diagram)
        visualizer.StartRecording()          # before simulating
        simulator.AdvanceTo(duration)
        draw_targets(meshcat, targets)       # scene extras, before finishing
        draw_paths(meshcat, demonstrated_tip_paths)
        draw_growing_trace(meshcat, "trial_0", times, tip_positions)
        finish_recording(visualizer, meshcat, "out/recording.html")

The obstacles need no extra drawing: :func:`tpdrake.drake.robots.add_obstacles`
registers them as visual geometry, which the ``MeshcatVisualizer`` shows
(illustration role) and records like the robot.

Extras live under their own top-level paths (``/targets``,
``/demonstrations``, ``/traces``), apart from the visualizer's
``/visualizer``, so redrawing one kind replaces only that kind.

:func:`frame_camera` points Meshcat's camera at a set of points (the viewer
otherwise opens 3 m from the origin, the arm small in a grey expanse).
:func:`record_reproductions` reproduces a task model for test queries in
Drake, one trial after another, into such a recording (framed on the robot,
its targets, the paths and the obstacles) and hands the tip paths
(:class:`ReproducedPaths`) to a caller that draws them, such as the
campaign's paths plot (:func:`tpdrake.campaign.plots.plot_paths`): drawing
figures is the layer above's business.
"""

import gc
import itertools
import math
import os
import socket
import weakref
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from tpdrake.config import Scenario
from tpdrake.drake.boxes import box_corners
from tpdrake.drake.simulation import DrakeExecutor, TrialResult
from tpdrake.files import write_text_atomic
from tpdrake.learner import Predictor, start_position
from tpdrake.numerics.demonstrations import Demonstrations

TARGET_RGBA = Rgba(0.1, 0.65, 0.2, 1.0)
"""Targets: green spheres."""
DEMONSTRATION_RGBA = Rgba(0.45, 0.45, 0.45, 1.0)
"""Demonstrated tip paths: grey lines."""
TRACE_RGBA = Rgba(0.85, 0.1, 0.1, 1.0)
"""Reproduced tip traces: red lines."""
BODY_TRACE_RGBA = Rgba(0.1, 0.3, 0.85, 1.0)
"""Traces of a measured body (the push task's box): blue lines."""

CAMERA_DIRECTION = (1.0, -1.3, 0.75)
"""From the framed points' centre towards the camera, in the world (any length):
in front of the robot (+x), to its right (-y) and above, so the robot, the
obstacle in front of it and targets on both sides are all seen."""
CAMERA_FIELD_OF_VIEW_DEG = 75.0
"""Vertical field of view of the Meshcat viewer's default perspective camera [deg]
(the viewer's own value)."""
CAMERA_MARGIN = 1.1
"""Camera distance over the least that keeps the points' bounding sphere in view."""
CAMERA_MIN_RADIUS = 0.1
"""Smallest framed radius [m] (one point alone is framed as a 0.1 m sphere)."""

ColorLike = Rgba | Sequence[float]


def _rgba(color: ColorLike) -> Rgba:
    """An :class:`Rgba` from an ``Rgba`` or an (r, g, b[, a]) sequence in [0, 1]."""
    if isinstance(color, Rgba):
        return color
    values = [float(c) for c in color]
    if len(values) not in (3, 4):
        raise ValueError(f"a colour needs 3 or 4 components in [0, 1], got {values}")
    return Rgba(*values)


def _points(points, name: str) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def is_listening(port: int, host: str = "127.0.0.1") -> bool:
    """True if something accepts TCP connections on ``host:port``."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.settimeout(1.0)
        return probe.connect_ex((host, port)) == 0


@contextmanager
def local_meshcat(port: int = 0) -> Iterator[Meshcat]:
    """A Drake Meshcat server bound to localhost only, closed when unused.

    Parameters
    ----------
    port : int
        TCP port; 0 (default) lets the operating system pick a free one,
        so parallel tests and scripts never collide. Read it back with
        ``meshcat.port()``.

    Notes
    -----
    Drake's Meshcat has no close method: its server thread stops in the C++
    destructor, when the last reference is gone. On exit this context
    manager clears the scene, drops its own reference and runs the garbage
    collector. References held elsewhere keep the server alive until they
    go too: the ``as`` name and any diagram holding a ``MeshcatVisualizer``
    on it. Use it inside a function (the names die on return) or ``del``
    them before leaving the block.
    """
    meshcat = Meshcat(MeshcatParams(host="localhost", port=port))
    alive = weakref.ref(meshcat)
    try:
        yield meshcat
    finally:
        meshcat.Delete()
        meshcat.DeleteAddedControls()
        del meshcat
        if alive() is not None:
            gc.collect()


def draw_targets(
    meshcat: Meshcat,
    points,
    radius: float = 0.015,
    rgba: ColorLike = TARGET_RGBA,
    prefix: str = "targets",
) -> None:
    """Draw one sphere per target point, replacing earlier ones under ``prefix``.

    Parameters
    ----------
    points : array, shape (N, 3)
        Target positions in the world frame [m].
    radius : float
        Sphere radius [m].
    """
    points = _points(points, "points")
    root = prefix
    meshcat.Delete(root)
    color = _rgba(rgba)
    for i, p_WT in enumerate(points):
        path = f"{root}/{i}"
        meshcat.SetObject(path, Sphere(radius), color)
        meshcat.SetTransform(path, RigidTransform(p_WT))


def draw_paths(
    meshcat: Meshcat,
    paths,
    rgba: ColorLike = DEMONSTRATION_RGBA,
    prefix: str = "demonstrations",
    line_width: float = 2.0,
) -> None:
    """Draw each path as a polyline, replacing earlier ones under ``prefix``.

    Parameters
    ----------
    paths : list of array, shape (M, 3)
        Tip paths in the world frame [m] (e.g. the demonstrations), one line
        each; the lengths M may differ.
    line_width : float
        Width in pixels (WebGL may draw 1 regardless).
    """
    root = prefix
    meshcat.Delete(root)
    color = _rgba(rgba)
    for i, path in enumerate(paths):
        vertices = _points(path, f"paths[{i}]")
        meshcat.SetLine(f"{root}/{i}", vertices.T, line_width, color)


def draw_growing_trace(
    meshcat: Meshcat,
    path_name: str,
    times,
    points,
    rgba: ColorLike = TRACE_RGBA,
    prefix: str = "traces",
    line_width: float = 3.0,
    max_segments: int = 100,
) -> None:
    """A tip trace that grows during playback of the recording.

    The polyline is cut into at most ``max_segments`` consecutive pieces
    (every sample kept; pieces share their end points). Piece ``k`` is
    hidden at frame 0 of the recording and shown at the time of its last
    sample, as ``visible`` keyframes in ``meshcat.get_mutable_recording()``
    (frames at the recording's frame rate). The live view shows the whole
    trace.

    Call it after ``StartRecording()`` (so the recording has the
    visualizer's frame rate) and before ``PublishRecording()`` /
    :func:`finish_recording`; calling it again with the same ``path_name``
    replaces the trace.

    Parameters
    ----------
    path_name : str
        Name of this trace under ``/prefix``.
    times : array, shape (M,)
        Simulation time of each sample [s], non-decreasing, >= the
        recording's start time.
    points : array, shape (M, 3)
        Tip positions in the world frame [m], M >= 2.
    max_segments : int
        Upper bound on the number of pieces (scene objects).
    """
    points = _points(points, "points")
    times = np.asarray(times, dtype=float)
    if times.shape != (len(points),):
        raise ValueError(f"times must have shape ({len(points)},), got {times.shape}")
    if len(points) < 2:
        raise ValueError("a trace needs at least 2 points")
    if np.any(np.diff(times) < 0):
        raise ValueError("times must be non-decreasing")
    if max_segments < 1:
        raise ValueError("max_segments must be >= 1")
    root = f"{prefix}/{path_name}"
    meshcat.Delete(root)
    color = _rgba(rgba)
    n_pieces = min(max_segments, len(points) - 1)
    bounds = np.unique(np.linspace(0, len(points) - 1, n_pieces + 1).round().astype(int))
    recording = meshcat.get_mutable_recording()
    for k, (first, last) in enumerate(itertools.pairwise(bounds)):
        piece = f"{root}/{k:03d}"
        meshcat.SetLine(piece, points[first : last + 1].T, line_width, color)
        recording.SetProperty(recording.frame(recording.start_time()), piece, "visible", False)
        recording.SetProperty(recording.frame(times[last]), piece, "visible", True)


def save_recording_html(meshcat: Meshcat, path: str | os.PathLike) -> Path:
    """Write ``meshcat.StaticHtml()`` to ``path`` atomically and return the path.

    The file is one self-contained HTML page (scene, published recording and
    the viewer's JavaScript inlined; no server or network needed). It is
    written to a temporary file in the same folder and renamed over
    ``path``, so readers never see a partial file. Missing parent folders
    are created.
    """
    return write_text_atomic(path, meshcat.StaticHtml())


def finish_recording(
    visualizer: MeshcatVisualizer, meshcat: Meshcat, path: str | os.PathLike
) -> Path:
    """Stop and publish the visualizer's recording, then save it as HTML.

    ``visualizer.StopRecording()``, ``visualizer.PublishRecording()`` (the
    animation, with any trace keyframes added so far, is sent to the scene)
    and :func:`save_recording_html`. Returns the written path.
    """
    visualizer.StopRecording()
    visualizer.PublishRecording()
    return save_recording_html(meshcat, path)


def camera_pose(points) -> tuple[np.ndarray, np.ndarray]:
    """Where Meshcat's camera goes to show ``points`` (N, 3) whole [m].

    The target is the centre of the points' bounding box; the camera looks at
    it from :data:`CAMERA_DIRECTION`, at :data:`CAMERA_MARGIN` times the
    distance at which the box's circumscribed sphere (radius at least
    :data:`CAMERA_MIN_RADIUS`) just fits the vertical field of view.

    Returns
    -------
    camera_in_world, target_in_world : array, shape (3,)
    """
    points = _points(points, "points")
    if len(points) == 0:
        raise ValueError("camera_pose needs at least one point")
    low, high = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (low + high)
    radius = max(0.5 * float(np.linalg.norm(high - low)), CAMERA_MIN_RADIUS)
    distance = CAMERA_MARGIN * radius / math.sin(math.radians(0.5 * CAMERA_FIELD_OF_VIEW_DEG))
    direction = np.asarray(CAMERA_DIRECTION, dtype=float)
    return target + distance * direction / np.linalg.norm(direction), target


def frame_camera(meshcat: Meshcat, points) -> tuple[np.ndarray, np.ndarray]:
    """Set Meshcat's camera to show ``points`` (N, 3) [m] (:func:`camera_pose`).

    ``Meshcat.SetCameraPose`` takes Drake's z-up world frame; the pose is part
    of the scene, so a saved recording opens with it. Returns the camera and
    target positions (3,), (3,).
    """
    camera, target = camera_pose(points)
    meshcat.SetCameraPose(camera_in_world=camera, target_in_world=target)
    return camera, target


def robot_points(executor: DrakeExecutor, task_params: np.ndarray) -> np.ndarray:
    """Origins (B, 3) of the robot's drawn bodies (with visual geometry) at the
    start of a trial for ``task_params`` (Np,) [m]."""
    trial = executor.trial_diagram
    start = start_position(executor.scenario, np.asarray(task_params))
    return robot_origins(trial.plant, trial.robot, start)


def robot_origins(
    plant: MultibodyPlant, robot: ModelInstanceIndex, joint_positions: np.ndarray
) -> np.ndarray:
    """Origins (B, 3) of the robot's drawn bodies (with visual geometry) at joint
    positions (n_dof,) [m]."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, np.asarray(joint_positions, dtype=float))
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(robot)]
    drawn = [body for body in bodies if plant.GetVisualGeometriesForBody(body)]
    return np.array(
        [body.EvalPoseInWorld(context).translation() for body in drawn], dtype=float
    ).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class ReproducedPaths:
    """The paths of recorded reproductions, in the world frame [m], for a plot of them.

    Attributes
    ----------
    demonstrated : list of array, shape (M, 3)
        Tip paths of the demonstrations.
    reproduced : list of array, shape (M, 3)
        Tip path of each reproduction, one per query.
    bodies : list of array, shape (M, 3)
        Path of the measured body (the push task's box) in each reproduction;
        empty when the scenario measures the tip.
    targets : array, shape (N, 3)
        The queries' goal points (the tip's target, or the body's goal).
    """

    demonstrated: list[np.ndarray]
    reproduced: list[np.ndarray]
    bodies: list[np.ndarray]
    targets: np.ndarray


def record_reproductions(
    scenario: Scenario,
    model: Predictor,
    demos: Demonstrations | None,
    queries: np.ndarray,
    *,
    html_path: Path | None,
    on_paths: Callable[[ReproducedPaths], object] | None = None,
) -> list[TrialResult]:
    """Reproduce ``model`` for each query (N, Np) in Drake, one after another, into a recording.

    The Meshcat scene shows the demonstrations' tip paths in grey (none for
    ``demos`` None), the
    targets (green; for a measured body such as the box, its goal), each
    reproduction's tip trace in red and the measured body's trace in blue,
    growing as it plays (the body itself moves in the recording); the camera
    is framed on the robot, the targets, the paths and the obstacles
    (:func:`frame_camera`). ``html_path`` None records nothing (trials only).
    ``on_paths``, when given, receives the paths once the trials are done
    (the campaign draws its paths plot with them). Returns the trial results.
    """
    queries = np.atleast_2d(np.asarray(queries, dtype=float))
    if html_path is None:
        executor = DrakeExecutor(scenario)
        demo_tips = demo_tip_paths(scenario, demos, executor.tip_path)
        targets = executor.goal_points(queries)
        results = [executor.run(model.predict(query), query) for query in queries]
    else:
        results = []
        with local_meshcat() as meshcat:
            executor = DrakeExecutor(scenario, meshcat=meshcat)
            demo_tips = demo_tip_paths(scenario, demos, executor.tip_path)
            targets = executor.goal_points(queries)
            visualizer = executor.trial_diagram.visualizer
            assert visualizer is not None  # a Meshcat was given
            draw_paths(meshcat, demo_tips)
            draw_targets(meshcat, targets)
            visualizer.StartRecording()
            # Trials follow each other in the recording, each from rest.
            gap = math.ceil(executor.duration + 0.5)
            for i, query in enumerate(queries):
                trial = executor.run(model.predict(query), query, start_time=float(i * gap))
                results.append(trial)
                draw_growing_trace(meshcat, f"reproduction_{i}", trial.times, trial.tip_positions)
                if trial.body_positions is not None:
                    draw_growing_trace(
                        meshcat, f"body_{i}", trial.times, trial.body_positions, BODY_TRACE_RGBA
                    )
            frame_camera(meshcat, _framed_points(scenario, executor, queries, demo_tips, results))
            finish_recording(visualizer, meshcat, html_path)
            # Drop every reference to the Meshcat so its server stops with the block.
            del visualizer, executor
    if on_paths is not None:
        bodies = [r.body_positions for r in results if r.body_positions is not None]
        on_paths(ReproducedPaths(demo_tips, [r.tip_positions for r in results], bodies, targets))
    return results


def _framed_points(
    scenario: Scenario,
    executor: DrakeExecutor,
    queries: np.ndarray,
    demo_tips: list[np.ndarray],
    results: list[TrialResult],
) -> np.ndarray:
    """What the recording's camera shows (N, 3) [m]: the robot at the start, the
    targets, the demonstrated and reproduced paths, the obstacles' corners."""
    parts = [robot_points(executor, queries[0]), executor.goal_points(queries), *demo_tips]
    parts += [result.tip_positions for result in results]
    parts += [result.body_positions for result in results if result.body_positions is not None]
    parts += [box_corners(obstacle) for obstacle in scenario.plant.obstacles]
    return np.vstack(parts)


def demo_tip_paths(
    scenario: Scenario,
    demos: Demonstrations | None,
    tip_path: Callable[[np.ndarray], np.ndarray],
) -> list[np.ndarray]:
    """Tip paths of the demonstrations (none for None): the positions themselves for the
    Cartesian point robot, ``tip_path`` (forward kinematics, (M, n_dof) -> (M, 3)) of the
    joint paths otherwise."""
    if demos is None:
        return []
    if scenario.start_in_task_params:
        return [demos.positions[j] for j in range(demos.n_demos)]
    return [tip_path(demos.positions[j]) for j in range(demos.n_demos)]
