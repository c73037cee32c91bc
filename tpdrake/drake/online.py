"""Trials whose task parameters change during the motion: the DS-GMR system conditioned online.

:class:`OnlineExecutor` runs a trial of a step-3 task model in a diagram
whose DS-GMR system takes the task parameters as an input
(:class:`~tpdrake.drake.systems.DsGmrSystem` built with ``n_task_params``):
the input follows a schedule of (time, task parameters) and the system
re-conditions the task model at each change, from the spring-damper's state
of that moment. With one entry in the schedule the trial is the one a
trajectory model chosen before the trial gives. The diagram is the trial
diagram's plant and joint control (:mod:`tpdrake.drake.diagrams`), with a
Meshcat visualizer and a push source on request, and logs of the robot's
and the desired state, from which the trial's diagnostics (contacts,
limits, speeds, tracking) are computed as
:class:`~tpdrake.drake.simulation.DrakeExecutor` computes them.

:func:`moving_schedule` makes the schedule of a goal that moves at constant
velocity between two times: one entry per update period of the system, so
the attractor moves by small steps rather than one jump;
:func:`compose_schedule` chains jumps and such moves.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from tpdrake.config import Scenario
from tpdrake.drake.diagnostics import TrialDiagnostics
from tpdrake.drake.diagrams import (
    add_ds_gmr,
    add_explicit_control,
    add_implicit_control,
    add_plant,
)
from tpdrake.drake.disturbances import (
    Push,
    PushSource,
    offset_start,
    set_trial_push,
)
from tpdrake.drake.simulation import PathDiagnostics, TipKinematics, contact_failure, logged_states
from tpdrake.learner import start_position
from tpdrake.numerics.task_model import TaskModel


@dataclass(frozen=True, eq=False)
class OnlineTrial:
    """The robot's path in a scheduled trial and its end against the last target.

    Attributes
    ----------
    times : array, shape (S,)
        Times of the logged states, every plant step from the start [s].
    joint_positions : array, shape (S, n_dof)
    tip_positions : array, shape (S, 3)
        The tip in the world at those times [m].
    final_tip : array, shape (3,)
        The tip at the end of the trial (motion + settle) [m].
    final_error : float
        Distance from ``final_tip`` to the goal of the schedule's last task parameters [m].
    peak_acceleration : array, shape (n_dof,)
        Largest commanded joint acceleration over the trial, ``|v_d(t+h) - v_d(t)| / h``
        between logged desired states ``h`` apart [rad/s^2 or m/s^2].
    diagnostics : TrialDiagnostics
        Obstacle and self contacts, smallest distances, joint limits, speeds and
        tracking over every logged state, as in the executor's trials (its
        ``failure`` names a contact).
    """

    times: np.ndarray
    joint_positions: np.ndarray
    tip_positions: np.ndarray
    final_tip: np.ndarray
    final_error: float
    peak_acceleration: np.ndarray
    diagnostics: TrialDiagnostics


Schedule = list[tuple[float, np.ndarray]]
"""Task parameters (Np,) from a time on [s]; the first entry's time is 0."""


def moving_schedule(
    start_params: np.ndarray,
    end_params: np.ndarray,
    t0: float,
    t1: float,
    period: float,
) -> Schedule:
    """A schedule whose task parameters move at constant velocity from ``start_params``
    (held from 0 to ``t0``) to ``end_params`` (reached at ``t1``, then held).

    One entry per ``period`` (the DS-GMR system's update period) from the
    first update after ``t0`` to ``t1``, both rounded to the period: at
    ``t0 + k period`` the parameters are ``start + k / n (end - start)``,
    ``n = (t1 - t0) / period``.
    """
    start = np.asarray(start_params, dtype=float)
    return [(0.0, start), *_moving_entries(start, end_params, t0, t1, period)]


def _moving_entries(start, end_params, t0: float, t1: float, period: float) -> Schedule:
    """The entries of :func:`moving_schedule` after time ``t0``."""
    end = np.asarray(end_params, dtype=float)
    first, last = round(t0 / period), round(t1 / period)
    if first < 0 or last <= first:
        raise ValueError(
            f"a moving goal needs 0 <= t0 < t1 at least one update period ({period:g} s) "
            f"apart, got t0 = {t0:g} s, t1 = {t1:g} s"
        )
    steps = last - first
    fractions = [(k, (k - first) / steps) for k in range(first + 1, last + 1)]
    return [(k * period, start + fraction * (end - start)) for k, fraction in fractions]


