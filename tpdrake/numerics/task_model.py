"""Regression from task parameters to trajectory models (paper II-D and II-E).

A task vector is ``x = [x[t], x[p]]``: a trajectory-model vector (Eq. 11)
followed by its task parameters. Two predictors map a query ``x[p]`` to
``x[t]``:

- :func:`elitist_regression` (Eq. 12-13): one Gaussian over the ``N``
  dataset points nearest to the query in task space, conditioned on ``x[p]``;
- :class:`TaskModel` (Eq. 14-17): a GMM over all task vectors and GMR.

The number of components K* of the task model can be chosen from the data
(:func:`select_n_components`, ``fit_task_model(..., n_components="auto")``)
by cross-validated held-out likelihood or by BIC. A :class:`TaskModel` also
says how sure it is: :meth:`TaskModel.predict_with_covariance` returns the GMR
conditional covariance with the mean, and :meth:`TaskModel.out_of_distribution`
tells whether a query lies outside what the model was trained on.

No Drake imports here.
"""

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.stats import chi2

from tpdrake.errors import UserError
from tpdrake.files import read_npz, save_npz_atomic
from tpdrake.numerics.gmm import ConvergenceWarning, GaussianMixture, _read_only, fit_gmm
from tpdrake.numerics.trajectory import TrajectoryModel

MODEL_FORMAT_VERSION = 2
"""Version of the MODEL.npz layout written by :meth:`TaskModel.save` (2: with
``input_features``; version-1 files, linear inputs, are still read)."""

INPUT_FEATURES = ("linear", "quadratic", "auto")
"""What GMR conditions on (``task_model.input_features``): the task parameters
(``linear``, the paper's), the task parameters followed by their second-order
monomials (``quadratic``, :class:`QuadraticFeatures`), or whichever of the two
predicts held-out task vectors better (``auto``, :func:`choose_input_features`)."""


OUT_OF_DISTRIBUTION_PROBABILITY = 0.999
"""Chi-square quantile of :meth:`TaskModel.out_of_distribution`'s threshold.

A query is outside the training data when its Mahalanobis distance to every
component's task-parameter marginal exceeds ``sqrt(chi2.ppf(0.999, Np))``
(4.03 for Np = 3, 4.74 for Np = 6). Why 0.999: for task parameters drawn
from the model only one query in a thousand is flagged, so the warning is not
noise on demonstrated queries, and when the training data fill a box
uniformly every corner of it stays inside (a corner lies at ``sqrt(3 Np)``
from the mean of the uniform distribution over the box: 3.0 for Np = 3,
4.24 for Np = 6; the 0.99 quantile, 4.10 for Np = 6, would flag them). A
query half the box's width beyond it lies at ``2 sqrt(3) = 3.46`` along that
dimension: flagged when it is that far out in two dimensions at once (4.90),
not in one. Measured on learnt models (report of issue 9): no demonstration
and no training point is flagged; 0.4-0.9 % of queries drawn from the
demonstrated distribution are. Few demonstrations do not fill their box,
though: 12 reaching demonstrations in 6-D leave a third of it beyond the
threshold, and the warning there is true (no training data lie there).
"""


class ModelFileError(UserError, ValueError):
    """A model file that cannot be loaded (the message says why)."""


def _check_task_vectors(task_vectors: np.ndarray, n_traj: int) -> np.ndarray:
    task_vectors = np.asarray(task_vectors, dtype=float)
    if task_vectors.ndim != 2 or not 0 < n_traj < task_vectors.shape[1]:
        raise ValueError(
            f"task vectors must have shape (P, N_t + Np) with N_t = {n_traj} < N_t + Np, "
            f"got shape {task_vectors.shape}"
        )
    if not np.all(np.isfinite(task_vectors)):
        raise ValueError("task vectors contain NaN or inf")
    return task_vectors


def elite_count(n_points: int, fraction: float) -> int:
    """Elite size ``N = max(2, floor(fraction P))``, at most ``P`` (Eq. 12: N = P/2)."""
    return min(n_points, max(2, int(fraction * n_points)))


def elite_indices(task_params: np.ndarray, query: np.ndarray, fraction: float) -> np.ndarray:
    """Indices of the ``N = max(2, floor(fraction P))`` points nearest the query.

    Distances are Euclidean in task-parameter space; ties break by index
    (stable sort), so the selection is deterministic.

    Parameters
    ----------
    task_params : array, shape (P, Np)
    query : array, shape (Np,)
    """
    count = elite_count(task_params.shape[0], fraction)
    distances = np.sum((task_params - query[None, :]) ** 2, axis=1)
    return np.argsort(distances, kind="stable")[:count]


