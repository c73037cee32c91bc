"""A scenario for a user's arm, written from its model file (``tpdrake init``).

:func:`arm_scenario` reads the robot model (a URDF or SDFormat file, or a
``package://`` URL) and makes a complete scenario for a fixed-start arm
whose tip position is the goal:

- the joints and their limits are the model's; the start posture is given,
  or the middle of the joint limits;
- PD gains from the arm's mass matrix at the start posture, critically
  damped at a bandwidth w (:mod:`tpdrake.numerics.joint_control`:
  ``kp_i = M_ii w^2``, ``kd_i = 2 M_ii w``), lowered until the explicit PD
  loop at the plant step is stable at the start posture and at the posture
  reaching the task box's centre;
- acceleration limits: the model's ``drake:acceleration`` where it has them
  (then ``plant.acceleration_limits`` stays empty), else
  :data:`FALLBACK_ACCELERATION` for the joints without one;
- a box of target positions in front of the tip (``demonstrations.planner``'s
  target ranges), checked reachable by inverse kinematics at its centre and
  corners;
- ``demonstrations.generator: none`` (the user brings demonstrations), and
  every method setting at the schema's defaults, which are the project's best
  measured ones.

What it chose and why comes back as comment lines for the written file
(:class:`ArmScenario`), written by :func:`tpdrake.config.writing.scenario_yaml`.
"""

import dataclasses
import math
import os
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.solvers import Solve

from tpdrake.config import PlantConfig, Scenario, ScenarioError
from tpdrake.config.writing import Notes
from tpdrake.drake.robots import (
    MODELS_DIR,
    PACKAGE_NAME,
    JointLimits,
    add_robot,
    base_pose,
    read_joint_limits,
)
from tpdrake.numerics.joint_control import GainChoice, stable_bandwidth

DEFAULT_BANDWIDTH = 50.0
"""Natural frequency of each joint's PD loop [rad/s]: five times that of the
DS-GMR spring-damper the joints follow (sqrt(trajectory.stiffness) = 10
rad/s), so the arm tracks its attractor closely, and well within what an
explicit loop at a few milliseconds keeps stable."""

DEFAULT_TIME_STEP = 0.002
"""The plant's and the joint controller's period [s] (a 500 Hz joint loop)."""

FALLBACK_ACCELERATION = 10.0
"""Acceleration limit [rad/s^2 or m/s^2] of a joint whose model gives none:
of the order of industrial arms' published joint limits; replace it by the
robot's own."""

BOX_OFFSET = 0.2
"""Distance of the task box's centre ahead of the start tip, as a fraction of the arm's reach."""

BOX_HALF_WIDTH = 0.1
"""Half the task box's edge in x, y and z, as a fraction of the arm's reach."""

IK_TOLERANCE = 1e-3
"""Largest distance of an IK posture's tip from its target [m]."""


@dataclass(frozen=True, eq=False)
class ArmScenario:
    """A scenario written for an arm, and what to say about its choices.

    Attributes
    ----------
    scenario : Scenario
        Validated; ``plant.package_paths`` as written (relative to the file).
    notes : Notes
        Comment lines: the header and the per-field reasons.
    messages : list of str
        What the caller should tell the user (a lowered bandwidth, a shrunk box).
    """

    scenario: Scenario
    notes: Notes
    messages: list[str]


@dataclass(frozen=True, eq=False)
class _Arm:
    """What the model says about the arm, in its finalised plant."""

    plant: MultibodyPlant
    limits: JointLimits
    tip: Frame
    damping: np.ndarray


def _model_reference(model: str, packages: Mapping[str, Path]) -> str:
    """``model`` as the scenario names it: a file inside a package folder becomes its
    ``package://`` URL (so the file moves with its package); others an absolute path."""
    if "://" in model:
        return model
    path = Path(model).expanduser().resolve()
    if not path.is_file():
        raise ScenarioError(
            f"model {model!r} is not a file or a package:// URL: give the path of a URDF or "
            "SDFormat file"
        )
    for name, folder in packages.items():
        if path.is_relative_to(folder):
            return f"package://{name}/{path.relative_to(folder).as_posix()}"
    return str(path)


