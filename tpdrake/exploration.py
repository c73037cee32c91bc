"""Where to explore next: query strategies for step 2 (paper II-D and footnote 1).

The paper samples every exploration query from the distribution of the
demonstrated task parameters (:class:`DemonstratedStrategy`, the default of
``diagrams/*.yaml``). Its discussion names the next step: let the robot
choose the most useful task parameters. A strategy here is any object with

- ``propose(rng) -> task_params (Np,)``: the next query, and
- ``observe(query, measured, accepted)``: what that trial achieved (the
  measured task parameters (Np,); ``accepted`` is False for a trial left out
  of the dataset, e.g. one that touched the obstacle).

:func:`make_strategy` builds the built-in strategies by name from the
scenario (``exploration.strategy`` and ``exploration.strategies``) and an
:class:`ExplorationContext` that the learner fills in; a user passes their
own object to :func:`tpdrake.learner.learn` as ``strategy=``.

No Drake imports here: reachability (for the WAM, Drake's IK) comes in as a
callable.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tpdrake.gmm import GaussianMixture
from tpdrake.scenario import Scenario


@runtime_checkable
class QueryStrategy(Protocol):
    """Chooses exploration queries and learns from their outcomes."""

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        """The next query task parameters, shape (Np,)."""
        ...

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """Record the outcome of the trial run for ``query`` (both (Np,))."""
        ...


@dataclass(frozen=True, eq=False)
class ExplorationContext:
    """What the learner knows when exploration starts, for the built-in strategies.

    Attributes
    ----------
    demo_task_params : array, shape (P, Np)
        Task parameters of the demonstrations.
    query_mixture : GaussianMixture
        GMM over the demonstrated task parameters (the paper's sampler).
    n_traj : int
        Length N_t of a trajectory-model vector.
    dataset : callable
        ``dataset() -> (P', N_t + Np)``: the learner's current dataset of task
        vectors (demonstrations and accepted trials), read when needed.
    reachable : callable or None
        ``reachable(task_params (N, Np)) -> bool (N,)``: which task parameters
        the robot can reach without touching an obstacle; None: all of them.
    """

    demo_task_params: np.ndarray
    query_mixture: GaussianMixture
    n_traj: int
    dataset: Callable[[], np.ndarray]
    reachable: Callable[[np.ndarray], np.ndarray] | None = None


class DemonstratedStrategy:
    """The paper's strategy: every query drawn from the demonstrated distribution."""

    name = "demonstrated"

    def __init__(self, mixture: GaussianMixture):
        self.mixture = mixture

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        return self.mixture.sample(1, rng)[0]

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """The paper's sampler does not adapt."""


STRATEGY_NAMES = ("demonstrated",)
"""Names of the built-in strategies (``exploration.strategy``)."""


def make_strategy(scenario: Scenario, context: ExplorationContext) -> QueryStrategy:
    """The built-in strategy named by ``scenario.exploration.strategy``.

    Raises
    ------
    ValueError
        Unknown strategy name.
    """
    name = scenario.exploration.strategy
    if name == "demonstrated":
        return DemonstratedStrategy(context.query_mixture)
    raise ValueError(f"exploration.strategy is {name!r}; use one of {', '.join(STRATEGY_NAMES)}")
