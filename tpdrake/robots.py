"""Robot models and the fixed world of a scenario, added to a MultibodyPlant.

The robots live in ``models/`` (``wam4.urdf``, ``point3.urdf``), which is the
ROS-style package ``tpdrake`` (``models/package.xml``), so a scenario names
them ``package://tpdrake/wam4.urdf``. Typical use, before ``Finalize()``::

    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=config.time_step)
    robot = add_robot(plant, config)
    add_obstacles(plant, config)
    plant.Finalize()
    X_WT = tip_frame(plant, config).CalcPoseInWorld(plant_context)

Everything here works for a discrete (``time_step > 0``) and a continuous
plant alike; PD-controlled actuators, however, need a discrete one.
"""

from pathlib import Path
from typing import cast

import numpy as np
from pydrake.geometry import Box, GeometryId, QueryObject, Role, SceneGraphInspector
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from tpdrake.scenario import PlantConfig

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
"""Folder of the robot models, registered as the package ``tpdrake``."""

PACKAGE_NAME = "tpdrake"

OBSTACLE_RGBA = (0.55, 0.55, 0.6, 0.9)
"""Colour of the obstacle boxes, RGBA in [0, 1] (grey, slightly transparent)."""

OBSTACLE_FRICTION = CoulombFriction(static_friction=0.5, dynamic_friction=0.5)


def add_tpdrake_package(package_map: PackageMap) -> None:
    """Register ``models/`` as package ``tpdrake`` (no-op if already there)."""
    if package_map.Contains(PACKAGE_NAME):
        if Path(package_map.GetPath(PACKAGE_NAME)).resolve() == MODELS_DIR:
            return
        package_map.Remove(PACKAGE_NAME)
    package_map.Add(PACKAGE_NAME, str(MODELS_DIR))


def add_robot(plant: MultibodyPlant, plant_config: PlantConfig) -> ModelInstanceIndex:
    """Parse ``plant_config.model`` into ``plant`` and weld its base to the world.

    ``plant_config.model`` is a ``package://`` URL (package ``tpdrake`` is
    ``models/``) or a filesystem path to a URDF/SDFormat file. The model's
    root body (the one no joint of the model moves) is welded to the world
    at the origin. Call before ``plant.Finalize()``.

    Returns
    -------
    ModelInstanceIndex
        The robot's model instance.
    """
    parser = Parser(plant)
    add_tpdrake_package(parser.package_map())
    model = plant_config.model
    if "://" in model:
        instances = parser.AddModelsFromUrl(model)
    else:
        path = Path(model)
        if not path.is_file():
            raise FileNotFoundError(f"robot model {model!r} is not a file or a package:// URL")
        instances = parser.AddModels(str(path))
    if len(instances) != 1:
        raise ValueError(f"{model} defines {len(instances)} models; tpdrake needs exactly one")
    (robot,) = instances
    base = plant.get_body(_root_body_index(plant, robot))
    plant.WeldFrames(plant.world_frame(), base.body_frame(), RigidTransform())
    return robot


def _root_body_index(plant: MultibodyPlant, robot: ModelInstanceIndex):
    """The one body of ``robot`` that is no joint's child (its base link)."""
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(robot)}
    roots = [b for b in plant.GetBodyIndices(robot) if b not in children]
    if len(roots) != 1:
        names = [plant.get_body(b).name() for b in roots]
        raise ValueError(f"robot model has {len(roots)} root bodies {names}; expected one base")
    return roots[0]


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
        name = f"obstacle_{i}"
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


def obstacle_geometry_ids(
    plant: MultibodyPlant, inspector: SceneGraphInspector
) -> frozenset[GeometryId]:
    """Proximity geometries of the obstacle boxes (welded to the world by :func:`add_obstacles`)."""
    world_frame = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    return frozenset(
        geometry_id
        for geometry_id in inspector.GetGeometries(world_frame, Role.kProximity)
        if "obstacle_" in inspector.GetName(geometry_id)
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
