"""Arm postures by Drake IK: the planning scene, its distances and the final-posture solve.

Both the arm planner (:mod:`tpdrake.drake.planning`) and the reachability
check (:mod:`tpdrake.drake.reachability`) ask the same question of a
fixed-start arm: is there a posture with the tip at a target, inside the
joint limits, clear of the obstacles and of itself (and, as an arm-specific
option, with the elbow on the target's side)? This module holds the one
answer, :func:`solve_final_posture`, on a :class:`PlanningScene`: a
continuous plant with the robot and the obstacle boxes.

Two kinds of distance, kept apart so that each has its own bound:

- **obstacles**: every pair of a robot geometry and an obstacle box
  (:func:`tpdrake.drake.distances.obstacle_distance`), in the scene's own
  SceneGraph, whose robot-robot pairs are filtered out;
- **self**: every pair of the robot's own geometries that its model's
  collision filters allow (Drake filters the bodies a joint connects, and a
  model may filter more: ``wam4.urdf`` filters the whole arm), in a second
  plant holding the robot alone. A robot with no such pair has no self scene,
  and nothing is asked of it.

Solver: SNOPT, which the ``drake`` PyPI wheel ships; it is deterministic, so
the same ``rng`` seed gives the same postures.
"""

from dataclasses import dataclass
from typing import cast

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, QueryObject
from pydrake.multibody.inverse_kinematics import (
    InverseKinematics,
    MinimumDistanceLowerBoundConstraint,
)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex, RevoluteJoint
from pydrake.solvers import SnoptSolver, SolverOptions
from pydrake.systems.framework import Context, Diagram, DiagramBuilder

from tpdrake.config import PlantConfig, ScenarioError
from tpdrake.drake import robots
from tpdrake.drake.distances import (
    obstacle_distance,
    obstacle_geometry_ids,
    self_collision_pairs,
)

VERTICAL_AXIS_TOLERANCE = 1e-9
"""How far from the world's z axis (in its direction cosine) the first joint's
axis may lie and still count as a base yaw [-]."""


@dataclass(frozen=True, eq=False)
class SelfCollisionScene:
    """The robot alone in a continuous plant, for the distances between its own links.

    Attributes
    ----------
    diagram : Diagram
    plant : MultibodyPlant
    context, plant_context : Context
        ``plant_context`` is overwritten by every query.
    """

    diagram: Diagram
    plant: MultibodyPlant
    context: Context
    plant_context: Context


@dataclass(frozen=True)
class BaseYaw:
    """A first joint that turns the whole arm about a vertical axis (a base yaw).

    Attributes
    ----------
    sign : float
        +1 when a positive joint angle turns the arm counter-clockwise seen
        from above (axis along world +z), -1 for -z.
    axis_x, axis_y : float
        Where the axis crosses the horizontal plane [m].
    """

    sign: float
    axis_x: float
    axis_y: float


@dataclass(frozen=True, eq=False)
class PlanningScene:
    """A continuous plant with the robot and the obstacles, for planning queries.

    Attributes
    ----------
    diagram : Diagram
        The plant and its SceneGraph.
    plant : MultibodyPlant
        Finalised, continuous (planning needs no dynamics).
    robot : ModelInstanceIndex
        The robot's model instance.
    context : Context
        The diagram's context; ``plant_context`` is the plant's part of it and
        is overwritten by every query.
    tip_frame : Frame
        The measured tip.
    elbow_frame : Frame or None
        The frame at the elbow (joint 4's child frame), None when the robot
        has no fourth one-DOF joint.
    self_scene : SelfCollisionScene or None
        The robot alone, when its collision filters allow a pair of its own
        geometries; None otherwise (no self-collision to check).
    base_yaw : BaseYaw or None
        The first joint, when it turns the arm about a vertical axis.
    """

    diagram: Diagram
    plant: MultibodyPlant
    robot: ModelInstanceIndex
    context: Context
    plant_context: Context
    tip_frame: Frame
    elbow_frame: Frame | None
    self_scene: SelfCollisionScene | None = None
    base_yaw: BaseYaw | None = None