def _read_arm(config: PlantConfig) -> _Arm:
    plant = MultibodyPlant(time_step=0.0)
    scene_graph = SceneGraph()  # the parser reads the geometry too: missing meshes fail here
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    robot = add_robot(plant, config)
    plant.Finalize()
    limits = read_joint_limits(plant, robot)
    if not plant.HasFrameNamed(config.tip_frame, robot):
        frames = [plant.get_body(b).name() for b in plant.GetBodyIndices(robot)]
        raise ScenarioError(
            f"--tip {config.tip_frame!r} is no frame of {config.model}; name one of its frames, "
            f"e.g. a body: {', '.join(frames)}"
        )
    actuated = {
        plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(robot)
    }
    idle = [name for name in limits.names if name not in actuated]
    if idle:
        raise ScenarioError(
            f"{config.model}: joint(s) {', '.join(idle)} have no actuator (a URDF "
            "<transmission>); tpdrake drives every joint of the arm by PD control"
        )
    damping = np.zeros(plant.num_velocities())
    for index in plant.GetJointIndices(robot):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1:
            damping[joint.velocity_start()] = joint.default_damping_vector()[0]
    return _Arm(plant, limits, plant.GetFrameByName(config.tip_frame, robot), damping)


def _start_posture(limits: JointLimits, given: Sequence[float] | None) -> np.ndarray:
    if given is None or len(given) == 0:
        lower = np.where(np.isfinite(limits.position_lower), limits.position_lower, -math.pi)
        upper = np.where(np.isfinite(limits.position_upper), limits.position_upper, math.pi)
        return 0.5 * (lower + upper)
    start = np.asarray(given, dtype=float)
    if start.shape != (limits.n_dof,):
        raise ScenarioError(
            f"--start-posture has {start.size} values; {limits.n_dof} joints "
            f"({', '.join(limits.names)}) need one each"
        )
    for j, value in enumerate(start):
        if not limits.position_lower[j] <= value <= limits.position_upper[j]:
            raise ScenarioError(
                f"--start-posture[{j}] = {value:g} lies outside joint {limits.names[j]!r}'s "
                f"limits [{limits.position_lower[j]:g}, {limits.position_upper[j]:g}]"
            )
    return start


def _mass_matrix(arm: _Arm, q: np.ndarray) -> np.ndarray:
    context = arm.plant.CreateDefaultContext()
    arm.plant.SetPositions(context, q)
    return arm.plant.CalcMassMatrix(context)


def _tip_position(arm: _Arm, q: np.ndarray) -> np.ndarray:
    context = arm.plant.CreateDefaultContext()
    arm.plant.SetPositions(context, q)
    return arm.tip.CalcPoseInWorld(context).translation()


def _reach(arm: _Arm, base: np.ndarray, rng: np.random.Generator) -> float:
    """The largest tip distance from the base over postures drawn within the joint limits [m]."""
    lower = np.where(np.isfinite(arm.limits.position_lower), arm.limits.position_lower, -math.pi)
    upper = np.where(np.isfinite(arm.limits.position_upper), arm.limits.position_upper, math.pi)
    samples = rng.uniform(lower, upper, size=(256, arm.limits.n_dof))
    return max(float(np.linalg.norm(_tip_position(arm, q) - base)) for q in samples)


def _ik(arm: _Arm, target: np.ndarray, guess: np.ndarray) -> np.ndarray | None:
    """A posture within the joint limits whose tip lies within IK_TOLERANCE of ``target``."""
    ik = InverseKinematics(arm.plant, with_joint_limits=True)
    tolerance = np.full(3, IK_TOLERANCE / math.sqrt(3.0))
    ik.AddPositionConstraint(
        arm.tip, np.zeros(3), arm.plant.world_frame(), target - tolerance, target + tolerance
    )
    ik.get_mutable_prog().AddQuadraticErrorCost(
        np.eye(arm.limits.n_dof) * 1e-3, guess, ik.q()
    )  # near the start posture: the solution an arm moving from there takes
    ik.get_mutable_prog().SetInitialGuess(ik.q(), guess)
    result = Solve(ik.prog())
    return result.GetSolution(ik.q()) if result.is_success() else None


