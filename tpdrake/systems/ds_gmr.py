"""The DS-GMR LeafSystem: a GMM-encoded attractor pulling a spring-damper (Eq. 1)."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from tpdrake.trajectory import SpringDamper, TrajectoryModel, attractor_times


@dataclass(frozen=True, eq=False)
class DsGmrParameters:
    """The per-trial parameter of :class:`DsGmrSystem`: a model and its precomputed attractor.

    The attractor ``y(t_k)`` is evaluated once per model, vectorised over the
    update grid ``t_k = k * period`` up to ``horizon``; later times fall back
    to evaluating the model's GMR (same numbers, one call per step).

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
        Model time after which the attractor is held at ``y(hold_after)`` [s]
        (the end of the demonstrated motion; see :meth:`TrajectoryModel.rollout`).
    """

    model: TrajectoryModel | None
    period: float
    horizon: float = 0.0
    start_time: float = 0.0
    hold_after: float | None = None
    attractor_table: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.model is None:
            table = np.empty((0, 0))
        else:
            n_steps = int(np.ceil(self.horizon / self.period)) + 1
            times = attractor_times(self.period * np.arange(n_steps), self.hold_after)
            table = self.model.attractor(times)
            table.setflags(write=False)
        object.__setattr__(self, "attractor_table", table)

    def attractor(self, step: int) -> np.ndarray:
        """``y(t_step)``, shape (n_dof,); steps before 0 hold the first value."""
        step = max(step, 0)
        if step < self.attractor_table.shape[0]:
            return self.attractor_table[step]
        assert self.model is not None
        times = attractor_times(np.array([step * self.period]), self.hold_after)
        return self.model.attractor(times)[0]


class DsGmrSystem(LeafSystem):
    """The DS-GMR attractor and spring-damper, outputting the desired joint state.

    State: discrete ``[a; a']`` (2 n_dof), updated every ``period`` with the
    exact zero-order-hold discretisation of Eq. 1 under the attractor
    ``y(t_k)`` retrieved by GMR in time. Parameter: a
    :class:`DsGmrParameters` (the trajectory model), replaceable per trial
    through the context with :meth:`SetModel`, no rebuild needed.

    .. pydrake_system::

        name: DsGmrSystem
        output_ports:
        - desired_state
        - attractor

    ``desired_state`` is ``[q_d; v_d] = [a; a']`` (2 n_dof), ``attractor``
    is ``y(t_k)`` (n_dof) of the current step.

    Why discrete at the plant's period: the plant is discrete anyway, the
    exact discretisation is stable for any gains and bit-for-bit equal to
    :meth:`SpringDamper.rollout`, and one Python call per step is cheaper
    than an error-controlled continuous integrator driving the plant.
    """

    def __init__(self, n_dof: int, spring_damper: SpringDamper, period: float):
        super().__init__()
        if period <= 0:
            raise ValueError("DsGmrSystem period must be > 0")
        self._n_dof = n_dof
        self._period = period
        self._spring_damper = spring_damper
        transition, gain = spring_damper.discretize(period)
        self._transition = transition
        self._gain = gain
        self._state_index = self.DeclareDiscreteState(2 * n_dof)
        self._parameter_index = self.DeclareAbstractParameter(
            AbstractValue.Make(DsGmrParameters(None, period))
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._desired_state_port = self.DeclareVectorOutputPort(
            "desired_state",
            2 * n_dof,
            self._calc_desired_state,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._attractor_port = self.DeclareVectorOutputPort(
            "attractor",
            n_dof,
            self._calc_attractor,
            prerequisites_of_calc={self.time_ticket(), self.all_parameters_ticket()},
        )

    @property
    def period(self) -> float:
        """Update period [s]."""
        return self._period

    @property
    def spring_damper(self) -> SpringDamper:
        """The spring-damper gains."""
        return self._spring_damper

    def get_desired_state_output_port(self):
        return self._desired_state_port

    def get_attractor_output_port(self):
        return self._attractor_port

    def SetModel(
        self,
        context: Context,
        model: TrajectoryModel | None,
        horizon: float,
        start_time: float = 0.0,
        hold_after: float | None = None,
    ) -> None:
        """Set the trajectory model in ``context``, tabulated up to ``horizon`` [s].

        The model's time 0 is the context time ``start_time`` [s]; after
        ``hold_after`` [s] of model time the attractor is held.
        """
        if model is not None and model.n_dof != self._n_dof:
            raise ValueError(f"model has {model.n_dof} DOF, the system {self._n_dof}")
        context.get_mutable_abstract_parameter(self._parameter_index).set_value(
            DsGmrParameters(model, self._period, horizon, start_time, hold_after)
        )

    def GetParameters(self, context: Context) -> DsGmrParameters:
        """The current :class:`DsGmrParameters`."""
        return context.get_abstract_parameter(self._parameter_index).get_value()

    def SetSpringDamperState(
        self, context: Context, position: np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        """Set ``[a; a']`` (velocity defaults to zero)."""
        velocity = np.zeros(self._n_dof) if velocity is None else velocity
        context.SetDiscreteState(self._state_index, np.concatenate([position, velocity]))

    def _step(self, context: Context, parameters: DsGmrParameters) -> int:
        return round((context.get_time() - parameters.start_time) / self._period)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        parameters = self.GetParameters(context)
        x = context.get_discrete_state(self._state_index).get_value()
        a = x[: self._n_dof]
        v = x[self._n_dof :]
        if parameters.model is None:
            y = a
        else:
            y = parameters.attractor(self._step(context, parameters))
        transition = self._transition
        gain = self._gain
        out = discrete_state.get_mutable_vector(self._state_index).get_mutable_value()
        out[: self._n_dof] = transition[0, 0] * a + transition[0, 1] * v + gain[0] * y
        out[self._n_dof :] = transition[1, 0] * a + transition[1, 1] * v + gain[1] * y

    def _calc_desired_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).get_value())

    def _calc_attractor(self, context: Context, output: BasicVector) -> None:
        parameters = self.GetParameters(context)
        if parameters.model is None:
            x = context.get_discrete_state(self._state_index).get_value()
            output.SetFromVector(x[: self._n_dof])
        else:
            output.SetFromVector(parameters.attractor(self._step(context, parameters)))
