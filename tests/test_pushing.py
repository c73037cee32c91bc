"""The push task: the box scene, the measured body, the teacher, failed pushes, a tiny campaign."""

import base64
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RollPitchYaw

from tpdrake.campaign.run import contact_filter
from tpdrake.cli import main
from tpdrake.config import ScenarioError, load_scenario, validate_scenario
from tpdrake.drake.diagrams import build_trial_diagram
from tpdrake.drake.objects import MeasuredPoint, check_body
from tpdrake.drake.pushing import PushTeacherRunner, generate_push_demonstrations, sample_push_goals
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.learner import IdealExecutor, Trial
from tpdrake.numerics.layout import TaskLayout

BOX_START = np.array([0.4, 0.0, 0.05])


@pytest.fixture(scope="module")
def push():
    return load_scenario("push")


@pytest.fixture(scope="module")
def executor(push):
    return DrakeExecutor(push)


@pytest.fixture(scope="module")
def runner(push):
    return PushTeacherRunner(push)


def with_objects(scenario, table=None, box=None):
    """The scenario with the table or the box replaced (SceneObject fields as keywords)."""
    old_table, old_box = scenario.plant.objects
    objects = [
        dataclasses.replace(old_table, **(table or {})),
        dataclasses.replace(old_box, **(box or {})),
    ]
    return scenario.replace(plant=dataclasses.replace(scenario.plant, objects=objects))


# --- The scene ------------------------------------------------------------------------------


def test_the_box_scene_at_rest_stays_at_rest(push, executor):
    """Without a model the fork holds its start; the box sits on four corners and never moves."""
    result = executor.run(None, np.zeros(push.n_task_params))
    assert result.body_positions is not None
    assert result.body_positions.shape == (result.times.size, 3)
    drift = np.abs(result.body_positions - BOX_START)
    assert drift[:, :2].max() < 1e-9  # no sliding at all
    # Resting on its corners: after the first contact step (0.15 mm), a few micrometres deep.
    assert drift[:, 2].max() < 2e-4 and drift[5:, 2].max() < 1e-5
    np.testing.assert_allclose(result.measured, BOX_START[:2], atol=1e-9)
    start = np.broadcast_to(push.plant.start_posture, result.joint_positions.shape)
    np.testing.assert_allclose(result.joint_positions, start, atol=1e-3)
    diagnostics = result.diagnostics
    assert diagnostics.body_tilt_deg < 1e-3
    assert diagnostics.failure == "push_box never touched" and diagnostics.failed


def test_the_push_scene_is_a_half_kilogram_ten_centimetre_cube_with_friction_half(push):
    trial = build_trial_diagram(push)
    plant, inspector = trial.plant, trial.scene_graph.model_inspector()
    box = plant.GetBodyByName("push_box")
    assert box.default_mass() == 0.5 and box.is_floating_base_body()
    assert not plant.GetBodyByName("push_table").is_floating_base_body()  # welded
    frame = plant.GetBodyFrameIdOrThrow(box.index())
    shapes = {inspector.GetName(g): g for g in inspector.GetGeometries(frame, Role.kProximity)}
    faces = inspector.GetShape(shapes["push_box::faces"])
    assert (faces.width(), faces.depth()) == (0.1, 0.1)
    for geometry in shapes.values():
        friction = inspector.GetProximityProperties(geometry).GetProperty(
            "material", "coulomb_friction"
        )
        assert friction.static_friction() == friction.dynamic_friction() == 0.5
    assert push.n_task_params == 2 and push.measurement.body == "push_box"


def test_the_controller_feeds_the_forks_gravity_forward_not_the_boxs(push):
    """At rest at its reference the fork gets m g = 9.81 N up (1 kg) and nothing else."""
    trial = build_trial_diagram(push)
    assert trial.diagram.HasSubsystemNamed("object_log")
    context = trial.diagram.CreateDefaultContext()
    start = np.asarray(push.plant.start_posture)
    trial.plant.SetPositions(trial.plant.GetMyMutableContextFromRoot(context), trial.robot, start)
    trial.ds_gmr.SetSpringDamperState(trial.ds_gmr.GetMyMutableContextFromRoot(context), start)
    controller = trial.diagram.GetSubsystemByName("joint_controller")
    actuation = controller.get_output_port_actuation().Eval(
        controller.GetMyContextFromRoot(context)
    )
    np.testing.assert_allclose(actuation, [0.0, 0.0, 9.81], atol=1e-9)


# --- What is measured -----------------------------------------------------------------------


