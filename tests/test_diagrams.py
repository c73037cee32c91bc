"""The trial diagram's structure for every built-in scenario, and its committed SVGs.

Structure is read back from Drake (subsystems by name, exported ports, the
plant's time step and actuator gains, SceneGraph's proximity geometry) and
compared with the scenario file; the rendered ``diagrams/*.svg`` must carry
the digest of the Graphviz source the code builds now (regenerate with
``tpdrake diagram SCENARIO -o diagrams/SCENARIO.svg``).
"""

import dataclasses
import hashlib

import numpy as np
import pytest
from pydrake.geometry import Box, MeshcatVisualizer, Role
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import JointStiffnessController

from tpdrake.config import SCENARIOS_DIR, load_scenario
from tpdrake.drake.diagrams import (
    build_trial_diagram,
    diagram_dot,
    normalize_graphviz,
    svg_source_digest,
)
from tpdrake.drake.recording import local_meshcat

SCENARIOS = ["reaching", "wam", "push"]


@pytest.fixture(scope="module", params=SCENARIOS)
def built(request):
    """(scenario, its trial diagram) without Meshcat."""
    scenario = load_scenario(request.param)
    return scenario, build_trial_diagram(scenario)


def test_subsystems_are_named(built):
    scenario, trial = built
    diagram = trial.diagram
    for name in ("ds_gmr", "plant", "scene_graph", "joint_controller", "state_log", "desired_log"):
        assert diagram.HasSubsystemNamed(name), name
    assert diagram.GetSubsystemByName("ds_gmr") is trial.ds_gmr
    assert diagram.GetSubsystemByName("plant") is trial.plant
    assert diagram.GetSubsystemByName("state_log") is trial.state_log
    assert diagram.GetSubsystemByName("desired_log") is trial.desired_log
    assert isinstance(diagram.GetSubsystemByName("joint_controller"), JointStiffnessController)
    assert not diagram.HasSubsystemNamed("gravity_compensation")  # the controller feeds it
    assert diagram.get_name() == f"tpdrake_{scenario.name}"


def test_loggers_record_every_plant_step(built):
    """The state at the start of every step, from the initial one: 6 samples in 10 ms at 2 ms."""
    scenario, trial = built
    simulator = Simulator(trial.diagram)
    simulator.AdvanceTo(0.01)
    context = simulator.get_context()
    step = scenario.plant.time_step
    n_samples = round(0.01 / step) + 1
    for log_sink, port in (
        (trial.state_log, trial.plant.get_state_output_port(trial.robot)),
        (trial.desired_log, trial.ds_gmr.get_desired_state_output_port()),
    ):
        log = log_sink.GetLog(log_sink.GetMyContextFromRoot(context))
        np.testing.assert_allclose(
            log.sample_times(), step * np.arange(n_samples), rtol=0, atol=1e-12
        )
        assert log.data().shape == (2 * scenario.n_dof, n_samples)
        subsystem = trial.diagram.GetSubsystemByName(port.get_system().get_name())
        np.testing.assert_array_equal(
            log.data()[:, -1], port.Eval(subsystem.GetMyContextFromRoot(context))
        )


def test_exported_ports(built):
    scenario, trial = built
    diagram = trial.diagram
    n_dof = scenario.n_dof
    sizes = {"robot_state": 2 * n_dof, "desired_state": 2 * n_dof, "attractor": n_dof}
    assert diagram.num_output_ports() == len(sizes)
    for name, size in sizes.items():
        assert diagram.HasOutputPort(name), name
        assert diagram.GetOutputPort(name).size() == size
    assert diagram.num_input_ports() == 0

    # The exported ports carry the plant's state and the DS-GMR state.
    context = diagram.CreateDefaultContext()
    plant_context = trial.plant.GetMyMutableContextFromRoot(context)
    q = np.linspace(0.1, 0.3, n_dof)
    trial.plant.SetPositions(plant_context, trial.robot, q)
    ds_context = trial.ds_gmr.GetMyMutableContextFromRoot(context)
    trial.ds_gmr.SetSpringDamperState(ds_context, -q)
    np.testing.assert_array_equal(
        diagram.GetOutputPort("robot_state").Eval(context), np.concatenate([q, np.zeros(n_dof)])
    )
    np.testing.assert_array_equal(
        diagram.GetOutputPort("desired_state").Eval(context),
        np.concatenate([-q, np.zeros(n_dof)]),
    )


