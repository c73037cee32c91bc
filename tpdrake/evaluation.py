"""The paper's campaign (section III): runs of the three steps, errors per step, plots.

For each of R runs, with its own seed derived from the campaign seed:
demonstrations (generated, or the user's), the three steps with exploration
trials executed in Drake, then T test queries sampled from the demonstrated
task parameters, each reproduced in Drake with the predictor of step 1, 2
and 3. A run's error for a step is the mean final-point error over its T
queries.

A campaign writes each finished run to ``DIR/runs/`` as it completes
(atomically), so an interrupted campaign resumes where it stopped; runs are
independent, so ``--jobs J`` worker processes (or a Dask cluster) give
bit-for-bit the same numbers as one process.
"""

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from tpdrake.demonstrations import Demonstrations, generate_reaching
from tpdrake.files import atomic_path, save_npz_atomic, write_text_atomic
from tpdrake.learner import final_point_error, learn, timed_like
from tpdrake.scenario import Scenario
from tpdrake.task_model import TaskModel

STEPS = ("demonstrations", "exploration", "task_model")
"""Names of the three steps, in order, as used in results.json."""

RESULTS_FORMAT_VERSION = 1


class CampaignError(ValueError):
    """A campaign that cannot run as asked (the message says what to change)."""


def make_demonstrations(
    scenario: Scenario, rng: np.random.Generator, count: int | None = None
) -> Demonstrations:
    """Generate the scenario's demonstrations (reaching: minimum jerk; wam: planned;
    push: the pushing teacher in Drake)."""
    config = scenario.demonstrations
    count = config.count if count is None else count
    if count < 2:
        raise CampaignError(f"need at least 2 demonstrations, asked for {count}")
    if config.generator == "reaching":
        return generate_reaching(config, rng, count)
    if config.generator == "push":
        from tpdrake.pushing import generate_push_demonstrations

        return generate_push_demonstrations(scenario, count, rng)
    from tpdrake.planning import generate_wam_demonstrations

    return generate_wam_demonstrations(scenario, count, rng)


# One executor per worker process and scenario: diagrams are built where they
# run, never pickled.
_EXECUTORS: dict[str, object] = {}


def _executor_for(scenario: Scenario):
    from tpdrake.simulation import DrakeExecutor

    key = repr(scenario)
    if key not in _EXECUTORS:
        _EXECUTORS.clear()
        _EXECUTORS[key] = DrakeExecutor(scenario)
    return _EXECUTORS[key]


def contact_filter(scenario: Scenario, executor) -> Callable | None:
    """``accept_trial`` for :func:`learn`: reject failed trials (``diagnostics.failure``:
    the arm touched an obstacle; a measured box never touched, tipped over or dropped)."""
    if not scenario.exploration.discard_contact_trials:
        return None
    return lambda trial: not executor.last_result.diagnostics.failed


def run_seeds(seed: int, run_index: int) -> list[np.random.SeedSequence]:
    """Independent seed streams of one run: demonstrations, learning, tests, recording."""
    return np.random.SeedSequence([seed, run_index]).spawn(4)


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


