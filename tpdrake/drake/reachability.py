"""Which task parameters the robot can reach, clear of the obstacles and of itself (Drake side).

The exploration strategies other than the paper's and the extended test
region draw task parameters beyond the demonstrated ones; they keep only
those this module calls reachable. :func:`make_reachable` returns a
predicate over a batch of task parameters ``(N, Np) -> bool (N,)`` for a
scenario, with the settings of its ``reachability`` section (independent of
how the demonstrations were made):

- **A fixed-start arm** (a ``plant.start_posture``, the tip's x, y, z
  measured, Np = 3, the target; any arm): reachable when Drake's
  :class:`~pydrake.multibody.inverse_kinematics.InverseKinematics` finds a
  posture inside the joint limits with the tip within
  ``reachability.tolerance`` of the target, every link at least
  ``reachability.clearance`` from the obstacles and, when the model's
  collision filters let its links collide, its non-adjacent links at least
  ``reachability.self_clearance`` apart; the arm-specific elbow rule (the
  elbow on the target's side, as in the WAM's demonstrations) applies when
  ``reachability.elbow_side_margin`` > 0. The IK is
  :func:`tpdrake.drake.postures.solve_final_posture` with
  ``ik_initial_guesses`` initial guesses and the same random guesses for
  every target (a generator seeded with ``scenario.seed`` per target),
  stopping at the first feasible posture, so the answer for a target
  depends on nothing else. A found posture is checked again (tip error,
  obstacle and self distances from SceneGraph, joint limits) before the
  target counts.
- **The Cartesian point robot** (the start is in the task parameters,
  Np = 6): both points, the start and the end, must lie within the prismatic
  joints' position limits (read from the plant) and the robot's collision
  geometry placed there (the 2 cm sphere of ``point3.urdf``) at least
  ``reachability.clearance`` from every obstacle (signed distance from
  SceneGraph).
- **A measured body** (the push task): every goal is admitted.

A scenario that can give none of these (validated by
:func:`tpdrake.config.validation.reachability_problem` when its strategy or
test region asks) is a :class:`~tpdrake.config.ScenarioError`.

A reachable target usually costs one IK solve (the first initial guess
succeeds and ends the search), an unreachable one every initial guess: the
frontier strategy's candidate filtering pays for the unreachable ones.

The predicates hold a Drake diagram and its context: build one per process,
do not share it between threads.
"""

from collections.abc import Callable

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import DiagramBuilder

from tpdrake.config import ReachabilityConfig, Scenario, ScenarioError
from tpdrake.config.validation import reachability_problem, reachability_user
from tpdrake.drake import postures, robots
from tpdrake.drake.postures import PostureConstraints

CHECK_TOLERANCE = 1e-6
"""Slack of the re-check of an IK posture [m or rad]: SNOPT meets its constraints
to its feasibility tolerance (1e-6 scaled), not exactly."""

TIP_AT_JOINTS_TOLERANCE = 1e-9
"""How far the point robot's tip may be from its joint positions [m]
(``point3.urdf`` stacks its joints with identity origins: tip = q)."""


def _check_batch(task_params: np.ndarray, n_params: int) -> np.ndarray:
    """Validated task parameters, shape (N, Np)."""
    task_params = np.asarray(task_params, dtype=float)
    if task_params.ndim == 1 and task_params.size == n_params:
        task_params = task_params[None, :]
    if task_params.ndim != 2 or task_params.shape[1] != n_params:
        raise ValueError(
            f"reachability takes task parameters of shape (N, {n_params}), got {task_params.shape}"
        )
    if not np.all(np.isfinite(task_params)):
        raise ValueError("reachability: task parameters contain NaN or inf")
    return task_params


class CartesianReachability:
    """Reachability of start and end points for the Cartesian point robot.

    Call with task parameters (N, 6) ``[start (3), end (3)]`` [m]; returns
    a bool array (N,): both points within the joint limits and collision-free.

    Raises
    ------
    ScenarioError
        At construction, if the robot's tip is not at its joint positions
        (the check needs a point on three prismatic joints along x, y, z).
    """

    def __init__(self, scenario: Scenario) -> None:
        self._model = scenario.plant.model
        self._clearance = scenario.reachability.clearance
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        self._robot = robots.add_robot(plant, scenario.plant)
        robots.add_obstacles(plant, scenario.plant)
        plant.Finalize()
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._plant = plant
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._n_params = scenario.n_task_params
        self.lower = np.asarray(plant.GetPositionLowerLimits(), dtype=float)
        self.upper = np.asarray(plant.GetPositionUpperLimits(), dtype=float)
        self._has_obstacles = len(scenario.plant.obstacles) > 0
        self._check_tip_is_at_joints(robots.tip_frame(plant, scenario.plant, self._robot))

    def _check_tip_is_at_joints(self, tip: Frame) -> None:
        finite_lower = np.where(np.isfinite(self.lower), self.lower, -1.0)
        finite_upper = np.where(np.isfinite(self.upper), self.upper, 1.0)
        for q in (np.zeros(self.lower.size), 0.3 * finite_lower + 0.7 * finite_upper):
            self._plant.SetPositions(self._plant_context, self._robot, q)
            p_WT = tip.CalcPoseInWorld(self._plant_context).translation()
            if q.size != 3 or np.abs(p_WT - q).max() > TIP_AT_JOINTS_TOLERANCE:
                raise ScenarioError(
                    f"plant.model {self._model!r}: reachability for a scenario with the start "
                    "in the task parameters needs a Cartesian point robot whose tip is at its "
                    "joint positions (x, y, z), like models/point3.urdf; give a plant."
                    "start_posture, or use exploration.strategy demonstrated and "
                    "evaluation.test_region demonstrated"
                )

    def point_reachable(self, point: np.ndarray) -> bool:
        """One point (3,) [m]: within the joint limits, and ``clearance`` from the obstacles."""
        if np.any(point < self.lower) or np.any(point > self.upper):
            return False
        if not self._has_obstacles:
            return True
        self._plant.SetPositions(self._plant_context, self._robot, point)
        distance = postures.min_obstacle_distance(self._plant, self._plant_context)
        return distance >= self._clearance

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        task_params = _check_batch(task_params, self._n_params)
        return np.array(
            [
                all(self.point_reachable(point) for point in row.reshape(-1, 3))
                for row in task_params
            ],
            dtype=bool,
        )


