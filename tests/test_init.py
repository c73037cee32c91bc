"""``tpdrake init``: the commented scenario writer, the PD gain rule and the stability
of the explicit loop it checks (against Drake's own discrete step), and the command
on the WAM's model and on bad input."""

import dataclasses
import re

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from tpdrake import cli
from tpdrake.config import PlantConfig, Scenario, load_scenario
from tpdrake.config.writing import Notes, field_comments, format_scalar, scenario_yaml
from tpdrake.drake.arm_scenario import DEFAULT_BANDWIDTH
from tpdrake.drake.checks import check_scenario_models
from tpdrake.drake.robots import MODELS_DIR, add_robot, robot_plant
from tpdrake.numerics.joint_control import (
    explicit_pd_step_matrix,
    pd_gains,
    spectral_radius,
    stable_bandwidth,
)

WAM = PlantConfig(model="package://tpdrake/wam4.urdf", tip_frame="wam_tool")
WAM_START = np.array([0.0, -0.2, 0.0, 1.5])

# The writer.


@pytest.mark.parametrize("name", ["reaching", "wam", "push"])
def test_a_written_scenario_reads_back_equal(name):
    scenario = load_scenario(name)
    text = scenario_yaml(scenario, Notes(header=["a header"], extra={"plant.kp": ["a note"]}))
    assert yaml_load_typed(schema=Scenario, data=text) == scenario
    assert text.startswith("# a header\n\n")
    lines = text.splitlines()
    # Each field under its schema comment, the caller's note after it.
    kp = next(i for i, line in enumerate(lines) if line.startswith("  kp:"))
    assert lines[kp - 1] == "  # a note"
    assert lines[kp - 3 : kp - 1] == [
        f"  # {line}" for line in field_comments(type(scenario.plant))["kp"]
    ]


def test_comments_are_the_dataclasses_own():
    comments = field_comments(type(Scenario().exploration.strategies))  # the numerics' class
    assert comments["candidates"] and all(isinstance(line, str) for line in comments["candidates"])
    assert field_comments(type(Scenario().plant))["time_step"][0].startswith("Discrete time step")


@pytest.mark.parametrize(
    ("value", "text"),
    [(1e-6, "1.0e-06"), (0.5, "0.5"), (3, "3"), (True, "true"), ("auto", "auto"),
     ("yes", '"yes"'), ("package://a/b", '"package://a/b"'), ("", '""'),
     ("/x/y.urdf", "/x/y.urdf")],
)  # fmt: skip
def test_scalars_read_back_as_themselves(value, text):
    assert format_scalar(value) == text


# The gain rule and the explicit loop's stability.


def test_one_joint_is_critically_damped_and_its_step_is_semi_implicit_euler():
    inertia, w, h = 0.3, 40.0, 0.002
    kp, kd = pd_gains(np.array([inertia]), w)
    # s^2 + (kd / M) s + kp / M = (s + w)^2
    np.testing.assert_allclose(np.roots([1.0, kd[0] / inertia, kp[0] / inertia]), [-w, -w])
    A = explicit_pd_step_matrix(np.array([[inertia]]), kp, kd, h)
    expected = np.array(
        [[1 - h**2 * w**2, h * (1 - 2 * h * w)], [-h * w**2, 1 - 2 * h * w]]
    )  # v+ = v - h (w^2 q + 2 w v), q+ = q + h v+
    np.testing.assert_allclose(A, expected, rtol=1e-12)


