"""The three steps of the paper over an :class:`Executor` (paper II-B).

1. Demonstrations -> task vectors; elitist regression on them (step-1 predictor).
2. Exploration: a query strategy (:mod:`tpdrake.numerics.exploration`; the paper's
   samples the demonstrated distribution) proposes task parameters, the
   learner regresses a trajectory, *executes* it, measures what it
   achieved, adds ``[x[t], x*[p]]`` to the dataset and tells the strategy
   (step-2 predictor = elitist regression on the grown dataset).
3. A GMM over all task vectors with GMR (step-3 predictor); its K* fixed
   or chosen from the data (``task_model.n_components: auto``).

For learning curves, :func:`learn` remembers the dataset size at given trial
counts (:class:`Checkpoint`); :meth:`LearningResult.predictors_at` rebuilds
the step-2 and step-3 predictors of a checkpoint from the first rows of the
dataset (the final checkpoint returns ``step2`` and ``step3`` themselves).

The learner knows nothing of Drake: trials go through the ``Executor``
protocol, whose ``execute`` returns a :class:`TrialOutcome` (the measurement,
laid out by the scenario's :class:`~tpdrake.numerics.layout.TaskLayout`, and
the executor's diagnostics, handed on in :attr:`Trial.diagnostics`).
:class:`IdealExecutor` runs the spring-damper exactly in numpy for tasks whose
positions are the measured tip (the reaching task).

The learner is also where a :class:`~tpdrake.config.Scenario` meets
the numerics, which never read one: :func:`spring_damper_for`,
:func:`scenario_with_timing`, :func:`exploration_context`,
:func:`reaching_demonstrations`, :func:`fit_query_mixture`, :func:`encode`,
:func:`make_elitist` and :func:`fit_task_model_for` turn its sections into
the numerics' arguments. They stay in this module, longer than most, because
the learner's layer is this one file: the steps, their results, the
executors' protocol and the adapters the steps call belong together between
the numerics and config below and Drake above.
"""

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from tpdrake.config import DemonstrationConfig, Scenario
from tpdrake.numerics.demonstrations import Demonstrations, generate_reaching
from tpdrake.numerics.elitist import elitist_regression
from tpdrake.numerics.exploration import ExplorationContext, QueryStrategy, make_strategy
from tpdrake.numerics.gmm import GaussianMixture, fit_gmm
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.task_model import TaskModel, fit_task_model
from tpdrake.numerics.trajectory import (
    EncodedDemonstrations,
    SpringDamper,
    TrajectoryModel,
    encode_demonstrations,
)


@dataclass(frozen=True, eq=False)
class TrialOutcome:
    """What an executor reports of one trial.

    Attributes
    ----------
    measured : array, shape (Np,)
        The achieved task parameters (laid out by the scenario's ``layout``).
    diagnostics : object
        What else the executor observed. The learner does not read it: it
        hands it on in :attr:`Trial.diagnostics` to ``accept_trial`` and
        ``on_trial``. :class:`tpdrake.drake.simulation.DrakeExecutor` gives a
        :class:`tpdrake.drake.simulation.TrialDiagnostics` (contacts, failure, ...);
        :class:`IdealExecutor`, which observes nothing else, None.
    """

    measured: np.ndarray
    diagnostics: Any


class Executor(Protocol):
    """Runs one trial of a trajectory model and measures the achieved task parameters."""

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> TrialOutcome:
        """Run ``model`` for the query ``task_params`` (Np,); return the measured (Np,)
        with the trial's diagnostics."""
        ...


class Predictor(Protocol):
    """Maps task parameters to a trajectory model."""

    def predict(self, task_params: np.ndarray) -> TrajectoryModel: ...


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


@dataclass(frozen=True, eq=False)
class Trial:
    """One exploration trial: the query, the trajectory vector and what was measured."""

    query: np.ndarray
    vector: np.ndarray
    measured: np.ndarray
    # Where the start point and the goal sit in query and measured.
    layout: TaskLayout
    accepted: bool = True
    # The executor's diagnostics of the trial (TrialOutcome.diagnostics).
    diagnostics: Any = field(default=None, repr=False)

    @property
    def error(self) -> float:
        """Final-point error of the trial [m]."""
        return self.layout.final_point_error(self.query, self.measured)


@dataclass(frozen=True)
class Checkpoint:
    """A point of the learning curve: after ``trials`` exploration trials, the
    dataset held its first ``n_rows`` rows (demonstrations + accepted trials)."""

    trials: int
    n_rows: int


