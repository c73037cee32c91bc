"""Diagram builders: a scenario becomes a Drake Diagram.

The trial diagram reads, left to right (``plant.control: explicit``, the default)::

    ds_gmr (DS-GMR attractor + spring-damper) --desired_state--> joint_controller
    plant --state--> joint_controller (PD + gravity feed-forward) --actuation--> plant
    plant <--> scene_graph (obstacle collision geometry) [--> meshcat visualizer]
    plant --state--> state_log;  ds_gmr --desired_state--> desired_log
    [plant --whole state--> object_log, with free objects such as the push task's box]
    [push_source --spatial_forces--> plant.applied_spatial_force, when built with pushes]
    [plant --state--> ds_gmr.robot_state, with simulation.coupling other than open_loop]

and with ``plant.control: implicit``::

    ds_gmr --desired_state--> plant (PD-controlled actuators, solved with the step)
    plant --state--> gravity_compensation --> actuation_map --> plant.actuation

The two loggers record the robot's state and the desired state at every
plant step, for the trial's diagnostics (:mod:`tpdrake.drake.simulation`).
"""

import re
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains
from pydrake.systems.controllers import InverseDynamics, JointStiffnessController
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, VectorLogSink

from tpdrake.config import Scenario
from tpdrake.drake.disturbances import PushSource
from tpdrake.drake.objects import add_scene_objects
from tpdrake.drake.robots import add_obstacles, add_robot
from tpdrake.drake.systems.ds_gmr import DsGmrSystem
from tpdrake.numerics.trajectory import SpringDamper


@dataclass(frozen=True, eq=False)
class TrialDiagram:
    """A built trial diagram and handles to its parts.

    ``state_log`` records the robot's state ``[q; v]`` and ``desired_log`` the
    DS-GMR desired state ``[q_d; v_d]``, both at every plant step (from the
    trial's start, the state at the start of each step); ``object_log``, only
    when free objects share the plant (the push task's box), the whole
    plant's state at the same times.
    """

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: ModelInstanceIndex
    ds_gmr: DsGmrSystem
    visualizer: MeshcatVisualizer | None
    state_log: VectorLogSink
    desired_log: VectorLogSink
    object_log: VectorLogSink | None = None
    push_source: PushSource | None = None


def add_plant(builder: DiagramBuilder, scenario: Scenario):
    """A discrete MultibodyPlant with the robot and the obstacles.

    With ``plant.control: implicit`` the robot's actuators get the scenario's
    PD gains (Drake's PD-controlled actuators); with ``explicit`` they have
    none and take their torques from the actuation input port. Returns
    ``(plant, scene_graph, robot)``; the plant is finalised.
    """
    config = scenario.plant
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=config.time_step)
    plant.set_name("plant")
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kLagged)
    robot = add_robot(plant, config)
    add_obstacles(plant, config)
    add_scene_objects(plant, config)
    if not config.gravity:
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    if len(actuators) != len(config.kp):
        raise ValueError(
            f"{config.model} has {len(actuators)} actuators but plant.kp has {len(config.kp)} "
            "gains; give one PD gain per actuated joint"
        )
    if config.control == "implicit":
        for actuator, kp, kd in zip(actuators, config.kp, config.kd, strict=True):
            actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    plant.Finalize()
    return plant, scene_graph, robot


def controller_model(scenario: Scenario, gravity: bool = False) -> MultibodyPlant:
    """The robot alone, without gravity (or with it): the model of a PD controller.

    :class:`JointStiffnessController` feeds its model's gravity forward; given
    this model without gravity it is the PD law alone
    (``plant.gravity_compensation: false``); with gravity, the robot's own
    feed-forward when the plant holds free objects too (the push task's box),
    whose states the controller must not see.
    """
    config = scenario.plant
    plant = MultibodyPlant(time_step=config.time_step)
    add_robot(plant, config)
    if not (gravity and config.gravity):
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    return plant


def robot_is_alone(plant: MultibodyPlant, robot: ModelInstanceIndex) -> bool:
    """True when the robot's states are all the plant's (no free objects beside it)."""
    return plant.num_multibody_states() == plant.num_multibody_states(robot)