def elitist_regression(
    task_vectors: np.ndarray,
    n_traj: int,
    query: np.ndarray,
    *,
    fraction: float = 0.5,
    regularization: float = 1e-6,
) -> np.ndarray:
    """Trajectory vector for a query by elitist linear regression (Eq. 12-13).

    .. math::
        x^{[t]} = \\mu^{[t]} + \\Sigma^{[tp]} (\\Sigma^{[p]})^{-1} (x^{[p]} - \\mu^{[p]}),

    with ``mu`` and the biased covariance ``Sigma`` (+ ``Sigma_0 =
    regularization I``) of the elite points.

    Parameters
    ----------
    task_vectors : array, shape (P, N_t + Np)
        The current dataset (demonstrations and explored points).
    n_traj : int
        N_t, the number of trajectory-model dimensions (the first columns).
    query : array, shape (Np,)
        Desired task parameters ``x[p]``.
    fraction : float
        Fraction of the dataset used (the paper's N = P / 2).
    regularization : float
        Scale of ``Sigma_0``; must be > 0 (few points, many dimensions).

    Returns
    -------
    x_t : array, shape (N_t,)
    """
    task_vectors = _check_task_vectors(task_vectors, n_traj)
    query = np.asarray(query, dtype=float).reshape(-1)
    if query.size != task_vectors.shape[1] - n_traj or not np.all(np.isfinite(query)):
        raise ValueError(
            f"query must be {task_vectors.shape[1] - n_traj} finite task parameters, "
            f"got {query.size} values"
        )
    if not regularization > 0:
        raise ValueError("elite regularization (Sigma_0) must be > 0")
    elite = task_vectors[elite_indices(task_vectors[:, n_traj:], query, fraction)]
    mean = elite.mean(axis=0)
    centred = elite - mean
    # Only the blocks Sigma[tp] and Sigma[p] (+ Sigma_0) enter the conditional mean.
    params = centred[:, n_traj:]
    sigma_pp = params.T @ params / elite.shape[0] + regularization * np.eye(params.shape[1])
    sigma_tp = centred[:, :n_traj].T @ params / elite.shape[0]
    factor = cho_factor(sigma_pp, lower=True)
    return mean[:n_traj] + sigma_tp @ cho_solve(factor, query - mean[n_traj:])