def compose_schedule(
    params: np.ndarray,
    changes: Sequence[tuple[float, float, np.ndarray]],
    period: float,
) -> Schedule:
    """The schedule of ``params`` at time 0 followed by ``changes`` in time order.

    Each change ``(t0, t1, values)`` is a jump to ``values`` at ``t0`` when
    ``t1 == t0``, and otherwise a move at constant velocity from the
    parameters of that moment to ``values`` between ``t0`` and ``t1``
    (:func:`moving_schedule`). A change starts no earlier than the previous
    one ends (the executor refuses two entries at one time).
    """
    current = np.asarray(params, dtype=float)
    schedule: Schedule = [(0.0, current)]
    end = 0.0
    for t0, t1, values in changes:
        if t0 < end:
            raise ValueError(
                f"a change at {t0:g} s starts before the previous one ends ({end:g} s)"
            )
        if t1 == t0:
            schedule.append((t0, np.asarray(values, dtype=float)))
        else:
            schedule.extend(_moving_entries(current, values, t0, t1, period))
        current, end = schedule[-1][1], t1
    return schedule


class OnlineExecutor:
    """Runs trials of a task model whose task parameters follow a schedule.

    For scenarios whose measured point is the robot's tip and whose goal is
    a point in the world (the reaching tasks).

    Parameters
    ----------
    scenario : Scenario
    meshcat : Meshcat, optional
        Visualise (and record) trials in this Meshcat.
    pushes : bool
        Build the diagram with a push source, so that :meth:`run` can push
        the robot (:class:`~tpdrake.drake.disturbances.Push`).

    Attributes
    ----------
    plant, robot
        The diagram's MultibodyPlant and the robot's model instance.
    ds_gmr : DsGmrSystem
        The DS-GMR system with the task-parameter input.
    period : float
        Its update period [s]: schedule times are rounded to it.
    duration : float
        Simulated time per trial, motion + settle [s].
    tip_path : TipKinematics
        Forward kinematics of the tip, (S, n_dof) -> (S, 3).
    path_diagnostics : PathDiagnostics
        The executor's diagnostics of a logged path.
    visualizer, push_source
        The MeshcatVisualizer and the PushSource, or None when not asked for.
    """

    def __init__(self, scenario: Scenario, meshcat: Meshcat | None = None, pushes: bool = False):
        if scenario.measurement.body or list(scenario.measurement.dims) != [0, 1, 2]:
            raise ValueError(
                f"scenario {scenario.name!r} does not measure the tip at a 3-D goal; "
                "online trials need a reaching task"
            )
        self.scenario = scenario
        builder = DiagramBuilder()
        plant, scene_graph, robot = add_plant(builder, scenario)
        self.plant, self.robot = plant, robot
        n_dof = plant.num_positions(robot)
        period = scenario.simulation.ds_period or scenario.plant.time_step
        self.period = period
        # The scenario's coupling to the measured robot state, wired as in a trial.
        self.ds_gmr = add_ds_gmr(builder, scenario, plant, robot, scenario.n_task_params)
        desired = self.ds_gmr.get_desired_state_output_port()
        if scenario.plant.control == "explicit":
            add_explicit_control(builder, scenario, plant, robot, desired)
        else:
            add_implicit_control(builder, scenario, plant, robot, desired)
        self._state_port = plant.get_state_output_port(robot)
        self._desired_port = desired
        self._log = LogVectorOutput(self._state_port, builder, scenario.plant.time_step)
        self._desired_log = LogVectorOutput(desired, builder, scenario.plant.time_step)
        # External pushes on the robot's links, only when asked for.
        self.push_source = None
        if pushes:
            self.push_source = PushSource(plant, robot)
            builder.AddNamedSystem("push_source", self.push_source)
            builder.Connect(
                self.push_source.get_spatial_forces_output_port(),
                plant.get_applied_spatial_force_input_port(),
            )
        # Visualisation, only when asked for.
        self.visualizer = None
        if meshcat is not None:
            self.visualizer = MeshcatVisualizer.AddToBuilder(
                builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
            )
        diagram = builder.Build()
        self.path_diagnostics = PathDiagnostics(diagram, plant, scene_graph, robot)
        self.simulator = Simulator(diagram)
        self._context = self.simulator.get_mutable_context()
        self._default = self._context.Clone()
        self._ds_context = self.ds_gmr.GetMyMutableContextFromRoot(self._context)
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._n_dof = n_dof
        self.duration = scenario.duration + scenario.simulation.settle
        self.tip_path = TipKinematics(scenario)

    def check_schedule(self, schedule: Schedule) -> list[float]:
        """The schedule's times rounded to the update period; a ValueError unless they
        start at 0, increase (after rounding) and end before the trial's end."""
        if not schedule or schedule[0][0] != 0.0:
            raise ValueError("a schedule starts with the task parameters at time 0")
        change_times = [round(t / self.period) * self.period for t, _ in schedule]
        if any(b <= a for a, b in pairwise(change_times)) or change_times[-1] >= self.duration:
            raise ValueError(
                f"schedule times must increase by at least the update period "
                f"({self.period:g} s) and end before the trial's end"
            )
        return change_times

    def run(
        self,
        task_model: TaskModel,
        schedule: Schedule,
        push: Push | None = None,
        start_offset: np.ndarray | None = None,
    ) -> OnlineTrial:
        """One trial whose task parameters are ``schedule[i][1]`` from ``schedule[i][0]`` on.

        The first entry's time must be 0; it also sets the start state.
        Times are rounded to the system's update period; a change takes
        effect at the update of that time. ``push`` pushes the robot (an
        executor built with ``pushes=True``); ``start_offset`` (n_dof) is
        added to the start posture, where the robot and the spring-damper
        both start at rest.
        """
        change_times = self.check_schedule(schedule)
        scenario = self.scenario
        self._context.SetTimeStateAndParametersFrom(self._default)
        first = np.asarray(schedule[0][1], dtype=float)
        self.ds_gmr.SetTaskModel(
            self._ds_context,
            task_model,
            self.duration,
            0.0,
            scenario.duration,
            scenario.trajectory.end_of_motion,
        )
        start = start_position(scenario, first)
        start = offset_start(start, start_offset)
        set_trial_push(self.push_source, self._context, push)
        self.ds_gmr.SetSpringDamperState(self._ds_context, start)
        self.plant.SetPositions(self._plant_context, self.robot, start)
        self.plant.SetVelocities(self._plant_context, self.robot, np.zeros(start.size))
        log = self._log.GetLog(self._log.GetMyContextFromRoot(self._context))
        log.Clear()
        desired_log = self._desired_log.GetLog(
            self._desired_log.GetMyContextFromRoot(self._context)
        )
        desired_log.Clear()
        port = self.ds_gmr.get_task_params_input_port()
        port.FixValue(self._ds_context, first)
        self.simulator.Initialize()
        for time, (_, task_params) in zip(change_times[1:], schedule[1:], strict=True):
            # Drake runs the update of a time at the start of the step from it:
            # the value fixed here is the one that update reads.
            self.simulator.AdvanceTo(time)
            port.FixValue(self._ds_context, np.asarray(task_params, dtype=float))
        self.simulator.AdvanceTo(self.duration)
        times, states, desired = logged_states(
            self._context,
            self._log,
            self._desired_log,
            self._state_port,
            self._desired_port,
            scenario.plant.time_step,
        )
        positions = states[:, : self._n_dof]
        diagnostics, _ = self.path_diagnostics(states, desired)
        tips = self.tip_path(positions)
        final_tip = tips[-1]
        last = np.asarray(schedule[-1][1], dtype=float)
        goal = scenario.layout.goal(last[None, :])[0]
        velocities = desired[:, self._n_dof :]
        peak = np.abs(np.diff(velocities, axis=0)).max(axis=0) / scenario.plant.time_step
        return OnlineTrial(
            times,
            positions,
            tips,
            final_tip,
            float(np.linalg.norm(final_tip - goal)),
            peak,
            contact_failure(diagnostics),
        )
