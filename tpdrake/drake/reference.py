"""A reproduction's reference as a trial's DS-GMR system yields it, and where it comes to rest.

A simulated trial runs the DS-GMR system (:class:`~tpdrake.drake.systems.DsGmrSystem`)
for the motion (``scenario.duration``) and the settle phase
(``simulation.settle``), the attractor held after the motion's end and ended
as ``trajectory.end_of_motion`` says. :func:`trial_reference` computes the
same desired states with the system's own update (:meth:`DsGmrSystem.Rollout`),
so a trajectory written from it is what the controller follows in a trial,
sample for sample.

At rest means every joint's desired speed within :data:`REST_SPEED` and
acceleration within :data:`REST_ACCELERATION`; :func:`rest_index` finds the
sample from which the reference stays at rest to the end of the trial.
"""

from dataclasses import dataclass

import numpy as np

from tpdrake.config import Scenario
from tpdrake.drake.systems import DsGmrSystem
from tpdrake.learner import spring_damper_for, start_position
from tpdrake.numerics.trajectory import TrajectoryModel

REST_SPEED = 0.01
"""Largest desired joint speed of a reference at rest [rad/s or m/s]: the speed below
which ros_control's joint trajectory controller calls a joint stopped (its default
``stopped_velocity_tolerance``)."""

REST_ACCELERATION = 0.1
"""Largest desired joint acceleration of a reference at rest [rad/s^2 or m/s^2]:
:data:`REST_SPEED` per 0.1 s, so a spring-damper settling at the built-in stiffness
(natural frequency sqrt(Kp) = 10 rad/s) meets both bounds at about the same time."""


@dataclass(frozen=True, eq=False)
class TrialReference:
    """The desired joint states of one trial, motion and settle phase.

    Attributes
    ----------
    t : array, shape (S + 1,)
        ``k period`` from the trial's start, ``period`` the DS-GMR system's [s].
    q, v : arrays, shape (S + 1, n_dof)
        Desired positions and velocities ``[a; a']``.
    motion_end : float
        End of the demonstrated motion, where the settle phase begins [s].
    attractor_hold : float
        From when the attractor is constant [s] (``motion_end``, or the last
        component's mean time for ``trajectory.end_of_motion: hold``).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    motion_end: float
    attractor_hold: float


def ds_gmr_period(scenario: Scenario) -> float:
    """Update period of a trial's DS-GMR system [s]: ``simulation.ds_period`` or the plant's."""
    return scenario.simulation.ds_period or scenario.plant.time_step


def trial_reference(
    scenario: Scenario, model: TrajectoryModel, task_params: np.ndarray
) -> TrialReference:
    """The desired states of ``model``'s trial for ``task_params``, as the trial's system
    feeds them to the controller (from rest at :func:`~tpdrake.learner.start_position`,
    for ``duration + settle`` seconds)."""
    system = DsGmrSystem(scenario.n_dof, spring_damper_for(scenario), ds_gmr_period(scenario))
    end_of_motion = scenario.trajectory.end_of_motion
    times, states = system.Rollout(
        model,
        start_position(scenario, np.asarray(task_params, dtype=float)),
        scenario.duration + scenario.simulation.settle,
        scenario.duration,
        end_of_motion,
    )
    n_dof = scenario.n_dof
    return TrialReference(
        times,
        states[:, :n_dof],
        states[:, n_dof:],
        scenario.duration,
        model.attractor_hold_time(scenario.duration, end_of_motion),
    )


def moving(
    t: np.ndarray,
    v: np.ndarray,
    speed: float = REST_SPEED,
    acceleration: float = REST_ACCELERATION,
) -> np.ndarray:
    """Which samples (S,) are not at rest: a joint's speed ``|v|`` above ``speed`` or its
    acceleration (``d v / d t`` by second-order differences, one-sided at the ends, as
    the export's limit check computes it) above ``acceleration``."""
    accelerations = np.gradient(v, t, axis=0)
    return (np.abs(v) > speed).any(axis=1) | (np.abs(accelerations) > acceleration).any(axis=1)


def rest_index(
    t: np.ndarray,
    v: np.ndarray,
    speed: float = REST_SPEED,
    acceleration: float = REST_ACCELERATION,
) -> int | None:
    """The first sample from which a reference stays at rest to its end (:func:`moving`),
    at least 1 (a trajectory has two samples); None when its last sample is not at rest.

    The truncated reference ``[: index + 1]`` ends at rest too: its last
    acceleration, a one-sided difference there, is checked and the index moved
    on while it is not.
    """
    flags = moving(t, v, speed, acceleration)
    if flags[-1]:
        return None
    unsettled = np.flatnonzero(flags)
    index = max(1, int(unsettled[-1]) + 1 if unsettled.size else 0)
    while index < t.size - 1 and moving(t[: index + 1], v[: index + 1], speed, acceleration)[-1]:
        index += 1
    return index
