"""Running trials in Drake: the :class:`DrakeExecutor` of the learner's Executor protocol.

One diagram, simulator and context are built once and reused for every
trial. A trial resets the context to its pristine default, sets the trajectory
model and the start state, simulates ``duration + settle`` seconds in one
``AdvanceTo`` (no Python runs during it but the DS-GMR system's update) and
measures the scenario's measured point (``scenario.measurement``: the tip, or
a named body such as the push task's box): its goal coordinates at the end
(and, when the start is a task parameter, the start point). A measured
body's outcome is checked (moved, upright, on the table).

The diagnostics come from the robot's and the desired state logged by the
diagram at every plant step, computed after the simulation
(:func:`tpdrake.drake.diagnostics.trial_diagnostics`); the executor supplies
the signed-distance queries and their bounds.
"""

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import cast

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, OutputPort, System
from pydrake.systems.primitives import VectorLogSink

from tpdrake.config import Scenario
from tpdrake.drake.diagnostics import TrialDiagnostics, trial_diagnostics
from tpdrake.drake.diagrams import TrialDiagram, build_trial_diagram
from tpdrake.drake.distances import (
    ObstacleDistanceBound,
    geometry_speed_bounds,
    obstacle_distance,
    obstacle_geometry_ids,
    self_collision_pairs,
    self_distance,
)
from tpdrake.drake.disturbances import Push, offset_start, set_trial_push
from tpdrake.drake.objects import MeasuredPoint
from tpdrake.drake.robots import add_robot, tip_frame
from tpdrake.learner import TrialOutcome, start_position
from tpdrake.numerics.trajectory import TrajectoryModel


@dataclass(frozen=True, eq=False)
class TrialResult(TrialOutcome):
    """Measured task parameters, diagnostics and the sampled path of one trial.

    The learner's :class:`~tpdrake.learner.TrialOutcome` with the path:
    :meth:`DrakeExecutor.execute` returns it.

    Attributes
    ----------
    measured : array, shape (Np,)
    diagnostics : TrialDiagnostics
    times : array, shape (S,)
        Sample times [s]: every ``sample_period`` of the executor from the
        trial's start, and its end.
    joint_positions : array, shape (S, n_dof)
        The logged joint positions at those times.
    tip_positions : array, shape (S, 3)
        Tip position in the world at each sample [m], by forward kinematics of
        ``joint_positions`` (computed when first read: a learner never reads it).
    body_positions : array, shape (S, 3), or None
        Position of the measured body's origin at the sample times [m] (None
        when the tip is measured).
    """

    measured: np.ndarray
    diagnostics: TrialDiagnostics
    times: np.ndarray
    joint_positions: np.ndarray
    tip_path: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    """Forward kinematics of the tip, (S, n_dof) -> (S, 3)."""
    body_positions: np.ndarray | None = None

    @cached_property
    def tip_positions(self) -> np.ndarray:
        """Tip positions (S, 3) at the sample times [m]."""
        return self.tip_path(self.joint_positions)


