"""Gaussian mixture models: EM (plain and tensor/shared-prior) and Gaussian mixture regression.

This module implements the numerics of Bruno, Calinon & Caldwell (2014),
"Learning adaptive movements from demonstration and self-guided exploration":

* :class:`GaussianMixture`, an immutable mixture with cached Cholesky factors,
  log densities, Gaussian mixture regression (GMR, Eq. 15-17 with the
  normalisation of the weights that Eq. 17 omits), conditioning, marginals and
  sampling;
* :func:`fit_gmm`, expectation-maximisation (EM) on ``N`` datapoints with a
  k-means++ initialisation and restarts;
* :func:`fit_tensor_gmm`, the tensor GMM of Eq. 5-10: ``P`` demonstrations
  (frames) share the priors and the responsibilities, each has its own means
  and covariances.

Both fits run the same EM core: an ordinary GMM is the tensor GMM with
``P = 1``. The numerical steps are small pure functions in the style of
``sklearn.mixture`` (``_m_step``, ``_compute_precision_cholesky``,
``_estimate_weighted_log_prob``, ...). A covariance is never inverted: every
density and regression uses its Cholesky factor ``L`` (``Sigma = L L^T``) and
the inverse of that triangular factor, computed once per EM iteration (once per
mixture and input dimensions for GMR). The E-step works in the log domain.

Conventions
-----------
``K`` components, ``D`` features, ``N`` datapoints (``M`` time steps and ``P``
demonstrations for the tensor GMM). Precision Cholesky factors follow
scikit-learn: ``U = L^{-T}`` (upper triangular), so that
``Sigma^{-1} = U U^T`` and the Mahalanobis distance of ``x`` is
``||(x - mu) U||^2``.

A fit whose covariances become singular raises :class:`ValueError` telling
what to change; nothing here returns NaN. EM with ``reg_covar > 0`` is the
EM of a maximum a posteriori objective (a prior on the covariances whose
M-step adds ``reg_covar I`` to a component holding its equal share of the
data, see :func:`fit_gmm`); a fit stops when that objective's gain drops below
``tol``, or warns with :class:`ConvergenceWarning` at ``max_iter``.
Randomness comes only from a ``numpy.random.Generator`` passed by the caller.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from tpdrake.errors import UserError

__all__ = [
    "ConvergenceWarning",
    "GMMFitResult",
    "GaussianMixture",
    "TensorGMMFitResult",
    "fit_gmm",
    "fit_tensor_gmm",
]

LOG_2PI = float(np.log(2.0 * np.pi))
"""``log(2 pi)``, the constant of every Gaussian log-density."""
# Added to the responsibility sums as in sklearn.mixture, so that a component
# that lost all its datapoints gets finite (if useless) parameters.
_NK_FLOOR = 10.0 * np.finfo(float).eps
# Responsibilities below this are flushed to 0 (see _e_step).
_RESPONSIBILITY_FLOOR = 1e-200
_PRIOR_SUM_TOL = 1e-6
_SYMMETRY_RTOL = 1e-8
# Lloyd iterations after the k-means++ seeding of fit_gmm (stops earlier when
# the assignment no longer changes).
_LLOYD_ITERATIONS = 10

_DEGENERATE_ADVICE = (
    "decrease n_components or increase reg_covar (the scenario's trajectory.* for the "
    "demonstrations' tensor GMM, task_model.* for step 3; --set overrides them), or scale the data"
)


class FitError(UserError, ValueError):
    """A mixture that cannot be fitted to the data given (degenerate, or more components
    than datapoints): the data or the settings must change, the message says how."""


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the objective's gain fell below ``tol``."""


# ---------------------------------------------------------------------------
# Small helpers
# ---------------------------------------------------------------------------


def _check_generator(rng: Any, name: str) -> np.random.Generator:
    """``rng`` itself if it is a ``numpy.random.Generator``, else a TypeError.

    Randomness here always comes from the caller's generator (no seed 0 behind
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


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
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


def _log_priors(priors: np.ndarray) -> np.ndarray:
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


def _check_data_matrix(X: Any, name: str = "X") -> np.ndarray:
    """Validate a 2-D finite data matrix and return it as a float array, shape (N, D)."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array of shape (N, D), got shape {X.shape}")
    if X.shape[0] < 1 or X.shape[1] < 1:
        raise ValueError(f"{name} must have at least one row and one column, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} contains NaN or inf values")
    return X


def _check_fit_parameters(max_iter: int, tol: float, reg_covar: float) -> None:
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be finite and >= 0, got {tol!r}")
    if not np.isfinite(reg_covar) or reg_covar < 0:
        raise ValueError(f"reg_covar must be finite and >= 0, got {reg_covar!r}")


# ---------------------------------------------------------------------------
# Numerical steps (pure functions on arrays)
# ---------------------------------------------------------------------------


def _compute_cholesky(covariances: np.ndarray) -> np.ndarray:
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


def _compute_precision_cholesky(cholesky: np.ndarray) -> np.ndarray:
    """Precision Cholesky factors ``U = L^{-T}`` from covariance Cholesky factors.

    Inverts the triangular factors (one batched LAPACK call through
    ``numpy.linalg.inv``; as accurate as a triangular solve, ``dtrtri``, to
    round-off, and several times faster than a Python loop of those over
    ``P * K`` small factors). The covariance itself is never inverted.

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


def _log_det_cholesky(cholesky: np.ndarray) -> np.ndarray:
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


def _residuals(data_t: np.ndarray, means: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Residuals of every datapoint about every component mean, per frame.

    Parameters
    ----------
    data_t : array, shape (P, D, M)
        ``data_t[j, :, n]`` is datapoint ``n`` seen in frame (demonstration) ``j``
        (features first, so that the ``M`` datapoints are contiguous).
    means : array, shape (P, K, D)
    out : array, shape (P, K, D, M), optional
        Buffer to write into (the EM loop reuses its buffers across iterations).

    Returns
    -------
    residuals : array, shape (P, K, D, M)
        ``data_t[j, :, n] - means[j, i]`` at ``[j, i, :, n]``.
    """
    return np.subtract(data_t[:, None, :, :], means[:, :, :, None], out=out)


