"""External disturbances of a trial: a force pulse on a robot link, as a Drake source system.

A :class:`Push` is a constant force in the world frame applied at a link's
origin for a while; :class:`PushSource` outputs it as the list of
``ExternallyAppliedSpatialForce`` the MultibodyPlant's
``applied_spatial_force`` input port reads (an empty list outside the pulse).
The push of a trial is a parameter of the source's context, so one diagram
runs pushed and undisturbed trials alike.
"""

from dataclasses import dataclass
from typing import cast

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import Context, LeafSystem

from tpdrake.errors import UserError


class DisturbanceError(UserError, ValueError):
    """A disturbance that does not fit the robot or the trial."""


@dataclass(frozen=True)
class Push:
    """A force pulse on a robot link.

    Attributes
    ----------
    link : str
        Name of the robot's link (body) pushed.
    force : tuple of 3 float
        Force in the world frame [N], applied at the link's origin.
    start : float
        Time of the pulse's start from the trial's start [s].
    duration : float
        Length of the pulse [s].
    """

    link: str
    force: tuple[float, float, float]
    start: float
    duration: float

    def __post_init__(self) -> None:
        if len(self.force) != 3 or not np.all(np.isfinite(self.force)):
            raise DisturbanceError(f"push force {self.force} must be 3 finite numbers [N]")
        if self.start < 0 or self.duration < 0:
            raise DisturbanceError(
                f"push start {self.start} s and duration {self.duration} s must be >= 0"
            )

    def active(self, trial_time: float) -> bool:
        """True while the pulse acts, ``start <= trial_time < start + duration``."""
        return self.start <= trial_time < self.start + self.duration


@dataclass(frozen=True)
class _PushState:
    """The source's parameter: the trial's push (or none) and its start time [s]."""

    push: Push | None
    body_index: BodyIndex | None
    start_time: float = 0.0


_FORCES = Value[list[ExternallyAppliedSpatialForce]]


class PushSource(LeafSystem):
    """Outputs the current trial's push as the plant's externally applied spatial forces.

    .. pydrake_system::

        name: PushSource
        output_ports:
        - spatial_forces

    Without a push (the default) the list is empty, so the plant adds no force.
    The plant is discrete: it reads the port at the start of each step, so the
    pulse acts on the steps that start inside it.
    """

    def __init__(self, plant: MultibodyPlant, robot: ModelInstanceIndex):
        super().__init__()
        self._plant = plant
        self._robot = robot
        self._parameter_index = self.DeclareAbstractParameter(
            AbstractValue.Make(_PushState(None, None))
        )
        self._port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: _FORCES(),
            self._calc,
            prerequisites_of_calc={self.time_ticket(), self.all_parameters_ticket()},
        )

    def get_spatial_forces_output_port(self):
        return self._port

    def SetPush(self, context: Context, push: Push | None, start_time: float = 0.0) -> None:
        """Set the trial's push (None: no push); its times count from ``start_time`` [s]."""
        body_index = None
        if push is not None:
            if not self._plant.HasBodyNamed(push.link, self._robot):
                names = [
                    self._plant.get_body(index).name()
                    for index in self._plant.GetBodyIndices(self._robot)
                ]
                raise DisturbanceError(
                    f"the robot has no link {push.link!r}; push one of {', '.join(names)}"
                )
            body_index = self._plant.GetBodyByName(push.link, self._robot).index()
        context.get_mutable_abstract_parameter(int(self._parameter_index)).set_value(
            _PushState(push, body_index, start_time)
        )

    def GetPush(self, context: Context) -> Push | None:
        """The trial's push, or None."""
        return self._state(context).push

    def _state(self, context: Context) -> _PushState:
        parameter = context.get_abstract_parameter(int(self._parameter_index))
        return cast(_PushState, parameter.get_value())  # type: ignore[func-returns-value]

    def _calc(self, context, output) -> None:
        state = self._state(context)
        push = state.push
        forces = []
        if push is not None and push.active(context.get_time() - state.start_time):
            force = ExternallyAppliedSpatialForce()
            assert state.body_index is not None
            force.body_index = state.body_index
            force.p_BoBq_B = np.zeros(3)
            force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=np.asarray(push.force, dtype=float))
            forces.append(force)
        output.set_value(forces)


def recovery_time(
    times: np.ndarray, deviation: np.ndarray, start: float, bound: float
) -> float | None:
    """Time from ``start`` until ``deviation`` stays below ``bound`` to the end [s].

    ``deviation`` (S,) is sampled at ``times`` (S,); 0 when it never reaches
    ``bound``, None when it is still at or above it at the last sample (never
    recovered).
    """
    above = np.flatnonzero(np.asarray(deviation) >= bound)
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == len(times) - 1:
        return None
    return max(0.0, float(times[last + 1] - start))


def offset_start(start: np.ndarray, start_offset: np.ndarray | None) -> np.ndarray:
    """``start`` (n_dof) plus ``start_offset`` (None: no offset), of the same shape."""
    if start_offset is None:
        return start
    offset = np.asarray(start_offset, dtype=float)
    if offset.shape != start.shape:
        raise DisturbanceError(
            f"start offset has shape {offset.shape}; give one value per joint {start.shape}"
        )
    return start + offset


def set_trial_push(
    source: PushSource | None, root_context: Context, push: Push | None, start_time: float = 0.0
) -> None:
    """Set the trial's push on a diagram's push source (None: the diagram has none, so
    only no push can be set)."""
    if source is not None:
        source.SetPush(source.GetMyMutableContextFromRoot(root_context), push, start_time)
    elif push is not None:
        raise DisturbanceError("this executor cannot push: build it with pushes=True")
