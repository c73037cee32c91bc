"""Self-collision: an arm whose links may touch each other, posed into itself, in the trial
diagnostics, the campaign counts, the reachability check and the planner's scene; the
built-in robots cannot touch themselves.

The arm is written here: a column (the base), a shoulder ball 0.35 m up, a 0.3 m upper
arm and a 0.4 m forearm, each link a capsule (whose distances SceneGraph computes
exactly, unlike its cylinders'); its model filters nothing, so Drake lets every pair of
links not joined by a joint collide. Distances are checked against the geometry in
closed form.
"""

import dataclasses
import math

import numpy as np
import pytest

from tpdrake.campaign.run import score_predictor
from tpdrake.config import PlantConfig, ReachabilityConfig, load_scenario
from tpdrake.drake import postures
from tpdrake.drake.diagnostics import (
    OBSTACLE_DISTANCE_RESOLUTION,
    TRUSTED_DISTANCE_EXCESS,
    min_self_distance,
    trial_diagnostics,
)
from tpdrake.drake.distances import self_collision_pairs
from tpdrake.drake.planning import PlanningError, generate_planned_demonstrations
from tpdrake.drake.reachability import ArmReachability, make_reachable
from tpdrake.drake.simulation import DrakeExecutor

FOLDING_ARM = """<?xml version="1.0"?>
<robot name="fold3">
  <link name="fold_base">
    <collision><origin xyz="0 0 0.125"/>
      <geometry><capsule radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <link name="fold_shoulder">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <link name="fold_upper_arm">
    <inertial><origin xyz="0 0 0.15"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.175"/>
      <geometry><capsule radius="0.03" length="0.2"/></geometry></collision>
  </link>
  <link name="fold_forearm">
    <inertial><origin xyz="0 0 0.2"/><mass value="1"/>
      <inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.225"/>
      <geometry><capsule radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <link name="fold_tool"/>
  <joint name="fold_yaw" type="revolute">
    <parent link="fold_base"/><child link="fold_shoulder"/><origin xyz="0 0 0.35"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="3"/>
  </joint>
  <joint name="fold_pitch" type="revolute">
    <parent link="fold_shoulder"/><child link="fold_upper_arm"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="100" velocity="3"/>
  </joint>
  <joint name="fold_elbow" type="revolute">
    <parent link="fold_upper_arm"/><child link="fold_forearm"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-3.1" upper="3.1" effort="100" velocity="3"/>
  </joint>
  <joint name="fold_tool_joint" type="fixed">
    <parent link="fold_forearm"/><child link="fold_tool"/><origin xyz="0 0 0.4"/>
  </joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="fold_yaw"/><actuator name="m1"/></transmission>
  <transmission name="t2"><type>transmission_interface/SimpleTransmission</type>
    <joint name="fold_pitch"/><actuator name="m2"/></transmission>
  <transmission name="t3"><type>transmission_interface/SimpleTransmission</type>
    <joint name="fold_elbow"/><actuator name="m3"/></transmission>
</robot>
"""

UPRIGHT = [0.0, 0.0, 0.0]
"""Upper arm and forearm straight up, on the column's axis: the upper arm's capsule ends
at z = 0.35 + 0.075 - 0.03 = 0.395 m, the column's at 0.125 + 0.1 + 0.05 = 0.275 m."""

FOLDED = [0.0, 0.0, 3.0]
"""The forearm folded back down beside the upper arm, through the shoulder ball and into
the column."""


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """The WAM's scenario with the folding arm, no obstacles, no elbow rule."""
    path = tmp_path_factory.mktemp("arm") / "fold3.urdf"
    path.write_text(FOLDING_ARM)
    wam = load_scenario("wam")
    plant = PlantConfig(
        model=str(path),
        tip_frame="fold_tool",
        time_step=0.002,
        kp=[200.0, 200.0, 100.0],
        kd=[10.0, 10.0, 5.0],
        acceleration_limits=[10.0, 10.0, 10.0],
        start_posture=UPRIGHT,
    )
    demos = dataclasses.replace(wam.demonstrations, n_samples=30, generator="none")
    return wam.replace(plant=plant, demonstrations=demos, reachability=ReachabilityConfig())


def posed(scenario, posture):
    return scenario.replace(plant=dataclasses.replace(scenario.plant, start_posture=posture))


def test_the_built_in_robots_cannot_touch_themselves():
    """wam4.urdf filters its whole arm (its primitives overlap at the shoulder); the point
    robots have one collision geometry each."""
    for name in ("wam", "reaching", "push"):
        scenario = load_scenario(name)
        trial = DrakeExecutor(scenario).trial_diagram
        inspector = trial.scene_graph.model_inspector()
        assert self_collision_pairs(trial.plant, inspector, trial.robot) == [], name
        assert postures.build_planning_scene(scenario.plant).self_scene is None, name


def test_the_folding_arm_may_touch_itself_between_links_no_joint_connects(arm):
    executor = DrakeExecutor(arm)
    trial = executor.trial_diagram
    pairs = self_collision_pairs(trial.plant, trial.scene_graph.model_inspector(), trial.robot)
    inspector = trial.scene_graph.model_inspector()
    names = {
        frozenset(trial.plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name() for g in pair)
        for pair in pairs
    }
    assert names == {
        frozenset({"fold_base", "fold_upper_arm"}),
        frozenset({"fold_base", "fold_forearm"}),
        frozenset({"fold_shoulder", "fold_forearm"}),
    }


