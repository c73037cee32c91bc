r"""The single-Gaussian type: density, marginal and conditional, on which every regression is built.

:class:`Gaussian` holds a mean and a covariance, or a batch of them (the
components of a mixture, or one Gaussian per query), with cached Cholesky
factors. Its :meth:`Gaussian.condition` is the one definition of the Gaussian
conditional

.. math::

    p(x_O \mid x_I) = \mathcal{N}\left(\mu_O + \Sigma_{OI} \Sigma_{II}^{-1} (x_I - \mu_I),\;
        \Sigma_{OO} - \Sigma_{OI} \Sigma_{II}^{-1} \Sigma_{IO}\right),

which Gaussian mixture regression (:class:`tpdrake.numerics.mixture.GaussianMixture`),
the elitist regression and its predictive covariance
(:mod:`tpdrake.numerics.elitist`) all use, as gmr builds ``GMM.condition`` on
``MVN.condition``. No covariance is inverted: every solve uses a Cholesky
factor (:mod:`tpdrake.numerics.linalg`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from tpdrake.numerics.linalg import (
    LOG_2PI,
    cholesky_or_raise,
    compute_precision_cholesky,
    log_det_cholesky,
    read_only,
    squared_mahalanobis,
)

__all__ = ["Conditional", "Gaussian", "Regression"]


class Conditional(NamedTuple):
    """The Gaussian conditional of :meth:`Gaussian.condition`.

    Attributes
    ----------
    mean : array, shape (..., N, D_out) or (D_out,)
        Conditional means, one per query point.
    covariance : array, shape (..., D_out, D_out)
        The conditional covariance (the same for every query point).
    """

    mean: np.ndarray
    covariance: np.ndarray


class Regression(NamedTuple):
    """The linear map of a Gaussian conditional (:meth:`Gaussian.regression`).

    Attributes
    ----------
    output_dims : array of int, shape (D_out,)
        Every dimension not in the inputs, in increasing order.
    inputs : Gaussian
        The marginal over the input dimensions (its Cholesky factors, whitening
        and log-determinants weigh the components of a mixture).
    means_out : array, shape (..., D_out)
    coefficients : array, shape (..., D_in, D_out)
        ``Sigma_II^{-1} Sigma_IO``: the conditional mean at ``x`` is
        ``means_out + (x - mu_I) @ coefficients``.
    covariance : array, shape (..., D_out, D_out)
        ``Sigma_OO - Sigma_OI Sigma_II^{-1} Sigma_IO``, symmetrised.
    """

    output_dims: np.ndarray
    inputs: Gaussian
    means_out: np.ndarray
    coefficients: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True, eq=False)
class Gaussian:
    r"""A Gaussian :math:`\mathcal{N}(\mu, \Sigma)`, or a batch, with cached Cholesky factors.

    Parameters
    ----------
    mean : array, shape (..., D)
    covariance : array, shape (..., D, D)
        Symmetric; its leading (batch) shape matches the mean's. Positive
        semi-definite is enough to hold it: the Cholesky factor is computed on
        first use (densities, distances), and conditioning factorises only the
        input block, so the Gaussian of a few points in many dimensions can be
        conditioned on a regularised block.
    name : str
        How error messages call the covariance.

    Raises
    ------
    ValueError
        Wrong shapes or non-finite values; a covariance that is not positive
        definite where its factor is needed.

    Notes
    -----
    The arrays are stored as read-only copies.
    """

    mean: np.ndarray
    covariance: np.ndarray
    name: str = field(default="covariance", repr=False)

    def __post_init__(self) -> None:
        mean = np.array(self.mean, dtype=float)
        covariance = np.array(self.covariance, dtype=float)
        if mean.ndim < 1 or mean.shape[-1] < 1:
            raise ValueError(f"mean must have shape (..., D) with D >= 1, got {mean.shape}")
        expected = mean.shape + mean.shape[-1:]
        if covariance.shape != expected:
            raise ValueError(
                f"{self.name} must have shape {expected} for a mean of shape {mean.shape}, "
                f"got {covariance.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(covariance))):
            raise ValueError(f"mean or {self.name} contains NaN or inf values")
        object.__setattr__(self, "mean", read_only(mean))
        object.__setattr__(self, "covariance", read_only(covariance))

    @property
    def n_features(self) -> int:
        """Dimension ``D``."""
        return self.mean.shape[-1]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading shape of a batch of Gaussians, ``()`` for one."""
        return self.mean.shape[:-1]

    @cached_property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factors ``L``, shape (..., D, D) (read-only)."""
        return read_only(cholesky_or_raise(self.covariance, self.name))

    @cached_property
    def precision_cholesky(self) -> np.ndarray:
        """``U = L^{-T}``, shape (..., D, D): ``U U^T = Sigma^{-1}`` (read-only)."""
        return read_only(compute_precision_cholesky(self.cholesky))

    @cached_property
    def whitening(self) -> np.ndarray:
        """``L^{-1} = U^T``, shape (..., D, D), contiguous (read-only)."""
        return read_only(np.ascontiguousarray(np.swapaxes(self.precision_cholesky, -1, -2)))

    @cached_property
    def log_det(self) -> np.ndarray:
        """``log det Sigma``, shape (...) (read-only)."""
        return read_only(np.asarray(log_det_cholesky(self.cholesky)))

    def _dims(self, dims: Sequence[int], what: str) -> np.ndarray:
        array = np.array([int(d) for d in dims], dtype=int)
        if array.size == 0 or np.unique(array).size != array.size:
            raise ValueError(f"{what} must be non-empty and without repeats, got {list(dims)}")
        if array.min() < 0 or array.max() >= self.n_features:
            raise ValueError(f"{what} must lie in [0, {self.n_features}), got {list(dims)}")
        return array

    def marginal(self, dims: Sequence[int]) -> Gaussian:
        """The marginal over ``dims`` (in the order given).

        Parameters
        ----------
        dims : sequence of int, length D_sub
            Distinct dimensions in ``[0, D)``.

        Returns
        -------
        marginal : Gaussian
            Mean (..., D_sub), covariance (..., D_sub, D_sub).
        """
        index = self._dims(dims, "dims")
        return Gaussian(
            self.mean[..., index],
            self.covariance[..., index, :][..., :, index],
            name=f"marginal {self.name}",
        )

    def squared_mahalanobis(self, X: Any) -> np.ndarray:
        """Squared Mahalanobis distances ``(x - mu)^T Sigma^{-1} (x - mu)``.

        Parameters
        ----------
        X : array, shape (..., N, D)
            Points; the leading shape broadcasts with the batch shape.

        Returns
        -------
        squared : array, shape (..., N)
        """
        X = np.asarray(X, dtype=float)
        residuals = np.swapaxes(X, -1, -2) - self.mean[..., :, None]  # (..., D, N)
        shape = residuals.shape[:-2]
        n_features, n_points = residuals.shape[-2:]
        whitening = np.broadcast_to(self.whitening, (*shape, n_features, n_features))
        squared = squared_mahalanobis(
            whitening.reshape(1, -1, n_features, n_features),
            residuals.reshape(1, -1, n_features, n_points),
        )
        return squared.reshape((*shape, n_points))

    def log_density(self, X: Any) -> np.ndarray:
        """Log density ``log N(x | mu, Sigma)``.

        Parameters
        ----------
        X : array, shape (..., N, D)

        Returns
        -------
        log_density : array, shape (..., N)
        """
        squared = self.squared_mahalanobis(X)
        return -0.5 * (self.n_features * LOG_2PI + self.log_det[..., None] + squared)

    def regression(self, input_dims: Sequence[int]) -> Regression:
        """The linear map of the conditional on ``input_dims`` (for many query points).

        ``Sigma_II^{-1} Sigma_IO = U U^T Sigma_IO`` with the precision Cholesky
        factor of the input marginal, and the Schur complement from the same
        whitened block ``L_II^{-1} Sigma_IO``.

        Parameters
        ----------
        input_dims : sequence of int, length D_in
            Observed dimensions; at least one dimension must remain.

        Returns
        -------
        Regression
        """
        index_in = self._dims(input_dims, "input_dims")
        output_dims = np.setdiff1d(np.arange(self.n_features), index_in)
        if output_dims.size == 0:
            raise ValueError("input_dims covers every dimension: nothing left to predict")
        covariance = self.covariance
        inputs = Gaussian(
            np.ascontiguousarray(self.mean[..., index_in]),
            covariance[..., index_in, :][..., :, index_in],
            name=f"input marginal {self.name}",
        )
        cov_in_out = covariance[..., index_in, :][..., :, output_dims]
        cov_out = covariance[..., output_dims, :][..., :, output_dims]
        precisions_cholesky_in = inputs.precision_cholesky
        # whitened = L_II^{-1} Sigma_IO; Sigma_II^{-1} Sigma_IO = U_II whitened.
        whitened = np.matmul(np.swapaxes(precisions_cholesky_in, -1, -2), cov_in_out)
        coefficients = np.matmul(precisions_cholesky_in, whitened)
        conditional = cov_out - np.matmul(np.swapaxes(whitened, -1, -2), whitened)
        conditional = 0.5 * (conditional + np.swapaxes(conditional, -1, -2))
        return Regression(
            output_dims=read_only(output_dims),
            inputs=inputs,
            means_out=read_only(np.ascontiguousarray(self.mean[..., output_dims])),
            coefficients=read_only(coefficients),
            covariance=read_only(conditional),
        )

    def condition(self, input_dims: Sequence[int], x: Any) -> Conditional:
        r"""The conditional :math:`p(x_O \mid x_I = x)` over the other dimensions.

        Parameters
        ----------
        input_dims : sequence of int, length D_in
            Observed dimensions; column ``c`` of ``x`` is dimension ``input_dims[c]``.
        x : array, shape (D_in,) or (..., N, D_in)
            One query point (of one Gaussian), or many (their leading shape
            broadcasts with the batch shape).

        Returns
        -------
        Conditional
            Means (D_out,) for one point, (..., N, D_out) for many, and the
            covariance (..., D_out, D_out); output dims in increasing order.

        Notes
        -----
        Many points go through :meth:`regression`: the regression matrix is
        formed once and applied to every point. One point of one Gaussian is
        solved directly, ``mu_O + Sigma_OI (Sigma_II^{-1} (x - mu_I))`` with a
        LAPACK Cholesky solve (``potrf``/``potrs``), which costs less than the
        matrix for a single query; the two agree to round-off.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim == 1 and not self.batch_shape:
            return self._condition_one(input_dims, x)
        regression = self.regression(input_dims)
        if x.ndim < 2 or x.shape[-1] != regression.inputs.n_features:
            raise ValueError(
                f"x must have shape (..., N, {regression.inputs.n_features}), got {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("x contains NaN or inf values")
        offsets = x - regression.inputs.mean[..., None, :]
        mean = regression.means_out[..., None, :] + np.matmul(offsets, regression.coefficients)
        return Conditional(mean, regression.covariance)

    def _condition_one(self, input_dims: Sequence[int], x: np.ndarray) -> Conditional:
        """:meth:`condition` for one point of one Gaussian, by Cholesky solves."""
        # scipy is loaded on first use: the scenario schema imports the numerics'
        # registries, and the CLI's parser must start without scipy
        from scipy.linalg import LinAlgError, cho_factor, cho_solve

        index_in = self._dims(input_dims, "input_dims")
        if x.shape != (index_in.size,) or not np.all(np.isfinite(x)):
            raise ValueError(f"x must be {index_in.size} finite values, got shape {x.shape}")
        output_dims = np.setdiff1d(np.arange(self.n_features), index_in)
        if output_dims.size == 0:
            raise ValueError("input_dims covers every dimension: nothing left to predict")
        covariance = self.covariance
        # C-ordered blocks, as products give them (fancy indexing returns them
        # transposed, and a matrix-vector product rounds differently on each layout)
        cov_in = np.ascontiguousarray(covariance[index_in, :][:, index_in])
        cov_out_in = np.ascontiguousarray(covariance[output_dims, :][:, index_in])
        try:
            factor = cho_factor(cov_in, lower=True)
        except LinAlgError:
            raise ValueError(
                f"the input block of {self.name} is not symmetric positive-definite (its "
                "Cholesky factorisation failed)"
            ) from None
        mean = self.mean[output_dims] + cov_out_in @ cho_solve(factor, x - self.mean[index_in])
        cov_in_out = covariance[index_in, :][:, output_dims]
        conditional = covariance[output_dims, :][:, output_dims] - cov_out_in @ cho_solve(
            factor, cov_in_out
        )
        return Conditional(mean, 0.5 * (conditional + conditional.T))