@dataclass(frozen=True, eq=False)
class LearningResult:
    """Everything the three steps produce.

    Attributes
    ----------
    encoded : EncodedDemonstrations
        Step 1's task vectors (P, N_t + Np) and the tensor-GMM fit.
    query_mixture : GaussianMixture
        Distribution of the demonstrated task parameters (the paper's sampler).
    trials : list of Trial
        The exploration trials in order.
    step1, step2 : ElitistPredictor
        Elitist regression on the demonstrations / on demonstrations + trials
        (the results' ``demonstrations`` and ``exploration``,
        :data:`tpdrake.campaign.summaries.STEPS`).
    step3 : TaskModel
        The final GMM + GMR (the results' ``task_model``).
    dataset : array, shape (P', N_t + Np)
        Demonstrations and accepted trials, in order.
    checkpoints : tuple of Checkpoint
        Increasing trial counts of the learning curve; the last one is the
        final trial count (``len(trials)``, the whole dataset).
    scenario : Scenario
        The settings it was learnt with (for :meth:`predictors_at`).
    """

    encoded: EncodedDemonstrations
    query_mixture: GaussianMixture
    trials: list[Trial]
    step1: ElitistPredictor
    step2: ElitistPredictor
    step3: TaskModel
    dataset: np.ndarray = field(repr=False)
    checkpoints: tuple[Checkpoint, ...] = ()
    scenario: Scenario | None = field(default=None, repr=False)
    replays: list[Trial] = field(default_factory=list)

    def predictor(self, step: int) -> Predictor:
        """The predictor of step 1, 2 or 3."""
        predictors: dict[int, Predictor] = {1: self.step1, 2: self.step2, 3: self.step3}
        return predictors[step]

    def predictors_at(
        self, checkpoint: Checkpoint, rng: np.random.Generator
    ) -> tuple["ElitistPredictor", TaskModel]:
        """Step-2 and step-3 predictors on the data gathered up to ``checkpoint``.

        The final checkpoint returns ``step2`` and ``step3`` themselves (no
        refit); an earlier one builds elitist regression on the first
        ``n_rows`` rows and fits a task model on them with ``rng`` (use a
        stream of its own, so the learning curve does not change the learning).
        """
        if checkpoint.n_rows == self.dataset.shape[0] and checkpoint.trials == len(self.trials):
            return self.step2, self.step3
        if self.scenario is None:
            raise ValueError("this LearningResult carries no scenario to refit with")
        rows = self.dataset[: checkpoint.n_rows]
        return (
            make_elitist(rows, self.encoded, self.scenario),
            fit_step3(rows, self.encoded, self.scenario, rng),
        )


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
    """GMM over the demonstrated task parameters (queries are sampled from it)."""
    config = scenario.exploration
    if config.query_components > task_params.shape[0]:
        raise ValueError(
            f"exploration.query_components = {config.query_components} exceeds the "
            f"{task_params.shape[0]} demonstrations"
        )
    return fit_gmm(
        task_params,
        config.query_components,
        rng=rng,
        n_init=5,
        max_iter=200,
        tol=1e-10,
        reg_covar=config.query_reg_covar,
    ).mixture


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
    )


def checkpoint_counts(checkpoints: Iterable[int], n_trials: int) -> list[int]:
    """Sorted distinct trial counts of a learning curve, ending with ``n_trials``.

    Counts above ``n_trials`` are left out (a campaign run with fewer trials
    than its scenario's checkpoints); negative counts are an error.
    """
    counts = sorted({int(n) for n in checkpoints})
    if counts and counts[0] < 0:
        raise ValueError(f"checkpoint trial counts must be >= 0, got {counts[0]}")
    return [n for n in counts if n < n_trials] + [n_trials]