class DrakeExecutor:
    """Runs trials of trajectory models in the scenario's Drake diagram.

    Parameters
    ----------
    scenario : Scenario
    meshcat : Meshcat, optional
        Visualise (and record) trials in this Meshcat.
    sample_period : float
        Period of the returned samples of a trial (times, tip and joint
        positions) [s]; a multiple of the plant's time step. The diagnostics
        use every plant step.
    pushes : bool
        Build the diagram with a push source, so that :meth:`run` can push
        the robot (:class:`~tpdrake.drake.disturbances.Push`).
    """

    def __init__(
        self,
        scenario: Scenario,
        meshcat: Meshcat | None = None,
        sample_period: float = 0.01,
        pushes: bool = False,
    ):
        self.scenario = scenario
        self.trial_diagram: TrialDiagram = build_trial_diagram(scenario, meshcat, pushes)
        trial = self.trial_diagram
        plant = trial.plant
        time_step = scenario.plant.time_step
        self._stride = round(sample_period / time_step)
        if self._stride < 1 or not math.isclose(self._stride * time_step, sample_period):
            raise ValueError(
                f"sample_period {sample_period} s must be a multiple of plant.time_step "
                f"{time_step} s"
            )
        self.simulator = Simulator(trial.diagram)
        self._context = self.simulator.get_mutable_context()
        self._default_context = self._context.Clone()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._ds_context = trial.ds_gmr.GetMyMutableContextFromRoot(self._context)
        self._state_log_context = trial.state_log.GetMyContextFromRoot(self._context)
        self._desired_log_context = trial.desired_log.GetMyContextFromRoot(self._context)
        self._tip_kinematics = TipKinematics(scenario)
        self._n_dof = plant.num_positions(trial.robot)
        self._duration = scenario.duration + scenario.simulation.settle
        self._point = MeasuredPoint(plant, scenario, trial.robot)
        self._object_log_context = (
            None
            if trial.object_log is None
            else trial.object_log.GetMyContextFromRoot(self._context)
        )
        self.path_diagnostics = PathDiagnostics(
            trial.diagram, plant, trial.scene_graph, trial.robot
        )
        checks = self.path_diagnostics  # its parts, under the names scripts and tests read
        self._lower, self._upper = checks.lower, checks.upper
        self._obstacle_ids, self._distance_bound = checks.obstacle_ids, checks.distance_bound
        self._speed_bounds = checks.speed_bounds
        self._obstacle_distance = checks.obstacle_distance
        self.last_distance_queries = 0
        """Signed-distance queries the latest trial's diagnostics made."""

    @property
    def duration(self) -> float:
        """Simulated time per trial, motion + settle [s]."""
        return self._duration

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> TrialResult:
        """The Executor protocol: run one trial; its measurement, diagnostics and path."""
        return self.run(model, task_params)

    def reset(
        self,
        model: TrajectoryModel | None,
        task_params: np.ndarray,
        start_time: float = 0.0,
        push: Push | None = None,
        start_offset: np.ndarray | None = None,
    ) -> None:
        """Restore the pristine context, then set the model and the start state.

        ``start_time`` [s] starts the trial at that context time (used to put
        several trials one after another in a recording). The logs are emptied.
        ``push`` pushes the robot during the trial (an executor built with
        ``pushes=True``). ``start_offset`` (n_dof) is added to the start
        posture: the robot and the spring-damper both start there, at rest.
        """
        trial = self.trial_diagram
        self._context.SetTimeStateAndParametersFrom(self._default_context)
        self._context.SetTime(start_time)
        start = start_position(self.scenario, np.asarray(task_params, dtype=float))
        start = offset_start(start, start_offset)
        set_trial_push(trial.push_source, self._context, push, start_time)
        trial.ds_gmr.SetModel(
            self._ds_context,
            model,
            self._duration,
            start_time,
            self.scenario.duration,
            self.scenario.trajectory.end_of_motion,
        )
        trial.ds_gmr.SetSpringDamperState(self._ds_context, start)
        trial.plant.SetPositions(self._plant_context, trial.robot, start)
        trial.plant.SetVelocities(self._plant_context, trial.robot, np.zeros(start.size))
        trial.state_log.GetLog(self._state_log_context).Clear()
        trial.desired_log.GetLog(self._desired_log_context).Clear()
        if trial.object_log is not None:
            trial.object_log.GetLog(self._object_log_context_or_fail()).Clear()
        self.simulator.Initialize()

    def run(
        self,
        model: TrajectoryModel | None,
        task_params: np.ndarray,
        start_time: float = 0.0,
        push: Push | None = None,
        start_offset: np.ndarray | None = None,
    ) -> TrialResult:
        """Run one trial and return its measurement, diagnostics and sampled tip path.

        ``push`` and ``start_offset`` disturb it (:meth:`reset`).
        """
        self.reset(model, task_params, start_time, push, start_offset)
        X_W_start = self._point.pose(self._plant_context)
        self.simulator.AdvanceTo(start_time + self._duration)
        times, states, desired = self._logged_states()
        positions = states[:, : self._n_dof]
        diagnostics, self.last_distance_queries = self.path_diagnostics(states, desired)
        samples = np.unique(np.append(np.arange(0, times.size, self._stride), times.size - 1))
        joints = positions[samples]
        if self._point.is_body:
            goal = self._point.goal(self._plant_context)
            diagnostics = dataclasses.replace(diagnostics, **self._body_check(X_W_start))
        else:
            goal = self.tip_path(joints[-1:])[0][self._point.dims]
        return TrialResult(
            self.scenario.layout.compose(self.tip_path(joints[:1])[0], goal),
            contact_failure(diagnostics),
            times[samples],
            joints,
            self.tip_path,
            self._body_positions(samples, times.size),
        )

    def _object_log_context_or_fail(self):
        """The object log's context (only called when the diagram has an object log)."""
        assert self._object_log_context is not None
        return self._object_log_context

    def _body_check(self, X_W_start) -> dict:
        """The measured body's check at the end of the trial, as TrialDiagnostics fields."""
        check = self._point.check(X_W_start, self._plant_context)
        assert check is not None
        return {
            "failure": check.failure,
            "body_displacement": check.displacement,
            "body_tilt_deg": check.tilt_deg,
            "body_drop": check.drop,
        }

    def _body_positions(self, samples: np.ndarray, n_logged: int) -> np.ndarray | None:
        """The measured body's origin (S, 3) at the samples, from the whole-state log."""
        trial = self.trial_diagram
        body = self._point.body
        if body is None or trial.object_log is None or not body.is_floating_base_body():
            return None
        states = trial.object_log.GetLog(self._object_log_context_or_fail()).data().T
        start = body.floating_positions_start() + 4  # [quaternion (4), position (3)]
        positions = states[:, start : start + 3]
        if positions.shape[0] < n_logged:  # the final state, as in _logged_states
            positions = np.vstack([positions, self._point.position(self._plant_context)])
        return positions[samples]

    def goal_points(self, task_params: np.ndarray) -> np.ndarray:
        """World points (N, 3) where the measured point should end for task parameters (N, Np).

        The goal coordinates in place, the others those of the measured point
        at the start (the box's goal at its start height); for the reaching
        tasks simply the last three task parameters.
        """
        params = np.atleast_2d(np.asarray(task_params, dtype=float))
        trial = self.trial_diagram
        context = self._default_context.Clone()
        plant_context = trial.plant.GetMyMutableContextFromRoot(context)
        trial.plant.SetPositions(
            plant_context, trial.robot, start_position(self.scenario, params[0])
        )
        reference = self._point.position(plant_context)
        return self._point.goal_points(reference, self.scenario.layout.goal(params))

    def _logged_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (S,), robot states (S, 2 n_dof) and desired states (S, 2 n_dof) of the trial.

        The loggers record the state at the start of every plant step; the
        state at the end of the trial is appended when the last periodic
        sample fell just short of it.
        """
        trial = self.trial_diagram
        return logged_states(
            self._context,
            trial.state_log,
            trial.desired_log,
            trial.plant.get_state_output_port(trial.robot),
            trial.ds_gmr.get_desired_state_output_port(),
            self.scenario.plant.time_step,
        )

    def tip_path(self, joint_positions: np.ndarray) -> np.ndarray:
        """Tip positions (S, 3) of a joint-space path (S, n_dof), by forward kinematics."""
        return self._tip_kinematics(joint_positions)


def logged_states(
    context: Context,
    state_log: VectorLogSink,
    desired_log: VectorLogSink,
    state_port: OutputPort,
    desired_port: OutputPort,
    time_step: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (S,), robot states (S, 2 n_dof) and desired states (S, 2 n_dof) of a trial.

    ``state_log`` and ``desired_log`` record ``state_port`` and
    ``desired_port`` of the diagram whose root context is ``context`` at the
    start of every plant step (``time_step``); the state at the context's
    time is appended when the last periodic sample fell just short of it.
    """
    state_data = state_log.GetLog(state_log.GetMyContextFromRoot(context))
    times = state_data.sample_times()
    states = state_data.data().T
    desired = desired_log.GetLog(desired_log.GetMyContextFromRoot(context)).data().T
    now = context.get_time()
    if times.size == 0 or times[-1] < now - 0.5 * time_step:

        def now_value(port: OutputPort) -> np.ndarray:
            system = cast(System, port.get_system())
            return np.asarray(port.Eval(system.GetMyContextFromRoot(context)))

        times = np.append(times, now)
        states = np.vstack([states, now_value(state_port)])
        desired = np.vstack([desired, now_value(desired_port)])
    return times, states, desired


