"""DS-GMR trajectory models (paper II-C): spring-damper, attractor, tensor-GMM encoding.

A demonstrated trajectory ``a(t)`` is turned into the path of a virtual
attractor ``y(t)`` of a spring-damper (Eq. 1),

.. math:: \\ddot a = K_P (y - a) - K_V \\dot a
          \\quad\\Longrightarrow\\quad y = a + (K_V \\dot a + \\ddot a) / K_P,

the datapoints ``xi_n = [t_n, y_n]`` of all P demonstrations are encoded by one
tensor GMM with shared priors (Eq. 5-10), and each demonstration becomes the
vector ``x[t] = [mu_1, w_1, ..., mu_K, w_K]`` (Eq. 11) with ``w_i`` the scaled
principal eigenvector of ``Sigma_i``. Reproduction evaluates ``y(t)`` by GMR
with time as input and integrates the spring-damper.

How the attractor ends (:data:`END_OF_MOTION`, :func:`attractor_clock`): GMR
is evaluated at a clock ``c(t)``. Beyond the last component's mean time
``t_K`` the conditional mean is that component's straight line, whose slope
a demonstration that ends at rest does not have; ``extrapolate`` (the
paper's) follows the line to the end of the motion ``T`` and holds it there,
``hold`` holds ``y(t_K)``, and ``brake`` slows the clock down uniformly from
``t_K`` to a stop at ``T`` (``c' = 1`` at ``t_K``, ``c' = 0`` at ``T``), so
the attractor's velocity falls continuously to zero when the demonstration's
does.

No Drake imports here.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.gmm import GaussianMixture, TensorGMMFitResult, fit_tensor_gmm
from tpdrake.numerics.linalg import LOG_2PI

END_OF_MOTION = ("extrapolate", "hold", "brake")
"""How a reproduction's attractor ends (``trajectory.end_of_motion``; :func:`attractor_clock`):
``extrapolate`` is the paper's GMR up to the end of the motion, then held."""


