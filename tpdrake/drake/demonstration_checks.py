"""The user's demonstrations checked against the scenario: where they start, how they end.

Every trial starts from the scenario's start (``plant.start_posture``, or the
start point of its task parameters) at rest, and the DS-GMR model of a
demonstration pulls the robot along the demonstration's attractor
``y = x + (Kv x' + x'') / Kp`` (Eq. 1 inverted), held at its last value
after the motion. Two properties of a demonstration follow:

- **Its start.** A demonstration that starts ``delta`` away from the trials'
  start makes every reproduction begin with a step of the attractor: an
  acceleration ``Kp delta`` at t = 0. Beyond ``delta_j = a_j / Kp`` on a
  joint (``a_j`` its acceleration limit, ``plant.acceleration_limits`` or the
  model's ``drake:acceleration``) that step alone exceeds the joint's limit:
  the reproductions cannot leave for the real robot, and their start is the
  model's transient, not the demonstration. Such demonstrations are refused
  (:func:`check_starts`), naming the demonstration, its joint-space distance
  and the tolerance. A robot without acceleration limits cannot be judged so:
  its largest start offset is reported instead.
- **Its end.** A demonstration still moving at its last sample has an
  attractor that ends ``(Kv v + a) / Kp`` past it (``v``, ``a`` the last
  sample's velocity and acceleration, by the encoding's own finite
  differences): its model comes to rest about that far beyond the
  demonstrated end, in joint space, and at the tip by forward kinematics.
  When that tip distance exceeds ``demonstrations.rest_tolerance``,
  :func:`end_at_rest_warning` says so in one line for the file (the worst
  demonstration, its end speed, the expected settling distance).

Generated demonstrations pass both by construction (they start at the start
and end at rest); these checks are for ``--demos`` files.
"""

from collections.abc import Callable

import numpy as np

from tpdrake.config import Scenario, ScenarioError
from tpdrake.drake.robots import JointLimits, acceleration_limits, joint_limits
from tpdrake.drake.simulation import TipKinematics
from tpdrake.learner import spring_damper_for, start_position
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations


def start_offsets(demos: Demonstrations, scenario: Scenario) -> np.ndarray:
    """Each demonstration's first sample minus where its trials start, shape (P, n_dof)."""
    starts = np.array([start_position(scenario, params) for params in demos.task_params])
    return demos.positions[:, 0, :] - starts


def start_tolerances(scenario: Scenario, accelerations: np.ndarray) -> np.ndarray:
    """Largest start offset per joint (n_dof,): ``acceleration limit / Kp`` [rad or m].

    An offset beyond it makes the reproduction's first step, ``Kp`` times the
    offset, exceed the joint's acceleration limit.
    """
    return np.asarray(accelerations, dtype=float) / scenario.trajectory.stiffness


def _unit(limits: JointLimits, joints: np.ndarray | None = None) -> str:
    """The position unit of the given joints (all by default): rad, m, or both."""
    kinds = np.asarray(limits.kinds)[slice(None) if joints is None else joints]
    units = {"rad" if kind == "revolute" else "m" for kind in kinds}
    return units.pop() if len(units) == 1 else "rad or m"


def _start_name(scenario: Scenario) -> str:
    if scenario.start_in_task_params:
        return "its start point (the first task parameters)"
    return "plant.start_posture"


def check_starts(
    demos: Demonstrations,
    scenario: Scenario,
    limits: JointLimits,
    accelerations: np.ndarray,
    source: str = "demonstrations",
) -> None:
    """Refuse demonstrations that start beyond :func:`start_tolerances` from the trials' start.

    Raises
    ------
    DemonstrationError
        Naming the first such demonstration (and how many there are), its
        joint-space distance from the start, the worst joint's offset and its
        tolerance.
    """
    offsets = start_offsets(demos, scenario)
    tolerances = start_tolerances(scenario, accelerations)
    ratios = np.abs(offsets) / tolerances  # (P, n_dof); > 1 beyond the tolerance
    beyond = np.flatnonzero(ratios.max(axis=1) > 1.0)
    if beyond.size == 0:
        return
    demo = int(beyond[0])
    joint = int(np.argmax(ratios[demo]))
    distance = float(np.linalg.norm(offsets[demo]))
    unit = _unit(limits, np.array([joint]))
    others = f" (and {beyond.size - 1} more)" if beyond.size > 1 else ""
    raise DemonstrationError(
        f"{source}: demonstration {demo}{others} starts {distance:.3g} {_unit(limits)} "
        f"(joint-space distance) from {_start_name(scenario)}, {offsets[demo, joint]:+.3g} "
        f"{unit} on joint {limits.names[joint]!r}, beyond its tolerance "
        f"{tolerances[joint]:.3g} {unit} (acceleration limit / trajectory.stiffness: the "
        "reproduction's first step would exceed the joint's acceleration limit); record the "
        "demonstrations from where the trials start, or set plant.start_posture to it"
    )