def test_a_trial_posed_into_itself_fails_with_a_self_contact(arm):
    folded = DrakeExecutor(posed(arm, FOLDED)).run(None, np.zeros(3))
    assert folded.diagnostics.self_contact and folded.diagnostics.min_self_distance < 0
    assert folded.diagnostics.failure == "self contact" and folded.diagnostics.failed
    assert not folded.diagnostics.obstacle_contact
    report = folded.diagnostics.as_dict()
    assert report["self_contact"] is True and report["min_self_distance_m"] < 0
    upright = DrakeExecutor(arm).run(None, np.zeros(3))
    assert not upright.diagnostics.self_contact and not upright.diagnostics.failed
    # The column's top to the upper arm's lower end, on their common axis.
    assert upright.diagnostics.min_self_distance == pytest.approx(0.395 - 0.275, abs=1e-6)


def test_min_self_distance_finds_the_closest_state_with_few_queries():
    """Closed-form distances along a path: d_k = |k - 60| / 500 + 0.01, one joint moving
    1 mrad per state at 2 m/rad: each query clears the states its distance allows."""
    positions = 1e-3 * np.arange(200, dtype=float)[:, None]
    distances = np.abs(np.arange(200) - 60) / 500 + 0.01
    queried = []

    def distance_at(k: int) -> float:
        queried.append(k)
        return float(distances[k])

    best, queries = min_self_distance(positions, distance_at, np.array([2.0]))
    assert 0.01 <= best <= 0.01 + TRUSTED_DISTANCE_EXCESS + OBSTACLE_DISTANCE_RESOLUTION
    assert queries == len(queried) < 60
    # A robot at rest: one query (the slack does not stop the others being cleared).
    queried.clear()
    assert min_self_distance(np.zeros((200, 1)), distance_at, np.array([2.0])) == (0.13, 1)
    # A second dip, into contact, as fast as the joint allows: found.
    distances = np.minimum(distances, np.abs(np.arange(200) - 150) / 500 - 1e-3)
    queried.clear()
    best, _ = min_self_distance(positions, distance_at, np.array([2.0]))
    assert best == -1e-3 and 150 in queried


def test_trial_diagnostics_count_self_and_obstacle_queries_apart():
    positions = np.zeros((5, 1))
    diagnostics, queries = trial_diagnostics(
        positions, positions, positions, np.array([-1.0]), np.array([1.0]),
        self_distance_at=lambda k: -0.002 if k == 3 else 0.05,
    )  # fmt: skip
    assert diagnostics.self_contact and diagnostics.min_self_distance == -0.002
    assert not diagnostics.obstacle_contact and math.isinf(diagnostics.min_obstacle_distance)
    assert queries == 5  # without speed bounds every state is queried


def test_reachability_keeps_the_self_clearance(arm):
    """The tip of the folded posture is 0.11 m from the shoulder: only a folded arm
    reaches it, and a folded arm touches itself. A point ahead needs no folding."""
    scene = postures.build_planning_scene(arm.plant)
    assert scene.self_scene is not None
    folded_tip = postures.tip_position(scene, np.array(FOLDED))
    ahead = postures.tip_position(scene, np.array([0.0, 1.0, -0.5]))
    reachable = make_reachable(arm)
    assert isinstance(reachable, ArmReachability)
    assert reachable(np.array([folded_tip, ahead])).tolist() == [False, True]
    q = reachable.posture(ahead)
    assert q is not None and postures.path_self_distances(scene, q[None])[0] >= -1e-6


class _Holding:
    """A predictor whose every trajectory holds the start posture (no model)."""

    def predict(self, query):
        return None


def test_the_campaign_counts_self_contacts_and_their_failures(arm):
    """The test reproductions' count (score_predictor) and the failures by reason."""
    failures: dict[str, int] = {}
    queries = np.zeros((2, 3))
    folded = DrakeExecutor(posed(arm, FOLDED))
    _, contacts, _, self_contacts = score_predictor(folded, _Holding(), queries, failures)
    assert (contacts, self_contacts, failures) == (0, 2, {"self contact": 2})
    failures.clear()
    _, _, _, self_contacts = score_predictor(DrakeExecutor(arm), _Holding(), queries, failures)
    assert (self_contacts, failures) == (0, {})


def test_the_arm_planner_keeps_the_self_clearance_and_refuses_a_folded_start(arm):
    planned = dataclasses.replace(
        arm.demonstrations.planner,
        target_x=[0.35, 0.45],
        target_abs_y=[0.1, 0.2],
        target_z=[0.2, 0.4],
        elbow_side_margin=0.0,
        self_clearance=0.01,
    )
    scenario = posed(arm, [0.0, 0.3, 1.2]).replace(
        demonstrations=dataclasses.replace(arm.demonstrations, n_samples=200, planner=planned)
    )
    demos = generate_planned_demonstrations(scenario, 2, np.random.default_rng(0))
    scene = postures.build_planning_scene(scenario.plant)
    distances = postures.path_self_distances(scene, demos.positions.reshape(-1, 3))
    assert distances.min() >= planned.self_clearance - 1e-3
    folded = posed(scenario, FOLDED)
    with pytest.raises(PlanningError, match=r"robot's own links -0\.0\d+ m apart"):
        generate_planned_demonstrations(folded, 2, np.random.default_rng(0))
