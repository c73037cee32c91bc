"""Linear algebra and input checks of every Gaussian computation: Cholesky factors, distances.

The lowest numerics module: small pure functions on arrays, in the style of
``sklearn.mixture`` (``_compute_precision_cholesky``, ...). A covariance is
never inverted: densities, distances and regressions use its Cholesky factor
``L`` (``Sigma = L L^T``) and the inverse of that triangular factor.

Conventions
-----------
Precision Cholesky factors follow scikit-learn: ``U = L^{-T}`` (upper
triangular), so that ``Sigma^{-1} = U U^T`` and the squared Mahalanobis
distance of ``x`` is ``||U^T (x - mu)||^2``; ``U^T = L^{-1}`` is the
*whitening* matrix.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "LOG_2PI",
    "check_data_matrix",
    "check_generator",
    "check_points",
    "cholesky_or_raise",
    "compute_cholesky",
    "compute_precision_cholesky",
    "log_det_cholesky",
    "log_priors",
    "logsumexp",
    "read_only",
    "squared_distances",
    "squared_mahalanobis",
]

LOG_2PI = float(np.log(2.0 * np.pi))
"""``log(2 pi)``, the constant of every Gaussian log-density."""


def check_generator(rng: Any, name: str) -> np.random.Generator:
    """``rng`` itself if it is a ``numpy.random.Generator``, else a TypeError.

    Randomness always comes from the caller's generator (no seed 0 behind
    ``None``, no fresh entropy either, and no int seeds: one generator per run,
    passed down, keeps every draw reproducible from the run's seed and
    independent of the other draws; an int re-seeded in several calls repeats
    the same draws).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"{name} needs rng, a numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {rng!r}"
        )
    return rng


def read_only(array: np.ndarray) -> np.ndarray:
    """``array`` itself, made read-only (for the arrays of frozen numerical types)."""
    array.flags.writeable = False
    return array


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """Log of the sum of exponentials along ``axis``, robust to ``-inf`` entries.

    Parameters
    ----------
    a : array, shape (..., n, ...)
        Log values.
    axis : int
        Axis to reduce.

    Returns
    -------
    out : array, shape a.shape without ``axis``
    """
    a_max = np.max(a, axis=axis, keepdims=True)
    a_max = np.where(np.isfinite(a_max), a_max, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - a_max), axis=axis, keepdims=True)) + a_max
    return np.squeeze(out, axis=axis)


def log_priors(priors: np.ndarray) -> np.ndarray:
    """``log(priors)`` with ``log(0) = -inf`` and no warning.

    Parameters
    ----------
    priors : array, shape (K,)

    Returns
    -------
    log_priors : array, shape (K,)
    """
    with np.errstate(divide="ignore"):
        return np.log(priors)


def check_data_matrix(X: Any, name: str = "X") -> np.ndarray:
    """Validate a 2-D finite data matrix and return it as a float array, shape (N, D)."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array of shape (N, D), got shape {X.shape}")
    if X.shape[0] < 1 or X.shape[1] < 1:
        raise ValueError(f"{name} must have at least one row and one column, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} contains NaN or inf values")
    return X


def check_points(X: Any, n_columns: int, name: str = "X") -> np.ndarray:
    """Validate finite query points, shape (N, n_columns), and return them as floats."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != n_columns:
        raise ValueError(f"{name} must have shape (N, {n_columns}), got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} contains NaN or inf values")
    return X


