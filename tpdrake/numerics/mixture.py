"""The Gaussian mixture: densities, regression (GMR), conditioning, marginals, sampling.

:class:`GaussianMixture` is an immutable mixture whose components are one
batch :class:`~tpdrake.numerics.gaussian.Gaussian`: GMR (Eq. 15-17, with the
normalisation of the weights that Eq. 17 omits) and :meth:`GaussianMixture.condition`
are built on the components' :meth:`~tpdrake.numerics.gaussian.Gaussian.regression`
and their input marginals, the densities on the one Mahalanobis helper
(:func:`~tpdrake.numerics.linalg.squared_mahalanobis`). Fitting lives in
:mod:`tpdrake.numerics.gmm`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from tpdrake.numerics.em import compute_residuals, estimate_weighted_log_prob
from tpdrake.numerics.gaussian import Gaussian
from tpdrake.numerics.linalg import (
    LOG_2PI,
    check_generator,
    check_points,
    log_priors,
    logsumexp,
    read_only,
    squared_mahalanobis,
)

__all__ = ["GaussianMixture"]

_PRIOR_SUM_TOL = 1e-6
_SYMMETRY_RTOL = 1e-8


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
    The arrays are stored as read-only copies; ``components`` holds them as
    one batch :class:`~tpdrake.numerics.gaussian.Gaussian` of shape (K,). The
    Cholesky factors, their inverses and the log-determinants are computed
    once here; the GMR quantities of :meth:`predict` and :meth:`condition`
    once per tuple of input dimensions, from the components'
    :meth:`~tpdrake.numerics.gaussian.Gaussian.regression`.
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    components: Gaussian = field(init=False, repr=False)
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
        components = Gaussian(means, covariances, name="covariances")
        set_attribute = object.__setattr__
        set_attribute(self, "priors", read_only(priors))
        set_attribute(self, "means", components.mean)
        set_attribute(self, "covariances", components.covariance)
        set_attribute(self, "components", components)
        set_attribute(self, "_cholesky", components.cholesky)
        set_attribute(self, "_precisions_cholesky", components.precision_cholesky)
        set_attribute(self, "_log_det", components.log_det)
        set_attribute(self, "_log_priors", read_only(log_priors(priors)))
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
        X = check_points(X, self.n_features)
        residuals = compute_residuals(np.ascontiguousarray(X.T)[None], self.means[None])
        return estimate_weighted_log_prob(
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
        return logsumexp(self.log_component_densities(X), axis=1)

    def _regression(self, input_dims: Sequence[int]) -> tuple[tuple[int, ...], _Regression]:
        """Cached GMR quantities for ``input_dims`` (computed on first use)."""
        key = tuple(int(d) for d in input_dims)
        cached = self._regressions.get(key)
        if cached is not None:
            return key, cached
        conditional = self.components.regression(key)  # checks the dimensions
        inputs = conditional.inputs
        n_in, n_components = len(key), self.n_components
        log_weight_offsets = self._log_priors - 0.5 * inputs.log_det - 0.5 * n_in * LOG_2PI
        regression = _Regression(
            output_dims=conditional.output_dims,
            means_in=inputs.mean,
            means_out=conditional.means_out,
            whitening_in=inputs.whitening,
            log_weight_offsets=read_only(log_weight_offsets[:, None]),
            regression_t=conditional.coefficients,
            stacked=read_only(
                np.concatenate(
                    [
                        conditional.means_out,
                        conditional.coefficients.reshape(n_components * n_in, -1),
                    ]
                )
            ),
            conditional_covariances=conditional.covariance,
        )
        self._regressions[key] = regression
        return key, regression

    @staticmethod
    def _gmr(
        regression: _Regression, X: np.ndarray, mode: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """GMR weights and conditional means for queries.

        Features-first internally, so that the loops run over the queries.

        Parameters
        ----------
        regression : _Regression
        X : array, shape (N, D_in)
        mode : bool
            Combine the components' conditional means with the one-hot
            weights of the most responsible component instead of ``h_i``
            (see :meth:`predict_mode`).

        Returns
        -------
        weights : array, shape (K, N)
            ``h_i(x_n)`` at ``[i, n]``; every column sums to 1.
        mean : array, shape (N, D_out)
        """
        n_components, n_in = regression.means_in.shape
        diff = X.T[None, :, :] - regression.means_in[:, :, None]  # (K, D_in, N)
        log_weights = regression.log_weight_offsets - 0.5 * squared_mahalanobis(
            regression.whitening_in[None], diff[None]
        )
        log_weights -= log_weights.max(axis=0)
        weights = np.exp(log_weights, out=log_weights)
        weights /= weights.sum(axis=0)
        if mode:
            # The same product with one-hot weights: where one component holds
            # all the responsibility (K = 1) the mode is the mean bit for bit.
            chosen = np.argmax(weights, axis=0)
            weights = np.zeros_like(weights)
            weights[chosen, np.arange(X.shape[0])] = 1.0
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
        X = check_points(X, regression.means_in.shape[1])
        return self._gmr(regression, X)[1]

    def predict_mode(self, input_dims: Sequence[int], X: Any) -> np.ndarray:
        r"""The most responsible component's conditional mean of the output dims given the inputs.

        .. math::

            \hat{x}_O = \mu_{O,j} + \Sigma_{OI,j} \Sigma_{II,j}^{-1} (x_I - \mu_{I,j}),
            \qquad j = \arg\max_i h_i(x_I)

        with :math:`h_i` and the regression of :meth:`predict` (ties go to the
        lower index): the mean of the conditional mixture's component of
        largest weight, one of the component regressions GMR averages.

        Parameters
        ----------
        input_dims : sequence of int, length D_in
        X : array, shape (N, D_in)

        Returns
        -------
        mean : array, shape (N, D_out)
            Output dims in increasing order, as :meth:`predict`.
        """
        _, regression = self._regression(input_dims)
        X = check_points(X, regression.means_in.shape[1])
        return self._gmr(regression, X, mode=True)[1]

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
        key, regression = self._regression(input_dims)
        x = np.asarray(x, dtype=float)
        n_in = regression.means_in.shape[1]
        if x.shape != (n_in,):
            raise ValueError(f"x must have shape ({n_in},), got shape {x.shape}")
        x = check_points(x[None], n_in, "x")
        weights, _ = self._gmr(regression, x)
        conditional = self.components.condition(key, x)  # x: (1, D_in), one point per component
        return GaussianMixture(weights[:, 0], conditional.mean[:, 0], conditional.covariance)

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
        marginal = self.components.marginal(dims)
        return GaussianMixture(self.priors, marginal.mean, marginal.covariance)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` independent samples.

        Parameters
        ----------
        n : int
            Number of samples, >= 0.
        rng : numpy.random.Generator
            Source of randomness (required: see :func:`tpdrake.numerics.gmm.fit_gmm`).

        Returns
        -------
        samples : array, shape (n, D)
            In random component order.
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        generator = check_generator(rng, "GaussianMixture.sample")
        n = int(n)
        components = generator.choice(self.n_components, size=n, p=self.priors)
        standard = generator.standard_normal((n, self.n_features))
        samples = np.empty((n, self.n_features))
        for k in range(self.n_components):
            selected = components == k
            samples[selected] = self.means[k] + standard[selected] @ self._cholesky[k].T
        return samples
