"""DS-GMR trajectory models (paper II-C): the vector of Eq. 11 and the tensor-GMM encoding.

The datapoints ``xi_n = [t_n, y_n]`` of all P demonstrations, ``y`` the path
of the virtual attractor of a spring-damper (Eq. 1) that each demonstration
yields, are encoded by one tensor GMM with shared priors (Eq. 5-10), and each
demonstration becomes the vector ``x[t] = [mu_1, w_1, ..., mu_K, w_K]``
(Eq. 11) with ``w_i`` the scaled principal eigenvector of ``Sigma_i``.
Reproduction evaluates ``y(t)`` by GMR with time as input and integrates the
spring-damper (:meth:`TrajectoryModel.rollout`); the spring-damper, GMR in
time and the clock of the attractor's end are
:mod:`tpdrake.numerics.attractor`'s (imported from here too).

No Drake imports here.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tpdrake.numerics.attractor import END_OF_MOTION as END_OF_MOTION  # named from here too
from tpdrake.numerics.attractor import (
    SpringDamper,
    TimeGMR,
    attractor_clock,
    attractor_hold_time,
)
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.gmm import GaussianMixture, TensorGMMFitResult, fit_tensor_gmm


@dataclass(frozen=True, eq=False)
class TrajectoryModel:
    """One DS-GMR trajectory: shared priors, per-component means and principal vectors.

    Parameters
    ----------
    priors : array, shape (K,)
        The priors shared by all demonstrations (stored once).
    means : array, shape (K, D)
        Component means over ``[t, y]`` (D = 1 + n_dof).
    directions : array, shape (K, D)
        Principal vectors ``w_i = sqrt(lambda_max) v_max``, time component >= 0.
    reconstruction_covar : float
        ``sigma_rec``: the covariance is rebuilt as ``w w^T + sigma_rec I``.
    """

    priors: np.ndarray
    means: np.ndarray
    directions: np.ndarray
    reconstruction_covar: float = 1e-4

    def __post_init__(self) -> None:
        priors = np.array(self.priors, dtype=float)
        means = np.array(self.means, dtype=float)
        directions = np.array(self.directions, dtype=float)
        if priors.ndim != 1 or means.ndim != 2 or means.shape[0] != priors.size:
            raise ValueError(
                f"priors (K,) and means (K, D) do not fit: {priors.shape}, {means.shape}"
            )
        if directions.shape != means.shape:
            raise ValueError(f"directions must have shape {means.shape}, got {directions.shape}")
        if means.shape[1] < 2:
            raise ValueError("means must have D = 1 + n_dof >= 2 columns (time first)")
        for name, array in (("priors", priors), ("means", means), ("directions", directions)):
            if not np.all(np.isfinite(array)):
                raise ValueError(f"trajectory model {name} contain NaN or inf")
        if not self.reconstruction_covar > 0:
            raise ValueError("reconstruction_covar must be > 0")
        for array in (priors, means, directions):
            array.setflags(write=False)
        object.__setattr__(self, "priors", priors)
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "directions", directions)

    @property
    def n_components(self) -> int:
        """K."""
        return self.priors.size

    @property
    def n_dof(self) -> int:
        """Number of position dimensions (D - 1)."""
        return self.means.shape[1] - 1

    @property
    def vector_size(self) -> int:
        """N_t = 2 K D."""
        return 2 * self.means.size

    def to_vector(self) -> np.ndarray:
        """``x[t] = [mu_1, w_1, ..., mu_K, w_K]`` (Eq. 11), shape (2 K D,)."""
        return np.stack([self.means, self.directions], axis=1).reshape(-1)

    @classmethod
    def from_vector(
        cls, vector: np.ndarray, priors: np.ndarray, reconstruction_covar: float = 1e-4
    ) -> "TrajectoryModel":
        """Inverse of :meth:`to_vector`; ``vector`` has shape (2 K D,)."""
        priors = np.asarray(priors, dtype=float)
        vector = np.asarray(vector, dtype=float)
        n_components = priors.size
        if vector.ndim != 1 or vector.size % (2 * n_components) != 0:
            raise ValueError(
                f"a trajectory vector for K = {n_components} components must be 1-D with a "
                f"multiple of {2 * n_components} entries, got shape {vector.shape}"
            )
        pairs = vector.reshape(n_components, 2, -1)
        return cls(priors, pairs[:, 0], pairs[:, 1], reconstruction_covar)

    @cached_property
    def mixture(self) -> GaussianMixture:
        """The GMM over ``[t, y]`` with ``Sigma_i = w_i w_i^T + sigma_rec I``."""
        dim = self.means.shape[1]
        covariances = np.einsum("ki,kj->kij", self.directions, self.directions)
        covariances += self.reconstruction_covar * np.eye(dim)[None]
        return GaussianMixture(self.priors, self.means, covariances)

    @cached_property
    def time_gmr(self) -> TimeGMR:
        """Precomputed GMR in time for this model."""
        return TimeGMR(self.mixture)

    def attractor(self, times: np.ndarray) -> np.ndarray:
        """Attractor ``y(t)``, shape (T, n_dof), vectorised over all times."""
        return self.time_gmr(times)

    @property
    def last_mean_time(self) -> float:
        """``t_K``, the latest component mean time [s]: beyond it GMR is one component's line."""
        return float(self.means[:, 0].max())

    def attractor_clock(
        self, times: np.ndarray, hold_after: float | None, end_of_motion: str = "extrapolate"
    ) -> np.ndarray:
        """Model times at which the attractor is evaluated (:func:`attractor_clock`)."""
        return attractor_clock(times, hold_after, self.last_mean_time, end_of_motion)

    def attractor_hold_time(self, hold_after: float, end_of_motion: str = "extrapolate") -> float:
        """From when the attractor is constant [s] (:func:`attractor_hold_time`)."""
        return attractor_hold_time(hold_after, self.last_mean_time, end_of_motion)

    def rollout(
        self,
        spring_damper: SpringDamper,
        start: np.ndarray,
        duration: float,
        dt: float,
        hold_after: float | None = None,
        end_of_motion: str = "extrapolate",
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reproduce the trajectory from rest at ``start`` for ``duration`` seconds.

        The attractor is evaluated at each step start ``t_k = k dt`` and held
        over the step; the spring-damper is integrated exactly. After
        ``hold_after`` seconds (the end of the demonstrated motion) the
        attractor stays constant: GMR would otherwise extrapolate the last
        component's slope while the arm settles. ``end_of_motion`` says how
        it ends (:func:`attractor_clock`).

        Returns
        -------
        times : array, shape (T + 1,)
        positions, velocities : arrays, shape (T + 1, n_dof)
        """
        n_steps = round(duration / dt)
        times = dt * np.arange(n_steps + 1)
        positions, velocities = spring_damper.rollout(
            self.attractor(self.attractor_clock(times[:-1], hold_after, end_of_motion)),
            np.asarray(start, dtype=float),
            dt,
        )
        return times, positions, velocities


def principal_vectors(covariances: np.ndarray) -> np.ndarray:
    """``w = sqrt(lambda_max) v_max`` of each covariance, oriented so ``w[0] >= 0``.

    The sign of an eigenvector is arbitrary; without a convention, regression
    across demonstrations would average ``+w`` and ``-w``.

    Parameters
    ----------
    covariances : array, shape (..., D, D)

    Returns
    -------
    w : array, shape (..., D)
    """
    eigenvalues, eigenvectors = np.linalg.eigh(covariances)
    w = eigenvectors[..., :, -1] * np.sqrt(np.maximum(eigenvalues[..., -1], 0.0))[..., None]
    sign = np.where(w[..., 0] < 0, -1.0, 1.0)
    return w * sign[..., None]


@dataclass(frozen=True, eq=False)
class EncodedDemonstrations:
    """The demonstrations as trajectory vectors (Eq. 11).

    Attributes
    ----------
    priors : array, shape (K,)
        Shared priors of the tensor GMM.
    vectors : array, shape (P, 2 K D)
        One trajectory-model vector per demonstration.
    task_params : array, shape (P, Np)
    fit : TensorGMMFitResult
        The tensor-GMM fit (log-likelihood history and full covariances).
    reconstruction_covar : float
    """

    priors: np.ndarray
    vectors: np.ndarray
    task_params: np.ndarray
    fit: TensorGMMFitResult
    reconstruction_covar: float

    def model(self, index: int) -> TrajectoryModel:
        """The trajectory model of demonstration ``index``."""
        return TrajectoryModel.from_vector(
            self.vectors[index], self.priors, self.reconstruction_covar
        )

    @property
    def task_vectors(self) -> np.ndarray:
        """``[x[t], x[p]]`` of every demonstration, shape (P, N_t + Np)."""
        return np.hstack([self.vectors, self.task_params])


def attractor_datapoints(demos: Demonstrations, spring_damper: SpringDamper) -> np.ndarray:
    """The tensor of datapoints ``xi = [t, y]``, shape (P, M, 1 + n_dof).

    Time is counted from the first sample (a recording may start at any
    clock time; a reproduction starts at 0).
    """
    attractor = spring_damper.attractor(demos.positions, demos.dt)
    elapsed = demos.t - demos.t[0]
    times = np.broadcast_to(elapsed[None, :, None], (demos.n_demos, demos.n_samples, 1))
    return np.concatenate([times, attractor], axis=2)


def encode_demonstrations(
    demos: Demonstrations,
    n_components: int,
    spring_damper: SpringDamper,
    *,
    reg_covar: float = 1e-4,
    reconstruction_covar: float = 1e-4,
    max_iter: int = 200,
    tol: float = 1e-8,
    covariance_prior: str = "map",
    min_iter: int = 0,
) -> EncodedDemonstrations:
    """Encode all demonstrations jointly with a tensor GMM and vectorise each (Eq. 5-11).

    ``reg_covar``, ``max_iter``, ``tol``, ``covariance_prior`` and ``min_iter``
    are :func:`tpdrake.numerics.gmm.fit_tensor_gmm`'s.

    Raises
    ------
    ValueError
        More components than samples, or a degenerate fit (from the EM).
    """
    if n_components > demos.n_samples:
        raise ValueError(
            f"{n_components} components for {demos.n_samples} samples per demonstration: "
            "decrease trajectory.n_components"
        )
    data = attractor_datapoints(demos, spring_damper)
    fit = fit_tensor_gmm(
        data,
        n_components,
        max_iter=max_iter,
        tol=tol,
        reg_covar=reg_covar,
        covariance_prior=covariance_prior,
        min_iter=min_iter,
    )
    directions = principal_vectors(fit.covariances)  # (P, K, D)
    vectors = np.stack([fit.means, directions], axis=2).reshape(demos.n_demos, -1)
    return EncodedDemonstrations(
        priors=np.asarray(fit.priors, dtype=float),
        vectors=vectors,
        task_params=np.asarray(demos.task_params, dtype=float),
        fit=fit,
        reconstruction_covar=reconstruction_covar,
    )