def test_a_named_body_is_measured_at_its_origin_in_the_chosen_coordinates(push):
    trial = build_trial_diagram(push)
    plant = trial.plant
    context = plant.CreateDefaultContext()
    box = plant.GetBodyByName("push_box")
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, 0.4), [0.57, -0.03, 0.05])
    plant.SetFreeBodyPose(context, box, X_WB)
    plant.SetPositions(context, trial.robot, [0.1, 0.2, 0.3])
    point = MeasuredPoint(plant, push, trial.robot)
    assert point.is_body
    np.testing.assert_array_equal(point.goal(context), [0.57, -0.03])
    swapped = push.replace(measurement=dataclasses.replace(push.measurement, dims=[1, 0]))
    np.testing.assert_array_equal(
        MeasuredPoint(plant, swapped, trial.robot).goal(context), [-0.03, 0.57]
    )
    tip = push.replace(measurement=dataclasses.replace(push.measurement, body="", dims=[0, 1, 2]))
    tip_point = MeasuredPoint(plant, tip, trial.robot)
    assert not tip_point.is_body and tip_point.check(X_WB, context) is None
    np.testing.assert_allclose(tip_point.goal(context), [0.1, 0.2, 0.3], atol=1e-15)
    missing = push.replace(measurement=dataclasses.replace(push.measurement, body="lid"))
    with pytest.raises(ValueError, match=r"measurement\.body 'lid'"):
        MeasuredPoint(plant, missing, trial.robot)


def test_goal_points_put_the_goals_at_the_boxs_height(executor):
    goals = np.array([[0.6, 0.02], [0.55, -0.04]])
    np.testing.assert_array_equal(
        executor.goal_points(goals), [[0.6, 0.02, BOX_START[2]], [0.55, -0.04, BOX_START[2]]]
    )


def test_the_error_is_over_the_measured_goal_coordinates():
    desired, measured = np.array([9.0, 9.0, 9.0, 0.3, 0.4, 0.5]), np.zeros(6)
    assert TaskLayout(3, 3).final_point_error(desired, measured) == pytest.approx(
        np.linalg.norm([0.3, 0.4, 0.5])
    )
    push = TaskLayout(0, 2)
    assert push.final_point_error(np.array([0.3, 0.4]), np.zeros(2)) == pytest.approx(0.5)
    rows = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_allclose(
        push.final_point_error(rows, np.zeros((5, 2))),
        [push.final_point_error(row, np.zeros(2)) for row in rows],
        rtol=1e-15,
    )
    sizes = {name: load_scenario(name) for name in ("reaching", "wam", "push")}
    assert [s.layout for s in sizes.values()] == [
        TaskLayout(3, 3),
        TaskLayout(0, 3),
        TaskLayout(0, 2),
    ]


def test_the_ideal_executor_refuses_a_measured_body(push):
    with pytest.raises(ValueError, match="measures the tip"):
        IdealExecutor(push)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(dims=[0, 0]), "measurement.dims"),
        (dict(dims=[3]), "measurement.dims"),
        (dict(body=""), "push needs measurement.body"),
        (dict(max_tilt=-1.0), "measurement needs"),
    ],
)
def test_bad_measurements_are_refused(push, change, message):
    bad = push.replace(measurement=dataclasses.replace(push.measurement, **change))
    with pytest.raises(ScenarioError, match=message):
        validate_scenario(bad, source="push.yaml")


# --- The teacher ----------------------------------------------------------------------------


def test_demonstrations_store_the_outcomes_the_teacher_reached_and_replay_to_them(push, runner):
    demos = generate_push_demonstrations(push, 2, np.random.default_rng(3))
    rng = np.random.default_rng(3)  # the same goals, one per demonstration (no push failed)
    goals = [sample_push_goals(push.demonstrations.push, BOX_START, rng, 1)[0] for _ in range(2)]
    assert demos.positions.shape == (2, push.demonstrations.n_samples, 3)
    assert demos.task_params.shape == (2, 2)
    # A stiff fork (the reaching task's gains) follows a path to within a millimetre.
    stiff = push.replace(plant=dataclasses.replace(push.plant, kp=[2500.0] * 3, kd=[100.0] * 3))
    stiff_runner = PushTeacherRunner(stiff)
    for positions, outcome, goal in zip(demos.positions, demos.task_params, goals, strict=True):
        # The measured outcome, not the goal: near it (the teacher works), not on it.
        assert 1e-5 < np.linalg.norm(outcome - goal) < 4e-3
        np.testing.assert_array_equal(runner.demonstrate(goal).outcome, outcome)
        # Followed by the stiff fork, the recorded path pushes the box to the recorded outcome.
        replay = stiff_runner.replay(positions)
        assert replay.check.failure == ""
        assert np.linalg.norm(replay.outcome - outcome) < 1.5e-3
        # The compliant fork lags behind it while the box slides: the box stops short.
        compliant = runner.replay(positions)
        shortfall = outcome - compliant.outcome
        assert 3e-3 < shortfall[0] < 25e-3 and abs(shortfall[1]) < 0.5 * shortfall[0]


# --- Failed pushes --------------------------------------------------------------------------