def settling_offsets(demos: Demonstrations, scenario: Scenario) -> np.ndarray:
    """How far past its last sample each demonstration's model settles, shape (P, n_dof).

    The attractor's last value less the last sample: ``(Kv v + a) / Kp`` with
    the encoding's own finite differences
    (:meth:`tpdrake.numerics.trajectory.SpringDamper.attractor`) [rad or m].
    """
    attractor = spring_damper_for(scenario).attractor(demos.positions, demos.dt)
    return attractor[:, -1, :] - demos.positions[:, -1, :]


def end_speeds(demos: Demonstrations) -> np.ndarray:
    """Joint-space speed of each demonstration at its last sample (P,) [rad/s or m/s]."""
    velocity = np.gradient(demos.positions, demos.dt, axis=1, edge_order=2)
    return np.linalg.norm(velocity[:, -1, :], axis=1)


def end_at_rest_warning(
    demos: Demonstrations,
    scenario: Scenario,
    tip_path: Callable[[np.ndarray], np.ndarray],
    limits: JointLimits,
    source: str = "demonstrations",
) -> str | None:
    """One line on the demonstrations whose models settle beyond their end, or None.

    A demonstration counts when its model's resting tip lies more than
    ``demonstrations.rest_tolerance`` from its last sample's tip
    (:func:`settling_offsets`, then ``tip_path``, forward kinematics
    (S, n_dof) -> (S, 3)); the line names how many, and the worst one's end
    speed and settling distance in joint space and at the tip.
    """
    offsets = settling_offsets(demos, scenario)
    ends = demos.positions[:, -1, :]
    tips = tip_path(np.vstack([ends, ends + offsets]))
    tip_distances = np.linalg.norm(tips[demos.n_demos :] - tips[: demos.n_demos], axis=1)
    moving = np.flatnonzero(tip_distances > scenario.demonstrations.rest_tolerance)
    if moving.size == 0:
        return None
    worst = int(moving[np.argmax(tip_distances[moving])])
    unit = _unit(limits)
    return (
        f"{source}: {moving.size} of {demos.n_demos} demonstrations do not end at rest; "
        f"demonstration {worst} ends at {end_speeds(demos)[worst]:.3g} {unit}/s, so its model "
        f"settles about {np.linalg.norm(offsets[worst]):.3g} {unit} past its end in joint space "
        f"({tip_distances[worst] * 1000:.1f} mm at the tip; |Kv v + a| / Kp, Kp = "
        f"{scenario.trajectory.stiffness:g}): record each until the robot is still (e.g. "
        "0.5 s at rest at the end)"
    )


def check_demonstrations(
    demos: Demonstrations, scenario: Scenario, source: str = "demonstrations"
) -> list[str]:
    """Check the user's demonstrations against the scenario; the warnings to print.

    Refuses a start beyond :func:`start_tolerances` (:func:`check_starts`);
    warns of demonstrations that do not end at rest
    (:func:`end_at_rest_warning`), and of a start that cannot be judged for
    want of acceleration limits. Call after the demonstrations' dimensions
    and joint limits are checked.

    Raises
    ------
    DemonstrationError
        A demonstration starting too far from the trials' start.
    """
    limits = joint_limits(scenario.plant)
    warnings = []
    try:
        accelerations = acceleration_limits(scenario.plant, limits)
    except ScenarioError:
        largest = float(np.abs(start_offsets(demos, scenario)).max())
        warnings.append(
            f"{source}: the starts are not checked (no acceleration limits: "
            f"plant.acceleration_limits); the largest start offset is {largest:.3g} "
            f"{_unit(limits)}"
        )
    else:
        check_starts(demos, scenario, limits, accelerations, source)
    end = end_at_rest_warning(demos, scenario, TipKinematics(scenario), limits, source)
    if end is not None:
        warnings.append(end)
    return warnings
