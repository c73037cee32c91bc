"""The task model of step 3 (Eq. 14-17): its fit over the task vectors, and its public entry.

A task vector is ``x = [x[t], x[p]]``: a trajectory-model vector (Eq. 11)
followed by its task parameters. :func:`fit_task_model` fits a GMM over all
task vectors (K* components, fixed or chosen from the data by
:mod:`tpdrake.numerics.selection`; linear or quadratic inputs,
:mod:`tpdrake.numerics.features`), and :class:`TaskModel` maps a query
``x[p]`` to ``x[t]`` by GMR, says how sure it is and reads and writes its
file; it is :mod:`tpdrake.numerics.task_regression`'s (imported from here
too, with :data:`OUT_OF_DISTRIBUTION_PROBABILITY` and :data:`RETRIEVALS`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tpdrake.numerics.features import INPUT_FEATURES, QuadraticFeatures, check_task_vectors
from tpdrake.numerics.gmm import fit_gmm
from tpdrake.numerics.model_file import RETRIEVALS, ModelFileError
from tpdrake.numerics.selection import (
    ComponentSelection,
    choose_input_features,
    select_n_components,
)
from tpdrake.numerics.task_regression import OUT_OF_DISTRIBUTION_PROBABILITY, TaskModel

__all__ = [
    "OUT_OF_DISTRIBUTION_PROBABILITY",
    "RETRIEVALS",
    "ModelFileError",
    "TaskModel",
    "fit_task_model",
]


def fit_task_model(
    task_vectors: np.ndarray,
    n_traj: int,
    trajectory_priors: np.ndarray,
    *,
    scenario: str,
    n_components: int | str,
    rng: np.random.Generator,
    max_components: int = 4,
    selection: str = "cv_regression",
    selection_folds: int = 5,
    reconstruction_covar: float = 1e-4,
    reg_covar: float = 1e-6,
    n_init: int = 5,
    max_iter: int = 200,
    tol: float = 1e-8,
    motion_samples: int = 200,
    motion_dt: float = 0.01,
    input_features: str = "linear",
    retrieval: str = "mean",
) -> TaskModel:
    """Fit the GMM of Eq. 14 over all task vectors (P, N_t + Np) by EM.

    Parameters
    ----------
    n_components : int or "auto"
        K*; ``"auto"`` chooses it between 1 and ``max_components`` with
        :func:`select_n_components` (``criterion=selection``, ``n_folds =
        selection_folds``), then fits the chosen K* on all task vectors. The
        model's ``selection`` keeps the scores; K* is
        ``model.mixture.n_components``.
    rng : numpy.random.Generator
        Folds and EM initialisations (selection first, then the final fit).

    input_features : {"linear", "quadratic", "auto"}
        ``"quadratic"``: the GMM is fitted over ``[x[t], phi(x[p])]`` with
        :class:`QuadraticFeatures` fitted on the task vectors' parameters
        (and K* chosen on the same columns). ``"auto"``: the better of the two
        by :func:`choose_input_features` (needs ``selection="cv_regression"``
        when K* is ``"auto"`` too); its scores go to ``model.feature_scores``.

    retrieval : {"mean", "mode"}
        How the model answers a query (:data:`RETRIEVALS`); K* and the input
        features are chosen on the GMR mean either way.

    ``motion_samples`` and ``motion_dt`` record the demonstrations' sampling.
    """
    task_vectors = check_task_vectors(task_vectors, n_traj)
    if retrieval not in RETRIEVALS:
        raise ValueError(
            f"task_model.retrieval is {retrieval!r}; use one of {', '.join(RETRIEVALS)}"
        )
    if input_features not in INPUT_FEATURES:
        raise ValueError(
            f"task_model.input_features is {input_features!r}; use one of "
            f"{', '.join(INPUT_FEATURES)}"
        )
    fit_options: dict[str, Any] = {
        "n_init": n_init,
        "max_iter": max_iter,
        "tol": tol,
        "reg_covar": reg_covar,
    }
    feature_scores = None
    chosen: ComponentSelection | None = None
    if input_features == "auto":
        if n_components == "auto" and selection != "cv_regression":
            raise ValueError(
                "task_model.input_features auto compares held-out regression errors; "
                "with n_components auto use task_model.selection cv_regression"
            )
        input_features, feature_scores, chosen = choose_input_features(
            task_vectors,
            n_traj,
            n_components,
            rng=rng,
            max_components=max_components,
            n_folds=selection_folds,
            fit_options=fit_options,
        )
    features = None
    if input_features == "quadratic":
        features = QuadraticFeatures.fit(task_vectors[:, n_traj:])
        task_vectors = np.hstack([task_vectors[:, :n_traj], features(task_vectors[:, n_traj:])])
    if chosen is not None:  # input_features auto has chosen K* with the inputs
        n_components = chosen.n_components
    elif isinstance(n_components, str):
        if n_components != "auto":
            raise ValueError(
                f"task_model.n_components is {n_components!r}; use an integer >= 1 or auto"
            )
        chosen = select_n_components(
            task_vectors,
            max_components,
            rng=rng,
            criterion=selection,
            n_folds=min(selection_folds, task_vectors.shape[0]),
            n_traj=n_traj,
            **fit_options,
        )
        n_components = chosen.n_components
    if n_components > task_vectors.shape[0]:
        raise ValueError(
            f"{n_components} task-model components for {task_vectors.shape[0]} task vectors: "
            "decrease task_model.n_components or run more exploration trials"
        )
    fit = fit_gmm(task_vectors, n_components, rng=rng, **fit_options)
    return TaskModel(
        scenario=scenario,
        mixture=fit.mixture,
        n_traj=n_traj,
        trajectory_priors=np.asarray(trajectory_priors, dtype=float),
        reconstruction_covar=reconstruction_covar,
        motion_samples=motion_samples,
        motion_dt=motion_dt,
        selection=chosen,
        features=features,
        feature_scores=feature_scores,
        retrieval=retrieval,
    )
