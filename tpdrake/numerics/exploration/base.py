"""What every query strategy shares: the protocol, the context, reachability, central draws, trials.

A strategy is any object with ``propose(rng) -> task_params (Np,)`` and
``observe(query, measured, accepted)`` (:class:`QueryStrategy`). The
built-in ones are made from an :class:`ExplorationContext` (what the learner
knows when exploration starts) and their settings
(:class:`tpdrake.numerics.exploration.settings.StrategyConfig`); they share
the lazy reachability test :func:`first_reachable`, the draws of the central
part of the demonstrated distribution :func:`central_samples` and the record
of the trials seen so far :class:`TrialHistory`.

No Drake imports here: reachability (for the WAM, Drake's IK) comes in as a
callable.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tpdrake.errors import UserError
from tpdrake.numerics.exploration.settings import StrategyConfig
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.regions import Reachable, Region


class ExplorationError(UserError, ValueError):
    """A strategy that cannot propose a query (the message says what to change)."""


class QueryStrategy(Protocol):
    """Chooses exploration queries and learns from their outcomes."""

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        """The next query task parameters, shape (Np,)."""
        ...

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """Record the outcome of the trial run for ``query`` (both (Np,))."""
        ...


@dataclass(frozen=True, eq=False, kw_only=True)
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
    layout : TaskLayout
        Where the start point and the goal sit in the task parameters.
    elite_fraction, elite_regularization : float
        The learner's elitist regression (``exploration.elite_fraction`` and
        ``exploration.elite_regularization``), whose uncertainty
        ``uncertainty`` scores.
    extension : float
        Growth of the demonstrated region, as a fraction of each box's width
        per side, that gives ``frontier``'s target region when ``region`` is
        None (``evaluation.extension``).
    reachable : callable or None
        ``reachable(task_params (N, Np)) -> bool (N,)``: which task parameters
        the robot can reach without touching an obstacle; None: all of them.
    region : Region or None
        Target region of ``frontier`` chosen by the caller (e.g. the part of
        the workspace to cover); None: the demonstrated region
        (:func:`tpdrake.numerics.regions.demonstrated_region`) grown by
        ``extension``.
    """

    demo_task_params: np.ndarray
    query_mixture: GaussianMixture
    n_traj: int
    dataset: Callable[[], np.ndarray]
    layout: TaskLayout
    elite_fraction: float
    elite_regularization: float
    extension: float
    reachable: Reachable | None = None
    region: Region | None = None


class BuiltinStrategy(QueryStrategy, Protocol):
    """A strategy the registry can build by name from a context and its settings."""

    name: str

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "BuiltinStrategy":
        """The strategy for ``context`` with ``settings`` (``exploration.strategies``)."""
        ...


def check_reachable(reachable: Reachable, points: np.ndarray) -> np.ndarray:
    """``reachable(points)`` as bool (N,) for points (N, Np); ValueError on any other shape."""
    accepted = np.asarray(reachable(points), dtype=bool).reshape(-1)
    if accepted.shape != (points.shape[0],):
        raise ValueError(
            f"reachable returned shape {accepted.shape} for {points.shape[0]} task parameters"
        )
    return accepted


def first_reachable(points: np.ndarray, reachable: Reachable | None) -> int | None:
    """Index of the first of ``points`` (N, Np) that ``reachable`` accepts, or None.

    ``reachable`` is asked lazily, in chunks of 1, 4, 16, ... points, so the
    usual case (the first point is reachable) costs one call on one point.
    """
    if points.shape[0] == 0:
        return None
    if reachable is None:
        return 0
    start, chunk = 0, 1
    while start < points.shape[0]:
        stop = min(points.shape[0], start + chunk)
        accepted = check_reachable(reachable, points[start:stop])
        if accepted.any():
            return start + int(np.argmax(accepted))
        start, chunk = stop, 4 * chunk
    return None


def central_samples(
    mixture: GaussianMixture, n: int, rng: np.random.Generator, coverage: float
) -> np.ndarray:
    """``n`` draws of the mixture, kept only in the central part of their component.

    A draw is kept when its squared Mahalanobis distance to its most likely
    component is at most the ``coverage`` quantile of the chi-square law
    with Np degrees of freedom (the ellipsoid that holds ``coverage`` of a
    Gaussian's mass); ``coverage = 1`` keeps every draw. Drawn in rounds of
    ``n`` until ``n`` are kept.

    Returns
    -------
    samples : array, shape (n, Np)
    """
    if coverage >= 1:
        return mixture.sample(n, rng)
    # scipy.stats is slow to import: only the strategies that draw central samples load it.
    from scipy.stats import chi2

    limit = chi2.ppf(coverage, mixture.n_features)
    kept: list[np.ndarray] = []
    have = 0
    while have < n:
        draws = mixture.sample(n, rng)
        labels = np.argmax(mixture.log_component_densities(draws), axis=1)
        # Each draw's squared distance to its own component, of the (K, n) to all.
        squared = mixture.components.squared_mahalanobis(draws)[labels, np.arange(n)]
        kept.append(draws[squared <= limit])
        have += kept[-1].shape[0]
    return np.concatenate(kept)[:n]


class TrialHistory:
    """The trials seen by ``observe``: queries, measured, accepted, errors (growing arrays).

    Attributes
    ----------
    queries, measured : array, shape (N, Np)
    accepted : array of bool, shape (N,)
    errors : array, shape (N,)
        Final-point error of every trial [m] (over the layout's goal).
    """

    def __init__(self, layout: TaskLayout):
        self.layout = layout
        n_params = layout.n_params
        self.queries = np.empty((0, n_params))
        self.measured = np.empty((0, n_params))
        self.accepted = np.empty(0, dtype=bool)
        self.errors = np.empty(0)

    def add(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """Append one trial (query and measured (Np,))."""
        query = np.asarray(query, dtype=float).reshape(1, -1)
        measured = np.asarray(measured, dtype=float).reshape(1, -1)
        if query.shape != measured.shape or query.shape[1] != self.queries.shape[1]:
            raise ValueError(
                f"observe needs a query and a measurement of {self.queries.shape[1]} task "
                f"parameters, got {query.size} and {measured.size}"
            )
        self.queries = np.vstack([self.queries, query])
        self.measured = np.vstack([self.measured, measured])
        self.accepted = np.append(self.accepted, bool(accepted))
        self.errors = np.append(self.errors, self.layout.final_point_error(query, measured))

    def __len__(self) -> int:
        return self.errors.size

    def explored(self) -> np.ndarray:
        """Task parameters tried so far, shape (N, Np): measured if accepted, else the query.

        A rejected trial (e.g. a contact) is not in the dataset, but its query
        was tried: counting it keeps a strategy from proposing it again.
        """
        return np.where(self.accepted[:, None], self.measured, self.queries)
