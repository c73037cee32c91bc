"""One run of a campaign: its demonstrations, learning, test queries and scores.

A run has its own seed streams derived from the campaign seed
(:func:`run_seeds`): demonstrations (generated, or the user's), learning, T
test queries drawn *before* exploration from a stream of their own (so every
exploration strategy meets the same ones), the recording's queries and the
learning curve's refits. The test queries come from the demonstrated
task-parameter distribution (``evaluation.test_region: demonstrated``, the
paper's) or uniformly from the demonstrated region grown by
``evaluation.extension`` on every side, keeping only targets the robot can
reach (``extended``; the queries inside and outside the demonstrated region
are then also scored apart). The three steps run through the learner's own
path (:func:`tpdrake.learner.learn`, :func:`tpdrake.learner.evaluate_predictor`)
with the Drake executor, and each test query is reproduced in Drake with the
predictor of step 1, 2 and 3. A run's error for a step is the mean
final-point error over its T queries. At the trial counts of
``evaluation.checkpoints`` the step-2 predictor and a step-3 model fitted on
the data gathered so far are scored on the same queries: the learning curve
(its last point is the final trial count, equal to the step errors).

A run depends on its :class:`RunSpec` alone (picklable, no Drake objects), so
it gives the same numbers in any process. :class:`CampaignError`, the
campaign layer's user error, lives here: every module that raises it (the
pools, the folder, the campaign and the comparison) builds on the run.
"""

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tpdrake.campaign.robustness import RobustnessExecutors, robustness_seed, run_cases
from tpdrake.campaign.summaries import CURVE_STEPS, STEP_NUMBERS, STEPS
from tpdrake.config import (
    EvaluationConfig,
    ExplorationConfig,
    RobustnessConfig,
    Scenario,
    TaskModelConfig,
)
from tpdrake.drake.reachability import make_reachable
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.drake.teachers import make_demonstrations
from tpdrake.errors import UserError
from tpdrake.learner import Trial, evaluate_predictor, fit_query_mixture, learn
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.regions import RegionError, demonstrated_region


class CampaignError(UserError, ValueError):
    """A campaign that cannot run as asked (the message says what to change)."""


# Per worker process: one executor and one reachability check per trial setup,
# and the demonstrations of the last few runs (a comparison runs the same run
# for every strategy). Diagrams are built where they run, never pickled.
_EXECUTORS: dict[str, object] = {}
_ROBUSTNESS_EXECUTORS: dict[str, RobustnessExecutors] = {}
_REACHABLE: dict[str, Callable[[np.ndarray], np.ndarray]] = {}
_DEMOS: dict[tuple, Demonstrations] = {}
_DEMOS_KEPT = 8


def _trial_setup_key(scenario: Scenario, seed: bool = False) -> str:
    """What a trial depends on: not the learning settings (nor, unless ``seed``, the
    scenario seed, which the reachability check uses for its IK guesses)."""
    return repr(
        scenario.replace(
            seed=scenario.seed if seed else 0,
            exploration=ExplorationConfig(),
            task_model=TaskModelConfig(),
            evaluation=EvaluationConfig(),
            robustness=RobustnessConfig(),
        )
    )


def executor_for(scenario: Scenario):
    """The scenario's :class:`~tpdrake.drake.simulation.DrakeExecutor`, built once per process
    and trial setup (the learning settings do not change the trial diagram)."""

    key = _trial_setup_key(scenario)
    if key not in _EXECUTORS:
        _EXECUTORS.clear()
        _EXECUTORS[key] = DrakeExecutor(scenario)
    return _EXECUTORS[key]


def robustness_executors_for(scenario: Scenario) -> RobustnessExecutors:
    """The diagrams of the robustness cases, built once per process and trial setup
    (and the cases asked: a target jump needs an online diagram of its own)."""
    key = _trial_setup_key(scenario) + repr(scenario.robustness.cases)
    if key not in _ROBUSTNESS_EXECUTORS:
        _ROBUSTNESS_EXECUTORS.clear()
        _ROBUSTNESS_EXECUTORS[key] = RobustnessExecutors(scenario)
    return _ROBUSTNESS_EXECUTORS[key]


def reachable_for(scenario: Scenario) -> Callable[[np.ndarray], np.ndarray]:
    """The scenario's reachability check (tpdrake.drake.reachability), built once per process."""

    key = _trial_setup_key(scenario, seed=True)
    if key not in _REACHABLE:
        _REACHABLE.clear()
        _REACHABLE[key] = make_reachable(scenario)
    return _REACHABLE[key]