def posture_constraints(config: ReachabilityConfig) -> PostureConstraints:
    """The IK constraints of a reachability check: its section's settings, no margins."""
    return postures.PostureConstraints(
        tolerance=config.tolerance,
        clearance=config.clearance,
        self_clearance=config.self_clearance,
        elbow_side_margin=config.elbow_side_margin,
        influence_distance=config.influence_distance,
        initial_guesses=config.ik_initial_guesses,
        major_iterations=config.major_iterations,
        optimality_tolerance=config.optimality_tolerance,
    )


class ArmReachability:
    """Reachability of targets for a fixed-start arm, by Drake's IK.

    Call with targets (N, 3) [m]; returns a bool array (N,). See the module
    docstring for the conditions; they are the scenario's ``reachability``
    section.

    Raises
    ------
    ScenarioError
        At construction: ``reachability.elbow_side_margin`` > 0 for an arm
        without an elbow (a fourth joint).
    """

    def __init__(self, scenario: Scenario) -> None:
        if scenario.start_in_task_params:
            raise ValueError("ArmReachability needs a fixed plant.start_posture (Np = 3)")
        self._scene = postures.build_planning_scene(scenario.plant)
        self._config = scenario.reachability
        self._constraints = posture_constraints(self._config)
        if self._config.elbow_side_margin > 0:
            postures.elbow_frame_of(self._scene)
        self._q_start = np.asarray(scenario.plant.start_posture, dtype=float)
        self._seed = scenario.seed
        self._n_params = scenario.n_task_params
        plant = self._scene.plant
        self._lower = np.asarray(plant.GetPositionLowerLimits(), dtype=float)
        self._upper = np.asarray(plant.GetPositionUpperLimits(), dtype=float)

    @property
    def scene(self) -> postures.PlanningScene:
        """The continuous planning plant the IK runs on."""
        return self._scene

    def posture(self, target: np.ndarray) -> np.ndarray | None:
        """A checked IK posture (n_dof,) reaching ``target`` (3,), or None.

        The same target always gives the same answer (fixed initial guesses).
        """
        target = np.asarray(target, dtype=float)
        q = postures.solve_final_posture(
            self._scene,
            target,
            self._q_start,
            self._constraints,
            np.random.default_rng(self._seed),
            first_feasible=True,
        )
        if q is None or not self.posture_is_valid(q, target):
            return None
        return q

    def posture_is_valid(self, q: np.ndarray, target: np.ndarray) -> bool:
        """Tip within tolerance of ``target``, joint limits, obstacle and self clearance
        (SceneGraph), each within :data:`CHECK_TOLERANCE`."""
        if np.any(q < self._lower - CHECK_TOLERANCE) or np.any(q > self._upper + CHECK_TOLERANCE):
            return False
        tip_error = float(np.linalg.norm(postures.tip_position(self._scene, q) - target))
        if tip_error > self._config.tolerance + CHECK_TOLERANCE:
            return False
        distance = postures.path_obstacle_distances(self._scene, q[None, :])[0]
        if distance < self._config.clearance - CHECK_TOLERANCE:
            return False
        own = postures.path_self_distances(self._scene, q[None, :])[0]
        return bool(own >= self._config.self_clearance - CHECK_TOLERANCE)

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        task_params = _check_batch(task_params, self._n_params)
        return np.array([self.posture(target) is not None for target in task_params], dtype=bool)


class MeasuredBodyReachability:
    """Reachability of goals for a measured object (the push task): every goal is admitted.

    Where a pushed box comes to rest is an outcome of contact and friction
    that no kinematic check predicts; a push that fails (the box never
    touched, tipped over or off the table) is flagged by the trial's
    diagnostics and left out of the dataset instead. Only the shape of the
    batch and finiteness are checked.
    """

    def __init__(self, scenario: Scenario):
        self.n_params = scenario.n_task_params

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        batch = _check_batch(task_params, self.n_params)
        return np.ones(batch.shape[0], dtype=bool)


def make_reachable(scenario: Scenario) -> Callable[[np.ndarray], np.ndarray]:
    """The reachability predicate of a scenario: task parameters (N, Np) -> bool (N,).

    ``CartesianReachability`` when the start is in the task parameters (the
    reaching task), ``MeasuredBodyReachability`` when a named body is
    measured from a fixed start (the push task), ``ArmReachability`` for a
    fixed-start arm whose tip's x, y, z is the goal. A single query (Np,) is
    taken as a batch of one.

    Raises
    ------
    ScenarioError
        A scenario that can give no check (its measurement), naming the field.
    """
    problem = reachability_problem(scenario, reachability_user(scenario) or "a reachability check")
    if problem is not None:
        key, what = problem
        raise ScenarioError(f"scenario {scenario.name!r}: {key} {what}")
    if scenario.start_in_task_params:
        return CartesianReachability(scenario)
    if scenario.measurement.body:
        return MeasuredBodyReachability(scenario)
    return ArmReachability(scenario)


__all__ = [
    "ArmReachability",
    "CartesianReachability",
    "MeasuredBodyReachability",
    "make_reachable",
]