class PathDiagnostics:
    """The diagnostics of a robot's logged path in a trial diagram.

    Holds what :func:`~tpdrake.drake.diagnostics.trial_diagnostics` needs
    from the diagram: the robot's joint limits (a free box adds positions
    without limits), the obstacles' geometries and the lower bounds of their
    distances, the speed bounds of the robot's geometry, the robot's own
    geometry pairs its model lets collide (none for the built-in robots), and
    a context of its own for the signed-distance queries after a trial.
    """

    def __init__(
        self,
        diagram: Diagram,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        robot: ModelInstanceIndex,
    ):
        self._plant, self._robot = plant, robot
        self._n_dof = plant.num_positions(robot)
        self._query_context = diagram.CreateDefaultContext()
        self._query_plant_context = plant.GetMyMutableContextFromRoot(self._query_context)
        self.lower = plant.GetPositionsFromArray(robot, plant.GetPositionLowerLimits())
        self.upper = plant.GetPositionsFromArray(robot, plant.GetPositionUpperLimits())
        inspector = scene_graph.model_inspector()
        self.obstacle_ids = obstacle_geometry_ids(plant, inspector)
        self.distance_bound = ObstacleDistanceBound(plant, inspector, robot, self.obstacle_ids)
        self.speed_bounds = geometry_speed_bounds(plant, inspector, robot)
        self.self_pairs = self_collision_pairs(plant, inspector, robot)

    def __call__(self, states: np.ndarray, desired: np.ndarray) -> tuple[TrialDiagnostics, int]:
        """Diagnostics of logged robot states and desired states (S, 2 n_dof), and the
        number of signed-distance queries they made."""
        n_dof = self._n_dof
        positions = states[:, :n_dof]
        distance_at, distance_bounds, self_at = None, None, None
        if self.obstacle_ids:
            distance_at = lambda k: self.obstacle_distance(positions[k])  # noqa: E731
            distance_bounds = self.distance_bound(positions)
        if self.self_pairs:
            self_at = lambda k: self.self_distance(positions[k])  # noqa: E731
        return trial_diagnostics(
            positions,
            states[:, n_dof:],
            desired[:, :n_dof],
            self.lower,
            self.upper,
            distance_at,
            distance_bounds,
            self.speed_bounds,
            self_at,
        )

    def obstacle_distance(self, q: np.ndarray) -> float:
        """Signed distance between the robot at ``q`` and the nearest obstacle [m]."""
        self._plant.SetPositions(self._query_plant_context, self._robot, q)
        return obstacle_distance(self._plant, self._query_plant_context, self.obstacle_ids)

    def self_distance(self, q: np.ndarray) -> float:
        """Smallest signed distance between the robot's own links at ``q`` [m]."""
        self._plant.SetPositions(self._query_plant_context, self._robot, q)
        return self_distance(self._plant, self._query_plant_context, self.self_pairs)


