"""Collision-free WAM demonstrations planned with Drake (paper III-B).

The WAM reaches a 3D target on its left or right; an obstacle in front of it
separates the two areas. Each demonstration is planned in three stages:

1. **Final posture** by :class:`~pydrake.multibody.inverse_kinematics.InverseKinematics`:
   tip at the target, elbow on the target's side, every arm link at least
   ``clearance`` (plus a margin) from the obstacles, joint limits; several initial guesses
   (the start posture turned towards the target, the start posture, then
   random ones from ``rng``); the feasible posture nearest the start posture
   turned towards the target wins.
2. **Path** by :class:`~pydrake.planning.KinematicTrajectoryOptimization`: a
   cubic B-spline from the start posture to the final one, zero velocity at
   both ends, position and velocity bounds, a
   :class:`~pydrake.multibody.inverse_kinematics.MinimumDistanceLowerBoundConstraint`
   at sampled path parameters, a path-energy cost (short, evenly spaced
   path); the initial guess goes through a via posture whose base is already
   turned to the target's side.
3. **Timing**: the path is re-parameterised by its joint-space arc length
   and replayed with a minimum-jerk phase, so the samples have a bell-shaped
   speed profile with zero velocity *and* acceleration at both ends (the
   DS-GMR encoding differentiates them twice).

Every demonstration is then checked on all its samples (obstacle distance
from SceneGraph, joint limits, velocity limits, final tip error, elbow side);
a failed solve or check is retried with a new target.

Solver: SNOPT, which the ``drake`` PyPI wheel ships. It is deterministic, so
the same ``rng`` seed gives identical demonstrations.

The distance constraints cover every geometry pair the collision filters
allow; ``wam4.urdf`` filters the arm's self-collisions, so they are arm
versus obstacle.

:func:`min_obstacle_distance` (robot versus the obstacles of
:func:`tpdrake.drake.robots.add_obstacles`, from a plant context inside any diagram
with a SceneGraph) is meant for reuse, e.g. to check a simulated trial.

:func:`tpdrake.drake.teachers.make_demonstrations` chooses between this
planner and the scenarios' other teachers.
"""

from dataclasses import dataclass
from typing import cast

import numpy as np
from pydrake.geometry import QueryObject
from pydrake.math import BsplineBasis, KnotVectorType
from pydrake.multibody.inverse_kinematics import (
    InverseKinematics,
    MinimumDistanceLowerBoundConstraint,
)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import SnoptSolver, SnoptSolverDetails, SolverOptions
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.trajectories import BsplineTrajectory

from tpdrake.config import PlantConfig, Scenario, WamDemoConfig, WamPlannerConfig
from tpdrake.drake import robots
from tpdrake.drake.distances import obstacle_distance, obstacle_geometry_ids
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations, minimum_jerk