def _build_self_scene(plant_config: PlantConfig) -> SelfCollisionScene:
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robots.add_robot(plant, plant_config)
    plant.Finalize()
    diagram = builder.Build()
    diagram.set_name("self_collision_scene")
    context = diagram.CreateDefaultContext()
    return SelfCollisionScene(diagram, plant, context, plant.GetMyMutableContextFromRoot(context))


def _base_yaw(plant: MultibodyPlant, robot: ModelInstanceIndex, context: Context) -> BaseYaw | None:
    """The robot's first joint as a :class:`BaseYaw`, if it is a revolute joint about a
    vertical axis whose parent is welded to the world."""
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(robot)]
    moving = [joint for joint in joints if joint.num_positions() == 1]
    if not moving or moving[0].type_name() != "revolute" or moving[0].position_start() != 0:
        return None
    joint = moving[0]
    welded = {body.index() for body in plant.GetBodiesWeldedTo(plant.world_body())}
    if joint.parent_body().index() not in welded:
        return None
    X_WF = joint.frame_on_parent().CalcPoseInWorld(context)
    axis = X_WF.rotation().matrix() @ np.array(cast(RevoluteJoint, joint).revolute_axis())
    if abs(abs(axis[2]) - 1.0) > VERTICAL_AXIS_TOLERANCE:
        return None
    origin = X_WF.translation()
    return BaseYaw(sign=float(np.sign(axis[2])), axis_x=float(origin[0]), axis_y=float(origin[1]))


def build_planning_scene(plant_config: PlantConfig) -> PlanningScene:
    """Robot (its base welded as the scenario says) and obstacles in a continuous plant.

    The robot's own geometry pairs are filtered out of this scene's SceneGraph
    (its distances are robot versus obstacle); when the model's filters leave
    any such pair, the scene carries a :class:`SelfCollisionScene` for them.
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = robots.add_robot(plant, plant_config)
    robots.add_obstacles(plant, plant_config)
    plant.Finalize()
    self_scene = None
    if self_collision_pairs(plant, scene_graph.model_inspector(), robot):
        self_scene = _build_self_scene(plant_config)
        geometries = [
            geometry
            for body in plant.GetBodyIndices(robot)
            for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body))
        ]
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(geometries))
        )
    diagram = builder.Build()
    diagram.set_name("arm_planning_scene")
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    try:
        elbow: Frame | None = robots.elbow_frame(plant, robot)
    except ScenarioError:
        elbow = None
    return PlanningScene(
        diagram=diagram,
        plant=plant,
        robot=robot,
        context=context,
        plant_context=plant_context,
        tip_frame=robots.tip_frame(plant, plant_config, robot),
        elbow_frame=elbow,
        self_scene=self_scene,
        base_yaw=_base_yaw(plant, robot, plant_context),
    )


def frame_position(scene: PlanningScene, frame: Frame, q) -> np.ndarray:
    """World position (3,) of ``frame``'s origin at joint positions ``q`` (n_dof,)."""
    scene.plant.SetPositions(scene.plant_context, scene.robot, np.asarray(q, dtype=float))
    return scene.plant.CalcPointsPositions(
        scene.plant_context, frame, np.zeros(3), scene.plant.world_frame()
    ).ravel()


def tip_position(scene: PlanningScene, q) -> np.ndarray:
    """World position (3,) of the tip at ``q`` (n_dof,)."""
    return frame_position(scene, scene.tip_frame, q)


def elbow_frame_of(scene: PlanningScene) -> Frame:
    """The scene's elbow frame; a ScenarioError when the robot has none."""
    if scene.elbow_frame is None:
        raise ScenarioError(
            "an elbow_side_margin > 0 needs an arm with an elbow "
            f"(joint {robots.ELBOW_JOINT + 1}); set it to 0 for this robot"
        )
    return scene.elbow_frame


def elbow_position(scene: PlanningScene, q) -> np.ndarray:
    """World position (3,) of the elbow (joint 4's child frame origin) at ``q`` (n_dof,)."""
    return frame_position(scene, elbow_frame_of(scene), q)


