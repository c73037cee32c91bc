"""The robot of a scenario in a MultibodyPlant: its model, its fixed world, frames and limits.

The robots live in ``models/`` (``wam4.urdf``, ``point3.urdf``), which is the
ROS-style package ``tpdrake`` (``models/package.xml``), so a scenario names
them ``package://tpdrake/wam4.urdf``; an installed wheel carries the folder
inside the package (:mod:`tpdrake.resources` finds it). A user's robot names
its own packages (``package://my_arm/meshes/...``): the scenario maps them to
folders (``plant.package_paths``), or they are found on ``ROS_PACKAGE_PATH``
(:func:`configure_package_map`). Typical use, before ``Finalize()``::

    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=config.time_step)
    robot = add_robot(plant, config)
    add_obstacles(plant, config)
    plant.Finalize()
    X_WT = tip_frame(plant, config).CalcPoseInWorld(plant_context)

The robot's base is welded to the world at ``plant.base_position`` and
``plant.base_rpy`` (the origin by default). Besides building, this module
reads what the model file says about the robot: its tip and elbow frames and
its joint limits (:class:`JointLimits`, with the ``drake:acceleration``
limits that :func:`acceleration_limits` falls back on).
Distances to the obstacles live in :mod:`tpdrake.drake.distances`, the check
of a whole scenario against its model files in :mod:`tpdrake.drake.checks`.

Everything here works for a discrete (``time_step > 0``) and a continuous
plant alike; PD-controlled actuators, however, need a discrete one.
"""

import functools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from tpdrake.config import PlantConfig, ScenarioError
from tpdrake.config.schema import MODELS_PACKAGE
from tpdrake.resources import models_dir

MODELS_DIR = models_dir()
"""Folder of the robot models, registered as the package ``tpdrake``: the
checkout's ``models/``, or its copy inside an installed wheel."""

PACKAGE_NAME = MODELS_PACKAGE

OBSTACLE_RGBA = (0.55, 0.55, 0.6, 0.9)
"""Colour of the obstacle boxes, RGBA in [0, 1] (grey, slightly transparent)."""

OBSTACLE_PREFIX = "obstacle_"
"""Name prefix of the obstacle geometries (``obstacle_0``, ...), by which they are found."""

OBSTACLE_FRICTION = CoulombFriction(static_friction=0.5, dynamic_friction=0.5)


def add_tpdrake_package(package_map: PackageMap) -> None:
    """Register ``models/`` as package ``tpdrake`` (no-op if already there)."""
    _put_package(package_map, PACKAGE_NAME, MODELS_DIR)


def _put_package(package_map: PackageMap, name: str, folder: Path) -> None:
    """Map ``name`` to ``folder``, replacing what the map held for it (a download, another path)."""
    if package_map.Contains(name):
        if Path(package_map.GetPath(name)).resolve() == folder.resolve():
            return
        package_map.Remove(name)
    package_map.Add(name, str(folder))


@functools.cache
def _ros_packages(ros_package_path: str) -> tuple[tuple[str, str], ...]:
    """(name, folder) of every package under the folders of ``ROS_PACKAGE_PATH``.

    Cached per value of the variable (Drake's crawl reads the variable
    itself, so the argument is the cache key): a ROS installation holds
    hundreds of packages, and every plant a trial builds parses the robot again.
    """
    if not ros_package_path:
        return ()
    found = PackageMap.MakeEmpty()
    found.PopulateFromRosPackagePath()
    return tuple((name, found.GetPath(name)) for name in sorted(found.GetPackageNames()))


def configure_package_map(package_map: PackageMap, plant_config: PlantConfig) -> None:
    """Register the packages a scenario's model files may name in ``package://`` URLs.

    In increasing precedence: Drake's own (``drake``, and ``drake_models``,
    which Drake downloads on first use), the packages on ``ROS_PACKAGE_PATH``,
    the scenario's ``plant.package_paths`` and ``tpdrake`` (``models/``). A
    local folder replaces Drake's download of the same package.

    Raises
    ------
    ScenarioError
        A ``plant.package_paths`` folder that does not exist.
    """
    for name, found in _ros_packages(os.environ.get("ROS_PACKAGE_PATH", "")):
        _put_package(package_map, name, Path(found))
    for name, text in plant_config.package_paths.items():
        folder = Path(text).expanduser()
        if not folder.is_dir():
            raise ScenarioError(
                f"plant.package_paths.{name} {text!r} is not a folder; give the folder of "
                f"package {name!r} (a relative one is read from the scenario file's folder)"
            )
        _put_package(package_map, name, folder.resolve())
    add_tpdrake_package(package_map)


