"""What the EM fits take and give besides their arrays: settings, their checks, result, errors.

The settings every fit of :mod:`tpdrake.numerics.gmm` checks before its EM
runs (:data:`COVARIANCE_PRIORS`, :func:`check_fit_parameters`), the result
of the loop (:class:`EMResult`, :func:`tpdrake.numerics.em.run_em`), and
what a fit reports when it fails (:class:`FitError`) or stops at
``max_iter`` (:class:`ConvergenceWarning`).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from tpdrake.errors import UserError

__all__ = [
    "COVARIANCE_PRIORS",
    "ConvergenceWarning",
    "EMResult",
    "FitError",
    "check_fit_parameters",
    "warn_if_not_converged",
]

COVARIANCE_PRIORS = ("map", "additive")
"""Covariance regularisations of the EM: the MAP prior (default) or PbDlib's ``+ reg I``."""


class FitError(UserError, ValueError):
    """A mixture that cannot be fitted to the data given (degenerate, or more components
    than datapoints): the data or the settings must change, the message says how."""


class ConvergenceWarning(UserWarning):
    """EM stopped at ``max_iter`` before the objective's gain fell below ``tol``."""


def check_fit_parameters(
    max_iter: int,
    tol: float,
    reg_covar: float,
    covariance_prior: str = "map",
    min_iter: int = 0,
) -> None:
    """Raise a ValueError naming the first invalid EM setting."""
    if covariance_prior not in COVARIANCE_PRIORS:
        raise ValueError(
            f"covariance_prior is {covariance_prior!r}; use one of {', '.join(COVARIANCE_PRIORS)}"
        )
    if int(min_iter) != min_iter or min_iter < 0:
        raise ValueError(f"min_iter must be a non-negative integer, got {min_iter!r}")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be finite and >= 0, got {tol!r}")
    if not np.isfinite(reg_covar) or reg_covar < 0:
        raise ValueError(f"reg_covar must be finite and >= 0, got {reg_covar!r}")


class EMResult(NamedTuple):
    priors: np.ndarray  # (K,)
    means: np.ndarray  # (P, K, D)
    covariances: np.ndarray  # (P, K, D, D)
    objective: np.ndarray  # (n_iter + 1,), the monitored, penalised objective
    log_likelihood: np.ndarray  # (n_iter + 1,)
    n_iter: int
    converged: bool


def warn_if_not_converged(result: EMResult, max_iter: int, tol: float, name: str) -> None:
    if tol > 0 and not result.converged:
        warnings.warn(
            f"{name} did not converge: the EM objective's gain was still >= tol={tol:g} "
            f"after max_iter={max_iter} iterations; increase max_iter or tol",
            ConvergenceWarning,
            stacklevel=3,
        )
