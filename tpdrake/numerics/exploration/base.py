"""Where to explore next: query strategies for step 2 (paper II-D and footnote 1).

The paper samples every exploration query from the distribution of the
demonstrated task parameters (:class:`DemonstratedStrategy`, the default of
``diagrams/*.yaml``). Its discussion names the next step: let the robot
choose the most useful task parameters, "samplings directed to areas showing
the least exploration, to areas of highest reproduction errors, or to areas
where the learning curve is the fastest", and use the model's covariance. A
strategy here is any object with

- ``propose(rng) -> task_params (Np,)``: the next query, and
- ``observe(query, measured, accepted)``: what that trial achieved (the
  measured task parameters (Np,); ``accepted`` is False for a trial left out
  of the dataset, e.g. one that touched the obstacle).

Built-in strategies (``exploration.strategy``; settings in
``exploration.strategies``, :class:`tpdrake.config.scenario.StrategyConfig`):

- ``demonstrated`` (:class:`DemonstratedStrategy`): the paper's sampler.
- ``least_explored`` (:class:`LeastExploredStrategy`): of candidates drawn
  from the demonstrated distribution, the one farthest from every task
  parameter reached so far.
- ``max_error`` (:class:`MaxErrorStrategy`): the candidate whose nearest past
  trials missed their targets the most.
- ``uncertainty`` (:class:`UncertaintyStrategy`): the candidate where the
  elitist regression (Eq. 12-13) is least certain: the trace of its
  predictive covariance of ``x[t]``.
- ``learning_progress`` (:class:`LearningProgressStrategy`): SAGG-RIAC
  (Baranes & Oudeyer 2013): cells of the task region split as trials
  arrive; a cell is picked by its competence progress; the query is drawn
  inside it.
- ``frontier`` (:class:`FrontierStrategy`): goal babbling (Rolf, Steil &
  Gienger 2010) outward from the demonstrated region toward a target region,
  with a step per reached point that shrinks after bad misses.

Every built-in strategy but ``demonstrated`` never proposes task parameters
that ``reachable`` rejects. Distances are Euclidean in task-parameter units
(metres), as in the elitist regression's neighbourhoods, except in
``frontier``, whose steps are measured in widths of the demonstrated region.

:func:`make_strategy` builds the built-in strategies by name from the
scenario and an :class:`ExplorationContext` that the learner fills in; a user
passes their own object to :func:`tpdrake.learner.learn` as ``strategy=``.

No Drake imports here: reachability (for the WAM, Drake's IK) comes in as a
callable.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.stats import chi2

from tpdrake.config import Scenario, StrategyConfig
from tpdrake.errors import UserError
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.regions import Reachable, Region, demonstrated_region
from tpdrake.numerics.task_model import elite_count


class ExplorationError(UserError, ValueError):
    """A strategy that cannot propose a query (the message says what to change)."""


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
    layout : TaskLayout
        Where the start point and the goal sit in the task parameters.
    reachable : callable or None
        ``reachable(task_params (N, Np)) -> bool (N,)``: which task parameters
        the robot can reach without touching an obstacle; None: all of them.
    region : Region or None
        Target region of ``frontier`` (``exploration.region``); None: the
        demonstrated region (:func:`tpdrake.numerics.regions.demonstrated_region`)
        grown by ``evaluation.extension``.
    """

    demo_task_params: np.ndarray
    query_mixture: GaussianMixture
    n_traj: int
    dataset: Callable[[], np.ndarray]
    layout: TaskLayout
    reachable: Callable[[np.ndarray], np.ndarray] | None = None
    region: Region | None = None