_UNKNOWN_PACKAGE = (
    (re.compile(r"refers to unknown package '([^']+)'"), "which is not known here"),
    (re.compile(r"when downloading '([^']+)'"), "which Drake could not download"),
)
"""Drake's parser errors that mean a package:// URL names a package it does not
have, and what to say of it."""


def parse_models(plant: MultibodyPlant, plant_config: PlantConfig, model: str, field_name: str):
    """Parse one model file (a ``package://`` URL or a path) into ``plant``.

    The parser knows the packages of :func:`configure_package_map`. Returns
    the model instances the file defines.

    Raises
    ------
    ScenarioError
        A missing file, a ``package://`` URL of a package not mapped to a
        folder (naming the package and ``plant.package_paths``), or a file
        Drake cannot read; the message names ``field_name``.
    """
    parser = Parser(plant)
    configure_package_map(parser.package_map(), plant_config)
    if "://" not in model and not Path(model).is_file():
        raise ScenarioError(
            f"{field_name} {model!r} is not a file or a package:// URL: give the path of a "
            "URDF or SDFormat file, or package://tpdrake/<file> for a model in models/"
        )
    try:
        if "://" in model:
            return parser.AddModelsFromUrl(model)
        return parser.AddModels(str(Path(model)))
    except RuntimeError as error:  # Drake's parser: a missing package file, malformed XML, ...
        for pattern, why in _UNKNOWN_PACKAGE:
            match = pattern.search(str(error))
            if match:
                name = match[1]
                raise ScenarioError(
                    f"{field_name} {model!r} names package {name!r}, {why}: map it to its "
                    f"folder with plant.package_paths (e.g. --set "
                    f"'plant.package_paths={{{name}: /path/to/{name}}}') or put it on "
                    "ROS_PACKAGE_PATH"
                ) from None
        raise ScenarioError(f"{field_name} {model!r} cannot be read: {first_line(error)}") from None


def base_pose(plant_config: PlantConfig) -> RigidTransform:
    """X_WB, where the robot's base is welded (``plant.base_rpy`` [rad], ``base_position`` [m])."""
    return RigidTransform(
        RollPitchYaw(np.asarray(plant_config.base_rpy, dtype=float)),
        np.asarray(plant_config.base_position, dtype=float),
    )


def add_robot(plant: MultibodyPlant, plant_config: PlantConfig) -> ModelInstanceIndex:
    """Parse ``plant_config.model`` into ``plant`` and weld its base to the world.

    ``plant_config.model`` is a ``package://`` URL (package ``tpdrake`` is
    ``models/``; others as :func:`configure_package_map` finds them) or a
    filesystem path to a URDF/SDFormat file. The model's root body (the one
    no joint of the model moves) is welded to the world at :func:`base_pose`
    (the origin by default). Call before ``plant.Finalize()``.

    Returns
    -------
    ModelInstanceIndex
        The robot's model instance.
    """
    model = plant_config.model
    instances = parse_models(plant, plant_config, model, "plant.model")
    if len(instances) != 1:
        raise ScenarioError(
            f"plant.model {model!r} defines {len(instances)} models; give a file with exactly one"
        )
    (robot,) = instances
    base = plant.get_body(_root_body_index(plant, robot))
    plant.WeldFrames(plant.world_frame(), base.body_frame(), base_pose(plant_config))
    return robot


def _root_body_index(plant: MultibodyPlant, robot: ModelInstanceIndex):
    """The one body of ``robot`` that is no joint's child (its base link)."""
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(robot)}
    roots = [b for b in plant.GetBodyIndices(robot) if b not in children]
    if len(roots) != 1:
        names = [plant.get_body(b).name() for b in roots]
        raise ScenarioError(
            f"plant.model {plant.GetModelInstanceName(robot)!r} has {len(roots)} root bodies "
            f"{names}; give a robot with one base link"
        )
    return roots[0]


