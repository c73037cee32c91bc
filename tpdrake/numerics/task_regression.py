"""The learnt task model of step 3 (Eq. 15-17): GMR from task parameters to trajectories, its file.

A task vector is ``x = [x[t], x[p]]``: a trajectory-model vector (Eq. 11)
followed by its task parameters. :class:`TaskModel` holds the GMM over task
vectors (:func:`tpdrake.numerics.task_model.fit_task_model` fits it) and
maps a query ``x[p]`` to ``x[t]`` by GMR. A model also says how sure it is:
:meth:`TaskModel.predict_with_covariance` returns the GMR conditional
covariance with the mean, and :meth:`TaskModel.out_of_distribution` tells
whether a query lies outside what the model was trained on. Its ``retrieval``
(:data:`RETRIEVALS`) says which trajectory a query gets from the conditional
mixture: its mean (GMR, the paper's) or its most responsible component's
mean. Its file format is :mod:`tpdrake.numerics.model_file`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from tpdrake.numerics.features import QuadraticFeatures
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.model_file import (
    RETRIEVALS,
    ModelFile,
    ModelFileError,
    read_model_file,
    write_model_file,
)
from tpdrake.numerics.selection import ComponentSelection
from tpdrake.numerics.trajectory import TrajectoryModel

__all__ = [
    "OUT_OF_DISTRIBUTION_PROBABILITY",
    "RETRIEVALS",
    "ModelFileError",
    "TaskModel",
]

OUT_OF_DISTRIBUTION_PROBABILITY = 0.999
"""Chi-square quantile of :meth:`TaskModel.out_of_distribution`'s threshold.

