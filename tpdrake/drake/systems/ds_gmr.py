"""The DS-GMR LeafSystem: a GMM-encoded attractor pulling a spring-damper (Eq. 1).

The system plays a trajectory model chosen before the trial (a parameter),
or, built with ``n_task_params``, conditions a task model on the task
parameters of its input port (GMR, Eq. 15-17) and plays the resulting
model's attractor, re-conditioning when the input changes. Built with a
``coupling`` other than ``open_loop``, it reads the measured robot state and
couples the spring-damper to it (``simulation.coupling``).
"""

from dataclasses import dataclass
from typing import cast

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteValues,
    LeafSystem,
    ValueProducer,
)

from tpdrake.config.schema import COUPLINGS
from tpdrake.drake.systems.ds_gmr_parameters import DsGmrParameters, TaskConditioning
from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import SpringDamper, TrajectoryModel

__all__ = ["DsGmrParameters", "DsGmrSystem", "TaskConditioning"]


@dataclass(eq=False)
class _Conditioned:
    """The cached conditioning: the task parameters it was computed for and its result.

    The cache entry recomputes when its input or parameter may have changed;
    this record lets it skip GMR when the task parameters and the
    conditioning are in fact the same (a source whose output depends on time
    invalidates the cache at every step).
    """

    conditioning: TaskConditioning | None = None
    task_params: np.ndarray | None = None
    parameters: DsGmrParameters | None = None
    count: int = 0
    """Re-conditionings since the context was made (what a benchmark or a test counts)."""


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

    With ``n_task_params``, the system has an input port ``task_params``
    (Np) and a second parameter, a :class:`TaskConditioning`
    (:meth:`SetTaskModel`). Given a task model, each update plays the
    attractor of ``task_model.predict(task_params)`` (:meth:`Condition`);
    a changed input re-conditions from the spring-damper's current state,
    which the change leaves as it is: the commanded position and velocity
    stay continuous and only the acceleration ``Kp (y - a)`` follows the
    attractor's jump. A constant input plays exactly what :meth:`SetModel`
    with that model plays.

    With a ``coupling`` other than ``open_loop``, the system has an input
    port ``robot_state`` (2 n_dof, the measured ``[q; v]``), read at each
    update, and a tracking error ``e = max_i |q_i - a_i|`` (joint space: the
    PD law and the effort limits act per joint, and it needs no kinematics):

    - ``reset``: at an update where ``e`` exceeds the bound, ``[a; a']`` is
      set to ``[q; v]`` before the step, so the reference restarts from the
      robot and the spring-damper pulls it back to the attractor;
    - ``phase_stop``: the attractor's clock advances by
      ``1 / (1 + gain max(0, e - bound))`` update periods per update (phase
      stopping with a dead band at the bound).

    ``phase_stop`` adds a discrete state of its own, the attractor's clock in
    update periods of model time (:meth:`GetClock`), which then replaces the
    context time: a slowed clock falls between the table's steps, where the
    attractor is evaluated by GMR directly. The robot state the update of
    ``t_k`` reads from the discrete plant is the one a logger of the plant's
    state records at ``t_{k+1}``, while its own state is the one recorded at
    ``t_k``. As long as the tracking error stays
    within the bound, every coupling plays exactly what ``open_loop`` plays.

    Why discrete at the plant's period: the plant is discrete anyway, the
    exact discretisation is stable for any gains and equal to
    :meth:`SpringDamper.rollout` up to rounding, and one Python call per step
    is cheaper than an error-controlled continuous integrator driving the plant.

    Per step, the update is one 2n x 2n matrix-vector product plus the
    tabulated ``B y_k`` of the current model; ``desired_state`` is Drake's
    own (C++) state output port, so the plant reads it without calling Python.
    """

    def __init__(
        self,
        n_dof: int,
        spring_damper: SpringDamper,
        period: float,
        n_task_params: int | None = None,
        coupling: str = "open_loop",
        coupling_bound: float = np.inf,
        phase_gain: float = 0.0,
    ):
        super().__init__()
        if period <= 0:
            raise ValueError("DsGmrSystem period must be > 0")
        if coupling not in COUPLINGS:
            raise ValueError(f"DsGmrSystem coupling {coupling!r} is not one of {COUPLINGS}")
        if not coupling_bound >= 0 or not phase_gain >= 0:
            raise ValueError("DsGmrSystem coupling_bound and phase_gain must be >= 0")
        self._coupling = coupling
        self._coupling_bound = float(coupling_bound)
        self._phase_gain = float(phase_gain)
        self._n_dof = n_dof
        self._period = period
        transition, gain = spring_damper.discretize(period)
        identity = np.eye(n_dof)
        self._gain = gain
        # [a; a']_{k+1} = transition [a; a']_k + [B_0 y_k; B_1 y_k], blocks per DOF.
        self._transition = np.kron(transition, identity)
        # Without a model the attractor is the position itself (y = a): a rest holds.
        self._hold_transition = np.kron(transition + np.outer(gain, [1.0, 0.0]), identity)
        self._state_index = self.DeclareDiscreteState(2 * n_dof)
        self._state_index_int = int(self._state_index)
        self._parameter_index = self.DeclareAbstractParameter(
            AbstractValue.Make(DsGmrParameters(None, period))
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._n_task_params = n_task_params
        self._task_params_port = None
        self._conditioning_index = None
        self._conditioned = None
        # Without a model the attractor is the state's position.
        attractor_prerequisites = {
            self.time_ticket(),
            self.all_parameters_ticket(),
            self.xd_ticket(),
        }
        if n_task_params is not None:
            if n_task_params < 1:
                raise ValueError("DsGmrSystem n_task_params must be >= 1")
            self._task_params_port = self.DeclareVectorInputPort("task_params", n_task_params)
            self._conditioning_index = self.DeclareAbstractParameter(
                AbstractValue.Make(TaskConditioning(None))
            )
            input_ticket = self.input_port_ticket(self._task_params_port.get_index())
            self._conditioned = self.DeclareCacheEntry(
                "conditioned trajectory model",
                ValueProducer(
                    allocate=lambda: AbstractValue.Make(_Conditioned()),
                    calc=self._calc_conditioned,
                ),
                {input_ticket, self.all_parameters_ticket()},
            )
            attractor_prerequisites.add(input_ticket)
        self._robot_state_port = None
        self._clock_index = None
        if coupling != "open_loop":
            self._robot_state_port = self.DeclareVectorInputPort("robot_state", 2 * n_dof)
        if coupling == "phase_stop":
            # Model time in update periods: integral while the clock runs at rate 1.
            self._clock_index = int(self.DeclareDiscreteState(1))
        self._desired_state_port = self.DeclareStateOutputPort("desired_state", self._state_index)
        self._attractor_port = self.DeclareVectorOutputPort(
            "attractor",
            n_dof,
            self._calc_attractor,
            prerequisites_of_calc=attractor_prerequisites,
        )

    @property
    def period(self) -> float:
        """Update period [s]."""
        return self._period

    def get_desired_state_output_port(self):
        return self._desired_state_port

    def get_attractor_output_port(self):
        return self._attractor_port

    @property
    def coupling(self) -> str:
        """The coupling to the measured robot state, one of :data:`COUPLINGS`."""
        return self._coupling

    def get_robot_state_input_port(self):
        """The ``robot_state`` input port (a system built with a coupling)."""
        if self._robot_state_port is None:
            raise ValueError("this DsGmrSystem runs open loop: it has no robot_state input")
        return self._robot_state_port

    def GetClock(self, context: Context) -> float:
        """Model time of the attractor [s]: the clock with ``phase_stop``, else the context's."""
        if self._clock_index is None:
            return context.get_time() - self.GetParameters(context).start_time
        return float(context.get_discrete_state(self._clock_index).get_value()[0]) * self._period

    def get_task_params_input_port(self):
        """The ``task_params`` input port (a system built with ``n_task_params``)."""
        if self._task_params_port is None:
            raise ValueError("this DsGmrSystem was built without n_task_params")
        return self._task_params_port

    def SetTaskModel(
        self,
        context: Context,
        task_model: TaskModel | None,
        horizon: float,
        start_time: float = 0.0,
        hold_after: float | None = None,
        end_of_motion: str = "extrapolate",
    ) -> None:
        """Set the task model to condition on the input, with the clock of :meth:`SetModel`.

        None plays the model of :meth:`SetModel` (and ignores the input).
        """
        if self._conditioning_index is None:
            raise ValueError("this DsGmrSystem was built without n_task_params")
        if task_model is not None:
            if task_model.n_dof != self._n_dof:
                raise ValueError(f"task model has {task_model.n_dof} DOF, the system {self._n_dof}")
            if task_model.n_params != self._n_task_params:
                raise ValueError(
                    f"task model takes {task_model.n_params} task parameters, "
                    f"the input port {self._n_task_params}"
                )
        context.get_mutable_abstract_parameter(self._conditioning_index).set_value(
            TaskConditioning(task_model, horizon, start_time, hold_after, end_of_motion)
        )

    def Condition(self, conditioning: TaskConditioning, task_params: np.ndarray) -> DsGmrParameters:
        """One re-conditioning: GMR of the task model at ``task_params``, then its table.

        The same :class:`DsGmrParameters` that :meth:`SetModel` makes of
        ``conditioning.task_model.predict(task_params)`` with the same clock.
        """
        assert conditioning.task_model is not None
        model = conditioning.task_model.predict(task_params)
        return self._parameters(
            model,
            conditioning.horizon,
            conditioning.start_time,
            conditioning.hold_after,
            conditioning.end_of_motion,
        )

    def ConditioningCount(self, context: Context) -> int:
        """Re-conditionings done in ``context`` so far (evaluates the conditioning)."""
        if self._conditioned is None:
            raise ValueError("this DsGmrSystem was built without n_task_params")
        return cast(_Conditioned, self._conditioned.Eval(context)).count

    def _calc_conditioned(self, context_: object, value: object) -> None:
        # ValueProducer's calc: (Context, AbstractValue), typed object by its stub.
        context = cast(Context, context_)
        record = cast(_Conditioned, cast(AbstractValue, value).get_mutable_value())
        assert self._conditioning_index is not None and self._task_params_port is not None
        conditioning = cast(
            TaskConditioning,
            context.get_abstract_parameter(self._conditioning_index).get_value(),  # type: ignore[func-returns-value]
        )
        if conditioning.task_model is None:
            record.conditioning, record.task_params, record.parameters = conditioning, None, None
            return
        task_params = np.array(self._task_params_port.Eval(context), dtype=float)
        if (
            record.conditioning is conditioning
            and record.task_params is not None
            and np.array_equal(record.task_params, task_params)
        ):
            return
        record.parameters = self.Condition(conditioning, task_params)
        record.conditioning, record.task_params = conditioning, task_params
        record.count += 1

    def SetModel(
        self,
        context: Context,
        model: TrajectoryModel | None,
        horizon: float,
        start_time: float = 0.0,
        hold_after: float | None = None,
        end_of_motion: str = "extrapolate",
    ) -> None:
        """Set the trajectory model in ``context``, tabulated up to ``horizon`` [s].

        The model's time 0 is the context time ``start_time`` [s]; after
        ``hold_after`` [s] of model time the attractor is held; ``end_of_motion``
        says how it ends (:class:`DsGmrParameters`).
        """
        context.get_mutable_abstract_parameter(self._parameter_index).set_value(
            self._parameters(model, horizon, start_time, hold_after, end_of_motion)
        )

    def _parameters(
        self,
        model: TrajectoryModel | None,
        horizon: float,
        start_time: float,
        hold_after: float | None,
        end_of_motion: str,
    ) -> DsGmrParameters:
        if model is not None and model.n_dof != self._n_dof:
            raise ValueError(f"model has {model.n_dof} DOF, the system {self._n_dof}")
        return DsGmrParameters(
            model, self._period, horizon, start_time, hold_after, self._gain, end_of_motion
        )

    def Rollout(
        self,
        model: TrajectoryModel | None,
        start: np.ndarray,
        horizon: float,
        hold_after: float | None = None,
        end_of_motion: str = "extrapolate",
    ) -> tuple[np.ndarray, np.ndarray]:
        """The desired states a simulation of this system yields, without a simulator.

        From rest at ``start``, the state ``[a; a']`` at each update time
        ``t_k = k period`` up to ``horizon``, by the very update of a simulation
        (:meth:`SetModel`'s parameters, the same step on the same arrays), so
        that a trajectory written from it equals what the system feeds the
        controller in a trial, bit for bit.

        Returns
        -------
        times : array, shape (S + 1,)
            ``k period`` for ``k = 0 .. S``, ``S = round(horizon / period)`` [s].
        states : array, shape (S + 1, 2 n_dof)
            ``[q_d; v_d]`` at those times.
        """
        parameters = self._parameters(model, horizon, 0.0, hold_after, end_of_motion)
        n_steps = round(horizon / self._period)
        states = np.empty((n_steps + 1, 2 * self._n_dof))
        states[0, : self._n_dof] = start
        states[0, self._n_dof :] = 0.0
        x = states[0].copy()
        for step in range(n_steps):
            self._advance(x, parameters, step)
            states[step + 1] = x
        return self._period * np.arange(n_steps + 1), states

    def GetParameters(self, context: Context) -> DsGmrParameters:
        """The current :class:`DsGmrParameters` (conditioned on the input in that mode)."""
        if self._conditioned is not None:
            record = cast(_Conditioned, self._conditioned.Eval(context))
            if record.parameters is not None:
                return record.parameters
        parameter = context.get_abstract_parameter(self._parameter_index)
        value = parameter.get_value()  # type: ignore[func-returns-value]  # stub says None
        return cast(DsGmrParameters, value)

    def SetSpringDamperState(
        self, context: Context, position: np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        """Set ``[a; a']`` (velocity defaults to zero)."""
        velocity = np.zeros(self._n_dof) if velocity is None else velocity
        context.SetDiscreteState(int(self._state_index), np.concatenate([position, velocity]))

    def _step(self, context: Context, parameters: DsGmrParameters) -> int:
        return round((context.get_time() - parameters.start_time) / self._period)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # The hot path (one call per plant step): ``discrete_state`` holds a copy of the
        # current state on entry (Drake's contract), updated in place through a numpy
        # view, with no temporary but the product; the input table is indexed directly.
        if self._conditioned is None:
            parameter = context.get_abstract_parameter(self._parameter_index)
            parameters = cast(DsGmrParameters, parameter.get_value())  # type: ignore[func-returns-value]
        else:
            parameters = self.GetParameters(context)
        x = discrete_state.get_mutable_value(self._state_index_int)
        if self._robot_state_port is None:
            step = round((context.get_time() - parameters.start_time) / self._period)
            self._advance(x, parameters, step)
            return
        robot = cast(np.ndarray, self._robot_state_port.Eval(context))
        error = float(np.max(np.abs(robot[: self._n_dof] - x[: self._n_dof])))
        if self._clock_index is None:  # reset
            if error > self._coupling_bound:
                x[:] = robot
            step = round((context.get_time() - parameters.start_time) / self._period)
            self._advance(x, parameters, step)
            return
        clock = discrete_state.get_mutable_value(self._clock_index)
        self._advance_at(x, parameters, float(clock[0]))
        excess = max(0.0, error - self._coupling_bound)
        clock[0] += 1.0 / (1.0 + self._phase_gain * excess)

    def _advance_at(self, x: np.ndarray, parameters: DsGmrParameters, clock: float) -> None:
        """One update of ``x`` under the attractor at ``clock`` update periods of model time.

        An integral clock is a table step (the very update of :meth:`_advance`);
        between steps the attractor is the model's GMR at that time.
        """
        step = int(clock)
        if clock == step or parameters.model is None:
            self._advance(x, parameters, step)
            return
        assert parameters.input_gain is not None
        attractor = parameters.attractor_at_clock(clock)
        np.add(self._transition @ x, np.outer(parameters.input_gain, attractor).reshape(-1), out=x)

    def _advance(self, x: np.ndarray, parameters: DsGmrParameters, step: int) -> None:
        """One update of ``x = [a; a']`` in place, at update ``step`` of the model's time
        (shared by the simulation's update and :meth:`Rollout`)."""
        if parameters.model is None:
            x[:] = self._hold_transition @ x
            return
        table = parameters.input_table
        step_input = table[step] if 0 <= step < table.shape[0] else parameters.step_input(step)
        np.add(self._transition @ x, step_input, out=x)

    def _calc_attractor(self, context: Context, output: BasicVector) -> None:
        parameters = self.GetParameters(context)
        if parameters.model is None:
            x = context.get_discrete_state(int(self._state_index)).get_value()
            output.SetFromVector(x[: self._n_dof])
        elif self._clock_index is None:
            output.SetFromVector(parameters.attractor(self._step(context, parameters)))
        else:
            clock = float(context.get_discrete_state(self._clock_index).get_value()[0])
            output.SetFromVector(parameters.attractor_at_clock(clock))