def first_line(error: BaseException) -> str:
    """The first non-empty line of an exception's message (Drake's can run to pages)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def add_obstacles(plant: MultibodyPlant, plant_config: PlantConfig) -> list[str]:
    """Weld each box of ``plant_config.obstacles`` to the world.

    Box ``i`` is registered as collision geometry (proximity role, Coulomb
    friction 0.5) and as visual geometry (grey), both named ``obstacle_i``,
    centred at ``center`` with edge lengths ``size``, axis-aligned. The plant
    must be registered with a SceneGraph. Call before ``plant.Finalize()``.

    Returns
    -------
    list of str
        The geometry names, ``["obstacle_0", ...]``.
    """
    if not plant.geometry_source_is_registered():
        raise ValueError("add_obstacles needs a plant registered with a SceneGraph")
    names = []
    for i, box in enumerate(plant_config.obstacles):
        name = f"{OBSTACLE_PREFIX}{i}"
        X_WB = RigidTransform(np.array(box.center, dtype=float))
        shape = Box(*map(float, box.size))
        world = plant.world_body()
        plant.RegisterCollisionGeometry(world, X_WB, shape, name, OBSTACLE_FRICTION)
        plant.RegisterVisualGeometry(world, X_WB, shape, name, np.array(OBSTACLE_RGBA))
        names.append(name)
    return names


def tip_frame(
    plant: MultibodyPlant,
    plant_config: PlantConfig,
    robot: ModelInstanceIndex | None = None,
) -> Frame:
    """The frame whose origin is the measured tip (``plant_config.tip_frame``).

    ``robot`` restricts the look-up to one model instance (needed only when
    several instances carry a frame of that name).
    """
    if robot is None:
        return plant.GetFrameByName(plant_config.tip_frame)
    return plant.GetFrameByName(plant_config.tip_frame, robot)


ELBOW_JOINT = 3
"""Zero-based index, among the robot's one-DOF joints, of the elbow (WAM joint 4)."""


def elbow_frame(plant: MultibodyPlant, robot: ModelInstanceIndex) -> Frame:
    """The child frame of the elbow joint (:data:`ELBOW_JOINT`); its origin is the elbow.

    Raises
    ------
    ScenarioError
        The robot has no joint :data:`ELBOW_JOINT` (too few one-DOF joints).
    """
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(robot)]
    one_dof = [joint for joint in joints if joint.num_positions() == 1]
    if len(one_dof) <= ELBOW_JOINT:
        raise ScenarioError(
            f"the WAM planner needs an arm with an elbow (joint {ELBOW_JOINT + 1}); "
            f"{plant.GetModelInstanceName(robot)!r} has {len(one_dof)} one-DOF joints"
        )
    return one_dof[ELBOW_JOINT].frame_on_child()


# The robot's joint limits, as its model file gives them.

JOINT_UNITS = {
    # kind: (position, velocity, acceleration, effort)
    "revolute": ("rad", "rad/s", "rad/s^2", "N·m"),
    "prismatic": ("m", "m/s", "m/s^2", "N"),
}
"""Units of a joint's position, velocity, acceleration and effort, by joint type."""