def contact_failure(diagnostics: TrialDiagnostics) -> TrialDiagnostics:
    """``diagnostics`` whose failure is a contact when there was one (it outranks
    a measured body's failure)."""
    if diagnostics.obstacle_contact:
        return dataclasses.replace(diagnostics, failure="obstacle contact")
    if diagnostics.self_contact:
        return dataclasses.replace(diagnostics, failure="self contact")
    return diagnostics


class TipKinematics:
    """Forward kinematics of the scenario's tip, on a plant of its own.

    The plant holds the robot alone, in no diagram, so a :class:`TrialResult`
    that keeps this object (for its lazily computed tip path) keeps no
    diagram, visualizer or Meshcat alive.
    """

    def __init__(self, scenario: Scenario):
        self._plant = MultibodyPlant(time_step=scenario.plant.time_step)
        self._robot = add_robot(self._plant, scenario.plant)
        self._plant.Finalize()
        self._context = self._plant.CreateDefaultContext()
        self._tip = tip_frame(self._plant, scenario.plant, self._robot)

    def __call__(self, joint_positions: np.ndarray) -> np.ndarray:
        """Tip positions (S, 3) of joint positions (S, n_dof) [m]."""
        tips = np.empty((len(joint_positions), 3))
        for k, q in enumerate(joint_positions):
            self._plant.SetPositions(self._context, self._robot, q)
            tips[k] = self._tip.CalcPoseInWorld(self._context).translation()
        return tips
