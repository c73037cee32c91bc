"""Joint PD gains from an arm's inertia, and the stability of the explicit loop that runs them.

The rule (:func:`pd_gains`): joint i, alone with the inertia ``M_ii`` the
mass matrix gives it at the start posture, is a critically damped (damping
ratio ``zeta`` = 1) second-order system of natural frequency ``w``::

    kp_i = M_ii w^2,    kd_i = 2 zeta M_ii w

The joints are coupled (``M`` is not diagonal), and ``plant.control:
explicit`` computes the torque from the state at the start of each plant step
and holds it over the step, which destabilises stiff gains at a coarse step.
:func:`explicit_pd_step_matrix` is that loop linearised about a resting
posture (gravity fed forward exactly, so it cancels): the plant's discrete
step is semi-implicit Euler (the new velocity, then the position from it),
with the joints' viscous damping ``D`` taken implicitly, as Drake's discrete
solvers take it::

    (M + h D) v+ = M v - h (Kp q + Kd v),    q+ = q + h v+

in error coordinates (q = q - q_desired, at rest). The loop is stable when
every eigenvalue of the step matrix lies inside the unit circle
(:func:`spectral_radius` < 1); :func:`stable_bandwidth` lowers ``w`` until it
does at every posture it is given.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from tpdrake.numerics.linalg import cholesky_or_raise


def pd_gains(
    inertia: np.ndarray, bandwidth: float, damping_ratio: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """PD gains ``(kp, kd)`` (n,) that give each joint ``bandwidth`` with its own inertia.

    Parameters
    ----------
    inertia : array, shape (n,)
        Each joint's own inertia, the mass matrix's diagonal M_ii
        [kg·m^2 for a revolute joint, kg for a prismatic one].
    bandwidth : float
        Natural frequency w of every joint's closed loop [rad/s].
    damping_ratio : float
        zeta (1: critically damped).
    """
    inertia = np.asarray(inertia, dtype=float)
    if not (bandwidth > 0 and damping_ratio >= 0 and np.all(inertia > 0)):
        raise ValueError("pd_gains needs bandwidth > 0, damping_ratio >= 0 and inertias > 0")
    return inertia * bandwidth**2, 2.0 * damping_ratio * inertia * bandwidth


def explicit_pd_step_matrix(
    mass_matrix: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    time_step: float,
    joint_damping: np.ndarray | None = None,
) -> np.ndarray:
    """The (2n, 2n) matrix A of one plant step of the explicit PD loop, [q+; v+] = A [q; v].

    Parameters
    ----------
    mass_matrix : array, shape (n, n)
        M at the posture the loop is linearised about.
    kp, kd : array, shape (n,)
        The joints' PD gains.
    time_step : float
        h, the plant's (and the controller's) period [s].
    joint_damping : array, shape (n,), optional
        The joints' own viscous damping D (the model's ``<dynamics damping>``;
        none by default).
    """
    mass_matrix = np.asarray(mass_matrix, dtype=float)
    n = mass_matrix.shape[0]
    damping = np.zeros(n) if joint_damping is None else np.asarray(joint_damping, dtype=float)
    h = float(time_step)
    factor = cholesky_or_raise(mass_matrix + h * np.diag(damping), "the mass matrix M + h D")
    # v+ = (M + h D)^-1 [M v - h (Kp q + Kd v)], by triangular solves.
    v_from_q = -h * _solve(factor, np.diag(np.asarray(kp, dtype=float)))
    v_from_v = _solve(factor, mass_matrix - h * np.diag(np.asarray(kd, dtype=float)))
    top = np.hstack([np.eye(n) + h * v_from_q, h * v_from_v])
    return np.vstack([top, np.hstack([v_from_q, v_from_v])])


def _solve(lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``(L L^T)^-1 rhs`` by two triangular solves."""
    return solve_triangular(lower.T, solve_triangular(lower, rhs, lower=True), lower=False)


def spectral_radius(matrix: np.ndarray) -> float:
    """The largest eigenvalue magnitude of ``matrix``."""
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


@dataclass(frozen=True)
class GainChoice:
    """PD gains chosen by :func:`stable_bandwidth`.

    Attributes
    ----------
    kp, kd : array, shape (n,)
        The gains of :func:`pd_gains` at ``bandwidth``.
    bandwidth : float
        The natural frequency they give [rad/s]: the requested one, or lower.
    requested : float
        The bandwidth asked for [rad/s].
    spectral_radius : float
        Of the explicit loop's step matrix at these gains (< 1: stable).
    """

    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float
    requested: float
    spectral_radius: float

    @property
    def lowered(self) -> bool:
        """True when the requested bandwidth was unstable and a lower one is used."""
        return self.bandwidth < self.requested


def stable_bandwidth(
    inertia: np.ndarray,
    mass_matrices: Sequence[np.ndarray],
    time_step: float,
    bandwidth: float,
    damping_ratio: float = 1.0,
    joint_damping: np.ndarray | None = None,
    max_radius: float = 1.0 - 1e-9,
    factor: float = 0.8,
    min_bandwidth: float = 1.0,
) -> GainChoice:
    """The gains of :func:`pd_gains` for ``inertia`` at ``bandwidth``, or at the largest
    lower one (``bandwidth * factor^k``) whose explicit loop is stable at every mass matrix.

    Parameters
    ----------
    inertia : array, shape (n,)
        The joints' own inertias the gains are made for (M_ii at the start posture).
    mass_matrices : sequence of array, shape (n, n)
        M at the postures where the loop must be stable: its spectral radius
        below ``max_radius`` at each (strictly inside the unit circle: a slow,
        heavily damped joint has an eigenvalue close to 1 and is stable all
        the same).
    time_step, damping_ratio, joint_damping
        As :func:`pd_gains` and :func:`explicit_pd_step_matrix`.

    Raises
    ------
    ValueError
        No bandwidth down to ``min_bandwidth`` [rad/s] gives a stable loop
        (then the time step is too coarse for this arm).
    """
    w = float(bandwidth)
    while w >= min_bandwidth:
        kp, kd = pd_gains(inertia, w, damping_ratio)
        radius = max(
            spectral_radius(explicit_pd_step_matrix(M, kp, kd, time_step, joint_damping))
            for M in mass_matrices
        )
        if radius < max_radius:
            return GainChoice(kp, kd, w, float(bandwidth), radius)
        w *= factor
    raise ValueError(
        f"no bandwidth between {min_bandwidth:g} and {bandwidth:g} rad/s gives a stable "
        f"explicit PD loop at the {time_step:g} s step; give a smaller time step, or "
        "plant.control: implicit"
    )