def test_plant_is_discrete_and_the_explicit_pd_drives_its_actuators(built):
    scenario, trial = built
    plant = trial.plant
    config = scenario.plant
    assert config.control == "explicit"
    assert plant.time_step() == config.time_step
    assert plant.num_continuous_states() == 0  # discrete: all state is sampled
    assert trial.diagram.num_continuous_states() == 0  # no integrator in the loop
    assert trial.ds_gmr.period == config.time_step  # ds_period 0 = the plant's step
    np.testing.assert_array_equal(plant.gravity_field().gravity_vector(), [0.0, 0.0, -9.81])

    indices = plant.GetJointActuatorIndices(trial.robot)
    assert len(indices) == scenario.n_dof == plant.num_positions(trial.robot)
    for index in indices:
        assert not plant.get_joint_actuator(index).has_controller()  # no implicit PD
    # Joint order = gain order: actuator i drives the robot's i-th position.
    for i, index in enumerate(indices):
        assert plant.get_joint_actuator(index).joint().position_start() == i


def test_the_controller_is_pd_plus_gravity_from_the_desired_state(built):
    """u = Kp (q_d - q) + Kd (v_d - v) - tau_g(q), read back from the built diagram."""
    scenario, trial = built
    diagram, plant = trial.diagram, trial.plant
    controller = diagram.GetSubsystemByName("joint_controller")
    context = diagram.CreateDefaultContext()
    n_dof = scenario.n_dof
    q, v = np.linspace(0.1, 0.4, n_dof), np.linspace(-0.2, 0.3, n_dof)
    q_d, v_d = q + np.linspace(0.01, 0.02, n_dof), v - 0.05
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, trial.robot, q)
    plant.SetVelocities(plant_context, trial.robot, v)
    trial.ds_gmr.SetSpringDamperState(trial.ds_gmr.GetMyMutableContextFromRoot(context), q_d, v_d)
    actuation = controller.get_output_port_actuation().Eval(
        controller.GetMyContextFromRoot(context)
    )
    # The robot's part (the push task's free box has gravity forces of its own).
    gravity = plant.GetVelocitiesFromArray(
        trial.robot, plant.CalcGravityGeneralizedForces(plant_context)
    )
    kp, kd = np.asarray(scenario.plant.kp), np.asarray(scenario.plant.kd)
    np.testing.assert_allclose(
        actuation, kp * (q_d - q) + kd * (v_d - v) - gravity, rtol=1e-12, atol=1e-9
    )


def test_implicit_control_puts_the_pd_on_the_actuators():
    scenario = load_scenario("wam")
    implicit = scenario.replace(plant=dataclasses.replace(scenario.plant, control="implicit"))
    trial = build_trial_diagram(implicit)
    for name in ("gravity_compensation", "actuation_map", "state_log", "desired_log"):
        assert trial.diagram.HasSubsystemNamed(name), name
    assert not trial.diagram.HasSubsystemNamed("joint_controller")
    indices = trial.plant.GetJointActuatorIndices(trial.robot)
    for index, kp, kd in zip(indices, scenario.plant.kp, scenario.plant.kd, strict=True):
        actuator = trial.plant.get_joint_actuator(index)
        assert actuator.has_controller()
        gains = actuator.get_controller_gains()
        assert (gains.p, gains.d) == (kp, kd)


def test_obstacles_are_collision_geometry(built):
    scenario, trial = built
    plant, inspector = trial.plant, trial.scene_graph.model_inspector()
    world = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    proximity = {inspector.GetName(g): g for g in inspector.GetGeometries(world, Role.kProximity)}
    obstacles = scenario.plant.obstacles
    assert sorted(proximity) == [f"obstacle_{i}" for i in range(len(obstacles))]
    for i, box in enumerate(obstacles):
        geometry = proximity[f"obstacle_{i}"]
        shape = inspector.GetShape(geometry)
        assert isinstance(shape, Box)
        np.testing.assert_array_equal(shape.size(), box.size)
        np.testing.assert_array_equal(inspector.GetPoseInFrame(geometry).translation(), box.center)
        assert inspector.GetProximityProperties(geometry) is not None
    if scenario.name == "wam":
        assert len(obstacles) == 1  # the pillar between the two target areas


def test_visualizer_only_with_a_meshcat(built):
    scenario, trial = built
    assert trial.visualizer is None
    assert not any(isinstance(s, MeshcatVisualizer) for s in trial.diagram.GetSystems())
    with local_meshcat() as meshcat:
        visual = build_trial_diagram(scenario, meshcat)
        assert visual.visualizer is not None
        assert any(isinstance(s, MeshcatVisualizer) for s in visual.diagram.GetSystems())
        del visual


