"""The robot models against the published WAM numbers, the loader, the elbow, the
scenario check against the model files, and the distance bounds of
:mod:`tpdrake.drake.distances`.

The reference values are typed in here from ``reference/wam4.md`` (Barrett
manual D1001, libbarrett wam4.conf), independently of the URDF. The distance
bounds are checked against SceneGraph's signed distances and Drake's forward
kinematics.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import Box, Capsule, Cylinder, Role, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.systems.framework import DiagramBuilder

from tpdrake.config import BoxObstacle, PlantConfig, ScenarioError, load_scenario
from tpdrake.drake.checks import check_scenario_models
from tpdrake.drake.distances import (
    ObstacleDistanceBound,
    covering_spheres,
    geometry_speed_bounds,
    obstacle_distance,
    obstacle_geometry_ids,
)
from tpdrake.drake.robots import (
    ELBOW_JOINT,
    MODELS_DIR,
    add_obstacles,
    add_robot,
    elbow_frame,
    tip_frame,
)

# Standard (Spong) DH rows (alpha, a, d) of joints 1-4 and the tool; theta_i = q_i.
WAM_DH = [
    (-np.pi / 2, 0.0, 0.0),
    (np.pi / 2, 0.0, 0.0),
    (-np.pi / 2, 0.045, 0.55),
    (np.pi / 2, -0.045, 0.0),
    (0.0, 0.0, 0.35),
]
WAM_SHOULDER_HEIGHT = 0.346
WAM_LOWER = np.array([-2.6, -2.0, -2.8, -0.9])
WAM_UPPER = np.array([2.6, 2.0, 2.8, 3.1])
WAM_EFFORT = np.array([25.0, 20.0, 15.0, 15.0])
WAM_MASS = np.array([10.7677, 3.8749, 1.8023, 1.0651])
# Centre of mass of link i in DH frame i [mm].
WAM_COM_DH_MM = np.array(
    [
        [-4.43, 121.89, -0.66],
        [-2.37, 31.06, 15.42],
        [-38.26, 207.51, 0.03],
        [10.95, -0.03, 140.54],
    ]
)


def dh_transform(theta: float, alpha: float, a: float, d: float) -> np.ndarray:
    """Standard DH: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha), (4, 4)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def wam_dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """World poses (4, 4) of DH frames 0..4 and the tool frame at q (4,)."""
    X = np.eye(4)
    X[2, 3] = WAM_SHOULDER_HEIGHT
    frames = [X]
    for theta, (alpha, a, d) in zip([*q, 0.0], WAM_DH, strict=True):
        X = X @ dh_transform(theta, alpha, a, d)
        frames.append(X)
    return frames


def build_plant(config: PlantConfig, time_step: float = 0.001):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
    robot = add_robot(plant, config)
    add_obstacles(plant, config)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, robot


WAM = PlantConfig(
    model="package://tpdrake/wam4.urdf",
    tip_frame="wam_tool",
    kp=[1.0] * 4,
    kd=[1.0] * 4,
)
POINT = PlantConfig(model="package://tpdrake/point3.urdf", tip_frame="point_tool")


@pytest.fixture(scope="module")
def wam():
    return build_plant(WAM)


@pytest.mark.parametrize("time_step", [0.001, 0.0])
def test_wam_loads_discrete_and_continuous(time_step):
    _, plant, _, _ = build_plant(WAM, time_step)
    assert plant.num_positions() == 4
    assert plant.num_actuators() == 4
    assert plant.time_step() == time_step
    welded = {body.name() for body in plant.GetBodiesWeldedTo(plant.world_body())}
    assert welded == {"world", "wam_base"}


def test_wam_tool_at_zero_posture(wam):
    _, plant, _, _ = wam
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(4))
    p_WT = tip_frame(plant, WAM).CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(p_WT, [0.0, 0.0, 1.246], atol=1e-12)


