"""Signed distances of the robot to the obstacle boxes and to itself; cheap bounds of the former.

The obstacles are the boxes :func:`tpdrake.drake.robots.add_obstacles` welds
to the world. :func:`obstacle_distance` asks SceneGraph for the exact signed
distance at one configuration (:func:`self_distance` the same between the
robot's own links that may collide, :func:`self_collision_pairs`);
:class:`ObstacleDistanceBound` bounds the obstacle distance from below at many
configurations at once (covering spheres posed by forward kinematics in
numpy), and :func:`geometry_speed_bounds` bounds how fast it
can change with the joints, so a trial's diagnostics query SceneGraph only
at the states that can be near an obstacle
(:func:`tpdrake.drake.diagnostics.min_obstacle_distance`).
"""

import math
from typing import Any, NamedTuple, cast

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    Cylinder,
    Ellipsoid,
    GeometryId,
    QueryObject,
    Role,
    SceneGraphInspector,
    Shape,
    Sphere,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from tpdrake.drake.robots import OBSTACLE_PREFIX


def obstacle_geometry_ids(
    plant: MultibodyPlant, inspector: SceneGraphInspector
) -> frozenset[GeometryId]:
    """Proximity geometries of the obstacle boxes (welded to the world by
    :func:`tpdrake.drake.robots.add_obstacles`)."""
    world_frame = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    return frozenset(
        geometry_id
        for geometry_id in inspector.GetGeometries(world_frame, Role.kProximity)
        if OBSTACLE_PREFIX in inspector.GetName(geometry_id)
    )


def obstacle_distance(
    plant: MultibodyPlant,
    plant_context,
    obstacle_ids: frozenset[GeometryId],
    max_distance: float = float("inf"),
) -> float:
    """Smallest signed distance between an obstacle and any other geometry [m].

    Negative means penetration; ``inf`` when no pair is closer than
    ``max_distance`` (a bound makes the query cheaper). The query object is
    read from the plant's geometry input port, so the plant must be in a
    diagram with its SceneGraph; set the positions in ``plant_context`` first.
    """
    port = plant.get_geometry_query_input_port()
    query_object = cast(QueryObject, port.Eval(plant_context))
    distance = float("inf")
    for pair in query_object.ComputeSignedDistancePairwiseClosestPoints(max_distance):
        if (pair.id_A in obstacle_ids) != (pair.id_B in obstacle_ids):
            distance = min(distance, pair.distance)
    return distance


def self_collision_pairs(
    plant: MultibodyPlant, inspector: SceneGraphInspector, robot: ModelInstanceIndex
) -> list[tuple[GeometryId, GeometryId]]:
    """The pairs of the robot's own proximity geometries that the collision filters allow.

    Drake filters the bodies a joint connects (and geometries of one body); a
    model may filter more (``wam4.urdf`` filters its whole arm, whose
    primitives overlap at the shoulder). Empty when the robot cannot touch
    itself.
    """
    own = {
        geometry
        for body in plant.GetBodyIndices(robot)
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body))
    }
    return [(a, b) for a, b in inspector.GetCollisionCandidates() if a in own and b in own]


def self_distance(
    plant: MultibodyPlant, plant_context, pairs: list[tuple[GeometryId, GeometryId]]
) -> float:
    """Smallest signed distance over ``pairs`` of the robot's geometries [m] (inf: none).

    Set the positions in ``plant_context`` first; the plant must be in a
    diagram with its SceneGraph.
    """
    port = plant.get_geometry_query_input_port()
    query_object = cast(QueryObject, port.Eval(plant_context))
    return min(
        (query_object.ComputeSignedDistancePairClosestPoints(a, b).distance for a, b in pairs),
        default=float("inf"),
    )


COVERING_TOLERANCE = 1e-3
"""The spheres that cover a robot geometry (:class:`ObstacleDistanceBound`)
reach at most this far beyond it [m]."""


