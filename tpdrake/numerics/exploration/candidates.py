"""Candidate strategies: score draws of the demonstrated distribution, propose the best reachable.

- ``least_explored`` (:class:`LeastExploredStrategy`): the candidate farthest
  from every task parameter reached so far.
- ``max_error`` (:class:`MaxErrorStrategy`): the candidate whose nearest past
  trials missed their targets the most.
- ``uncertainty`` (:class:`UncertaintyStrategy`): the candidate where the
  elitist regression (Eq. 12-13) is least certain, the trace of its
  predictive covariance of ``x[t]`` (paper, footnote 1).

Distances are Euclidean in task-parameter units (metres), as in the elitist
regression's neighbourhoods.
"""

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from tpdrake.numerics.elitist import elitist_predictive_traces
from tpdrake.numerics.exploration.base import (
    ExplorationContext,
    ExplorationError,
    TrialHistory,
    central_samples,
    first_reachable,
)
from tpdrake.numerics.exploration.settings import DEFAULTS, StrategyConfig
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.linalg import squared_distances
from tpdrake.numerics.regions import Reachable

CANDIDATE_ROUNDS = 10
"""Fresh sets of candidates a candidate strategy draws when none of a set is reachable."""


class CandidateStrategy(ABC):
    """Scores candidates drawn from the demonstrated distribution; proposes the best reachable.

    Candidates are :func:`central_samples` of the demonstrated distribution
    (``coverage``: proposals in its far tails extrapolate the regression and
    can miss by decimetres). Subclasses define ``scores(candidates (C, Np))
    -> (C,)`` (higher: more useful). Ties break toward the earlier candidate.
    When ``reachable`` rejects a whole set, a fresh one is drawn (at most
    :data:`CANDIDATE_ROUNDS` sets).
    """

    name: str

    def __init__(
        self,
        mixture: GaussianMixture,
        demo_task_params: np.ndarray,
        *,
        candidates: int = DEFAULTS.candidates,
        coverage: float = DEFAULTS.candidate_coverage,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        if candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {candidates}")
        if not 0 < coverage <= 1:
            raise ValueError(f"coverage must be in (0, 1], got {coverage}")
        self.mixture = mixture
        self.demo_task_params = np.asarray(demo_task_params, dtype=float)
        if self.demo_task_params.ndim != 2 or self.demo_task_params.shape[1] != mixture.n_features:
            raise ValueError(
                f"demonstration task parameters must have shape (P, {mixture.n_features}), got "
                f"{self.demo_task_params.shape}"
            )
        self.n_candidates = int(candidates)
        self.coverage = float(coverage)
        self.reachable = reachable
        self.history = TrialHistory(layout)

    def draw_candidates(self, rng: np.random.Generator) -> np.ndarray:
        """Candidates from the demonstrated distribution, shape (C, Np)."""
        return central_samples(self.mixture, self.n_candidates, rng, self.coverage)

    def explored(self) -> np.ndarray:
        """Demonstrations and the task parameters tried so far, shape (P + N, Np)."""
        return np.vstack([self.demo_task_params, self.history.explored()])

    @abstractmethod
    def scores(self, candidates: np.ndarray) -> np.ndarray:
        """Usefulness of each candidate (C, Np), shape (C,) (higher: more useful)."""

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        for _ in range(CANDIDATE_ROUNDS):
            candidates = self.draw_candidates(rng)
            order = np.argsort(-self.scores(candidates), kind="stable")
            chosen = first_reachable(candidates[order], self.reachable)
            if chosen is not None:
                return candidates[order[chosen]]
        raise ExplorationError(
            f"{self.name}: none of {CANDIDATE_ROUNDS} x {self.n_candidates} candidates is "
            "reachable (the reachability check refuses them all: the tip may reach only a "
            "surface, or the demonstrated targets lie beyond the check's tolerance); check "
            "the scenario's reachability section, or use --strategy demonstrated, which "
            "needs no check"
        )

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        self.history.add(query, measured, accepted)


class LeastExploredStrategy(CandidateStrategy):
    """The candidate farthest from every task parameter explored so far.

    Of ``candidates`` draws from the demonstrated distribution, the one whose
    Euclidean distance to the nearest explored point is largest; explored are
    the demonstrations, the measured task parameters of accepted trials and
    the queries of rejected ones (Mitchell's best-candidate sampling: the
    proposals fill the demonstrated distribution evenly).

    Parameters
    ----------
    mixture : GaussianMixture
        The demonstrated distribution (the query mixture), dimension Np.
    demo_task_params : array, shape (P, Np)
    candidates : int
        Draws per proposal.
    coverage : float
        Central probability mass of each component candidates are kept in.
    reachable : callable, optional
        ``reachable(task_params (N, Np)) -> bool (N,)``.
    layout : TaskLayout
        Where the goal sits in the task parameters (for the trials' errors).
    """

    name = "least_explored"

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        """Distance of each candidate (C, Np) to its nearest explored point [m], shape (C,)."""
        return np.sqrt(squared_distances(candidates, self.explored()).min(axis=1))

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "LeastExploredStrategy":
        """The strategy over ``context``'s demonstrations with ``candidates`` and coverage."""
        return cls(
            context.query_mixture,
            context.demo_task_params,
            candidates=settings.candidates,
            coverage=settings.candidate_coverage,
            reachable=context.reachable,
            layout=context.layout,
        )


class MaxErrorStrategy(CandidateStrategy):
    """The candidate where the error predicted from past trials is largest.

    A candidate's predicted error is the mean final-point error (over the
    layout's goal, ``|query - measured|``) of the ``neighbours`` past
    trials whose queries are nearest to it. Until ``neighbours`` trials have
    run, the prediction is undefined and the strategy proposes the least
    explored candidate (:class:`LeastExploredStrategy`'s score): far from
    every known point is where the error is expected to be largest.

    Parameters
    ----------
    mixture, demo_task_params, candidates, coverage, reachable, layout
        As :class:`LeastExploredStrategy`.
    neighbours : int
        Past trials averaged per candidate.
    """

    name = "max_error"

    def __init__(
        self,
        mixture: GaussianMixture,
        demo_task_params: np.ndarray,
        *,
        candidates: int = DEFAULTS.candidates,
        coverage: float = DEFAULTS.candidate_coverage,
        neighbours: int = DEFAULTS.neighbours,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        super().__init__(
            mixture,
            demo_task_params,
            candidates=candidates,
            coverage=coverage,
            reachable=reachable,
            layout=layout,
        )
        if neighbours < 1:
            raise ValueError(f"neighbours must be >= 1, got {neighbours}")
        self.neighbours = int(neighbours)

    def predicted_errors(self, candidates: np.ndarray) -> np.ndarray:
        """Mean error of the nearest ``neighbours`` trials [m], shape (C,) for (C, Np).

        Needs at least ``neighbours`` observed trials.
        """
        k = self.neighbours
        if len(self.history) < k:
            raise ValueError(f"{len(self.history)} trials observed, {k} needed")
        squared = squared_distances(candidates, self.history.queries)
        nearest = np.argpartition(squared, k - 1, axis=1)[:, :k]
        return self.history.errors[nearest].mean(axis=1)

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        if len(self.history) < self.neighbours:
            return np.sqrt(squared_distances(candidates, self.explored()).min(axis=1))
        return self.predicted_errors(candidates)

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "MaxErrorStrategy":
        """The strategy with ``candidates``, coverage and ``neighbours`` of ``settings``."""
        return cls(
            context.query_mixture,
            context.demo_task_params,
            candidates=settings.candidates,
            coverage=settings.candidate_coverage,
            neighbours=settings.neighbours,
            reachable=context.reachable,
            layout=context.layout,
        )


class UncertaintyStrategy(CandidateStrategy):
    """The candidate where the elitist regression is least certain (paper footnote 1).

    Scores every candidate by :func:`elitist_predictive_traces` on the
    learner's current dataset: the trace of the predictive covariance of
    ``x[t]`` given ``x[p]`` of the elitist Gaussian (Eq. 12-13), the model
    step 2 explores with. (The footnote's GMR covariance would need a GMM fit
    per proposal; the elitist Gaussian is the one the trials are regressed
    from.)

    Parameters
    ----------
    mixture, demo_task_params, candidates, coverage, reachable, layout
        As :class:`LeastExploredStrategy`.
    dataset : callable
        ``dataset() -> (P', N_t + Np)``, the current task vectors.
    n_traj : int
        N_t.
    elite_fraction, regularization : float
        ``exploration.elite_fraction`` and ``exploration.elite_regularization``.
    """

    name = "uncertainty"

    def __init__(
        self,
        mixture: GaussianMixture,
        demo_task_params: np.ndarray,
        dataset: Callable[[], np.ndarray],
        n_traj: int,
        *,
        candidates: int = DEFAULTS.candidates,
        coverage: float = DEFAULTS.candidate_coverage,
        elite_fraction: float = 0.5,
        regularization: float = 1e-6,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        super().__init__(
            mixture,
            demo_task_params,
            candidates=candidates,
            coverage=coverage,
            reachable=reachable,
            layout=layout,
        )
        self.dataset = dataset
        self.n_traj = int(n_traj)
        self.elite_fraction = float(elite_fraction)
        self.regularization = float(regularization)

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        return elitist_predictive_traces(
            self.dataset(),
            self.n_traj,
            candidates,
            fraction=self.elite_fraction,
            regularization=self.regularization,
        )

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "UncertaintyStrategy":
        """The strategy on the learner's dataset and its elitist regression's settings."""
        return cls(
            context.query_mixture,
            context.demo_task_params,
            context.dataset,
            context.n_traj,
            candidates=settings.candidates,
            coverage=settings.candidate_coverage,
            elite_fraction=context.elite_fraction,
            regularization=context.elite_regularization,
            reachable=context.reachable,
            layout=context.layout,
        )