def test_wam_tool_matches_dh_product(wam):
    _, plant, _, _ = wam
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(1)
    tool = tip_frame(plant, WAM)
    for _ in range(20):
        q = rng.uniform(WAM_LOWER, WAM_UPPER)
        plant.SetPositions(context, q)
        X_WT = tool.CalcPoseInWorld(context)
        X_dh = wam_dh_frames(q)[-1]
        np.testing.assert_allclose(X_WT.translation(), X_dh[:3, 3], atol=1e-9)
        np.testing.assert_allclose(X_WT.rotation().matrix(), X_dh[:3, :3], atol=1e-9)


def test_wam_masses(wam):
    _, plant, _, robot = wam
    context = plant.CreateDefaultContext()
    masses = [plant.GetBodyByName(f"wam_link_{i}").default_mass() for i in range(1, 5)]
    np.testing.assert_allclose(masses, WAM_MASS, rtol=0, atol=1e-12)
    assert plant.CalcTotalMass(context, [robot]) == pytest.approx(WAM_MASS.sum(), abs=1e-9)


def test_wam_joint_limits(wam):
    _, plant, _, _ = wam
    joints = [plant.GetJointByName(f"wam_joint_{i}") for i in range(1, 5)]
    np.testing.assert_array_equal([j.position_lower_limits()[0] for j in joints], WAM_LOWER)
    np.testing.assert_array_equal([j.position_upper_limits()[0] for j in joints], WAM_UPPER)
    for joint, effort in zip(joints, WAM_EFFORT, strict=True):
        actuators = [
            plant.get_joint_actuator(a)
            for a in plant.GetJointActuatorIndices()
            if plant.get_joint_actuator(a).joint().index() == joint.index()
        ]
        assert len(actuators) == 1
        assert actuators[0].effort_limit() == effort
        assert joint.velocity_upper_limits()[0] > 0


def test_wam_link_coms_at_zero_posture(wam):
    _, plant, _, _ = wam
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(4))
    frames = wam_dh_frames(np.zeros(4))
    for i in range(1, 5):
        body = plant.GetBodyByName(f"wam_link_{i}")
        p_BoBcm_B = body.CalcCenterOfMassInBodyFrame(context)
        p_WBcm = body.EvalPoseInWorld(context) @ p_BoBcm_B
        p_WBcm_dh = frames[i][:3, :3] @ (WAM_COM_DH_MM[i - 1] / 1000.0) + frames[i][:3, 3]
        np.testing.assert_allclose(p_WBcm, p_WBcm_dh, atol=1e-12)


def test_wam_link_axes_are_dh_axes(wam):
    """Each link frame has the axes of its DH frame (origins differ by a_i x_i)."""
    _, plant, _, _ = wam
    context = plant.CreateDefaultContext()
    q = np.array([0.3, -0.7, 1.1, 1.9])
    plant.SetPositions(context, q)
    frames = wam_dh_frames(q)
    for i in range(1, 5):
        X_WL = plant.GetBodyByName(f"wam_link_{i}").EvalPoseInWorld(context)
        _, a, _ = WAM_DH[i - 1]
        np.testing.assert_allclose(X_WL.rotation().matrix(), frames[i][:3, :3], atol=1e-12)
        p_dh = X_WL.translation() + a * X_WL.rotation().matrix()[:, 0]
        np.testing.assert_allclose(p_dh, frames[i][:3, 3], atol=1e-12)


def test_wam_has_no_self_contact_at_rest(wam):
    diagram, plant, scene_graph, _ = wam
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for q in ([0.0, 0.0, 0.0, 0.0], [0.0, -2.0, 0.0, 3.1], [1.0, 1.5, -2.0, 3.0]):
        plant.SetPositions(plant_context, q)
        query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
        assert query.ComputePointPairPenetration() == []


def test_point3_tip_is_q():
    _, plant, _, _ = build_plant(POINT)
    assert plant.num_actuators() == 3
    assert [
        plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices()
    ] == [
        "point_x",
        "point_y",
        "point_z",
    ]
    context = plant.CreateDefaultContext()
    tool = tip_frame(plant, POINT)
    rng = np.random.default_rng(2)
    for q in rng.uniform(-2.0, 2.0, size=(5, 3)):
        plant.SetPositions(context, q)
        np.testing.assert_allclose(tool.CalcPoseInWorld(context).translation(), q, atol=1e-15)
    assert plant.GetBodyByName("point_body").default_mass() == 1.0