def compute_cholesky(covariances: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a batch of covariances.

    Parameters
    ----------
    covariances : array, shape (..., D, D)
        Symmetric matrices (only the lower triangle is read).

    Returns
    -------
    cholesky : array, shape (..., D, D)
        Lower-triangular ``L`` with ``L L^T = covariances``.

    Raises
    ------
    numpy.linalg.LinAlgError
        If a matrix is not positive-definite (callers turn this into advice).
    """
    return np.linalg.cholesky(covariances)


def cholesky_or_raise(covariances: np.ndarray, name: str) -> np.ndarray:
    """Cholesky factors of valid covariances, or a ValueError naming the bad one.

    Parameters
    ----------
    covariances : array, shape (..., D, D)
    name : str
        How to call the matrices in the message.

    Returns
    -------
    cholesky : array, shape (..., D, D)
    """
    try:
        return compute_cholesky(covariances)
    except np.linalg.LinAlgError:
        batch_shape = covariances.shape[:-2]
        for index in np.ndindex(*batch_shape):
            try:
                np.linalg.cholesky(covariances[index])
            except np.linalg.LinAlgError:
                where = "" if not batch_shape else "[" + ", ".join(map(str, index)) + "]"
                raise ValueError(
                    f"{name}{where} is not symmetric positive-definite (its Cholesky "
                    "factorisation failed)"
                ) from None
        raise  # pragma: no cover - the batch failed, so one matrix does


def compute_precision_cholesky(cholesky: np.ndarray) -> np.ndarray:
    """Precision Cholesky factors ``U = L^{-T}`` from covariance Cholesky factors.

    Inverts the triangular factors (one batched LAPACK call through
    ``numpy.linalg.inv``; as accurate as a triangular solve, ``dtrtri``, to
    round-off, and faster than a Python loop of those over many small
    factors). The covariance itself is never inverted.

    Parameters
    ----------
    cholesky : array, shape (..., D, D)
        Lower-triangular Cholesky factors ``L`` of the covariances.

    Returns
    -------
    precisions_cholesky : array, shape (..., D, D)
        Upper-triangular ``U`` with ``U U^T = Sigma^{-1}``.
    """
    return np.linalg.inv(cholesky).swapaxes(-1, -2)


def log_det_cholesky(cholesky: np.ndarray) -> np.ndarray:
    """Log-determinants of covariances from their Cholesky factors.

    Parameters
    ----------
    cholesky : array, shape (..., D, D)

    Returns
    -------
    log_det : array, shape (...)
        ``log det Sigma = 2 sum_d log L_dd``.
    """
    diagonal = cholesky.diagonal(axis1=-2, axis2=-1)
    return 2.0 * np.log(diagonal).sum(axis=-1)


def squared_distances(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between two point sets, never negative.

    ``|x|^2 + |y|^2 - 2 x.y`` with one BLAS call for the cross terms (no
    (N, C, D) array of differences); clipped at 0 against the round-off of the
    expansion. The elite selection, which must order near-ties exactly, uses
    the differences instead (:func:`tpdrake.numerics.elitist.elite_indices`).

    Parameters
    ----------
    X : array, shape (N, D)
    Y : array, shape (C, D)

    Returns
    -------
    distances : array, shape (N, C)
        ``|X_n - Y_c|^2`` at ``[n, c]``.
    """
    squared = np.sum(X * X, axis=1)[:, None] + np.sum(Y * Y, axis=1)[None, :] - 2.0 * (X @ Y.T)
    return np.maximum(squared, 0.0)


def squared_mahalanobis(
    whitening: np.ndarray, residuals: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """Squared Mahalanobis distances to components, summed over frames.

    With the whitening matrices ``L^{-1} = U^T`` (see the module's
    conventions), the squared distance of a residual ``r = x - mu`` is
    ``||L^{-1} r||^2``; the sum over the ``P`` frames of a tensor GMM (one
    per demonstration) is taken inside the same contraction, ``P = 1`` for
    an ordinary mixture.

    Parameters
    ----------
    whitening : array, shape (P, K, D, D)
        ``L^{-1}`` of every frame's component (lower triangular).
    residuals : array, shape (P, K, D, N)
        ``x_n - mu`` per frame and component, features first (so that the
        ``N`` points are contiguous).
    out : array, shape (P, K, D, N), optional
        Work buffer for the whitened residuals.

    Returns
    -------
    squared : array, shape (K, N)
        ``sum_j ||(L_k^j)^{-1} (x_n^j - mu_k^j)||^2`` at ``[k, n]``.
    """
    whitened = np.matmul(whitening, residuals, out=out)
    return np.einsum("pkdm,pkdm->km", whitened, whitened)
