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

from tpdrake.numerics.exploration.base import (
    ExplorationContext,
    ExplorationError,
    TrialHistory,
    central_samples,
    first_reachable,
    squared_distances,
)
from tpdrake.numerics.exploration.settings import StrategyConfig
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.regions import Reachable
from tpdrake.numerics.elitist import elite_count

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
        candidates: int = 10,
        coverage: float = 0.95,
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
            "reachable; check the reachability test or the demonstrated distribution"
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
        candidates: int = 10,
        coverage: float = 0.95,
        neighbours: int = 3,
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


def elitist_predictive_traces(
    task_vectors: np.ndarray,
    n_traj: int,
    queries: np.ndarray,
    *,
    fraction: float = 0.5,
    regularization: float = 1e-6,
) -> np.ndarray:
    r"""Trace of the elitist regression's predictive covariance of ``x[t]`` at each query.

    For a query, the elite are the ``N`` dataset points nearest in task
    space (as :func:`tpdrake.numerics.task_model.elite_indices`: Euclidean, ties by
    index); their Gaussian (biased covariance, ``Sigma_0 = regularization I``
    on the task block, Eq. 12-13) gives the conditional covariance
    :math:`\Sigma^{[t|p]} = \Sigma^{[t]} - \Sigma^{[tp]} (\Sigma^{[p]})^{-1} \Sigma^{[pt]}`,
    the residual spread of the linear fit. The prediction at the query adds
    the uncertainty of the fitted line (ordinary least squares with an
    intercept):

    .. math::
        \operatorname{tr} \Sigma^{[t|p]} \left(1 + \frac{1 + d^2}{N}\right),
        \qquad d^2 = (x^{[p]} - \mu^{[p]})^\top (\Sigma^{[p]})^{-1} (x^{[p]} - \mu^{[p]}),

    large where the neighbourhood is curved or noisy, and where the query
    lies far from its elite (sparse data). Vectorised over the queries;
    Cholesky factors, no inverse.

    Parameters
    ----------
    task_vectors : array, shape (P, N_t + Np)
    n_traj : int
        N_t.
    queries : array, shape (C, Np)
    fraction, regularization : float
        ``exploration.elite_fraction`` and ``exploration.elite_regularization``.

    Returns
    -------
    traces : array, shape (C,)
    """
    task_vectors = np.asarray(task_vectors, dtype=float)
    queries = np.asarray(queries, dtype=float)
    n_points, n_params = task_vectors.shape[0], task_vectors.shape[1] - n_traj
    count = elite_count(n_points, fraction)
    elite = np.argsort(squared_distances(queries, task_vectors[:, n_traj:]), axis=1, kind="stable")[
        :, :count
    ]  # (C, N)
    # Elite moments as products with a (C, P) averaging matrix (BLAS, no (C, N, D) copy),
    # on the dataset centred once (keeps E[x y] - E[x] E[y] free of cancellation).
    centre = task_vectors.mean(axis=0)
    data = task_vectors - centre
    traj, params = data[:, :n_traj], data[:, n_traj:]
    averaging = np.zeros((queries.shape[0], n_points))
    np.put_along_axis(averaging, elite, 1.0 / count, axis=1)
    mean = averaging @ data  # (C, N_t + Np)
    mean_t, mean_p = mean[:, :n_traj], mean[:, n_traj:]
    second_pp = averaging @ (params[:, :, None] * params[:, None, :]).reshape(n_points, -1)
    second_pt = averaging @ (params[:, :, None] * traj[:, None, :]).reshape(n_points, -1)
    sigma_pp = second_pp.reshape(-1, n_params, n_params) - mean_p[:, :, None] * mean_p[:, None, :]
    sigma_pp += regularization * np.eye(n_params)
    sigma_pt = second_pt.reshape(-1, n_params, n_traj) - mean_p[:, :, None] * mean_t[:, None, :]
    trace_t = averaging @ np.sum(traj * traj, axis=1) - np.sum(mean_t * mean_t, axis=1)
    cholesky = np.linalg.cholesky(sigma_pp)
    # Solves with the lower triangular factor L: whitened = L^{-1} [Sigma_pt, x - mu_p].
    offsets = queries - centre[n_traj:] - mean_p
    right = np.concatenate([sigma_pt, offsets[:, :, None]], axis=2)
    whitened = np.linalg.solve(cholesky, right)
    explained = np.einsum("cpd,cpd->c", whitened[:, :, :-1], whitened[:, :, :-1])
    conditional = np.maximum(trace_t - explained, 0.0)
    mahalanobis_sq = np.einsum("cp,cp->c", whitened[:, :, -1], whitened[:, :, -1])
    return conditional * (1.0 + (1.0 + mahalanobis_sq) / count)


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
        candidates: int = 10,
        coverage: float = 0.95,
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