def execute_run(spec: RunSpec, on_trial: Callable[[int], None] | None = None) -> dict:
    """Run the whole procedure once; a JSON-friendly record plus the step-3 model.

    Returns
    -------
    dict
        ``record`` (errors per step and query, diagnostics), ``model``
        (the step-3 :class:`TaskModel`), ``demos`` and ``recording_queries``.
    """
    scenario = spec.scenario
    demo_seed, learn_seed, test_seed, record_seed = run_seeds(spec.seed, spec.run_index)
    demos = spec.demos
    if demos is None:
        demos = make_demonstrations(scenario, np.random.default_rng(demo_seed))
    executor = _executor_for(scenario)
    started = time.perf_counter()
    exploration_contacts = 0
    failures: dict[str, int] = {}

    def trial_done(index, trial):
        nonlocal exploration_contacts
        exploration_contacts += int(executor.last_result.diagnostics.obstacle_contact)
        _count_failure(failures, executor.last_result.diagnostics)
        if on_trial is not None:
            on_trial(index)

    result = learn(
        demos,
        scenario,
        executor,
        np.random.default_rng(learn_seed),
        n_trials=spec.trials,
        on_trial=trial_done,
        accept_trial=contact_filter(scenario, executor),
    )
    queries = result.query_mixture.sample(spec.tests, np.random.default_rng(test_seed))
    errors: dict[str, list[float]] = {}
    contacts: dict[str, int] = {}
    min_distance: dict[str, float | None] = {}
    test_failures: dict[str, dict[str, int]] = {name: {} for name in STEPS}
    for step, name in enumerate(STEPS, start=1):
        predictor = result.predictor(step)
        step_errors = []
        step_contacts = 0
        step_distance = math.inf
        for query in queries:
            trial = executor.run(predictor.predict(query), query)
            step_errors.append(final_point_error(query, trial.measured, scenario.n_goal_params))
            step_contacts += int(trial.diagnostics.obstacle_contact)
            _count_failure(test_failures[name], trial.diagnostics)
            step_distance = min(step_distance, trial.diagnostics.min_obstacle_distance)
        errors[name] = step_errors
        contacts[name] = step_contacts
        min_distance[name] = None if math.isinf(step_distance) else step_distance
    record = {
        "run": spec.run_index,
        "seed": spec.seed,
        "errors_m": errors,
        "mean_error_m": {name: float(np.mean(values)) for name, values in errors.items()},
        "test_contacts": contacts,
        "test_min_obstacle_distance_m": min_distance,
        "exploration_trial_errors_m": [trial.error for trial in result.trials],
        "exploration_contacts": exploration_contacts,
        "exploration_discarded": sum(not trial.accepted for trial in result.trials),
        "exploration_failures": failures,
        "test_failures": test_failures,
        "queries": queries.tolist(),
        "n_demos": demos.n_demos,
        "tensor_gmm_iterations": int(result.encoded.fit.n_iter),
        "wall_time_s": time.perf_counter() - started,
    }
    recording_queries = result.query_mixture.sample(
        spec.recorded, np.random.default_rng(record_seed)
    )
    return {
        "record": record,
        "model": result.step3,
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
    """A one-line progress bar on stderr, silent when stderr is not a terminal."""

    def __init__(self, total_runs: int, trials: int, enabled: bool | None = None):
        self.total_runs = total_runs
        self.trials = trials
        self.done_runs = 0
        self.enabled = sys.stderr.isatty() if enabled is None else enabled

    def show(self, trial: int | None = None) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done_runs / max(self.total_runs, 1))
        bar = "#" * filled + "-" * (width - filled)
        extra = f" trial {trial + 1}/{self.trials}" if trial is not None else ""
        sys.stderr.write(f"\r[{bar}] run {self.done_runs}/{self.total_runs}{extra}   ")
        sys.stderr.flush()

    def run_done(self) -> None:
        self.done_runs += 1
        self.show()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _run_path(out_dir: Path, index: int) -> Path:
    return out_dir / "runs" / f"run_{index:03d}.json"


def _model_path(out_dir: Path, index: int) -> Path:
    return out_dir / "runs" / f"run_{index:03d}_model.npz"