def _squared_distances(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``|X_i - Y_j|^2`` for X (N, D) and Y (M, D), shape (N, M), never negative."""
    squared = np.sum(X * X, axis=1)[:, None] + np.sum(Y * Y, axis=1)[None, :] - 2.0 * (X @ Y.T)
    return np.maximum(squared, 0.0)


def _check_reachable(reachable: Reachable, points: np.ndarray) -> np.ndarray:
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
        accepted = _check_reachable(reachable, points[start:stop])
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
    limit = chi2.ppf(coverage, mixture.n_features)
    kept: list[np.ndarray] = []
    have = 0
    while have < n:
        draws = mixture.sample(n, rng)
        labels = np.argmax(mixture.log_component_densities(draws), axis=1)
        squared = np.empty(n)
        for k in np.unique(labels):
            rows = labels == k
            # A solve with the lower Cholesky factor L_k (3 x 3 to 6 x 6; numpy's
            # solve is faster here than a LAPACK triangular call through scipy).
            whitened = np.linalg.solve(mixture.cholesky[k], (draws[rows] - mixture.means[k]).T)
            squared[rows] = np.sum(whitened**2, axis=0)
        kept.append(draws[squared <= limit])
        have += kept[-1].shape[0]
    return np.concatenate(kept)[:n]


class DemonstratedStrategy:
    """The paper's strategy: every query drawn from the demonstrated distribution."""

    name = "demonstrated"

    def __init__(self, mixture: GaussianMixture):
        self.mixture = mixture

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        return self.mixture.sample(1, rng)[0]

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """The paper's sampler does not adapt."""


CANDIDATE_ROUNDS = 10
"""Fresh sets of candidates a candidate strategy draws when none of a set is reachable."""


class _History:
    """The trials seen by ``observe``: queries, measured, accepted, errors (growing arrays)."""

    def __init__(self, layout: TaskLayout):
        self.layout = layout
        n_params = layout.n_params
        self.queries = np.empty((0, n_params))
        self.measured = np.empty((0, n_params))
        self.accepted = np.empty(0, dtype=bool)
        self.errors = np.empty(0)

    def add(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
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


class _CandidateStrategy:
    """Scores candidates drawn from the demonstrated distribution; proposes the best reachable.

    Candidates are :func:`central_samples` of the demonstrated distribution
    (``coverage``: proposals in its far tails extrapolate the regression and
    can miss by decimetres). Subclasses define ``scores(candidates (C, Np))
    -> (C,)`` (higher: more useful). Ties break toward the earlier candidate.
    When ``reachable`` rejects a whole set, a fresh one is drawn (at most
    :data:`CANDIDATE_ROUNDS` sets).
    """

    name = ""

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
        self.history = _History(layout)

    def draw_candidates(self, rng: np.random.Generator) -> np.ndarray:
        """Candidates from the demonstrated distribution, shape (C, Np)."""
        return central_samples(self.mixture, self.n_candidates, rng, self.coverage)

    def explored(self) -> np.ndarray:
        """Demonstrations and the task parameters tried so far, shape (P + N, Np)."""
        return np.vstack([self.demo_task_params, self.history.explored()])

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        raise NotImplementedError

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


class LeastExploredStrategy(_CandidateStrategy):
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
    """

    name = "least_explored"

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        """Distance of each candidate (C, Np) to its nearest explored point [m], shape (C,)."""
        return np.sqrt(_squared_distances(candidates, self.explored()).min(axis=1))


class MaxErrorStrategy(_CandidateStrategy):
    """The candidate where the error predicted from past trials is largest.

    A candidate's predicted error is the mean final-point error (the last 3
    task parameters, ``|query - measured|``) of the ``neighbours`` past
    trials whose queries are nearest to it. Until ``neighbours`` trials have
    run, the prediction is undefined and the strategy proposes the least
    explored candidate (:class:`LeastExploredStrategy`'s score): far from
    every known point is where the error is expected to be largest.

    Parameters
    ----------
    mixture, demo_task_params, candidates, coverage, reachable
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
        squared = _squared_distances(candidates, self.history.queries)
        nearest = np.argpartition(squared, k - 1, axis=1)[:, :k]
        return self.history.errors[nearest].mean(axis=1)

    def scores(self, candidates: np.ndarray) -> np.ndarray:
        if len(self.history) < self.neighbours:
            return np.sqrt(_squared_distances(candidates, self.explored()).min(axis=1))
        return self.predicted_errors(candidates)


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
    elite = np.argsort(
        _squared_distances(queries, task_vectors[:, n_traj:]), axis=1, kind="stable"
    )[:, :count]  # (C, N)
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


class UncertaintyStrategy(_CandidateStrategy):
    """The candidate where the elitist regression is least certain (paper footnote 1).

    Scores every candidate by :func:`elitist_predictive_traces` on the
    learner's current dataset: the trace of the predictive covariance of
    ``x[t]`` given ``x[p]`` of the elitist Gaussian (Eq. 12-13), the model
    step 2 explores with. (The footnote's GMR covariance would need a GMM fit
    per proposal; the elitist Gaussian is the one the trials are regressed
    from.)

    Parameters
    ----------
    mixture, demo_task_params, candidates, coverage, reachable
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


@dataclass
class Cell:
    """A cell of :class:`LearningProgressStrategy`: a box and the trials aimed into it.

    Attributes
    ----------
    lower, upper : array, shape (Np,)
        Corners of the box.
    trials : list of int
        Indices of the trials whose query lies in the box, in arrival order.
    """

    lower: np.ndarray
    upper: np.ndarray
    trials: list[int]

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Whether each point of X (N, Np) lies in the (closed) box, shape (N,)."""
        return np.all((X >= self.lower) & (X <= self.upper), axis=1)


class LearningProgressStrategy:
    """SAGG-RIAC: explore the cells of the task region where competence improves fastest.

    The region (the demonstrated task parameters' bounding box grown by
    ``margin`` of its width on every side) is tiled by cells, initially one.
    A trial belongs to the cell holding its query (clipped into the region).
    A cell holding more than ``capacity`` trials splits in two along its
    widest dimension (in widths of the region) at the median of its trials'
    queries; each half keeps its trials. A cell's progress is
    ``|mean error of the older half - mean error of the newer half|`` over
    its last ``window`` trials (0 with fewer than two). A proposal picks a
    cell with probability ``(1 - random_share) softmax(progress / (temperature
    max progress)) + random_share / n_cells`` (uniform when no cell has
    progressed), then the first of ``draws`` samples of the demonstrated
    distribution inside that cell that ``reachable`` accepts; with none
    inside, the first reachable of ``draws`` uniform samples in the cell.
    Baranes & Oudeyer, Robotics and Autonomous Systems 61 (2013).

    Parameters
    ----------
    mixture : GaussianMixture
        The demonstrated distribution, dimension Np.
    demo_task_params : array, shape (P, Np)
    capacity, window : int
    random_share, temperature, margin : float
    draws : int
    reachable : callable, optional
    """

    name = "learning_progress"

    def __init__(
        self,
        mixture: GaussianMixture,
        demo_task_params: np.ndarray,
        *,
        capacity: int = 8,
        window: int = 8,
        random_share: float = 0.2,
        temperature: float = 0.25,
        margin: float = 0.1,
        draws: int = 200,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        if capacity < 2 or window < 2 or draws < 1:
            raise ValueError("learning progress needs capacity >= 2, window >= 2 and draws >= 1")
        if not (0 <= random_share <= 1 and temperature > 0 and margin >= 0):
            raise ValueError("learning progress needs random_share in [0, 1], temperature > 0")
        demo_task_params = np.asarray(demo_task_params, dtype=float)
        self.mixture = mixture
        self.capacity = int(capacity)
        self.window = int(window)
        self.random_share = float(random_share)
        self.temperature = float(temperature)
        self.draws = int(draws)
        self.reachable = reachable
        lower, upper = demo_task_params.min(axis=0), demo_task_params.max(axis=0)
        width = upper - lower
        self.lower, self.upper = lower - margin * width, upper + margin * width
        self.scale = np.where(width > 0, width, 1.0)
        self.cells = [Cell(self.lower.copy(), self.upper.copy(), [])]
        self.history = _History(layout)

    def _cell_of(self, point: np.ndarray) -> int:
        point = np.clip(point, self.lower, self.upper)[None]
        for index, cell in enumerate(self.cells):
            if cell.contains(point)[0]:
                return index
        raise AssertionError("the cells tile the region")  # pragma: no cover

    def progress(self) -> np.ndarray:
        """Competence progress of every cell [m], shape (n_cells,)."""
        values = np.zeros(len(self.cells))
        for index, cell in enumerate(self.cells):
            recent = self.history.errors[cell.trials[-self.window :]]
            if recent.size >= 2:
                half = recent.size // 2
                values[index] = abs(recent[:half].mean() - recent[half:].mean())
        return values

    def cell_probabilities(self) -> np.ndarray:
        """Probability of picking each cell at the next proposal, shape (n_cells,)."""
        progress = self.progress()
        n_cells = progress.size
        if progress.max() > 0:
            logits = progress / (self.temperature * progress.max())
            softmax = np.exp(logits - logits.max())
            softmax /= softmax.sum()
        else:
            softmax = np.full(n_cells, 1.0 / n_cells)
        return (1.0 - self.random_share) * softmax + self.random_share / n_cells

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        cell = self.cells[int(rng.choice(len(self.cells), p=self.cell_probabilities()))]
        draws = self.mixture.sample(self.draws, rng)
        uniform = rng.uniform(cell.lower, cell.upper, size=(self.draws, cell.lower.size))
        in_region = np.all((draws >= self.lower) & (draws <= self.upper), axis=1)
        # The cell's share of the demonstrated distribution, else uniform in the cell,
        # else (nothing reachable in the cell) anywhere in the region.
        for points in (draws[cell.contains(draws)], uniform, draws[in_region]):
            chosen = first_reachable(points, self.reachable)
            if chosen is not None:
                return points[chosen]
        raise ExplorationError(
            f"learning_progress: none of {2 * self.draws} draws is reachable; raise "
            "exploration.strategies.cell_draws or check the reachability test"
        )

    def _split(self, index: int) -> None:
        cell = self.cells[index]
        queries = self.history.queries[cell.trials]
        dim = int(np.argmax((cell.upper - cell.lower) / self.scale))
        cut = float(np.median(queries[:, dim]))
        if not cell.lower[dim] < cut < cell.upper[dim]:
            cut = 0.5 * (cell.lower[dim] + cell.upper[dim])
        low_upper, high_lower = cell.upper.copy(), cell.lower.copy()
        low_upper[dim] = high_lower[dim] = cut
        below = np.clip(queries, self.lower, self.upper)[:, dim] <= cut
        trials = np.asarray(cell.trials)
        self.cells[index : index + 1] = [
            Cell(cell.lower.copy(), low_upper, trials[below].tolist()),
            Cell(high_lower, cell.upper.copy(), trials[~below].tolist()),
        ]

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        self.history.add(query, measured, accepted)
        index = self._cell_of(self.history.queries[-1])
        self.cells[index].trials.append(len(self.history) - 1)
        if len(self.cells[index].trials) > self.capacity:
            self._split(index)


class FrontierStrategy:
    """Grow the explored region outward from the demonstrated one, toward a target region.

    Goal babbling in the spirit of Rolf, Steil & Gienger (IEEE TAMD 2010) and
    SAGG-RIAC's region growth. *Anchors* are the task parameters reached with
    a small error: the demonstrations, then the measured task parameters of
    every accepted trial whose final-point error is at most ``miss_error``
    (kept if inside the target region). Each anchor has its own step.
    A proposal draws ``targets`` points uniformly in the target region; for
    each, the nearest anchor ``a`` (distances in widths of the demonstrated
    region per dimension) steps toward it by the anchor's step, or reaches it
    if it is closer than that; the first such point that lies inside the
    target region and that ``reachable`` accepts is proposed. A step that
    ``reachable`` rejects shrinks that anchor's step. After the trial, its
    anchor's step grows by ``grow`` if the trial landed within ``miss_error``
    (and the measured point becomes an anchor with that step) or shrinks by
    ``shrink`` after a bad miss or a rejected trial, within ``[min_step,
    max_step]``. Early proposals lie just beyond the demonstrated region;
    as anchors spread, the proposals cover the reachable target region.

    Parameters
    ----------
    demo_task_params : array, shape (P, Np)
        The first anchors.
    target : Region
        Where proposals may lie.
    scale : array, shape (Np,)
        Unit of the step per dimension [task-parameter units], e.g. the
        demonstrated region's widths.
    step, min_step, max_step : float
        Initial step and its bounds, in units of ``scale``.
    shrink, grow : float
        Step factors after a bad miss (in (0, 1]) and after a success (>= 1).
    miss_error : float
        Final-point error above which a trial misses badly [m].
    targets : int
        Target points drawn per proposal.
    reachable : callable, optional
    """

    name = "frontier"

    def __init__(
        self,
        demo_task_params: np.ndarray,
        target: Region,
        scale: np.ndarray,
        *,
        step: float = 0.25,
        min_step: float = 0.02,
        max_step: float = 1.0,
        shrink: float = 0.5,
        grow: float = 1.5,
        miss_error: float = 0.05,
        targets: int = 20,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        if not 0 < min_step <= step <= max_step:
            raise ValueError("frontier needs 0 < min_step <= step <= max_step")
        if not (0 < shrink <= 1 and grow >= 1 and miss_error > 0 and targets >= 1):
            raise ValueError("frontier needs shrink in (0, 1], grow >= 1, miss_error > 0")
        demo_task_params = np.asarray(demo_task_params, dtype=float)
        self.scale = np.asarray(scale, dtype=float)
        if self.scale.shape != (target.n_params,) or not np.all(self.scale > 0):
            raise ValueError(f"scale must be {target.n_params} positive widths")
        inside = target.contains(demo_task_params)
        if not inside.any():
            raise ExplorationError(
                "frontier: no demonstration lies in the target region; give a region "
                "(exploration.region) that holds the demonstrated one"
            )
        self.target = target
        self.min_step, self.max_step = float(min_step), float(max_step)
        self.shrink, self.grow = float(shrink), float(grow)
        self.miss_error = float(miss_error)
        self.n_targets = int(targets)
        self.reachable = reachable
        self._anchors = demo_task_params[inside].copy()
        self._steps = np.full(self._anchors.shape[0], float(step))
        self._pending: tuple[np.ndarray, int] | None = None
        self.history = _History(layout)

    @property
    def anchors(self) -> np.ndarray:
        """Reached task parameters the steps start from, shape (A, Np) (a copy)."""
        return self._anchors.copy()

    @property
    def steps(self) -> np.ndarray:
        """Step of every anchor [widths of ``scale``], shape (A,) (a copy)."""
        return self._steps.copy()

    @property
    def pending_anchor(self) -> int | None:
        """Index of the anchor the last proposal stepped from (None once it is observed)."""
        return None if self._pending is None else self._pending[1]

    def _nearest_anchor(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the nearest anchor and its scaled distance for each point (N, Np)."""
        squared = _squared_distances(points / self.scale, self._anchors / self.scale)
        nearest = np.argmin(squared, axis=1)
        return nearest, np.sqrt(squared[np.arange(points.shape[0]), nearest])

    def _shrink(self, anchor: int) -> None:
        self._steps[anchor] = max(self.min_step, self._steps[anchor] * self.shrink)

    def candidates(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step toward each of ``targets`` uniform target points.

        Returns
        -------
        points : array, shape (T', Np)
            The steps that stay inside the target region, in draw order.
        anchors : array of int, shape (T',)
            The anchor each step starts from.
        stepped : array of bool, shape (T',)
            False where the target itself was within the step (proposed as is).
        """
        goals = self.target.sample_uniform(self.n_targets, rng)
        nearest, distances = self._nearest_anchor(goals)
        steps = self._steps[nearest]
        stepped = distances > steps
        fraction = np.where(stepped, steps / np.maximum(distances, 1e-300), 1.0)
        start = self._anchors[nearest]
        points = start + fraction[:, None] * (goals - start)
        keep = self.target.contains(points)
        return points[keep], nearest[keep], stepped[keep]

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        points, anchors, stepped = self.candidates(rng)
        chosen = None
        if self.reachable is None:
            chosen = 0 if points.shape[0] else None
        else:
            start, chunk = 0, 1
            while start < points.shape[0]:
                stop = min(points.shape[0], start + chunk)
                accepted = _check_reachable(self.reachable, points[start:stop])
                # A step into what the robot cannot reach: shorter steps from that anchor.
                for anchor in np.unique(anchors[start:stop][~accepted & stepped[start:stop]]):
                    self._shrink(int(anchor))
                if accepted.any():
                    chosen = start + int(np.argmax(accepted))
                    break
                start, chunk = stop, 4 * chunk
        if chosen is None:
            # No step is usable: propose a reached point again (an anchor the robot reaches).
            order = rng.permutation(self._anchors.shape[0])
            index = first_reachable(self._anchors[order], self.reachable)
            if index is None:
                raise ExplorationError(
                    "frontier: no step and no reached point is reachable; raise "
                    "exploration.strategies.frontier_targets or check the reachability test"
                )
            query, anchor = self._anchors[order[index]].copy(), int(order[index])
        else:
            query, anchor = points[chosen], int(anchors[chosen])
        self._pending = (query.copy(), anchor)
        return query

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        self.history.add(query, measured, accepted)
        query = self.history.queries[-1]
        if self._pending is not None and np.array_equal(self._pending[0], query):
            anchor = self._pending[1]
        else:
            anchor = int(self._nearest_anchor(query[None])[0][0])
        self._pending = None
        if accepted and self.history.errors[-1] <= self.miss_error:
            self._steps[anchor] = min(self.max_step, self._steps[anchor] * self.grow)
            reached = self.history.measured[-1]
            if self.target.contains(reached[None])[0]:
                self._anchors = np.vstack([self._anchors, reached])
                self._steps = np.append(self._steps, self._steps[anchor])
        else:
            self._shrink(anchor)


STRATEGY_NAMES = (
    "demonstrated",
    "least_explored",
    "max_error",
    "uncertainty",
    "learning_progress",
    "frontier",
)
"""Names of the built-in strategies (``exploration.strategy``)."""


def demonstrated_widths(region: Region) -> np.ndarray:
    """Mean width of the region's boxes per dimension, shape (Np,), zeros replaced.

    A dimension in which every box is flat takes the largest mean width (or
    1 when all are flat), so it still has a unit.
    """
    widths = region.widths.mean(axis=0)
    fallback = widths.max() if widths.max() > 0 else 1.0
    return np.where(widths > 0, widths, fallback)


def make_frontier(
    context: ExplorationContext, config: StrategyConfig, extension: float
) -> FrontierStrategy:
    """The ``frontier`` strategy of a context (target: ``context.region`` or the grown one)."""
    demonstrated = demonstrated_region(context.demo_task_params, context.query_mixture)
    target = context.region if context.region is not None else demonstrated.grow(extension)
    return FrontierStrategy(
        context.demo_task_params,
        target,
        demonstrated_widths(demonstrated),
        step=config.frontier_step,
        min_step=config.frontier_min_step,
        max_step=config.frontier_max_step,
        shrink=config.frontier_shrink,
        grow=config.frontier_grow,
        miss_error=config.miss_error,
        targets=config.frontier_targets,
        reachable=context.reachable,
        layout=context.layout,
    )


def make_strategy(scenario: Scenario, context: ExplorationContext) -> QueryStrategy:
    """The built-in strategy named by ``scenario.exploration.strategy``.

    Settings come from ``scenario.exploration.strategies``; ``uncertainty``
    also uses ``exploration.elite_fraction`` and ``elite_regularization``,
    ``frontier`` ``evaluation.extension`` (unless ``context.region`` is set).

    Raises
    ------
    ValueError
        Unknown strategy name.
    """
    name = scenario.exploration.strategy
    config = scenario.exploration.strategies
    mixture, demos, reachable = context.query_mixture, context.demo_task_params, context.reachable
    if name == "demonstrated":
        return DemonstratedStrategy(mixture)
    if name == "least_explored":
        return LeastExploredStrategy(
            mixture,
            demos,
            candidates=config.candidates,
            coverage=config.candidate_coverage,
            reachable=reachable,
            layout=context.layout,
        )
    if name == "max_error":
        return MaxErrorStrategy(
            mixture,
            demos,
            candidates=config.candidates,
            coverage=config.candidate_coverage,
            neighbours=config.neighbours,
            reachable=reachable,
            layout=context.layout,
        )
    if name == "uncertainty":
        return UncertaintyStrategy(
            mixture,
            demos,
            context.dataset,
            context.n_traj,
            candidates=config.candidates,
            coverage=config.candidate_coverage,
            elite_fraction=scenario.exploration.elite_fraction,
            regularization=scenario.exploration.elite_regularization,
            reachable=reachable,
            layout=context.layout,
        )
    if name == "learning_progress":
        return LearningProgressStrategy(
            mixture,
            demos,
            capacity=config.cell_capacity,
            window=config.progress_window,
            random_share=config.random_share,
            temperature=config.progress_temperature,
            margin=config.cell_margin,
            draws=config.cell_draws,
            reachable=reachable,
            layout=context.layout,
        )
    if name == "frontier":
        return make_frontier(context, config, scenario.evaluation.extension)
    raise ValueError(f"exploration.strategy is {name!r}; use one of {', '.join(STRATEGY_NAMES)}")