def min_obstacle_distance(plant: MultibodyPlant, plant_context: Context) -> float:
    """Smallest signed distance [m] between the obstacles and the robot.

    The obstacles are those of :func:`tpdrake.drake.robots.add_obstacles`
    (:func:`tpdrake.drake.distances.obstacle_geometry_ids`); every pair the collision
    filters allow counts. Negative means penetration, ``inf`` means no
    obstacle. Works in any diagram whose plant is connected to a SceneGraph
    (the query object is read from the plant's geometry input port), discrete
    or continuous. Set the positions in ``plant_context`` first.
    """
    port = plant.get_geometry_query_input_port()
    inspector = cast(QueryObject, port.Eval(plant_context)).inspector()
    return obstacle_distance(plant, plant_context, obstacle_geometry_ids(plant, inspector))


def path_obstacle_distances(scene: PlanningScene, positions: np.ndarray) -> np.ndarray:
    """:func:`min_obstacle_distance` at each row of ``positions`` (N, n_dof) -> (N,)."""
    distances = np.empty(len(positions))
    for i, q in enumerate(np.asarray(positions, dtype=float)):
        scene.plant.SetPositions(scene.plant_context, scene.robot, q)
        distances[i] = min_obstacle_distance(scene.plant, scene.plant_context)
    return distances


def path_self_distances(scene: PlanningScene, positions: np.ndarray) -> np.ndarray:
    """Smallest signed distance between the robot's own links at each row of ``positions``
    (N, n_dof) -> (N,) [m]; ``inf`` for a robot without a self scene."""
    positions = np.asarray(positions, dtype=float)
    self_scene = scene.self_scene
    if self_scene is None:
        return np.full(len(positions), np.inf)
    port = self_scene.plant.get_geometry_query_input_port()
    distances = np.empty(len(positions))
    for i, q in enumerate(positions):
        self_scene.plant.SetPositions(self_scene.plant_context, q)
        query = cast(QueryObject, port.Eval(self_scene.plant_context))
        pairs = query.ComputeSignedDistancePairwiseClosestPoints()
        distances[i] = min((pair.distance for pair in pairs), default=np.inf)
    return distances


@dataclass(frozen=True)
class PostureConstraints:
    """What a final posture must satisfy, and how hard the IK tries.

    Attributes
    ----------
    tolerance : float
        Largest distance of the tip from the target [m].
    clearance : float
        Smallest distance of the robot to every obstacle [m].
    self_clearance : float
        Smallest distance between the robot's own links [m] (only with a self scene).
    elbow_side_margin : float
        Smallest |y| of the elbow on the target's side [m]; 0: no elbow rule.
    influence_distance : float
        Influence distance offset of the minimum-distance constraints [m].
    initial_guesses : int
        IK solves per target at most.
    major_iterations : int
        SNOPT major iteration limit.
    optimality_tolerance : float
        SNOPT major optimality tolerance.
    """

    tolerance: float
    clearance: float
    self_clearance: float
    elbow_side_margin: float
    influence_distance: float
    initial_guesses: int
    major_iterations: int
    optimality_tolerance: float


def solver_options(major_iterations: int, optimality_tolerance: float) -> SolverOptions:
    """SNOPT's options: its major iteration limit and optimality tolerance."""
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major iterations limit", major_iterations)
    options.SetOption(SnoptSolver.id(), "Major optimality tolerance", optimality_tolerance)
    return options


def snopt() -> SnoptSolver:
    """Drake's SNOPT, or a RuntimeError when this Drake build lacks it."""
    solver = SnoptSolver()
    if not solver.available() or not solver.enabled():
        raise RuntimeError("SNOPT is not available in this Drake build; install the drake wheel")
    return solver


def target_side(target: np.ndarray) -> float:
    """1.0 for a target on the left (y >= 0), -1.0 on the right."""
    return 1.0 if target[1] >= 0.0 else -1.0


