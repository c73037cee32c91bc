"""Reachability of task parameters (tpdrake.drake.reachability): a fixed-start arm by IK,
the point by its limits."""

import dataclasses
import re

import numpy as np
import pytest

from tpdrake.config import SCENARIOS_DIR, BoxObstacle, ScenarioError, apply_overrides, load_scenario
from tpdrake.drake import planning, postures
from tpdrake.drake.reachability import ArmReachability, CartesianReachability, make_reachable


@pytest.fixture(scope="module")
def wam():
    return load_scenario("wam")


@pytest.fixture(scope="module")
def wam_reachable(wam):
    return make_reachable(wam)


# --- the WAM: Drake's IK with the planner's constraints -------------------------------------

PILLAR_INSIDE = [0.5, 0.0, 0.45]  # the pillar's centre
TWO_METRES_AWAY = [2.0, 0.0, 0.4]  # the arm reaches about 0.9 m
DEMONSTRATED = [[0.6, 0.3, 0.4], [0.6, -0.3, 0.4], [0.5, 0.2, 0.3], [0.7, -0.4, 0.5]]


def test_wam_demonstrated_targets_are_reachable_and_far_or_colliding_ones_are_not(
    wam, wam_reachable
):
    assert isinstance(wam_reachable, ArmReachability)
    rng = np.random.default_rng(0)
    sampled = [
        planning.sample_target(wam.demonstrations.planner, side, rng) for side in (1, -1) * 3
    ]
    targets = np.array(DEMONSTRATED + sampled + [PILLAR_INSIDE, TWO_METRES_AWAY])
    reachable = wam_reachable(targets)
    assert reachable.dtype == bool and reachable.shape == (len(targets),)
    assert reachable.tolist() == [True] * (len(DEMONSTRATED) + len(sampled)) + [False, False]


def test_wam_posture_puts_the_tip_on_the_target_clear_of_the_pillar(wam, wam_reachable):
    scene = wam_reachable.scene
    config = wam.reachability
    for target in np.array(DEMONSTRATED):
        q = wam_reachable.posture(target)
        assert q is not None
        assert np.linalg.norm(postures.tip_position(scene, q) - target) <= config.tolerance
        assert postures.path_obstacle_distances(scene, q[None])[0] >= config.clearance - 1e-6
        lower, upper = scene.plant.GetPositionLowerLimits(), scene.plant.GetPositionUpperLimits()
        assert np.all(q >= lower) and np.all(q <= upper)
        # The elbow on the target's side, as in every demonstration.
        assert np.sign(postures.elbow_position(scene, q)[1]) == np.sign(target[1])


def test_wam_reachability_is_deterministic_and_independent_of_the_batch(wam, wam_reachable):
    targets = np.array([DEMONSTRATED[0], PILLAR_INSIDE, DEMONSTRATED[1], [0.75, 0.02, 0.35]])
    first = wam_reachable(targets)
    np.testing.assert_array_equal(wam_reachable(targets[::-1]), first[::-1])
    other = make_reachable(wam)
    np.testing.assert_array_equal(other(targets), first)
    np.testing.assert_array_equal(
        other.posture(np.array(DEMONSTRATED[2])), wam_reachable.posture(np.array(DEMONSTRATED[2]))
    )


def test_wam_reachability_keeps_the_scenarios_clearance(wam, wam_reachable):
    beside_pillar = np.array([[0.5, 0.15, 0.4]])  # the tip 0.10 m from the pillar's side
    assert wam_reachable(beside_pillar).tolist() == [True]
    strict = make_reachable(
        wam.replace(reachability=dataclasses.replace(wam.reachability, clearance=0.12))
    )
    assert strict(beside_pillar).tolist() == [False]
    assert strict(np.array([[0.6, 0.4, 0.4]])).tolist() == [True]  # 0.35 m from the side


def test_reachability_rejects_bad_queries(wam, wam_reachable):
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(2, 6\)"):
        wam_reachable(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="NaN or inf"):
        wam_reachable(np.array([[0.6, np.nan, 0.4]]))
    assert wam_reachable(np.array(DEMONSTRATED[0])).tolist() == [True]  # one query (Np,)
    assert wam_reachable(np.empty((0, 3))).shape == (0,)
    planar = wam.replace(measurement=dataclasses.replace(wam.measurement, dims=[0, 1]))
    with pytest.raises(ScenarioError, match=r"measurement\.dims is \[0, 1\].*tip's x, y, z"):
        make_reachable(planar)


@pytest.mark.parametrize("generator", ["none", "reaching"])
def test_arm_reachability_does_not_depend_on_the_generator(wam, wam_reachable, generator):
    """The check has its own settings (``reachability``): a scenario without the arm
    planner (the user's demonstrations) gets the same answers."""
    other = wam.replace(demonstrations=dataclasses.replace(wam.demonstrations, generator=generator))
    targets = np.array([DEMONSTRATED[0], PILLAR_INSIDE, DEMONSTRATED[3]])
    reachable = make_reachable(other)
    assert isinstance(reachable, ArmReachability)
    np.testing.assert_array_equal(reachable(targets), wam_reachable(targets))