def learn(
    demos: Demonstrations,
    scenario: Scenario,
    executor: Executor,
    rng: np.random.Generator,
    *,
    n_trials: int | None = None,
    on_trial: Callable[[int, Trial], None] | None = None,
    accept_trial: Callable[[Trial], bool] | None = None,
    strategy: QueryStrategy | None = None,
    reachable: Callable[[np.ndarray], np.ndarray] | None = None,
    checkpoints: Iterable[int] = (),
) -> LearningResult:
    """Run the three steps of the paper.

    Parameters
    ----------
    demos : Demonstrations
        P demonstrations with their task parameters.
    scenario : Scenario
        All settings (K, K*, regularisations, trial count, strategy, ...).
    executor : Executor
        Runs exploration trials and measures achieved task parameters.
    rng : numpy.random.Generator
        Source of every random choice (query mixture, proposals, EM initialisation).
    n_trials : int, optional
        Overrides ``scenario.exploration.n_trials``.
    on_trial : callable, optional
        Called as ``on_trial(index, trial)`` after each exploration trial.
    accept_trial : callable, optional
        ``accept_trial(trial) -> bool``, called right after the trial ran
        (``trial.diagnostics`` holds the executor's diagnostics); a rejected
        trial (e.g. one that hit the obstacle) is kept in ``trials`` with
        ``accepted=False`` but not added to the dataset.
    strategy : QueryStrategy, optional
        Chooses the queries: ``propose(rng) -> (Np,)`` before each trial,
        ``observe(query, measured, accepted)`` after it. Default: the
        built-in strategy named by ``scenario.exploration.strategy``
        (:func:`scenario_strategy`).
    reachable : callable, optional
        ``reachable(task_params (N, Np)) -> bool (N,)``, handed to the
        built-in strategies (those that must not propose what the robot
        cannot reach); None: everything is reachable.
    checkpoints : iterable of int
        Trial counts at which the dataset size is remembered for the
        learning curve (see :func:`checkpoint_counts`; the final count is
        always added).
    """
    demos.check_fits(scenario.n_dof, scenario.n_task_params)
    if scenario_timed_like(scenario, demos) is not scenario:
        raise ValueError(
            f"demonstrations last {demos.n_samples} samples of {demos.dt} s but the scenario "
            f"expects {scenario.demonstrations.n_samples} of {scenario.demonstrations.dt} s; "
            "pass scenario_timed_like(scenario, demos) (the executor must use the same timing)"
        )
    encoded = encode(demos, scenario)
    n_traj = encoded.vectors.shape[1]
    query_mixture = fit_query_mixture(encoded.task_params, scenario, rng)

    # The demonstrations' rows: their recorded task parameters (the paper's), or
    # what each one's own model achieves (demonstration_outcomes: measured).
    rows = [row for row in encoded.task_vectors]
    replays: list[Trial] = []
    if scenario.exploration.demonstration_outcomes == "measured":
        replays = replay_demonstrations(encoded, scenario, executor, accept_trial)
        rows = [
            np.concatenate([replay.vector, replay.measured]) if replay.accepted else row
            for replay, row in zip(replays, rows, strict=True)
        ]
    step1 = make_elitist(np.asarray(rows), encoded, scenario)

    # Step 2: exploration. The measured x*[p] is stored, never the query.
    if strategy is None:
        context = exploration_context(
            scenario,
            encoded.task_params,
            query_mixture,
            n_traj,
            lambda: np.asarray(rows),
            reachable,
        )
        strategy = scenario_strategy(scenario, context)
    trials: list[Trial] = []
    count = scenario.exploration.n_trials if n_trials is None else n_trials
    counts = checkpoint_counts(checkpoints, count)
    marks: list[Checkpoint] = []
    n_params = encoded.task_params.shape[1]
    for index in range(count + 1):
        if counts and counts[0] == index:
            marks.append(Checkpoint(trials=index, n_rows=len(rows)))
            counts.pop(0)
        if index == count:
            break
        query = np.asarray(strategy.propose(rng), dtype=float)
        if query.shape != (n_params,) or not np.all(np.isfinite(query)):
            raise RuntimeError(
                f"query strategy {type(strategy).__name__} proposed task parameters of shape "
                f"{query.shape} (finite: {np.all(np.isfinite(query))}); expected ({n_params},)"
            )
        current = make_elitist(np.asarray(rows), encoded, scenario)
        model = current.predict(query)
        outcome = executor.execute(model, query)
        measured = np.asarray(outcome.measured, dtype=float)
        if measured.shape != query.shape or not np.all(np.isfinite(measured)):
            raise RuntimeError(
                f"executor returned task parameters of shape {measured.shape} "
                f"(finite: {np.all(np.isfinite(measured))}); expected {query.shape}"
            )
        trial = Trial(
            query,
            model.to_vector(),
            measured,
            layout=scenario.layout,
            diagnostics=outcome.diagnostics,
        )
        if accept_trial is not None and not accept_trial(trial):
            trial = dataclasses.replace(trial, accepted=False)
        trials.append(trial)
        if trial.accepted:
            rows.append(np.concatenate([trial.vector, measured]))
        strategy.observe(query, measured, trial.accepted)
        if on_trial is not None:
            on_trial(index, trial)
    dataset = np.asarray(rows)
    step2 = make_elitist(dataset, encoded, scenario)

    # Step 3: the task-parameterised model over all task vectors.
    step3 = fit_step3(dataset, encoded, scenario, rng)
    return LearningResult(
        encoded=encoded,
        query_mixture=query_mixture,
        trials=trials,
        step1=step1,
        step2=step2,
        step3=step3,
        dataset=dataset,
        checkpoints=tuple(marks),
        scenario=scenario,
        replays=replays,
    )