def aimed_posture(scene: PlanningScene, q_start: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``q_start`` (n_dof,) with the base yaw turned so that the tip faces ``target`` (3,).

    The turn is the target's azimuth about the yaw axis less the tip's at
    ``q_start`` (both in (-pi, pi], the difference too), as a demonstrator
    turns towards the target. ``q_start`` itself for a robot whose first
    joint is no base yaw (:class:`BaseYaw`).
    """
    q = np.array(q_start, dtype=float)
    yaw = scene.base_yaw
    if yaw is None:
        return q
    tip = tip_position(scene, q_start)
    target_azimuth = np.arctan2(target[1] - yaw.axis_y, target[0] - yaw.axis_x)
    tip_azimuth = np.arctan2(tip[1] - yaw.axis_y, tip[0] - yaw.axis_x)
    turn = target_azimuth - tip_azimuth
    if turn > np.pi:
        turn -= 2.0 * np.pi
    elif turn <= -np.pi:
        turn += 2.0 * np.pi
    q[0] = q_start[0] + yaw.sign * turn
    return q


def solve_final_posture(
    scene: PlanningScene,
    target: np.ndarray,
    q_start: np.ndarray,
    constraints: PostureConstraints,
    rng: np.random.Generator,
    first_feasible: bool = False,
) -> np.ndarray | None:
    """IK posture (n_dof,) with the tip at ``target`` (3,), clear of obstacles and itself.

    Constraints: tip within ``tolerance / 2`` of the target (a box of that
    diagonal), minimum distance to the obstacles ``>= clearance``, between
    the robot's own links ``>= self_clearance`` (with a self scene), elbow
    ``|y| >= elbow_side_margin`` on the side of ``target[1]`` (when the
    margin is > 0), joint limits. Cost: squared joint distance to the aimed
    start posture (:func:`aimed_posture`; the plain start posture makes an
    arm hug an obstacle in front of it). Initial guesses: the aimed posture,
    ``q_start``, then uniform within the joint limits from ``rng``
    (``initial_guesses`` in all). Returns the feasible solution of least
    cost, or None; with ``first_feasible``, the first feasible one (a
    reachability check needs no more).
    """
    plant = scene.plant
    target = np.asarray(target, dtype=float)
    half_box = 0.5 * constraints.tolerance / np.sqrt(3.0)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()

    ik = InverseKinematics(plant, scene.plant_context, with_joint_limits=True)
    ik.AddPositionConstraint(
        scene.tip_frame, np.zeros(3), plant.world_frame(), target - half_box, target + half_box
    )
    margin = constraints.elbow_side_margin
    if margin > 0:
        left = target_side(target) > 0
        elbow_lower = np.array([-np.inf, margin if left else -np.inf, -np.inf])
        elbow_upper = np.array([np.inf, np.inf if left else -margin, np.inf])
        ik.AddPositionConstraint(
            elbow_frame_of(scene), np.zeros(3), plant.world_frame(), elbow_lower, elbow_upper
        )
    ik.AddMinimumDistanceLowerBoundConstraint(constraints.clearance, constraints.influence_distance)
    prog = ik.get_mutable_prog()
    self_scene = scene.self_scene
    if self_scene is not None:
        prog.AddConstraint(
            MinimumDistanceLowerBoundConstraint(
                self_scene.plant,
                constraints.self_clearance,
                self_scene.plant_context,
                None,
                constraints.influence_distance,
            ),
            ik.q(),
        )
    q_aimed = aimed_posture(scene, q_start, target)
    prog.AddQuadraticErrorCost(np.eye(len(q_start)), q_aimed, ik.q())

    solver = snopt()
    options = solver_options(constraints.major_iterations, constraints.optimality_tolerance)
    best, best_cost = None, np.inf
    for k in range(constraints.initial_guesses):
        guess = (q_aimed, q_start)[k] if k < 2 else rng.uniform(lower, upper)
        result = solver.Solve(prog, guess, options)
        if not result.is_success():
            continue
        q = result.GetSolution(ik.q())
        cost = float(np.sum((q - q_aimed) ** 2))
        if cost < best_cost:
            best, best_cost = q, cost
        if first_feasible:
            break
    return best
