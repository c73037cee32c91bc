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

Slowing down by S stretches time: ``q_S(t) = q(t / S)``, so velocities are
divided by S, accelerations by S^2, and the dynamic part of the effort
(``M(q) a + C(q, v) v``) by S^2 while gravity's part stays. The smallest S
that passes has a closed form (:func:`smallest_time_scale`); positions, and
efforts that gravity alone puts over a limit, no S can fix.

The limit arithmetic is numpy (:func:`limit_violations`,
:func:`smallest_time_scale`, :func:`time_scaled`); only
:class:`InverseDynamics`, :func:`prepare_export` and
:func:`export_reproduction` use Drake.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from tpdrake.config import Scenario
from tpdrake.drake.reference import (
    REST_ACCELERATION,
    REST_SPEED,
    TrialReference,
    rest_index,
    trial_reference,
)
from tpdrake.drake.robots import JointLimits, read_joint_limits, robot_plant
from tpdrake.errors import UserError
from tpdrake.numerics.trajectory import TrajectoryModel

QUANTITIES = ("position", "velocity", "acceleration", "effort")
"""The limited quantities, in the order a refusal names them when several are exceeded."""


class LimitError(UserError, ValueError):
    """A trajectory for the real arm over the robot's limits (the message says which, and
    what to do)."""


class NotAtRestError(UserError, ValueError):
    """A reference still moving at the end of the trial's settle phase (the message names
    the joint, its speed and the time, and what to change)."""


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A desired joint trajectory, sampled.

    Parameters
    ----------
    t : array, shape (T,)
        Increasing sample times [s].
    q : array, shape (T, n_dof)
        Desired joint positions [rad or m].
    v : array, shape (T, n_dof)
        Desired joint velocities [rad/s or m/s].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray

    @property
    def accelerations(self) -> np.ndarray:
        """Joint accelerations (T, n_dof) [rad/s^2 or m/s^2]: ``d v / d t`` by second-order
        finite differences (``numpy.gradient``), one-sided at the ends."""
        return np.gradient(self.v, self.t, axis=0)


def time_scaled(trajectory: JointTrajectory, scale: float, dt: float) -> JointTrajectory:
    """The trajectory slowed down by ``scale``, resampled every ``dt``.

    ``q_S(t) = q(t / S)`` and ``v_S(t) = v(t / S) / S`` for ``t`` in
    ``[0, S T]``, sampled at ``0, dt, 2 dt, ...`` (the last sample at the
    nearest multiple of ``dt`` to ``S T``, clamped to the end). Between the
    samples of the original, positions follow the cubic Hermite
    interpolant of ``(q, v)`` and velocities its derivative, so at an
    original sample time (``t / S`` on a sample, e.g. every S-th sample for
    an integer S) they are exactly ``q`` and ``v / S``.

    Parameters
    ----------
    trajectory : JointTrajectory
        Starting at ``t[0]``.
    scale : float
        S >= 1 (1 returns ``trajectory`` itself).
    dt : float
        Sample period of the result [s].
    """
    if not (math.isfinite(scale) and scale >= 1.0):
        raise ValueError(f"time scale must be a finite number >= 1, got {scale}")
    if scale == 1.0:
        return trajectory
    start = float(trajectory.t[0])
    elapsed = float(trajectory.t[-1]) - start
    n_steps = round(scale * elapsed / dt)
    times = dt * np.arange(n_steps + 1)
    original = np.minimum(start + times / scale, trajectory.t[-1])
    spline = CubicHermiteSpline(trajectory.t, trajectory.q, trajectory.v, axis=0)
    return JointTrajectory(start + times, spline(original), spline(original, 1) / scale)


@dataclass(frozen=True)
class Violation:
    """The worst excess of one limited quantity, on one joint.

    Attributes
    ----------
    quantity : str
        One of :data:`QUANTITIES`.
    joint : str
        The joint's name.
    value : float
        The value farthest beyond the limit (a position, or a signed rate or effort).
    limit : float
        The limit it passes (the bound on that side for a position; a magnitude otherwise).
    time : float
        When [s], on the trajectory's clock.
    unit : str
    """

    quantity: str
    joint: str
    value: float
    limit: float
    time: float
    unit: str

    def describe(self) -> str:
        """``joint 'x': velocity 4.2 rad/s at t = 0.41 s, beyond its limit 3 rad/s``."""
        source = "scenario plant.acceleration_limits" if self.quantity == "acceleration" else "URDF"
        return (
            f"joint {self.joint!r}: {self.quantity} {self.value:.4g} {self.unit} at "
            f"t = {self.time:.3f} s, beyond its limit {self.limit:.4g} {self.unit} ({source})"
        )


