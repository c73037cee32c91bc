"""Collision-free reaches of a fixed-start arm, planned with Drake (paper III-B).

Any arm with a ``plant.start_posture`` whose goal is its tip position
(``demonstrations.generator: planner``): the built-in WAM reaches a 3D target
on its left or right, an obstacle in front of it separating the two areas.
Each demonstration is planned in three stages:

1. **Final posture** by Drake's IK (:func:`tpdrake.drake.postures.solve_final_posture`):
   tip at the target, every arm link at least ``clearance`` (plus a margin)
   from the obstacles and ``self_clearance`` from its own non-adjacent links,
   joint limits, and, when ``elbow_side_margin`` > 0 (the built-in WAM's
   rule), the elbow on the target's side; several initial guesses (the start
   posture turned towards the target, the start posture, then random ones
   from ``rng``); the feasible posture nearest the turned start posture wins.
2. **Path** by :class:`~pydrake.planning.KinematicTrajectoryOptimization`: a
   cubic B-spline from the start posture to the final one, zero velocity at
   both ends, position and velocity bounds, a
   :class:`~pydrake.multibody.inverse_kinematics.MinimumDistanceLowerBoundConstraint`
   (obstacles, and the robot's own links when its model lets them collide)
   at sampled path parameters, a path-energy cost (short, evenly spaced
   path); the initial guess goes through a via posture whose base is already
   turned to the target's side.
3. **Timing**: the path is re-parameterised by its joint-space arc length
   and replayed with a minimum-jerk phase, so the samples have a bell-shaped
   speed profile with zero velocity *and* acceleration at both ends (the
   DS-GMR encoding differentiates them twice).

Every demonstration is then checked on all its samples (obstacle and self
distances from SceneGraph, joint limits, velocity limits, final tip error,
elbow side when asked); a failed solve or check is retried with a new target.

Solver: SNOPT, which the ``drake`` PyPI wheel ships. It is deterministic, so
the same ``rng`` seed gives identical demonstrations.

:func:`tpdrake.drake.teachers.make_demonstrations` chooses between this
planner and the scenarios' other teachers.
"""

from dataclasses import dataclass
from typing import cast

import numpy as np
from pydrake.math import BsplineBasis, KnotVectorType
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import SnoptSolverDetails
from pydrake.trajectories import BsplineTrajectory

from tpdrake.config import PlannedReachConfig, Scenario
from tpdrake.drake.postures import (
    PlanningScene,
    PostureConstraints,
    build_planning_scene,
    elbow_position,
    path_obstacle_distances,
    path_self_distances,
    snopt,
    solve_final_posture,
    solver_options,
    target_side,
    tip_position,
)
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations, minimum_jerk


class PlanningError(DemonstrationError, RuntimeError):
    """No acceptable demonstration could be planned (the message says what to change)."""


def sample_target(config: PlannedReachConfig, side: float, rng: np.random.Generator) -> np.ndarray:
    """A target (3,) uniform in the configured box, left (``side`` = 1) or right (-1)."""
    (x_low, x_high), (y_low, y_high), (z_low, z_high) = (
        config.target_x,
        config.target_abs_y,
        config.target_z,
    )
    x = rng.uniform(x_low, x_high)
    y = side * rng.uniform(y_low, y_high)
    return np.array([x, y, rng.uniform(z_low, z_high)])


def final_posture_constraints(config: PlannedReachConfig) -> PostureConstraints:
    """The planner's final-posture constraints: its clearances plus ``solver.posture_margin``."""
    solver = config.solver
    return PostureConstraints(
        tolerance=config.target_tolerance,
        clearance=config.clearance + solver.posture_margin,
        self_clearance=config.self_clearance + solver.posture_margin,
        elbow_side_margin=config.elbow_side_margin,
        influence_distance=solver.influence_distance,
        initial_guesses=solver.ik_initial_guesses,
        major_iterations=solver.major_iterations,
        optimality_tolerance=solver.optimality_tolerance,
    )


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
    config: PlannedReachConfig,
) -> PathSolution:
    """Optimise a cubic B-spline q(t), t in [0, duration], from rest to rest.

    Rest at ``q_start`` and ``q_goal`` (n_dof,), joint position and velocity
    limits of the plant, minimum obstacle distance ``clearance +
    planning_margin`` (and, with a self scene, minimum distance between the
    robot's own links ``self_clearance + planning_margin``) at
    ``solver.collision_samples`` path parameters, path-energy cost; initial
    guess along ``waypoints`` (k, n_dof).

    SNOPT often stops with "current point cannot be improved" (exit 41) on a
    path that satisfies every constraint (the distance constraint is only
    piecewise smooth), so the solution is returned whatever the exit code:
    accept it by checking it (:func:`demonstration_problems`).
    """
    options = config.solver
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
    collisions = [
        MinimumDistanceLowerBoundConstraint(
            plant,
            config.clearance + options.planning_margin,
            scene.plant_context,
            None,
            options.influence_distance,
        )
    ]
    if scene.self_scene is not None:
        collisions.append(
            MinimumDistanceLowerBoundConstraint(
                scene.self_scene.plant,
                config.self_clearance + options.planning_margin,
                scene.self_scene.plant_context,
                None,
                options.influence_distance,
            )
        )
    for s in np.linspace(0.0, 1.0, options.collision_samples + 2)[1:-1]:
        for collision in collisions:
            trajopt.AddPathPositionConstraint(collision, float(s))
    trajopt.SetInitialGuess(polyline_spline(waypoints, options.control_points, duration))
    result = snopt().Solve(
        prog, None, solver_options(options.major_iterations, options.optimality_tolerance)
    )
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
    config: PlannedReachConfig,
) -> list[str]:
    """What is wrong with one planned demonstration (M, n_dof); empty if nothing.

    Checks the start (``q_start``, to 1e-6 rad), every sample's obstacle
    distance (>= clearance) and, with a self scene, self distance (>=
    self_clearance), joint position limits, finite-difference joint speeds
    within the velocity limits, the final tip error (<= target_tolerance)
    and, when ``elbow_side_margin`` > 0, the final elbow side.
    """
    plant = scene.plant
    problems = []
    if np.abs(positions[0] - q_start).max() > 1e-6:
        problems.append("the path does not start at the start posture")
    distance = path_obstacle_distances(scene, positions).min()
    if distance < config.clearance:
        problems.append(f"obstacle distance {distance:.4f} m < clearance {config.clearance} m")
    if scene.self_scene is not None:
        own = path_self_distances(scene, positions).min()
        if own < config.self_clearance:
            problems.append(
                f"distance between the robot's own links {own:.4f} m < self_clearance "
                f"{config.self_clearance} m"
            )
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if np.any(positions < lower - 1e-9) or np.any(positions > upper + 1e-9):
        problems.append("joint position limits exceeded")
    speed = np.abs(np.diff(positions, axis=0)) / dt
    if np.any(speed > plant.GetVelocityUpperLimits()):
        problems.append(f"joint speed {speed.max():.2f} rad/s exceeds the velocity limits")
    error = np.linalg.norm(tip_position(scene, positions[-1]) - target)
    if error > config.target_tolerance:
        problems.append(f"final tip error {error:.2e} m > {config.target_tolerance} m")
    if config.elbow_side_margin > 0:
        elbow_y = elbow_position(scene, positions[-1])[1]
        if target_side(target) * elbow_y < config.elbow_side_margin - 1e-6:
            problems.append(f"final elbow y = {elbow_y:.3f} m is not on the target's side")
    return problems


