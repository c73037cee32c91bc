"""Initial parameters of the EM: k-means++ with Lloyd iterations, time bins, hard assignments.

:func:`kmeans_labels` seeds :func:`tpdrake.numerics.gmm.fit_gmm` (its restarts
draw from the caller's generator); :func:`time_based_initialisation` seeds the
tensor GMM of the demonstrations, whose time dimension orders the components.
Both end in one M-step on one-hot responsibilities, so that the initial
covariances are regularised as in the EM that follows.
"""

from __future__ import annotations

import numpy as np

from tpdrake.numerics.em import m_step
from tpdrake.numerics.linalg import squared_distances

__all__ = ["hard_responsibilities", "kmeans_labels", "time_based_initialisation"]

# Lloyd iterations after the k-means++ seeding of fit_gmm (stops earlier when
# the assignment no longer changes).
_LLOYD_ITERATIONS = 10


def hard_responsibilities(labels: np.ndarray, n_components: int) -> np.ndarray:
    """One-hot responsibilities, shape (K, N), from labels, shape (N,)."""
    responsibilities = np.zeros((n_components, labels.size))
    responsibilities[labels, np.arange(labels.size)] = 1.0
    return responsibilities


def kmeans_labels(X: np.ndarray, n_components: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding followed by Lloyd iterations; returns labels, shape (N,).

    The first centre is a uniformly drawn datapoint, each next one is drawn with
    probability proportional to the squared distance to the nearest chosen
    centre (uniformly if all distances are zero). Then up to
    ``_LLOYD_ITERATIONS`` Lloyd iterations (an empty cluster keeps its centre).

    Parameters
    ----------
    X : array, shape (N, D)
    n_components : int
    rng : numpy.random.Generator

    Returns
    -------
    labels : array of int, shape (N,)
        Index of the nearest final centre of every datapoint.
    """
    n_samples = X.shape[0]
    centres = np.empty((n_components, X.shape[1]))
    centres[0] = X[rng.integers(n_samples)]
    closest = squared_distances(X, centres[:1])[:, 0]
    for index in range(1, n_components):
        total = closest.sum()
        if total > 0:
            chosen = int(rng.choice(n_samples, p=closest / total))
        else:
            chosen = int(rng.integers(n_samples))
        centres[index] = X[chosen]
        closest = np.minimum(closest, squared_distances(X, centres[index : index + 1])[:, 0])
    labels = np.argmin(squared_distances(X, centres), axis=1)
    for _ in range(_LLOYD_ITERATIONS):
        counts = np.bincount(labels, minlength=n_components)
        sums = np.zeros_like(centres)
        np.add.at(sums, labels, X)
        nonempty = counts > 0
        centres[nonempty] = sums[nonempty] / counts[nonempty, None]
        new_labels = np.argmin(squared_distances(X, centres), axis=1)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
    return labels


def time_based_initialisation(
    data: np.ndarray, n_components: int, reg_covar: float, covariance_prior: str = "map"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial tensor-GMM parameters from K equal consecutive bins of sample indices.

    Bin ``i`` holds the samples ``n`` with ``floor(n K / M) = i``. Means and
    (biased) covariances of every bin in every demonstration, regularised as
    in the M-step (``"map"``: ``reg_covar M / (K M_i)`` on the diagonal of a
    bin of ``M_i`` samples; ``"additive"``: ``reg_covar``); equal priors.

    Parameters
    ----------
    data : array, shape (P, M, D)
    n_components : int
    reg_covar : float
    covariance_prior : {"map", "additive"}

    Returns
    -------
    priors : array, shape (K,)
    means : array, shape (P, K, D)
    covariances : array, shape (P, K, D, D)
    """
    n_samples = data.shape[1]
    labels = (np.arange(n_samples) * n_components) // n_samples
    data_t = np.ascontiguousarray(np.swapaxes(data, -1, -2))
    responsibilities = hard_responsibilities(labels, n_components)
    _, means, covariances, _ = m_step(
        data_t, responsibilities, reg_covar, covariance_prior=covariance_prior
    )
    return np.full(n_components, 1.0 / n_components), means, covariances