def _task_box(arm: _Arm, config: PlantConfig, start: np.ndarray, reach: float):
    """Centre and half-widths (3,) of a reachable box in front of the tip, the centre's
    posture, and how often the box was shrunk to be reachable."""
    X_WB = base_pose(config)
    forward = X_WB.rotation().matrix()[:, 0].copy()
    forward[2] = 0.0
    forward = forward / np.linalg.norm(forward) if np.linalg.norm(forward) > 1e-6 else np.eye(3)[0]
    tip = _tip_position(arm, start)
    offset, half = BOX_OFFSET * reach, BOX_HALF_WIDTH * reach
    for shrunk in range(6):
        centre = tip + offset * forward
        corners = centre + half * np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
        centre_posture = _ik(arm, centre, start)
        if centre_posture is not None and all(
            _ik(arm, corner, centre_posture) is not None for corner in corners
        ):
            return centre, np.full(3, half), centre_posture, shrunk
        offset, half = 0.6 * offset, 0.6 * half
    raise ScenarioError(
        f"no box of targets in front of the tip (at {np.round(tip, 3).tolist()} m) is "
        "reachable from the start posture; give another --start-posture"
    )


def _gains(arm: _Arm, time_step: float, bandwidth: float, start, postures) -> GainChoice:
    """The rule's gains for the inertia at ``start``, at ``bandwidth`` or lower: stable at
    every posture of ``postures``."""
    inertia = np.diag(_mass_matrix(arm, start))
    matrices = [_mass_matrix(arm, q) for q in postures]
    return stable_bandwidth(inertia, matrices, time_step, bandwidth, joint_damping=arm.damping)


def _wrap(text: str) -> list[str]:
    """A comment paragraph as lines of the written file."""
    return textwrap.wrap(text, width=78, break_on_hyphens=False)


def _round(values: np.ndarray | Sequence[float], digits: int = 4) -> list[float]:
    return [float(f"{v:.{digits}g}") for v in np.asarray(values, dtype=float)]


