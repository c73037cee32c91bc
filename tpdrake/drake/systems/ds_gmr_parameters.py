"""The DS-GMR system's per-trial parameters: a played model's tabulated attractor, a task model.

:class:`DsGmrParameters` holds a trajectory model and its attractor (and the
spring-damper's input) tabulated on the update grid; :class:`TaskConditioning`
the task model that :class:`~tpdrake.drake.systems.ds_gmr.DsGmrSystem`
conditions on its input, with the same clock.
"""

from dataclasses import dataclass, field

import numpy as np

from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import TrajectoryModel


@dataclass(frozen=True, eq=False)
class DsGmrParameters:
    """The per-trial parameter of :class:`DsGmrSystem`: a model and its precomputed attractor.

    The attractor ``y(t_k)`` is evaluated once per model, vectorised over the
    update grid ``t_k = k * period`` up to ``horizon``; later times fall back
    to evaluating the model's GMR (same numbers, one call per step). With
    ``input_gain`` the system's per-step input ``B y_k`` is tabulated too.

    Parameters
    ----------
    model : TrajectoryModel or None
        None holds the spring-damper at its state (zero output motion).
    period : float
        Update period of the system [s].
    horizon : float
        Time up to which the attractor is tabulated [s].
    start_time : float
        Context time at which the model's time 0 is (a multiple of ``period``);
        lets several trials follow each other in one recording [s].
    hold_after : float or None
        Model time after which the attractor is held [s] (the end of the
        demonstrated motion; see :meth:`TrajectoryModel.rollout`).
    input_gain : array, shape (2,), optional
        ``B`` of the zero-order-hold step ``[a, a']_{k+1} = A [a, a']_k + B y_k``
        (:meth:`SpringDamper.discretize`); given, :meth:`step_input` is tabulated.
    end_of_motion : str
        How the attractor ends before ``hold_after``, one of
        :data:`~tpdrake.numerics.trajectory.END_OF_MOTION`
        (:func:`~tpdrake.numerics.trajectory.attractor_clock`).

    Attributes
    ----------
    attractor_table : array, shape (n_steps, n_dof)
        ``y(t_k)`` for ``k = 0 .. ceil(horizon / period)`` (empty without a model).
    input_table : array, shape (n_steps, 2 n_dof)
        ``[B_0 y_k; B_1 y_k]`` (empty without a model or ``input_gain``).
    """

    model: TrajectoryModel | None
    period: float
    horizon: float = 0.0
    start_time: float = 0.0
    hold_after: float | None = None
    input_gain: np.ndarray | None = None
    end_of_motion: str = "extrapolate"
    attractor_table: np.ndarray = field(init=False, repr=False)
    input_table: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.model is None:
            table = np.empty((0, 0))
        else:
            n_steps = int(np.ceil(self.horizon / self.period)) + 1
            table = self._attractor_at(self.period * np.arange(n_steps))
        inputs = np.empty((0, 0))
        if self.input_gain is not None:
            gain = np.array(self.input_gain, dtype=float)
            if gain.shape != (2,):
                raise ValueError(f"input_gain must have shape (2,), got {gain.shape}")
            gain.setflags(write=False)
            object.__setattr__(self, "input_gain", gain)
            if self.model is not None:
                inputs = (gain[None, :, None] * table[:, None, :]).reshape(table.shape[0], -1)
        for array in (table, inputs):
            array.setflags(write=False)
        object.__setattr__(self, "attractor_table", table)
        object.__setattr__(self, "input_table", inputs)

    def attractor(self, step: int) -> np.ndarray:
        """``y(t_step)``, shape (n_dof,); steps before 0 hold the first value."""
        step = max(step, 0)
        if step < self.attractor_table.shape[0]:
            return self.attractor_table[step]
        return self._attractor_at(np.array([step * self.period]))[0]

    def attractor_at_clock(self, clock: float) -> np.ndarray:
        """``y`` at ``clock`` update periods of model time, shape (n_dof,).

        An integral clock is :meth:`attractor` of that step (the table);
        between steps, the model's GMR at ``clock * period``.
        """
        step = int(clock)
        if clock == step:
            return self.attractor(step)
        return self._attractor_at(np.array([clock * self.period]))[0]

    def _attractor_at(self, times: np.ndarray) -> np.ndarray:
        """The model's attractor at model ``times`` (T,), on the end-of-motion clock."""
        assert self.model is not None
        clock = self.model.attractor_clock(times, self.hold_after, self.end_of_motion)
        return self.model.attractor(clock)

    def step_input(self, step: int) -> np.ndarray:
        """``[B_0 y(t_step); B_1 y(t_step)]``, shape (2 n_dof,); needs ``input_gain``."""
        step = max(step, 0)
        if step < self.input_table.shape[0]:
            return self.input_table[step]
        if self.input_gain is None:
            raise ValueError("DsGmrParameters.step_input needs input_gain")
        return np.outer(self.input_gain, self.attractor(step)).reshape(-1)


@dataclass(frozen=True, eq=False)
class TaskConditioning:
    """The per-trial parameter of :class:`DsGmrSystem`'s task-parameter mode.

    The task model to condition on the input's task parameters and the clock
    every conditioned trajectory model plays on (as :class:`DsGmrParameters`).
    A new input keeps the clock: the new model's attractor is played from the
    current time of the motion, not from its start.

    Parameters
    ----------
    task_model : TaskModel or None
        None plays the trajectory model of :meth:`DsGmrSystem.SetModel` instead.
    horizon, start_time, hold_after, end_of_motion
        As :class:`DsGmrParameters`.
    """

    task_model: TaskModel | None
    horizon: float = 0.0
    start_time: float = 0.0
    hold_after: float | None = None
    end_of_motion: str = "extrapolate"