def _estimate_weighted_log_prob(
    residuals: np.ndarray,
    log_priors: np.ndarray,
    precisions_cholesky: np.ndarray,
    log_det: np.ndarray,
    scratch: np.ndarray | None = None,
) -> np.ndarray:
    """``log(pi_i prod_j N(xi_n^j | mu_i^j, Sigma_i^j))`` (Eq. 6-7, log domain).

    With ``y = U^T (x - mu)`` the whitened residuals, ``log N = -(D log 2 pi +
    log det Sigma + ||y||^2) / 2``; the sum over frames ``j`` is taken inside
    one contraction.

    Parameters
    ----------
    residuals : array, shape (P, K, D, M)
        ``x - mu`` (see :func:`_residuals`).
    log_priors : array, shape (K,)
    precisions_cholesky : array, shape (P, K, D, D)
        ``U = L^{-T}`` per frame and component.
    log_det : array, shape (P, K)
        Log-determinants of the covariances.
    scratch : array, shape (P, K, D, M), optional
        Work buffer for the whitened residuals.

    Returns
    -------
    weighted_log_prob : array, shape (K, M)
    """
    n_frames, _, n_features, _ = residuals.shape
    whitened = np.matmul(precisions_cholesky.swapaxes(-1, -2), residuals, out=scratch)
    mahalanobis = np.einsum("pkdm,pkdm->km", whitened, whitened)  # summed over frames
    constants = log_priors - 0.5 * (n_frames * n_features * LOG_2PI + log_det.sum(axis=0))
    mahalanobis *= -0.5
    mahalanobis += constants[:, None]
    return mahalanobis


