"""The public entry of the Gaussian mixture numerics: the two EM fits and the mixture they return.

Import from here: ``tpdrake.numerics.gmm.GaussianMixture``, :func:`fit_gmm`
and :func:`fit_tensor_gmm` are the documented API (Bruno, Calinon & Caldwell
2014, "Learning adaptive movements from demonstration and self-guided
exploration"):

* :class:`GaussianMixture` (defined in :mod:`tpdrake.numerics.mixture`), an
  immutable mixture with cached Cholesky factors, log densities, Gaussian
  mixture regression (GMR, Eq. 15-17), conditioning, marginals and sampling;
* :func:`fit_gmm`, expectation-maximisation (EM) on ``N`` datapoints with a
  k-means++ initialisation and restarts;
* :func:`fit_tensor_gmm`, the tensor GMM of Eq. 5-10: ``P`` demonstrations
  (frames) share the priors and the responsibilities, each has its own means
  and covariances.

Both fits run the same EM core (:mod:`tpdrake.numerics.em`): an ordinary GMM
is the tensor GMM with ``P = 1``. ``K`` components, ``D`` features, ``N``
datapoints (``M`` time steps and ``P`` demonstrations for the tensor GMM).

A fit whose covariances become singular raises :class:`FitError` telling
what to change; nothing here returns NaN. By default (``covariance_prior="map"``)
EM with ``reg_covar > 0`` is the EM of a maximum a posteriori objective (a
prior on the covariances whose M-step adds ``reg_covar I`` to a component
holding its equal share of the data, see :func:`fit_gmm`); a fit stops when
that objective's gain drops below ``tol``, or warns with
:class:`ConvergenceWarning` at ``max_iter``. ``covariance_prior="additive"``
is PbDlib's ``EM_tensorGMM`` exactly (see :func:`fit_tensor_gmm`).
Randomness comes only from a ``numpy.random.Generator`` passed by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tpdrake.numerics.em import m_step, run_em
from tpdrake.numerics.em_settings import (
    COVARIANCE_PRIORS,
    ConvergenceWarning,
    EMResult,
    FitError,
    check_fit_parameters,
    warn_if_not_converged,
)
from tpdrake.numerics.initialisation import (
    hard_responsibilities,
    kmeans_labels,
    time_based_initialisation,
)
from tpdrake.numerics.linalg import check_data_matrix, check_generator, read_only
from tpdrake.numerics.mixture import GaussianMixture

__all__ = [
    "COVARIANCE_PRIORS",
    "ConvergenceWarning",
    "FitError",
    "GMMFitResult",
    "GaussianMixture",
    "TensorGMMFitResult",
    "fit_gmm",
    "fit_tensor_gmm",
]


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
        ``log_likelihood`` for ``reg_covar = 0`` and for
        ``covariance_prior="additive"``.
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
        ``reg_covar = 0`` and for ``covariance_prior="additive"`` (which
        maximises no fixed objective, see :func:`fit_tensor_gmm`).
    log_likelihood : array, shape (n_iter + 1,)
        ``(1/M) sum_n log sum_i pi_i prod_j N(xi_n^j | mu_i^j, Sigma_i^j)``: per
        time step, summed over demonstrations, at the same parameters. It may
        decrease by small amounts where ``reg_covar`` matters.
    n_iter : int
        Number of M-steps (``len(objective) - 1``).
    converged : bool
        Whether the fit stopped before ``max_iter`` because the stopping
        rule's gain fell below ``tol``. Always False for ``tol = 0``.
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
            object.__setattr__(self, name, read_only(np.array(getattr(self, name), dtype=float)))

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
    covariance_prior: str = "map",
    min_iter: int = 0,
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
    covariance_prior : {"map", "additive"}
        ``"map"`` (default): the MAP prior of the notes. ``"additive"``:
        ``reg_covar I`` added to every covariance and PbDlib's stopping rule,
        as :func:`fit_tensor_gmm` with ``P = 1`` (see there); the restart
        kept is then the one of the largest final log-likelihood.
    min_iter : int
        The stopping rule cannot stop the fit before M-step ``min_iter + 1``
        (PbDlib's ``nbMinSteps``; default 0).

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
    :func:`run_em`). Its M-step gives component ``i``, holding ``N_i`` of the
    ``N`` datapoints, ``Sigma_i = S_i + r N / (K N_i) I`` (``S_i`` the weighted
    covariance): ``r I`` at the equal share ``N_i = N / K``, more for smaller
    components; the E-step is the ordinary one. Its objective, the mean
    log-likelihood plus the log-prior over ``N``, is what ``tol`` is measured
    on and what ``objective`` records: it never decreases, and the fit runs
    until its gain is below ``tol``. Adding ``r I`` to every covariance
    whatever ``N_i`` (PbDlib, scikit-learn) maximises no fixed objective: the
    likelihood goes down as well as up, and a fit stopped at its first dip
    can end after a few iterations, far from convergence (the campaign
    errors of both are compared in the docs). For ``r = 0`` it is
    plain EM, identical to scikit-learn's. Initial parameters from a hard
    assignment get the same regularisation. The restart kept is the one with
    the largest final objective.
    """
    X = check_data_matrix(X)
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
    check_fit_parameters(max_iter, tol, reg_covar, covariance_prior, min_iter)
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
        generator = check_generator(rng, "fit_gmm without init")
        starts = []
        for _ in range(int(n_init)):
            labels = kmeans_labels(X, n_components, generator)
            responsibilities = hard_responsibilities(labels, n_components)
            starts.append(
                m_step(data_t, responsibilities, reg_covar, covariance_prior=covariance_prior)[:3]
            )

    best: EMResult | None = None
    for priors, means, covariances in starts:
        result = run_em(
            data,
            priors,
            means,
            covariances,
            max_iter=int(max_iter),
            tol=tol,
            reg_covar=reg_covar,
            covariance_prior=covariance_prior,
            min_iter=int(min_iter),
        )
        if best is None or result.objective[-1] > best.objective[-1]:
            best = result
    assert best is not None
    warn_if_not_converged(best, int(max_iter), tol, "fit_gmm")
    mixture = GaussianMixture(best.priors, best.means[0], best.covariances[0])
    return GMMFitResult(
        mixture=mixture,
        objective=read_only(best.objective),
        log_likelihood=read_only(best.log_likelihood),
        n_iter=best.n_iter,
        converged=best.converged,
    )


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
    covariance_prior: str = "map",
    min_iter: int = 0,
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
    covariance_prior : {"map", "additive"}
        ``"map"`` (default): the MAP prior of the notes of :func:`fit_gmm`.
        ``"additive"``: PbDlib's ``EM_tensorGMM`` (see the notes).
    min_iter : int
        The stopping rule cannot stop the fit before M-step ``min_iter + 1``
        (default 0).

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

    Notes
    -----
    ``covariance_prior="additive"`` is PbDlib's ``EM_tensorGMM`` (Calinon's
    MATLAB implementation of the paper's encoding), update for update: its
    M-step sets :math:`\pi_i = \frac{1}{M} \sum_n \gamma_{n,i}`,
    :math:`\mu_i^j` the responsibility-weighted mean and
    :math:`\Sigma_i^j = S_i^j + r I` (PbDlib's ``DataTmp * diag(GAMMA2(i,:))
    * DataTmp' + eye * diagRegFact``), and it stops as PbDlib does: after
    M-step ``n``, when ``n > min_iter`` and the mean log-likelihood gain of
    the previous iteration, ``log_likelihood[n-1] - log_likelihood[n-2]``, is
    below ``tol``, or at ``max_iter``. PbDlib's parameters are named there
    ``model.params_diagRegFact`` (``reg_covar``, 1e-8 by default there),
    ``model.params_maxDiffLL`` (``tol``, 1e-5), ``model.params_nbMinSteps``
    (``min_iter``, 5) and ``model.params_nbMaxSteps`` (``max_iter + 1``: it
    stops at iteration ``nbMaxSteps - 1`` at the latest, when that exceeds
    ``nbMinSteps``). PbDlib's ``LL`` history is ``log_likelihood[:-1]``: it
    records each iteration's log-likelihood before the M-step. ``objective``
    is the log-likelihood.
    Pass ``init`` for PbDlib's own initialisation (``init_tensorGMM_*``); the
    default here bins as described above, with ``reg_covar I`` added.

    The two differ where the components hold unequal shares of the data:
    ``"map"`` adds ``reg_covar M / (K N_i) I`` (more to a smaller component)
    and is the EM of a fixed objective, which never decreases and whose gain
    the stopping rule measures; ``"additive"`` adds ``reg_covar I`` to
    every component and maximises no fixed objective, so its log-likelihood
    can decrease (by amounts that grow with ``reg_covar``), and a fit
    stopped at a small or negative gain can end far from convergence. With
    ``reg_covar = 0`` both are plain EM.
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
    check_fit_parameters(max_iter, tol, reg_covar, covariance_prior, min_iter)
    if init is None:
        priors, means, covariances = time_based_initialisation(
            data, n_components, reg_covar, covariance_prior
        )
    else:
        priors, means, covariances = _tensor_init_arrays(init, data.shape, n_components)
    result = run_em(
        data,
        priors,
        means,
        covariances,
        max_iter=int(max_iter),
        tol=tol,
        reg_covar=reg_covar,
        covariance_prior=covariance_prior,
        min_iter=int(min_iter),
    )
    warn_if_not_converged(result, int(max_iter), tol, "fit_tensor_gmm")
    return TensorGMMFitResult(
        priors=result.priors,
        means=result.means,
        covariances=result.covariances,
        objective=result.objective,
        log_likelihood=result.log_likelihood,
        n_iter=result.n_iter,
        converged=result.converged,
    )