@dataclass(frozen=True, eq=False)
class JointLimits:
    """The limits a robot's model file (URDF ``<limit>``) gives its joints.

    Every array is in the order of the robot's positions (= its velocities:
    one-DOF joints only).

    Attributes
    ----------
    names : tuple of str, length n_dof
        Joint names.
    kinds : tuple of str, length n_dof
        ``"revolute"`` or ``"prismatic"``.
    position_lower, position_upper : array, shape (n_dof,)
        Position limits [rad or m] (``-inf`` / ``inf`` when the file gives none).
    velocity : array, shape (n_dof,)
        Largest speed [rad/s or m/s]: the smaller magnitude of Drake's lower and
        upper velocity limits (``inf`` when none).
    effort : array, shape (n_dof,)
        Actuator effort limit [N·m or N] (``inf`` for a joint without an actuator).
    acceleration : array, shape (n_dof,)
        Largest acceleration [rad/s^2 or m/s^2]: the smaller magnitude of
        Drake's lower and upper acceleration limits, which a URDF gives as
        ``<limit drake:acceleration="...">`` and SDFormat as
        ``<axis><limit><drake:acceleration>`` (``inf`` when the file gives
        none; empty when not read from a model).
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    acceleration: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def n_dof(self) -> int:
        """Number of joints."""
        return len(self.names)

    def unit(self, index: int, quantity: str) -> str:
        """Unit of ``quantity`` (position, velocity, acceleration, effort) of joint ``index``."""
        order = ("position", "velocity", "acceleration", "effort")
        return JOINT_UNITS[self.kinds[index]][order.index(quantity)]


def robot_plant(plant_config: PlantConfig) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """A finalised continuous plant holding only the robot, with gravity on.

    For computations on the robot alone (its limits, the inverse dynamics of a
    trajectory for the real arm, which always lives in gravity whatever
    ``plant_config.gravity`` says for the simulation).

    Raises
    ------
    ScenarioError
        The model file cannot be read, or holds other than one robot.
    """
    plant = MultibodyPlant(time_step=0.0)
    robot = add_robot(plant, plant_config)
    plant.Finalize()
    return plant, robot


def read_joint_limits(plant: MultibodyPlant, robot: ModelInstanceIndex) -> JointLimits:
    """The :class:`JointLimits` of ``robot`` in a finalised ``plant``.

    Raises
    ------
    ScenarioError
        A joint with more than one degree of freedom, or of another type
        than revolute and prismatic.
    """
    # The plant-wide index of each of the robot's positions, in the robot's order.
    order = plant.GetPositionsFromArray(robot, np.arange(plant.num_positions(), dtype=float))
    joint_at: dict[int, Any] = {}
    for index in plant.GetJointIndices(robot):
        joint = plant.get_joint(index)
        if joint.num_positions() == 0:
            continue
        if joint.num_positions() != 1 or joint.type_name() not in JOINT_UNITS:
            raise ScenarioError(
                f"plant.model: joint {joint.name()!r} is a {joint.type_name()} joint; tpdrake "
                "supports revolute and prismatic joints"
            )
        joint_at[joint.position_start()] = joint
    names = tuple(joint_at[int(i)].name() for i in order)
    kinds = tuple(joint_at[int(i)].type_name() for i in order)
    lower = plant.GetPositionsFromArray(robot, plant.GetPositionLowerLimits())
    upper = plant.GetPositionsFromArray(robot, plant.GetPositionUpperLimits())
    velocity = np.minimum(
        np.abs(plant.GetVelocitiesFromArray(robot, plant.GetVelocityLowerLimits())),
        np.abs(plant.GetVelocitiesFromArray(robot, plant.GetVelocityUpperLimits())),
    )
    effort = np.full(plant.num_velocities(), np.inf)
    for actuator_index in plant.GetJointActuatorIndices(robot):
        actuator = plant.get_joint_actuator(actuator_index)
        effort[actuator.joint().velocity_start()] = actuator.effort_limit()
    effort = plant.GetVelocitiesFromArray(robot, effort)
    acceleration = np.minimum(
        np.abs(plant.GetVelocitiesFromArray(robot, plant.GetAccelerationLowerLimits())),
        np.abs(plant.GetVelocitiesFromArray(robot, plant.GetAccelerationUpperLimits())),
    )
    return JointLimits(names, kinds, lower, upper, velocity, effort, acceleration)


def joint_limits(plant_config: PlantConfig) -> JointLimits:
    """The joint limits of the scenario's robot, read from ``plant_config.model``."""
    return read_joint_limits(*robot_plant(plant_config))


def acceleration_limits(plant_config: PlantConfig, limits: JointLimits) -> np.ndarray:
    """The largest joint accelerations (n_dof,) a trajectory for the real robot may have.

    ``plant.acceleration_limits`` when the scenario gives them, else the
    model's own (``limits.acceleration``: ``drake:acceleration``).

    Raises
    ------
    ScenarioError
        The scenario gives none and the model lacks some joint's.
    """
    if plant_config.acceleration_limits:
        return np.asarray(plant_config.acceleration_limits, dtype=float)
    given = limits.acceleration if limits.acceleration.size else np.full(limits.n_dof, np.inf)
    missing = [
        name for name, value in zip(limits.names, given, strict=True) if not math.isfinite(value)
    ]
    if missing:
        raise ScenarioError(
            f"plant.acceleration_limits is empty and {plant_config.model} gives no "
            f"acceleration limit for joint(s) {', '.join(missing)}: set "
            "plant.acceleration_limits (one per joint, rad/s^2 or m/s^2) or add "
            "drake:acceleration to the joints' <limit> in the model"
        )
    return given.copy()
