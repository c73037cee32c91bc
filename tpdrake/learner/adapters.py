"""Where a scenario meets the numerics: its sections turned into the numerics' arguments."""

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from tpdrake.config import DemonstrationConfig, Scenario
from tpdrake.numerics.demonstrations import Demonstrations, generate_reaching
from tpdrake.numerics.exploration import ExplorationContext, QueryStrategy, make_strategy
from tpdrake.numerics.gmm import GaussianMixture, fit_gmm
from tpdrake.numerics.selection import select_query_components
from tpdrake.numerics.task_model import TaskModel, fit_task_model
from tpdrake.numerics.trajectory import (
    EncodedDemonstrations,
    SpringDamper,
    encode_demonstrations,
)


def spring_damper_for(scenario: Scenario) -> SpringDamper:
    """The scenario's spring-damper (Kp, Kv)."""
    return SpringDamper(scenario.trajectory.stiffness, scenario.trajectory.damping_gain)


def scenario_with_timing(scenario: Scenario, n_samples: int, dt: float) -> Scenario:
    """The scenario with the motion sampled as M = ``n_samples`` at ``dt`` [s].

    A trial lasts as long as the demonstrated motion, (M - 1) dt, plus the
    settle time; the scenario itself is returned when nothing changes.
    """
    config = scenario.demonstrations
    if config.n_samples == n_samples and abs(config.dt - dt) <= 1e-9 * config.dt:
        return scenario
    timing = dataclasses.replace(config, n_samples=n_samples, dt=dt)
    return scenario.replace(demonstrations=timing)


def scenario_timed_like(scenario: Scenario, demos: Demonstrations) -> Scenario:
    """The scenario with the demonstrations' sampling (user recordings may differ)."""
    return scenario_with_timing(scenario, demos.n_samples, demos.dt)


def reaching_demonstrations(
    config: DemonstrationConfig, rng: np.random.Generator, count: int | None = None
) -> Demonstrations:
    """:func:`~tpdrake.numerics.demonstrations.generate_reaching` with a scenario's
    ``demonstrations`` settings (its sampling and ``reaching`` boxes); ``count``
    overrides ``config.count``."""
    return generate_reaching(
        config.dt * np.arange(config.n_samples),
        config.count if count is None else count,
        config.reaching,
        rng,
    )


def start_position(scenario: Scenario, task_params: np.ndarray) -> np.ndarray:
    """Where a trial starts: the start point of the task parameters (reaching) or the posture."""
    if scenario.layout.start_in_params:
        return scenario.layout.start(task_params)
    return np.asarray(scenario.plant.start_posture, dtype=float)


def exploration_context(
    scenario: Scenario,
    demo_task_params: np.ndarray,
    query_mixture: GaussianMixture,
    n_traj: int,
    dataset: Callable[[], np.ndarray],
    reachable: Callable[[np.ndarray], np.ndarray] | None = None,
) -> ExplorationContext:
    """What the built-in strategies know, with the scenario's regression and region settings.

    ``dataset() -> (P', N_t + Np)`` reads the learner's current task vectors;
    ``reachable(task_params (N, Np)) -> bool (N,)`` (None: all reachable).
    """
    return ExplorationContext(
        demo_task_params=demo_task_params,
        query_mixture=query_mixture,
        n_traj=n_traj,
        dataset=dataset,
        layout=scenario.layout,
        elite_fraction=scenario.exploration.elite_fraction,
        elite_regularization=scenario.exploration.elite_regularization,
        extension=scenario.evaluation.extension,
        reachable=reachable,
    )


def scenario_strategy(scenario: Scenario, context: ExplorationContext) -> QueryStrategy:
    """The built-in strategy named by ``exploration.strategy``, with ``exploration.strategies``."""
    return make_strategy(scenario.exploration.strategy, context, scenario.exploration.strategies)


def fit_query_mixture(
    task_params: np.ndarray, scenario: Scenario, rng: np.random.Generator
) -> GaussianMixture:
    """GMM over the demonstrated task parameters (queries are sampled from it).

    ``exploration.query_components: auto`` sizes it by BIC between 1 and
    ``exploration.max_query_components``, capped by what the demonstrations
    can carry (:func:`tpdrake.numerics.selection.select_query_components`,
    with ``rng``); its ``n_components`` is the count chosen.
    """
    config = scenario.exploration
    fit_options: dict[str, Any] = {
        "n_init": 5,
        "max_iter": 200,
        "tol": 1e-10,
        "reg_covar": config.query_reg_covar,
    }
    components = config.query_components
    if isinstance(components, str):
        components = select_query_components(
            task_params, config.max_query_components, rng=rng, **fit_options
        ).n_components
    elif components > task_params.shape[0]:
        raise ValueError(
            f"exploration.query_components = {components} exceeds the "
            f"{task_params.shape[0]} demonstrations"
        )
    return fit_gmm(task_params, components, rng=rng, **fit_options).mixture


def encode(demos: Demonstrations, scenario: Scenario) -> EncodedDemonstrations:
    """Step 1's encoding of the demonstrations with the scenario's settings."""
    config = scenario.trajectory
    return encode_demonstrations(
        demos,
        config.n_components,
        spring_damper_for(scenario),
        reg_covar=config.reg_covar,
        reconstruction_covar=config.reconstruction_covar,
        max_iter=config.max_iter,
        tol=config.tol,
        covariance_prior=config.covariance_prior,
        min_iter=config.min_iter,
    )


def fit_task_model_for(
    scenario: Scenario,
    dataset: np.ndarray,
    n_traj: int,
    trajectory_priors: np.ndarray,
    reconstruction_covar: float,
    rng: np.random.Generator,
) -> TaskModel:
    """:func:`tpdrake.numerics.task_model.fit_task_model` with every ``task_model.*`` setting of
    ``scenario`` (and its demonstrations' sampling), on task vectors of N_t = ``n_traj``."""
    config = scenario.task_model
    return fit_task_model(
        dataset,
        n_traj,
        trajectory_priors,
        scenario=scenario.name,
        n_components=config.n_components,
        rng=rng,
        max_components=config.max_components,
        selection=config.selection,
        selection_folds=config.selection_folds,
        reconstruction_covar=reconstruction_covar,
        reg_covar=config.reg_covar,
        n_init=config.n_init,
        max_iter=config.max_iter,
        tol=config.tol,
        motion_samples=scenario.demonstrations.n_samples,
        motion_dt=scenario.demonstrations.dt,
        input_features=config.input_features,
        retrieval=config.retrieval,
    )
