"""What GMR conditions on: the task-vector layout and the linear or quadratic input features.

A task vector is ``x = [x[t], x[p]]``: a trajectory-model vector (Eq. 11)
followed by its task parameters. The task model conditions either on ``x[p]``
itself (``linear``, the paper's) or on :class:`QuadraticFeatures` of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpdrake.numerics.linalg import read_only

__all__ = ["INPUT_FEATURES", "QuadraticFeatures", "check_task_vectors"]

INPUT_FEATURES = ("linear", "quadratic", "auto")
"""What GMR conditions on (``task_model.input_features``): the task parameters
(``linear``, the paper's), the task parameters followed by their second-order
monomials (``quadratic``, :class:`QuadraticFeatures`), or whichever of the two
predicts held-out task vectors better (``auto``, :func:`choose_input_features`)."""


def check_task_vectors(task_vectors: np.ndarray, n_traj: int) -> np.ndarray:
    """Validate task vectors, shape (P, N_t + Np) with ``0 < N_t``, ``Np >= 1``, finite."""
    task_vectors = np.asarray(task_vectors, dtype=float)
    if task_vectors.ndim != 2 or not 0 < n_traj < task_vectors.shape[1]:
        raise ValueError(
            f"task vectors must have shape (P, N_t + Np) with N_t = {n_traj} < N_t + Np, "
            f"got shape {task_vectors.shape}"
        )
    if not np.all(np.isfinite(task_vectors)):
        raise ValueError("task vectors contain NaN or inf")
    return task_vectors


@dataclass(frozen=True, eq=False)
class QuadraticFeatures:
    r"""The task parameters followed by the second-order monomials of their standardised values.

    .. math::
        \phi(x^{[p]}) = [x^{[p]},\ \bar s\, z_i z_j\ (i \le j)], \qquad
        z = (x^{[p]} - c) / s, \qquad \bar s = \tfrac{1}{N_p} \textstyle\sum_i s_i,

    ``Np + Np (Np + 1) / 2`` inputs (3 -> 9 for the WAM). A GMM over
    ``[x[t], phi(x[p])]`` conditioned on all of ``phi`` makes each
    component's regression quadratic in the task parameters instead of
    linear (Eq. 16): the map from a Cartesian target to a joint-space
    trajectory bends (inverse kinematics), and a linear piece per component
    leaves its curvature as reproduction error. ``c`` and ``s`` are the mean
    and standard deviation of the training task parameters. The regression of
    one Gaussian is the same for any ``c``, ``s`` (the monomials span the same
    functions), but EM's clustering is not: the monomials are scaled by the
    task parameters' mean spread ``s_bar`` so that they are in the task
    parameters' units and weigh in the mixture's density no more than the
    task parameters do. Monomials of unit variance instead take over the
    clustering: on the WAM the two components then each mix targets from
    both sides of the pillar, and GMR averages left- and right-elbow motions.
    Beyond the training data the prediction is a quadratic extrapolation.

    Parameters
    ----------
    centre, scale : array, shape (Np,)
        ``c`` and ``s`` (``s > 0``).
    """

    centre: np.ndarray
    scale: np.ndarray

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, dtype=float).reshape(-1)
        scale = np.asarray(self.scale, dtype=float).reshape(-1)
        if centre.shape != scale.shape or centre.size < 1:
            raise ValueError("feature centre and scale must be two arrays of shape (Np,)")
        if not (np.all(np.isfinite(centre)) and np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise ValueError("feature centre must be finite and scale finite and > 0")
        object.__setattr__(self, "centre", read_only(centre.copy()))
        object.__setattr__(self, "scale", read_only(scale.copy()))

    @classmethod
    def fit(cls, task_params: np.ndarray) -> QuadraticFeatures:
        """Centre and scale from training task parameters (P, Np); a constant one gets scale 1."""
        task_params = np.asarray(task_params, dtype=float)
        scale = task_params.std(axis=0)
        return cls(task_params.mean(axis=0), np.where(scale > 0, scale, 1.0))

    @property
    def n_params(self) -> int:
        """Np."""
        return self.centre.size

    @property
    def n_inputs(self) -> int:
        """Np + Np (Np + 1) / 2."""
        return self.n_params + self.n_params * (self.n_params + 1) // 2

    @property
    def weight(self) -> float:
        """``s_bar``, the factor of the monomials (the mean of ``scale``)."""
        return float(np.mean(self.scale))

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        """``phi`` of every row: (N, Np) -> (N, n_inputs)."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        z = (task_params - self.centre) / self.scale
        rows, cols = np.triu_indices(self.n_params)
        return np.hstack([task_params, self.weight * z[:, rows] * z[:, cols]])