@dataclass(frozen=True)
class LazyReachable:
    """``reachable(task_params (N, Np)) -> bool (N,)`` that builds the check on first use.

    The paper's strategy and test region never ask, so they never pay for
    building the inverse-kinematics problem.
    """

    scenario: Scenario

    def __call__(self, task_params: np.ndarray) -> np.ndarray:
        return reachable_for(self.scenario)(task_params)


def _demonstrations_for(scenario: Scenario, seed: int, run_index: int, stream) -> Demonstrations:
    key = (repr(scenario.plant), repr(scenario.demonstrations), seed, run_index)
    if key not in _DEMOS:
        while len(_DEMOS) >= _DEMOS_KEPT:
            _DEMOS.pop(next(iter(_DEMOS)))

        _DEMOS[key] = make_demonstrations(scenario, np.random.default_rng(stream))
    return _DEMOS[key]


def contact_filter(scenario: Scenario) -> Callable[[Trial], bool] | None:
    """``accept_trial`` for :func:`learn`: reject failed trials (``trial.diagnostics.failure``:
    the arm touched an obstacle; a measured box never touched, tipped over or dropped);
    None when the scenario keeps them (``exploration.discard_contact_trials``)."""
    if not scenario.exploration.discard_contact_trials:
        return None
    return lambda trial: not trial.diagnostics.failed


def run_seeds(seed: int, run_index: int) -> list[np.random.SeedSequence]:
    """Independent seed streams of one run: demonstrations, learning, tests,
    recording, learning curve (the step-3 refits at the checkpoints)."""
    return np.random.SeedSequence([seed, run_index]).spawn(5)


@dataclass(frozen=True, eq=False)
class QuerySet:
    """The test queries of one run.

    Attributes
    ----------
    queries : array, shape (T, Np)
    inside : array of bool, shape (T,), or None
        Which queries lie in the demonstrated region (``extended`` test region only).
    dropped : int
        Candidates left out because the robot cannot reach them (``extended``).
    components : int
        Components of the GMM over the demonstrated task parameters they come from.
    """

    queries: np.ndarray
    inside: np.ndarray | None = None
    dropped: int = 0
    components: int = 1


def draw_test_queries(
    scenario: Scenario,
    demo_task_params: np.ndarray,
    count: int,
    rng: np.random.Generator,
    reachable: Callable[[np.ndarray], np.ndarray] | None = None,
) -> QuerySet:
    """Test queries of the scenario's ``evaluation.test_region``.

    ``demonstrated``: ``count`` samples of the GMM over the demonstrated task
    parameters (:func:`tpdrake.learner.fit_query_mixture`, with
    ``evaluation.test_query_components`` components). ``extended``:
    uniform over the demonstrated region (:func:`tpdrake.numerics.regions.demonstrated_region`,
    one box per cluster of that GMM) grown by ``evaluation.extension`` on every
    side, candidates that ``reachable`` rejects dropped and counted.

    Parameters
    ----------
    demo_task_params : array, shape (P, Np)
    count : int
        Number of queries T.
    rng : numpy.random.Generator
        The run's test stream (fits the GMM, then draws).
    reachable : callable, optional
        ``reachable(task_params (N, Np)) -> bool (N,)``; None: all reachable.
    """
    components = scenario.evaluation.test_query_components
    if components != "exploration":
        exploration = dataclasses.replace(scenario.exploration, query_components=components)
        scenario = scenario.replace(exploration=exploration)
    mixture = fit_query_mixture(demo_task_params, scenario, rng)
    config = scenario.evaluation
    if count == 0:
        empty = np.empty((0, demo_task_params.shape[1]))
        inside = None if config.test_region == "demonstrated" else np.zeros(0, dtype=bool)
        return QuerySet(empty, inside, components=mixture.n_components)
    if config.test_region == "demonstrated":
        return QuerySet(mixture.sample(count, rng), components=mixture.n_components)
    region = demonstrated_region(demo_task_params, mixture)
    try:
        queries, dropped = region.grow(config.extension).sample(
            count, rng, reachable, max_tries=count * config.max_candidates_per_test
        )
    except RegionError as error:
        raise CampaignError(
            f"extended test region: {error} (evaluation.extension = {config.extension}, "
            f"evaluation.max_candidates_per_test = {config.max_candidates_per_test})"
        ) from None
    return QuerySet(queries, region.contains(queries), dropped, mixture.n_components)


@dataclass(frozen=True)
class RunSpec:
    """What one run needs; picklable (no Drake objects)."""

    scenario: Scenario
    run_index: int
    seed: int
    trials: int
    tests: int
    demos: Demonstrations | None = None
    recorded: int = 3
    robustness: bool = False
    """Run the scenario's robustness cases on the step-3 model (``evaluate --robustness``)."""


