"""The three steps of the paper over an Executor: learn, its result, its checkpoints."""

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from tpdrake.config import Scenario
from tpdrake.learner.adapters import (
    encode,
    exploration_context,
    fit_query_mixture,
    scenario_strategy,
    scenario_timed_like,
)
from tpdrake.learner.predictors import ElitistPredictor, fit_step3, make_elitist
from tpdrake.learner.protocols import Executor, Predictor, Trial, TrialOutcome
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.exploration import QueryStrategy
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.task_model import TaskModel
from tpdrake.numerics.trajectory import (
    EncodedDemonstrations,
    TrajectoryModel,
)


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


def checkpoint_counts(checkpoints: Iterable[int], n_trials: int) -> list[int]:
    """Sorted distinct trial counts of a learning curve, ending with ``n_trials``.

    A count below 0 or above ``n_trials`` is an error: it names a point of
    the curve that this run never reaches.
    """
    counts = sorted({int(n) for n in checkpoints})
    if counts and counts[0] < 0:
        raise ValueError(f"checkpoint trial counts must be >= 0, got {counts[0]}")
    if counts and counts[-1] > n_trials:
        raise ValueError(
            f"checkpoint {counts[-1]} is beyond the {n_trials} trials of the run; "
            f"give trial counts up to {n_trials}"
        )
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
        measured = checked_measurement(outcome, query)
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


def checked_measurement(outcome: TrialOutcome, query: np.ndarray) -> np.ndarray:
    """The task parameters an execution measured, refused unless finite and shaped as ``query``.

    Every execution passes here (the demonstrations' replays as the trials),
    so a faulty executor stops the learning at its first bad result, before
    the result reaches the dataset.
    """
    measured = np.asarray(outcome.measured, dtype=float)
    if measured.shape != query.shape or not np.all(np.isfinite(measured)):
        raise RuntimeError(
            f"executor returned task parameters of shape {measured.shape} "
            f"(finite: {np.all(np.isfinite(measured))}); expected {query.shape}"
        )
    return measured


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
    demonstration keeps its recorded task parameters. A result that is not
    finite task parameters of the query's shape is a RuntimeError
    (:func:`checked_measurement`).
    """
    replays = []
    for vector, query in zip(encoded.vectors, encoded.task_params, strict=True):
        model = TrajectoryModel.from_vector(vector, encoded.priors, encoded.reconstruction_covar)
        outcome = executor.execute(model, query)
        trial = Trial(
            query,
            np.asarray(vector),
            checked_measurement(outcome, query),
            layout=scenario.layout,
            diagnostics=outcome.diagnostics,
        )
        if accept_trial is not None and not accept_trial(trial):
            trial = dataclasses.replace(trial, accepted=False)
        replays.append(trial)
    return replays


def evaluate_predictor(
    predictor: Predictor, queries: np.ndarray, executor: Executor, layout: TaskLayout
) -> tuple[np.ndarray, list[TrialOutcome]]:
    """Execute the predictor's trajectory for each query (T, Np).

    ``layout`` says which task parameters are the goal (the final-point error
    compares those). The campaign scores its test queries with this (:mod:`tpdrake.campaign.run`).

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
