"""What a trial did besides its final point: contacts, self-contacts, limits, speeds, tracking.

:func:`trial_diagnostics` reads the robot's and the desired states the trial
diagram logs at every plant step (so nothing that lasts one plant step is
missed), after the simulation. Signed distances to the obstacles cost a
SceneGraph query each: :func:`min_obstacle_distance` makes them only at the
logged states where the arm can be near an obstacle, guided by the lower
bounds of :mod:`tpdrake.drake.distances`. Distances between the robot's own
links (the pairs its model's collision filters allow: never adjacent links)
have no such bounds; :func:`min_self_distance` lets each query clear the
states that are near it in joint space instead. Pure numpy over the logs;
the executor (:mod:`tpdrake.drake.simulation`) supplies the queries.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

OBSTACLE_QUERY_DISTANCE = 0.2
"""Distances above this are not reported [m]: a trial whose arm never comes
this close reports an obstacle distance of inf."""

OBSTACLE_DISTANCE_RESOLUTION = 1e-4
"""The reported smallest obstacle distance is within this of the smallest over
all logged states [m] (a contact, distance <= 0, is never missed)."""

TRUSTED_DISTANCE_EXCESS = 0.01
"""A queried distance more than this above its covering-sphere bound is not
used to bound the distances of nearby states [m]: Drake's cylinder-box signed
distances (FCL's GJK) now and then overestimate by centimetres, while the
covering spheres stay within millimetres of the true distance where it
matters, so such a query is the suspect one."""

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
    min_self_distance : float
        Smallest signed distance between two of the robot's own geometries
        whose collision the model allows [m] (inf when it allows none, or when
        they never came within 0.2 m).
    self_contact : bool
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
        contact"``, ``"self contact"``, or for a measured body ``"<body> left the table"``,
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
    min_self_distance: float = math.inf
    self_contact: bool = False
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
        own = self.min_self_distance
        result = {
            "min_obstacle_distance_m": None if math.isinf(distance) else distance,
            "obstacle_contact": self.obstacle_contact,
            "min_self_distance_m": None if math.isinf(own) else own,
            "self_contact": self.self_contact,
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
        <= 0 when it is not (:class:`tpdrake.drake.distances.ObstacleDistanceBound`).
    distance_at : callable
        ``distance_at(k)``: the signed distance at state ``k`` [m].
    speed_bounds : array, shape (n_dof,)
        :func:`tpdrake.drake.distances.geometry_speed_bounds`; ``inf`` entries leave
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
    return _min_path_distance(
        positions, lower_bounds, distance_at, speed_bounds, cutoff, resolution, trust_every=False
    )


def min_self_distance(
    positions: np.ndarray,
    distance_at: Callable[[int], float],
    speed_bounds: np.ndarray,
    cutoff: float = OBSTACLE_QUERY_DISTANCE,
    resolution: float = OBSTACLE_DISTANCE_RESOLUTION,
) -> tuple[float, int]:
    """Smallest distance between the robot's own links over the states of a path.

    As :func:`min_obstacle_distance`, without lower bounds of the distances
    (every state starts unbounded): each query finding ``d_k`` raises the
    bound of every state ``m`` to ``d_k - TRUSTED_DISTANCE_EXCESS - sum_j
    speed_bounds[j] |q_m,j - q_k,j|``, so a path that stays well clear of
    itself costs few queries. The slack covers SceneGraph's overestimates
    (with no covering-sphere bound to catch them: two coaxial cylinders 0.1 m
    apart measure 0.128 m), and widens the result's resolution by as much:
    it is within ``TRUSTED_DISTANCE_EXCESS + resolution`` of the smallest
    distance, and exact when that is a contact (every state that can touch is
    queried). Two points on different links approach each other at most at
    the sum of their speeds: pass twice the bound of one point's speed
    (:func:`tpdrake.drake.distances.geometry_speed_bounds`).

    Returns
    -------
    distance : float
        Smallest distance found, or ``inf`` if it is above ``cutoff`` [m].
    queries : int
        Number of calls of ``distance_at``.
    """
    unbounded = np.full(positions.shape[0], -math.inf)
    return _min_path_distance(
        positions, unbounded, distance_at, speed_bounds, cutoff, resolution, trust_every=True
    )


def _min_path_distance(
    positions, lower_bounds, distance_at, speed_bounds, cutoff, resolution, trust_every
) -> tuple[float, int]:
    """The search of :func:`min_obstacle_distance`; with ``trust_every`` every query
    bounds the other states, less ``TRUSTED_DISTANCE_EXCESS`` (no covering-sphere bound
    to check it against)."""
    bounds = np.array(lower_bounds, dtype=float)
    use_cones = bool(np.all(np.isfinite(speed_bounds)))
    if trust_every:
        resolution = resolution + TRUSTED_DISTANCE_EXCESS  # the bounds lie that much lower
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
        reach = distance - TRUSTED_DISTANCE_EXCESS if trust_every else distance
        trusted = trust_every or distance <= lower_bounds[k] + TRUSTED_DISTANCE_EXCESS
        if use_cones and 0.0 < reach and trusted:
            cone = reach - np.abs(positions - positions[k]) @ speed_bounds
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
    self_distance_at: Callable[[int], float] | None = None,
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
    self_distance_at : callable, optional
        Smallest distance between the robot's own links at sample ``k``
        (:func:`min_self_distance`, with twice ``speed_bounds``); None: the
        model lets none of them collide.

    Returns
    -------
    diagnostics : TrialDiagnostics
    distance_queries : int
        Signed-distance queries made (obstacle and self).
    """
    distance, queries = math.inf, 0
    if speed_bounds is None:
        speed_bounds = np.full(positions.shape[1], math.inf)
    if obstacle_distance_at is not None:
        if distance_bounds is None:
            distance_bounds = np.full(positions.shape[0], -math.inf)
        distance, queries = min_obstacle_distance(
            positions, distance_bounds, obstacle_distance_at, speed_bounds
        )
    own = math.inf
    if self_distance_at is not None:
        own, self_queries = min_self_distance(positions, self_distance_at, 2.0 * speed_bounds)
        queries += self_queries
    diagnostics = TrialDiagnostics(
        min_obstacle_distance=distance,
        obstacle_contact=bool(distance <= 0.0),
        min_self_distance=own,
        self_contact=bool(own <= 0.0),
        joint_limit_hits=joint_limit_hits(positions, lower, upper, JOINT_LIMIT_MARGIN),
        peak_joint_speed=float(np.max(np.abs(velocities))),
        max_tracking_error=float(np.max(np.abs(desired_positions - positions))),
    )
    return diagnostics, queries