def covering_spheres(shape: Shape, tolerance: float = COVERING_TOLERANCE):
    """Equal spheres whose union holds ``shape``, in the shape's own frame, and a slab.

    A sphere is itself. A cylinder or capsule (radius ``r``, axis z) is
    covered by spheres of radius ``R = r + tolerance`` centred on its axis,
    ``2 d`` apart with ``d = sqrt(R^2 - r^2)``: every point within ``r`` of
    the axis lies within ``R`` of the nearest centre. A cylinder's outermost
    centres sit ``d`` inside its end faces, so their spheres pass through
    the rims; it also lies in the slab ``|z| <= length / 2``, which cuts off
    what the spheres add beyond its faces (a capsule in ``|z| <= length / 2 + r``).
    A box or an ellipsoid gets its bounding sphere; other shapes one sphere
    of radius ``inf``.

    Returns
    -------
    centers : array, shape (N, 3)
    radius : float
    slab : float or None
        Half thickness of a slab about the z axis holding the shape, if any.
    """
    if isinstance(shape, Sphere):
        return np.zeros((1, 3)), shape.radius(), None
    if isinstance(shape, Cylinder | Capsule):
        radius, length = shape.radius(), shape.length()
        covering = radius + tolerance
        half_spacing = math.sqrt(covering**2 - radius**2)
        if isinstance(shape, Cylinder):
            extent, slab = max(0.5 * length - half_spacing, 0.0), 0.5 * length
        else:
            extent, slab = 0.5 * length, 0.5 * length + radius
        count = math.ceil(2.0 * extent / (2.0 * half_spacing)) + 1
        centers = np.zeros((count, 3))
        centers[:, 2] = np.linspace(-extent, extent, count)
        return centers, covering, slab
    if isinstance(shape, Box):
        return np.zeros((1, 3)), 0.5 * float(np.linalg.norm(shape.size())), None
    if isinstance(shape, Ellipsoid):
        return np.zeros((1, 3)), max(shape.a(), shape.b(), shape.c()), None
    return np.zeros((1, 3)), math.inf, None


def geometry_speed_bounds(
    plant: MultibodyPlant, inspector: SceneGraphInspector, robot: ModelInstanceIndex
) -> np.ndarray:
    """Bounds on how fast any robot collision geometry moves per unit joint rate.

    For every configuration within the joint limits and every point ``p`` of
    the robot's proximity geometry, ``|dp/dq_j| <= bounds[j]``, so between two
    configurations no point moves farther than ``sum_j bounds[j] |q'_j - q_j|``
    (along the straight joint-space segment), and a signed distance to a fixed
    obstacle changes by at most as much. A prismatic joint moves points at
    unit speed; a revolute joint at the point's distance from its axis, which
    is bounded here by the distance from the joint's origin: the constant
    lengths along the kinematic chain to each outboard body, the prismatic
    travels within their limits, plus the reach of the body's geometries
    (the radius of their :func:`covering_spheres`). Any other joint type,
    unbounded travel or shape gives ``inf``.

    Returns
    -------
    bounds : array, shape (n_dof,)
        In the order of the robot's positions [m/rad for revolute joints, 1
        for prismatic ones].
    """
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(robot)]
    joint_of_child = {joint.child_body().index(): joint for joint in joints}

    def extent(body) -> float:
        """Largest distance from the body's origin to a point of its collision geometry."""
        reach = 0.0
        for geometry in plant.GetCollisionGeometriesForBody(body):
            X_BG = inspector.GetPoseInFrame(geometry)
            centers, radius, _ = covering_spheres(inspector.GetShape(geometry))
            offsets = np.linalg.norm(
                centers @ X_BG.rotation().matrix().T + X_BG.translation(), axis=1
            )
            reach = max(reach, float(offsets.max()) + radius)
        return reach

    def travel(joint) -> float:
        """Largest distance between the origins of the joint's two frames."""
        kind = joint.type_name()
        if kind == "revolute":
            return 0.0
        if kind == "weld":
            return float(np.linalg.norm(joint.X_FM().translation()))
        if kind == "prismatic":
            limits = np.concatenate([joint.position_lower_limits(), joint.position_upper_limits()])
            return float(np.abs(limits).max())
        return math.inf

    def origin_distance(body, start) -> float:
        """Bound on the distance from joint ``start``'s origin to ``body``'s origin."""
        path = []
        while body.index() != start.child_body().index():
            joint = joint_of_child.get(body.index())
            if joint is None:
                return math.inf
            path.append(joint)
            body = joint.parent_body()
        distance = 0.0
        origin_on_body = start.frame_on_child().GetFixedPoseInBodyFrame().translation()
        for joint in reversed(path):  # outwards from the start joint
            to_parent_frame = joint.frame_on_parent().GetFixedPoseInBodyFrame().translation()
            distance += float(np.linalg.norm(to_parent_frame - origin_on_body)) + travel(joint)
            origin_on_body = joint.frame_on_child().GetFixedPoseInBodyFrame().translation()
        return distance + float(np.linalg.norm(origin_on_body))

    bounds = np.full(plant.num_positions(), math.inf)
    for joint in joints:
        kind = joint.type_name()
        if joint.num_positions() == 0 or kind not in ("prismatic", "revolute"):
            continue  # no degree of freedom, or unsupported: inf
        bound = 1.0
        if kind == "revolute":
            outboard = plant.GetBodiesKinematicallyAffectedBy([joint.index()])
            bound = max(
                origin_distance(plant.get_body(b), joint) + extent(plant.get_body(b))
                for b in outboard
            )
        bounds[joint.position_start()] = bound
    return plant.GetPositionsFromArray(robot, bounds)