def test_the_elbow_rule_is_an_option(wam):
    """With elbow_side_margin 0 no elbow constraint applies; a margin beyond the elbow's
    reach (the upper arm is 0.55 m long) makes every target unreachable."""
    beside = np.array([[0.55, 0.2, 0.4], [0.55, -0.2, 0.4]])
    free = wam.replace(reachability=dataclasses.replace(wam.reachability, elbow_side_margin=0.0))
    assert make_reachable(free)(beside).tolist() == [True, True]
    far = wam.replace(reachability=dataclasses.replace(wam.reachability, elbow_side_margin=0.6))
    assert make_reachable(far)(beside).tolist() == [False, False]


# --- the point robot: joint limits and obstacles ------------------------------------------


@pytest.fixture(scope="module")
def reaching():
    return load_scenario("reaching")


def test_point_robot_reaches_inside_its_joint_limits_only(reaching):
    reachable = make_reachable(reaching)
    assert isinstance(reachable, CartesianReachability)
    np.testing.assert_array_equal(reachable.lower, [-2.0, -2.0, -2.0])  # point3.urdf
    np.testing.assert_array_equal(reachable.upper, [2.0, 2.0, 2.0])
    queries = np.array(
        [
            [0.0, 0.0, 0.05, 0.4, 0.0, 0.1],  # demonstrated start and end
            [0.0, 0.0, 0.05, 2.0, -2.0, 2.0],  # end on the limits
            [0.0, 0.0, 0.05, 2.01, 0.0, 0.1],  # end beyond x's upper limit
            [0.0, -2.5, 0.05, 0.4, 0.0, 0.1],  # start beyond y's lower limit
        ]
    )
    assert reachable(queries).tolist() == [True, True, False, False]


def test_point_robot_does_not_reach_into_an_obstacle(reaching):
    box = BoxObstacle(center=[0.4, 0.0, 0.1], size=[0.1, 0.1, 0.1])  # x in [0.35, 0.45]
    plant = dataclasses.replace(reaching.plant, obstacles=[box])
    reachable = make_reachable(reaching.replace(plant=plant))
    start = [0.0, 0.0, 0.05]
    queries = np.array(
        [
            [*start, 0.4, 0.0, 0.1],  # end inside the box
            [*start, 0.46, 0.0, 0.1],  # 1 cm from its face: the 2 cm sphere penetrates
            [*start, 0.48, 0.0, 0.1],  # 3 cm from its face
            [0.4, 0.0, 0.1, 0.0, 0.0, 0.05],  # start inside the box
        ]
    )
    assert reachable(queries).tolist() == [False, False, True, False]


def test_push_goals_are_admitted_and_checked_for_shape():
    from tpdrake.drake.reachability import MeasuredBodyReachability

    push = load_scenario("push")
    reachable = make_reachable(push)
    assert isinstance(reachable, MeasuredBodyReachability)
    goals = np.array([[0.3, 0.0], [5.0, -5.0]])
    assert reachable(goals).tolist() == [True, True]
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        reachable(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="NaN"):
        reachable(np.array([np.nan, 0.0]))


# --- the scenario's reachability section and its validation --------------------------------


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("reachability.tolerance=0", "reachability.tolerance must be > 0"),
        ("reachability.clearance=-0.01", "needs clearance, self_clearance and elbow_side_margin"),
        ("reachability.ik_initial_guesses=0", "needs ik_initial_guesses >= 1"),
    ],
)
def test_bad_reachability_settings_are_named(wam, override, fragment):
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        apply_overrides(wam, [override])


@pytest.mark.parametrize(
    "asking",
    ["exploration.strategy=frontier", "evaluation.test_region=extended"],
)
def test_a_check_the_scenario_cannot_give_is_refused_when_it_is_asked_for(asking):
    paper = load_scenario("wam-paper")
    planar = ["measurement.dims=[0, 1]", "demonstrations.generator=none"]
    apply_overrides(paper, planar)  # the paper's strategy and test region ask nothing
    with pytest.raises(ScenarioError, match=r"measurement\.dims is \[0, 1\], but ") as error:
        apply_overrides(paper, [*planar, asking])
    assert asking.replace("=", " ") in str(error.value)


def test_the_default_strategy_asks_for_the_check():
    planar = ["measurement.dims=[0, 1]", "demonstrations.generator=none"]
    with pytest.raises(ScenarioError, match=r"measurement\.dims is \[0, 1\], but ") as error:
        apply_overrides(load_scenario("wam"), planar)
    assert "exploration.strategy least_explored needs a reachability check" in str(error.value)


def test_least_explored_on_an_arm_without_a_generator_learns(tmp_path):
    """The reachability check needs no generator: an arm scenario with the user's
    demonstrations (generator none, or a teacher that does not fit) explores with it."""
    from tpdrake.cli import main
    from tpdrake.drake.teachers import make_demonstrations

    wam = load_scenario("wam")
    demos = tmp_path / "d.npz"
    make_demonstrations(wam, np.random.default_rng(1), count=4).save(demos)
    text = (SCENARIOS_DIR / "wam.yaml").read_text()
    for generator in ("none", "reaching"):
        scenario = tmp_path / f"{generator}.yaml"
        scenario.write_text(text.replace("generator: planner", f"generator: {generator}"))
        argv = ["learn", scenario, "--demos", demos, "--strategy", "least_explored"]
        assert main([str(a) for a in [*argv, "--trials", 2, "-o", tmp_path / "m.npz"]]) == 0
