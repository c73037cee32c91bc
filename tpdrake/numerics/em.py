"""The EM loop of the Gaussian mixture fits: E- and M-steps of the tensor (shared-prior) EM.

One EM core serves both fits of :mod:`tpdrake.numerics.gmm`: an ordinary GMM
is the tensor GMM of Eq. 5-10 with ``P = 1`` frame. The numerical steps are
small pure functions in the style of ``sklearn.mixture`` (:func:`m_step`,
:func:`estimate_weighted_log_prob`, ...); the loop (:func:`run_em`) keeps its
work buffers across iterations. The E-step works in the log domain (a product
of ``P`` Gaussians underflows), with the Cholesky factors and their inverses
computed once per iteration (:mod:`tpdrake.numerics.linalg`).

Two covariance regularisations (``covariance_prior``): ``"map"``, the EM of a
maximum a posteriori objective (:func:`run_em`), and ``"additive"``, PbDlib's
``EM_tensorGMM`` (``+ reg I`` on every covariance, its stopping rule).
A fit whose covariances become singular raises :class:`FitError` telling what
to change; nothing here returns NaN. The loop, its steps and the buffers they
share belong together here; the settings, the result and the errors of a fit
are :mod:`tpdrake.numerics.em_settings`'s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tpdrake.numerics.em_settings import EMResult, FitError
from tpdrake.numerics.linalg import (
    LOG_2PI,
    compute_cholesky,
    compute_precision_cholesky,
    log_det_cholesky,
    log_priors,
    squared_mahalanobis,
)

__all__ = [
    "compute_residuals",
    "e_step",
    "estimate_weighted_log_prob",
    "m_step",
    "run_em",
]

# Added to the responsibility sums as in sklearn.mixture, so that a component
# that lost all its datapoints gets finite (if useless) parameters.
_NK_FLOOR = 10.0 * np.finfo(float).eps
# Responsibilities below this are flushed to 0 (see e_step).
_RESPONSIBILITY_FLOOR = 1e-200

_DEGENERATE_ADVICE = (
    "decrease n_components or increase reg_covar (the scenario's trajectory.* for the "
    "demonstrations' tensor GMM, task_model.* for step 3; --set overrides them), or scale the data"
)


def compute_residuals(
    data_t: np.ndarray, means: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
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


def estimate_weighted_log_prob(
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
        ``x - mu`` (see :func:`compute_residuals`).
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
    mahalanobis = squared_mahalanobis(precisions_cholesky.swapaxes(-1, -2), residuals, scratch)
    constants = log_priors - 0.5 * (n_frames * n_features * LOG_2PI + log_det.sum(axis=0))
    mahalanobis *= -0.5
    mahalanobis += constants[:, None]
    return mahalanobis


def e_step(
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
        the M-step's arithmetic.
    """
    weighted = estimate_weighted_log_prob(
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
    covariance, with ``c = reg_covar M / K``, over ``M`` (see :func:`run_em`).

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
    # compute_precision_cholesky made it (one BLAS call, cheaper than an einsum)
    inverse = precisions_cholesky.swapaxes(-1, -2)
    squares = float(np.vdot(inverse, inverse))
    return -0.5 * reg_covar / n_components * squares


def m_step(
    data_t: np.ndarray,
    responsibilities: np.ndarray,
    reg_covar: float,
    workspace: _Workspace | None = None,
    *,
    covariance_prior: str = "map",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""M-step (Eq. 8-10): priors, per-frame means and covariances from responsibilities.

    The MAP M-step of :func:`run_em` (``covariance_prior="map"``): component
    ``i``, holding :math:`N_i = \sum_n \gamma_{n,i}` of the ``M`` datapoints,
    gets :math:`\Sigma_i^j = S_i^j + r \frac{M}{K N_i} I` with :math:`S_i^j`
    the weighted covariance about the new mean and ``r = reg_covar``: ``r I``
    for a component that holds its equal share ``M / K``, more for a smaller
    one. PbDlib's M-step (``"additive"``): :math:`S_i^j + r I` whatever
    :math:`N_i`. Covariances are accumulated from the residuals about the new means (two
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
    covariance_prior : {"map", "additive"}

    Returns
    -------
    priors : array, shape (K,)
    means : array, shape (P, K, D)
    covariances : array, shape (P, K, D, D)
        Symmetric up to round-off (the Cholesky factorisation reads the lower
        triangle; :func:`run_em` symmetrises the covariances it returns).
        Positive-definiteness is checked by the caller's Cholesky.
    residuals : array, shape (P, K, D, M)
        ``data - means`` (see :func:`compute_residuals`).
    """
    n_components, n_samples = responsibilities.shape
    nk = responsibilities.sum(axis=1) + _NK_FLOOR
    means = np.matmul(data_t, responsibilities.T).swapaxes(-1, -2) / nk[:, None]
    if workspace is None:
        residuals, scratch = compute_residuals(data_t, means), None
        identity = np.eye(data_t.shape[1])
    else:
        residuals, scratch = _residuals_by_product(workspace, means), workspace.scratch
        identity = workspace.identity
    weighted = np.multiply(residuals, responsibilities[None, :, None, :], out=scratch)
    covariances = np.matmul(weighted, residuals.swapaxes(-1, -2))
    covariances /= nk[None, :, None, None]
    if covariance_prior == "additive":
        covariances += reg_covar * identity
    else:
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
    """:func:`compute_residuals` as one batched matrix product, bit for bit the same.

    ``[I | -mu] [x; 1]`` adds to ``x_d`` only exact zeros and ``-mu_d``, so
    every entry is the correctly rounded ``x_d - mu_d``, as the subtraction
    gives, faster (numpy's broadcast subtraction over the components is slow;
    one BLAS call is not; the benchmarks are in the docs).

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
        cholesky = compute_cholesky(covariances)
    except np.linalg.LinAlgError:
        raise FitError(
            f"fitting the mixture failed {when}: some components have a singular (ill-defined) "
            f"covariance, the Cholesky factorisation failed; {_DEGENERATE_ADVICE}"
        ) from None
    return _Factors(cholesky, compute_precision_cholesky(cholesky), log_det_cholesky(cholesky))


def run_em(
    data: np.ndarray,
    priors: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    *,
    max_iter: int,
    tol: float,
    reg_covar: float,
    covariance_prior: str = "map",
    min_iter: int = 0,
) -> EMResult:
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
        Threshold of the stopping rule (see the notes); ``tol = 0`` runs all
        ``max_iter`` iterations.
    reg_covar : float
    covariance_prior : {"map", "additive"}
        The M-step's regularisation and the stopping rule (see the notes).
    min_iter : int
        The rule cannot stop the fit before M-step ``min_iter + 1``.

    Returns
    -------
    result : EMResult
        ``objective[0]`` and ``log_likelihood[0]`` at the initial parameters,
        entry ``k`` after ``k`` M-steps; the returned parameters are those of
        the last entry.

    Notes
    -----
    ``"map"``: EM for the maximum a posteriori estimate under the prior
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
    :math:`S_i^j + \frac{c}{N_i} I` (:func:`m_step`). So the objective never
    decreases (to round-off) and the fit converges to one of its stationary
    points. It stops after M-step ``k > min_iter`` when the objective's gain
    ``objective[k] - objective[k-1]`` is below ``tol``.

    ``"additive"``: PbDlib's ``EM_tensorGMM``. The M-step adds ``r I`` to every
    covariance whatever its share of the data; that is the MAP M-step only
    when every :math:`N_i = M / K`, otherwise it maximises no fixed
    objective, and the log-likelihood can go down as well as up (for
    ``r = 0`` both are plain EM). The objective recorded is the
    log-likelihood. PbDlib's stopping rule, as its loop orders it: iteration
    ``n`` computes the log-likelihood of the current parameters, ``LL(n)``
    (``log_likelihood[n - 1]`` here), then runs M-step ``n``, and stops when
    ``n > nbMinSteps`` and ``LL(n) - LL(n-1) < maxDiffLL`` or ``n =
    nbMaxSteps - 1``: it runs one M-step more than the gain it tests.
    """
    data_t = np.ascontiguousarray(np.swapaxes(data, -1, -2))
    workspace = _Workspace.allocate(data_t, priors.size)
    additive = covariance_prior == "additive"
    factors = _factorise_for_fit(covariances, "at the initial parameters")
    log_likelihood, responsibilities = e_step(
        compute_residuals(data_t, means, out=workspace.residuals),
        log_priors(priors),
        factors.precisions_cholesky,
        factors.log_det,
        workspace.scratch,
    )
    log_likelihoods = [log_likelihood]
    objectives = [log_likelihood + _log_prior(factors, reg_covar, additive)]
    converged = False
    for iteration in range(1, max_iter + 1):
        priors, means, covariances, residuals = m_step(
            data_t, responsibilities, reg_covar, workspace, covariance_prior=covariance_prior
        )
        factors = _factorise_for_fit(covariances, f"at EM iteration {iteration}")
        log_likelihood, responsibilities = e_step(
            residuals,
            np.log(priors),  # > 0: the M-step floors the responsibility sums
            factors.precisions_cholesky,
            factors.log_det,
            workspace.scratch,
        )
        log_likelihoods.append(log_likelihood)
        objectives.append(log_likelihood + _log_prior(factors, reg_covar, additive))
        if tol > 0 and iteration > min_iter:
            if additive:
                # PbDlib tests the gain of the previous iteration (see the notes)
                stop = iteration >= 2 and objectives[-2] - objectives[-3] < tol
            else:
                stop = objectives[-1] - objectives[-2] < tol
            if stop:
                converged = True
                break
    covariances = 0.5 * (covariances + np.swapaxes(covariances, -1, -2))
    return EMResult(
        priors,
        means,
        covariances,
        np.array(objectives),
        np.array(log_likelihoods),
        len(objectives) - 1,
        converged,
    )


def _log_prior(factors: _Factors, reg_covar: float, additive: bool) -> float:
    """The per-datapoint log-prior of the monitored objective (0 for the additive M-step)."""
    if additive:
        return 0.0
    return _log_prior_per_datapoint(factors.precisions_cholesky, reg_covar)