@dataclass(frozen=True)
class SpringDamper:
    """The virtual spring-damper of Eq. 1, identical gains on every dimension.

    Parameters
    ----------
    stiffness : float
        Kp [1/s^2].
    damping : float
        Kv [1/s] (the authors use sqrt(2 Kp)).
    """

    stiffness: float = 100.0
    damping: float = float(np.sqrt(200.0))

    def __post_init__(self) -> None:
        if not (self.stiffness > 0 and self.damping >= 0):
            raise ValueError("spring-damper needs stiffness > 0 and damping >= 0")

    def attractor(self, positions: np.ndarray, dt: float) -> np.ndarray:
        """Attractor path ``y = a + (Kv a' + a'') / Kp`` of sampled positions.

        Derivatives are second-order finite differences (``np.gradient``,
        one-sided at the ends).

        Parameters
        ----------
        positions : array, shape (..., M, n_dof)
            Samples along the second-to-last axis.
        dt : float
            Sampling period [s].

        Returns
        -------
        y : array, shape (..., M, n_dof)
        """
        velocity = np.gradient(positions, dt, axis=-2, edge_order=2)
        acceleration = np.gradient(velocity, dt, axis=-2, edge_order=2)
        return positions + (self.damping * velocity + acceleration) / self.stiffness

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation over a step ``dt``.

        For the state ``[a, a']`` of one dimension and the attractor held
        constant over the step, ``[a, a']_{k+1} = A [a, a']_k + B y_k``.

        Returns
        -------
        A : array, shape (2, 2)
        B : array, shape (2,)
        """
        from scipy.linalg import expm

        augmented = np.zeros((3, 3))
        augmented[0, 1] = 1.0
        augmented[1, 0] = -self.stiffness
        augmented[1, 1] = -self.damping
        augmented[1, 2] = self.stiffness
        transition = expm(augmented * dt)
        return transition[:2, :2].copy(), transition[:2, 2].copy()

    def rollout(
        self, attractor: np.ndarray, start: np.ndarray, dt: float, start_velocity=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the spring-damper exactly under a sampled attractor (ZOH).

        Parameters
        ----------
        attractor : array, shape (T, n_dof)
            Attractor ``y_k`` held over step k.
        start : array, shape (n_dof,)
            Initial position ``a_0``.
        dt : float
            Step [s].
        start_velocity : array, shape (n_dof,), optional
            Initial velocity (default zero).

        Returns
        -------
        positions, velocities : arrays, shape (T + 1, n_dof)
            The state at times 0, dt, ..., T dt.
        """
        transition, gain = self.discretize(dt)
        n_steps, n_dof = attractor.shape
        state = np.empty((n_steps + 1, 2, n_dof))
        state[0, 0] = start
        state[0, 1] = 0.0 if start_velocity is None else start_velocity
        for k in range(n_steps):
            state[k + 1] = transition @ state[k] + gain[:, None] * attractor[k][None, :]
        return state[:, 0], state[:, 1]


@dataclass(frozen=True, eq=False)
class TimeGMR:
    """GMR with time (dimension 0) as the only input, precomputed once per model.

    For a mixture over ``[t, y]`` the conditional mean is
    ``y(t) = sum_i h_i(t) (mu_i^y + Sigma_i^{yt} / Sigma_i^{tt} (t - mu_i^t))``
    with ``h_i(t)`` proportional to ``pi_i N(t | mu_i^t, Sigma_i^{tt})``; all
    scalar divisions, so evaluation is a few vector operations. It is the
    scalar-input case of :meth:`tpdrake.numerics.gaussian.Gaussian.condition`,
    kept apart because a rollout evaluates it at every control step without
    a Cholesky factor; tests compare it with :meth:`GaussianMixture.predict`.

    Parameters
    ----------
    mixture : GaussianMixture
        A mixture whose dimension 0 is time.
    """

    mixture: GaussianMixture
    _time_means: np.ndarray = field(init=False, repr=False)
    _log_weight_offsets: np.ndarray = field(init=False, repr=False)
    _half_inverse_variances: np.ndarray = field(init=False, repr=False)
    _offsets: np.ndarray = field(init=False, repr=False)
    _slopes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        covariances = self.mixture.covariances
        variances = covariances[:, 0, 0]
        slopes = covariances[:, 1:, 0] / variances[:, None]
        time_means = self.mixture.means[:, 0]
        set_ = object.__setattr__
        set_(self, "_time_means", time_means)
        set_(
            self,
            "_log_weight_offsets",
            np.log(self.mixture.priors) - 0.5 * (LOG_2PI + np.log(variances)),
        )
        set_(self, "_half_inverse_variances", 0.5 / variances)
        # y_i(t) = offsets_i + slopes_i * t
        set_(self, "_offsets", self.mixture.means[:, 1:] - slopes * time_means[:, None])
        set_(self, "_slopes", slopes)

    def weights(self, times: np.ndarray) -> np.ndarray:
        """Activation ``h_i(t)``, shape (T, K), rows summing to 1."""
        times = np.asarray(times, dtype=float).reshape(-1)
        log_weights = (
            self._log_weight_offsets[None, :]
            - self._half_inverse_variances[None, :] * (times[:, None] - self._time_means) ** 2
        )
        # Normalise in log space (max-shift; cheaper than scipy's logsumexp on
        # the few components of one query).
        log_weights -= log_weights.max(axis=1, keepdims=True)
        weights = np.exp(log_weights)
        weights /= weights.sum(axis=1, keepdims=True)
        return weights

    def __call__(self, times: np.ndarray) -> np.ndarray:
        """Attractor ``y(t)`` at each time, shape (T, n_dof)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        weights = self.weights(times)
        return weights @ self._offsets + times[:, None] * (weights @ self._slopes)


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


def attractor_times(times: np.ndarray, hold_after: float | None) -> np.ndarray:
    """Times at which the attractor is evaluated: ``min(t, hold_after)``."""
    return times if hold_after is None else np.minimum(times, hold_after)


def attractor_clock(
    times: np.ndarray, motion_end: float | None, last_mean: float, end_of_motion: str
) -> np.ndarray:
    """The clock ``c(t)`` at which GMR gives the attractor: ``y(t) = GMR(c(t))``.

    With ``T = motion_end`` and ``s = t_K`` (``last_mean``) clipped to ``[0, T]``:

    - ``extrapolate``: ``c = min(t, T)`` (:func:`attractor_times`, the paper's);
    - ``hold``: ``c = min(t, s)``, the attractor held at ``y(t_K)``;
    - ``brake``: ``c = t`` up to ``s``, then ``t - (t - s)^2 / (2 (T - s))``
      up to ``T``, then ``(s + T) / 2``: the one quadratic that leaves the
      clock's rate 1 at ``s`` and brings it to 0 at ``T``.

    Before ``s`` all three are the identity, so they differ only after the
    last component's mean. A demonstration that ends at rest has an attractor
    at rest at its end (``y = a`` when ``a' = a'' = 0``), while the last
    component's line keeps its slope; ``brake`` ends with the attractor's
    velocity at zero, between ``hold`` (short of the end) and
    ``extrapolate`` (beyond it, moving).

    Parameters
    ----------
    times : array, shape (T,)
        Times from the start of the motion [s].
    motion_end : float or None
        End of the demonstrated motion [s]; None (``extrapolate`` only): no hold.
    last_mean : float
        The last component's mean time [s] (:attr:`TrajectoryModel.last_mean_time`).
    end_of_motion : str
        One of :data:`END_OF_MOTION`.
    """
    if end_of_motion not in END_OF_MOTION:
        raise ValueError(
            f"end_of_motion is {end_of_motion!r}; use one of {', '.join(END_OF_MOTION)}"
        )
    if end_of_motion == "extrapolate":
        return attractor_times(times, motion_end)
    if motion_end is None:
        raise ValueError(f"end_of_motion {end_of_motion!r} needs the motion's end (hold_after)")
    times = np.asarray(times, dtype=float)
    start = min(max(last_mean, 0.0), motion_end)
    if end_of_motion == "hold" or start == motion_end:
        return np.minimum(times, start)
    braking = np.clip(times, start, motion_end) - start
    return np.minimum(times, start) + braking - braking**2 / (2.0 * (motion_end - start))


def attractor_hold_time(motion_end: float, last_mean: float, end_of_motion: str) -> float:
    """The time from which :func:`attractor_clock` is constant, so the attractor too [s]:
    the last mean time (clipped to ``[0, motion_end]``) for ``hold``, ``motion_end``
    otherwise."""
    if end_of_motion not in END_OF_MOTION:
        raise ValueError(
            f"end_of_motion is {end_of_motion!r}; use one of {', '.join(END_OF_MOTION)}"
        )
    if end_of_motion == "hold":
        return min(max(last_mean, 0.0), motion_end)
    return motion_end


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