def _e_step(
    residuals: np.ndarray,
    log_priors: np.ndarray,
    precisions_cholesky: np.ndarray,
    log_det: np.ndarray,
    scratch: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """E-step: mean log-likelihood and responsibilities.

    Parameters
    ----------
    residuals : array, shape (P, K, D, M)
        Datapoints minus the current means.
    log_priors : array, shape (K,)
    precisions_cholesky : array, shape (P, K, D, D)
    log_det : array, shape (P, K)
    scratch : array, shape (P, K, D, M), optional
        Work buffer.

    Returns
    -------
    mean_log_likelihood : float
        ``(1/M) sum_n log sum_i pi_i prod_j N(xi_n^j | mu_i^j, Sigma_i^j)``.
    responsibilities : array, shape (K, M)
        ``gamma_{n,i}`` at ``[i, n]``; every column sums to 1. Values below
        ``_RESPONSIBILITY_FLOOR`` are set to 0: they change no sum in double
        precision, and their products would be subnormal numbers, which slow
        the M-step's arithmetic several times over.
    """
    weighted = _estimate_weighted_log_prob(
        residuals, log_priors, precisions_cholesky, log_det, scratch
    )
    # log-sum-exp over the components, normalising the responsibilities in place
    largest = weighted.max(axis=0)
    weighted -= largest
    responsibilities = np.exp(weighted, out=weighted)
    total = responsibilities.sum(axis=0)  # >= 1 where `largest` is finite
    responsibilities /= total
    responsibilities[responsibilities < _RESPONSIBILITY_FLOOR] = 0.0
    # (the method forms of mean, swapaxes, ... skip numpy's Python wrappers: the EM
    # loop is mostly small array operations, whose call overhead adds up)
    mean_log_likelihood = math.nan
    if math.isfinite(largest.min()):  # (a log-density is never +inf; NaN propagates)
        log_likelihoods = np.log(total)
        log_likelihoods += largest
        mean_log_likelihood = float(np.add.reduce(log_likelihoods) / log_likelihoods.size)
    if not math.isfinite(mean_log_likelihood):
        raise FitError(
            "the log-likelihood is not finite (datapoints far outside every component): "
            f"{_DEGENERATE_ADVICE}"
        )
    return mean_log_likelihood, responsibilities


def _log_prior_per_datapoint(precisions_cholesky: np.ndarray, reg_covar: float) -> float:
    """The covariance prior of the MAP objective, divided by the number of datapoints.

    ``-(reg_covar / (2 K)) sum_{j,i} tr((Sigma_i^j)^{-1})``: the log of the
    (improper) prior ``p(Sigma) ∝ exp(-(c / 2) tr(Sigma^{-1}))`` on every
    covariance, with ``c = reg_covar M / K``, over ``M`` (see :func:`_run_em`).

    Parameters
    ----------
    precisions_cholesky : array, shape (P, K, D, D)
        ``U`` with ``U U^T = Sigma^{-1}``, so ``tr(Sigma^{-1}) = ||U||_F^2``.
    reg_covar : float

    Returns
    -------
    log_prior : float
    """
    if reg_covar == 0:
        return 0.0
    n_components = precisions_cholesky.shape[1]
    # ||U||_F^2 as one dot product of L^{-1} = U^T, contiguous as
    # _compute_precision_cholesky made it (a tenth of the time of an einsum)
    inverse = precisions_cholesky.swapaxes(-1, -2)
    squares = float(np.vdot(inverse, inverse))
    return -0.5 * reg_covar / n_components * squares


def _m_step(
    data_t: np.ndarray,
    responsibilities: np.ndarray,
    reg_covar: float,
    workspace: _Workspace | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""M-step (Eq. 8-10): priors, per-frame means and covariances from responsibilities.

    The MAP M-step of :func:`_run_em`: component ``i``, holding
    :math:`N_i = \sum_n \gamma_{n,i}` of the ``M`` datapoints, gets
    :math:`\Sigma_i^j = S_i^j + r \frac{M}{K N_i} I` with :math:`S_i^j` the
    weighted covariance about the new mean and ``r = reg_covar``: ``r I`` for
    a component that holds its equal share ``M / K``, more for a smaller one.
    Covariances are accumulated from the residuals about the new means (two
    passes, no subtraction of second moments); the residuals are returned for
    the next E-step.

    Parameters
    ----------
    data_t : array, shape (P, D, M)
    responsibilities : array, shape (K, M)
    reg_covar : float
        ``r`` above.
    workspace : _Workspace, optional
        Buffers to reuse; the residuals are then written into
        ``workspace.residuals``.

    Returns
    -------
    priors : array, shape (K,)
    means : array, shape (P, K, D)
    covariances : array, shape (P, K, D, D)
        Symmetric up to round-off (the Cholesky factorisation reads the lower
        triangle; :func:`_run_em` symmetrises the covariances it returns).
        Positive-definiteness is checked by the caller's Cholesky.
    residuals : array, shape (P, K, D, M)
        ``data - means`` (see :func:`_residuals`).
    """
    n_components, n_samples = responsibilities.shape
    nk = responsibilities.sum(axis=1) + _NK_FLOOR
    means = np.matmul(data_t, responsibilities.T).swapaxes(-1, -2) / nk[:, None]
    if workspace is None:
        residuals, scratch = _residuals(data_t, means), None
        identity = np.eye(data_t.shape[1])
    else:
        residuals, scratch = _residuals_by_product(workspace, means), workspace.scratch
        identity = workspace.identity
    weighted = np.multiply(residuals, responsibilities[None, :, None, :], out=scratch)
    covariances = np.matmul(weighted, residuals.swapaxes(-1, -2))
    covariances /= nk[None, :, None, None]
    # r M / (K N_i) I, added whole: exact zeros off the diagonal
    regularisation = (reg_covar * n_samples / n_components) / nk
    covariances += regularisation[:, None, None] * identity
    return nk / nk.sum(), means, covariances, residuals


class _Workspace(NamedTuple):
    """Work buffers of the EM loop, reused every iteration.

    Allocating and freeing the large temporaries every iteration lets the C
    allocator return the memory to the system and fault it back in, which
    costs as much as the arithmetic. ``residuals`` and ``scratch`` have shape
    (P, K, D, M); ``augmented`` (P, D + 1, M) is the data with a last row of
    ones and ``centring`` (P, K, D, D + 1) holds ``[I | -mu_i^j]`` per frame and
    component, so that one batched matrix product gives every residual
    (:func:`_residuals_by_product`).
    """

    residuals: np.ndarray
    scratch: np.ndarray
    augmented: np.ndarray
    centring: np.ndarray
    identity: np.ndarray  # (D, D)

    @classmethod
    def allocate(cls, data_t: np.ndarray, n_components: int) -> _Workspace:
        n_frames, n_features, n_samples = data_t.shape
        shape = (n_frames, n_components, n_features, n_samples)
        augmented = np.ones((n_frames, n_features + 1, n_samples))
        augmented[:, :n_features] = data_t
        centring = np.zeros((n_frames, n_components, n_features, n_features + 1))
        centring[..., :n_features] = np.eye(n_features)
        identity = np.eye(n_features)
        return cls(np.empty(shape), np.empty(shape), augmented, centring, identity)


def _residuals_by_product(workspace: _Workspace, means: np.ndarray) -> np.ndarray:
    """:func:`_residuals` as one batched matrix product, bit for bit the same.

    ``[I | -mu] [x; 1]`` adds to ``x_d`` only exact zeros and ``-mu_d``, so
    every entry is the correctly rounded ``x_d - mu_d``, as the subtraction
    gives, in about half its time (numpy's broadcast subtraction over the
    components is slow; measured 25 against 45 us for P = 10, K = 3, D = 5,
    M = 200).

    Parameters
    ----------
    workspace : _Workspace
    means : array, shape (P, K, D)

    Returns
    -------
    residuals : array, shape (P, K, D, M)
        ``workspace.residuals``, overwritten.
    """
    n_frames, n_components, n_features, n_samples = workspace.residuals.shape
    np.negative(means, out=workspace.centring[..., n_features])
    np.matmul(
        workspace.centring.reshape(n_frames, n_components * n_features, n_features + 1),
        workspace.augmented,
        out=workspace.residuals.reshape(n_frames, n_components * n_features, n_samples),
    )
    return workspace.residuals


class _Factors(NamedTuple):
    """Per-iteration factorisation of the covariances, shapes (P, K, D, D) and (P, K)."""

    cholesky: np.ndarray
    precisions_cholesky: np.ndarray
    log_det: np.ndarray


def _factorise_for_fit(covariances: np.ndarray, when: str) -> _Factors:
    """Cholesky factors of fitted covariances, or a ValueError with advice.

    Parameters
    ----------
    covariances : array, shape (P, K, D, D)
    when : str
        Where in the fit this happens, for the error message.
    """
    if not math.isfinite(covariances.sum()):  # NaN or inf anywhere (the sum of finite
        # covariances cannot overflow)
        raise FitError(f"a covariance became non-finite {when}: {_DEGENERATE_ADVICE}")
    try:
        cholesky = _compute_cholesky(covariances)
    except np.linalg.LinAlgError:
        raise FitError(
            f"fitting the mixture failed {when}: some components have a singular (ill-defined) "
            f"covariance, the Cholesky factorisation failed; {_DEGENERATE_ADVICE}"
        ) from None
    return _Factors(cholesky, _compute_precision_cholesky(cholesky), _log_det_cholesky(cholesky))


class _EMResult(NamedTuple):
    priors: np.ndarray  # (K,)
    means: np.ndarray  # (P, K, D)
    covariances: np.ndarray  # (P, K, D, D)
    objective: np.ndarray  # (n_iter + 1,), the monitored, penalised objective
    log_likelihood: np.ndarray  # (n_iter + 1,)
    n_iter: int
    converged: bool


def _run_em(
    data: np.ndarray,
    priors: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    *,
    max_iter: int,
    tol: float,
    reg_covar: float,
) -> _EMResult:
    r"""The EM loop shared by :func:`fit_gmm` (``P = 1``) and :func:`fit_tensor_gmm`.

    Parameters
    ----------
    data : array, shape (P, M, D)
    priors : array, shape (K,)
        Initial priors.
    means : array, shape (P, K, D)
        Initial means.
    covariances : array, shape (P, K, D, D)
        Initial covariances (used as given; ``reg_covar`` enters at the M-steps).
    max_iter : int
        Maximum number of M-steps.
    tol : float
        Stop when the gain of the objective in an iteration is below ``tol``;
        ``tol = 0`` runs all ``max_iter`` iterations.
    reg_covar : float

    Returns
    -------
    result : _EMResult
        ``objective[0]`` and ``log_likelihood[0]`` at the initial parameters,
        entry ``k`` after ``k`` M-steps; the returned parameters are those of
        the last entry.

    Notes
    -----
    EM for the maximum a posteriori estimate under the prior
    :math:`p(\Sigma_i^j) \propto \exp(-\frac{c}{2} \operatorname{tr}
    ((\Sigma_i^j)^{-1}))` on every covariance (improper; flat on the priors
    and means), :math:`c = r M / K`, ``r = reg_covar``. The objective, per
    datapoint, is

    .. math::

        \frac{1}{M} \sum_n \log \sum_i \pi_i \prod_j
            \mathcal{N}(\xi_n^j \mid \mu_i^j, \Sigma_i^j)
        - \frac{r}{2 K} \sum_{i,j} \operatorname{tr}((\Sigma_i^j)^{-1}).

    The E-step is the ordinary one (Eq. 6-7: the prior does not involve the
    responsibilities); the M-step maximises the expected complete-data
    log-likelihood plus the log-prior, which in :math:`\Sigma_i^j` is
    :math:`-\frac{N_i}{2}(\log\det\Sigma + \operatorname{tr}(S_i^j
    \Sigma^{-1})) - \frac{c}{2} \operatorname{tr}(\Sigma^{-1})`, largest at
    :math:`S_i^j + \frac{c}{N_i} I` (:func:`_m_step`). So the objective never
    decreases (to round-off) and the fit converges to one of its stationary
    points. Adding ``r I`` to every covariance (as PbDlib and scikit-learn do)
    is this M-step only when every :math:`N_i = M / K`; otherwise it
    maximises no fixed objective, and the log-likelihood goes down as well as
    up. With ``r = 0`` this is plain EM and the objective is the log-likelihood.
    """
    data_t = np.ascontiguousarray(np.swapaxes(data, -1, -2))
    workspace = _Workspace.allocate(data_t, priors.size)
    factors = _factorise_for_fit(covariances, "at the initial parameters")
    log_likelihood, responsibilities = _e_step(
        _residuals(data_t, means, out=workspace.residuals),
        _log_priors(priors),
        factors.precisions_cholesky,
        factors.log_det,
        workspace.scratch,
    )
    log_likelihoods = [log_likelihood]
    objectives = [log_likelihood + _log_prior_per_datapoint(factors.precisions_cholesky, reg_covar)]
    converged = False
    for iteration in range(1, max_iter + 1):
        priors, means, covariances, residuals = _m_step(
            data_t, responsibilities, reg_covar, workspace
        )
        factors = _factorise_for_fit(covariances, f"at EM iteration {iteration}")
        log_likelihood, responsibilities = _e_step(
            residuals,
            np.log(priors),  # > 0: the M-step floors the responsibility sums
            factors.precisions_cholesky,
            factors.log_det,
            workspace.scratch,
        )
        log_likelihoods.append(log_likelihood)
        objectives.append(
            log_likelihood + _log_prior_per_datapoint(factors.precisions_cholesky, reg_covar)
        )
        if tol > 0 and objectives[-1] - objectives[-2] < tol:
            converged = True
            break
    covariances = 0.5 * (covariances + np.swapaxes(covariances, -1, -2))
    return _EMResult(
        priors,
        means,
        covariances,
        np.array(objectives),
        np.array(log_likelihoods),
        len(objectives) - 1,
        converged,
    )


def _warn_if_not_converged(result: _EMResult, max_iter: int, tol: float, name: str) -> None:
    if tol > 0 and not result.converged:
        warnings.warn(
            f"{name} did not converge: the EM objective's gain was still >= tol={tol:g} "
            f"after max_iter={max_iter} iterations; increase max_iter or tol",
            ConvergenceWarning,
            stacklevel=3,
        )


def _hard_responsibilities(labels: np.ndarray, n_components: int) -> np.ndarray:
    """One-hot responsibilities, shape (K, N), from labels, shape (N,)."""
    responsibilities = np.zeros((n_components, labels.size))
    responsibilities[labels, np.arange(labels.size)] = 1.0
    return responsibilities


def _squared_distances(X: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances, shape (N, C), between X (N, D) and centres (C, D)."""
    distances = (
        np.einsum("nd,nd->n", X, X)[:, None]
        - 2.0 * (X @ centres.T)
        + np.einsum("cd,cd->c", centres, centres)[None, :]
    )
    return np.maximum(distances, 0.0)


def _kmeans_labels(X: np.ndarray, n_components: int, rng: np.random.Generator) -> np.ndarray:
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
    closest = _squared_distances(X, centres[:1])[:, 0]
    for index in range(1, n_components):
        total = closest.sum()
        if total > 0:
            chosen = int(rng.choice(n_samples, p=closest / total))
        else:
            chosen = int(rng.integers(n_samples))
        centres[index] = X[chosen]
        closest = np.minimum(closest, _squared_distances(X, centres[index : index + 1])[:, 0])
    labels = np.argmin(_squared_distances(X, centres), axis=1)
    for _ in range(_LLOYD_ITERATIONS):
        counts = np.bincount(labels, minlength=n_components)
        sums = np.zeros_like(centres)
        np.add.at(sums, labels, X)
        nonempty = counts > 0
        centres[nonempty] = sums[nonempty] / counts[nonempty, None]
        new_labels = np.argmin(_squared_distances(X, centres), axis=1)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
    return labels


# ---------------------------------------------------------------------------
# The mixture
# ---------------------------------------------------------------------------


class _Regression(NamedTuple):
    """GMR quantities for one (mixture, input_dims) pair; see :meth:`GaussianMixture.predict`."""

    output_dims: np.ndarray  # (D_out,) int
    means_in: np.ndarray  # (K, D_in)
    means_out: np.ndarray  # (K, D_out)
    whitening_in: np.ndarray  # (K, D_in, D_in), L_II^{-1} (lower triangular)
    log_weight_offsets: np.ndarray  # (K, 1) log pi_k - 0.5 log det Sigma_II - D_in/2 log 2 pi
    regression_t: np.ndarray  # (K, D_in, D_out) (Sigma_OI Sigma_II^{-1})^T = Sigma_II^{-1} Sigma_IO
    stacked: np.ndarray  # (K + K * D_in, D_out) means_out on top of regression_t, stacked
    conditional_covariances: np.ndarray  # (K, D_out, D_out)


@dataclass(frozen=True, eq=False)
class GaussianMixture:
    r"""An immutable Gaussian mixture with cached Cholesky factors.

    .. math::

        p(x) = \sum_{k=1}^K \pi_k \mathcal{N}(x \mid \mu_k, \Sigma_k)

    Parameters
    ----------
    priors : array, shape (K,)
        Mixing weights, >= 0, summing to 1 within 1e-6 (they are renormalised).
    means : array, shape (K, D)
    covariances : array, shape (K, D, D)
        Symmetric positive-definite (relative asymmetry <= 1e-8; stored
        symmetrised).

    Raises
    ------
    ValueError
        Wrong shapes, non-finite values, invalid priors, or a covariance that
        is not symmetric positive-definite.

    Notes
    -----
    The arrays are stored as read-only copies. The Cholesky factors, their
    inverses and the log-determinants are computed once here; the GMR
    quantities of :meth:`predict` and :meth:`condition` once per tuple of
    input dimensions.
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    _cholesky: np.ndarray = field(init=False, repr=False)
    _precisions_cholesky: np.ndarray = field(init=False, repr=False)
    _log_det: np.ndarray = field(init=False, repr=False)
    _log_priors: np.ndarray = field(init=False, repr=False)
    _regressions: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        priors = np.array(self.priors, dtype=float)
        means = np.array(self.means, dtype=float)
        covariances = np.array(self.covariances, dtype=float)
        if priors.ndim != 1 or priors.size < 1:
            raise ValueError(f"priors must have shape (K,) with K >= 1, got {priors.shape}")
        n_components = priors.size
        if means.ndim != 2 or means.shape[0] != n_components or means.shape[1] < 1:
            raise ValueError(
                f"means must have shape (K={n_components}, D) with D >= 1, got {means.shape}"
            )
        n_features = means.shape[1]
        if covariances.shape != (n_components, n_features, n_features):
            raise ValueError(
                f"covariances must have shape (K, D, D) = ({n_components}, {n_features}, "
                f"{n_features}), got {covariances.shape}"
            )
        for name, array in (("priors", priors), ("means", means), ("covariances", covariances)):
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name} contains NaN or inf values")
        if np.any(priors < 0):
            raise ValueError(f"priors must be >= 0, got {priors}")
        total = priors.sum()
        if abs(total - 1.0) > _PRIOR_SUM_TOL:
            raise ValueError(
                f"priors must sum to 1 (within {_PRIOR_SUM_TOL:g}), they sum to {total}"
            )
        priors /= total
        transposed = np.swapaxes(covariances, -1, -2)
        scale = np.maximum(np.abs(covariances).max(axis=(-2, -1)), np.finfo(float).tiny)
        asymmetry = np.abs(covariances - transposed).max(axis=(-2, -1)) / scale
        if np.any(asymmetry > _SYMMETRY_RTOL):
            bad = int(np.argmax(asymmetry))
            raise ValueError(
                f"covariances[{bad}] is not symmetric (relative asymmetry {asymmetry[bad]:.3g})"
            )
        covariances = 0.5 * (covariances + transposed)
        cholesky = _cholesky_or_raise(covariances, "covariances")
        set_attribute = object.__setattr__
        set_attribute(self, "priors", _read_only(priors))
        set_attribute(self, "means", _read_only(means))
        set_attribute(self, "covariances", _read_only(covariances))
        set_attribute(self, "_cholesky", _read_only(cholesky))
        set_attribute(
            self, "_precisions_cholesky", _read_only(_compute_precision_cholesky(cholesky))
        )
        set_attribute(self, "_log_det", _read_only(_log_det_cholesky(cholesky)))
        set_attribute(self, "_log_priors", _read_only(_log_priors(priors)))
        set_attribute(self, "_regressions", {})

    @property
    def n_components(self) -> int:
        """Number of components ``K``."""
        return self.priors.shape[0]

    @property
    def n_features(self) -> int:
        """Dimension ``D`` of the space."""
        return self.means.shape[1]

    @property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factors of the covariances, shape (K, D, D) (read-only)."""
        return self._cholesky

    def _check_points(self, X: Any, n_columns: int, name: str = "X") -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != n_columns:
            raise ValueError(f"{name} must have shape (N, {n_columns}), got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{name} contains NaN or inf values")
        return X

    def log_component_densities(self, X: Any) -> np.ndarray:
        """Log of the weighted component densities ``log(pi_k N(x_n | mu_k, Sigma_k))``.

        Parameters
        ----------
        X : array, shape (N, D)

        Returns
        -------
        log_densities : array, shape (N, K)
            Responsibilities are ``exp(log_densities - log_pdf(X)[:, None])``.
        """
        X = self._check_points(X, self.n_features)
        residuals = _residuals(np.ascontiguousarray(X.T)[None], self.means[None])
        return _estimate_weighted_log_prob(
            residuals, self._log_priors, self._precisions_cholesky[None], self._log_det[None]
        ).T

    def log_pdf(self, X: Any) -> np.ndarray:
        """Log density of the mixture.

        Parameters
        ----------
        X : array, shape (N, D)

        Returns
        -------
        log_pdf : array, shape (N,)
        """
        return _logsumexp(self.log_component_densities(X), axis=1)

    def _regression(self, input_dims: Sequence[int]) -> tuple[tuple[int, ...], _Regression]:
        """Cached GMR quantities for ``input_dims`` (computed on first use)."""
        key = tuple(int(d) for d in input_dims)
        cached = self._regressions.get(key)
        if cached is not None:
            return key, cached
        n_features = self.n_features
        if len(key) == 0 or len(set(key)) != len(key):
            raise ValueError(f"input_dims must be non-empty and without repeats, got {key}")
        if min(key) < 0 or max(key) >= n_features:
            raise ValueError(f"input_dims must lie in [0, {n_features}), got {key}")
        input_dims_array = np.array(key)
        output_dims = np.setdiff1d(np.arange(n_features), input_dims_array)
        if output_dims.size == 0:
            raise ValueError("input_dims covers every dimension: nothing left to predict")
        n_in, n_components = len(key), self.n_components
        cov = self.covariances
        cov_in = cov[:, input_dims_array][:, :, input_dims_array]
        cov_in_out = cov[:, input_dims_array][:, :, output_dims]
        cov_out = cov[:, output_dims][:, :, output_dims]
        cholesky_in = _cholesky_or_raise(cov_in, "input marginal covariances")
        precisions_cholesky_in = _compute_precision_cholesky(cholesky_in)
        # whitened = L_II^{-1} Sigma_IO; Sigma_II^{-1} Sigma_IO = U_II whitened.
        whitened = np.matmul(np.swapaxes(precisions_cholesky_in, -1, -2), cov_in_out)
        regression_t = np.matmul(precisions_cholesky_in, whitened)  # (K, D_in, D_out)
        conditional = cov_out - np.matmul(np.swapaxes(whitened, -1, -2), whitened)
        conditional = 0.5 * (conditional + np.swapaxes(conditional, -1, -2))
        means_out = np.ascontiguousarray(self.means[:, output_dims])
        log_weight_offsets = (
            self._log_priors - 0.5 * _log_det_cholesky(cholesky_in) - 0.5 * n_in * LOG_2PI
        )
        regression = _Regression(
            output_dims=_read_only(output_dims),
            means_in=_read_only(np.ascontiguousarray(self.means[:, input_dims_array])),
            means_out=_read_only(means_out),
            whitening_in=_read_only(
                np.ascontiguousarray(np.swapaxes(precisions_cholesky_in, -1, -2))
            ),
            log_weight_offsets=_read_only(log_weight_offsets[:, None]),
            regression_t=_read_only(regression_t),
            stacked=_read_only(
                np.concatenate([means_out, regression_t.reshape(n_components * n_in, -1)])
            ),
            conditional_covariances=_read_only(conditional),
        )
        self._regressions[key] = regression
        return key, regression

    @staticmethod
    def _gmr(regression: _Regression, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GMR weights and conditional means for queries.

        Features-first internally, so that the loops run over the queries.

        Parameters
        ----------
        regression : _Regression
        X : array, shape (N, D_in)

        Returns
        -------
        weights : array, shape (K, N)
            ``h_i(x_n)`` at ``[i, n]``; every column sums to 1.
        mean : array, shape (N, D_out)
        """
        n_components, n_in = regression.means_in.shape
        diff = X.T[None, :, :] - regression.means_in[:, :, None]  # (K, D_in, N)
        whitened = np.matmul(regression.whitening_in, diff)
        log_weights = regression.log_weight_offsets - 0.5 * np.einsum(
            "kdn,kdn->kn", whitened, whitened
        )
        log_weights -= log_weights.max(axis=0)
        weights = np.exp(log_weights, out=log_weights)
        weights /= weights.sum(axis=0)
        # [h_1..h_K, h_1 (x - mu_1), ..., h_K (x - mu_K)] @ [means_out; regression_t]
        features = np.empty((n_components * (n_in + 1), X.shape[0]))
        features[:n_components] = weights
        np.multiply(
            diff,
            weights[:, None, :],
            out=features[n_components:].reshape(n_components, n_in, -1),
        )
        return weights, features.T @ regression.stacked

    def predict(self, input_dims: Sequence[int], X: Any) -> np.ndarray:
        r"""Gaussian mixture regression: conditional mean of the output dims given the inputs.

        .. math::

            \hat{x}_O = \sum_i h_i(x_I) \left(\mu_{O,i}
                + \Sigma_{OI,i} \Sigma_{II,i}^{-1} (x_I - \mu_{I,i})\right),
            \qquad
            h_i(x_I) = \frac{\pi_i \mathcal{N}(x_I \mid \mu_{I,i}, \Sigma_{II,i})}
                            {\sum_k \pi_k \mathcal{N}(x_I \mid \mu_{I,k}, \Sigma_{II,k})}

        (Eq. 15-17 of the paper, with the normalisation of :math:`h_i` that
        Eq. 17 omits). The weights are computed in the log domain; the
        regression matrices come from triangular solves with the Cholesky
        factor of :math:`\Sigma_{II}` and are cached per ``tuple(input_dims)``.

        Parameters
        ----------
        input_dims : sequence of int, length D_in
            Dimensions observed; column ``c`` of ``X`` is dimension ``input_dims[c]``.
        X : array, shape (N, D_in)
            Query points.

        Returns
        -------
        mean : array, shape (N, D_out)
            Conditional means over the output dims: every dimension not in
            ``input_dims``, in increasing order.
        """
        _, regression = self._regression(input_dims)
        X = self._check_points(X, regression.means_in.shape[1])
        return self._gmr(regression, X)[1]

    def output_dims(self, input_dims: Sequence[int]) -> np.ndarray:
        """Output dimensions of :meth:`predict` for ``input_dims``, shape (D_out,), increasing."""
        return self._regression(input_dims)[1].output_dims

    def condition(self, input_dims: Sequence[int], x: Any) -> GaussianMixture:
        r"""The conditional mixture :math:`p(x_O \mid x_I = x)` over the output dims.

        Parameters
        ----------
        input_dims : sequence of int, length D_in
        x : array, shape (D_in,)
            Observed values of ``input_dims`` (in that order).

        Returns
        -------
        conditional : GaussianMixture
            Weights ``h_i(x)`` (see :meth:`predict`), means
            ``mu_O + Sigma_OI Sigma_II^{-1} (x - mu_I)`` and covariances
            ``Sigma_OO - Sigma_OI Sigma_II^{-1} Sigma_IO``, shapes (K,),
            (K, D_out), (K, D_out, D_out); output dims in increasing order.
            Its mean ``weights @ means`` equals ``predict(input_dims, x[None])``.
        """
        _, regression = self._regression(input_dims)
        x = np.asarray(x, dtype=float)
        n_in = regression.means_in.shape[1]
        if x.shape != (n_in,):
            raise ValueError(f"x must have shape ({n_in},), got shape {x.shape}")
        x = self._check_points(x[None], n_in, "x")
        weights, _ = self._gmr(regression, x)
        diff = x - regression.means_in  # (K, D_in)
        means = regression.means_out + np.einsum("kd,kdo->ko", diff, regression.regression_t)
        return GaussianMixture(weights[:, 0], means, regression.conditional_covariances)

    def marginal(self, dims: Sequence[int]) -> GaussianMixture:
        """The marginal mixture over ``dims`` (in the order given).

        Parameters
        ----------
        dims : sequence of int, length D_sub
            Distinct dimensions in ``[0, D)``.

        Returns
        -------
        marginal : GaussianMixture
            Same priors, means (K, D_sub), covariances (K, D_sub, D_sub).
        """
        dims_array = np.array([int(d) for d in dims], dtype=int)
        if dims_array.size == 0 or np.unique(dims_array).size != dims_array.size:
            raise ValueError(f"dims must be non-empty and without repeats, got {list(dims)}")
        if dims_array.min() < 0 or dims_array.max() >= self.n_features:
            raise ValueError(f"dims must lie in [0, {self.n_features}), got {list(dims)}")
        return GaussianMixture(
            self.priors,
            self.means[:, dims_array],
            self.covariances[:, dims_array][:, :, dims_array],
        )

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` independent samples.

        Parameters
        ----------
        n : int
            Number of samples, >= 0.
        rng : numpy.random.Generator
            Source of randomness (required: see :func:`fit_gmm`).

        Returns
        -------
        samples : array, shape (n, D)
            In random component order.
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        generator = _check_generator(rng, "GaussianMixture.sample")
        n = int(n)
        components = generator.choice(self.n_components, size=n, p=self.priors)
        standard = generator.standard_normal((n, self.n_features))
        samples = np.empty((n, self.n_features))
        for k in range(self.n_components):
            selected = components == k
            samples[selected] = self.means[k] + standard[selected] @ self._cholesky[k].T
        return samples


def _cholesky_or_raise(covariances: np.ndarray, name: str) -> np.ndarray:
    """Cholesky factors of valid covariances, or a ValueError naming the bad one.

    Parameters
    ----------
    covariances : array, shape (K, D, D)
    name : str
        How to call the matrices in the message.

    Returns
    -------
    cholesky : array, shape (K, D, D)
    """
    try:
        return _compute_cholesky(covariances)
    except np.linalg.LinAlgError:
        for k, covariance in enumerate(covariances):
            try:
                np.linalg.cholesky(covariance)
            except np.linalg.LinAlgError:
                raise ValueError(
                    f"{name}[{k}] is not symmetric positive-definite (its Cholesky "
                    "factorisation failed)"
                ) from None
        raise  # pragma: no cover - the batch failed, so one matrix does


# ---------------------------------------------------------------------------
# Fits
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GMMFitResult:
    """Result of :func:`fit_gmm`.

    Attributes
    ----------
    mixture : GaussianMixture
        The fitted mixture (the parameters of the last entries of the histories).
    objective : array, shape (n_iter + 1,)
        The objective EM maximises and monitors, per datapoint: the mean
        log-likelihood plus the log-prior over ``N``,
        ``-(reg_covar / (2 K)) sum_i tr(Sigma_i^{-1})`` (see the notes of
        :func:`fit_gmm`). Entry 0 at the initial parameters, entry ``k`` after
        ``k`` M-steps; it never decreases (to round-off). Equal to
        ``log_likelihood`` for ``reg_covar = 0``.
    log_likelihood : array, shape (n_iter + 1,)
        Mean log-likelihood per datapoint, at the same parameters. It may
        decrease by small amounts where ``reg_covar`` matters.
    n_iter : int
        Number of M-steps (``len(objective) - 1``).
    converged : bool
        Whether the fit stopped before ``max_iter`` because the objective's
        gain fell below ``tol``. Always False for ``tol = 0``.
    """

    mixture: GaussianMixture
    objective: np.ndarray
    log_likelihood: np.ndarray
    n_iter: int
    converged: bool


@dataclass(frozen=True, eq=False)
class TensorGMMFitResult:
    """Result of :func:`fit_tensor_gmm`: shared priors, per-demonstration Gaussians.

    Attributes
    ----------
    priors : array, shape (K,)
        Priors shared by all demonstrations.
    means : array, shape (P, K, D)
        ``means[j, i]`` is ``mu_i^j``.
    covariances : array, shape (P, K, D, D)
        ``covariances[j, i]`` is ``Sigma_i^j``.
    objective : array, shape (n_iter + 1,)
        The objective EM maximises and monitors, per time step:
        ``log_likelihood - (reg_covar / (2 K)) sum_{j,i} tr((Sigma_i^j)^{-1})``
        (the log-prior over ``M``, see the notes of :func:`fit_gmm`). Entry 0 at
        the initial parameters, entry ``k`` after ``k`` M-steps; it never
        decreases (to round-off). Equal to ``log_likelihood`` for
        ``reg_covar = 0``.
    log_likelihood : array, shape (n_iter + 1,)
        ``(1/M) sum_n log sum_i pi_i prod_j N(xi_n^j | mu_i^j, Sigma_i^j)``: per
        time step, summed over demonstrations, at the same parameters. It may
        decrease by small amounts where ``reg_covar`` matters.
    n_iter : int
        Number of M-steps (``len(objective) - 1``).
    converged : bool
        Whether the fit stopped before ``max_iter`` because the objective's
        gain fell below ``tol``. Always False for ``tol = 0``.
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    objective: np.ndarray
    log_likelihood: np.ndarray
    n_iter: int
    converged: bool

    def __post_init__(self) -> None:
        for name in ("priors", "means", "covariances", "objective", "log_likelihood"):
            object.__setattr__(self, name, _read_only(np.array(getattr(self, name), dtype=float)))

    @property
    def n_demos(self) -> int:
        """Number of demonstrations ``P``."""
        return self.means.shape[0]

    def mixture(self, j: int) -> GaussianMixture:
        """The mixture of demonstration ``j``: shared priors, ``means[j]``, ``covariances[j]``."""
        return GaussianMixture(self.priors, self.means[j], self.covariances[j])


def fit_gmm(
    X: Any,
    n_components: int,
    *,
    rng: np.random.Generator | None = None,
    n_init: int = 1,
    max_iter: int = 100,
    tol: float = 1e-6,
    reg_covar: float = 1e-6,
    init: GaussianMixture | None = None,
) -> GMMFitResult:
    """Fit a Gaussian mixture with full covariances by EM.

    Initialisation (without ``init``): k-means++ seeding from ``rng``, up to 10
    Lloyd iterations, then the parameters of the hard assignment to the nearest
    centre (one M-step on one-hot responsibilities, so priors are the cluster
    fractions and the covariances regularised as in EM). ``n_init`` such
    restarts are run, consecutively from the same generator, and the one with
    the largest final objective (see the notes) is kept.

    Parameters
    ----------
    X : array, shape (N, D)
        Datapoints, finite.
    n_components : int
        Number of components ``K``, ``1 <= K <= N``.
    rng : numpy.random.Generator
        Randomness of the initialisation, required unless ``init`` is given
        (then unused). No int seeds and no ``None`` default: every draw in
        tpdrake comes from the generator of its run, so that the run's seed
        reproduces it and two calls never repeat each other's draws by
        sharing a seed.
    n_init : int
        Number of restarts (ignored with ``init``).
    max_iter : int
        Maximum number of EM iterations (M-steps), >= 0.
    tol : float
        Stop when the gain of the objective (per datapoint, see the notes) of
        one iteration is below ``tol``; ``tol = 0`` runs all ``max_iter``
        iterations.
    reg_covar : float
        Strength of the prior on the covariances: ``reg_covar I`` is added to
        a component holding ``N / K`` datapoints, ``reg_covar N / (K N_i) I``
        to one holding ``N_i`` (see the notes).
    init : GaussianMixture, optional
        EM starts from exactly these parameters (K and D must match).

    Returns
    -------
    result : GMMFitResult
        ``result.objective[0]`` and ``result.log_likelihood[0]`` are at the
        initial parameters, entry ``k`` after ``k`` M-steps.

    Raises
    ------
    ValueError
        Invalid input, or a degenerate fit (a covariance becomes singular): the
        message says to decrease n_components, increase reg_covar, or scale the data.

    Warns
    -----
    ConvergenceWarning
        If ``tol > 0`` and the objective's gain is still >= ``tol`` after
        ``max_iter`` iterations.

    Notes
    -----
    With ``reg_covar = r > 0`` the fit is the maximum a posteriori estimate
    under a prior ``p(Sigma_i) ∝ exp(-(r N / (2 K)) tr(Sigma_i^{-1}))`` on
    every covariance (flat on the priors and means), by EM (derived in
    :func:`_run_em`). Its M-step gives component ``i``, holding ``N_i`` of the
    ``N`` datapoints, ``Sigma_i = S_i + r N / (K N_i) I`` (``S_i`` the weighted
    covariance): ``r I`` at the equal share ``N_i = N / K``, more for smaller
    components; the E-step is the ordinary one. Its objective, the mean
    log-likelihood plus the log-prior over ``N``, is what ``tol`` is measured
    on and what ``objective`` records: it never decreases, and the fit runs
    until its gain is below ``tol``. Adding ``r I`` to every covariance
    whatever ``N_i`` (PbDlib, scikit-learn) maximises no fixed objective: the
    likelihood goes down as well as up, and a fit stopped at its first dip
    (as before) ends early, after 1-2 iterations on the WAM's demonstrations.
    Measured on the campaigns (README, "Where this departs from the paper"),
    this fit gives smaller errors at every step than both. For ``r = 0`` it is
    plain EM, identical to scikit-learn's. Initial parameters from a hard
    assignment get the same regularisation. The restart kept is the one with
    the largest final objective.
    """
    X = _check_data_matrix(X)
    n_samples, n_features = X.shape
    if int(n_components) != n_components or n_components < 1:
        raise ValueError(f"n_components must be an integer >= 1, got {n_components!r}")
    n_components = int(n_components)
    if n_components > n_samples:
        raise FitError(
            f"more components ({n_components}) than datapoints ({n_samples}): "
            "decrease n_components or add data"
        )
    if int(n_init) != n_init or n_init < 1:
        raise ValueError(f"n_init must be an integer >= 1, got {n_init!r}")
    _check_fit_parameters(max_iter, tol, reg_covar)
    data = X[None]
    data_t = np.ascontiguousarray(X.T)[None]

    if init is not None:
        if not isinstance(init, GaussianMixture):
            raise TypeError(f"init must be a GaussianMixture, got {type(init).__name__}")
        if init.n_components != n_components or init.n_features != n_features:
            raise ValueError(
                f"init has K={init.n_components}, D={init.n_features}; expected "
                f"K={n_components}, D={n_features}"
            )
        starts = [(init.priors.copy(), init.means[None].copy(), init.covariances[None].copy())]
    else:
        generator = _check_generator(rng, "fit_gmm without init")
        starts = []
        for _ in range(int(n_init)):
            labels = _kmeans_labels(X, n_components, generator)
            responsibilities = _hard_responsibilities(labels, n_components)
            starts.append(_m_step(data_t, responsibilities, reg_covar)[:3])

    best: _EMResult | None = None
    for priors, means, covariances in starts:
        result = _run_em(
            data, priors, means, covariances, max_iter=int(max_iter), tol=tol, reg_covar=reg_covar
        )
        if best is None or result.objective[-1] > best.objective[-1]:
            best = result
    assert best is not None
    _warn_if_not_converged(best, int(max_iter), tol, "fit_gmm")
    mixture = GaussianMixture(best.priors, best.means[0], best.covariances[0])
    return GMMFitResult(
        mixture=mixture,
        objective=_read_only(best.objective),
        log_likelihood=_read_only(best.log_likelihood),
        n_iter=best.n_iter,
        converged=best.converged,
    )


def _time_based_initialisation(
    data: np.ndarray, n_components: int, reg_covar: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial tensor-GMM parameters from K equal consecutive bins of sample indices.

    Bin ``i`` holds the samples ``n`` with ``floor(n K / M) = i``. Means and
    (biased) covariances of every bin in every demonstration, regularised as
    in the M-step (``reg_covar M / (K M_i)`` on the diagonal of a bin of
    ``M_i`` samples); equal priors.

    Parameters
    ----------
    data : array, shape (P, M, D)
    n_components : int
    reg_covar : float

    Returns
    -------
    priors : array, shape (K,)
    means : array, shape (P, K, D)
    covariances : array, shape (P, K, D, D)
    """
    n_samples = data.shape[1]
    labels = (np.arange(n_samples) * n_components) // n_samples
    data_t = np.ascontiguousarray(np.swapaxes(data, -1, -2))
    responsibilities = _hard_responsibilities(labels, n_components)
    _, means, covariances, _ = _m_step(data_t, responsibilities, reg_covar)
    return np.full(n_components, 1.0 / n_components), means, covariances


def _tensor_init_arrays(
    init: Any, shape: tuple[int, int, int], n_components: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated (priors (K,), means (P,K,D), covariances (P,K,D,D)) from ``init``."""
    if isinstance(init, tuple | list) and len(init) == 3:
        priors, means, covariances = init
    elif all(hasattr(init, name) for name in ("priors", "means", "covariances")):
        priors, means, covariances = init.priors, init.means, init.covariances
    else:
        raise TypeError(
            "init must be a (priors, means, covariances) tuple or have those attributes "
            f"(e.g. a TensorGMMFitResult), got {type(init).__name__}"
        )
    n_demos, _, n_features = shape
    priors = np.array(priors, dtype=float)
    means = np.array(means, dtype=float)
    covariances = np.array(covariances, dtype=float)
    expected = {
        "priors": (n_components,),
        "means": (n_demos, n_components, n_features),
        "covariances": (n_demos, n_components, n_features, n_features),
    }
    for name, array in (("priors", priors), ("means", means), ("covariances", covariances)):
        if array.shape != expected[name]:
            raise ValueError(f"init {name} must have shape {expected[name]}, got {array.shape}")
    for j in range(n_demos):  # validates priors and SPD covariances, with clear messages
        GaussianMixture(priors, means[j], covariances[j])
    return priors / priors.sum(), means, covariances


def fit_tensor_gmm(
    data: Any,
    n_components: int,
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
    reg_covar: float = 1e-6,
    init: Any = None,
) -> TensorGMMFitResult:
    r"""Fit the tensor GMM of Eq. 5-10: demonstrations share priors and responsibilities.

    .. math::

        \gamma_{n,i} \propto \pi_i \prod_{j=1}^P
            \mathcal{N}(\xi_n^j \mid \mu_i^j, \Sigma_i^j)

    and the M-step updates the shared :math:`\pi_i` and every demonstration's
    :math:`\mu_i^j, \Sigma_i^j` with these responsibilities. The E-step is in
    the log domain (a product of ``P`` Gaussians underflows). With ``P = 1``
    this is exactly :func:`fit_gmm` started from the same parameters (the same
    EM code runs).

    Parameters
    ----------
    data : array, shape (P, M, D)
        ``data[j, n]`` is datapoint ``xi_n`` of demonstration ``j`` (time is
        dimension 0 by convention; the initialisation bins by sample index).
    n_components : int
        Number of components ``K``, ``1 <= K <= M``.
    max_iter : int
        Maximum number of EM iterations (M-steps), >= 0.
    tol : float
        Stop when the gain of the objective of one iteration is below ``tol``
        (``result.objective``; see the notes of :func:`fit_gmm`); ``tol = 0``
        runs all ``max_iter`` iterations.
    reg_covar : float
        Strength of the prior on the covariances: ``reg_covar M / (K N_i) I``
        is added to the covariances of a component holding ``N_i`` of the
        ``M`` time steps, ``reg_covar I`` at the equal share (initial
        parameters and M-step; see the notes of :func:`fit_gmm`).
    init : tuple or object, optional
        ``(priors (K,), means (P, K, D), covariances (P, K, D, D))``, or an object
        with these attributes (e.g. a :class:`TensorGMMFitResult`). Default:
        time-based initialisation, the samples split into ``K`` equal
        consecutive bins of sample indices, per-demonstration bin means and
        covariances (regularised as in the M-step), equal priors.

    Returns
    -------
    result : TensorGMMFitResult
        ``objective[k]`` (monitored) and ``log_likelihood[k]``
        (``(1/M) sum_n log sum_i pi_i prod_j N(...)``, per time step, summed
        over demonstrations) after ``k`` M-steps; entry 0 at the initial
        parameters.

    Raises
    ------
    ValueError
        Invalid input, or a degenerate fit (the message says what to change).

    Warns
    -----
    ConvergenceWarning
        If ``tol > 0`` and the objective's gain is still >= ``tol`` after
        ``max_iter`` iterations.
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 3:
        raise ValueError(f"data must be a 3-D array of shape (P, M, D), got shape {data.shape}")
    n_demos, n_samples, n_features = data.shape
    if n_demos < 1 or n_samples < 1 or n_features < 1:
        raise ValueError(f"data must have P, M, D >= 1, got shape {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("data contains NaN or inf values")
    if int(n_components) != n_components or n_components < 1:
        raise ValueError(f"n_components must be an integer >= 1, got {n_components!r}")
    n_components = int(n_components)
    if n_components > n_samples:
        raise FitError(
            f"more components ({n_components}) than time steps ({n_samples}): "
            "decrease n_components or add data"
        )
    _check_fit_parameters(max_iter, tol, reg_covar)
    if init is None:
        priors, means, covariances = _time_based_initialisation(data, n_components, reg_covar)
    else:
        priors, means, covariances = _tensor_init_arrays(init, data.shape, n_components)
    result = _run_em(
        data, priors, means, covariances, max_iter=int(max_iter), tol=tol, reg_covar=reg_covar
    )
    _warn_if_not_converged(result, int(max_iter), tol, "fit_tensor_gmm")
    return TensorGMMFitResult(
        priors=result.priors,
        means=result.means,
        covariances=result.covariances,
        objective=result.objective,
        log_likelihood=result.log_likelihood,
        n_iter=result.n_iter,
        converged=result.converged,
    )