A query is outside the training data when its Mahalanobis distance to every
component's task-parameter marginal exceeds ``sqrt(chi2.ppf(0.999, Np))``.
Why 0.999: for task parameters drawn from the model only one query in a
thousand is flagged, so the warning is not noise on demonstrated queries, and
when the training data fill a box uniformly every corner of it stays inside
(a corner lies at ``sqrt(3 Np)`` from the mean of the uniform distribution
over the box, below the 0.999 threshold up to Np = 9, while the 0.99
quantile flags it from Np = 6). A query half the box's width beyond it lies
at ``2 sqrt(3)`` along that dimension: flagged when it is that far out in two
dimensions at once, not in one. Few demonstrations do not fill their box,
though (12 points in 6-D leave much of it beyond the threshold), and the
warning there is true: no training data lie there.
"""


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
    selection : ComponentSelection or None
        How K* was chosen (``n_components: auto``); None for a fixed K* and
        for a model read from a file (the file keeps the mixture, not the
        scores).
    features : QuadraticFeatures or None
        None (``input_features: linear``, the paper's): the mixture is over
        ``[x[t], x[p]]``. Given: over ``[x[t], features(x[p])]`` and GMR
        conditions on all of ``features(x[p])``.
    feature_scores : dict or None
        ``input_features: auto``: the cross-validated score of each input
        set (:func:`choose_input_features`); None otherwise and from a file.
    retrieval : {"mean", "mode"}
        What :meth:`predict_vectors` returns (see :data:`RETRIEVALS`); the
        model file keeps it.
    """

    scenario: str
    mixture: GaussianMixture
    n_traj: int
    trajectory_priors: np.ndarray
    reconstruction_covar: float
    motion_samples: int = 200
    motion_dt: float = 0.01
    selection: ComponentSelection | None = None
    features: QuadraticFeatures | None = None
    feature_scores: dict[str, float] | None = None
    retrieval: str = "mean"

    def __post_init__(self) -> None:
        if self.retrieval not in RETRIEVALS:
            raise ValueError(
                f"task_model.retrieval is {self.retrieval!r}; use one of {', '.join(RETRIEVALS)}"
            )
        if not 0 < self.n_traj < self.mixture.n_features:
            raise ValueError(f"n_traj must be in (0, {self.mixture.n_features})")
        if (
            self.features is not None
            and self.n_traj + self.features.n_inputs != self.mixture.n_features
        ):
            raise ValueError(
                f"a mixture of {self.mixture.n_features} dimensions does not hold N_t = "
                f"{self.n_traj} plus {self.features.n_inputs} quadratic inputs"
            )
        n_components = np.asarray(self.trajectory_priors).size
        if self.n_traj % (2 * n_components) != 0:
            raise ValueError(
                f"N_t = {self.n_traj} is not 2 K D for K = {n_components} trajectory components"
            )

    @property
    def n_params(self) -> int:
        """Np."""
        if self.features is not None:
            return self.features.n_params
        return self.mixture.n_features - self.n_traj

    @property
    def input_features(self) -> str:
        """``"linear"`` or ``"quadratic"`` (see :data:`INPUT_FEATURES`)."""
        return "linear" if self.features is None else "quadratic"

    @property
    def n_dof(self) -> int:
        """Degrees of freedom of the trajectories."""
        return self.n_traj // (2 * np.asarray(self.trajectory_priors).size) - 1

    @property
    def param_dims(self) -> list[int]:
        """Indices of x[p] in the mixture's vectors."""
        return list(range(self.n_traj, self.n_traj + self.n_params))

    @property
    def input_dims(self) -> list[int]:
        """Indices GMR conditions on: x[p], then the quadratic inputs if any."""
        return list(range(self.n_traj, self.mixture.n_features))

    def inputs(self, task_params: np.ndarray) -> np.ndarray:
        """What GMR conditions on for task parameters (N, Np): themselves or their features."""
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        return task_params if self.features is None else self.features(task_params)

    def predict_vectors(self, task_params: np.ndarray) -> np.ndarray:
        """``x[p] -> x[t]`` by the model's ``retrieval``, shape (N, N_t) for (N, Np).

        ``"mean"``: GMR (Eq. 16-17, normalised). ``"mode"``: per query, the
        conditional mean of the component with the largest responsibility
        (:meth:`mode_component`; ties go to the lower index), by
        :meth:`~tpdrake.numerics.mixture.GaussianMixture.predict_mode`.
        """
        task_params = np.atleast_2d(np.asarray(task_params, dtype=float))
        if task_params.shape[1] != self.n_params:
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got {task_params.shape[1]}"
            )
        inputs = self.inputs(task_params)
        if self.retrieval == "mode":
            return self.mixture.predict_mode(self.input_dims, inputs)
        return self.mixture.predict(self.input_dims, inputs)

    def mode_component(self, task_params: np.ndarray) -> int:
        """Index of the most responsible component ``argmax_i h_i(x[p])`` for one query (Np,)."""
        task_params = np.asarray(task_params, dtype=float)
        if task_params.shape != (self.n_params,):
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got shape {task_params.shape}"
            )
        conditional = self.mixture.condition(self.input_dims, self.inputs(task_params)[0])
        return int(np.argmax(conditional.priors))

    def predict(self, task_params: np.ndarray) -> TrajectoryModel:
        """The trajectory model for one query ``x[p]`` (Np,)."""
        vector = self.predict_vectors(np.asarray(task_params, dtype=float).reshape(1, -1))[0]
        return TrajectoryModel.from_vector(
            vector, self.trajectory_priors, self.reconstruction_covar
        )

    def predict_with_covariance(self, task_params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Retrieved mean and covariance of the trajectory vector ``x[t]`` for one query ``x[p]``.

        The conditional :math:`p(x^{[t]} \mid x^{[p]})` is a mixture with
        weights :math:`h_i` (Eq. 17, normalised), means
        :math:`\hat\mu_i = \mu_i^{[t]} + \Sigma_i^{[tp]} (\Sigma_i^{[p]})^{-1}
        (x^{[p]} - \mu_i^{[p]})` and covariances (Schur complements)
        :math:`\hat\Sigma_i = \Sigma_i^{[t]} - \Sigma_i^{[tp]} (\Sigma_i^{[p]})^{-1}
        \Sigma_i^{[pt]}`; its moment-matched mean and covariance are

        .. math::
            \hat\mu = \sum_i h_i \hat\mu_i, \qquad
            \hat\Sigma = \sum_i h_i \left(\hat\Sigma_i
                + (\hat\mu_i - \hat\mu)(\hat\mu_i - \hat\mu)^T\right)

        (the same as :math:`\sum_i h_i (\hat\Sigma_i + \hat\mu_i \hat\mu_i^T) -
        \hat\mu \hat\mu^T`, without its cancellation). With ``retrieval:
        mode`` they are the most responsible component's :math:`\hat\mu_i`
        and :math:`\hat\Sigma_i`: the retrieval commits to that component.

        Parameters
        ----------
        task_params : array, shape (Np,)

        Returns
        -------
        mean : array, shape (N_t,)
            Equals ``predict_vectors(task_params[None])[0]``.
        covariance : array, shape (N_t, N_t)
            Symmetric positive semi-definite. Its floor is the task model's
            ``reg_covar``; the spread of the training data about the
            regression, not only the model's ignorance, sets the rest.
        """
        task_params = np.asarray(task_params, dtype=float)
        if task_params.shape != (self.n_params,):
            raise ValueError(
                f"the model takes {self.n_params} task parameters, got shape {task_params.shape}"
            )
        conditional = self.mixture.condition(self.input_dims, self.inputs(task_params)[0])
        weights, means = conditional.priors, conditional.means
        if self.retrieval == "mode":
            best = int(np.argmax(weights))
            chosen = conditional.covariances[best]
            return means[best].copy(), 0.5 * (chosen + chosen.T)
        mean = weights @ means
        deviations = means - mean
        covariance = np.einsum("k,kij->ij", weights, conditional.covariances) + np.einsum(
            "k,ki,kj->ij", weights, deviations, deviations
        )
        return mean, 0.5 * (covariance + covariance.T)

    def task_mahalanobis_distances(self, task_params: np.ndarray) -> np.ndarray:
        """Mahalanobis distance of a query to every component's task-parameter marginal.

        ``d_i = sqrt((x[p] - mu_i[p])^T (Sigma_i[p])^{-1} (x[p] - mu_i[p]))``,
        from the Cholesky factor of ``Sigma_i[p]`` (no inverse; the task-parameter
        marginal's :meth:`~tpdrake.numerics.gaussian.Gaussian.squared_mahalanobis`).

        Parameters
        ----------
        task_params : array, shape (Np,)

        Returns
        -------
        distances : array, shape (K*,)
        """
        task_params = np.asarray(task_params, dtype=float)
        if task_params.shape != (self.n_params,) or not np.all(np.isfinite(task_params)):
            raise ValueError(
                f"the model takes {self.n_params} finite task parameters, "
                f"got shape {task_params.shape}"
            )
        marginal = self.mixture.components.marginal(self.param_dims)
        return np.sqrt(marginal.squared_mahalanobis(task_params[None, :])[:, 0])

    def out_of_distribution_threshold(self, probability: float | None = None) -> float:
        """Mahalanobis distance beyond which a query is outside the training data.

        ``sqrt(chi2.ppf(probability, Np))``: a task-parameter vector drawn from
        one Gaussian of ``Np`` dimensions has a squared Mahalanobis distance
        that is chi-square with ``Np`` degrees of freedom, so it is beyond
        this distance with probability ``1 - probability``. ``probability``
        defaults to :data:`OUT_OF_DISTRIBUTION_PROBABILITY`.
        """
        probability = OUT_OF_DISTRIBUTION_PROBABILITY if probability is None else probability
        if not 0.0 < probability < 1.0:
            raise ValueError(f"probability must be in (0, 1), got {probability}")
        return float(np.sqrt(chi2.ppf(probability, self.n_params)))

    def out_of_distribution(
        self, task_params: np.ndarray, probability: float | None = None
    ) -> tuple[bool, float]:
        """Whether a query lies outside what the model was trained on.

        Outside means: beyond :meth:`out_of_distribution_threshold` (Mahalanobis)
        from *every* component's task-parameter marginal. There GMR is a
        linear extrapolation of the nearest components (paper II-E), and
        :meth:`predict_with_covariance` understates the uncertainty.

        Parameters
        ----------
        task_params : array, shape (Np,)
        probability : float, optional
            Quantile of the threshold (default :data:`OUT_OF_DISTRIBUTION_PROBABILITY`).

        Returns
        -------
        is_outside : bool
        distance : float
            The smallest Mahalanobis distance over the components
            (dimensionless; compare it with the threshold).
        """
        distance = float(self.task_mahalanobis_distances(task_params).min())
        return distance > self.out_of_distribution_threshold(probability), distance

    def out_of_distribution_warning(self, task_params: np.ndarray) -> str | None:
        """A one-line warning when :meth:`out_of_distribution` fires, else None.

        For ``tpdrake reproduce``: print it (to stderr) before reproducing.
        """
        outside, distance = self.out_of_distribution(task_params)
        if not outside:
            return None
        query = np.round(np.asarray(task_params, dtype=float), 4).tolist()
        return (
            f"warning: task parameters {query} lie outside what the model was trained on "
            f"(Mahalanobis distance {distance:.2f} to the nearest of its "
            f"{self.mixture.n_components} task-parameter components, beyond "
            f"{self.out_of_distribution_threshold():.2f}, the chi-square "
            f"{OUT_OF_DISTRIBUTION_PROBABILITY} quantile for {self.n_params} parameters): "
            f"the prediction is a {self.input_features} extrapolation"
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write the model as arrays only (atomically); load with :meth:`load`."""
        write_model_file(
            path,
            ModelFile(
                scenario=self.scenario,
                mixture=self.mixture,
                n_traj=self.n_traj,
                n_params=self.n_params,
                n_dof=self.n_dof,
                trajectory_priors=np.asarray(self.trajectory_priors, dtype=float),
                reconstruction_covar=self.reconstruction_covar,
                motion_samples=self.motion_samples,
                motion_dt=self.motion_dt,
                features=self.features,
                retrieval=self.retrieval,
            ),
        )

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        *,
        scenario: str | None = None,
        n_dof: int | None = None,
        n_params: int | None = None,
    ) -> TaskModel:
        """Read a model file (``allow_pickle=False``) and check it fits.

        See :func:`tpdrake.numerics.model_file.read_model_file`.

        Raises
        ------
        ModelFileError
            Missing file or arrays, another format version, another scenario,
            or dimensions that do not fit.
        """
        contents = read_model_file(path, scenario=scenario, n_dof=n_dof, n_params=n_params)
        try:
            model = cls(
                scenario=contents.scenario,
                mixture=contents.mixture,
                n_traj=contents.n_traj,
                trajectory_priors=contents.trajectory_priors,
                reconstruction_covar=contents.reconstruction_covar,
                motion_samples=contents.motion_samples,
                motion_dt=contents.motion_dt,
                features=contents.features,
                retrieval=contents.retrieval,
            )
        except ValueError as error:
            raise ModelFileError(f"{path}: inconsistent model arrays ({error})") from None
        if model.n_params != contents.n_params or model.n_dof != contents.n_dof:
            raise ModelFileError(f"{path}: stored dimensions do not match the arrays")
        return model