def test_box_checks_on_constructed_poses(push):
    config = push.measurement
    start = RigidTransform(BOX_START)

    def check(rpy=(0.0, 0.0, 0.0), offset=(0.2, 0.0, 0.0)):
        end = RigidTransform(RollPitchYaw(*rpy), BOX_START + np.asarray(offset))
        return check_body(start, end, config, "box")

    assert check().failure == "" and check().displacement == pytest.approx(0.2)
    assert check(rpy=(0.0, 0.0, 1.0)).failure == ""  # turned about z: still upright
    assert check(rpy=(0.0, np.radians(25.0), 0.0)).failure == "box tipped over"
    assert check(rpy=(0.0, np.radians(25.0), 0.0)).tilt_deg == pytest.approx(25.0)
    assert check(offset=(0.3, 0.0, -0.05)).failure == "box left the table"
    assert check(rpy=(np.pi / 2, 0.0, 0.0), offset=(0.3, 0.0, -0.5)).failure == "box left the table"
    assert check(offset=(0.001, 0.001, 0.0)).failure == "box never touched"


def test_untouched_tipped_and_dropped_pushes_are_flagged(push, runner, tmp_path):
    untouched = runner.replay(np.tile(push.plant.start_posture, (push.demonstrations.n_samples, 1)))
    assert untouched.check.failure == "push_box never touched"
    # The table's front edge 0.12 m ahead of the box: a 0.28 m push drops it off.
    short_table = with_objects(push, table=dict(position=[0.12, 0.0, 0.0]))
    dropped = PushTeacherRunner(short_table).demonstrate(np.array([0.68, 0.0]))
    assert dropped.check.failure == "push_box left the table" and dropped.check.drop > 1.0
    # A box that sticks to the table (friction 2), pushed near its top: it tips.
    sticky = Path(tmp_path / "sticky_box.sdf")
    sticky.write_text(
        (Path(__file__).parent.parent / "models" / "push_box.sdf")
        .read_text()
        .replace("<drake:mu_dynamic>0.5", "<drake:mu_dynamic>2.0")
        .replace("<drake:mu_static>0.5", "<drake:mu_static>2.0")
    )
    high = dataclasses.replace(push.demonstrations.push, push_height=0.09)
    tipping = with_objects(push, box=dict(model=str(sticky))).replace(
        demonstrations=dataclasses.replace(push.demonstrations, push=high)
    )
    tipped = PushTeacherRunner(tipping).demonstrate(np.array([0.6, 0.0]))
    assert tipped.check.failure == "push_box tipped over" and tipped.check.tilt_deg > 60.0


def test_failed_trials_are_left_out_of_the_dataset(push, executor):
    accept = contact_filter(push)
    assert accept is not None
    outcome = executor.execute(None, np.zeros(2))  # never touched
    trial = Trial(
        np.zeros(2), np.zeros(1), outcome.measured, push.layout, diagnostics=outcome.diagnostics
    )
    assert not accept(trial)
    off = push.replace(
        exploration=dataclasses.replace(push.exploration, discard_contact_trials=False)
    )
    assert contact_filter(off) is None


# --- End to end -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "strategy", "replays"),
    [("push", "least_explored", 10), ("push-paper", "demonstrated", 0)],
)
def test_tiny_push_campaign_and_its_recording(tmp_path, capsys, name, strategy, replays):
    out = tmp_path / "push"
    args = ["evaluate", name, "--runs", "2", "--trials", "2", "--tests", "2", "--jobs", "1"]
    assert main([*args, "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"{name} ({strategy}, demonstrated test region): 2 runs" in printed
    assert "step 3 (task_model)" in printed
    results = json.loads((out / "results.json").read_text())
    assert results["scenario"] == name and results["strategy"] == strategy
    # push stores where each of its 10 demonstrations' own models pushes the box.
    assert [record["demonstration_replays"] for record in results["per_run"]] == [replays] * 2
    for step in ("demonstrations", "exploration", "task_model"):
        errors = results["errors_m"][step]
        assert len(errors) == 2 and all(0.0 < e < 0.05 for e in errors)
        assert results["test_failures"][step] == {}
    for record in results["per_run"]:
        assert np.asarray(record["queries"]).shape == (2, 2)
        assert len(record["exploration_trial_errors_m"]) == 2
    for name in ("errors.png", "paths.png", "recording.html"):
        assert (out / name).stat().st_size > 0, name
    # The box moves in the recording, its trace grows, the goals are marked.
    blobs = re.findall(
        r'fetch\("data:application/octet-binary;base64,([^"]*)"\)',
        (out / "recording.html").read_text(),
    )
    commands = [base64.b64decode(blob) for blob in blobs]
    (animation,) = [c for c in commands if b"set_animation" in c]
    assert b"/drake/visualizer/push_box/push_box" in animation
    assert b"/drake/traces/body_0/" in animation and b"/drake/traces/reproduction_0/" in animation
    objects = b"".join(c for c in commands if b"set_object" in c)
    assert b"/drake/targets/0" in objects and b"/drake/targets/2" in objects
