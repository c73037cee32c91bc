"""A scenario checked against its model files, where the scenario enters a command.

:func:`tpdrake.config.validate_scenario` checks what the scenario
file alone can tell; what needs the model files (the robot, the scene
objects, the measured body) is checked here, on a plant built from them,
before any work starts. It sits above :mod:`tpdrake.drake.robots` and
:mod:`tpdrake.drake.objects` because it needs both.
"""

from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant

from tpdrake.config import Scenario, ScenarioError
from tpdrake.drake.objects import add_scene_objects
from tpdrake.drake.robots import JointLimits, add_robot, elbow_frame, first_line, read_joint_limits


def check_scenario_models(scenario: Scenario, source: str = "scenario") -> JointLimits:
    """Check a scenario against its model files; return the robot's joint limits.

    What the scenario file alone cannot tell (:func:`tpdrake.config.validate_scenario`
    checks the rest): the robot model reads as one robot of revolute and
    prismatic joints, has the tip frame, one actuator per PD gain and an
    elbow (a fourth joint) when an elbow rule asks for one
    (``demonstrations.planner.elbow_side_margin`` or
    ``reachability.elbow_side_margin`` > 0); the
    start posture lies within the joint limits; every ``plant.objects`` model
    reads as one model; ``measurement.body`` is a body of the plant.

    Raises
    ------
    ScenarioError
        Naming ``source``, the field and what to change.
    """

    def fail(message: str) -> ScenarioError:
        return ScenarioError(f"{source}: {message}")

    config = scenario.plant
    plant = MultibodyPlant(time_step=0.0)
    # With a SceneGraph the parser reads the geometry too, so a mesh of a package
    # that is not mapped fails here, before any work starts (the plant keeps no
    # reference to it: it must outlive the parsing).
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    try:
        robot = add_robot(plant, config)
    except ScenarioError as error:
        raise fail(str(error)) from None
    try:
        add_scene_objects(plant, config)
    except (FileNotFoundError, ValueError) as error:  # their messages name plant.objects[i]
        raise fail(first_line(error)) from None
    except RuntimeError as error:  # Drake's parser: a missing package file, malformed XML, ...
        raise fail(f"plant.objects: {first_line(error)}") from None
    plant.Finalize()
    try:
        limits = read_joint_limits(plant, robot)
    except ScenarioError as error:
        raise fail(str(error)) from None
    actuators = plant.GetJointActuatorIndices(robot)
    if len(actuators) != len(config.kp) or limits.n_dof != len(config.kp):
        raise fail(
            f"plant.kp has {len(config.kp)} gains but {config.model} has {limits.n_dof} joints "
            f"and {len(actuators)} actuators; give one PD gain per actuated joint"
        )
    if not plant.HasFrameNamed(config.tip_frame, robot):
        bodies = [plant.get_body(b).name() for b in plant.GetBodyIndices(robot)]
        raise fail(
            f"plant.tip_frame {config.tip_frame!r} is no frame of {config.model}; name one "
            f"of its frames, e.g. a body: {', '.join(bodies)}"
        )
    elbow_rules = {
        "demonstrations.planner.elbow_side_margin": scenario.demonstrations.generator == "planner"
        and scenario.demonstrations.planner.elbow_side_margin > 0,
        "reachability.elbow_side_margin": scenario.reachability.elbow_side_margin > 0,
    }
    for key, needed in elbow_rules.items():
        if needed:
            try:
                elbow_frame(plant, robot)
            except ScenarioError as error:
                raise fail(f"{key} > 0: {error}; set it to 0 for this robot") from None
    for j, value in enumerate(config.start_posture):
        if not limits.position_lower[j] <= value <= limits.position_upper[j]:
            unit = limits.unit(j, "position")
            raise fail(
                f"plant.start_posture[{j}] = {value:g} {unit} lies outside joint "
                f"{limits.names[j]!r}'s limits [{limits.position_lower[j]:g}, "
                f"{limits.position_upper[j]:g}] {unit}"
            )
    body = scenario.measurement.body
    if body and not plant.HasBodyNamed(body):
        raise fail(
            f"measurement.body {body!r} is no body of the plant; name a body of one of "
            "plant.objects"
        )
    return limits
