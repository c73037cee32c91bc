"""Model selection of the task model: the number of components K* and linear or quadratic inputs.

K* is chosen by cross-validated held-out likelihood, cross-validated GMR
error of the trajectory vector, or BIC (:func:`select_n_components`,
:data:`SELECTION_CRITERIA`); ``input_features: auto`` compares linear and
quadratic inputs on the same folds (:func:`choose_input_features`). The
query GMM over the demonstrated task parameters is sized by BIC among the
counts its data can carry (:func:`select_query_components`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from tpdrake.numerics.features import QuadraticFeatures, check_task_vectors
from tpdrake.numerics.gmm import ConvergenceWarning, GaussianMixture, fit_gmm

__all__ = [
    "SELECTION_CRITERIA",
    "ComponentSelection",
    "choose_input_features",
    "cv_regression_score",
    "n_gmm_parameters",
    "query_components_cap",
    "select_n_components",
    "select_query_components",
]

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
    the fit on all data (with few task vectors an unguarded choice can pick
    quadratic inputs whose fit on all data is far worse than linear's). With
    more task vectors the bend they capture wins.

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
    task_vectors = check_task_vectors(task_vectors, n_traj)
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
    Task datasets hold few points in many dimensions (tens of task vectors of
    30-40 dimensions), so one full-covariance component has more free
    parameters (``D + D (D + 1) / 2``, hundreds) than there are points. BIC's
    penalty, ``m_1 log P`` per added component, then swamps any likelihood
    gain: on the WAM's datasets (two clusters of motions, left and right of
    the obstacle) it chooses K* = 1, which averages the two. Where the
    penalty is small instead (low dimension), a component collapsed on a few
    points buys an unbounded likelihood and BIC over-fits. Held-out scores
    pay for either mistake on the points a fit has not seen. Of the two,
    ``"cv_regression"`` scores what the task model is for, and it is the
    default of :func:`tpdrake.numerics.task_model.fit_task_model` and of the
    scenarios' ``task_model.selection``: few task vectors in many dimensions
    tell the held-out likelihoods of neighbouring K apart less well than
    their regression errors (the study is in the docs).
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


def query_components_cap(n_points: int, n_features: int) -> int:
    """Most components a full-covariance GMM over ``n_points`` points in ``n_features``
    dimensions can carry: ``max(1, n_points // (n_features + 1))``.

    A component's covariance is non-singular only on ``n_features + 1`` points
    in general position; with fewer, EM can shrink it onto them and the
    likelihood grows without bound (held only by ``reg_covar``), which BIC's
    penalty does not outweigh in few dimensions.
    """
    return max(1, int(n_points) // (int(n_features) + 1))


def select_query_components(
    task_params: np.ndarray,
    max_components: int,
    *,
    rng: np.random.Generator,
    reg_covar: float = 1e-6,
    n_init: int = 5,
    max_iter: int = 200,
    tol: float = 1e-10,
) -> ComponentSelection:
    """``exploration.query_components: auto``: BIC over ``1..min(max_components, cap)``.

    The query GMM models few points (one per demonstration) in few dimensions
    (the task parameters), where BIC's penalty is small and a component
    collapsed on a few points buys an unbounded likelihood; the candidates are
    therefore capped by :func:`query_components_cap` so that every component
    can hold a share of points its covariance needs. Ties go to the smaller
    count (see :func:`select_n_components`, ``criterion="bic"``).

    Parameters
    ----------
    task_params : array, shape (P, Np)
        The demonstrated task parameters.
    max_components : int
        Largest count tried, >= 1.
    rng : numpy.random.Generator
        EM initialisations; the same generator state gives the same choice.
    reg_covar, n_init, max_iter, tol
        EM settings of every fit (see :func:`tpdrake.numerics.gmm.fit_gmm`).

    Returns
    -------
    ComponentSelection
        ``criterion="bic"``, the candidates tried and their BIC.
    """
    task_params = np.asarray(task_params, dtype=float)
    if task_params.ndim != 2 or task_params.shape[0] < 1:
        raise ValueError("task parameters must be an array of shape (P, Np) with P >= 1")
    if int(max_components) != max_components or max_components < 1:
        raise ValueError(
            f"exploration.max_query_components is {max_components!r}; use an integer >= 1"
        )
    cap = query_components_cap(*task_params.shape)
    return select_n_components(
        task_params,
        min(int(max_components), cap),
        rng=rng,
        criterion="bic",
        reg_covar=reg_covar,
        n_init=n_init,
        max_iter=max_iter,
        tol=tol,
    )