def score_predictor(
    executor, predictor, queries: np.ndarray, failures: dict[str, int] | None = None
) -> tuple[list[float], int, float, int]:
    """Errors [m] of a predictor's reproductions of ``queries``, contacts, nearest approach,
    self-contacts.

    The reproductions are :func:`tpdrake.learner.evaluate_predictor`'s; failed
    ones (``diagnostics.failure``) are counted by reason into ``failures`` when
    it is given.

    Parameters
    ----------
    executor : tpdrake.drake.simulation.DrakeExecutor
    predictor : tpdrake.learner.Predictor
    queries : array, shape (T, Np)
    failures : dict of str -> int, optional
        Failure counts by reason, incremented in place.

    Returns
    -------
    errors : list of float, length T
        Final-point error of each reproduction [m].
    contacts : int
        Reproductions that touched an obstacle.
    min_distance : float
        Nearest approach to an obstacle over all reproductions [m] (inf: none).
    self_contacts : int
        Reproductions in which the robot touched itself.
    """
    errors, outcomes = evaluate_predictor(predictor, queries, executor, executor.scenario.layout)
    diagnostics = [outcome.diagnostics for outcome in outcomes]
    if failures is not None:
        for each in diagnostics:
            _count_failure(failures, each)
    contacts = sum(int(each.obstacle_contact) for each in diagnostics)
    distance = min((each.min_obstacle_distance for each in diagnostics), default=math.inf)
    self_contacts = sum(int(each.self_contact) for each in diagnostics)
    return errors.tolist(), contacts, distance, self_contacts


def split_errors(
    errors: dict[str, list[float]], inside: np.ndarray
) -> tuple[dict[str, float | None], dict[str, float | None]]:
    """Mean error per step over the queries inside, and over those outside, a region.

    Parameters
    ----------
    errors : dict of step name -> list of float, each of length T
        Per-query errors [m].
    inside : array of bool, shape (T,)

    Returns
    -------
    inside_means, outside_means : dict of step name -> float or None
        None for a side without any query.
    """
    inside = np.asarray(inside, dtype=bool)

    def mean(values: np.ndarray) -> float | None:
        return float(np.mean(values)) if values.size else None

    means_in = {name: mean(np.asarray(values)[inside]) for name, values in errors.items()}
    means_out = {name: mean(np.asarray(values)[~inside]) for name, values in errors.items()}
    return means_in, means_out


