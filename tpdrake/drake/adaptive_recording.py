"""Recordings of one disturbed or re-targeted trial: the goal that follows its schedule, the push.

:func:`record_online_trial` records a trial of
:class:`~tpdrake.drake.online.OnlineExecutor` (a target schedule, jumps or
moves, optionally pushed or started elsewhere), :func:`record_disturbed_trial`
one of :class:`~tpdrake.drake.simulation.DrakeExecutor` with a push and/or a
start offset. Both draw what :mod:`tpdrake.drake.recording` draws for a
reproduction (grey demonstrations, the red growing tip trace, the camera
framed on it all) and animate two extras into the recording, as keyframes at
every frame of Meshcat's animation (an animation holds transforms and
properties only, so the objects are created once and moved, shown and
hidden):

- the goal (``/drake/targets/goal``, a green sphere) sits, at each frame, at
  the goal of the schedule's entry in force at that frame's time, so it jumps
  at a jump's time and follows a moving target; the line
  ``/drake/targets/goal_path`` joins the scheduled goals;
- the push (``/drake/pushes/push``, an orange arrow, its length
  :data:`PUSH_ARROW_METRES_PER_NEWTON` times the force) points along the
  force with its head at the pushed link's origin, shown while the pulse
  acts and following the link.
"""

from pathlib import Path

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba, Shape, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from tpdrake.config import Scenario
from tpdrake.drake.boxes import box_corners
from tpdrake.drake.disturbances import Push, PushSource
from tpdrake.drake.online import OnlineExecutor, OnlineTrial, Schedule
from tpdrake.drake.recording import (
    TARGET_RGBA,
    demo_tip_paths,
    draw_growing_trace,
    draw_paths,
    draw_targets,
    finish_recording,
    frame_camera,
    local_meshcat,
    robot_origins,
)
from tpdrake.drake.robots import add_robot
from tpdrake.drake.simulation import DrakeExecutor, TrialResult
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import TrajectoryModel

GOAL_PATH = "targets/goal"
"""Meshcat path of the scheduled goal's marker (under ``/drake``)."""
PUSH_PATH = "pushes/push"
"""Meshcat path of the push's arrow (under ``/drake``)."""
PUSH_RGBA = Rgba(1.0, 0.55, 0.0, 1.0)
"""The push's arrow: orange."""
PUSH_ARROW_METRES_PER_NEWTON = 0.002
"""Length of the push's arrow per newton of force [m/N] (a 50 N push: 0.1 m)."""
PUSH_ARROW_RADIUS = 0.006
"""Radius of the arrow's shaft [m]; its head is 2.5 times wider."""


def draw_moving_goal(
    meshcat: Meshcat,
    times: np.ndarray,
    goals: np.ndarray,
    end_time: float,
    radius: float = 0.015,
    rgba: Rgba = TARGET_RGBA,
) -> None:
    """A goal marker that follows a target schedule during playback of the recording.

    Call it after ``StartRecording()`` and before :func:`finish_recording`.

    Parameters
    ----------
    times : array, shape (N,)
        Increasing times from which each goal holds [s], the first one the
        recording's start.
    goals : array, shape (N, 3)
        The goal of each entry in the world [m].
    end_time : float
        Last time of the recording that gets a keyframe [s].
    """
    times = np.asarray(times, dtype=float)
    goals = np.asarray(goals, dtype=float).reshape(-1, 3)
    meshcat.Delete(GOAL_PATH)
    meshcat.SetObject(GOAL_PATH, Sphere(radius), rgba)
    meshcat.SetTransform(GOAL_PATH, RigidTransform(goals[-1]))  # the live view: the last goal
    if len(goals) > 1:
        meshcat.SetLine(f"{GOAL_PATH}_path", goals.T, 2.0, rgba)
    recording = meshcat.get_mutable_recording()
    start, fps = recording.start_time(), recording.frames_per_second()
    for frame in range(recording.frame(start), recording.frame(end_time) + 1):
        # The entry in force at the frame's time (half a plant step of slack for rounding).
        entry = int(np.searchsorted(times, start + frame / fps + 1e-9, side="right")) - 1
        recording.SetTransform(frame, GOAL_PATH, RigidTransform(goals[max(entry, 0)]))