class PlanningError(DemonstrationError, RuntimeError):
    """No acceptable demonstration could be planned (the message says what to change)."""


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
    tip_frame, elbow_frame : Frame
        The measured tip, and the frame at the elbow (joint-4 origin).
    """

    diagram: Diagram
    plant: MultibodyPlant
    robot: ModelInstanceIndex
    context: Context
    plant_context: Context
    tip_frame: Frame
    elbow_frame: Frame


def build_planning_scene(plant_config: PlantConfig) -> PlanningScene:
    """Robot (base welded at the origin) and obstacles in a continuous plant."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = robots.add_robot(plant, plant_config)
    robots.add_obstacles(plant, plant_config)
    plant.Finalize()
    diagram = builder.Build()
    diagram.set_name("wam_planning_scene")
    context = diagram.CreateDefaultContext()
    return PlanningScene(
        diagram=diagram,
        plant=plant,
        robot=robot,
        context=context,
        plant_context=plant.GetMyMutableContextFromRoot(context),
        tip_frame=robots.tip_frame(plant, plant_config, robot),
        elbow_frame=robots.elbow_frame(plant, robot),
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


def elbow_position(scene: PlanningScene, q) -> np.ndarray:
    """World position (3,) of the elbow (joint-4 origin) at ``q`` (n_dof,)."""
    return frame_position(scene, scene.elbow_frame, q)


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


def sample_target(config: WamDemoConfig, side: float, rng: np.random.Generator) -> np.ndarray:
    """A target (3,) uniform in the configured box, left (``side`` = 1) or right (-1)."""
    (x_low, x_high), (y_low, y_high), (z_low, z_high) = (
        config.target_x,
        config.target_abs_y,
        config.target_z,
    )
    x = rng.uniform(x_low, x_high)
    y = side * rng.uniform(y_low, y_high)
    return np.array([x, y, rng.uniform(z_low, z_high)])


def target_side(target: np.ndarray) -> float:
    """1.0 for a target on the left (y >= 0), -1.0 on the right."""
    return 1.0 if target[1] >= 0.0 else -1.0


def _solver_options(options: WamPlannerConfig) -> SolverOptions:
    solver_options = SolverOptions()
    solver_options.SetOption(SnoptSolver.id(), "Major iterations limit", options.major_iterations)
    solver_options.SetOption(
        SnoptSolver.id(), "Major optimality tolerance", options.optimality_tolerance
    )
    return solver_options


def _solver() -> SnoptSolver:
    solver = SnoptSolver()
    if not solver.available() or not solver.enabled():
        raise RuntimeError("SNOPT is not available in this Drake build; install the drake wheel")
    return solver


def solve_final_posture(
    scene: PlanningScene,
    target: np.ndarray,
    q_start: np.ndarray,
    config: WamDemoConfig,
    rng: np.random.Generator,
    options: WamPlannerConfig | None = None,
    first_feasible: bool = False,
) -> np.ndarray | None:
    """IK posture (n_dof,) with the tip at ``target`` (3,) and the elbow on its side.

    Constraints: tip within ``target_tolerance / 2`` of the target, elbow
    ``|y| >= elbow_side_margin`` on the side of ``target[1]``, minimum distance
    to the obstacles ``>= clearance + posture_margin``, joint limits. Cost:
    squared joint distance to the *aimed* start posture, ``q_start`` with its
    base yaw turned to the target's azimuth (as a demonstrator turns towards
    the target; the plain start posture makes the arm hug the obstacle).
    Initial guesses: the aimed posture, ``q_start``, then uniform within the
    joint limits (``options.ik_initial_guesses`` in all). Returns the feasible
    solution of least cost, or None; with ``first_feasible``, the first
    feasible one (a reachability check needs no more, :mod:`tpdrake.drake.reachability`).
    """
    options = WamPlannerConfig() if options is None else options
    plant = scene.plant
    target = np.asarray(target, dtype=float)
    side = target_side(target)
    half_box = 0.5 * config.target_tolerance / np.sqrt(3.0)
    margin = options.elbow_side_margin
    elbow_lower = np.array([-np.inf, margin if side > 0 else -np.inf, -np.inf])
    elbow_upper = np.array([np.inf, np.inf if side > 0 else -margin, np.inf])
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()

    ik = InverseKinematics(plant, scene.plant_context, with_joint_limits=True)
    ik.AddPositionConstraint(
        scene.tip_frame, np.zeros(3), plant.world_frame(), target - half_box, target + half_box
    )
    ik.AddPositionConstraint(
        scene.elbow_frame, np.zeros(3), plant.world_frame(), elbow_lower, elbow_upper
    )
    ik.AddMinimumDistanceLowerBoundConstraint(
        config.clearance + options.posture_margin, options.influence_distance
    )
    q_aimed = aimed_posture(q_start, target)
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(len(q_start)), q_aimed, ik.q())

    solver, solver_options = _solver(), _solver_options(options)
    best, best_cost = None, np.inf
    for k in range(options.ik_initial_guesses):
        guess = (q_aimed, q_start)[k] if k < 2 else rng.uniform(lower, upper)
        result = solver.Solve(prog, guess, solver_options)
        if not result.is_success():
            continue
        q = result.GetSolution(ik.q())
        cost = float(np.sum((q - q_aimed) ** 2))
        if cost < best_cost:
            best, best_cost = q, cost
        if first_feasible:
            break
    return best