def _skew(axis: np.ndarray) -> np.ndarray:
    """The matrix ``K`` with ``K v = axis x v``, shape (3, 3)."""
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _times(rotations: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``rotations[s] @ matrix`` for every s: (S, 3, 3) x (3, k) -> (S, 3, k), one GEMM."""
    n_samples = rotations.shape[0]
    return (np.ascontiguousarray(rotations).reshape(-1, 3) @ matrix).reshape(n_samples, 3, -1)


class _JointTerms(NamedTuple):
    """A joint's pose map ``X_PC(q) = X_PF X_FM(q) X_MC`` as constant terms.

    Revolute (Rodrigues, ``K`` the axis' cross-product matrix):
    ``R_PC = A + sin(q) B + (1 - cos(q)) C`` and
    ``p_PC = a + sin(q) b + (1 - cos(q)) c``, ``vectors = [a b c]``.
    Prismatic: ``R_PC = A``, ``p_PC = a + q d``, ``vectors = [a d]``.
    Weld: ``R_PC = A``, ``p_PC = a``, ``vectors = [a]``.
    """

    parent: Any  # BodyIndex
    kind: str
    position: int  # index of q, or -1
    rotations: tuple[np.ndarray, ...]  # A (, B, C), each (3, 3)
    vectors: np.ndarray  # (3, 1 to 3)


def _joint_terms(joint) -> _JointTerms:
    """The :class:`_JointTerms` of a revolute, prismatic or weld joint."""
    X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
    X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
    R_PF, p_PF = X_PF.rotation().matrix(), X_PF.translation()
    R_MC = X_CM.rotation().matrix().T
    p_MC = -R_MC @ X_CM.translation()
    kind = joint.type_name()
    parent = joint.parent_body().index()
    if kind == "revolute":
        K = _skew(np.asarray(joint.revolute_axis()))
        K2 = K @ K
        rotations = (R_PF @ R_MC, R_PF @ K @ R_MC, R_PF @ K2 @ R_MC)
        vectors = np.stack([p_PF + R_PF @ p_MC, R_PF @ K @ p_MC, R_PF @ K2 @ p_MC], axis=1)
        return _JointTerms(parent, kind, joint.position_start(), rotations, vectors)
    if kind == "prismatic":
        axis = np.asarray(joint.translation_axis())
        vectors = np.stack([p_PF + R_PF @ p_MC, R_PF @ axis], axis=1)
        return _JointTerms(parent, kind, joint.position_start(), (R_PF @ R_MC,), vectors)
    X_FM = joint.X_FM()  # weld
    R_FM, p_FM = X_FM.rotation().matrix(), X_FM.translation()
    vectors = (p_PF + R_PF @ (p_FM + R_FM @ p_MC))[:, None]
    return _JointTerms(parent, kind, -1, (R_PF @ R_FM @ R_MC,), vectors)


class ObstacleDistanceBound:
    """Lower bounds of the robot-obstacle signed distance at many configurations at once.

    Each robot collision geometry is covered by spheres
    (:func:`covering_spheres`), posed by forward kinematics in numpy over all
    configurations together, and the signed distance of every sphere to every
    obstacle box is taken in closed form. For each configuration the smallest
    of them, ``bound``, satisfies: ``bound <= d`` when the true signed
    distance ``d`` (SceneGraph's) is positive, and ``bound <= 0`` when
    ``d <= 0``. So a configuration with ``bound > 0`` is proven free of
    contact and at least ``bound`` away; the exact distance needs a query
    only where ``bound`` is small.

    Supported: revolute, prismatic and weld joints; spheres, cylinders,
    capsules, boxes and ellipsoids on the robot; box obstacles. Anything
    else makes every bound ``-inf`` (query everywhere).

    Parameters
    ----------
    plant : MultibodyPlant
        Finalised; its only degrees of freedom are the robot's.
    inspector : SceneGraphInspector
    robot : ModelInstanceIndex
    obstacle_ids : frozenset of GeometryId
        The obstacle boxes (:func:`obstacle_geometry_ids`).
    tolerance : float
        Of the sphere covering [m].
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        inspector: SceneGraphInspector,
        robot: ModelInstanceIndex,
        obstacle_ids: frozenset[GeometryId],
        tolerance: float = COVERING_TOLERANCE,
    ):
        self.supported = plant.num_positions(robot) == plant.num_positions()
        self._world = plant.world_body().index()
        # The pose map of every body's inboard joint, for the kinematic chains.
        self._joints: dict = {}
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            if joint.type_name() in ("revolute", "prismatic", "weld"):
                self._joints[joint.child_body().index()] = _joint_terms(joint)
        # Covering spheres of the robot's collision geometry, per body, in the body frame:
        # all centres (3, N), and per geometry (first column, end column, radius, slab),
        # the slab (axis (3,), centre (3,), half thickness) or None.
        self._spheres: dict = {}
        for body_index in plant.GetBodyIndices(robot):
            body = plant.get_body(body_index)
            centers: list[np.ndarray] = []
            groups: list[tuple] = []
            for geometry in plant.GetCollisionGeometriesForBody(body):
                if all(inspector.CollisionFiltered(geometry, other) for other in obstacle_ids):
                    continue  # never paired with an obstacle (e.g. a base welded to the world)
                X_BG = inspector.GetPoseInFrame(geometry)
                R_BG = X_BG.rotation().matrix()
                c_G, radius, half = covering_spheres(inspector.GetShape(geometry), tolerance)
                first = sum(len(c) for c in centers)
                centers.append(c_G @ R_BG.T + X_BG.translation())
                slab = None if half is None else (R_BG[:, 2].copy(), X_BG.translation(), half)
                groups.append((first, first + len(c_G), radius, slab))
                self.supported &= math.isfinite(radius)
            if centers:
                self._spheres[body_index] = (np.vstack(centers).T.copy(), groups)
                self.supported &= self._chain_supported(body_index)
        # Obstacle boxes: pose in the world and half sizes.
        self._boxes = []
        for geometry in obstacle_ids:
            shape = inspector.GetShape(geometry)
            if not isinstance(shape, Box) or inspector.GetFrameId(geometry) != (
                plant.GetBodyFrameIdOrThrow(self._world)
            ):
                self.supported = False
                continue
            X_WO = inspector.GetPoseInFrame(geometry)
            R_OW = X_WO.rotation().matrix().T
            aligned = bool(np.array_equal(R_OW, np.eye(3)))
            half_size = 0.5 * np.asarray(shape.size())
            self._boxes.append((None if aligned else R_OW, X_WO.translation(), half_size))

    def _chain_supported(self, body_index) -> bool:
        while body_index != self._world:
            joint = self._joints.get(body_index)
            if joint is None:
                return False
            body_index = joint.parent
        return True

    def body_poses(self, positions: np.ndarray) -> dict:
        """World poses of the bodies that carry collision geometry, at every configuration.

        ``X_WC = X_WP X_PC(q)`` down each chain from the world, every product one
        matrix multiplication over all configurations (:class:`_JointTerms`).

        Parameters
        ----------
        positions : array, shape (S, n_dof)

        Returns
        -------
        poses : dict of BodyIndex to (R_WB (S, 3, 3), p_WB (S, 3))
        """
        n_samples = positions.shape[0]
        cache: dict = {self._world: None}  # None: the identity

        def pose(body_index):
            if body_index in cache:
                return cache[body_index]
            joint = self._joints[body_index]
            parent = pose(joint.parent)
            if parent is None:  # X_WP = I
                rotations = [np.broadcast_to(r, (n_samples, 3, 3)) for r in joint.rotations]
                vectors = np.broadcast_to(joint.vectors, (n_samples, *joint.vectors.shape))
            else:
                R_WP, p_WP = parent
                rotations = [_times(R_WP, r) for r in joint.rotations]
                vectors = _times(R_WP, joint.vectors)
            if joint.kind == "revolute":
                angle = positions[:, joint.position]
                sine, versine = np.sin(angle), 1.0 - np.cos(angle)
                R = rotations[0] + sine[:, None, None] * rotations[1]
                R += versine[:, None, None] * rotations[2]
                p = vectors[:, :, 0] + sine[:, None] * vectors[:, :, 1]
                p += versine[:, None] * vectors[:, :, 2]
            elif joint.kind == "prismatic":
                R = rotations[0]
                p = vectors[:, :, 0] + positions[:, joint.position, None] * vectors[:, :, 1]
            else:
                R, p = rotations[0], vectors[:, :, 0]
            if parent is not None:
                p = p + p_WP
            cache[body_index] = (R, p)
            return cache[body_index]

        poses = {}
        identity = np.broadcast_to(np.eye(3), (n_samples, 3, 3))
        for body in self._spheres:
            found = pose(body)
            poses[body] = (identity, np.zeros((n_samples, 3))) if found is None else found
        return poses

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """Lower bounds (S,) of the signed distance at ``positions`` (S, n_dof) [m]."""
        positions = np.asarray(positions, dtype=float)
        n_samples = positions.shape[0]
        if not self.supported:
            return np.full(n_samples, -math.inf)
        bounds = np.full(n_samples, math.inf)
        for body, (R_WB, p_WB) in self.body_poses(positions).items():
            centers_B, groups = self._spheres[body]
            centers_W = _times(R_WB, centers_B)  # (S, 3, N), then + p_WB
            for box in self._boxes:
                R_OW, p_WO, half_size = box
                # The centres in the box's frame O, then their distances to the box (0
                # inside); per geometry the nearest sphere minus its radius is exact
                # outside the box and <= 0 for a centre inside.
                gaps = centers_W + (p_WB - p_WO)[:, :, None]
                if R_OW is not None:
                    gaps = np.einsum("ij,sjn->sin", R_OW, gaps)
                np.abs(gaps, out=gaps)
                gaps -= half_size[None, :, None]
                np.maximum(gaps, 0.0, out=gaps)
                squares = np.einsum("sin,sin->sn", gaps, gaps)
                for first, end, radius, slab in groups:
                    nearest = np.sqrt(squares[:, first:end].min(axis=1)) - radius
                    if slab is not None:  # the shape is also within the slab: take the larger
                        np.maximum(nearest, self._slab_gap(R_WB, p_WB, slab, box), out=nearest)
                    np.minimum(bounds, nearest, out=bounds)
        return bounds

    @staticmethod
    def _slab_gap(R_WB: np.ndarray, p_WB: np.ndarray, slab: tuple, box: tuple) -> np.ndarray:
        """Distance (S,) between a slab fixed in a body and a box, 0 where they overlap.

        The box's extent along the slab's axis ``a`` is its centre's offset
        ``+-`` its support ``sum_i |a_i| h_i`` (in the box's frame).
        """
        axis_B, center_B, half_thickness = slab
        R_OW, p_WO, half_size = box
        axis_W = _times(R_WB, axis_B[:, None])[:, :, 0]
        center_W = _times(R_WB, center_B[:, None])[:, :, 0] + p_WB
        offset = np.einsum("si,si->s", p_WO - center_W, axis_W)
        axis_O = axis_W if R_OW is None else axis_W @ R_OW.T
        support = np.abs(axis_O) @ half_size
        return np.maximum(np.abs(offset) - support - half_thickness, 0.0)