def _iter_local(specs: list[RunSpec], jobs: int, progress: Progress) -> Iterable[dict]:
    if jobs <= 1:
        for spec in specs:
            yield execute_run(spec, on_trial=progress.show)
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
) -> dict:
    """Run (or resume) a campaign into ``out_dir`` and write its results.

    Writes ``runs/run_NNN.json`` per finished run, then ``results.json``,
    ``errors.png``, ``paths.png`` and ``recording.html``. Re-running with
    the same arguments skips finished runs; other arguments on a folder
    holding a campaign are refused.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    if runs < 1 or tests < 1 or trials < 0 or jobs < 1:
        raise CampaignError("need runs >= 1, tests >= 1, trials >= 0 and jobs >= 1")
    if demos is not None:
        demos.check_fits(scenario.n_dof, scenario.n_task_params, source="--demos")
        scenario = timed_like(scenario, demos)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise CampaignError(f"{out_dir} exists and is not a folder; give another -o DIR")
    # Connect first: an unreachable scheduler must leave no folder behind.
    client = _connect_dask(scheduler) if scheduler else None
    fingerprint = _fingerprint(scenario, runs, trials, tests, seed, demos)
    manifest = out_dir / "campaign.json"
    if manifest.exists():
        try:
            stored = json.loads(manifest.read_text())
        except json.JSONDecodeError:
            stored = None
        if stored != fingerprint:
            raise CampaignError(
                f"{out_dir} holds a campaign with other arguments (scenario, runs, trials, "
                "tests, seed or demonstrations); use another -o DIR or delete that one"
            )
    else:
        write_json_atomic(manifest, fingerprint)
    started = time.perf_counter()
    pending = [i for i in range(runs) if not _run_path(out_dir, i).exists()]
    specs = [
        RunSpec(scenario, i, seed, trials, tests, demos, scenario.evaluation.recorded_reproductions)
        for i in pending
    ]
    bar = Progress(runs, trials, progress)
    bar.done_runs = runs - len(pending)
    bar.show()
    first_run: dict | None = None
    outputs = _iter_dask(specs, client) if client else _iter_local(specs, jobs, bar)
    for output in outputs:
        index = output["record"]["run"]
        output["model"].save(_model_path(out_dir, index))
        if index == 0:
            first_run = output
            save_npz_atomic(
                out_dir / "runs" / "run_000_recording.npz",
                queries=output["recording_queries"],
                t=output["demos"].t,
                positions=output["demos"].positions,
                task_params=output["demos"].task_params,
            )
        write_json_atomic(_run_path(out_dir, index), output["record"])
        bar.run_done()
    bar.close()
    records = [json.loads(_run_path(out_dir, i).read_text()) for i in range(runs)]
    results = summarise(scenario, records, runs=runs, seed=seed, trials=trials, tests=tests)
    results["wall_time_s"] = time.perf_counter() - started
    results["jobs"] = jobs
    results["resumed_runs"] = runs - len(pending)
    plot_errors(results, out_dir / "errors.png")
    if record:
        model = first_run["model"] if first_run else TaskModel.load(_model_path(out_dir, 0))
        with np.load(out_dir / "runs" / "run_000_recording.npz") as data:
            demo_arrays = {key: data[key] for key in data.files}
        queries = demo_arrays.pop("queries")
        record_reproductions(
            scenario,
            model,
            Demonstrations(**demo_arrays),
            queries,
            html_path=out_dir / "recording.html",
            plot_path=out_dir / "paths.png",
        )
    write_json_atomic(out_dir / "results.json", results)
    return results


def summarise(
    scenario: Scenario, records: list[dict], *, runs: int, seed: int, trials: int, tests: int
) -> dict:
    """results.json content from the run records (without wall time)."""
    errors = {name: [record["mean_error_m"][name] for record in records] for name in STEPS}
    summary = {}
    for name, values in errors.items():
        q1, median, q3 = np.percentile(values, [25, 50, 75])
        summary[name] = {
            "median_m": float(median),
            "q1_m": float(q1),
            "q3_m": float(q3),
            "mean_m": float(np.mean(values)),
            "max_m": float(np.max(values)),
        }
    contacts = {name: int(sum(r["test_contacts"][name] for r in records)) for name in STEPS}
    exploration_contacts = int(sum(r["exploration_contacts"] for r in records))
    exploration_trials = int(sum(len(r["exploration_trial_errors_m"]) for r in records))
    return {
        "scenario": scenario.name,
        "runs": runs,
        "seed": seed,
        "trials": trials,
        "tests": tests,
        "errors_m": errors,
        "summary": summary,
        "test_contacts": contacts,
        "exploration_contacts": exploration_contacts,
        "exploration_discarded": int(sum(r["exploration_discarded"] for r in records)),
        "exploration_trials": exploration_trials,
        "exploration_failures": _merge_counts(r.get("exploration_failures", {}) for r in records),
        "test_failures": {
            name: _merge_counts(r.get("test_failures", {}).get(name, {}) for r in records)
            for name in STEPS
        },
        "per_run": records,
    }


def _merge_counts(counts: Iterable[dict[str, int]]) -> dict[str, int]:
    """Sum of failure counts by reason."""
    total: dict[str, int] = {}
    for count in counts:
        for reason, number in count.items():
            total[reason] = total.get(reason, 0) + number
    return total


def plot_errors(results: dict, path: Path) -> None:
    """Box plots of the per-run errors of each step (the paper's Figs. 2-3), in mm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(4.5, 3.5), dpi=120)
    data = [np.asarray(results["errors_m"][name]) * 1000.0 for name in STEPS]
    axes.boxplot(data, tick_labels=["1", "2", "3"])
    axes.set_xlabel("step")
    axes.set_ylabel("final-point error [mm]")
    axes.set_title(
        f"{results['scenario']}: {results['runs']} runs, {results['trials']} trials",
        fontsize=10,
    )
    axes.grid(axis="y", alpha=0.3)
    figure.tight_layout()
    _save_figure(figure, path)
    plt.close(figure)


def _save_figure(figure, path: Path) -> None:
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format=path.suffix.lstrip(".") or "png")