@pytest.mark.parametrize("control", ["explicit", "implicit"])
def test_without_gravity_compensation_there_is_none(control):
    scenario = load_scenario("wam")
    plant = dataclasses.replace(scenario.plant, gravity_compensation=False, control=control)
    trial = build_trial_diagram(scenario.replace(plant=plant))
    assert not trial.diagram.HasSubsystemNamed("gravity_compensation")
    assert not trial.diagram.HasSubsystemNamed("actuation_map")
    if control == "explicit":  # the controller's own model has no gravity
        context = trial.diagram.CreateDefaultContext()
        controller = trial.diagram.GetSubsystemByName("joint_controller")
        posture = np.asarray(scenario.plant.start_posture)
        trial.plant.SetPositions(trial.plant.GetMyMutableContextFromRoot(context), posture)
        ds_context = trial.ds_gmr.GetMyMutableContextFromRoot(context)
        trial.ds_gmr.SetSpringDamperState(ds_context, posture)
        actuation = controller.get_output_port_actuation().Eval(
            controller.GetMyContextFromRoot(context)
        )
        np.testing.assert_allclose(actuation, 0.0, atol=1e-12)


def test_ds_period_of_the_scenario_is_used():
    scenario = load_scenario("reaching")
    simulation = dataclasses.replace(scenario.simulation, ds_period=0.01)
    trial = build_trial_diagram(scenario.replace(simulation=simulation))
    assert trial.ds_gmr.period == 0.01


def test_wrong_number_of_gains_is_an_error():
    scenario = load_scenario("wam")
    plant = dataclasses.replace(scenario.plant, kp=[1.0] * 3, kd=[1.0] * 3)
    with pytest.raises(ValueError, match="one PD gain per actuated joint"):
        build_trial_diagram(scenario.replace(plant=plant))


# --- Graphviz source and the committed SVGs --------------------------------------------


@pytest.mark.parametrize("name", SCENARIOS)
def test_graphviz_source_is_reproducible(name):
    """Two builds in one process give the same text (Drake's raw ids differ between them)."""
    scenario = load_scenario(name)
    first, second = diagram_dot(scenario), diagram_dot(scenario)
    assert first == second
    assert first.startswith("digraph _0 {")
    for subsystem in ("name=ds_gmr", "name=plant", "name=joint_controller", "name=state_log"):
        assert subsystem in first


def test_normalize_graphviz_renumbers_ids_and_sorts_edges():
    first = (
        "digraph _70 {\nsubgraph cluster70diagram {\nsubgraph clusters70out {\ns70out [x];\n}\n"
        "s2 [a];\ns67 [b];\ns2:y0:e -> s67:u0:w\ns67:y0:e -> s70out:0:w [color=green];\n}\n}"
    )
    second = (
        "digraph _138 {\nsubgraph cluster138diagram {\nsubgraph clusters138out {\ns138out [x];\n"
        "}\ns71 [a];\ns135 [b];\ns135:y0:e -> s138out:0:w [color=green];\n"
        "s71:y0:e -> s135:u0:w\n}\n}"
    )
    normal = normalize_graphviz(first)
    assert normal == normalize_graphviz(second)
    assert normal.splitlines()[:4] == [
        "digraph _0 {",
        "subgraph cluster0diagram {",
        "subgraph clusters0out {",
        "s0out [x];",
    ]
    assert "s1:y0:e -> s2:u0:w" in normal
    assert normalize_graphviz(normal) == normal


@pytest.mark.parametrize("name", SCENARIOS)
def test_committed_svg_matches_the_code(name):
    svg_path = SCENARIOS_DIR / f"{name}.svg"
    assert svg_path.is_file(), (
        f"{svg_path} is missing: run `tpdrake diagram {name} -o diagrams/{name}.svg` and commit it"
    )
    svg = svg_path.read_text()
    assert "<svg" in svg and "ds_gmr" in svg
    expected = hashlib.sha256(diagram_dot(load_scenario(name)).encode()).hexdigest()
    assert svg_source_digest(svg) == expected, (
        f"{svg_path} is out of date: run `tpdrake diagram {name} -o diagrams/{name}.svg`"
    )


def test_svg_without_marker_has_no_digest():
    assert svg_source_digest("<svg></svg>") is None


def test_the_diagram_command_takes_set_overrides(tmp_path, capsys):
    """``tpdrake diagram --set`` draws the diagram of the changed scenario."""
    from tpdrake import cli

    wam = load_scenario("wam")
    implicit = wam.replace(plant=dataclasses.replace(wam.plant, control="implicit"))
    svg = tmp_path / "implicit.svg"
    assert cli.main(["diagram", "wam", "--set", "plant.control=implicit", "-o", str(svg)]) == 0
    capsys.readouterr()
    text = svg.read_text()
    digest = svg_source_digest(text)
    assert digest == hashlib.sha256(diagram_dot(implicit).encode()).hexdigest()
    assert digest != hashlib.sha256(diagram_dot(wam).encode()).hexdigest()
    assert "gravity_compensation" in text
