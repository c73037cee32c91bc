"""The step-1/2 elitist predictor and the step-3 task-model fit of a dataset."""

from dataclasses import dataclass

import numpy as np

from tpdrake.config import Scenario
from tpdrake.learner.adapters import fit_task_model_for
from tpdrake.numerics.elitist import elitist_regression
from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import (
    EncodedDemonstrations,
    TrajectoryModel,
)


@dataclass(frozen=True, eq=False)
class ElitistPredictor:
    """Elitist regression (Eq. 12-13) on a fixed dataset of task vectors."""

    task_vectors: np.ndarray
    n_traj: int
    trajectory_priors: np.ndarray
    fraction: float
    regularization: float
    reconstruction_covar: float

    def predict(self, task_params: np.ndarray) -> TrajectoryModel:
        vector = elitist_regression(
            self.task_vectors,
            self.n_traj,
            task_params,
            fraction=self.fraction,
            regularization=self.regularization,
        )
        return TrajectoryModel.from_vector(
            vector, self.trajectory_priors, self.reconstruction_covar
        )


def make_elitist(dataset: np.ndarray, encoded: EncodedDemonstrations, scenario: Scenario):
    """An elitist predictor over ``dataset`` with the scenario's settings."""
    return ElitistPredictor(
        task_vectors=dataset,
        n_traj=encoded.vectors.shape[1],
        trajectory_priors=encoded.priors,
        fraction=scenario.exploration.elite_fraction,
        regularization=scenario.exploration.elite_regularization,
        reconstruction_covar=encoded.reconstruction_covar,
    )


def fit_step3(
    dataset: np.ndarray,
    encoded: EncodedDemonstrations,
    scenario: Scenario,
    rng: np.random.Generator,
) -> TaskModel:
    """Step 3 on ``dataset`` (P', N_t + Np) with the scenario's task-model settings.

    ``task_model.n_components: auto`` chooses K* between 1 and
    ``task_model.max_components`` by ``task_model.selection`` (see
    :func:`tpdrake.numerics.task_model.fit_task_model`).
    """
    return fit_task_model_for(
        scenario,
        dataset,
        encoded.vectors.shape[1],
        encoded.priors,
        encoded.reconstruction_covar,
        rng,
    )
