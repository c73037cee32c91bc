"""Trajectories that leave for a real arm: checked against the robot's limits first.

``tpdrake reproduce --save-trajectory`` writes the DS-GMR reference
(``t``, ``q_desired``, ``v_desired``) for a joint-position controller:
:func:`export_reproduction` takes it from the trial's own DS-GMR update
(:func:`tpdrake.drake.reference.trial_reference`) over the motion and the
settle phase, and ends it at the first sample from which it stays at rest
(:func:`tpdrake.drake.reference.rest_index`); one still moving at the end of
the settle phase is refused (:class:`NotAtRestError`, naming the joint, its
speed and the time). Before anything is written, :func:`prepare_export`
checks it against the robot's
joint position, velocity and effort limits from its model file (URDF
``<limit>``) and the scenario's ``plant.acceleration_limits``; the effort is
the inverse dynamics of the planned motion in gravity (Drake's
``CalcInverseDynamics`` minus ``CalcGravityGeneralizedForces``), what the
arm's motors must give to follow it. A trajectory over a limit is refused
(:class:`LimitError`, naming the joint, the limit, the value and the time)
unless it is slowed down (``time_scale`` S > 1) or the caller overrides.

Slowing down by S (``q_S(t) = q(t / S)``) and the limit arithmetic, all
numpy, are :mod:`tpdrake.drake.trajectory_limits`'s (imported from here
too); only :class:`InverseDynamics`, :func:`prepare_export` and
:func:`export_reproduction` use Drake.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from tpdrake.config import Scenario
from tpdrake.drake.reference import (
    REST_ACCELERATION,
    REST_SPEED,
    TrialReference,
    rest_index,
    trial_reference,
)
from tpdrake.drake.robots import read_joint_limits, robot_plant
from tpdrake.drake.trajectory_limits import (
    QUANTITIES,
    Efforts,
    ExportLimits,
    JointTrajectory,
    Violation,
    limit_violations,
    smallest_time_scale,
    time_scaled,
)
from tpdrake.errors import UserError
from tpdrake.numerics.trajectory import TrajectoryModel

__all__ = [
    "EXTRA_SETTLE",
    "QUANTITIES",
    "Efforts",
    "Ending",
    "Export",
    "ExportLimits",
    "InverseDynamics",
    "JointTrajectory",
    "LimitError",
    "NotAtRestError",
    "Violation",
    "export_reproduction",
    "limit_violations",
    "prepare_export",
    "smallest_time_scale",
    "time_scaled",
]


class LimitError(UserError, ValueError):
    """A trajectory for the real arm over the robot's limits (the message says which, and
    what to do)."""


class NotAtRestError(UserError, ValueError):
    """A reference still moving at the end of the trial's settle phase (the message names
    the joint, its speed and the time, and what to change)."""


def _severity(violation: Violation) -> float:
    """How much slower a violation alone needs the trajectory to be (inf: no timing
    fixes it); efforts ranked like accelerations (they scale with 1 / S^2 at most)."""
    if violation.quantity == "position":
        return math.inf
    ratio = abs(violation.value) / violation.limit
    return ratio if violation.quantity == "velocity" else math.sqrt(ratio)


class InverseDynamics:
    """The efforts a robot's motors give to follow a trajectory, in gravity.

    A continuous MultibodyPlant of the robot alone (its model file; gravity
    on, as on the real arm, whatever the simulation's ``plant.gravity``).

    Parameters
    ----------
    scenario : Scenario
        Its ``plant.model``.
    """

    def __init__(self, scenario: Scenario):
        from pydrake.multibody.tree import MultibodyForces

        self.plant, self.robot = robot_plant(scenario.plant)
        self.limits = read_joint_limits(self.plant, self.robot)
        self._context = self.plant.CreateDefaultContext()
        self._no_forces = MultibodyForces(self.plant)

    def efforts(self, trajectory: JointTrajectory) -> Efforts:
        """:class:`Efforts` (T, n_dof) of ``trajectory``: ``-tau_g(q)`` and
        ``M(q) a + C(q, v) v`` (Drake's ``CalcInverseDynamics`` without applied forces)."""
        plant, context, robot = self.plant, self._context, self.robot
        accelerations = trajectory.accelerations
        static = np.empty_like(trajectory.q)
        dynamic = np.empty_like(trajectory.q)
        for k in range(trajectory.t.size):
            plant.SetPositions(context, robot, trajectory.q[k])
            plant.SetVelocities(context, robot, trajectory.v[k])
            static[k] = -plant.CalcGravityGeneralizedForces(context)
            dynamic[k] = plant.CalcInverseDynamics(context, accelerations[k], self._no_forces)
        return Efforts(static, dynamic)


@dataclass(frozen=True, eq=False)
class Export:
    """A trajectory ready to leave, with what its check found.

    Attributes
    ----------
    trajectory : JointTrajectory
        The (time-scaled) trajectory to write.
    time_scale : float
        S it was slowed down by.
    violations : list of Violation
        Its limits exceeded (empty: it passes).
    suggested_time_scale : float or None
        When it does not pass: the smallest S (from the original, rounded up
        to 0.01, checked) that passes; None when no S does.
    peak_fraction : dict of str to float
        Per quantity, the largest ``|value| / limit`` over joints and samples
        (for a position, the largest distance from the middle of the joint's
        range over half the range: 1 on a limit).
    ending : Ending or None
        How a reproduction's reference ends (:func:`export_reproduction`; None
        from :func:`prepare_export` alone).
    """

    trajectory: JointTrajectory
    time_scale: float
    violations: list[Violation]
    suggested_time_scale: float | None
    peak_fraction: dict[str, float]
    ending: "Ending | None" = None

    @property
    def passes(self) -> bool:
        """True when no limit is exceeded."""
        return not self.violations

    def problem(self) -> str:
        """What is wrong, in one line: the worst violation (a position first, then the
        one that needs the most slowing down) and how many more."""
        first = max(self.violations, key=_severity)
        more = len(self.violations) - 1
        others = f" (and {more} more joint limit{'s' if more > 1 else ''} exceeded)" if more else ""
        scaled = f" slowed down {self.time_scale:g}x" if self.time_scale != 1.0 else ""
        return f"the trajectory{scaled} exceeds {first.describe()}{others}"

    def summary(self) -> str:
        """One line: :meth:`problem` and what to do."""
        if self.suggested_time_scale is None:
            remedy = (
                "no slower timing fixes this (a position or the effort against gravity); "
                "change the query or the model, or pass --ignore-limits to write it anyway"
            )
        else:
            remedy = (
                f"slow it down with --time-scale {self.suggested_time_scale:.2f} (the smallest "
                "that passes), or pass --ignore-limits to write it anyway"
            )
        return f"{self.problem()}; {remedy}"


def _peak_fractions(
    trajectory: JointTrajectory, efforts: Efforts, limits: ExportLimits
) -> dict[str, float]:
    joints = limits.joints
    middle = 0.5 * (joints.position_lower + joints.position_upper)
    half_range = 0.5 * (joints.position_upper - joints.position_lower)
    with np.errstate(divide="ignore", invalid="ignore"):
        fractions = {
            "position": np.abs(trajectory.q - middle) / half_range,
            "velocity": np.abs(trajectory.v) / joints.velocity,
            "acceleration": np.abs(trajectory.accelerations) / limits.acceleration,
            "effort": np.abs(efforts.total) / joints.effort,
        }
    return {name: float(np.nan_to_num(value, nan=0.0).max()) for name, value in fractions.items()}


def prepare_export(
    trajectory: JointTrajectory,
    scenario: Scenario,
    time_scale: float = 1.0,
    dynamics: InverseDynamics | None = None,
) -> Export:
    """Slow ``trajectory`` down by ``time_scale`` and check it against the robot's limits.

    Parameters
    ----------
    trajectory : JointTrajectory
        The reference at the plant's period (``scenario.plant.time_step``).
    scenario : Scenario
        The robot (``plant.model``) and ``plant.acceleration_limits``.
    time_scale : float
        S >= 1; the result is resampled at ``scenario.plant.time_step``.
    dynamics : InverseDynamics, optional
        Reused when given (it parses the robot once).
    """
    dynamics = InverseDynamics(scenario) if dynamics is None else dynamics
    limits = ExportLimits(dynamics.limits, np.asarray(scenario.plant.acceleration_limits, float))
    dt = scenario.plant.time_step
    scaled = time_scaled(trajectory, time_scale, dt)
    efforts = dynamics.efforts(scaled)
    violations = limit_violations(scaled, efforts, limits)
    suggestion = None
    if violations:
        original = efforts if scaled is trajectory else dynamics.efforts(trajectory)
        suggestion = smallest_time_scale(trajectory, original, limits)
        # Rounded up to 0.01 and checked on the resampled trajectory (which lies
        # between the original's samples); a few percent more if that is not enough.
        for _ in range(10):
            if suggestion is None:
                break
            suggestion = math.ceil(round(suggestion * 100.0, 6)) / 100.0
            candidate = time_scaled(trajectory, suggestion, dt)
            if not limit_violations(candidate, dynamics.efforts(candidate), limits):
                break
            suggestion *= 1.01
        else:
            suggestion = None
    return Export(
        scaled, time_scale, violations, suggestion, _peak_fractions(scaled, efforts, limits)
    )


@dataclass(frozen=True)
class Ending:
    """How an exported reference ends, on its (time-scaled) clock.

    Attributes
    ----------
    motion_end : float
        End of the demonstrated motion: the trial's settle phase begins [s].
    attractor_hold : float
        From when the attractor is constant [s].
    hold_start : float
        The last sample's time: from here the reference is at rest and the arm
        holds ``q_desired[-1]`` [s].
    final_speed : float
        The largest desired joint speed at the last sample [rad/s or m/s].
    """

    motion_end: float
    attractor_hold: float
    hold_start: float
    final_speed: float

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory file's keys for the ending, with the tolerances of rest."""
        return {
            "motion_end": np.array(self.motion_end),
            "attractor_hold": np.array(self.attractor_hold),
            "hold_start": np.array(self.hold_start),
            "rest_speed": np.array(REST_SPEED),
            "rest_acceleration": np.array(REST_ACCELERATION),
        }


EXTRA_SETTLE = 10.0
"""How much longer than the settle phase a reference still moving is followed to say
which ``simulation.settle`` would let it come to rest [s]."""


def export_reproduction(
    scenario: Scenario,
    model: TrajectoryModel,
    task_params: np.ndarray,
    time_scale: float = 1.0,
    dynamics: InverseDynamics | None = None,
) -> Export:
    """The reference a trial of ``model`` follows for ``task_params``, ended at rest, checked.

    The trial's desired states (:func:`~tpdrake.drake.reference.trial_reference`)
    up to the first sample from which they stay at rest, slowed down by
    ``time_scale`` and checked against the robot's limits (:func:`prepare_export`).

    Raises
    ------
    NotAtRestError
        The reference still moves at the end of the settle phase.
    """
    dynamics = InverseDynamics(scenario) if dynamics is None else dynamics
    reference = trial_reference(scenario, model, task_params)
    index = rest_index(reference.t, reference.v)
    if index is None:
        raise NotAtRestError(_still_moving(scenario, model, task_params, reference, dynamics))
    rest = JointTrajectory(
        reference.t[: index + 1], reference.q[: index + 1], reference.v[: index + 1]
    )
    export = prepare_export(rest, scenario, time_scale, dynamics)
    final = export.trajectory
    ending = Ending(
        motion_end=time_scale * reference.motion_end,
        attractor_hold=time_scale * reference.attractor_hold,
        hold_start=float(final.t[-1]),
        final_speed=float(np.abs(final.v[-1]).max()),
    )
    return dataclasses.replace(export, ending=ending)


def _still_moving(
    scenario: Scenario,
    model: TrajectoryModel,
    task_params: np.ndarray,
    reference: TrialReference,
    dynamics: InverseDynamics,
) -> str:
    """One line: the joint farthest from rest at the end of the settle phase, and what to do."""
    names = dynamics.limits.names
    speeds = np.abs(reference.v[-1])
    accelerations = np.abs(np.gradient(reference.v, reference.t, axis=0)[-1])
    joint = int(np.argmax(np.maximum(speeds / REST_SPEED, accelerations / REST_ACCELERATION)))
    unit = dynamics.limits.unit(joint, "velocity")
    accel_unit = dynamics.limits.unit(joint, "acceleration")
    settle = scenario.simulation.settle
    longer = scenario.replace(
        simulation=dataclasses.replace(scenario.simulation, settle=settle + EXTRA_SETTLE)
    )
    follow = trial_reference(longer, model, task_params)
    index = rest_index(follow.t, follow.v)
    if index is None:
        remedy = f"it is not at rest {EXTRA_SETTLE:g} s later either: change the model or query"
    else:
        needed = math.ceil(round((follow.t[index] - follow.motion_end) * 10.0, 6)) / 10.0
        remedy = (
            f"it comes to rest with --set simulation.settle={needed:g} (the trials settle as long)"
        )
    if scenario.trajectory.end_of_motion != "brake":
        remedy += ", or end the motion at rest with --set trajectory.end_of_motion=brake"
    return (
        f"the reference still moves at the end of the settle phase (t = {reference.t[-1]:.3f} "
        f"s, simulation.settle {settle:g} s): joint {names[joint]!r} at {speeds[joint]:.3g} "
        f"{unit} and {accelerations[joint]:.3g} {accel_unit} (at rest: every joint below "
        f"{REST_SPEED:g} {unit} and {REST_ACCELERATION:g} {accel_unit}); {remedy}"
    )
