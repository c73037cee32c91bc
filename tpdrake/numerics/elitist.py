r"""The elitist regression (paper Eq. 12-13): elite selection, its Gaussian, prediction and spread.

For a query ``x[p]``, the elite are the ``N = max(2, floor(fraction P))``
dataset points nearest in task space (:func:`elite_indices`, the one elite
selection); one Gaussian over them (:func:`elite_gaussian`: their mean and
biased covariance, plus ``Sigma_0 = regularization I`` on the task block) is
conditioned on the query with :meth:`tpdrake.numerics.gaussian.Gaussian.condition`:
its mean is the prediction (:func:`elitist_regression`), its covariance the
residual spread the ``uncertainty`` exploration strategy scores
(:func:`elitist_predictive_traces`).
"""

from __future__ import annotations

import numpy as np

from tpdrake.numerics.features import check_task_vectors
from tpdrake.numerics.gaussian import Gaussian

__all__ = [
    "elite_count",
    "elite_gaussian",
    "elite_indices",
    "elitist_predictive_traces",
    "elitist_regression",
]


def elite_count(n_points: int, fraction: float) -> int:
    """Elite size ``N = max(2, floor(fraction P))``, at most ``P`` (Eq. 12: N = P/2)."""
    return min(n_points, max(2, int(fraction * n_points)))


def elite_indices(task_params: np.ndarray, queries: np.ndarray, fraction: float) -> np.ndarray:
    """Indices of the ``N = max(2, floor(fraction P))`` points nearest each query.

    Distances are Euclidean in task-parameter space, as sums of squared
    differences (no expansion, whose round-off can reorder near-ties); ties
    break by index (stable sort), so the selection is deterministic.

    Parameters
    ----------
    task_params : array, shape (P, Np)
    queries : array, shape (Np,) or (C, Np)
    fraction : float

    Returns
    -------
    indices : array of int, shape (N,) or (C, N)
        Nearest first.
    """
    queries = np.asarray(queries, dtype=float)
    count = elite_count(task_params.shape[0], fraction)
    if queries.ndim == 1:
        distances = np.sum((task_params - queries[None, :]) ** 2, axis=1)
    else:
        distances = np.sum((task_params[None, :, :] - queries[:, None, :]) ** 2, axis=2)
    return np.argsort(distances, axis=-1, kind="stable")[..., :count]


def elite_gaussian(
    task_vectors: np.ndarray, n_traj: int, indices: np.ndarray, regularization: float
) -> Gaussian:
    r"""The Gaussian of elite task vectors (Eq. 13): mean, biased covariance, ``Sigma_0``.

    .. math::
        \mu = \frac{1}{N} \sum_{n \in E} x_n, \qquad
        \Sigma = \frac{1}{N} \sum_{n \in E} (x_n - \mu)(x_n - \mu)^\top
            + \begin{bmatrix} 0 & 0 \\ 0 & \Sigma_0 \end{bmatrix},

    ``Sigma_0 = regularization I`` on the task-parameter block only: the
    conditional on ``x[p]`` needs that block invertible, and the trajectory
    block of ``N`` points in ``N_t`` dimensions stays singular.

    Parameters
    ----------
    task_vectors : array, shape (P, N_t + Np)
    n_traj : int
        N_t.
    indices : array of int, shape (N,) or (C, N)
        Elite of one query, or of each of ``C`` queries (:func:`elite_indices`).
    regularization : float
        Scale of ``Sigma_0``, > 0.

    Returns
    -------
    Gaussian
        Over ``[x[t], x[p]]``; batch shape () or (C,).
    """
    elite = task_vectors[indices]  # (..., N, D)
    count = elite.shape[-2]
    mean = elite.mean(axis=-2)
    centred = elite - mean[..., None, :]
    traj, params = centred[..., :n_traj], centred[..., n_traj:]
    n_params = params.shape[-1]
    sigma_pp = np.swapaxes(params, -1, -2) @ params / count + regularization * np.eye(n_params)
    sigma_tp = np.swapaxes(traj, -1, -2) @ params / count
    covariance = np.empty(mean.shape + mean.shape[-1:])
    covariance[..., :n_traj, :n_traj] = np.swapaxes(traj, -1, -2) @ traj / count
    covariance[..., :n_traj, n_traj:] = sigma_tp
    covariance[..., n_traj:, :n_traj] = np.swapaxes(sigma_tp, -1, -2)
    covariance[..., n_traj:, n_traj:] = sigma_pp
    return Gaussian(mean, covariance, name="elite covariance")


def elitist_regression(
    task_vectors: np.ndarray,
    n_traj: int,
    query: np.ndarray,
    *,
    fraction: float = 0.5,
    regularization: float = 1e-6,
) -> np.ndarray:
    r"""Trajectory vector for a query by elitist linear regression (Eq. 12-13).

    .. math::
        x^{[t]} = \mu^{[t]} + \Sigma^{[tp]} (\Sigma^{[p]})^{-1} (x^{[p]} - \mu^{[p]}),

    the conditional mean of :func:`elite_gaussian` over the elite of the query.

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
    task_vectors = check_task_vectors(task_vectors, n_traj)
    query = np.asarray(query, dtype=float).reshape(-1)
    if query.size != task_vectors.shape[1] - n_traj or not np.all(np.isfinite(query)):
        raise ValueError(
            f"query must be {task_vectors.shape[1] - n_traj} finite task parameters, "
            f"got {query.size} values"
        )
    if not regularization > 0:
        raise ValueError("elite regularization (Sigma_0) must be > 0")
    indices = elite_indices(task_vectors[:, n_traj:], query, fraction)
    gaussian = elite_gaussian(task_vectors, n_traj, indices, regularization)
    return gaussian.condition(range(n_traj, task_vectors.shape[1]), query).mean


def elitist_predictive_traces(
    task_vectors: np.ndarray,
    n_traj: int,
    queries: np.ndarray,
    *,
    fraction: float = 0.5,
    regularization: float = 1e-6,
) -> np.ndarray:
    r"""Trace of the elitist regression's predictive covariance of ``x[t]`` at each query.

    For each query, :func:`elite_gaussian` over its elite, conditioned on the
    query, gives the conditional covariance
    :math:`\Sigma^{[t|p]} = \Sigma^{[t]} - \Sigma^{[tp]} (\Sigma^{[p]})^{-1} \Sigma^{[pt]}`,
    the residual spread of the linear fit. The prediction at the query adds
    the uncertainty of the fitted line (ordinary least squares with an
    intercept):

    .. math::
        \operatorname{tr} \Sigma^{[t|p]} \left(1 + \frac{1 + d^2}{N}\right),
        \qquad d^2 = (x^{[p]} - \mu^{[p]})^\top (\Sigma^{[p]})^{-1} (x^{[p]} - \mu^{[p]}),

    large where the neighbourhood is curved or noisy, and where the query
    lies far from its elite (sparse data). One batch of Gaussians, one per
    query; Cholesky factors, no inverse.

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
    indices = elite_indices(task_vectors[:, n_traj:], queries, fraction)  # (C, N)
    gaussians = elite_gaussian(task_vectors, n_traj, indices, regularization)
    param_dims = range(n_traj, task_vectors.shape[1])
    conditional = gaussians.condition(param_dims, queries[:, None, :])
    spread = np.maximum(np.trace(conditional.covariance, axis1=-2, axis2=-1), 0.0)
    distances = gaussians.marginal(param_dims).squared_mahalanobis(queries[:, None, :])[:, 0]
    return spread * (1.0 + (1.0 + distances) / indices.shape[-1])
