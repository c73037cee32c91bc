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
diagram at every plant step (:func:`trial_diagnostics`), computed after the
simulation: nothing that lasts one plant step is missed. Signed distances to
the obstacles are queried only at the logged states where the arm can be near
one (:func:`min_obstacle_distance`).
"""

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from tpdrake.config import Scenario
from tpdrake.drake.diagrams import TrialDiagram, build_trial_diagram
from tpdrake.drake.objects import MeasuredPoint
from tpdrake.drake.robots import (
    ObstacleDistanceBound,
    add_robot,
    geometry_speed_bounds,
    obstacle_distance,
    obstacle_geometry_ids,
    tip_frame,
)
from tpdrake.learner import TrialOutcome, start_position
from tpdrake.numerics.trajectory import TrajectoryModel

OBSTACLE_QUERY_DISTANCE = 0.2
"""Distances above this are not reported [m]: a trial whose arm never comes
this close reports an obstacle distance of inf."""

OBSTACLE_DISTANCE_RESOLUTION = 1e-4
"""The reported smallest obstacle distance is within this of the smallest over
all logged states [m] (a contact, distance <= 0, is never missed)."""

TRUSTED_DISTANCE_EXCESS = 0.01
"""A queried distance more than this above its covering-sphere bound is not
used to bound the distances of nearby states [m]: Drake's cylinder-box signed
distances (FCL's GJK) now and then overestimate by centimetres (3 states in
12,000 logged ones, measured); the covering spheres stay within 4 mm of
the true distance where they matter (measured on 2,000 random WAM postures:
median 1.0 mm, largest 3.5 mm)."""

JOINT_LIMIT_MARGIN = 1e-3
"""A joint counts as at its limit within this distance of it [rad or m]."""


@dataclass(frozen=True, eq=False)
class TrialDiagnostics:
    """What happened during one trial besides its final tip position.

    Every field is over the states logged at each plant step, from the
    trial's start to its end (:func:`trial_diagnostics`).

    Attributes
    ----------
    min_obstacle_distance : float
        Smallest signed distance between a robot geometry and an obstacle [m]
        (negative: penetration; inf without obstacles or when the arm never
        came within 0.2 m of one).
    obstacle_contact : bool
        True when that distance went to zero or below at some logged state.
    joint_limit_hits : int
        Number of times a joint came within 1 mm/mrad of a position limit
        (entries into that band, summed over joints; a joint that starts
        there counts once).
    peak_joint_speed : float
        Largest absolute joint velocity [rad/s or m/s].
    max_tracking_error : float
        Largest ``|q_d - q|`` over joints and logged states [rad or m].
    failure : str
        Why the trial is no valid outcome, "" when it is one: ``"obstacle
        contact"``, or for a measured body ``"<body> left the table"``,
        ``"<body> tipped over"``, ``"<body> never touched"``
        (:func:`tpdrake.drake.objects.check_body`). Failed trials are left out of
        the dataset.
    body_displacement, body_tilt_deg, body_drop : float
        A measured body's horizontal displacement [m], final tilt [deg] and
        drop [m] (NaN when the tip is measured).
    """

    min_obstacle_distance: float
    obstacle_contact: bool
    joint_limit_hits: int
    peak_joint_speed: float
    max_tracking_error: float
    failure: str = ""
    body_displacement: float = math.nan
    body_tilt_deg: float = math.nan
    body_drop: float = math.nan

    @property
    def failed(self) -> bool:
        """True when the trial is no valid outcome (see ``failure``)."""
        return bool(self.failure)

    def as_dict(self) -> dict:
        """JSON-friendly form (inf becomes None; the body's fields only for a body)."""
        distance = self.min_obstacle_distance
        result = {
            "min_obstacle_distance_m": None if math.isinf(distance) else distance,
            "obstacle_contact": self.obstacle_contact,
            "joint_limit_hits": self.joint_limit_hits,
            "peak_joint_speed": self.peak_joint_speed,
            "max_tracking_error": self.max_tracking_error,
            "failure": self.failure,
        }
        if not math.isnan(self.body_displacement):
            result["body_displacement_m"] = self.body_displacement
            result["body_tilt_deg"] = self.body_tilt_deg
            result["body_drop_m"] = self.body_drop
        return result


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


def joint_limit_hits(
    positions: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float
) -> int:
    """Number of entries of a joint into the band ``margin`` from one of its limits.

    Parameters
    ----------
    positions : array, shape (S, n_dof)
        Joint positions in time order.
    lower, upper : array, shape (n_dof,)
        Position limits.
    margin : float
        Width of the band [rad or m].

    Returns
    -------
    hits : int
        Over all joints, the samples inside the band whose predecessor was
        not (the first sample counts when inside).
    """
    inside = (positions - lower < margin) | (upper - positions < margin)
    entries = inside[1:] & ~inside[:-1]
    return int(np.count_nonzero(inside[0]) + np.count_nonzero(entries))


def min_obstacle_distance(
    positions: np.ndarray,
    lower_bounds: np.ndarray,
    distance_at: Callable[[int], float],
    speed_bounds: np.ndarray,
    cutoff: float = OBSTACLE_QUERY_DISTANCE,
    resolution: float = OBSTACLE_DISTANCE_RESOLUTION,
) -> tuple[float, int]:
    """Smallest obstacle distance over the states of a path, querying only where it can be.

    Every state starts with its lower bound (``lower_bounds``). The state of
    smallest bound is queried, until that bound is positive and either above
    ``cutoff`` or at most ``resolution`` below the smallest distance found.
    A query finding ``d_k > 0`` also raises the bound of every state ``m`` to
    at least ``d_k - sum_j speed_bounds[j] |q_m,j - q_k,j|`` (no geometry
    moves farther than that between the two), unless ``d_k`` exceeds the
    state's own bound by more than ``TRUSTED_DISTANCE_EXCESS``. So every state
    that can be in contact (bound <= 0) is queried, and the result is within
    ``resolution`` of the smallest distance over all states.

    Parameters
    ----------
    positions : array, shape (S, n_dof)
        Joint positions of the states.
    lower_bounds : array, shape (S,)
        Per state, a number <= its signed distance when that is positive and
        <= 0 when it is not (:class:`tpdrake.drake.robots.ObstacleDistanceBound`).
    distance_at : callable
        ``distance_at(k)``: the signed distance at state ``k`` [m].
    speed_bounds : array, shape (n_dof,)
        :func:`tpdrake.drake.robots.geometry_speed_bounds`; ``inf`` entries leave
        the bounds of other states unchanged.
    cutoff : float
        Distances above it are reported as ``inf`` [m].
    resolution : float
        Accepted excess of the result over the smallest distance [m].

    Returns
    -------
    distance : float
        Smallest distance found, or ``inf`` if it is above ``cutoff`` [m].
    queries : int
        Number of calls of ``distance_at``.
    """
    bounds = np.array(lower_bounds, dtype=float)
    use_cones = bool(np.all(np.isfinite(speed_bounds)))
    best = math.inf
    queries = 0
    while bounds.size:
        k = int(np.argmin(bounds))
        bound = bounds[k]
        if bound > 0.0 and (bound > cutoff or bound >= best - resolution):
            break  # so is every other bound: no other state is closer
        distance = distance_at(k)
        queries += 1
        best = min(best, distance)
        if use_cones and 0.0 < distance <= lower_bounds[k] + TRUSTED_DISTANCE_EXCESS:
            cone = distance - np.abs(positions - positions[k]) @ speed_bounds
            np.maximum(bounds, cone, out=bounds)
        bounds[k] = math.inf  # known exactly
    return (best if best <= cutoff else math.inf), queries


def trial_diagnostics(
    positions: np.ndarray,
    velocities: np.ndarray,
    desired_positions: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    obstacle_distance_at: Callable[[int], float] | None = None,
    distance_bounds: np.ndarray | None = None,
    speed_bounds: np.ndarray | None = None,
) -> tuple[TrialDiagnostics, int]:
    """Diagnostics of one trial from its logged states.

    Parameters
    ----------
    positions, velocities, desired_positions : array, shape (S, n_dof)
        ``q``, ``v`` and ``q_d`` at each logged time.
    lower, upper : array, shape (n_dof,)
        Joint position limits.
    obstacle_distance_at : callable, optional
        Signed distance at sample ``k`` (see :func:`min_obstacle_distance`);
        None: no obstacles.
    distance_bounds : array, shape (S,), optional
        Lower bounds of those distances (see :func:`min_obstacle_distance`);
        None: ``-inf``.
    speed_bounds : array, shape (n_dof,), optional
        Of the robot's geometry (see :func:`min_obstacle_distance`); None:
        ``inf`` (with no bounds either, every state is queried).

    Returns
    -------
    diagnostics : TrialDiagnostics
    distance_queries : int
        Signed-distance queries made.
    """
    distance, queries = math.inf, 0
    if obstacle_distance_at is not None:
        if distance_bounds is None:
            distance_bounds = np.full(positions.shape[0], -math.inf)
        if speed_bounds is None:
            speed_bounds = np.full(positions.shape[1], math.inf)
        distance, queries = min_obstacle_distance(
            positions, distance_bounds, obstacle_distance_at, speed_bounds
        )
    diagnostics = TrialDiagnostics(
        min_obstacle_distance=distance,
        obstacle_contact=bool(distance <= 0.0),
        joint_limit_hits=joint_limit_hits(positions, lower, upper, JOINT_LIMIT_MARGIN),
        peak_joint_speed=float(np.max(np.abs(velocities))),
        max_tracking_error=float(np.max(np.abs(desired_positions - positions))),
    )
    return diagnostics, queries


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
    """

    def __init__(
        self, scenario: Scenario, meshcat: Meshcat | None = None, sample_period: float = 0.01
    ):
        self.scenario = scenario
        self.trial_diagram: TrialDiagram = build_trial_diagram(scenario, meshcat)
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
        # A second context for the kinematics and distance queries after a trial.
        self._query_context = trial.diagram.CreateDefaultContext()
        self._query_plant_context = plant.GetMyMutableContextFromRoot(self._query_context)
        self._tip_kinematics = TipKinematics(scenario)
        self._n_dof = plant.num_positions(trial.robot)
        self._duration = scenario.duration + scenario.simulation.settle
        # The robot's limits (a free box adds positions without limits).
        self._lower = plant.GetPositionsFromArray(trial.robot, plant.GetPositionLowerLimits())
        self._upper = plant.GetPositionsFromArray(trial.robot, plant.GetPositionUpperLimits())
        self._point = MeasuredPoint(plant, scenario, trial.robot)
        self._object_log_context = (
            None
            if trial.object_log is None
            else trial.object_log.GetMyContextFromRoot(self._context)
        )
        inspector = trial.scene_graph.model_inspector()
        self._obstacle_ids = obstacle_geometry_ids(plant, inspector)
        self._distance_bound = ObstacleDistanceBound(
            plant, inspector, trial.robot, self._obstacle_ids
        )
        self._speed_bounds = geometry_speed_bounds(plant, inspector, trial.robot)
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
        self, model: TrajectoryModel | None, task_params: np.ndarray, start_time: float = 0.0
    ) -> None:
        """Restore the pristine context, then set the model and the start state.

        ``start_time`` [s] starts the trial at that context time (used to put
        several trials one after another in a recording). The logs are emptied.
        """
        trial = self.trial_diagram
        self._context.SetTimeStateAndParametersFrom(self._default_context)
        self._context.SetTime(start_time)
        start = start_position(self.scenario, np.asarray(task_params, dtype=float))
        trial.ds_gmr.SetModel(
            self._ds_context, model, self._duration, start_time, self.scenario.duration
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
        self, model: TrajectoryModel | None, task_params: np.ndarray, start_time: float = 0.0
    ) -> TrialResult:
        """Run one trial and return its measurement, diagnostics and sampled tip path."""
        self.reset(model, task_params, start_time)
        X_W_start = self._point.pose(self._plant_context)
        self.simulator.AdvanceTo(start_time + self._duration)
        times, states, desired = self._logged_states()
        n_dof = self._n_dof
        positions = states[:, :n_dof]
        distance_at, distance_bounds = None, None
        if self._obstacle_ids:
            distance_at = lambda k: self._obstacle_distance(positions[k])  # noqa: E731
            distance_bounds = self._distance_bound(positions)
        diagnostics, self.last_distance_queries = trial_diagnostics(
            positions,
            states[:, n_dof:],
            desired[:, :n_dof],
            self._lower,
            self._upper,
            distance_at,
            distance_bounds,
            self._speed_bounds,
        )
        samples = np.unique(np.append(np.arange(0, times.size, self._stride), times.size - 1))
        joints = positions[samples]
        if self._point.is_body:
            goal = self._point.goal(self._plant_context)
            diagnostics = dataclasses.replace(diagnostics, **self._body_check(X_W_start))
        else:
            goal = self.tip_path(joints[-1:])[0][self._point.dims]
        if diagnostics.obstacle_contact:
            diagnostics = dataclasses.replace(diagnostics, failure="obstacle contact")
        return TrialResult(
            self.scenario.layout.compose(self.tip_path(joints[:1])[0], goal),
            diagnostics,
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
        state_log = trial.state_log.GetLog(self._state_log_context)
        desired_log = trial.desired_log.GetLog(self._desired_log_context)
        times = state_log.sample_times()
        states = state_log.data().T
        desired = desired_log.data().T
        now = self._context.get_time()
        if times.size == 0 or times[-1] < now - 0.5 * self.scenario.plant.time_step:
            state_port = trial.plant.get_state_output_port(trial.robot)
            desired_port = trial.ds_gmr.get_desired_state_output_port()
            times = np.append(times, now)
            states = np.vstack([states, np.asarray(state_port.Eval(self._plant_context))])
            desired = np.vstack([desired, np.asarray(desired_port.Eval(self._ds_context))])
        return times, states, desired

    def _obstacle_distance(self, q: np.ndarray) -> float:
        """Signed distance between the robot at ``q`` and the nearest obstacle [m]."""
        trial = self.trial_diagram
        trial.plant.SetPositions(self._query_plant_context, trial.robot, q)
        return obstacle_distance(trial.plant, self._query_plant_context, self._obstacle_ids)

    def tip_path(self, joint_positions: np.ndarray) -> np.ndarray:
        """Tip positions (S, 3) of a joint-space path (S, n_dof), by forward kinematics."""
        return self._tip_kinematics(joint_positions)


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