def draw_push_arrow(
    meshcat: Meshcat,
    push: Push,
    times: np.ndarray,
    link_positions: np.ndarray,
    start_time: float = 0.0,
) -> bool:
    """An arrow at the pushed link while the pulse acts, in the recording.

    The arrow points along the push's force, its head at the link's origin
    (where the force acts), its length :data:`PUSH_ARROW_METRES_PER_NEWTON`
    per newton; hidden before and after the pulse, and at each frame of the
    pulse at the link's origin of the nearest sample. A pulse shorter than a
    frame shows for one frame. Returns False (nothing drawn) for a zero force.

    Parameters
    ----------
    times : array, shape (S,)
        Sample times of the trial [s].
    link_positions : array, shape (S, 3)
        The pushed link's origin in the world at those times [m].
    start_time : float
        The trial's start in the recording [s] (the push's times count from it).
    """
    force = np.asarray(push.force, dtype=float)
    magnitude = float(np.linalg.norm(force))
    if magnitude == 0.0:
        return False
    length = PUSH_ARROW_METRES_PER_NEWTON * magnitude
    head = min(0.4 * length, 0.04)
    # The arrow's frame: origin at the head's point, +z back along the shaft.
    R_WA = RotationMatrix.MakeFromOneVector(-force / magnitude, 2)
    meshcat.Delete(PUSH_PATH)
    parts: dict[str, Shape] = {
        "head": MeshcatCone(head, 2.5 * PUSH_ARROW_RADIUS, 2.5 * PUSH_ARROW_RADIUS),
        "shaft": Cylinder(PUSH_ARROW_RADIUS, length - head),
    }
    for name, shape in parts.items():
        meshcat.SetObject(f"{PUSH_PATH}/{name}", shape, PUSH_RGBA)
    shaft_centre = np.array([0.0, 0.0, 0.5 * (length + head)])
    meshcat.SetTransform(f"{PUSH_PATH}/shaft", RigidTransform(shaft_centre))
    times = np.asarray(times, dtype=float)
    recording = meshcat.get_mutable_recording()
    fps = recording.frames_per_second()
    on = recording.frame(start_time + push.start)
    off = max(recording.frame(start_time + push.start + push.duration), on + 1)

    def sample_at(frame: int) -> int:
        time = recording.start_time() + frame / fps
        return int(np.clip(np.searchsorted(times, time), 0, len(times) - 1))

    meshcat.SetTransform(PUSH_PATH, RigidTransform(R_WA, link_positions[sample_at(on)]))
    for frame, visible in ((recording.frame(recording.start_time()), False), (on, True)):
        for name in parts:
            recording.SetProperty(frame, f"{PUSH_PATH}/{name}", "visible", visible)
    for name in parts:
        recording.SetProperty(off, f"{PUSH_PATH}/{name}", "visible", False)
    for frame in range(on, off + 1):
        recording.SetTransform(
            frame, PUSH_PATH, RigidTransform(R_WA, link_positions[sample_at(frame)])
        )
    return True


def check_push_link(scenario: Scenario, push: Push) -> None:
    """Raise the push source's :class:`~tpdrake.drake.disturbances.DisturbanceError`
    (naming the robot's links) when the scenario's robot has no link ``push.link``;
    cheap (the robot alone), so a recording can check before it draws anything."""
    plant = MultibodyPlant(time_step=scenario.plant.time_step)
    robot = add_robot(plant, scenario.plant)
    plant.Finalize()
    source = PushSource(plant, robot)
    source.SetPush(source.CreateDefaultContext(), push)