def execute_run(spec: RunSpec, on_trial: Callable[[int], None] | None = None) -> dict:
    """Run the whole procedure once; a JSON-friendly record plus the step-3 model.

    Returns
    -------
    dict
        ``record`` (errors per step and query, learning curve, diagnostics),
        ``model`` (the step-3 :class:`TaskModel`), ``dataset`` (the task
        vectors it was fitted on), ``demos`` and ``recording_queries``.
    """
    scenario = spec.scenario
    demo_seed, learn_seed, test_seed, record_seed, curve_seed = run_seeds(spec.seed, spec.run_index)
    demos = spec.demos
    if demos is None:
        demos = _demonstrations_for(scenario, spec.seed, spec.run_index, demo_seed)
    executor = executor_for(scenario)
    reachable = LazyReachable(scenario)
    started = time.perf_counter()
    # Test queries first, from their own stream: the same for every strategy.
    tests = draw_test_queries(
        scenario, demos.task_params, spec.tests, np.random.default_rng(test_seed), reachable
    )
    exploration_contacts = exploration_self_contacts = 0
    failures: dict[str, int] = {}

    def trial_done(index: int, trial: Trial) -> None:
        nonlocal exploration_contacts, exploration_self_contacts
        exploration_contacts += int(trial.diagnostics.obstacle_contact)
        exploration_self_contacts += int(trial.diagnostics.self_contact)
        _count_failure(failures, trial.diagnostics)
        if on_trial is not None:
            on_trial(index)

    result = learn(
        demos,
        scenario,
        executor,
        np.random.default_rng(learn_seed),
        n_trials=spec.trials,
        on_trial=trial_done,
        accept_trial=contact_filter(scenario),
        reachable=reachable,
        checkpoints=scenario.evaluation.checkpoints,
    )
    queries = tests.queries
    errors: dict[str, list[float]] = {}
    contacts: dict[str, int] = {}
    self_contacts: dict[str, int] = {}
    min_distance: dict[str, float | None] = {}
    test_failures: dict[str, dict[str, int]] = {name: {} for name in STEPS}
    for name in STEPS:
        errors[name], contacts[name], distance, self_contacts[name] = score_predictor(
            executor, result.predictor(STEP_NUMBERS[name]), queries, test_failures[name]
        )
        min_distance[name] = None if math.isinf(distance) else distance
    mean_error = {name: float(np.mean(values)) for name, values in errors.items()}

    # The learning curve: the same queries at every checkpoint; the last one is
    # the final predictors themselves (their errors above, not re-run).
    curve: dict[str, list] = {
        "trials": [],
        "dataset_rows": [],
        "task_model_components": [],
        "task_model_input_features": [],
    }
    curve.update({name: [] for name in CURVE_STEPS})
    curve_rng = np.random.default_rng(curve_seed)
    for checkpoint in result.checkpoints:
        if checkpoint == result.checkpoints[-1]:
            components = result.step3.mixture.n_components
            features = result.step3.input_features
            for name in CURVE_STEPS:
                curve[name].append(mean_error[name])
        else:
            step2, step3 = result.predictors_at(checkpoint, curve_rng)
            components = step3.mixture.n_components
            features = step3.input_features
            for name, predictor in zip(CURVE_STEPS, (step2, step3), strict=True):
                curve[name].append(float(np.mean(score_predictor(executor, predictor, queries)[0])))
        curve["trials"].append(checkpoint.trials)
        curve["dataset_rows"].append(checkpoint.n_rows)
        curve["task_model_components"].append(int(components))
        curve["task_model_input_features"].append(features)
    record = {
        "run": spec.run_index,
        "seed": spec.seed,
        "strategy": scenario.exploration.strategy,
        "test_region": scenario.evaluation.test_region,
        "errors_m": errors,
        "mean_error_m": mean_error,
        "learning_curve": curve,
        "task_model_components": int(result.step3.mixture.n_components),
        "task_model_input_features": result.step3.input_features,
        # Components of the query GMMs (exploration.query_components: auto
        # chooses them per fit): the learner's and the test queries'.
        "query_components": {
            "exploration": int(result.query_mixture.n_components),
            "test": tests.components,
        },
        "test_contacts": contacts,
        "test_self_contacts": self_contacts,
        "test_min_obstacle_distance_m": min_distance,
        "test_candidates_dropped": tests.dropped,
        "exploration_queries": [trial.query.tolist() for trial in result.trials],
        "exploration_trial_errors_m": [trial.error for trial in result.trials],
        "exploration_contacts": exploration_contacts,
        "exploration_self_contacts": exploration_self_contacts,
        "exploration_discarded": sum(not trial.accepted for trial in result.trials),
        "exploration_failures": failures,
        "test_failures": test_failures,
        "queries": queries.tolist(),
        "n_demos": demos.n_demos,
        "tensor_gmm_iterations": int(result.encoded.fit.n_iter),
        "demonstration_outcomes": scenario.exploration.demonstration_outcomes,
        # Executions spent replaying the demonstrations' own models before
        # exploration (exploration.demonstration_outcomes: measured), with what
        # they touched; a discarded replay keeps its recorded task parameters.
        "demonstration_replays": len(result.replays),
        "demonstration_replay_errors_m": [replay.error for replay in result.replays],
        "demonstration_replay_contacts": sum(
            int(replay.diagnostics.obstacle_contact) for replay in result.replays
        ),
        "demonstration_replays_discarded": sum(not replay.accepted for replay in result.replays),
    }
    if spec.robustness:
        robustness_started = time.perf_counter()
        record["robustness"] = run_cases(
            scenario,
            robustness_executors_for(scenario),
            result.step3,
            queries,
            robustness_seed(spec.seed, spec.run_index),
        )
        record["robustness_wall_time_s"] = time.perf_counter() - robustness_started
    if tests.inside is not None:
        record["queries_inside"] = tests.inside.tolist()
        record["errors_inside_m"], record["errors_outside_m"] = split_errors(errors, tests.inside)
    record["wall_time_s"] = time.perf_counter() - started
    recording_queries = draw_test_queries(
        scenario,
        demos.task_params,
        spec.recorded,
        np.random.default_rng(record_seed),
        reachable,
    ).queries
    return {
        "record": record,
        "model": result.step3,
        "dataset": result.dataset,
        "demos": demos,
        "recording_queries": recording_queries,
    }


def _count_failure(counts: dict[str, int], diagnostics) -> None:
    """Count a failed trial under its reason (``diagnostics.failure``)."""
    if diagnostics.failure:
        counts[diagnostics.failure] = counts.get(diagnostics.failure, 0) + 1
