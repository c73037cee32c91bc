"""The arm planner's demonstrations of the WAM, checked independently of the planner.

Distances come from the SceneGraph query object of a plant built here (pairs
with the world-anchored obstacle geometry), the tip from the plant's forward
kinematics and the elbow from the published DH parameters
(``reference/wam4.md``), not from :mod:`tpdrake.drake.postures`' helpers.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.math import BsplineBasis, KnotVectorType
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.trajectories import BsplineTrajectory

from tpdrake.config import load_scenario
from tpdrake.drake import planning, postures
from tpdrake.drake.robots import add_obstacles, add_robot, tip_frame
from tpdrake.numerics.demonstrations import minimum_jerk

SEED = 7
COUNT = 4  # two per side
DISTANCE_TOLERANCE = 1e-3  # [m] below the clearance still accepted

# DH frame 3's origin is the elbow (joint-4 axis); standard DH rows (alpha, a, d).
WAM_DH = [(-np.pi / 2, 0.0, 0.0), (np.pi / 2, 0.0, 0.0), (-np.pi / 2, 0.045, 0.55)]
WAM_SHOULDER_HEIGHT = 0.346


def dh_elbow(q: np.ndarray) -> np.ndarray:
    """World position (3,) of the WAM elbow (DH frame 3) at q (4,)."""
    X = np.eye(4)
    X[2, 3] = WAM_SHOULDER_HEIGHT
    for theta, (alpha, a, d) in zip(q[:3], WAM_DH, strict=True):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        X = X @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
    return X[:3, 3]


class Checker:
    """A plant + SceneGraph built here, for forward kinematics and distances."""

    def __init__(self, plant_config):
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
        self.robot = add_robot(self.plant, plant_config)
        add_obstacles(self.plant, plant_config)
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph_context = self.scene_graph.GetMyContextFromRoot(self.context)
        self.tip = tip_frame(self.plant, plant_config)

    def obstacle_distance(self, q) -> float:
        """Smallest signed distance between the arm and world-anchored geometry [m]."""
        self.plant.SetPositions(self.plant_context, q)
        query = self.scene_graph.get_query_output_port().Eval(self.scene_graph_context)
        inspector = query.inspector()
        world = inspector.world_frame_id()
        distances = [
            pair.distance
            for pair in query.ComputeSignedDistancePairwiseClosestPoints()
            if (inspector.GetFrameId(pair.id_A) == world)
            != (inspector.GetFrameId(pair.id_B) == world)
        ]
        assert distances, "no arm-obstacle pair found"
        return min(distances)

    def tip_position(self, q) -> np.ndarray:
        self.plant.SetPositions(self.plant_context, q)
        return self.tip.CalcPoseInWorld(self.plant_context).translation()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("wam")


@pytest.fixture(scope="module")
def demos(scenario):
    return planning.generate_planned_demonstrations(scenario, COUNT, np.random.default_rng(SEED))


@pytest.fixture(scope="module")
def checker(scenario):
    return Checker(scenario.plant)


def test_shapes_and_times(scenario, demos):
    m = scenario.demonstrations.n_samples
    assert demos.positions.shape == (COUNT, m, 4)
    assert demos.task_params.shape == (COUNT, 3)
    np.testing.assert_allclose(demos.t, scenario.demonstrations.dt * np.arange(m))
    assert demos.t[-1] == pytest.approx(scenario.duration)


def test_targets_alternate_sides_within_ranges(scenario, demos):
    config = scenario.demonstrations.planner
    x, y, z = demos.task_params.T
    np.testing.assert_array_equal(np.sign(y), [1, -1, 1, -1])
    for values, (low, high) in (
        (x, config.target_x),
        (np.abs(y), config.target_abs_y),
        (z, config.target_z),
    ):
        assert np.all((values >= low) & (values <= high))


def test_starts_at_the_start_posture(scenario, demos):
    for positions in demos.positions:
        np.testing.assert_allclose(positions[0], scenario.plant.start_posture, atol=1e-9)


def test_final_tip_at_target(scenario, demos, checker):
    tolerance = scenario.demonstrations.planner.target_tolerance
    for positions, target in zip(demos.positions, demos.task_params, strict=True):
        assert np.linalg.norm(checker.tip_position(positions[-1]) - target) <= tolerance


def test_elbow_on_target_side(scenario, demos):
    margin = scenario.demonstrations.planner.elbow_side_margin
    assert margin == 0.05  # the built-in WAM's rule
    for positions, target in zip(demos.positions, demos.task_params, strict=True):
        elbow_y = dh_elbow(positions[-1])[1]
        assert np.sign(target[1]) * elbow_y >= margin - 1e-6


def test_every_sample_keeps_the_clearance(scenario, demos, checker):
    clearance = scenario.demonstrations.planner.clearance
    for positions in demos.positions:
        distances = [checker.obstacle_distance(q) for q in positions]
        assert min(distances) >= clearance - DISTANCE_TOLERANCE


def test_within_joint_and_velocity_limits(demos, checker):
    plant = checker.plant
    assert np.all(demos.positions >= plant.GetPositionLowerLimits())
    assert np.all(demos.positions <= plant.GetPositionUpperLimits())
    speed = np.abs(np.diff(demos.positions, axis=1)) / demos.dt
    assert np.all(speed <= plant.GetVelocityUpperLimits())


def test_rest_at_both_ends_bell_shaped_speed(demos):
    velocity = np.gradient(demos.positions, demos.dt, axis=1)
    speed = np.linalg.norm(velocity, axis=2)
    assert np.all(speed[:, 0] < 1e-3) and np.all(speed[:, -1] < 1e-3)
    m = demos.n_samples
    peaks = np.argmax(speed, axis=1)
    assert np.all((peaks > m // 3) & (peaks < 2 * m // 3))


def test_straight_joint_line_would_hit_the_obstacle(demos, checker):
    """The obstacle matters: interpolating start -> goal linearly collides."""
    hits = 0
    for positions in demos.positions:
        line = positions[0] + np.linspace(0.0, 1.0, 50)[:, None] * (positions[-1] - positions[0])
        hits += min(checker.obstacle_distance(q) for q in line) < 0.0
    assert hits >= 1


def test_same_seed_same_demonstrations(scenario, demos):
    again = planning.generate_planned_demonstrations(scenario, COUNT, np.random.default_rng(SEED))
    np.testing.assert_array_equal(again.positions, demos.positions)
    np.testing.assert_array_equal(again.task_params, demos.task_params)


def test_min_obstacle_distance_matches_scene_graph(scenario, demos, checker):
    scene = postures.build_planning_scene(scenario.plant)
    samples = demos.positions[0, ::20]
    expected = [checker.obstacle_distance(q) for q in samples]
    np.testing.assert_allclose(
        postures.path_obstacle_distances(scene, samples), expected, atol=1e-9
    )
    # The same helper on the checker's discrete plant, in its own diagram.
    checker.plant.SetPositions(checker.plant_context, samples[3])
    distance = postures.min_obstacle_distance(checker.plant, checker.plant_context)
    assert distance == pytest.approx(expected[3], abs=1e-9)


def test_retime_follows_minimum_jerk_on_a_line():
    q0, q1 = np.array([0.0, 1.0, -1.0, 0.5]), np.array([1.0, 0.0, 1.0, 2.0])
    basis = BsplineBasis(4, 4, KnotVectorType.kClampedUniform, 0.0, 2.0)
    # Unevenly spaced control points on a line: the arc-length re-parameterisation
    # must undo that spacing.
    stations = [0.0, 0.1, 0.3, 1.0]
    path = BsplineTrajectory(basis, [(q0 + s * (q1 - q0)).reshape(-1, 1) for s in stations])
    t = np.linspace(0.0, 1.0, 101)
    samples = planning.retime_minimum_jerk(path, t, n_fine=20001)
    expected = q0 + minimum_jerk(t)[:, None] * (q1 - q0)
    np.testing.assert_allclose(samples, expected, atol=1e-6)


def test_odd_count_and_short_demos(scenario):
    demos_config = dataclasses.replace(scenario.demonstrations, n_samples=30, dt=0.05)
    short = scenario.replace(demonstrations=demos_config)
    demos = planning.generate_planned_demonstrations(short, 3, np.random.default_rng(1))
    assert demos.positions.shape == (3, 30, 4)
    np.testing.assert_array_equal(np.sign(demos.task_params[:, 1]), [1, -1, 1])


def test_unreachable_targets_raise(scenario):
    # Targets inside the pillar: no posture keeps the clearance.
    planned = dataclasses.replace(
        scenario.demonstrations.planner, target_x=[0.45, 0.55], target_abs_y=[0.0, 0.01]
    )
    bad = scenario.replace(
        demonstrations=dataclasses.replace(scenario.demonstrations, planner=planned)
    )
    with pytest.raises(RuntimeError, match="could not plan demonstration 0"):
        planning.generate_planned_demonstrations(bad, 2, np.random.default_rng(0))


def test_start_posture_in_collision_raises(scenario):
    plant = dataclasses.replace(scenario.plant, start_posture=[0.0, 0.6, 0.0, 1.0])
    with pytest.raises(RuntimeError, match=r"start_posture is -?[0-9.]+ m from the obstacles"):
        planning.generate_planned_demonstrations(
            scenario.replace(plant=plant), 2, np.random.default_rng(0)
        )
