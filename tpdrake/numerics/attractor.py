"""How a DS-GMR reproduction moves (II-C): the spring-damper, GMR in time, the attractor's clock.

A demonstrated trajectory ``a(t)`` is turned into the path of a virtual
attractor ``y(t)`` of a spring-damper (Eq. 1, :class:`SpringDamper`),

.. math:: \\ddot a = K_P (y - a) - K_V \\dot a
          \\quad\\Longrightarrow\\quad y = a + (K_V \\dot a + \\ddot a) / K_P,

and a reproduction evaluates ``y(t)`` by GMR with time as input
(:class:`TimeGMR`) and integrates the spring-damper
(:meth:`SpringDamper.rollout`).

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

import numpy as np

from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.linalg import LOG_2PI

__all__ = [
    "END_OF_MOTION",
    "SpringDamper",
    "TimeGMR",
    "attractor_clock",
    "attractor_hold_time",
    "attractor_times",
]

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