def record_reproductions(
    scenario: Scenario,
    model: TaskModel,
    demos: Demonstrations,
    queries: np.ndarray,
    *,
    html_path: Path | None,
    plot_path: Path | None = None,
) -> list:
    """Reproduce ``model`` for each query in Drake, one after another, into a recording.

    The Meshcat scene shows the demonstrations' tip paths in grey, the
    targets (green; for a measured body such as the box, its goal), each
    reproduction's tip trace in red and the measured body's trace in blue,
    growing as it plays (the body itself moves in the recording). Returns
    the trial results.
    """
    from tpdrake.recording import (
        BODY_TRACE_RGBA,
        draw_growing_trace,
        draw_paths,
        draw_targets,
        finish_recording,
        local_meshcat,
    )
    from tpdrake.simulation import DrakeExecutor

    if html_path is None:
        executor = DrakeExecutor(scenario)
        demo_tips = _demo_tip_paths(scenario, demos, executor)
        targets = executor.goal_points(queries)
        results = [executor.run(model.predict(query), query) for query in queries]
    else:
        results = []
        with local_meshcat() as meshcat:
            executor = DrakeExecutor(scenario, meshcat=meshcat)
            demo_tips = _demo_tip_paths(scenario, demos, executor)
            targets = executor.goal_points(queries)
            visualizer = executor.trial_diagram.visualizer
            assert visualizer is not None  # a Meshcat was given
            draw_paths(meshcat, demo_tips)
            draw_targets(meshcat, targets)
            visualizer.StartRecording()
            # Trials follow each other in the recording, each from rest.
            gap = math.ceil(executor.duration + 0.5)
            for i, query in enumerate(queries):
                trial = executor.run(model.predict(query), query, start_time=float(i * gap))
                results.append(trial)
                draw_growing_trace(meshcat, f"reproduction_{i}", trial.times, trial.tip_positions)
                if trial.body_positions is not None:
                    draw_growing_trace(
                        meshcat, f"body_{i}", trial.times, trial.body_positions, BODY_TRACE_RGBA
                    )
            finish_recording(visualizer, meshcat, html_path)
            # Drop every reference to the Meshcat so its server stops with the block.
            del visualizer, executor
    if plot_path is not None:
        bodies = [r.body_positions for r in results if r.body_positions is not None]
        plot_paths(demo_tips, [r.tip_positions for r in results], targets, plot_path, bodies)
    return results


def _demo_tip_paths(scenario: Scenario, demos: Demonstrations, executor) -> list[np.ndarray]:
    """Tip paths of the demonstrations: the positions themselves for the Cartesian
    point robot, forward kinematics of the joint paths otherwise."""
    if scenario.start_in_task_params:
        return [demos.positions[j] for j in range(demos.n_demos)]
    return [executor.tip_path(demos.positions[j]) for j in range(demos.n_demos)]


def plot_paths(demo_tips, reproduced, queries, path: Path, body_paths=()) -> None:
    """3D plot: demonstrated tip paths (grey), reproductions (red), targets (black).

    With the paths of a measured body (``body_paths``, blue; the push task's
    box), a view from above instead, ``queries`` being the goal points (N, 3).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(body_paths):
        _plot_paths_from_above(plt, demo_tips, reproduced, queries, path, body_paths)
        return
    figure = plt.figure(figsize=(5, 4.5), dpi=120)
    axes = figure.add_subplot(projection="3d")
    for tips in demo_tips:
        axes.plot(*np.asarray(tips).T, color="0.6", linewidth=1)
    for tips in reproduced:
        axes.plot(*np.asarray(tips).T, color="tab:red", linewidth=2)
    for positions in body_paths:
        axes.plot(*np.asarray(positions).T, color="tab:blue", linewidth=2)
    targets = np.asarray(queries)[:, -3:]
    axes.scatter(*targets.T, color="k", marker="x")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.set_zlabel("z [m]")
    figure.tight_layout()
    _save_figure(figure, path)
    plt.close(figure)


def _plot_paths_from_above(plt, demo_tips, reproduced, goals, path: Path, body_paths) -> None:
    """x-y plot of the tip paths (grey, red), the body's paths (blue) and goals (black)."""
    figure, axes = plt.subplots(figsize=(6, 2.6), dpi=120)
    for tips in demo_tips:
        axes.plot(*np.asarray(tips)[:, :2].T, color="0.6", linewidth=1)
    for tips in reproduced:
        axes.plot(*np.asarray(tips)[:, :2].T, color="tab:red", linewidth=2)
    for positions in body_paths:
        axes.plot(*np.asarray(positions)[:, :2].T, color="tab:blue", linewidth=2)
    axes.scatter(*np.asarray(goals)[:, :2].T, color="k", marker="x", zorder=3)
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.grid(alpha=0.3)
    figure.tight_layout()
    _save_figure(figure, path)
    plt.close(figure)
