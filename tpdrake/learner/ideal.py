"""An ideal executor: the spring-damper run exactly in numpy, for tip-position tasks."""

from dataclasses import dataclass

import numpy as np

from tpdrake.config import Scenario
from tpdrake.learner.adapters import spring_damper_for, start_position
from tpdrake.learner.protocols import TrialOutcome
from tpdrake.numerics.trajectory import (
    TrajectoryModel,
)


@dataclass
class IdealExecutor:
    """Runs the spring-damper exactly (numpy) as an ideal point in Cartesian space.

    The trial starts at rest at :func:`start_position`, runs for
    ``duration + settle`` seconds at step ``dt`` with the attractor ending as
    ``trajectory.end_of_motion`` says (as the Drake trial's), and measures the start and
    end point (reaching: Np = 6) or only the end point (Np = 3), laid out by
    the scenario's :class:`~tpdrake.numerics.layout.TaskLayout`; it has no
    diagnostics (None). Only for tasks whose positions are the tip position
    (3 DOF).
    """

    scenario: Scenario
    dt: float = 0.001

    def __post_init__(self) -> None:
        if self.scenario.n_dof != 3 or self.scenario.measurement.body:
            raise ValueError(
                "IdealExecutor needs a 3-DOF Cartesian task that measures the tip (positions = tip)"
            )
        self._spring_damper = spring_damper_for(self.scenario)

    def rollout(self, model: TrajectoryModel, task_params: np.ndarray):
        """Times and positions (T + 1, 3) of the ideal trial."""
        start = start_position(self.scenario, task_params)
        duration = self.scenario.duration + self.scenario.simulation.settle
        times, positions, _ = model.rollout(
            self._spring_damper,
            start,
            duration,
            self.dt,
            hold_after=self.scenario.duration,
            end_of_motion=self.scenario.trajectory.end_of_motion,
        )
        return times, positions

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> TrialOutcome:
        _, positions = self.rollout(model, task_params)
        goal = positions[-1][self.scenario.measurement.dims]
        return TrialOutcome(self.scenario.layout.compose(positions[0], goal), None)
