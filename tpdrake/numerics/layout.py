"""The task-parameter layout: which task parameters are the start point and which the goal.

Every task vector ends with its task parameters ``x[p]`` (Np,). A task whose
start point varies (reaching) lays them out as ``[start (3), goal]``; a task
that starts from a fixed posture (the WAM, push) as ``[goal]``. The learner,
the strategies and the executors all read this one object, built from the
scenario (:attr:`tpdrake.config.Scenario.layout`) and passed
explicitly, so no code guesses how many trailing parameters are the goal.
"""

from dataclasses import dataclass

import numpy as np

START_DIMS = 3
"""Coordinates of a start point that is a task parameter (a 3D position)."""


@dataclass(frozen=True)
class TaskLayout:
    """Where the start point and the goal sit in the task parameters.

    Attributes
    ----------
    n_start : int
        0 (the start is a fixed posture) or 3 (the first three task
        parameters are the start point [m]).
    n_goal : int
        Number of goal coordinates, the last task parameters (reaching, WAM:
        the 3D target; push: the box's final x, y).
    """

    n_start: int
    n_goal: int

    def __post_init__(self):
        if self.n_start not in (0, START_DIMS):
            raise ValueError(f"n_start is {self.n_start}; use 0 or {START_DIMS}")
        if self.n_goal < 1:
            raise ValueError(f"n_goal is {self.n_goal}; a task has at least one goal coordinate")

    @property
    def n_params(self) -> int:
        """Np, the number of task parameters."""
        return self.n_start + self.n_goal

    @property
    def start_in_params(self) -> bool:
        """True when the start point is part of the task parameters."""
        return self.n_start > 0

    def start(self, task_params: np.ndarray) -> np.ndarray:
        """The start point, shape (..., n_start), of task parameters (..., Np)."""
        return np.asarray(task_params, dtype=float)[..., : self.n_start]

    def goal(self, task_params: np.ndarray) -> np.ndarray:
        """The goal coordinates, shape (..., n_goal), of task parameters (..., Np)."""
        return np.asarray(task_params, dtype=float)[..., self.n_start : self.n_params]

    def compose(self, start_point: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Task parameters (Np,) of a measured start point (3,) and goal (n_goal,).

        The start point is part of the result only when it is a task
        parameter; it is ignored otherwise.
        """
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (self.n_goal,):
            raise ValueError(f"goal has shape {goal.shape}; expected ({self.n_goal},)")
        if not self.start_in_params:
            return goal
        return np.concatenate([np.asarray(start_point, dtype=float), goal])

    def final_point_error(self, desired: np.ndarray, measured: np.ndarray):
        """Distance between the desired and the achieved goal [m].

        The error the paper reports: the start point, when a task parameter,
        does not count. For task parameters (Np,) a float; for (T, Np) an
        array (T,).
        """
        difference = self.goal(measured) - self.goal(desired)
        if difference.ndim == 1:
            return float(np.linalg.norm(difference))
        return np.linalg.norm(difference, axis=-1)
