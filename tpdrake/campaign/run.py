"""The paper's campaign (section III): runs of the three steps, errors per step.

For each of R runs, with its own seeds derived from the campaign seed:
demonstrations (generated, or the user's); T test queries, drawn *before*
exploration from a stream of their own (so every exploration strategy meets
the same ones): from the demonstrated task-parameter distribution
(``evaluation.test_region: demonstrated``, the paper's) or uniformly over
the demonstrated region grown by ``evaluation.extension`` on every side,
keeping only targets the robot can reach (``extended``; the queries inside
and outside the demonstrated region are also scored apart); then the three
steps with exploration trials executed in Drake, and each test query
reproduced in Drake with the predictor of step 1, 2 and 3. A run's error for
a step is the mean final-point error over its T queries. At the trial counts
of ``evaluation.checkpoints`` the step-2 predictor and a step-3 model fitted
on the data gathered so far are scored on the same queries: the learning
curve (its last point is the final trial count, equal to the step errors).

A campaign writes each finished run to ``DIR/runs/`` as it completes
(atomically), so an interrupted campaign resumes where it stopped; runs are
independent, so ``--jobs J`` worker processes (or a Dask cluster) give
bit-for-bit the same numbers as one process.

:func:`run_comparison` runs one campaign per exploration strategy into
``DIR/<strategy>/`` with the same seeds, demonstrations and test queries (a
paired comparison), all (strategy, run) pairs in one pool, and writes
``comparison.json``, ``learning_curves.png`` and ``summary.md``.

The campaign runs and stores; what it writes besides the run records comes
from :mod:`tpdrake.campaign.reports` (results.json's summary, the comparison, the
plots) and :mod:`tpdrake.drake.recording` (recording.html and paths.png of run 0).
Trials and test queries go through the learner's own path
(:func:`tpdrake.learner.learn`, :func:`tpdrake.learner.evaluate_predictor`)
with the Drake executor; the diagnostics come with each outcome.
"""

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from tqdm import tqdm

from tpdrake.campaign.reports import (
    CURVE_STEPS,
    STEPS,
    check_paired_settings,
    compare_results,
    comparison_markdown,
    plot_errors,
    plot_learning_curve,
    plot_learning_curves,
    summarise,
)
from tpdrake.config import (
    EvaluationConfig,
    ExplorationConfig,
    Scenario,
    ScenarioError,
    TaskModelConfig,
    validate_scenario,
)
from tpdrake.errors import UserError
from tpdrake.files import save_npz_atomic, write_text_atomic
from tpdrake.learner import Trial, evaluate_predictor, fit_query_mixture, learn, timed_like
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.regions import RegionError, demonstrated_region
from tpdrake.numerics.task_model import TaskModel

RESULTS_FORMAT_VERSION = 2


class CampaignError(UserError, ValueError):
    """A campaign that cannot run as asked (the message says what to change)."""


# Per worker process: one executor and one reachability check per trial setup,
# and the demonstrations of the last few runs (a comparison runs the same run
# for every strategy). Diagrams are built where they run, never pickled.
_EXECUTORS: dict[str, object] = {}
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
        )
    )


def _executor_for(scenario: Scenario):
    from tpdrake.drake.simulation import DrakeExecutor

    key = _trial_setup_key(scenario)
    if key not in _EXECUTORS:
        _EXECUTORS.clear()
        _EXECUTORS[key] = DrakeExecutor(scenario)
    return _EXECUTORS[key]


def reachable_for(scenario: Scenario) -> Callable[[np.ndarray], np.ndarray]:
    """The scenario's reachability check (tpdrake.drake.reachability), built once per process."""
    from tpdrake.drake.reachability import make_reachable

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
        from tpdrake.drake.planning import make_demonstrations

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
    """

    queries: np.ndarray
    inside: np.ndarray | None = None
    dropped: int = 0


def draw_test_queries(
    scenario: Scenario,
    demo_task_params: np.ndarray,
    count: int,
    rng: np.random.Generator,
    reachable: Callable[[np.ndarray], np.ndarray] | None = None,
) -> QuerySet:
    """Test queries of the scenario's ``evaluation.test_region``.

    ``demonstrated``: ``count`` samples of the GMM over the demonstrated task
    parameters (:func:`tpdrake.learner.fit_query_mixture`). ``extended``:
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
    mixture = fit_query_mixture(demo_task_params, scenario, rng)
    config = scenario.evaluation
    if count == 0:
        empty = np.empty((0, demo_task_params.shape[1]))
        inside = None if config.test_region == "demonstrated" else np.zeros(0, dtype=bool)
        return QuerySet(empty, inside)
    if config.test_region == "demonstrated":
        return QuerySet(mixture.sample(count, rng))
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
    return QuerySet(queries, region.contains(queries), dropped)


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