def replay_demonstrations(
    encoded: EncodedDemonstrations,
    scenario: Scenario,
    executor: Executor,
    accept_trial: Callable[[Trial], bool] | None = None,
) -> list[Trial]:
    """Run each demonstration's own DS-GMR model for its recorded task parameters.

    Returns one :class:`Trial` per demonstration (query = the recorded task
    parameters, measured = what its model achieved); a replay that
    ``accept_trial`` rejects is marked ``accepted=False`` and its
    demonstration keeps its recorded task parameters.
    """
    replays = []
    for vector, query in zip(encoded.vectors, encoded.task_params, strict=True):
        model = TrajectoryModel.from_vector(vector, encoded.priors, encoded.reconstruction_covar)
        outcome = executor.execute(model, query)
        trial = Trial(
            query,
            np.asarray(vector),
            np.asarray(outcome.measured, dtype=float),
            layout=scenario.layout,
            diagnostics=outcome.diagnostics,
        )
        if accept_trial is not None and not accept_trial(trial):
            trial = dataclasses.replace(trial, accepted=False)
        replays.append(trial)
    return replays


@dataclass
class IdealExecutor:
    """Runs the spring-damper exactly (numpy) as an ideal point in Cartesian space.

    The trial starts at rest at :func:`start_position`, runs for
    ``duration + settle`` seconds at step ``dt``, and measures the start and
    end point (reaching: Np = 6) or only the end point (Np = 3), laid out by
    the scenario's :class:`~tpdrake.numerics.layout.TaskLayout`; it has no
    diagnostics (None). Only for tasks whose positions are the tip position
    (3 DOF).
    """

    scenario: Scenario
    dt: float = 0.001

    def __post_init__(self) -> None:
        if self.scenario.n_dof != 3 or self.scenario.measurement.body:
            raise ValueError(
                "IdealExecutor needs a 3-DOF Cartesian task that measures the tip (positions = tip)"
            )
        self._spring_damper = spring_damper_for(self.scenario)

    def rollout(self, model: TrajectoryModel, task_params: np.ndarray):
        """Times and positions (T + 1, 3) of the ideal trial."""
        start = start_position(self.scenario, task_params)
        duration = self.scenario.duration + self.scenario.simulation.settle
        times, positions, _ = model.rollout(
            self._spring_damper, start, duration, self.dt, hold_after=self.scenario.duration
        )
        return times, positions

    def execute(self, model: TrajectoryModel, task_params: np.ndarray) -> TrialOutcome:
        _, positions = self.rollout(model, task_params)
        goal = positions[-1][self.scenario.measurement.dims]
        return TrialOutcome(self.scenario.layout.compose(positions[0], goal), None)


def evaluate_predictor(
    predictor: Predictor, queries: np.ndarray, executor: Executor, layout: TaskLayout
) -> tuple[np.ndarray, list[TrialOutcome]]:
    """Execute the predictor's trajectory for each query (T, Np).

    ``layout`` says which task parameters are the goal (the final-point error
    compares those). The campaign scores its test queries with this (tpdrake.campaign.evaluation).

    Returns
    -------
    errors : array, shape (T,)
        Final-point error of each query [m] (:attr:`Trial.error`'s, query by query).
    outcomes : list of TrialOutcome
        The executor's outcome of each query, in order.
    """
    outcomes = [executor.execute(predictor.predict(query), query) for query in queries]
    errors = np.array(
        [
            layout.final_point_error(query, outcome.measured)
            for query, outcome in zip(queries, outcomes, strict=True)
        ],
        dtype=float,
    )
    return errors, outcomes