def test_elbow_frame_is_at_the_dh_elbow(wam):
    """The elbow's frame (joint ELBOW_JOINT + 1 = 4) has its origin at DH frame 3, on the
    joint-4 axis, at every posture."""
    _, plant, _, robot = wam
    assert ELBOW_JOINT == 3
    elbow = elbow_frame(plant, robot)
    context = plant.CreateDefaultContext()
    for q in np.random.default_rng(4).uniform(WAM_LOWER, WAM_UPPER, size=(10, 4)):
        plant.SetPositions(context, q)
        p_WE = elbow.CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p_WE, wam_dh_frames(q)[3][:3, 3], atol=1e-9)


def test_a_robot_without_an_elbow_is_refused_by_an_elbow_rule():
    _, plant, _, robot = build_plant(POINT)
    with pytest.raises(ScenarioError, match=r"needs an arm with an elbow \(joint 4\); 'point3'"):
        elbow_frame(plant, robot)
    reaching = load_scenario("reaching")
    demos = reaching.demonstrations
    planned = reaching.replace(
        demonstrations=dataclasses.replace(
            demos,
            generator="planner",
            planner=dataclasses.replace(demos.planner, elbow_side_margin=0.05),
        )
    )
    with pytest.raises(
        ScenarioError,
        match=r"^mine\.yaml: demonstrations\.planner\.elbow_side_margin > 0: .*has 3 one-DOF",
    ):
        check_scenario_models(planned, source="mine.yaml")
    elbow_reach = reaching.replace(
        reachability=dataclasses.replace(reaching.reachability, elbow_side_margin=0.05)
    )
    with pytest.raises(ScenarioError, match=r"reachability\.elbow_side_margin > 0"):
        check_scenario_models(elbow_reach, source="mine.yaml")
    assert check_scenario_models(reaching).n_dof == 3  # the reaching teacher needs no elbow
    no_rule = reaching.replace(demonstrations=dataclasses.replace(demos, generator="planner"))
    assert check_scenario_models(no_rule).n_dof == 3  # nor the planner without its elbow rule


def test_robot_from_filesystem_path():
    config = PlantConfig(model=str(MODELS_DIR / "point3.urdf"), tip_frame="point_tool")
    _, plant, _, _ = build_plant(config)
    assert plant.num_positions() == 3


def test_missing_model_file_is_a_clear_error(tmp_path):
    config = PlantConfig(model=str(tmp_path / "nope.urdf"))
    with pytest.raises(ScenarioError, match=r"plant\.model '.*nope\.urdf' is not a file"):
        build_plant(config)


def test_obstacles_are_collision_and_visual_boxes():
    boxes = [
        BoxObstacle(center=[0.45, 0.0, 0.45], size=[0.2, 0.1, 0.9]),
        BoxObstacle(center=[-0.5, 0.3, 0.1], size=[0.05, 0.3, 0.2]),
    ]
    config = PlantConfig(
        model=WAM.model, tip_frame=WAM.tip_frame, kp=WAM.kp, kd=WAM.kd, obstacles=boxes
    )
    diagram, plant, scene_graph, _ = build_plant(config)
    inspector = scene_graph.model_inspector()
    world_frame = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    for role in (Role.kProximity, Role.kIllustration):
        ids = inspector.GetGeometries(world_frame, role)
        by_name = {inspector.GetName(g).split("::")[-1]: g for g in ids}
        assert sorted(by_name) == ["obstacle_0", "obstacle_1"]
        for i, box in enumerate(boxes):
            geometry = by_name[f"obstacle_{i}"]
            shape = inspector.GetShape(geometry)
            assert isinstance(shape, Box)
            np.testing.assert_array_equal(shape.size(), box.size)
            np.testing.assert_array_equal(
                inspector.GetPoseInFrame(geometry).translation(), box.center
            )
    # The arm at q = 0 stands clear of the first box; leaning forward it hits it.
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    sg_context = scene_graph.GetMyContextFromRoot(context)
    assert scene_graph.get_query_output_port().Eval(sg_context).ComputePointPairPenetration() == []
    plant.SetPositions(plant_context, [0.0, 1.2, 0.0, 0.0])
    pairs = scene_graph.get_query_output_port().Eval(sg_context).ComputePointPairPenetration()
    assert len(pairs) > 0