def drake_step_jacobian(config: PlantConfig, q0: np.ndarray, kp, kd, h: float) -> np.ndarray:
    """d[q+, v+]/d[q, v] of one step of Drake's discrete plant under its
    JointStiffnessController (gravity fed forward), by central differences about rest."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(h))
    add_robot(plant, config)
    plant.Finalize()
    controller = builder.AddSystem(JointStiffnessController(plant, kp, kd))
    builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(controller.get_output_port_actuation(), plant.get_actuation_input_port())
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([q0, 0 * q0])))
    builder.Connect(desired.get_output_port(), controller.get_input_port_desired_state())
    diagram = builder.Build()

    def step(x):
        simulator = Simulator(diagram)
        context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        plant.SetPositionsAndVelocities(context, x)
        simulator.AdvanceTo(h)
        return plant.GetPositionsAndVelocities(context)

    x0, eps = np.concatenate([q0, 0 * q0]), 1e-6
    columns = [(step(x0 + eps * e) - step(x0 - eps * e)) / (2 * eps) for e in np.eye(x0.size)]
    return np.array(columns).T


@pytest.mark.parametrize(
    ("q0", "bandwidth"),
    [(WAM_START, 50.0), (WAM_START, 300.0), (np.array([0.3, -0.5, 0.4, 0.3]), 80.0)],
)
def test_the_step_matrix_is_drakes_discrete_step(q0, bandwidth):
    """The linearised loop the check uses is Drake's: the same matrix, so the same
    eigenvalues, for stable (radius < 1) and unstable gains alike."""
    plant, robot = robot_plant(WAM)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, q0)
    M = plant.CalcMassMatrix(context)
    kp, kd = pd_gains(np.diag(M), bandwidth)
    ours = explicit_pd_step_matrix(M, kp, kd, 0.002)
    np.testing.assert_allclose(ours, drake_step_jacobian(WAM, q0, kp, kd, 0.002), atol=1e-6)


def test_stable_bandwidth_lowers_to_the_largest_stable_one():
    plant, robot = robot_plant(WAM)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, WAM_START)
    M = plant.CalcMassMatrix(context)
    inertia = np.diag(M)
    kept = stable_bandwidth(inertia, [M], 0.002, 100.0)
    assert not kept.lowered and kept.bandwidth == 100.0 and kept.spectral_radius < 1
    lowered = stable_bandwidth(inertia, [M], 0.002, 400.0)
    assert lowered.lowered and lowered.spectral_radius < 1
    above = pd_gains(inertia, lowered.bandwidth / 0.8)
    assert spectral_radius(explicit_pd_step_matrix(M, *above, 0.002)) >= 1
    with pytest.raises(ValueError, match="no bandwidth between"):
        stable_bandwidth(inertia, [M], 0.2, 100.0, min_bandwidth=20.0)  # w h = 4 and less


# The command.


def _wam_mass_matrix(q: np.ndarray) -> np.ndarray:
    plant, robot = robot_plant(WAM)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, q)
    return plant.CalcMassMatrix(context)


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def wam_init(tmp_path_factory):
    folder = tmp_path_factory.mktemp("init")
    output = folder / "my_wam.yaml"
    argv = ["init", MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--start-posture"]
    argv += [*map(str, WAM_START), "-o", output]
    assert cli.main([str(a) for a in argv]) == 0
    return output


def test_init_writes_a_scenario_that_loads_and_checks(wam_init):
    scenario = load_scenario(wam_init)
    limits = check_scenario_models(scenario, source=str(wam_init))
    assert limits.names == tuple(f"wam_joint_{i}" for i in range(1, 5))
    assert scenario.name == "my_wam"
    assert scenario.plant.model == "package://tpdrake/wam4.urdf"  # a file in models/
    assert scenario.plant.start_posture == WAM_START.tolist()
    assert scenario.demonstrations.generator == "none"
    assert scenario.plant.acceleration_limits == [10.0] * 4  # the WAM's URDF has none


def test_init_gains_are_the_rule_at_the_start_posture(wam_init):
    scenario = load_scenario(wam_init)
    plant, robot = robot_plant(WAM)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, WAM_START)
    inertia = np.diag(plant.CalcMassMatrix(context))
    w = DEFAULT_BANDWIDTH
    np.testing.assert_allclose(scenario.plant.kp, inertia * w**2, rtol=1e-3)
    np.testing.assert_allclose(scenario.plant.kd, 2 * inertia * w, rtol=1e-3)
    assert f"critically damped at w = {w:g} rad/s" in wam_init.read_text()


def test_init_method_settings_are_the_schemas_defaults(wam_init):
    """So that a change of the library's defaults reaches the scenarios init writes."""
    scenario, defaults = load_scenario(wam_init), Scenario()
    for section in ("trajectory", "exploration", "task_model", "simulation", "evaluation"):
        assert getattr(scenario, section) == getattr(defaults, section), section
    assert scenario.reachability == defaults.reachability
    assert scenario.measurement == defaults.measurement
    demonstrations = dataclasses.replace(
        scenario.demonstrations,
        planner=defaults.demonstrations.planner,  # the task box
        generator=defaults.demonstrations.generator,  # none
    )
    assert demonstrations == defaults.demonstrations


def test_init_task_box_lies_in_front_of_the_tip(wam_init):
    scenario = load_scenario(wam_init)
    plant, robot = robot_plant(WAM)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot, WAM_START)
    tip = plant.GetFrameByName("wam_tool").CalcPoseInWorld(context).translation()
    box = scenario.demonstrations.planner
    assert box.target_x[0] > tip[0]  # ahead of it along the base's x axis
    assert box.target_z[0] < tip[2] < box.target_z[1]
    assert box.target_abs_y[0] == 0.0  # centred on the tip's y = 0


def test_init_lowers_an_unstable_bandwidth_and_says_so(tmp_path, capsys):
    output = tmp_path / "stiff.yaml"
    code, _, err = run(
        capsys, "init", MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--start-posture",
        *WAM_START, "--bandwidth", "400", "-o", output,
    )  # fmt: skip
    assert code == 0, err
    match = re.search(r"bandwidth lowered from 400 to (\S+) rad/s", err)
    assert match, err
    w = float(match[1])
    inertia = np.diag(_wam_mass_matrix(WAM_START))
    np.testing.assert_allclose(load_scenario(output).plant.kp, inertia * w**2, rtol=1e-3)
    comments = " ".join(line.strip("# ") for line in output.read_text().splitlines())
    assert "(lowered from the requested 400 rad/s" in comments


def test_init_takes_set_overrides(tmp_path, capsys):
    output = tmp_path / "pillar.yaml"
    pillar = "plant.obstacles=[{center: [0.5, 0.0, 0.45], size: [0.2, 0.1, 0.9]}]"
    code, _, err = run(
        capsys, "init", MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--start-posture",
        *WAM_START, "--set", pillar, "-o", output,
    )  # fmt: skip
    assert code == 0, err
    assert load_scenario(output).plant.obstacles == load_scenario("wam").plant.obstacles


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["/no/such/arm.urdf", "--tip", "x"], "is not a file or a package:// URL"),
        ([MODELS_DIR / "wam4.urdf", "--tip", "nosuch"], "--tip 'nosuch' is no frame"),
        ([MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--start-posture", "0", "1"],
         "--start-posture has 2 values; 4 joints"),
        ([MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--start-posture", "0", "0", "0", "9"],
         "outside joint 'wam_joint_4'"),
        ([MODELS_DIR / "wam4.urdf", "--tip", "wam_tool", "--package", "nofolder"],
         "--package 'nofolder': give NAME=DIR"),
        (["package://nopkg/arm.urdf", "--tip", "x"], "names package 'nopkg'"),
    ],
)  # fmt: skip
def test_init_bad_input_is_one_line(tmp_path, capsys, argv, fragment):
    output = tmp_path / "bad.yaml"
    code, out, err = run(capsys, "init", *argv, "-o", output)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("tpdrake init: error: ") and fragment in lines[0], lines[0]
    assert not output.exists() and out == ""
