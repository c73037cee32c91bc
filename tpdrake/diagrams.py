"""Diagram builders: a scenario becomes a Drake Diagram.

The trial diagram reads, left to right::

    ds_gmr (DS-GMR attractor + spring-damper) --desired_state--> plant (PD joint control)
    plant --state--> gravity_compensation --> actuation_map --> plant.actuation
    plant <--> scene_graph (obstacle collision geometry) [--> meshcat visualizer]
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
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from tpdrake.objects import add_scene_objects
from tpdrake.robots import add_obstacles, add_robot
from tpdrake.scenario import Scenario
from tpdrake.systems.ds_gmr import DsGmrSystem
from tpdrake.trajectory import SpringDamper


@dataclass(frozen=True, eq=False)
class TrialDiagram:
    """A built trial diagram and handles to its parts."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: ModelInstanceIndex
    ds_gmr: DsGmrSystem
    visualizer: MeshcatVisualizer | None


def add_plant(builder: DiagramBuilder, scenario: Scenario):
    """A discrete MultibodyPlant with the robot under PD joint control and the obstacles.

    Returns ``(plant, scene_graph, robot)``; the plant is finalised.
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
    for actuator, kp, kd in zip(actuators, config.kp, config.kd, strict=True):
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    plant.Finalize()
    return plant, scene_graph, robot


def whole_state_port(plant: MultibodyPlant, robot: ModelInstanceIndex):
    """The plant's state port that covers all its states: the robot's when it is alone,
    the whole plant's when free objects (a box) add states of their own."""
    if plant.num_multibody_states() == plant.num_multibody_states(robot):
        return plant.get_state_output_port(robot)
    return plant.get_state_output_port()


def build_trial_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> TrialDiagram:
    """Build the diagram of one trial: DS-GMR system -> PD-controlled plant.

    Parameters
    ----------
    scenario : Scenario
        Plant, gains, obstacle, spring-damper, periods.
    meshcat : Meshcat, optional
        When given, a MeshcatVisualizer draws the illustration geometry.
    """
    builder = DiagramBuilder()

    # The robot and the world: a discrete plant with PD-controlled actuators.
    plant, scene_graph, robot = add_plant(builder, scenario)
    n_dof = plant.num_positions(robot)

    # The DS-GMR attractor and spring-damper, feeding the desired joint state.
    period = scenario.simulation.ds_period or scenario.plant.time_step
    spring_damper = SpringDamper(scenario.trajectory.stiffness, scenario.trajectory.damping_gain)
    ds_gmr = DsGmrSystem(n_dof, spring_damper, period)
    builder.AddNamedSystem("ds_gmr", ds_gmr)
    builder.Connect(
        ds_gmr.get_desired_state_output_port(), plant.get_desired_state_input_port(robot)
    )

    # Gravity feed-forward: Drake's inverse dynamics in gravity-compensation mode,
    # mapped from generalized forces to actuator inputs (u = B^T tau for the
    # permutation-like actuation matrix B of a fully actuated arm).
    if scenario.plant.gravity_compensation:
        compensation = InverseDynamics(
            plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation
        )
        builder.AddNamedSystem("gravity_compensation", compensation)
        builder.Connect(
            whole_state_port(plant, robot), compensation.get_input_port_estimated_state()
        )
        actuation_map = MatrixGain(plant.MakeActuationMatrix().T)
        builder.AddNamedSystem("actuation_map", actuation_map)
        builder.Connect(
            compensation.get_output_port_generalized_force(), actuation_map.get_input_port()
        )
        builder.Connect(actuation_map.get_output_port(), plant.get_actuation_input_port(robot))

    # Visualisation, only when asked for.
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
        )

    # Exported ports, by name.
    builder.ExportOutput(plant.get_state_output_port(robot), "robot_state")
    builder.ExportOutput(ds_gmr.get_desired_state_output_port(), "desired_state")
    builder.ExportOutput(ds_gmr.get_attractor_output_port(), "attractor")
    diagram = builder.Build()
    diagram.set_name(f"tpdrake_{scenario.name}")
    return TrialDiagram(diagram, plant, scene_graph, robot, ds_gmr, visualizer)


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
