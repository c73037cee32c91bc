"""The learner's interface: what a trial returns, what executes and predicts it, one trial."""

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.trajectory import (
    TrajectoryModel,
)


@dataclass(frozen=True, eq=False)
class TrialOutcome:
    """What an executor reports of one trial.

    Attributes
    ----------
    measured : array, shape (Np,)
        The achieved task parameters (laid out by the scenario's ``layout``).
    diagnostics : object
        What else the executor observed. The learner does not read it: it
        hands it on in :attr:`Trial.diagnostics` to ``accept_trial`` and
        ``on_trial``. :class:`tpdrake.drake.simulation.DrakeExecutor` gives a
        :class:`tpdrake.drake.simulation.TrialDiagnostics` (contacts, failure, ...);
        :class:`IdealExecutor`, which observes nothing else, None.
    """

    measured: np.ndarray
    diagnostics: Any


class Executor(Protocol):
    """Runs one trial of a trajectory model and measures the achieved task parameters."""

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> TrialOutcome:
        """Run ``model`` for the query ``task_params`` (Np,); return the measured (Np,)
        with the trial's diagnostics."""
        ...


class Predictor(Protocol):
    """Maps task parameters to a trajectory model."""

    def predict(self, task_params: np.ndarray) -> TrajectoryModel: ...


@dataclass(frozen=True, eq=False)
class Trial:
    """One exploration trial: the query, the trajectory vector and what was measured."""

    query: np.ndarray
    vector: np.ndarray
    measured: np.ndarray
    # Where the start point and the goal sit in query and measured.
    layout: TaskLayout
    accepted: bool = True
    # The executor's diagnostics of the trial (TrialOutcome.diagnostics).
    diagnostics: Any = field(default=None, repr=False)

    @property
    def error(self) -> float:
        """Final-point error of the trial [m]."""
        return self.layout.final_point_error(self.query, self.measured)