# --- Lower bounds of the obstacle distance (tpdrake.drake.distances.ObstacleDistanceBound) --------


def shape_points(shape, rng: np.random.Generator, count: int = 400) -> np.ndarray:
    """Points (count, 3) in and on a cylinder, capsule or sphere, in its frame."""
    if isinstance(shape, Sphere):
        directions = rng.normal(size=(count, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return shape.radius() * directions
    radius, length = shape.radius(), shape.length()
    angles = rng.uniform(0.0, 2 * np.pi, count)
    radii = radius * np.sqrt(rng.uniform(0.0, 1.0, count))
    radii[: count // 2] = radius  # half on the mantle and the rims
    z = rng.uniform(-0.5 * length, 0.5 * length, count)
    z[: count // 8] = 0.5 * length  # a rim
    points = np.stack([radii * np.cos(angles), radii * np.sin(angles), z], axis=1)
    if isinstance(shape, Capsule):  # and the end caps
        caps = rng.normal(size=(count // 4, 3))
        caps *= radius / np.linalg.norm(caps, axis=1, keepdims=True)
        caps[:, 2] = np.abs(caps[:, 2]) + 0.5 * length
        points = np.vstack([points, caps])
    return points


@pytest.mark.parametrize(
    "shape", [Cylinder(0.045, 0.3), Cylinder(0.09, 0.05), Capsule(0.03, 0.2), Sphere(0.04)]
)
def test_covering_spheres_hold_the_shape_and_stay_close(shape):
    tolerance = 1e-3
    centers, radius, slab = covering_spheres(shape, tolerance)
    points = shape_points(shape, np.random.default_rng(3))
    nearest = np.min(np.linalg.norm(points[:, None, :] - centers[None], axis=2), axis=1)
    assert np.all(nearest <= radius + 1e-12)  # every point is covered
    assert radius == pytest.approx(
        shape.radius() + (0.0 if isinstance(shape, Sphere) else tolerance)
    )
    if slab is not None:
        assert np.all(np.abs(points[:, 2]) <= slab + 1e-12)
    assert np.all(np.isfinite(centers))


def wam_with_obstacles(obstacles, extra_obstacle=None):
    """The WAM in a diagram with SceneGraph, the given boxes and one more shape
    (a (name, shape, X_WG) welded to the world), and its bound."""
    config = PlantConfig(
        model=WAM.model, tip_frame=WAM.tip_frame, kp=WAM.kp, kd=WAM.kd, obstacles=obstacles
    )
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.002)
    robot = add_robot(plant, config)
    add_obstacles(plant, config)
    if extra_obstacle is not None:
        name, shape, X_WG = extra_obstacle
        plant.RegisterCollisionGeometry(plant.world_body(), X_WG, shape, name, CoulombFriction())
    plant.Finalize()
    diagram = builder.Build()
    inspector = scene_graph.model_inspector()
    obstacle_ids = obstacle_geometry_ids(plant, inspector)
    bound = ObstacleDistanceBound(plant, inspector, robot, obstacle_ids)
    return diagram, plant, robot, obstacle_ids, bound


PILLAR = BoxObstacle(center=[0.5, 0.0, 0.45], size=[0.2, 0.1, 0.9])


def test_forward_kinematics_in_numpy_is_drakes():
    _, plant, _, _, bound = wam_with_obstacles([PILLAR])
    rng = np.random.default_rng(5)
    positions = rng.uniform(WAM_LOWER, WAM_UPPER, (50, 4))
    poses = bound.body_poses(positions)
    assert len(poses) == 4  # the links that carry collision geometry (the base is welded)
    context = plant.CreateDefaultContext()
    for k, q in enumerate(positions):
        plant.SetPositions(context, q)
        for body, (R_WB, p_WB) in poses.items():
            X_WB = plant.get_body(body).EvalPoseInWorld(context)
            np.testing.assert_allclose(R_WB[k], X_WB.rotation().matrix(), atol=1e-14)
            np.testing.assert_allclose(p_WB[k], X_WB.translation(), atol=1e-14)


def true_distances(diagram, plant, robot, obstacle_ids, positions) -> np.ndarray:
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    distances = []
    for q in positions:
        plant.SetPositions(plant_context, robot, q)
        distances.append(obstacle_distance(plant, plant_context, obstacle_ids))
    return np.array(distances)


@pytest.mark.parametrize("rotated", [False, True])
def test_the_bound_is_below_the_distance_and_close_to_it(rotated):
    """Random WAM postures near a pillar (upright, or turned and tilted): the bound
    never exceeds a positive distance, is <= 0 in contact, and is within a few mm."""
    if rotated:
        X_WG = RigidTransform(RollPitchYaw(0.3, -0.2, 0.7), [0.45, 0.1, 0.5])
        obstacles, extra = [], ("obstacle_turned", Box(0.2, 0.1, 0.9), X_WG)
    else:
        obstacles, extra = [PILLAR], None
    diagram, plant, robot, obstacle_ids, bound = wam_with_obstacles(obstacles, extra)
    assert bound.supported
    rng = np.random.default_rng(11)
    positions = rng.uniform(WAM_LOWER, WAM_UPPER, (300, 4))
    lower = bound(positions)
    distances = true_distances(diagram, plant, robot, obstacle_ids, positions)
    contact = distances <= 0.0
    assert 10 < np.count_nonzero(contact) < 290  # both kinds of posture are tried
    assert np.all(lower[contact] <= 0.0)
    gap = distances[~contact] - lower[~contact]
    assert np.all(gap >= -1e-12)
    assert np.median(gap) <= 1e-3 + 1e-9 and np.percentile(gap, 95) < 5e-3


def test_the_bound_gives_up_on_shapes_it_does_not_know():
    extra = ("obstacle_ball", Sphere(0.1), RigidTransform([0.5, 0.0, 0.5]))
    _, _, _, _, bound = wam_with_obstacles([PILLAR], extra)
    assert not bound.supported
    np.testing.assert_array_equal(bound(np.zeros((3, 4))), np.full(3, -np.inf))


def test_geometry_speed_bounds_bound_every_point():
    """Between nearby postures no point of a link moves farther than sum_j b_j |dq_j|."""
    diagram, plant, robot, _, _ = wam_with_obstacles([PILLAR])
    inspector = diagram.GetSubsystemByName("scene_graph").model_inspector()
    bounds = geometry_speed_bounds(plant, inspector, robot)
    assert bounds.shape == (4,) and np.all(bounds > 0.3) and np.all(np.diff(bounds) <= 0)
    rng = np.random.default_rng(2)
    context = plant.CreateDefaultContext()
    geometries = [
        (body, g)
        for body in plant.GetBodyIndices(robot)
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(body))
    ]
    points = {g: shape_points(inspector.GetShape(g), rng, 40) for _, g in geometries}
    largest_ratio = 0.0
    for _ in range(100):
        q = rng.uniform(WAM_LOWER, WAM_UPPER)
        dq = rng.normal(scale=0.05, size=4)
        moved = []
        for posture in (q, q + dq):
            plant.SetPositions(context, posture)
            world = []
            for body, g in geometries:
                X_WG = plant.get_body(body).EvalPoseInWorld(context) @ inspector.GetPoseInFrame(g)
                world.append(points[g] @ X_WG.rotation().matrix().T + X_WG.translation())
            moved.append(np.vstack(world))
        displacement = np.linalg.norm(moved[1] - moved[0], axis=1).max()
        largest_ratio = max(largest_ratio, displacement / (np.abs(dq) @ bounds))
    assert 0.3 < largest_ratio <= 1.0


def test_point_robot_speed_bounds_are_one():
    config = PlantConfig(model=POINT.model, tip_frame=POINT.tip_frame, obstacles=[PILLAR])
    _, plant, scene_graph, robot = build_plant(config)
    np.testing.assert_array_equal(
        geometry_speed_bounds(plant, scene_graph.model_inspector(), robot), [1.0, 1.0, 1.0]
    )