def _score(
    executor, predictor, queries: np.ndarray, failures: dict[str, int] | None = None
) -> tuple[list[float], int, float]:
    """Errors [m] of a predictor's reproductions of ``queries``, contacts, nearest approach.

    The reproductions are :func:`tpdrake.learner.evaluate_predictor`'s; failed
    ones (``diagnostics.failure``) are counted by reason into ``failures`` when
    it is given.
    """
    errors, outcomes = evaluate_predictor(predictor, queries, executor, executor.scenario.layout)
    diagnostics = [outcome.diagnostics for outcome in outcomes]
    if failures is not None:
        for each in diagnostics:
            _count_failure(failures, each)
    contacts = sum(int(each.obstacle_contact) for each in diagnostics)
    distance = min((each.min_obstacle_distance for each in diagnostics), default=math.inf)
    return errors.tolist(), contacts, distance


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
    executor = _executor_for(scenario)
    reachable = LazyReachable(scenario)
    started = time.perf_counter()
    # Test queries first, from their own stream: the same for every strategy.
    tests = draw_test_queries(
        scenario, demos.task_params, spec.tests, np.random.default_rng(test_seed), reachable
    )
    exploration_contacts = 0
    failures: dict[str, int] = {}

    def trial_done(index: int, trial: Trial) -> None:
        nonlocal exploration_contacts
        exploration_contacts += int(trial.diagnostics.obstacle_contact)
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
    min_distance: dict[str, float | None] = {}
    test_failures: dict[str, dict[str, int]] = {name: {} for name in STEPS}
    for step, name in enumerate(STEPS, start=1):
        errors[name], contacts[name], distance = _score(
            executor, result.predictor(step), queries, test_failures[name]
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
                curve[name].append(float(np.mean(_score(executor, predictor, queries)[0])))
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
        "test_contacts": contacts,
        "test_min_obstacle_distance_m": min_distance,
        "test_candidates_dropped": tests.dropped,
        "exploration_queries": [trial.query.tolist() for trial in result.trials],
        "exploration_trial_errors_m": [trial.error for trial in result.trials],
        "exploration_contacts": exploration_contacts,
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


def _fingerprint(scenario: Scenario, runs: int, trials: int, tests: int, seed: int, demos):
    digest = None
    if demos is not None:
        hasher = hashlib.sha256()
        for array in (demos.t, demos.positions, demos.task_params):
            hasher.update(np.ascontiguousarray(array).tobytes())
        digest = hasher.hexdigest()
    return {
        "format_version": RESULTS_FORMAT_VERSION,
        "scenario": asdict(scenario),
        "runs": runs,
        "trials": trials,
        "tests": tests,
        "seed": seed,
        "demos_sha256": digest,
    }


def write_json_atomic(path: Path, data) -> None:
    """Write JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


class Progress:
    """The campaign's progress on stderr through tqdm: runs done, rate and ETA,
    and in one process the current run's trial. Off when stderr is not a
    terminal, unless ``enabled`` says otherwise."""

    def __init__(self, total_runs: int, done_runs: int, trials: int, enabled: bool | None = None):
        self.trials = trials
        self._bar = tqdm(
            total=total_runs,
            initial=done_runs,
            desc="runs",
            unit="run",
            file=sys.stderr,
            dynamic_ncols=True,
            disable=not (sys.stderr.isatty() if enabled is None else enabled),
        )

    def trial_done(self, index: int) -> None:
        """Trial ``index`` (from 0) of the current run is done."""
        if not self._bar.disable:
            self._bar.set_postfix_str(f"trial {index + 1}/{self.trials}", refresh=False)
            self._bar.update(0)  # redraws at most every tqdm's mininterval

    def run_done(self) -> None:
        self._bar.set_postfix_str("", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def _run_path(out_dir: Path, index: int) -> Path:
    return out_dir / "runs" / f"run_{index:03d}.json"


def _model_path(out_dir: Path, index: int) -> Path:
    return out_dir / "runs" / f"run_{index:03d}_model.npz"


def _iter_local(specs: list[RunSpec], jobs: int, progress: Progress) -> Iterable[dict]:
    if jobs <= 1:
        for spec in specs:
            yield execute_run(spec, on_trial=progress.trial_done)
        return
    context = get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [pool.submit(execute_run, spec) for spec in specs]
        for future in as_completed(futures):
            yield future.result()


def _connect_dask(scheduler: str):
    """A Dask client of the scheduler at ``scheduler``, or a clear CampaignError."""
    try:
        from distributed import Client
    except ImportError:
        raise CampaignError(
            "--scheduler needs the Dask `distributed` package: pip install 'tpdrake[dask]'"
        ) from None
    try:
        return Client(scheduler, timeout="5s")
    except (OSError, TimeoutError) as error:
        raise CampaignError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None


def _iter_dask(specs: list[RunSpec], client) -> Iterable[dict]:
    from distributed import as_completed as dask_completed

    with client:
        futures = client.map(execute_run, specs, pure=False)
        for future in dask_completed(futures):
            yield future.result()


class _CampaignFolder:
    """One campaign's folder: its fingerprint, finished runs and final outputs."""

    def __init__(
        self,
        scenario: Scenario,
        out_dir: Path,
        *,
        runs: int,
        trials: int,
        tests: int,
        seed: int,
        demos: Demonstrations | None,
        overrides: Sequence[str],
    ):
        self.scenario = scenario
        self.out_dir = out_dir
        self.runs, self.trials, self.tests, self.seed = runs, trials, tests, seed
        self.demos = demos
        self.overrides = list(overrides)
        self.fingerprint = _fingerprint(scenario, runs, trials, tests, seed, demos)
        self.first_run: dict | None = None
        self.pending: list[int] = []

    @property
    def manifest(self) -> Path:
        return self.out_dir / "campaign.json"

    def check(self) -> None:
        """Refuse a folder that is not one or holds a campaign with other arguments."""
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise CampaignError(f"{self.out_dir} exists and is not a folder; give another -o DIR")
        if not self.manifest.exists():
            return
        try:
            stored = json.loads(self.manifest.read_text())
        except json.JSONDecodeError:
            stored = None
        version = stored.get("format_version") if isinstance(stored, dict) else None
        if version != RESULTS_FORMAT_VERSION:
            raise CampaignError(
                f"{self.out_dir} holds a campaign in results format {version}, this tpdrake "
                f"writes format {RESULTS_FORMAT_VERSION}; use another -o DIR or delete that one"
            )
        if stored != self.fingerprint:
            raise CampaignError(
                f"{self.out_dir} holds a campaign with other arguments (scenario, --set, runs, "
                "trials, tests, seed or demonstrations); use another -o DIR or delete that one"
            )

    def open(self) -> list[RunSpec]:
        """Write the manifest if new; the specs of the runs still missing."""
        if not self.manifest.exists():
            write_json_atomic(self.manifest, self.fingerprint)
        self.pending = [i for i in range(self.runs) if not _run_path(self.out_dir, i).exists()]
        recorded = self.scenario.evaluation.recorded_reproductions
        return [
            RunSpec(self.scenario, i, self.seed, self.trials, self.tests, self.demos, recorded)
            for i in self.pending
        ]

    def store(self, output: dict) -> None:
        """Write one finished run (model, recording inputs of run 0, record last)."""
        index = output["record"]["run"]
        output["model"].save(_model_path(self.out_dir, index))
        if index == 0:
            self.first_run = output
            save_npz_atomic(
                self.out_dir / "runs" / "run_000_recording.npz",
                queries=output["recording_queries"],
                t=output["demos"].t,
                positions=output["demos"].positions,
                task_params=output["demos"].task_params,
            )
        write_json_atomic(_run_path(self.out_dir, index), output["record"])

    def finish(self, *, started: float, jobs: int, record: bool) -> dict:
        """Summarise every run into results.json, the plots and (optionally) the recording."""
        records = [json.loads(_run_path(self.out_dir, i).read_text()) for i in range(self.runs)]
        results = summarise(
            self.scenario,
            records,
            runs=self.runs,
            seed=self.seed,
            trials=self.trials,
            tests=self.tests,
        )
        results["overrides"] = self.overrides
        results["wall_time_s"] = time.perf_counter() - started
        results["jobs"] = jobs
        results["resumed_runs"] = self.runs - len(self.pending)
        plot_errors(results, self.out_dir / "errors.png")
        plot_learning_curve(results, self.out_dir / "learning_curve.png")
        if record:
            from tpdrake.drake.recording import record_reproductions

            model = (
                self.first_run["model"]
                if self.first_run
                else TaskModel.load(_model_path(self.out_dir, 0))
            )
            with np.load(self.out_dir / "runs" / "run_000_recording.npz") as data:
                demo_arrays = {key: data[key] for key in data.files}
            queries = demo_arrays.pop("queries")
            record_reproductions(
                self.scenario,
                model,
                Demonstrations(**demo_arrays),
                queries,
                html_path=self.out_dir / "recording.html",
                plot_path=self.out_dir / "paths.png",
            )
        write_json_atomic(self.out_dir / "results.json", results)
        return results


def _prepare(scenario, runs, trials, tests, jobs, demos):
    if runs < 1 or tests < 1 or trials < 0 or jobs < 1:
        raise CampaignError("need runs >= 1, tests >= 1, trials >= 0 and jobs >= 1")
    if demos is not None:
        demos.check_fits(scenario.n_dof, scenario.n_task_params, source="--demos")
        scenario = timed_like(scenario, demos)
    return scenario


def _execute(
    folders: dict[str, _CampaignFolder],
    specs: list[RunSpec],
    *,
    jobs: int,
    client,
    progress: bool | None,
    trials: int,
) -> None:
    """Run ``specs`` in one pool; store each finished run in its strategy's folder."""
    total = sum(folder.runs for folder in folders.values())
    bar = Progress(total, total - len(specs), trials, progress)
    outputs = _iter_dask(specs, client) if client else _iter_local(specs, jobs, bar)
    try:
        for output in outputs:
            folders[output["record"]["strategy"]].store(output)
            bar.run_done()
    finally:
        bar.close()


def run_campaign(
    scenario: Scenario,
    out_dir: str | os.PathLike,
    *,
    runs: int,
    trials: int,
    tests: int,
    seed: int,
    jobs: int = 1,
    demos: Demonstrations | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    record: bool = True,
    overrides: Sequence[str] = (),
) -> dict:
    """Run (or resume) a campaign into ``out_dir`` and write its results.

    Writes ``runs/run_NNN.json`` per finished run, then ``results.json``,
    ``errors.png``, ``learning_curve.png``, and with ``record``
    ``paths.png`` and ``recording.html``. Re-running with the same
    arguments skips finished runs; other arguments on a folder holding a
    campaign are refused. ``overrides`` (the command line's ``KEY=VALUE``
    scenario changes, already applied to ``scenario``) is recorded in
    results.json.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    scenario = _prepare(scenario, runs, trials, tests, jobs, demos)
    folder = _CampaignFolder(
        scenario,
        Path(out_dir),
        runs=runs,
        trials=trials,
        tests=tests,
        seed=seed,
        demos=demos,
        overrides=overrides,
    )
    folder.check()
    # Connect first: an unreachable scheduler must leave no folder behind.
    client = _connect_dask(scheduler) if scheduler else None
    started = time.perf_counter()
    specs = folder.open()
    _execute(
        {scenario.exploration.strategy: folder},
        specs,
        jobs=jobs,
        client=client,
        progress=progress,
        trials=trials,
    )
    return folder.finish(started=started, jobs=jobs, record=record)


def _with_strategy(scenario: Scenario, name: str) -> Scenario:
    from dataclasses import replace

    changed = scenario.replace(exploration=replace(scenario.exploration, strategy=name))
    validate_scenario(changed, source="--strategies")
    return changed


def _load_reference(path: Path) -> tuple[str, dict]:
    """``(label, results.json)`` of a reference campaign (its folder or the file)."""
    file = path / "results.json" if path.is_dir() else path
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignError(
            f"--reference {path}: no results.json there; give a finished campaign's folder"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CampaignError(f"--reference {path}: not a readable results.json ({error})") from None
    if not isinstance(data, dict) or "per_run" not in data or "summary" not in data:
        raise CampaignError(f"--reference {file}: not a campaign's results.json (no per_run)")
    # The learning curve's checkpoints do not change the final errors: left out.
    overrides = " ".join(
        each
        for each in data.get("overrides", [])
        if not str(each).startswith("evaluation.checkpoints=")
    )
    label = f"{data.get('strategy', '?')}{' ' + overrides if overrides else ''} ({file.parent})"
    return label, data


def run_comparison(
    scenario: Scenario,
    out_dir: str | os.PathLike,
    *,
    strategies: Sequence[str],
    runs: int,
    trials: int,
    tests: int,
    seed: int,
    jobs: int = 1,
    demos: Demonstrations | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    record: bool = False,
    overrides: Sequence[str] = (),
    reference: str | os.PathLike | None = None,
) -> dict:
    """Run (or resume) one campaign per strategy, paired, and compare them.

    Every strategy gets the same seeds, hence the same demonstrations and
    test queries; ``out_dir/<strategy>/`` is an ordinary campaign folder (the
    :func:`run_campaign` format: ``tpdrake evaluate --strategy NAME`` with the
    same arguments on it resumes or reproduces it). All (strategy, run)
    pairs go to one pool of ``jobs`` processes (or the Dask scheduler), run
    by run, so a worker plans a run's demonstrations once for all strategies.
    Writes ``comparison.json``, ``learning_curves.png`` (step 3, median and
    interquartile band per strategy) and ``summary.md``. ``record`` writes
    each strategy's Meshcat recording and paths plot (off by default: one
    recording per strategy costs time and says little more). ``reference``
    (a campaign folder or its results.json, e.g. the paper's settings run by
    ``tpdrake evaluate`` with the same seed, runs and tests) replaces the
    comparison's own ``demonstrated`` as the reference of the "trials to
    reach" column and the paired differences; it must be paired (same
    seed, runs, tests and test queries run by run).

    Returns
    -------
    dict
        The content of ``comparison.json``.
    """
    names = [name.strip() for name in strategies]
    if not names or any(not name for name in names):
        raise CampaignError("--strategies needs a comma-separated list of strategy names")
    if len(set(names)) != len(names):
        raise CampaignError(f"--strategies lists a strategy twice: {','.join(names)}")
    scenario = _prepare(scenario, runs, trials, tests, jobs, demos)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CampaignError(f"{out} exists and is not a folder; give another -o DIR")
    try:
        scenarios = {name: _with_strategy(scenario, name) for name in names}
    except ScenarioError as error:
        raise CampaignError(str(error)) from None
    folders = {
        name: _CampaignFolder(
            scenarios[name],
            out / name,
            runs=runs,
            trials=trials,
            tests=tests,
            seed=seed,
            demos=demos,
            overrides=overrides,
        )
        for name in names
    }
    for folder in folders.values():
        folder.check()
    reference_result = None if reference is None else _load_reference(Path(reference))
    if reference_result is not None:  # what can be checked before the runs
        asked = {
            "scenario": scenario.name,
            "seed": seed,
            "runs": runs,
            "tests": tests,
            "test_region": scenario.evaluation.test_region,
        }
        try:
            check_paired_settings(asked, reference_result[1], f"--reference {reference}")
        except ValueError as error:
            raise CampaignError(str(error)) from None
    client = _connect_dask(scheduler) if scheduler else None
    started = time.perf_counter()
    pending = {
        name: {spec.run_index: spec for spec in folder.open()} for name, folder in folders.items()
    }
    # Run-major order: the strategies of a run are neighbours in the queue.
    specs = [pending[name][i] for i in range(runs) for name in names if i in pending[name]]
    _execute(folders, specs, jobs=jobs, client=client, progress=progress, trials=trials)
    results = {
        name: folder.finish(started=started, jobs=jobs, record=record)
        for name, folder in folders.items()
    }
    try:
        comparison = compare_results(results, reference_result)
    except ValueError as error:
        raise CampaignError(str(error)) from None
    comparison.update(
        {
            "scenario": scenario.name,
            "runs": runs,
            "trials": trials,
            "tests": tests,
            "seed": seed,
            "overrides": list(overrides),
            "test_region": scenario.evaluation.test_region,
            "wall_time_s": time.perf_counter() - started,
            "jobs": jobs,
            "resumed_runs": sum(r["resumed_runs"] for r in results.values()),
        }
    )
    plot_learning_curves(results, out / "learning_curves.png")
    write_text_atomic(out / "summary.md", comparison_markdown(comparison))
    write_json_atomic(out / "comparison.json", comparison)
    return comparison