@dataclass(frozen=True, eq=False)
class ExportLimits:
    """What a trajectory for the real arm must stay within.

    Parameters
    ----------
    joints : JointLimits
        Position, velocity and effort limits of the robot (its model file).
    acceleration : array, shape (n_dof,)
        Largest joint acceleration [rad/s^2 or m/s^2] (``plant.acceleration_limits``).
    """

    joints: JointLimits
    acceleration: np.ndarray


@dataclass(frozen=True, eq=False)
class Efforts:
    """The joint efforts (T, n_dof) [N·m or N] that follow a trajectory, in two parts.

    ``static`` is what holds the arm against gravity (``-tau_g(q)``),
    ``dynamic`` what accelerates it (``M(q) a + C(q, v) v``); the total is
    their sum. Slowing the trajectory down by S divides ``dynamic`` by S^2.
    """

    static: np.ndarray
    dynamic: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """``static + dynamic``, shape (T, n_dof)."""
        return self.static + self.dynamic


def limit_violations(
    trajectory: JointTrajectory, efforts: Efforts, limits: ExportLimits
) -> list[Violation]:
    """Every joint and quantity over its limit: the worst sample of each, in the order of
    :data:`QUANTITIES`, then of the joints.

    Parameters
    ----------
    trajectory : JointTrajectory
    efforts : Efforts
        Of ``trajectory`` (:meth:`InverseDynamics.efforts`).
    limits : ExportLimits
    """
    joints = limits.joints
    q = trajectory.q
    # How far beyond its limit each sample is, per quantity; > 0 is a violation.
    signed = {
        "velocity": trajectory.v,
        "acceleration": trajectory.accelerations,
        "effort": efforts.total,
    }
    bounds = {
        "velocity": joints.velocity,
        "acceleration": np.asarray(limits.acceleration, dtype=float),
        "effort": joints.effort,
    }
    excess = {"position": np.maximum(joints.position_lower - q, q - joints.position_upper)}
    excess.update({name: np.abs(signed[name]) - bounds[name] for name in signed})
    violations = []
    for quantity in QUANTITIES:
        for j in np.flatnonzero((excess[quantity] > 0).any(axis=0)):
            k = int(np.argmax(excess[quantity][:, j]))
            if quantity == "position":
                value = float(q[k, j])
                limit = (
                    joints.position_upper[j]
                    if value > joints.position_upper[j]
                    else (joints.position_lower[j])
                )
            else:
                value, limit = float(signed[quantity][k, j]), bounds[quantity][j]
            violations.append(
                Violation(
                    quantity,
                    joints.names[j],
                    value,
                    float(limit),
                    float(trajectory.t[k]),
                    joints.unit(int(j), quantity),
                )
            )
    return violations


def smallest_time_scale(
    trajectory: JointTrajectory, efforts: Efforts, limits: ExportLimits
) -> float | None:
    """The smallest S >= 1 that brings every sample within the limits, in closed form.

    With ``q_S(t) = q(t / S)``: speeds ``|v| / S <= v_max`` need
    ``S >= |v| / v_max``; accelerations ``|a| / S^2 <= a_max`` need
    ``S >= sqrt(|a| / a_max)``; efforts ``|g + d / S^2| <= E`` (``g`` the
    static, ``d`` the dynamic part) need ``u = 1 / S^2 <= (E - g) / d`` where
    ``d > 0`` and ``u <= (E + g) / -d`` where ``d < 0``. At the original's
    samples; a resampled trajectory (:func:`time_scaled`) lies between them.

    Returns
    -------
    float or None
        None when no S passes: a position outside its limits, or a joint
        whose static (gravity) effort alone exceeds its limit.
    """
    joints = limits.joints
    q = trajectory.q
    if np.any((q < joints.position_lower) | (q > joints.position_upper)):
        return None
    static, dynamic = efforts.static, efforts.dynamic
    if np.any(np.abs(static) > joints.effort):
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.max(np.abs(trajectory.v) / joints.velocity, initial=0.0)
        accel = np.max(np.abs(trajectory.accelerations) / limits.acceleration, initial=0.0)
        # The largest 1 / S^2 each sample allows (inf where its dynamic effort is 0).
        room = np.where(dynamic > 0, joints.effort - static, joints.effort + static)
        allowed = np.where(dynamic != 0, room / np.abs(dynamic), np.inf)
    u = float(np.min(allowed, initial=np.inf))
    effort = 1.0 if u >= 1.0 else (math.inf if u <= 0.0 else 1.0 / math.sqrt(u))
    scale = max(1.0, float(speed), math.sqrt(float(accel)), effort)
    return scale if math.isfinite(scale) else None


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
