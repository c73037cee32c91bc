"""Objects in the world beside the robot, and what a trial measures.

A scenario's ``plant.objects`` are models added to the plant with the robot:
a table welded to the world, a box left free to move. Its ``measurement``
says which point a trial measures: the robot's tip frame (``body: ""``, the
reaching tasks) or the origin of a named body (the push task's box), and
which of its world coordinates are the goal task parameters.

:class:`MeasuredPoint` reads that point from a plant context and, for a free
body, checks the outcome of a trial: the body never moved (never touched),
tipped over, or dropped off the table. Typical use, after
``plant.Finalize()``::

    point = MeasuredPoint(plant, scenario, robot)
    start = point.position(plant_context)           # (3,) at the trial's start
    ...                                             # simulate
    goal = point.goal(plant_context)                # (len(dims),) the measured goal
    check = point.check(start_pose, plant_context)  # BodyCheck: displacement, tilt, drop
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex, RigidBody

from tpdrake.config import MeasurementConfig, PlantConfig, Scenario, SceneObject
from tpdrake.drake.robots import parse_models, tip_frame


def add_scene_objects(plant: MultibodyPlant, plant_config: PlantConfig) -> list[ModelInstanceIndex]:
    """Add each model of ``plant_config.objects`` to ``plant`` (before ``Finalize()``).

    A ``fixed`` object's root body is welded to the world at ``position``; a
    free one gets that position (identity orientation) as its default pose,
    so every trial that restores the default context starts it there.

    Returns
    -------
    list of ModelInstanceIndex
        One model instance per object, in order.
    """
    instances = []
    for i, item in enumerate(plant_config.objects):
        instance = _parse_one(plant, plant_config, item, f"plant.objects[{i}]")
        body = root_body(plant, instance)
        X_WB = RigidTransform(np.asarray(item.position, dtype=float))
        if item.fixed:
            plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WB)
        else:
            plant.SetDefaultFloatingBaseBodyPose(body, X_WB)
        instances.append(instance)
    return instances


def _parse_one(
    plant: MultibodyPlant, plant_config: PlantConfig, item: SceneObject, where: str
) -> ModelInstanceIndex:
    instances = parse_models(plant, plant_config, item.model, f"{where}.model")
    if len(instances) != 1:
        raise ValueError(f"{where}.model {item.model} defines {len(instances)} models; give one")
    return instances[0]


def root_body(plant: MultibodyPlant, instance: ModelInstanceIndex) -> RigidBody:
    """The one body of ``instance`` that no joint of the model moves."""
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [b for b in plant.GetBodyIndices(instance) if b not in children]
    if len(roots) != 1:
        names = [plant.get_body(b).name() for b in roots]
        raise ValueError(f"model {plant.GetModelInstanceName(instance)} has root bodies {names}")
    return plant.get_body(roots[0])


@dataclass(frozen=True)
class BodyCheck:
    """How a measured free body ended a trial, and whether that is a failure.

    Attributes
    ----------
    displacement : float
        Horizontal distance between the body's start and final origin [m].
    tilt_deg : float
        Angle between the body's final z axis and the world's [deg].
    drop : float
        How much lower the body's origin ends than it started [m].
    failure : str
        "" for a valid outcome, else the reason: ``"box left the table"``,
        ``"box tipped over"`` or ``"box never touched"`` (the body's name in
        place of ``box``), checked in this order.
    """

    displacement: float
    tilt_deg: float
    drop: float
    failure: str


def check_body(
    X_WB_start: RigidTransform, X_WB_end: RigidTransform, config: MeasurementConfig, name: str
) -> BodyCheck:
    """Classify a free body's motion from its start and final poses in the world."""
    start, end = X_WB_start.translation(), X_WB_end.translation()
    displacement = float(np.linalg.norm(end[:2] - start[:2]))
    z_axis = X_WB_end.rotation().matrix()[:, 2]
    tilt = math.degrees(math.acos(float(np.clip(z_axis[2], -1.0, 1.0))))
    drop = float(start[2] - end[2])
    failure = ""
    if drop > config.max_drop:
        failure = f"{name} left the table"
    elif tilt > config.max_tilt:
        failure = f"{name} tipped over"
    elif displacement < config.min_displacement:
        failure = f"{name} never touched"
    return BodyCheck(displacement, tilt, drop, failure)


class MeasuredPoint:
    """The point a trial measures: the robot's tip frame or a named body's origin.

    Parameters
    ----------
    plant : MultibodyPlant
        Finalised plant holding the robot and the scene objects.
    scenario : Scenario
        ``measurement`` (body, dims, checks) and ``plant.tip_frame``.
    robot : ModelInstanceIndex
        The robot (its tip frame is looked up in this instance).
    """

    def __init__(self, plant: MultibodyPlant, scenario: Scenario, robot: ModelInstanceIndex):
        config = scenario.measurement
        self.config = config
        self.dims = list(config.dims)
        self.body: RigidBody | None = None
        self._frame: Frame
        if config.body:
            if not plant.HasBodyNamed(config.body):
                raise ValueError(
                    f"measurement.body {config.body!r} is no body of the plant; name a body of "
                    "one of plant.objects"
                )
            self.body = plant.GetBodyByName(config.body)
            self._frame = self.body.body_frame()
        else:
            self._frame = tip_frame(plant, scenario.plant, robot)

    @property
    def is_body(self) -> bool:
        """True when a named body (not the robot's tip) is measured."""
        return self.body is not None

    def pose(self, plant_context) -> RigidTransform:
        """Pose of the measured frame in the world."""
        return self._frame.CalcPoseInWorld(plant_context)

    def position(self, plant_context) -> np.ndarray:
        """World position (3,) of the measured point [m]."""
        return self.pose(plant_context).translation()

    def goal(self, plant_context) -> np.ndarray:
        """The measured goal coordinates (len(dims),) [m]."""
        return self.position(plant_context)[self.dims]

    def check(self, X_WB_start: RigidTransform, plant_context) -> BodyCheck | None:
        """The outcome check of a measured body (None when the tip is measured)."""
        if self.body is None:
            return None
        return check_body(X_WB_start, self.pose(plant_context), self.config, self.body.name())

    def goal_points(self, reference: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """World points (N, 3) of goals (N, len(dims)): ``reference`` (3,) with ``dims`` replaced.

        For the reaching tasks (dims 0, 1, 2) these are the goals themselves;
        for the box, the goal (x, y) at the box's start height.
        """
        goals = np.atleast_2d(np.asarray(goals, dtype=float))
        points = np.tile(np.asarray(reference, dtype=float), (goals.shape[0], 1))
        points[:, self.dims] = goals
        return points