def add_explicit_control(
    builder: DiagramBuilder,
    scenario: Scenario,
    plant: MultibodyPlant,
    robot: ModelInstanceIndex,
    desired_state: OutputPort,
) -> JointStiffnessController:
    """The explicit joint PD law with gravity feed-forward, in C++, driving ``plant``.

    Drake's :class:`JointStiffnessController`:
    ``u = B^-1 [kp (q_d - q) + kd (v_d - v) - tau_g(q)]`` (``tau_g`` the
    plant's generalized gravity forces; the models have no force elements),
    evaluated by the discrete plant from the state at the start of its step
    and held over the step, like libbarrett's 500 Hz loop. The plant clamps
    it at the actuators' effort limits. Without ``gravity_compensation`` the
    controller's model is :func:`controller_model` (no gravity), so the law is
    the PD alone.
    """
    config = scenario.plant
    if config.gravity_compensation and robot_is_alone(plant, robot):
        model = plant
    else:
        model = controller_model(scenario, gravity=config.gravity_compensation)
    controller = JointStiffnessController(
        model, np.asarray(config.kp, dtype=float), np.asarray(config.kd, dtype=float)
    )
    builder.AddNamedSystem("joint_controller", controller)
    builder.Connect(plant.get_state_output_port(robot), controller.get_input_port_estimated_state())
    builder.Connect(desired_state, controller.get_input_port_desired_state())
    builder.Connect(controller.get_output_port_actuation(), plant.get_actuation_input_port(robot))
    return controller


def add_implicit_control(
    builder: DiagramBuilder,
    scenario: Scenario,
    plant: MultibodyPlant,
    robot: ModelInstanceIndex,
    desired_state: OutputPort,
) -> None:
    """The desired state into the plant's PD-controlled actuators, gravity fed forward.

    Gravity feed-forward: Drake's inverse dynamics in gravity-compensation
    mode, mapped from generalized forces to actuator inputs (``u = B^T tau``
    for the permutation-like actuation matrix ``B`` of a fully actuated arm).
    """
    builder.Connect(desired_state, plant.get_desired_state_input_port(robot))
    if not scenario.plant.gravity_compensation:
        return
    compensation = InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
    builder.AddNamedSystem("gravity_compensation", compensation)
    # The inverse dynamics of the whole plant: with a free box, its state too.
    if robot_is_alone(plant, robot):
        state = plant.get_state_output_port(robot)
    else:
        state = plant.get_state_output_port()
    builder.Connect(state, compensation.get_input_port_estimated_state())
    actuation_map = MatrixGain(plant.MakeActuationMatrix().T)
    builder.AddNamedSystem("actuation_map", actuation_map)
    builder.Connect(
        compensation.get_output_port_generalized_force(), actuation_map.get_input_port()
    )
    builder.Connect(actuation_map.get_output_port(), plant.get_actuation_input_port(robot))


def add_ds_gmr(
    builder: DiagramBuilder,
    scenario: Scenario,
    plant: MultibodyPlant,
    robot: ModelInstanceIndex,
    n_task_params: int | None = None,
) -> DsGmrSystem:
    """The scenario's DS-GMR system, added as ``ds_gmr`` and coupled to the robot's state.

    With ``simulation.coupling`` other than ``open_loop`` the system reads the
    robot's measured state ``[q; v]`` (the plant's state output, a state of
    the discrete plant: no algebraic loop); open loop it has no such input,
    and the diagram is the one without coupling.
    """
    simulation = scenario.simulation
    ds_gmr = DsGmrSystem(
        plant.num_positions(robot),
        SpringDamper(scenario.trajectory.stiffness, scenario.trajectory.damping_gain),
        simulation.ds_period or scenario.plant.time_step,
        n_task_params,
        simulation.coupling,
        simulation.coupling_bound,
        simulation.phase_gain,
    )
    builder.AddNamedSystem("ds_gmr", ds_gmr)
    if simulation.coupling != "open_loop":
        builder.Connect(plant.get_state_output_port(robot), ds_gmr.get_robot_state_input_port())
    return ds_gmr