def arm_scenario(
    model: str,
    tip_frame: str,
    *,
    output: Path,
    packages: Mapping[str, Path] | None = None,
    start_posture: Sequence[float] | None = None,
    bandwidth: float = DEFAULT_BANDWIDTH,
    time_step: float = DEFAULT_TIME_STEP,
    name: str = "",
    command: str = "",
) -> ArmScenario:
    """A scenario for the arm of ``model`` whose tip is ``tip_frame``.

    Parameters
    ----------
    model : str
        A URDF or SDFormat file, or a ``package://`` URL.
    tip_frame : str
        The frame whose origin is the tip (measured, drawn, exported).
    output : Path
        Where the scenario will be written: package folders are written
        relative to its folder.
    packages : mapping of str to Path, optional
        Package name -> folder, for the ``package://`` URLs the model names.
    start_posture : sequence of float, optional
        One value per joint [rad or m]; default: the middle of the joint limits.
    bandwidth : float
        Requested natural frequency of the joints' PD loops [rad/s].
    time_step : float
        The plant's and the controller's period [s].
    name : str
        The scenario's name (default: the output file's stem).
    command : str
        The command line that asked for it, recorded in the header.

    Raises
    ------
    ScenarioError
        A model that cannot be read, an unknown tip frame, joints without an
        actuator, a bad start posture, or no stable gains.
    """
    folders = {key: Path(value).expanduser().resolve() for key, value in (packages or {}).items()}
    reference = _model_reference(model, {**folders, PACKAGE_NAME: MODELS_DIR})
    reading = PlantConfig(
        model=reference,
        tip_frame=tip_frame,
        package_paths={key: str(value) for key, value in folders.items()},
    )
    arm = _read_arm(reading)
    limits = arm.limits
    start = _start_posture(limits, start_posture)
    reach = _reach(arm, base_pose(reading).translation(), np.random.default_rng(0))
    centre, half, centre_posture, shrunk = _task_box(arm, reading, start, reach)
    try:
        gains = _gains(arm, time_step, bandwidth, start, (start, centre_posture))
    except ValueError as error:
        raise ScenarioError(f"{reference}: {error}") from None
    given = np.isfinite(limits.acceleration)
    acceleration = np.where(given, limits.acceleration, FALLBACK_ACCELERATION)

    defaults = Scenario()
    written_packages = {
        key: os.path.relpath(value, output.resolve().parent) for key, value in folders.items()
    }
    plant = dataclasses.replace(
        defaults.plant,
        model=reference,
        package_paths=written_packages,
        tip_frame=tip_frame,
        time_step=time_step,
        kp=_round(gains.kp),
        kd=_round(gains.kd),
        acceleration_limits=[] if given.all() else _round(acceleration),
        start_posture=_round(start, 6),
    )
    planner = dataclasses.replace(
        defaults.demonstrations.planner,
        target_x=_round([centre[0] - half[0], centre[0] + half[0]]),
        target_abs_y=_round([max(0.0, abs(centre[1]) - half[1]), abs(centre[1]) + half[1]]),
        target_z=_round([centre[2] - half[2], centre[2] + half[2]]),
    )
    demonstrations = dataclasses.replace(defaults.demonstrations, generator="none", planner=planner)
    scenario = defaults.replace(
        name=name or output.stem, plant=plant, demonstrations=demonstrations
    )

    M = _mass_matrix(arm, start)
    joints = [
        f"  {n} ({k}): limits [{lo:.4g}, {hi:.4g}], M_ii {m:.4g} at the start posture"
        for n, k, lo, hi, m in zip(
            limits.names,
            limits.kinds,
            limits.position_lower,
            limits.position_upper,
            np.diag(M),
            strict=True,
        )
    ]
    header = [
        *_wrap(
            f"Scenario for the arm of {reference}, tip frame {tip_frame!r}, written by "
            f"`{command or 'tpdrake init'}`."
        ),
        *_wrap(
            "Every field is below with its meaning; the method's settings are the schema's "
            "defaults (tpdrake/config/schema.py), the project's best measured ones."
        ),
        f"Joints, read from the model ({limits.n_dof}):",
        *joints,
        *_wrap(
            f"The base is welded at plant.base_position / base_rpy; the tip reaches "
            f"{reach:.3g} m from it."
        ),
    ]
    lowered = (
        f" (lowered from the requested {gains.requested:g} rad/s: the explicit loop was "
        "unstable above)"
        if gains.lowered
        else ""
    )
    gain_rule = _wrap(
        f"tpdrake init: critically damped at w = {gains.bandwidth:.4g} rad/s{lowered}, each "
        "joint with its own inertia M_ii at the start posture: kp_i = M_ii w^2, kd_i = 2 M_ii "
        "w. The explicit PD loop at this time_step is stable there and at the posture "
        f"reaching the task box's centre (spectral radius {gains.spectral_radius:.4f} < 1). "
        "Raise w (tpdrake init --bandwidth) for stiffer tracking, lower it if trials oscillate."
    )
    if given.all():
        acceleration_note = _wrap(
            "tpdrake init: empty, so the model's drake:acceleration limits apply: "
            f"{_round(limits.acceleration)}."
        )
    else:
        missing = [n for n, ok in zip(limits.names, given, strict=True) if not ok]
        acceleration_note = _wrap(
            f"tpdrake init: the model gives none for {', '.join(missing)}: "
            f"{FALLBACK_ACCELERATION:g} there (of the order of industrial arms' limits); put "
            "your robot's own here."
        )
    start_note = _wrap(
        "tpdrake init: "
        + ("as given" if start_posture else "the middle of the joint limits")
        + "; demonstrations start here."
    )
    box_note = _wrap(
        "tpdrake init: a box of targets in front of the start tip "
        f"({np.round(_tip_position(arm, start), 3).tolist()} m): centre "
        f"{np.round(centre, 3).tolist()} m, edges {2 * half[0]:.3g} m, reachable by IK at its "
        "centre and corners. The planner generator (generator: planner) draws its targets "
        "here, to either side in y."
    )
    notes = Notes(
        extra={
            "plant.kp": gain_rule,
            "plant.acceleration_limits": acceleration_note,
            "plant.start_posture": start_note,
            "plant.package_paths": ["tpdrake init: relative to this file's folder."]
            if written_packages
            else [],
            "demonstrations.generator": _wrap(
                "tpdrake init: none: bring demonstrations (--demos) that start at "
                "plant.start_posture and rest at the end; set it to planner to plan them."
            ),
            "demonstrations.planner.target_x": box_note,
        },
        omit=frozenset({"demonstrations.reaching", "demonstrations.push"}),
        header=header,
    )
    messages = []
    if gains.lowered:
        messages.append(
            f"bandwidth lowered from {gains.requested:g} to {gains.bandwidth:.4g} rad/s: the "
            f"explicit PD loop at the {time_step} s step is unstable above"
        )
    if shrunk:
        messages.append(f"the task box was shrunk {shrunk} times to be reachable")
    return ArmScenario(scenario, notes, messages)
