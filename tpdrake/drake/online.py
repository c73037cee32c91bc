"""Trials whose task parameters change during the motion: the DS-GMR system conditioned online.

:class:`OnlineExecutor` runs a trial of a step-3 task model in a diagram
whose DS-GMR system takes the task parameters as an input
(:class:`~tpdrake.drake.systems.DsGmrSystem` built with ``n_task_params``):
the input follows a schedule of (time, task parameters) and the system
re-conditions the task model at each change, from the spring-damper's state
of that moment. With one entry in the schedule the trial is the one a
trajectory model chosen before the trial gives. The diagram is the trial
diagram's plant and joint control (:mod:`tpdrake.drake.diagrams`) without
recording or logs other than the robot's and the desired state, from which
the trial's diagnostics (contacts, limits, speeds, tracking) are computed as
:class:`~tpdrake.drake.simulation.DrakeExecutor` computes them.
"""

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from tpdrake.config import Scenario
from tpdrake.drake.diagnostics import TrialDiagnostics
from tpdrake.drake.diagrams import add_explicit_control, add_implicit_control, add_plant
from tpdrake.drake.simulation import PathDiagnostics, TipKinematics, contact_failure, logged_states
from tpdrake.drake.systems import DsGmrSystem
from tpdrake.learner import spring_damper_for, start_position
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


class OnlineExecutor:
    """Runs trials of a task model whose task parameters follow a schedule.

    For scenarios whose measured point is the robot's tip and whose goal is
    a point in the world (the reaching tasks).
    """

    def __init__(self, scenario: Scenario):
        if scenario.measurement.body or list(scenario.measurement.dims) != [0, 1, 2]:
            raise ValueError(
                f"scenario {scenario.name!r} does not measure the tip at a 3-D goal; "
                "online trials need a reaching task"
            )
        self.scenario = scenario
        builder = DiagramBuilder()
        plant, scene_graph, robot = add_plant(builder, scenario)
        self._plant, self._robot = plant, robot
        n_dof = plant.num_positions(robot)
        period = scenario.simulation.ds_period or scenario.plant.time_step
        self.period = period
        self.ds_gmr = DsGmrSystem(
            n_dof, spring_damper_for(scenario), period, scenario.n_task_params
        )
        builder.AddNamedSystem("ds_gmr", self.ds_gmr)
        desired = self.ds_gmr.get_desired_state_output_port()
        if scenario.plant.control == "explicit":
            add_explicit_control(builder, scenario, plant, robot, desired)
        else:
            add_implicit_control(builder, scenario, plant, robot, desired)
        self._state_port = plant.get_state_output_port(robot)
        self._desired_port = desired
        self._log = LogVectorOutput(self._state_port, builder, scenario.plant.time_step)
        self._desired_log = LogVectorOutput(desired, builder, scenario.plant.time_step)
        diagram = builder.Build()
        self.path_diagnostics = PathDiagnostics(diagram, plant, scene_graph, robot)
        self.simulator = Simulator(diagram)
        self._context = self.simulator.get_mutable_context()
        self._default = self._context.Clone()
        self._ds_context = self.ds_gmr.GetMyMutableContextFromRoot(self._context)
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._n_dof = n_dof
        self.duration = scenario.duration + scenario.simulation.settle
        self._tip = TipKinematics(scenario)

    def run(self, task_model: TaskModel, schedule: list[tuple[float, np.ndarray]]) -> OnlineTrial:
        """One trial whose task parameters are ``schedule[i][1]`` from ``schedule[i][0]`` on.

        The first entry's time must be 0; it also sets the start state.
        Times are rounded to the system's update period; a change takes
        effect at the update of that time.
        """
        if not schedule or schedule[0][0] != 0.0:
            raise ValueError("a schedule starts with the task parameters at time 0")
        change_times = [round(t / self.period) * self.period for t, _ in schedule]
        if any(b <= a for a, b in pairwise(change_times)) or change_times[-1] >= self.duration:
            raise ValueError("schedule times must increase and end before the trial's end")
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
        self.ds_gmr.SetSpringDamperState(self._ds_context, start)
        self._plant.SetPositions(self._plant_context, self._robot, start)
        self._plant.SetVelocities(self._plant_context, self._robot, np.zeros(start.size))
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
        tips = self._tip(positions)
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