def link_origins(
    plant: MultibodyPlant, robot: ModelInstanceIndex, link: str, joint_positions: np.ndarray
) -> np.ndarray:
    """The origin (S, 3) of the robot's link ``link`` at joint positions (S, n_dof) [m]."""
    context = plant.CreateDefaultContext()
    body = plant.GetBodyByName(link, robot)
    origins = np.empty((len(joint_positions), 3))
    for k, q in enumerate(joint_positions):
        plant.SetPositions(context, robot, q)
        origins[k] = body.EvalPoseInWorld(context).translation()
    return origins


def record_online_trial(
    scenario: Scenario,
    task_model: TaskModel,
    schedule: Schedule,
    demos: Demonstrations | None,
    html_path: Path,
    push: Push | None = None,
    start_offset: np.ndarray | None = None,
) -> OnlineTrial:
    """Run one trial of ``task_model`` whose task parameters follow ``schedule`` into a
    recording saved at ``html_path``; the goal follows the schedule, the push is an arrow."""
    with local_meshcat() as meshcat:
        executor = OnlineExecutor(scenario, meshcat, pushes=push is not None)
        visualizer = executor.visualizer
        assert visualizer is not None  # a Meshcat was given
        demo_tips = demo_tip_paths(scenario, demos, executor.tip_path)
        draw_paths(meshcat, demo_tips)
        visualizer.StartRecording()
        trial = executor.run(task_model, schedule, push, start_offset)
        draw_growing_trace(meshcat, "reproduction_0", trial.times, trial.tip_positions)
        goals = scenario.layout.goal(np.array([values for _, values in schedule]))
        times = np.array([time for time, _ in schedule])
        draw_moving_goal(meshcat, times, goals, trial.times[-1])
        if push is not None:
            links = link_origins(executor.plant, executor.robot, push.link, trial.joint_positions)
            draw_push_arrow(meshcat, push, trial.times, links)
        start = trial.joint_positions[0]
        framed = [robot_origins(executor.plant, executor.robot, start), goals, *demo_tips]
        _frame(meshcat, scenario, [*framed, trial.tip_positions])
        finish_recording(visualizer, meshcat, html_path)
        # Drop every reference to the Meshcat so its server stops with the block.
        del visualizer, executor
    return trial


def record_disturbed_trial(
    scenario: Scenario,
    trajectory: TrajectoryModel,
    task_params: np.ndarray,
    demos: Demonstrations | None,
    html_path: Path,
    push: Push | None = None,
    start_offset: np.ndarray | None = None,
) -> TrialResult:
    """Run one trial of ``trajectory`` for ``task_params``, pushed and/or started
    ``start_offset`` away, into a recording saved at ``html_path`` (the push an arrow)."""
    with local_meshcat() as meshcat:
        executor = DrakeExecutor(scenario, meshcat=meshcat, pushes=push is not None)
        visualizer = executor.trial_diagram.visualizer
        assert visualizer is not None  # a Meshcat was given
        demo_tips = demo_tip_paths(scenario, demos, executor.tip_path)
        targets = executor.goal_points(task_params)
        draw_paths(meshcat, demo_tips)
        draw_targets(meshcat, targets)
        visualizer.StartRecording()
        trial = executor.run(trajectory, task_params, push=push, start_offset=start_offset)
        draw_growing_trace(meshcat, "reproduction_0", trial.times, trial.tip_positions)
        trial_diagram = executor.trial_diagram
        if push is not None:
            links = link_origins(
                trial_diagram.plant, trial_diagram.robot, push.link, trial.joint_positions
            )
            draw_push_arrow(meshcat, push, trial.times, links)
        start = trial.joint_positions[0]
        framed = [robot_origins(trial_diagram.plant, trial_diagram.robot, start), targets]
        _frame(meshcat, scenario, [*framed, *demo_tips, trial.tip_positions])
        finish_recording(visualizer, meshcat, html_path)
        del visualizer, executor, trial_diagram
    return trial


def _frame(meshcat: Meshcat, scenario: Scenario, parts: list[np.ndarray]) -> None:
    """Frame the camera on ``parts`` (each (N, 3)) and the obstacles' corners."""
    corners = [box_corners(obstacle) for obstacle in scenario.plant.obstacles]
    frame_camera(meshcat, np.vstack([*parts, *corners]))