def generate_planned_demonstrations(
    scenario: Scenario,
    count: int,
    rng: np.random.Generator,
    config: PlannedReachConfig | None = None,
) -> Demonstrations:
    """Plan ``count`` collision-free reaches of the scenario's arm (paper III-B for the WAM).

    ``config`` defaults to ``scenario.demonstrations.planner``.

    Targets alternate left (y > 0, even indices) and right, uniform in
    ``config``'s ranges; each is reached from ``scenario.plant.start_posture``
    (see the module docstring). A target whose IK, path optimisation or
    check fails is replaced by a new one.

    Returns
    -------
    Demonstrations
        ``t`` (M,), ``positions`` (count, M, n_dof) joint positions,
        ``task_params`` (count, 3) the targets [m].

    Raises
    ------
    PlanningError
        The start posture too close to an obstacle or to itself, or no
        acceptable demonstration after ``solver.max_attempts`` targets for
        one side (the message says why and what to change).
    """
    demos = scenario.demonstrations
    config = demos.planner if config is None else config
    if len(scenario.plant.start_posture) == 0:
        raise ValueError("the arm planner needs plant.start_posture")
    scene = build_planning_scene(scenario.plant)
    q_start = np.asarray(scenario.plant.start_posture, dtype=float)
    start_distance = path_obstacle_distances(scene, q_start[None, :])[0]
    if start_distance < config.clearance:
        raise PlanningError(
            f"plant.start_posture is {start_distance:.3f} m from the obstacles, less than "
            f"the clearance {config.clearance} m: move the start posture or the obstacle"
        )
    start_self = path_self_distances(scene, q_start[None, :])[0]
    if start_self < config.self_clearance:
        raise PlanningError(
            f"plant.start_posture puts the robot's own links {start_self:.3f} m apart, less "
            f"than demonstrations.planner.self_clearance {config.self_clearance} m: move the "
            "start posture or lower self_clearance"
        )
    posture = final_posture_constraints(config)
    t = demos.dt * np.arange(demos.n_samples)
    positions = np.empty((count, demos.n_samples, len(q_start)))
    targets = np.empty((count, 3))
    attempts = config.solver.max_attempts
    for i in range(count):
        side = 1.0 if i % 2 == 0 else -1.0
        reasons: list[str] = []
        for _ in range(attempts):
            target = sample_target(config, side, rng)
            q_goal = solve_final_posture(scene, target, q_start, posture, rng)
            if q_goal is None:
                reasons.append(f"no IK posture for target {np.round(target, 3)}")
                continue
            samples = _plan_checked(scene, q_start, q_goal, t, target, config, reasons)
            if samples is not None:
                positions[i], targets[i] = samples, target
                break
        else:
            raise PlanningError(
                f"could not plan demonstration {i} ({'left' if side > 0 else 'right'}) "
                f"in {attempts} attempts ({' | '.join(reasons)}); move the "
                "target ranges away from the obstacle, lower the clearance, or change "
                "plant.start_posture"
            )
    return Demonstrations(t=t, positions=positions, task_params=targets)


def _plan_checked(scene, q_start, q_goal, t, target, config, reasons):
    """Samples (M, n_dof) of the first initial guess whose path passes the checks."""
    for waypoints in initial_guesses(q_start, q_goal):
        path = plan_path(scene, q_start, q_goal, float(t[-1] - t[0]), waypoints, config)
        samples = retime_minimum_jerk(path.trajectory, t, config.solver.arc_length_samples)
        problems = demonstration_problems(
            scene, samples, q_start, target, float(t[1] - t[0]), config
        )
        if not problems:
            return samples
        reasons.append(
            f"{np.round(target, 3)} (SNOPT exit {path.snopt_info}): {'; '.join(problems)}"
        )
    return None
