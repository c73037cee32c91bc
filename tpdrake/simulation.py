"""Running trials in Drake: the :class:`DrakeExecutor` of the learner's Executor protocol.

One diagram, simulator and context are built once and reused for every
trial. A trial resets the context to its pristine default, sets the trajectory
model and the start state, simulates ``duration + settle`` seconds and
measures the scenario's measured point (``scenario.measurement``: the tip, or
a named body such as the push task's box) from the plant state: its goal
coordinates at the end (and, when the start is a task parameter, the start
point). A measured body's outcome is checked (moved, upright, on the table).
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from tpdrake.diagrams import TrialDiagram, build_trial_diagram
from tpdrake.learner import start_position
from tpdrake.objects import MeasuredPoint
from tpdrake.robots import obstacle_distance, obstacle_geometry_ids, tip_frame
from tpdrake.scenario import Scenario
from tpdrake.trajectory import TrajectoryModel

OBSTACLE_QUERY_DISTANCE = 0.2
"""Pairs farther apart than this are not measured [m]: a trial whose arm never
comes this close reports an obstacle distance of inf."""

JOINT_LIMIT_MARGIN = 1e-3
"""A joint counts as at its limit within this distance of it [rad or m]."""


@dataclass(frozen=True, eq=False)
class TrialDiagnostics:
    """What happened during one trial besides its final tip position.

    Attributes
    ----------
    min_obstacle_distance : float
        Smallest signed distance between a robot geometry and an obstacle over
        the trial's samples [m] (negative: penetration; inf without obstacles
        or when the arm never came within 0.2 m of one).
    obstacle_contact : bool
        True when that distance went to zero or below.
    joint_limit_hits : int
        Number of samples with some joint within 1 mm/mrad of a position limit.
    peak_joint_speed : float
        Largest absolute joint velocity over the samples [rad/s or m/s].
    max_tracking_error : float
        Largest ``|q_d - q|`` over joints and samples [rad or m].
    failure : str
        Why the trial is no valid outcome, "" when it is one: ``"obstacle
        contact"``, or for a measured body ``"<body> left the table"``,
        ``"<body> tipped over"``, ``"<body> never touched"``
        (:func:`tpdrake.objects.check_body`). Failed trials are left out of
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
        """JSON-friendly form (inf and NaN become None)."""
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
class TrialResult:
    """Measured task parameters, diagnostics and the sampled tip path of one trial.

    Attributes
    ----------
    measured : array, shape (Np,)
    diagnostics : TrialDiagnostics
    times : array, shape (S,)
        Sample times [s].
    tip_positions : array, shape (S, 3)
        Tip position in the world at each sample [m].
    joint_positions : array, shape (S, n_dof)
    body_positions : array, shape (S, 3), or None
        Position of the measured body's origin at each sample [m] (None when
        the tip is measured).
    """

    measured: np.ndarray
    diagnostics: TrialDiagnostics
    times: np.ndarray
    tip_positions: np.ndarray
    joint_positions: np.ndarray
    body_positions: np.ndarray | None = None