@dataclass(frozen=True, eq=False)
class QuadraticFeatures:
    r"""The task parameters followed by the second-order monomials of their standardised values.

    .. math::
        \phi(x^{[p]}) = [x^{[p]},\ \bar s\, z_i z_j\ (i \le j)], \qquad
        z = (x^{[p]} - c) / s, \qquad \bar s = \tfrac{1}{N_p} \textstyle\sum_i s_i,

    ``Np + Np (Np + 1) / 2`` inputs (3 -> 9 for the WAM). A GMM over
    ``[x[t], phi(x[p])]`` conditioned on all of ``phi`` makes each
    component's regression quadratic in the task parameters instead of
    linear (Eq. 16): the map from a Cartesian target to a joint-space
    trajectory bends (inverse kinematics), and a linear piece per component
    leaves its curvature as reproduction error. ``c`` and ``s`` are the mean
    and standard deviation of the training task parameters. The regression of
    one Gaussian is the same for any ``c``, ``s`` (the monomials span the same
    functions), but EM's clustering is not: the monomials are scaled by the
    task parameters' mean spread ``s_bar`` so that they are in the task
    parameters' units and weigh in the mixture's density no more than the
    task parameters do. Monomials of unit variance instead take over the
    clustering: on the WAM the two components then each mix targets from
    both sides of the pillar and GMR ends 4.6 mm off, against 1.6 mm with
    ``s_bar`` (the datasets of 30 runs, measured during development; README,
    "A task model that bends"). Beyond the training data the prediction is a
    quadratic extrapolation.

    Parameters
    ----------
    centre, scale : array, shape (Np,)
        ``c`` and ``s`` (``s > 0``).
    """

    centre: np.ndarray
    scale: np.ndarray

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, dtype=float).reshape(-1)
        scale = np.asarray(self.scale, dtype=float).reshape(-1)
        if centre.shape != scale.shape or centre.size < 1:
            raise ValueError("feature centre and scale must be two arrays of shape (Np,)")
        if not (np.all(np.isfinite(centre)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise ValueError("feature centre must be finite and scale finite and > 0")
        object.__setattr__(self, "centre", _read_only(centre.copy()))
        object.__setattr__(self, "scale", _read_only(scale.copy()))

    @classmethod
    def fit(cls, task_params: np.ndarray) -> "QuadraticFeatures":
        """Centre and scale from training task parameters (P, Np); a constant one gets scale 1."""
        task_params = np.asarray(task_params, dtype=float)
        scale = task_params.std(axis=0)
        return cls(task_params.mean(axis=0), np.where(scale > 0, scale, 1.0))

    @property
    def n_params(self) -> int:
        """Np."""
        return self.centre.size

    @property
    def n_inputs(self) -> int:
        """Np + Np (Np + 1) / 2."""
        return self.n_params + self.n_params * (self.n_params + 1) // 2

    @property
    def weight(self) -> float:
        """``s_bar``, the factor of the monomials (the mean of ``scale``)."""
        return float(np.mean(self.scale))

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        """``phi`` of every row: (N, Np) -> (N, n_inputs)."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        z = (task_params - self.centre) / self.scale
        rows, cols = np.triu_indices(self.n_params)
        return np.hstack([task_params, self.weight * z[:, rows] * z[:, cols]])


SELECTION_CRITERIA = ("cv", "cv_regression", "bic")
"""Criteria of :func:`select_n_components`: cross-validated likelihood, cross-validated
GMR error of the trajectory vector given the task parameters, or BIC."""


@dataclass(frozen=True, eq=False)
class ComponentSelection:
    """How the number of task-model components K* was chosen from the data.

    Attributes
    ----------
    criterion : str
        ``"cv"``: mean held-out log-likelihood per task vector over
        ``n_folds`` folds (higher is better); ``"cv_regression"``: minus the
        mean held-out squared GMR error of the trajectory vector (higher is
        better); ``"bic"``: the Bayesian
        information criterion of a fit on all task vectors (lower is better).
    candidates : array of int, shape (C,)
        The K tried, ``1, ..., C``.
    scores : array, shape (C,)
        The criterion for each candidate (``-inf`` for the ``cv`` criteria, ``+inf`` for
        ``bic`` where a fit with that K degenerated).
    n_components : int
        The chosen K*: the best score, the smallest K on a tie.
    n_folds : int
        Folds of the cross-validation (0 for ``bic``).
    """

    criterion: str
    candidates: np.ndarray
    scores: np.ndarray
    n_components: int
    n_folds: int = 0


def n_gmm_parameters(n_components: int, n_features: int) -> int:
    """Free parameters of a full-covariance GMM: ``K (D + D (D + 1) / 2) + K - 1``."""
    per_component = n_features + n_features * (n_features + 1) // 2
    return n_components * per_component + n_components - 1


def cv_regression_score(
    task_vectors: np.ndarray,
    n_traj: int,
    n_components: int,
    folds: list[np.ndarray],
    rng: np.random.Generator,
    fit_options: dict[str, Any],
) -> float:
    """Minus the mean held-out squared GMR error of the trajectory part (``cv_regression``).

    For each fold a GMM of ``n_components`` is fitted on the other task vectors
    and predicts the fold's first ``n_traj`` columns from the rest; ``-inf``
    when a fit degenerates. The same score as :func:`select_n_components`'
    ``cv_regression`` for one K.
    """
    n_points, n_features = task_vectors.shape
    inputs = list(range(n_traj, n_features))
    total = 0.0
    for fold in folds:
        training = np.setdiff1d(np.arange(n_points), fold)
        mixture = _fit_or_none(task_vectors[training], n_components, rng, fit_options)
        if mixture is None:
            return -np.inf
        held_out = task_vectors[fold]
        predicted = mixture.predict(inputs, held_out[:, n_traj:])
        total += float(np.sum((predicted - held_out[:, :n_traj]) ** 2))
    return -total / n_points


def choose_input_features(
    task_vectors: np.ndarray,
    n_traj: int,
    n_components: int | str,
    *,
    rng: np.random.Generator,
    max_components: int = 4,
    n_folds: int = 5,
    fit_options: dict[str, Any] | None = None,
) -> tuple[str, dict[str, float], ComponentSelection | None]:
    """``input_features: auto``: linear or quadratic inputs, whichever predicts better.

    Both are scored by :func:`cv_regression_score` on the same folds (one
    permutation from ``rng``), in the same units (the held-out squared error of
    the trajectory vector), for ``n_components`` or, with ``"auto"``, the best
    K in ``1..max_components`` (capped by the smallest training fold). A tie goes
    to ``linear``. Quadratic inputs are scored only for a K whose smallest
    training fold holds more than ``K (n_inputs + 1)`` task vectors, i.e. an
    equal share gives every component more points than its regression has
    coefficients: below that a fold's fit is underdetermined, the covariance
    prior shrinks it like a ridge, and its held-out error says little about
    the fit on all data (on the WAM's 10 replays alone, 0 trials, the
    unguarded choice picked quadratic inputs and ended at 54 mm against
    linear's 7 mm). With more task vectors the bend they capture wins.

    Returns
    -------
    features : {"linear", "quadratic"}
    scores : dict
        The best score of each.
    selection : ComponentSelection or None
        With ``n_components="auto"``: the ``cv_regression`` scores of the chosen
        inputs for every K tried and the best K (so K* need not be chosen
        again); None for a fixed K.
    """
    task_vectors = _check_task_vectors(task_vectors, n_traj)
    options = dict(fit_options or {})
    n_points = task_vectors.shape[0]
    n_folds = min(int(n_folds), n_points)
    if n_folds < 2:
        raise ValueError(f"input_features auto needs 2 or more task vectors, got {n_points}")
    folds = np.array_split(rng.permutation(n_points), n_folds)
    smallest_training = n_points - max(len(fold) for fold in folds)
    if isinstance(n_components, str):
        candidates = list(range(1, min(int(max_components), smallest_training) + 1))
    else:
        candidates = [int(n_components)] if n_components <= smallest_training else []
    per_k: dict[str, tuple[list[int], np.ndarray]] = {}
    for name in ("linear", "quadratic"):
        data = task_vectors
        tried = candidates
        if name == "quadratic":
            features = QuadraticFeatures.fit(task_vectors[:, n_traj:])
            data = np.hstack([task_vectors[:, :n_traj], features(task_vectors[:, n_traj:])])
            tried = [k for k in candidates if smallest_training > k * (features.n_inputs + 1)]
        per_k[name] = (
            tried,
            np.array([cv_regression_score(data, n_traj, k, folds, rng, options) for k in tried]),
        )
    scores = {
        name: float(values.max()) if values.size else -np.inf for name, (_, values) in per_k.items()
    }
    chosen = "quadratic" if scores["quadratic"] > scores["linear"] else "linear"
    selection = None
    tried, values = per_k[chosen]
    if isinstance(n_components, str) and tried:
        selection = ComponentSelection(
            "cv_regression",
            np.asarray(tried),
            values,
            int(tried[int(np.argmax(values))]),
            n_folds=n_folds,
        )
    return chosen, scores, selection


def _fit_or_none(
    data: np.ndarray, n_components: int, rng: np.random.Generator, fit_options: dict[str, Any]
) -> GaussianMixture | None:
    """``fit_gmm(...).mixture``, or None when a K > 1 fit degenerates (ValueError)."""
    try:
        with warnings.catch_warnings():
            # A fold fit that stops at max_iter still scores its held-out points.
            warnings.simplefilter("ignore", ConvergenceWarning)
            return fit_gmm(data, n_components, rng=rng, **fit_options).mixture
    except ValueError:
        if n_components == 1:
            raise
        return None


def select_n_components(
    task_vectors: np.ndarray,
    max_components: int,
    *,
    rng: np.random.Generator,
    criterion: str = "cv",
    n_folds: int = 5,
    n_traj: int | None = None,
    reg_covar: float = 1e-6,
    n_init: int = 5,
    max_iter: int = 200,
    tol: float = 1e-8,
) -> ComponentSelection:
    r"""Choose the number of GMM components K* in ``1..max_components`` for task vectors.

    ``"cv"`` (this function's default, for any columns): the task vectors are split into
    ``n_folds`` folds by a random permutation from ``rng``; for every K a GMM
    is fitted on all folds but one and scored by the log-likelihood of the
    held-out fold,

    .. math::
        \mathrm{CV}(K) = \frac{1}{P} \sum_{f} \sum_{n \in f}
            \log p_{K, -f}(x_n),

    and the K of the largest CV(K) is chosen. ``"cv_regression"``: the same
    folds, but each held-out task vector is scored by what the task model is
    used for, the GMR prediction of its trajectory part (the first ``n_traj``
    columns) from its task parameters (the rest),

    .. math::
        \mathrm{CV_{reg}}(K) = -\frac{1}{P} \sum_{f} \sum_{n \in f}
            \lVert \hat{x}_{K,-f}[t](x_n[p]) - x_n[t] \rVert^2

    (in the units of the trajectory vector), the K of the largest (smallest
    error) chosen. ``"bic"``: a GMM fitted on all
    task vectors, :math:`\mathrm{BIC}(K) = -2 \sum_n \log p_K(x_n) + m_K \log P`
    with :math:`m_K` from :func:`n_gmm_parameters`, the smallest BIC wins.
    Ties go to the smaller K. Candidates are capped by the data: at most as
    many components as task vectors (per training fold for ``"cv"``).

    Parameters
    ----------
    task_vectors : array, shape (P, D)
        The dataset (any columns; the task model passes ``[x[t], x[p]]``).
    max_components : int
        Largest K tried, >= 1.
    rng : numpy.random.Generator
        Folds and EM initialisations; the same generator state gives the same
        choice.
    criterion : {"cv", "cv_regression", "bic"}
    n_folds : int
        Folds of ``"cv"`` and ``"cv_regression"`` (>= 2, at most P).
    n_traj : int, optional
        Columns of the trajectory part (needed by ``"cv_regression"``).
    reg_covar, n_init, max_iter, tol
        EM settings of every fit (see :func:`tpdrake.numerics.gmm.fit_gmm`).

    Returns
    -------
    ComponentSelection

    Notes
    -----
    Task datasets hold few points in many dimensions (reaching: 62 task
    vectors of 38-D; WAM: about 40 of 33-D), so one full-covariance
    component has more free parameters (779 at D = 38, 594 at D = 33) than
    there are points. BIC's penalty, ``m_1 log P`` = 3215 at D = 38, P = 62
    per added component, then swamps any likelihood gain: on the WAM's
    datasets (two clusters of motions, left and right of the obstacle) it
    chooses K* = 1, whose step-3 error is three times that of K* = 2. Where
    the penalty is small instead (low dimension), a component collapsed on a
    few points buys an unbounded likelihood and BIC over-fits. Held-out
    scores pay for either mistake on the points a fit has not seen. Of the
    two, ``"cv_regression"`` scores what the task model is for, and it is
    the default of :func:`fit_task_model` and of the scenarios'
    ``task_model.selection``: on 30 WAM runs (README, K* table) it ends
    0.8% above the best fixed K*, the held-out likelihood 11.6% above (40
    task vectors of 33-D do not tell the likelihoods of K* = 2 and 3 apart).
    """
    task_vectors = np.asarray(task_vectors, dtype=float)
    if task_vectors.ndim != 2 or not np.all(np.isfinite(task_vectors)):
        raise ValueError("task vectors must be a finite array of shape (P, D)")
    if criterion not in SELECTION_CRITERIA:
        raise ValueError(f"criterion is {criterion!r}; use one of {', '.join(SELECTION_CRITERIA)}")
    if int(max_components) != max_components or max_components < 1:
        raise ValueError(f"task_model.max_components is {max_components!r}; use an integer >= 1")
    n_points, n_features = task_vectors.shape
    if criterion == "cv_regression" and (n_traj is None or not 0 < n_traj < n_features):
        raise ValueError(
            f"criterion cv_regression needs 0 < n_traj < {n_features} (got {n_traj!r})"
        )
    fit_options = {"n_init": n_init, "max_iter": max_iter, "tol": tol, "reg_covar": reg_covar}
    if criterion == "bic":
        candidates = np.arange(1, min(int(max_components), n_points) + 1)
        scores = np.empty(candidates.size)
        for index, k in enumerate(candidates):
            mixture = _fit_or_none(task_vectors, int(k), rng, fit_options)
            if mixture is None:
                scores[index] = np.inf
                continue
            log_likelihood = float(mixture.log_pdf(task_vectors).sum())
            scores[index] = -2.0 * log_likelihood + n_gmm_parameters(int(k), n_features) * np.log(
                n_points
            )
        return ComponentSelection("bic", candidates, scores, int(candidates[np.argmin(scores)]))

    if int(n_folds) != n_folds or not 2 <= n_folds <= n_points:
        raise ValueError(
            f"{n_folds} cross-validation folds for {n_points} task vectors: use 2 to {n_points}"
        )
    folds = np.array_split(rng.permutation(n_points), int(n_folds))
    smallest_training = n_points - max(len(fold) for fold in folds)
    candidates = np.arange(1, min(int(max_components), smallest_training) + 1)
    scores = np.zeros(candidates.size)
    for index, k in enumerate(candidates):
        if criterion == "cv_regression":
            assert n_traj is not None
            scores[index] = cv_regression_score(
                task_vectors, n_traj, int(k), folds, rng, fit_options
            )
            continue
        for fold in folds:
            training = np.setdiff1d(np.arange(n_points), fold)
            mixture = _fit_or_none(task_vectors[training], int(k), rng, fit_options)
            if mixture is None:
                scores[index] = -np.inf
                break
            scores[index] += float(mixture.log_pdf(task_vectors[fold]).sum())
        scores[index] /= n_points
    return ComponentSelection(
        criterion, candidates, scores, int(candidates[np.argmax(scores)]), n_folds=int(n_folds)
    )


@dataclass(frozen=True, eq=False)
class TaskModel:
    """The task-parameterised model: a GMM over task vectors and GMR (Eq. 14-17).

    Parameters
    ----------
    scenario : str
        Name of the scenario it was learnt in; loading checks it.
    mixture : GaussianMixture
        GMM over ``[x[t], x[p]]``, dimension N_t + Np.
    n_traj : int
        N_t.
    trajectory_priors : array, shape (K,)
        Shared priors of the trajectory GMMs.
    reconstruction_covar : float
        ``sigma_rec`` for rebuilding trajectory covariances.
    motion_samples, motion_dt : int, float
        Sampling (M, dt [s]) of the demonstrations it was learnt from; a
        reproduction's motion lasts ``(M - 1) dt``.
    selection : ComponentSelection or None
        How K* was chosen (``n_components: auto``); None for a fixed K* and
        for a model read from a file (the file keeps the mixture, not the
        scores).
    features : QuadraticFeatures or None
        None (``input_features: linear``, the paper's): the mixture is over
        ``[x[t], x[p]]``. Given: over ``[x[t], features(x[p])]`` and GMR
        conditions on all of ``features(x[p])``.
    feature_scores : dict or None
        ``input_features: auto``: the cross-validated score of each input
        set (:func:`choose_input_features`); None otherwise and from a file.
    """

    scenario: str
    mixture: GaussianMixture
    n_traj: int
    trajectory_priors: np.ndarray
    reconstruction_covar: float
    motion_samples: int = 200
    motion_dt: float = 0.01
    selection: ComponentSelection | None = None
    features: QuadraticFeatures | None = None
    feature_scores: dict[str, float] | None = None

    def __post_init__(self) -> None:
        if not 0 < self.n_traj < self.mixture.n_features:
            raise ValueError(f"n_traj must be in (0, {self.mixture.n_features})")
        if (
            self.features is not None
            and self.n_traj + self.features.n_inputs != self.mixture.n_features
        ):
            raise ValueError(
                f"a mixture of {self.mixture.n_features} dimensions does not hold N_t = "
                f"{self.n_traj} plus {self.features.n_inputs} quadratic inputs"
            )
        n_components = np.asarray(self.trajectory_priors).size
        if self.n_traj % (2 * n_components) != 0:
            raise ValueError(
                f"N_t = {self.n_traj} is not 2 K D for K = {n_components} trajectory components"
            )

    @property
    def n_params(self) -> int:
        """Np."""
        if self.features is not None:
            return self.features.n_params
        return self.mixture.n_features - self.n_traj

    @property
    def input_features(self) -> str:
        """``"linear"`` or ``"quadratic"`` (see :data:`INPUT_FEATURES`)."""
        return "linear" if self.features is None else "quadratic"

    @property
    def n_dof(self) -> int:
        """Degrees of freedom of the trajectories."""
        return self.n_traj // (2 * np.asarray(self.trajectory_priors).size) - 1

    @property
    def param_dims(self) -> list[int]:
        """Indices of x[p] in the mixture's vectors."""
        return list(range(self.n_traj, self.n_traj + self.n_params))

    @property
    def input_dims(self) -> list[int]:
        """Indices GMR conditions on: x[p], then the quadratic inputs if any."""
        return list(range(self.n_traj, self.mixture.n_features))

    def inputs(self, task_params: np.ndarray) -> np.ndarray:
        """What GMR conditions on for task parameters (N, Np): themselves or their features."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        return task_params if self.features is None else self.features(task_params)

    def predict_vectors(self, task_params: np.ndarray) -> np.ndarray:
        """GMR ``x[p] -> x[t]`` (Eq. 16-17, normalised), shape (N, N_t) for (N, Np)."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        if task_params.shape[1] != self.n_params:
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got {task_params.shape[1]}"
            )
        return self.mixture.predict(self.input_dims, self.inputs(task_params))

    def predict(self, task_params: np.ndarray) -> TrajectoryModel:
        """The trajectory model for one query ``x[p]`` (Np,)."""
        vector = self.predict_vectors(np.asarray(task_params, dtype=float).reshape(1, -1))[0]
        return TrajectoryModel.from_vector(
            vector, self.trajectory_priors, self.reconstruction_covar
        )

    def predict_with_covariance(self, task_params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""GMR mean and covariance of the trajectory vector ``x[t]`` for one query ``x[p]``.

        The conditional :math:`p(x^{[t]} \mid x^{[p]})` is a mixture with
        weights :math:`h_i` (Eq. 17, normalised), means
        :math:`\hat\mu_i = \mu_i^{[t]} + \Sigma_i^{[tp]} (\Sigma_i^{[p]})^{-1}
        (x^{[p]} - \mu_i^{[p]})` and covariances (Schur complements)
        :math:`\hat\Sigma_i = \Sigma_i^{[t]} - \Sigma_i^{[tp]} (\Sigma_i^{[p]})^{-1}
        \Sigma_i^{[pt]}`; its moment-matched mean and covariance are

        .. math::
            \hat\mu = \sum_i h_i \hat\mu_i, \qquad
            \hat\Sigma = \sum_i h_i \left(\hat\Sigma_i
                + (\hat\mu_i - \hat\mu)(\hat\mu_i - \hat\mu)^T\right)

        (the same as :math:`\sum_i h_i (\hat\Sigma_i + \hat\mu_i \hat\mu_i^T) -
        \hat\mu \hat\mu^T`, without its cancellation).

        Parameters
        ----------
        task_params : array, shape (Np,)

        Returns
        -------
        mean : array, shape (N_t,)
            Equals ``predict_vectors(task_params[None])[0]``.
        covariance : array, shape (N_t, N_t)
            Symmetric positive semi-definite. Its floor is the task model's
            ``reg_covar``; the spread of the training data about the
            regression, not only the model's ignorance, sets the rest.
        """
        task_params = np.asarray(task_params, dtype=float)
        if task_params.shape != (self.n_params,):
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got shape {task_params.shape}"
            )
        conditional = self.mixture.condition(self.input_dims, self.inputs(task_params)[0])
        weights, means = conditional.priors, conditional.means
        mean = weights @ means
        deviations = means - mean
        covariance = np.einsum("k,kij->ij", weights, conditional.covariances) + np.einsum(
            "k,ki,kj->ij", weights, deviations, deviations
        )
        return mean, 0.5 * (covariance + covariance.T)

    def task_mahalanobis_distances(self, task_params: np.ndarray) -> np.ndarray:
        """Mahalanobis distance of a query to every component's task-parameter marginal.

        ``d_i = sqrt((x[p] - mu_i[p])^T (Sigma_i[p])^{-1} (x[p] - mu_i[p]))``,
        from the Cholesky factor of ``Sigma_i[p]`` (no inverse).

        Parameters
        ----------
        task_params : array, shape (Np,)

        Returns
        -------
        distances : array, shape (K*,)
        """
        task_params = np.asarray(task_params, dtype=float)
        if task_params.shape != (self.n_params,) or not np.all(np.isfinite(task_params)):
            raise ValueError(
                f"the model takes {self.n_params} finite task parameters, "
                f"got shape {task_params.shape}"
            )
        marginal = self.mixture.marginal(self.param_dims)
        distances = np.empty(marginal.n_components)
        for i in range(marginal.n_components):
            whitened = solve_triangular(
                marginal.cholesky[i], task_params - marginal.means[i], lower=True
            )
            distances[i] = float(np.linalg.norm(whitened))
        return distances

    def out_of_distribution_threshold(self, probability: float | None = None) -> float:
        """Mahalanobis distance beyond which a query is outside the training data.

        ``sqrt(chi2.ppf(probability, Np))``: a task-parameter vector drawn from
        one Gaussian of ``Np`` dimensions has a squared Mahalanobis distance
        that is chi-square with ``Np`` degrees of freedom, so it is beyond
        this distance with probability ``1 - probability``. ``probability``
        defaults to :data:`OUT_OF_DISTRIBUTION_PROBABILITY`.
        """
        probability = OUT_OF_DISTRIBUTION_PROBABILITY if probability is None else probability
        if not 0.0 < probability < 1.0:
            raise ValueError(f"probability must be in (0, 1), got {probability}")
        return float(np.sqrt(chi2.ppf(probability, self.n_params)))

    def out_of_distribution(
        self, task_params: np.ndarray, probability: float | None = None
    ) -> tuple[bool, float]:
        """Whether a query lies outside what the model was trained on.

        Outside means: beyond :meth:`out_of_distribution_threshold` (Mahalanobis)
        from *every* component's task-parameter marginal. There GMR is a
        linear extrapolation of the nearest components (paper II-E), and
        :meth:`predict_with_covariance` understates the uncertainty.

        Parameters
        ----------
        task_params : array, shape (Np,)
        probability : float, optional
            Quantile of the threshold (default :data:`OUT_OF_DISTRIBUTION_PROBABILITY`).

        Returns
        -------
        is_outside : bool
        distance : float
            The smallest Mahalanobis distance over the components
            (dimensionless; compare it with the threshold).
        """
        distance = float(self.task_mahalanobis_distances(task_params).min())
        return distance > self.out_of_distribution_threshold(probability), distance

    def out_of_distribution_warning(self, task_params: np.ndarray) -> str | None:
        """A one-line warning when :meth:`out_of_distribution` fires, else None.

        For ``tpdrake reproduce``: print it (to stderr) before reproducing.
        """
        outside, distance = self.out_of_distribution(task_params)
        if not outside:
            return None
        query = np.round(np.asarray(task_params, dtype=float), 4).tolist()
        return (
            f"warning: task parameters {query} lie outside what the model was trained on "
            f"(Mahalanobis distance {distance:.2f} to the nearest of its "
            f"{self.mixture.n_components} task-parameter components, beyond "
            f"{self.out_of_distribution_threshold():.2f}, the chi-square "
            f"{OUT_OF_DISTRIBUTION_PROBABILITY} quantile for {self.n_params} parameters): "
            f"the prediction is a {self.input_features} extrapolation"
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write the model as arrays only (atomically); load with :meth:`load`."""
        save_npz_atomic(
            path,
            format_version=np.array(MODEL_FORMAT_VERSION),
            scenario=np.array(self.scenario),
            n_traj=np.array(self.n_traj),
            n_params=np.array(self.n_params),
            n_dof=np.array(self.n_dof),
            priors=self.mixture.priors,
            means=self.mixture.means,
            covariances=self.mixture.covariances,
            trajectory_priors=np.asarray(self.trajectory_priors, dtype=float),
            reconstruction_covar=np.array(self.reconstruction_covar),
            motion_samples=np.array(self.motion_samples),
            motion_dt=np.array(self.motion_dt),
            input_features=np.array(self.input_features),
            feature_centre=np.zeros(0) if self.features is None else self.features.centre,
            feature_scale=np.zeros(0) if self.features is None else self.features.scale,
        )

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        *,
        scenario: str | None = None,
        n_dof: int | None = None,
        n_params: int | None = None,
    ) -> "TaskModel":
        """Read a model file (``allow_pickle=False``) and check it fits.

        Raises
        ------
        ModelFileError
            Missing file or arrays, another format version, another scenario,
            or dimensions that do not fit.
        """
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(f"{path}: no such model file")
        try:
            arrays = read_npz(path)
        except ValueError as error:
            raise ModelFileError(f"{path}: {error}") from None
        required = (
            "format_version", "scenario", "n_traj", "n_params", "n_dof", "priors", "means",
            "covariances", "trajectory_priors", "reconstruction_covar", "motion_samples",
            "motion_dt",
        )  # fmt: skip
        missing = [name for name in required if name not in arrays]
        if missing:
            raise ModelFileError(
                f"{path}: not a tpdrake model (missing {', '.join(missing)}); "
                "write one with `tpdrake learn`"
            )
        _check_model_arrays(path, arrays)
        version = int(arrays["format_version"])
        if version not in (1, MODEL_FORMAT_VERSION):
            raise ModelFileError(
                f"{path}: model format version {version}, this tpdrake reads "
                f"{MODEL_FORMAT_VERSION}; learn the model again"
            )
        stored_scenario = str(arrays["scenario"])
        if scenario is not None and stored_scenario != scenario:
            raise ModelFileError(
                f"{path}: model was learnt in scenario {stored_scenario!r}, not {scenario!r}; "
                f"use it with scenario {stored_scenario!r} or learn one for {scenario!r}"
            )
        for name, expected in (("n_dof", n_dof), ("n_params", n_params)):
            if expected is not None and int(arrays[name]) != expected:
                raise ModelFileError(
                    f"{path}: model has {name} = {int(arrays[name])} but the scenario needs "
                    f"{expected}; learn the model again for this scenario"
                )
        features = _read_features(path, arrays, version)
        try:
            mixture = GaussianMixture(arrays["priors"], arrays["means"], arrays["covariances"])
            model = cls(
                scenario=stored_scenario,
                mixture=mixture,
                n_traj=int(arrays["n_traj"]),
                trajectory_priors=arrays["trajectory_priors"],
                reconstruction_covar=float(arrays["reconstruction_covar"]),
                motion_samples=int(arrays["motion_samples"]),
                motion_dt=float(arrays["motion_dt"]),
                features=features,
            )
        except ValueError as error:
            raise ModelFileError(f"{path}: inconsistent model arrays ({error})") from None
        if model.n_params != int(arrays["n_params"]) or model.n_dof != int(arrays["n_dof"]):
            raise ModelFileError(f"{path}: stored dimensions do not match the arrays")
        return model


def _read_features(
    path: Path, arrays: dict[str, np.ndarray], version: int
) -> QuadraticFeatures | None:
    """The input features of a model file (version 1 files: linear)."""
    if version == 1:
        return None
    missing = [
        name for name in ("input_features", "feature_centre", "feature_scale") if name not in arrays
    ]
    if missing:
        raise ModelFileError(
            f"{path}: not a tpdrake model (missing {', '.join(missing)}); "
            "write one with `tpdrake learn`"
        )
    kind = arrays["input_features"]
    if kind.shape != () or kind.dtype.kind != "U" or str(kind) not in ("linear", "quadratic"):
        raise ModelFileError(
            f"{path}: input_features is not linear or quadratic; the file is "
            "damaged or not a tpdrake model: learn it again with `tpdrake learn`"
        )
    if str(kind) == "linear":
        return None
    try:
        return QuadraticFeatures(arrays["feature_centre"], arrays["feature_scale"])
    except (ValueError, TypeError) as error:
        raise ModelFileError(f"{path}: damaged quadratic features ({error})") from None


def _check_model_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Raise a ModelFileError unless the model file's arrays have the written kinds and values.

    Scalars: ``format_version``, ``n_traj``, ``n_params``, ``n_dof``,
    ``motion_samples`` integers; ``reconstruction_covar``, ``motion_dt`` positive
    finite numbers; ``scenario`` a string. Arrays: real numbers (their shapes
    are checked by :class:`GaussianMixture` and :class:`TaskModel`);
    ``trajectory_priors`` (K,) finite and non-negative.
    """

    def fail(what: str) -> ModelFileError:
        return ModelFileError(
            f"{path}: {what}; the file is damaged or not a tpdrake model: learn it again "
            "with `tpdrake learn`"
        )

    for name in ("format_version", "n_traj", "n_params", "n_dof", "motion_samples"):
        if arrays[name].shape != () or arrays[name].dtype.kind not in "iu":
            raise fail(f"{name} is not one integer")
    for name in ("reconstruction_covar", "motion_dt"):
        value = arrays[name]
        if value.shape != () or value.dtype.kind not in "iuf" or not float(value) > 0:
            raise fail(f"{name} is not one positive number")
        if not np.isfinite(value):
            raise fail(f"{name} is not finite")
    if arrays["scenario"].shape != () or arrays["scenario"].dtype.kind != "U":
        raise fail("scenario is not one name")
    for name in ("priors", "means", "covariances", "trajectory_priors"):
        if arrays[name].dtype.kind not in "iuf":
            raise fail(f"{name} holds values of type {arrays[name].dtype}, not real numbers")
    priors = arrays["trajectory_priors"]
    if priors.ndim != 1 or priors.size < 1:
        raise fail(f"trajectory_priors has shape {priors.shape}, not (K,)")
    if not (np.all(np.isfinite(priors)) and np.all(priors >= 0)):
        raise fail("trajectory_priors are not finite and non-negative")
    if int(arrays["motion_samples"]) < 3:
        raise fail("motion_samples is below 3")


def fit_task_model(
    task_vectors: np.ndarray,
    n_traj: int,
    trajectory_priors: np.ndarray,
    *,
    scenario: str,
    n_components: int | str,
    rng: np.random.Generator,
    max_components: int = 4,
    selection: str = "cv_regression",
    selection_folds: int = 5,
    reconstruction_covar: float = 1e-4,
    reg_covar: float = 1e-6,
    n_init: int = 5,
    max_iter: int = 200,
    tol: float = 1e-8,
    motion_samples: int = 200,
    motion_dt: float = 0.01,
    input_features: str = "linear",
) -> TaskModel:
    """Fit the GMM of Eq. 14 over all task vectors (P, N_t + Np) by EM.

    Parameters
    ----------
    n_components : int or "auto"
        K*; ``"auto"`` chooses it between 1 and ``max_components`` with
        :func:`select_n_components` (``criterion=selection``, ``n_folds =
        selection_folds``), then fits the chosen K* on all task vectors. The
        model's ``selection`` keeps the scores; K* is
        ``model.mixture.n_components``.
    rng : numpy.random.Generator
        Folds and EM initialisations (selection first, then the final fit).

    input_features : {"linear", "quadratic", "auto"}
        ``"quadratic"``: the GMM is fitted over ``[x[t], phi(x[p])]`` with
        :class:`QuadraticFeatures` fitted on the task vectors' parameters
        (and K* chosen on the same columns). ``"auto"``: the better of the two
        by :func:`choose_input_features` (needs ``selection="cv_regression"``
        when K* is ``"auto"`` too); its scores go to ``model.feature_scores``.

    ``motion_samples`` and ``motion_dt`` record the demonstrations' sampling.
    """
    task_vectors = _check_task_vectors(task_vectors, n_traj)
    if input_features not in INPUT_FEATURES:
        raise ValueError(
            f"task_model.input_features is {input_features!r}; use one of "
            f"{', '.join(INPUT_FEATURES)}"
        )
    fit_options: dict[str, Any] = {
        "n_init": n_init,
        "max_iter": max_iter,
        "tol": tol,
        "reg_covar": reg_covar,
    }
    feature_scores = None
    chosen: ComponentSelection | None = None
    if input_features == "auto":
        if n_components == "auto" and selection != "cv_regression":
            raise ValueError(
                "task_model.input_features auto compares held-out regression errors; "
                "with n_components auto use task_model.selection cv_regression"
            )
        input_features, feature_scores, chosen = choose_input_features(
            task_vectors,
            n_traj,
            n_components,
            rng=rng,
            max_components=max_components,
            n_folds=selection_folds,
            fit_options=fit_options,
        )
    features = None
    if input_features == "quadratic":
        features = QuadraticFeatures.fit(task_vectors[:, n_traj:])
        task_vectors = np.hstack([task_vectors[:, :n_traj], features(task_vectors[:, n_traj:])])
    if chosen is not None:  # input_features auto has chosen K* with the inputs
        n_components = chosen.n_components
    elif isinstance(n_components, str):
        if n_components != "auto":
            raise ValueError(
                f"task_model.n_components is {n_components!r}; use an integer >= 1 or auto"
            )
        chosen = select_n_components(
            task_vectors,
            max_components,
            rng=rng,
            criterion=selection,
            n_folds=min(selection_folds, task_vectors.shape[0]),
            n_traj=n_traj,
            **fit_options,
        )
        n_components = chosen.n_components
    if n_components > task_vectors.shape[0]:
        raise ValueError(
            f"{n_components} task-model components for {task_vectors.shape[0]} task vectors: "
            "decrease task_model.n_components or run more exploration trials"
        )
    fit = fit_gmm(task_vectors, n_components, rng=rng, **fit_options)
    return TaskModel(
        scenario=scenario,
        mixture=fit.mixture,
        n_traj=n_traj,
        trajectory_priors=np.asarray(trajectory_priors, dtype=float),
        reconstruction_covar=reconstruction_covar,
        motion_samples=motion_samples,
        motion_dt=motion_dt,
        selection=chosen,
        features=features,
        feature_scores=feature_scores,
    )