def aimed_posture(q_start: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``q_start`` (n_dof,) with joint 1 (base yaw) at the azimuth of ``target`` (3,)."""
    q = np.array(q_start, dtype=float)
    q[0] = np.arctan2(target[1], target[0])
    return q


def via_posture(q_start: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """Half-way posture (n_dof,) with the base yaw already at its goal (arm swung aside)."""
    via = 0.5 * (q_start + q_goal)
    via[0] = q_goal[0]
    return via


def initial_guesses(q_start: np.ndarray, q_goal: np.ndarray) -> list[np.ndarray]:
    """Waypoints (k, n_dof) of the path's initial guesses, in the order tried.

    First through :func:`via_posture` (on the target's side of the
    obstacle), then the straight joint-space line.
    """
    return [np.array([q_start, via_posture(q_start, q_goal), q_goal]), np.array([q_start, q_goal])]


def polyline_spline(waypoints: np.ndarray, n_control: int, duration: float) -> BsplineTrajectory:
    """Cubic B-spline on [0, duration] whose control points are evenly spaced along
    the polyline through ``waypoints`` (k, n_dof)."""
    waypoints = np.asarray(waypoints, dtype=float)
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
    stations = np.linspace(0.0, lengths[-1], n_control)
    points = np.column_stack([np.interp(stations, lengths, w) for w in waypoints.T])
    basis = BsplineBasis(4, n_control, KnotVectorType.kClampedUniform, 0.0, duration)
    return BsplineTrajectory(basis, [point.reshape(-1, 1) for point in points])


@dataclass(frozen=True, eq=False)
class PathSolution:
    """Result of :func:`plan_path`."""

    # The optimised path q(t), t in [0, duration].
    trajectory: BsplineTrajectory
    # SNOPT reported success (the path is still to be checked either way).
    solver_success: bool
    # SNOPT's exit code (1 optimal, 3 optimal to reduced accuracy, 32 major
    # iteration limit, 41 current point cannot be improved, ...).
    snopt_info: int


def plan_path(
    scene: PlanningScene,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    duration: float,
    waypoints: np.ndarray,
    config: WamDemoConfig,
    options: WamPlannerConfig | None = None,
) -> PathSolution:
    """Optimise a cubic B-spline q(t), t in [0, duration], from rest to rest.

    Rest at ``q_start`` and ``q_goal`` (n_dof,), joint position and velocity
    limits of the plant, minimum obstacle distance ``clearance +
    planning_margin`` at ``options.collision_samples`` path parameters,
    path-energy cost; initial guess along ``waypoints`` (k, n_dof).

    SNOPT often stops with "current point cannot be improved" (exit 41) on a
    path that satisfies every constraint (the distance constraint is only
    piecewise smooth), so the solution is returned whatever the exit code:
    accept it by checking it (:func:`demonstration_problems`).
    """
    options = WamPlannerConfig() if options is None else options
    plant = scene.plant
    n = len(q_start)
    zeros = np.zeros(n)
    trajopt = KinematicTrajectoryOptimization(n, options.control_points, 4, duration)
    prog = trajopt.get_mutable_prog()
    trajopt.AddDurationConstraint(duration, duration)
    trajopt.AddPositionBounds(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())
    trajopt.AddVelocityBounds(plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits())
    trajopt.AddPathPositionConstraint(q_start, q_start, 0.0)
    trajopt.AddPathPositionConstraint(q_goal, q_goal, 1.0)
    trajopt.AddPathVelocityConstraint(zeros, zeros, 0.0)
    trajopt.AddPathVelocityConstraint(zeros, zeros, 1.0)
    trajopt.AddPathEnergyCost(1.0)
    collision = MinimumDistanceLowerBoundConstraint(
        plant,
        config.clearance + options.planning_margin,
        scene.plant_context,
        None,
        options.influence_distance,
    )
    for s in np.linspace(0.0, 1.0, options.collision_samples + 2)[1:-1]:
        trajopt.AddPathPositionConstraint(collision, float(s))
    trajopt.SetInitialGuess(polyline_spline(waypoints, options.control_points, duration))
    result = _solver().Solve(prog, None, _solver_options(options))
    details = cast(SnoptSolverDetails, result.get_solver_details())
    return PathSolution(
        trajectory=trajopt.ReconstructTrajectory(result),
        solver_success=result.is_success(),
        snopt_info=int(details.info),
    )


def retime_minimum_jerk(path: BsplineTrajectory, t: np.ndarray, n_fine: int = 20001) -> np.ndarray:
    """Sample ``path`` at times ``t`` (M,) with a minimum-jerk arc-length profile.

    The path is re-parameterised by its joint-space arc length L (from
    ``n_fine`` samples) and the samples are placed at
    ``L_total * minimum_jerk((t - t0) / (tM - t0))``: zero velocity and
    acceleration at both ends, bell-shaped speed in between.

    Returns
    -------
    positions : array, shape (M, n_dof)
    """
    times = np.linspace(path.start_time(), path.end_time(), n_fine)
    fine = path.vector_values(times.tolist()).T
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(fine, axis=0), axis=1))]
    phase = minimum_jerk((t - t[0]) / (t[-1] - t[0]))
    sample_times = np.interp(phase * arc[-1], arc, times)
    sample_times[0], sample_times[-1] = path.start_time(), path.end_time()
    return path.vector_values(sample_times.tolist()).T


def demonstration_problems(
    scene: PlanningScene,
    positions: np.ndarray,
    q_start: np.ndarray,
    target: np.ndarray,
    dt: float,
    config: WamDemoConfig,
    options: WamPlannerConfig | None = None,
) -> list[str]:
    """What is wrong with one planned demonstration (M, n_dof); empty if nothing.

    Checks the start (``q_start``, to 1e-6 rad), every sample's obstacle
    distance (>= clearance), joint position limits, finite-difference joint
    speeds within the velocity limits, the final tip error (<=
    target_tolerance) and the final elbow side.
    """
    options = WamPlannerConfig() if options is None else options
    plant = scene.plant
    problems = []
    if np.abs(positions[0] - q_start).max() > 1e-6:
        problems.append("the path does not start at the start posture")
    distance = path_obstacle_distances(scene, positions).min()
    if distance < config.clearance:
        problems.append(f"obstacle distance {distance:.4f} m < clearance {config.clearance} m")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if np.any(positions < lower - 1e-9) or np.any(positions > upper + 1e-9):
        problems.append("joint position limits exceeded")
    speed = np.abs(np.diff(positions, axis=0)) / dt
    if np.any(speed > plant.GetVelocityUpperLimits()):
        problems.append(f"joint speed {speed.max():.2f} rad/s exceeds the velocity limits")
    error = np.linalg.norm(tip_position(scene, positions[-1]) - target)
    if error > config.target_tolerance:
        problems.append(f"final tip error {error:.2e} m > {config.target_tolerance} m")
    elbow_y = elbow_position(scene, positions[-1])[1]
    if target_side(target) * elbow_y < options.elbow_side_margin - 1e-6:
        problems.append(f"final elbow y = {elbow_y:.3f} m is not on the target's side")
    return problems


def generate_wam_demonstrations(
    scenario: Scenario,
    count: int,
    rng: np.random.Generator,
    options: WamPlannerConfig | None = None,
) -> Demonstrations:
    """Plan ``count`` collision-free WAM reaches (paper III-B).

    ``options`` defaults to ``scenario.demonstrations.wam.planner``.

    Targets alternate left (y > 0, even indices) and right, uniform in
    ``scenario.demonstrations.wam``'s ranges; each is reached from
    ``scenario.plant.start_posture`` with the elbow on the target's side
    (see the module docstring). A target whose IK, path optimisation or
    check fails is replaced by a new one.

    Returns
    -------
    Demonstrations
        ``t`` (M,), ``positions`` (count, M, 4) joint angles [rad],
        ``task_params`` (count, 3) the targets [m].

    Raises
    ------
    PlanningError
        No acceptable demonstration after ``options.max_attempts`` targets
        for one side (the message says why and what to change).
    """
    demos = scenario.demonstrations
    config = demos.wam
    options = config.planner if options is None else options
    if len(scenario.plant.start_posture) == 0:
        raise ValueError("the WAM generator needs plant.start_posture")
    scene = build_planning_scene(scenario.plant)
    q_start = np.asarray(scenario.plant.start_posture, dtype=float)
    start_distance = path_obstacle_distances(scene, q_start[None, :])[0]
    if start_distance < config.clearance:
        raise PlanningError(
            f"plant.start_posture is {start_distance:.3f} m from the obstacles, less than "
            f"the clearance {config.clearance} m: move the start posture or the obstacle"
        )
    t = demos.dt * np.arange(demos.n_samples)
    positions = np.empty((count, demos.n_samples, len(q_start)))
    targets = np.empty((count, 3))
    for i in range(count):
        side = 1.0 if i % 2 == 0 else -1.0
        reasons = []
        for _ in range(options.max_attempts):
            target = sample_target(config, side, rng)
            q_goal = solve_final_posture(scene, target, q_start, config, rng, options)
            if q_goal is None:
                reasons.append(f"no IK posture for target {np.round(target, 3)}")
                continue
            samples = _plan_checked(scene, q_start, q_goal, t, target, config, options, reasons)
            if samples is not None:
                positions[i], targets[i] = samples, target
                break
        else:
            raise PlanningError(
                f"could not plan WAM demonstration {i} ({'left' if side > 0 else 'right'}) "
                f"in {options.max_attempts} attempts ({' | '.join(reasons)}); move the "
                "target ranges away from the obstacle, lower the clearance, or change "
                "plant.start_posture"
            )
    return Demonstrations(t=t, positions=positions, task_params=targets)


def _plan_checked(scene, q_start, q_goal, t, target, config, options, reasons):
    """Samples (M, n_dof) of the first initial guess whose path passes the checks."""
    for waypoints in initial_guesses(q_start, q_goal):
        path = plan_path(scene, q_start, q_goal, float(t[-1] - t[0]), waypoints, config, options)
        samples = retime_minimum_jerk(path.trajectory, t, options.arc_length_samples)
        problems = demonstration_problems(
            scene, samples, q_start, target, float(t[1] - t[0]), config, options
        )
        if not problems:
            return samples
        reasons.append(
            f"{np.round(target, 3)} (SNOPT exit {path.snopt_info}): {'; '.join(problems)}"
        )
    return None