class DrakeExecutor:
    """Runs trials of trajectory models in the scenario's Drake diagram.

    Parameters
    ----------
    scenario : Scenario
    meshcat : Meshcat, optional
        Visualise (and record) trials in this Meshcat.
    sample_period : float
        Period of the diagnostic samples (tip path, obstacle distance) [s].
    """

    def __init__(
        self, scenario: Scenario, meshcat: Meshcat | None = None, sample_period: float = 0.01
    ):
        self.scenario = scenario
        self.trial_diagram: TrialDiagram = build_trial_diagram(scenario, meshcat)
        trial = self.trial_diagram
        self.simulator = Simulator(trial.diagram)
        self._context = self.simulator.get_mutable_context()
        self._default_context = self._context.Clone()
        self._plant_context = trial.plant.GetMyMutableContextFromRoot(self._context)
        self._ds_context = trial.ds_gmr.GetMyMutableContextFromRoot(self._context)
        self._tip = tip_frame(trial.plant, scenario.plant, trial.robot)
        self._sample_period = sample_period
        self._duration = scenario.duration + scenario.simulation.settle
        plant = trial.plant
        # The robot's limits (a free box adds positions without limits).
        self._lower = plant.GetPositionsFromArray(trial.robot, plant.GetPositionLowerLimits())
        self._upper = plant.GetPositionsFromArray(trial.robot, plant.GetPositionUpperLimits())
        self._point = MeasuredPoint(plant, scenario, trial.robot)
        inspector = trial.scene_graph.model_inspector()
        self._obstacle_ids = obstacle_geometry_ids(trial.plant, inspector)
        self.last_result: TrialResult | None = None
        """The result of the latest trial (diagnostics of exploration trials)."""

    @property
    def duration(self) -> float:
        """Simulated time per trial, motion + settle [s]."""
        return self._duration

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> np.ndarray:
        """The Executor protocol: run one trial, return the measured task parameters."""
        return self.run(model, task_params).measured

    def reset(
        self, model: TrajectoryModel | None, task_params: np.ndarray, start_time: float = 0.0
    ) -> None:
        """Restore the pristine context, then set the model and the start state.

        ``start_time`` [s] starts the trial at that context time (used to put
        several trials one after another in a recording).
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
        self.simulator.Initialize()

    def run(
        self, model: TrajectoryModel | None, task_params: np.ndarray, start_time: float = 0.0
    ) -> TrialResult:
        """Run one trial and return its measurement, diagnostics and sampled tip path."""
        self.reset(model, task_params, start_time)
        trial = self.trial_diagram
        plant = trial.plant
        n_samples = round(self._duration / self._sample_period)
        times = np.empty(n_samples + 1)
        tips = np.empty((n_samples + 1, 3))
        joints = np.empty((n_samples + 1, plant.num_positions(trial.robot)))
        min_distance = math.inf
        limit_hits = 0
        peak_speed = 0.0
        tracking = 0.0
        desired_port = trial.ds_gmr.get_desired_state_output_port()
        X_W_start = self._point.pose(self._plant_context)
        bodies = np.empty((n_samples + 1, 3)) if self._point.is_body else None
        for k in range(n_samples + 1):
            if k > 0:
                self.simulator.AdvanceTo(start_time + min(k * self._sample_period, self._duration))
            q = plant.GetPositions(self._plant_context, trial.robot)
            v = plant.GetVelocities(self._plant_context, trial.robot)
            times[k] = self._context.get_time()
            tips[k] = self._tip.CalcPoseInWorld(self._plant_context).translation()
            joints[k] = q
            if bodies is not None:
                bodies[k] = self._point.position(self._plant_context)
            desired = desired_port.Eval(self._ds_context)
            tracking = max(tracking, float(np.max(np.abs(desired[: q.size] - q))))
            peak_speed = max(peak_speed, float(np.max(np.abs(v))))
            near_limit = np.any(q - self._lower < JOINT_LIMIT_MARGIN) or np.any(
                self._upper - q < JOINT_LIMIT_MARGIN
            )
            limit_hits += int(near_limit)
            if self._obstacle_ids:
                distance = obstacle_distance(
                    plant, self._plant_context, self._obstacle_ids, OBSTACLE_QUERY_DISTANCE
                )
                min_distance = min(min_distance, distance)
        goal = self._point.goal(self._plant_context)
        if self.scenario.start_in_task_params:
            measured = np.concatenate([tips[0], goal])
        else:
            measured = goal.copy()
        diagnostics = self._diagnostics(X_W_start, min_distance)
        diagnostics = TrialDiagnostics(
            min_obstacle_distance=min_distance,
            obstacle_contact=bool(min_distance <= 0.0),
            joint_limit_hits=limit_hits,
            peak_joint_speed=peak_speed,
            max_tracking_error=tracking,
            **diagnostics,
        )
        self.last_result = TrialResult(measured, diagnostics, times, tips, joints, bodies)
        return self.last_result

    def _diagnostics(self, X_W_start, min_distance: float) -> dict:
        """The failure reason and the measured body's check, at the end of a trial."""
        check = self._point.check(X_W_start, self._plant_context)
        failure = "obstacle contact" if min_distance <= 0.0 else ""
        if check is None:
            return {"failure": failure}
        return {
            "failure": failure or check.failure,
            "body_displacement": check.displacement,
            "body_tilt_deg": check.tilt_deg,
            "body_drop": check.drop,
        }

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
        trial.plant.SetPositions(plant_context, trial.robot, start_position(self.scenario, params[0]))
        reference = self._point.position(plant_context)
        return self._point.goal_points(reference, params[:, -self.scenario.n_goal_params :])

    def tip_path(self, joint_positions: np.ndarray) -> np.ndarray:
        """Tip positions (S, 3) of a joint-space path (S, n_dof), by forward kinematics."""
        plant = self.trial_diagram.plant
        context = plant.CreateDefaultContext()
        tips = np.empty((len(joint_positions), 3))
        for k, q in enumerate(joint_positions):
            plant.SetPositions(context, self.trial_diagram.robot, q)
            tips[k] = self._tip.CalcPoseInWorld(context).translation()
        return tips
