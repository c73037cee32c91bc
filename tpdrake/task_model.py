"""Regression from task parameters to trajectory models (paper II-D and II-E).

A task vector is ``x = [x[t], x[p]]``: a trajectory-model vector (Eq. 11)
followed by its task parameters. Two predictors map a query ``x[p]`` to
``x[t]``:

- :func:`elitist_regression` (Eq. 12-13): one Gaussian over the ``N``
  dataset points nearest to the query in task space, conditioned on ``x[p]``;
- :class:`TaskModel` (Eq. 14-17): a GMM over all task vectors and GMR.

No Drake imports here.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from tpdrake.files import read_npz, save_npz_atomic
from tpdrake.gmm import GaussianMixture, fit_gmm
from tpdrake.trajectory import TrajectoryModel

MODEL_FORMAT_VERSION = 1
"""Version of the MODEL.npz layout written by :meth:`TaskModel.save`."""


class ModelFileError(ValueError):
    """A model file that cannot be loaded (the message says why)."""


def _check_task_vectors(task_vectors: np.ndarray, n_traj: int) -> np.ndarray:
    task_vectors = np.asarray(task_vectors, dtype=float)
    if task_vectors.ndim != 2 or not 0 < n_traj < task_vectors.shape[1]:
        raise ValueError(
            f"task vectors must have shape (P, N_t + Np) with N_t = {n_traj} < N_t + Np, "
            f"got shape {task_vectors.shape}"
        )
    if not np.all(np.isfinite(task_vectors)):
        raise ValueError("task vectors contain NaN or inf")
    return task_vectors


def elite_indices(task_params: np.ndarray, query: np.ndarray, fraction: float) -> np.ndarray:
    """Indices of the ``N = max(2, floor(fraction P))`` points nearest the query.

    Distances are Euclidean in task-parameter space; ties break by index
    (stable sort), so the selection is deterministic.

    Parameters
    ----------
    task_params : array, shape (P, Np)
    query : array, shape (Np,)
    """
    n_points = task_params.shape[0]
    count = min(n_points, max(2, int(fraction * n_points)))
    distances = np.sum((task_params - query[None, :]) ** 2, axis=1)
    return np.argsort(distances, kind="stable")[:count]


def elitist_regression(
    task_vectors: np.ndarray,
    n_traj: int,
    query: np.ndarray,
    *,
    fraction: float = 0.5,
    regularization: float = 1e-6,
) -> np.ndarray:
    """Trajectory vector for a query by elitist linear regression (Eq. 12-13).

    .. math::
        x^{[t]} = \\mu^{[t]} + \\Sigma^{[tp]} (\\Sigma^{[p]})^{-1} (x^{[p]} - \\mu^{[p]}),

    with ``mu`` and the biased covariance ``Sigma`` (+ ``Sigma_0 =
    regularization I``) of the elite points.

    Parameters
    ----------
    task_vectors : array, shape (P, N_t + Np)
        The current dataset (demonstrations and explored points).
    n_traj : int
        N_t, the number of trajectory-model dimensions (the first columns).
    query : array, shape (Np,)
        Desired task parameters ``x[p]``.
    fraction : float
        Fraction of the dataset used (the paper's N = P / 2).
    regularization : float
        Scale of ``Sigma_0``; must be > 0 (few points, many dimensions).

    Returns
    -------
    x_t : array, shape (N_t,)
    """
    task_vectors = _check_task_vectors(task_vectors, n_traj)
    query = np.asarray(query, dtype=float).reshape(-1)
    if query.size != task_vectors.shape[1] - n_traj or not np.all(np.isfinite(query)):
        raise ValueError(
            f"query must be {task_vectors.shape[1] - n_traj} finite task parameters, "
            f"got {query.size} values"
        )
    if not regularization > 0:
        raise ValueError("elite regularization (Sigma_0) must be > 0")
    elite = task_vectors[elite_indices(task_vectors[:, n_traj:], query, fraction)]
    mean = elite.mean(axis=0)
    centred = elite - mean
    # Only the blocks Sigma[tp] and Sigma[p] (+ Sigma_0) enter the conditional mean.
    params = centred[:, n_traj:]
    sigma_pp = params.T @ params / elite.shape[0] + regularization * np.eye(params.shape[1])
    sigma_tp = centred[:, :n_traj].T @ params / elite.shape[0]
    factor = cho_factor(sigma_pp, lower=True)
    return mean[:n_traj] + sigma_tp @ cho_solve(factor, query - mean[n_traj:])


@dataclass(frozen=True, eq=False)
class TaskModel:
    """The task-parameterised model: a GMM over task vectors and GMR (Eq. 14-17).

    Parameters
    ----------
    scenario : str
        Name of the scenario it was learnt in; loading checks it.
    mixture : GaussianMixture
        GMM over ``[x[t], x[p]]``, dimension N_t + Np.
    n_traj : int
        N_t.
    trajectory_priors : array, shape (K,)
        Shared priors of the trajectory GMMs.
    reconstruction_covar : float
        ``sigma_rec`` for rebuilding trajectory covariances.
    motion_samples, motion_dt : int, float
        Sampling (M, dt [s]) of the demonstrations it was learnt from; a
        reproduction's motion lasts ``(M - 1) dt``.
    """

    scenario: str
    mixture: GaussianMixture
    n_traj: int
    trajectory_priors: np.ndarray
    reconstruction_covar: float
    motion_samples: int = 200
    motion_dt: float = 0.01

    def __post_init__(self) -> None:
        if not 0 < self.n_traj < self.mixture.n_features:
            raise ValueError(f"n_traj must be in (0, {self.mixture.n_features})")
        n_components = np.asarray(self.trajectory_priors).size
        if self.n_traj % (2 * n_components) != 0:
            raise ValueError(
                f"N_t = {self.n_traj} is not 2 K D for K = {n_components} trajectory components"
            )

    @property
    def n_params(self) -> int:
        """Np."""
        return self.mixture.n_features - self.n_traj

    @property
    def n_dof(self) -> int:
        """Degrees of freedom of the trajectories."""
        return self.n_traj // (2 * np.asarray(self.trajectory_priors).size) - 1

    @property
    def param_dims(self) -> list[int]:
        """Indices of x[p] in the task vector."""
        return list(range(self.n_traj, self.mixture.n_features))

    def predict_vectors(self, task_params: np.ndarray) -> np.ndarray:
        """GMR ``x[p] -> x[t]`` (Eq. 16-17, normalised), shape (N, N_t) for (N, Np)."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        if task_params.shape[1] != self.n_params:
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got {task_params.shape[1]}"
            )
        return self.mixture.predict(self.param_dims, task_params)

    def predict(self, task_params: np.ndarray) -> TrajectoryModel:
        """The trajectory model for one query ``x[p]`` (Np,)."""
        vector = self.predict_vectors(np.asarray(task_params, dtype=float).reshape(1, -1))[0]
        return TrajectoryModel.from_vector(
            vector, self.trajectory_priors, self.reconstruction_covar
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write the model as arrays only (atomically); load with :meth:`load`."""
        save_npz_atomic(
            path,
            format_version=np.array(MODEL_FORMAT_VERSION),
            scenario=np.array(self.scenario),
            n_traj=np.array(self.n_traj),
            n_params=np.array(self.n_params),
            n_dof=np.array(self.n_dof),
            priors=self.mixture.priors,
            means=self.mixture.means,
            covariances=self.mixture.covariances,
            trajectory_priors=np.asarray(self.trajectory_priors, dtype=float),
            reconstruction_covar=np.array(self.reconstruction_covar),
            motion_samples=np.array(self.motion_samples),
            motion_dt=np.array(self.motion_dt),
        )

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        *,
        scenario: str | None = None,
        n_dof: int | None = None,
        n_params: int | None = None,
    ) -> "TaskModel":
        """Read a model file (``allow_pickle=False``) and check it fits.

        Raises
        ------
        ModelFileError
            Missing file or arrays, another format version, another scenario,
            or dimensions that do not fit.
        """
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(f"{path}: no such model file")
        try:
            arrays = read_npz(path)
        except ValueError as error:
            raise ModelFileError(f"{path}: {error}") from None
        required = (
            "format_version", "scenario", "n_traj", "n_params", "n_dof", "priors", "means",
            "covariances", "trajectory_priors", "reconstruction_covar", "motion_samples",
            "motion_dt",
        )  # fmt: skip
        missing = [name for name in required if name not in arrays]
        if missing:
            raise ModelFileError(
                f"{path}: not a tpdrake model (missing {', '.join(missing)}); "
                "write one with `tpdrake learn`"
            )
        version = int(arrays["format_version"])
        if version != MODEL_FORMAT_VERSION:
            raise ModelFileError(
                f"{path}: model format version {version}, this tpdrake reads "
                f"{MODEL_FORMAT_VERSION}; learn the model again"
            )
        stored_scenario = str(arrays["scenario"])
        if scenario is not None and stored_scenario != scenario:
            raise ModelFileError(
                f"{path}: model was learnt in scenario {stored_scenario!r}, not {scenario!r}"
            )
        for name, expected in (("n_dof", n_dof), ("n_params", n_params)):
            if expected is not None and int(arrays[name]) != expected:
                raise ModelFileError(
                    f"{path}: model has {name} = {int(arrays[name])} but the scenario needs "
                    f"{expected}"
                )
        try:
            mixture = GaussianMixture(arrays["priors"], arrays["means"], arrays["covariances"])
            model = cls(
                scenario=stored_scenario,
                mixture=mixture,
                n_traj=int(arrays["n_traj"]),
                trajectory_priors=arrays["trajectory_priors"],
                reconstruction_covar=float(arrays["reconstruction_covar"]),
                motion_samples=int(arrays["motion_samples"]),
                motion_dt=float(arrays["motion_dt"]),
            )
        except ValueError as error:
            raise ModelFileError(f"{path}: inconsistent model arrays ({error})") from None
        if model.n_params != int(arrays["n_params"]) or model.n_dof != int(arrays["n_dof"]):
            raise ModelFileError(f"{path}: stored dimensions do not match the arrays")
        return model


def fit_task_model(
    task_vectors: np.ndarray,
    n_traj: int,
    trajectory_priors: np.ndarray,
    *,
    scenario: str,
    n_components: int,
    rng: np.random.Generator,
    reconstruction_covar: float = 1e-4,
    reg_covar: float = 1e-6,
    n_init: int = 5,
    max_iter: int = 200,
    tol: float = 1e-8,
    motion_samples: int = 200,
    motion_dt: float = 0.01,
) -> TaskModel:
    """Fit the GMM of Eq. 14 over all task vectors (P, N_t + Np) by EM.

    ``motion_samples`` and ``motion_dt`` record the demonstrations' sampling.
    """
    task_vectors = _check_task_vectors(task_vectors, n_traj)
    if n_components > task_vectors.shape[0]:
        raise ValueError(
            f"{n_components} task-model components for {task_vectors.shape[0]} task vectors: "
            "decrease task_model.n_components or run more exploration trials"
        )
    fit = fit_gmm(
        task_vectors,
        n_components,
        rng=rng,
        n_init=n_init,
        max_iter=max_iter,
        tol=tol,
        reg_covar=reg_covar,
    )
    return TaskModel(
        scenario=scenario,
        mixture=fit.mixture,
        n_traj=n_traj,
        trajectory_priors=np.asarray(trajectory_priors, dtype=float),
        reconstruction_covar=reconstruction_covar,
        motion_samples=motion_samples,
        motion_dt=motion_dt,
    )