def build_trial_diagram(
    scenario: Scenario, meshcat: Meshcat | None = None, pushes: bool = False
) -> TrialDiagram:
    """Build the diagram of one trial: DS-GMR system -> PD joint control -> plant.

    Parameters
    ----------
    scenario : Scenario
        Plant, gains, control law, obstacle, spring-damper, periods.
    meshcat : Meshcat, optional
        When given, a MeshcatVisualizer draws the illustration geometry.
    pushes : bool
        Add a :class:`~tpdrake.drake.disturbances.PushSource` feeding the
        plant's applied spatial forces (no push until one is set); without it
        the diagram is the undisturbed one.
    """
    builder = DiagramBuilder()

    # The robot and the world: a discrete plant (PD-controlled actuators if implicit).
    plant, scene_graph, robot = add_plant(builder, scenario)

    # The DS-GMR attractor and spring-damper, producing the desired joint state.
    ds_gmr = add_ds_gmr(builder, scenario, plant, robot)
    desired_state = ds_gmr.get_desired_state_output_port()

    # Joint PD control with gravity feed-forward, explicit (C++ controller) or implicit.
    if scenario.plant.control == "explicit":
        add_explicit_control(builder, scenario, plant, robot, desired_state)
    else:
        add_implicit_control(builder, scenario, plant, robot, desired_state)

    # The robot's state and the desired state, logged at every plant step.
    time_step = scenario.plant.time_step
    state_log = LogVectorOutput(plant.get_state_output_port(robot), builder, time_step)
    state_log.set_name("state_log")
    desired_log = LogVectorOutput(desired_state, builder, time_step)
    desired_log.set_name("desired_log")
    # With free objects (the push task's box), the whole plant's state as well.
    object_log = None
    if not robot_is_alone(plant, robot):
        object_log = LogVectorOutput(plant.get_state_output_port(), builder, time_step)
        object_log.set_name("object_log")

    # External pushes on the robot's links, only when asked for.
    push_source = None
    if pushes:
        push_source = PushSource(plant, robot)
        builder.AddNamedSystem("push_source", push_source)
        builder.Connect(
            push_source.get_spatial_forces_output_port(),
            plant.get_applied_spatial_force_input_port(),
        )

    # Visualisation, only when asked for.
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
        )

    # Exported ports, by name.
    builder.ExportOutput(plant.get_state_output_port(robot), "robot_state")
    builder.ExportOutput(desired_state, "desired_state")
    builder.ExportOutput(ds_gmr.get_attractor_output_port(), "attractor")
    diagram = builder.Build()
    diagram.set_name(f"tpdrake_{scenario.name}")
    return TrialDiagram(
        diagram,
        plant,
        scene_graph,
        robot,
        ds_gmr,
        visualizer,
        state_log,
        desired_log,
        object_log,
        push_source,
    )


def diagram_dot(scenario: Scenario) -> str:
    """The built trial diagram as Graphviz source (one level deep), reproducibly.

    ``GetGraphvizString`` names each node after its system's id, a process-wide
    counter, and lists the edges in an order that varies between builds; see
    :func:`normalize_graphviz`.
    """
    return normalize_graphviz(build_trial_diagram(scenario).diagram.GetGraphvizString(max_depth=1))


_SYSTEM_ID = re.compile(
    r"\b(digraph _|cluster|clusters|s)(\d+)(?=diagram\b|subsystems\b|out\b|in\b|\b)"
)


def normalize_graphviz(dot_source: str) -> str:
    """Graphviz source of a Drake diagram made independent of the build.

    Drake's system ids (``s67``, ``cluster70diagram``, ...) are renumbered
    0, 1, ... in order of first appearance (the diagram, then its subsystems
    in the order they were added), and every run of consecutive edge lines
    (``a -> b``) is sorted. Two builds of the same diagram then give the same
    text, so its digest can tell whether a rendered SVG is current.
    """
    renumbered: dict[str, str] = {}

    def replace(match: re.Match) -> str:
        number = renumbered.setdefault(match.group(2), str(len(renumbered)))
        return match.group(1) + number

    lines = _SYSTEM_ID.sub(replace, dot_source).split("\n")
    result: list[str] = []
    edges: list[str] = []
    for line in lines:
        if " -> " in line:
            edges.append(line)
            continue
        result.extend(sorted(edges))
        edges.clear()
        result.append(line)
    result.extend(sorted(edges))
    return "\n".join(result)


DOT_SOURCE_MARKER = "tpdrake-dot-sha256:"


def render_svg(dot_source: str) -> str:
    """Render Graphviz source to SVG with the ``dot`` program.

    The SVG carries a comment with the SHA-256 of the source, so a test can
    tell whether a committed SVG still matches the code independently of the
    Graphviz version that drew it.
    """
    import hashlib
    import shutil
    import subprocess

    if shutil.which("dot") is None:
        raise RuntimeError("Graphviz `dot` is not installed: apt-get install graphviz")
    svg = subprocess.run(
        ["dot", "-Tsvg"], input=dot_source, capture_output=True, text=True, check=True
    ).stdout
    digest = hashlib.sha256(dot_source.encode()).hexdigest()
    head, sep, tail = svg.partition("<svg")
    return f"{head}<!-- {DOT_SOURCE_MARKER}{digest} -->\n{sep}{tail}"


def svg_source_digest(svg: str) -> str | None:
    """The source digest embedded by :func:`render_svg`, or None."""
    start = svg.find(DOT_SOURCE_MARKER)
    if start < 0:
        return None
    start += len(DOT_SOURCE_MARKER)
    return svg[start : start + 64]
