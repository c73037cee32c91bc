"""A joint trajectory against the robot's limits: violations, time scaling, the smallest passing S.

A :class:`JointTrajectory` is checked against the robot's joint position,
velocity and effort limits and its acceleration limits
(:class:`ExportLimits`): :func:`limit_violations` names the worst sample of
every joint and quantity over its limit, given the trajectory's
:class:`Efforts` (:class:`tpdrake.drake.export.InverseDynamics` computes
them in Drake).

Slowing down by S stretches time: ``q_S(t) = q(t / S)``, so velocities are
divided by S, accelerations by S^2, and the dynamic part of the effort
(``M(q) a + C(q, v) v``) by S^2 while gravity's part stays. The smallest S
that passes has a closed form (:func:`smallest_time_scale`); positions, and
efforts that gravity alone puts over a limit, no S can fix.
:func:`time_scaled` resamples the slowed-down trajectory.

All of it is numpy; it sits beside the Drake modules because the limits are
those the robot's model file gives (:class:`tpdrake.drake.robots.JointLimits`).
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from tpdrake.drake.robots import JointLimits

__all__ = [
    "QUANTITIES",
    "Efforts",
    "ExportLimits",
    "JointTrajectory",
    "Violation",
    "limit_violations",
    "smallest_time_scale",
    "time_scaled",
]

QUANTITIES = ("position", "velocity", "acceleration", "effort")
"""The limited quantities, in the order a refusal names them when several are exceeded."""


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
