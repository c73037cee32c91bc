"""The campaign: determinism across worker counts, resuming, refusing, Dask, summaries,
and the learner's own path for its trials and test queries."""

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tpdrake.campaign.campaign import run_campaign
from tpdrake.campaign.run import CampaignError
from tpdrake.campaign.summaries import STEP_NUMBERS, STEPS
from tpdrake.config import apply_overrides, load_scenario
from tpdrake.files import read_npz

TINY = dict(runs=2, trials=2, tests=2, seed=5)


@pytest.fixture(scope="module")
def reaching():
    # Learning-curve points after 0 and 1 of the 2 trials (and the final one).
    return apply_overrides(load_scenario("reaching"), ["evaluation.checkpoints=[0, 1]"])


@pytest.fixture(scope="module")
def one_process(reaching, tmp_path_factory):
    out = tmp_path_factory.mktemp("jobs1")
    return run_campaign(reaching, out, jobs=1, progress=False, record=False, **TINY)


def test_same_seed_same_errors_for_any_jobs(reaching, one_process, tmp_path):
    two = run_campaign(reaching, tmp_path, jobs=2, progress=False, record=False, **TINY)
    assert two["errors_m"] == one_process["errors_m"]  # bit for bit
    assert [r["errors_m"] for r in two["per_run"]] == [
        r["errors_m"] for r in one_process["per_run"]
    ]


def test_results_schema_and_summary(one_process):
    assert one_process["scenario"] == "reaching"
    assert one_process["runs"] == 2 and one_process["seed"] == 5
    for step in STEPS:
        values = one_process["errors_m"][step]
        assert len(values) == 2 and all(isinstance(v, float) for v in values)
        # Each run's error is the mean over its test queries.
        for record, value in zip(one_process["per_run"], values, strict=True):
            assert value == pytest.approx(np.mean(record["errors_m"][step]), rel=1e-12)
    # Step 1 (two dozen mm) is worse than the later steps even at this tiny size.
    assert np.mean(one_process["errors_m"]["demonstrations"]) > np.mean(
        one_process["errors_m"]["task_model"]
    )


def test_learning_curve_ends_at_the_step_errors_and_starts_at_the_demonstrations(
    reaching, one_process
):
    curve = one_process["learning_curve"]
    assert curve["trials"] == [0, 1, 2]
    for step in ("exploration", "task_model"):
        assert len(curve[step]) == 3 and all(len(values) == 2 for values in curve[step])
        assert curve[step][-1] == one_process["errors_m"][step]  # exactly, not refitted
    # After 0 trials elitist regression sees only the demonstrations: step 1 itself.
    assert curve["exploration"][0] == one_process["errors_m"]["demonstrations"]
    for record in one_process["per_run"]:
        rows = record["learning_curve"]["dataset_rows"]
        assert rows == [12, 12 + 1, 12 + 2]  # no obstacle: every trial accepted
        assert record["learning_curve"]["task_model_components"] == [1, 1, 1]
        assert record["demonstration_replays"] == 12  # the default: measured outcomes
    # The built-in reaching's method, as the results record it.
    assert one_process["strategy"] == reaching.exploration.strategy == "least_explored"
    assert one_process["test_region"] == "demonstrated"
    assert one_process["task_model_components"] == [1, 1]
    assert "errors_inside_m" not in one_process  # only with the extended test region


def test_the_campaign_scores_through_the_learners_path(reaching, one_process):
    """Run 0 of the campaign, redone by hand with learner.learn, evaluate_predictor and a
    fresh executor on the same seed streams: the same numbers, bit for bit."""
    from tpdrake.campaign.run import contact_filter, draw_test_queries, run_seeds
    from tpdrake.drake.simulation import DrakeExecutor
    from tpdrake.drake.teachers import make_demonstrations
    from tpdrake.learner import evaluate_predictor, learn

    record = one_process["per_run"][0]
    demo_seed, learn_seed, test_seed, _, curve_seed = run_seeds(TINY["seed"], 0)
    demos = make_demonstrations(reaching, np.random.default_rng(demo_seed))
    queries = draw_test_queries(
        reaching, demos.task_params, TINY["tests"], np.random.default_rng(test_seed)
    ).queries
    np.testing.assert_array_equal(queries, record["queries"])
    executor = DrakeExecutor(reaching)
    result = learn(
        demos,
        reaching,
        executor,
        np.random.default_rng(learn_seed),
        n_trials=TINY["trials"],
        accept_trial=contact_filter(reaching),
        checkpoints=reaching.evaluation.checkpoints,
    )
    assert [trial.error for trial in result.trials] == record["exploration_trial_errors_m"]
    assert [trial.query.tolist() for trial in result.trials] == record["exploration_queries"]
    layout = reaching.layout
    for name in STEPS:
        errors, _ = evaluate_predictor(
            result.predictor(STEP_NUMBERS[name]), queries, executor, layout
        )
        assert errors.tolist() == record["errors_m"][name]
    # The learning curve's refits at the earlier checkpoints, from their own stream.
    curve_rng = np.random.default_rng(curve_seed)
    for k, checkpoint in enumerate(result.checkpoints[:-1]):
        predictors = result.predictors_at(checkpoint, curve_rng)
        for name, predictor in zip(("exploration", "task_model"), predictors, strict=True):
            errors, _ = evaluate_predictor(predictor, queries, executor, layout)
            assert float(np.mean(errors)) == record["learning_curve"][name][k]


def test_other_arguments_on_an_existing_folder_are_refused(reaching, tmp_path):
    run_campaign(reaching, tmp_path, jobs=1, progress=False, record=False, **TINY)
    other = dict(TINY, seed=6)
    with pytest.raises(CampaignError, match="other arguments"):
        run_campaign(reaching, tmp_path, jobs=1, progress=False, record=False, **other)


def test_checkpoints_beyond_the_trial_count_are_refused_naming_it(reaching, tmp_path):
    beyond = apply_overrides(reaching, ["evaluation.checkpoints=[1, 5]"])
    with pytest.raises(CampaignError, match=r"checkpoints\) 5 is beyond the 2 trials"):
        run_campaign(beyond, tmp_path / "never", jobs=1, progress=False, record=False, **TINY)
    assert not (tmp_path / "never").exists()
    # The final trial count itself is a checkpoint the curve always has.
    at_end = apply_overrides(reaching, ["evaluation.checkpoints=[2]"])
    results = run_campaign(
        at_end, tmp_path / "end", jobs=1, progress=False, record=False, **dict(TINY, runs=1)
    )
    assert results["learning_curve"]["trials"] == [2]


def test_cli_checkpoints_beyond_the_trials_exit_2_with_one_line(capsys, tmp_path):
    from tpdrake.cli import main

    out = tmp_path / "never"
    code = main(["evaluate", "reaching", "--runs", "1", "--trials", "3", "--tests", "1",
                 "--checkpoints", "2,10", "--no-record", "-o", str(out)])  # fmt: skip
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "10 is beyond the 3 trials" in line and "--checkpoints" in line
    assert not out.exists()


def test_killed_campaign_resumes_to_the_same_results(one_process, tmp_path):
    command = [
        sys.executable, "-m", "tpdrake.cli", "evaluate", "reaching", "--runs", "2",
        "--trials", "2", "--tests", "2", "--seed", "5", "--jobs", "1", "--no-record",
        "-o", str(tmp_path),
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = tmp_path / "runs" / "run_000.json"
    deadline = time.monotonic() + 240
    while not first.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert first.exists(), "the first run never finished"
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert not (tmp_path / "results.json").exists()
    assert not (tmp_path / "runs" / "run_001.json").exists()
    # Whatever stands under a final name is complete: the JSON parses, the npz loads.
    finished = sorted((tmp_path / "runs").glob("run_*"))
    assert finished, "nothing was written before the kill"
    for path in finished:
        if path.suffix == ".json":
            assert json.loads(path.read_text())["run"] == 0
        else:
            assert read_npz(path)
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["resumed_runs"] == 1
    assert results["errors_m"] == one_process["errors_m"]


def test_dask_local_cluster_gives_the_same_results(reaching, one_process, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setenv("DASK_DISTRIBUTED__WORKER__DAEMON", "False")
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        results = run_campaign(
            reaching,
            tmp_path,
            jobs=1,
            scheduler=cluster.scheduler_address,
            progress=False,
            record=False,
            **TINY,
        )
    assert results["errors_m"] == one_process["errors_m"]


def test_unreachable_scheduler_is_a_clear_error(reaching, tmp_path):
    pytest.importorskip("distributed")
    with pytest.raises(CampaignError, match="cannot reach the Dask scheduler"):
        run_campaign(
            reaching,
            tmp_path / "never",
            jobs=1,
            scheduler="tcp://127.0.0.1:9",
            progress=False,
            record=False,
            **TINY,
        )
    assert not (tmp_path / "never").exists()


# Extended test region: queries beyond the demonstrations, reachable only.


class CountingReachable:
    """Wraps a reachability check and remembers every candidate and answer."""

    def __init__(self, check):
        self.check = check
        self.candidates = []
        self.answers = []

    def __call__(self, task_params):
        answers = np.asarray(self.check(task_params), dtype=bool)
        self.candidates.extend(np.asarray(task_params))
        self.answers.extend(answers)
        return answers


def _grown_boxes(task_params, labels, fraction):
    """Per-label boxes of the points, grown by ``fraction`` of their width (reference)."""
    boxes = []
    for label in np.unique(labels):
        points = task_params[labels == label]
        low, high = points.min(axis=0), points.max(axis=0)
        boxes.append((low - fraction * (high - low), high + fraction * (high - low)))
    return boxes


def _in_boxes(points, boxes):
    return np.array([any(np.all((p >= lo) & (p <= hi)) for lo, hi in boxes) for p in points])


def test_extended_wam_queries_lie_in_the_grown_region_and_are_reachable():
    from tpdrake.campaign.run import draw_test_queries
    from tpdrake.drake.reachability import make_reachable

    scenario = apply_overrides(load_scenario("wam"), ["evaluation.test_region=extended"])
    # Demonstrated targets as the planner draws them: half left, half right of the pillar.
    rng = np.random.default_rng(4)
    side = np.repeat([1.0, -1.0], 5)
    demo_targets = np.column_stack(
        [rng.uniform(0.5, 0.7, 10), side * rng.uniform(0.2, 0.4, 10), rng.uniform(0.3, 0.5, 10)]
    )
    reachable = CountingReachable(make_reachable(scenario))
    tests = draw_test_queries(scenario, demo_targets, 8, np.random.default_rng(1), reachable)
    assert tests.queries.shape == (8, 3)
    # Grown region: one box per side, each side pushed out by half the box's width.
    grown = _grown_boxes(demo_targets, side, 0.5)
    assert np.all(_in_boxes(tests.queries, grown))
    assert not np.all(_in_boxes(tests.queries, _grown_boxes(demo_targets, side, 0.0)))
    # Every kept query was judged reachable; the dropped ones were not, and are counted.
    candidates = np.asarray(reachable.candidates)
    answers = np.asarray(reachable.answers)
    np.testing.assert_array_equal(candidates[answers], tests.queries)
    assert tests.dropped == int(np.sum(~answers))
    demonstrated = _grown_boxes(demo_targets, side, 0.0)
    np.testing.assert_array_equal(tests.inside, _in_boxes(tests.queries, demonstrated))
    # Same stream, same queries.
    again = draw_test_queries(scenario, demo_targets, 8, np.random.default_rng(1),
                              make_reachable(scenario))  # fmt: skip
    np.testing.assert_array_equal(again.queries, tests.queries)


def test_an_unreachable_extended_region_is_a_clear_error():
    from tpdrake.campaign.run import draw_test_queries

    scenario = apply_overrides(
        load_scenario("reaching"),
        ["evaluation.test_region=extended", "evaluation.max_candidates_per_test=3"],
    )
    demo_params = np.random.default_rng(0).uniform(size=(6, 6))
    with pytest.raises(CampaignError, match=r"evaluation.extension.*max_candidates_per_test = 3"):
        draw_test_queries(scenario, demo_params, 2, np.random.default_rng(0),
                          lambda params: np.zeros(len(params), dtype=bool))  # fmt: skip


def test_inside_outside_split_is_exact():
    from tpdrake.campaign.run import split_errors

    errors = {"demonstrations": [1.0, 2.0, 3.0, 4.0], "task_model": [0.5, 0.1, 0.2, 0.9]}
    inside, outside = split_errors(errors, np.array([True, False, False, True]))
    assert inside == {"demonstrations": 2.5, "task_model": 0.7}
    assert outside == {"demonstrations": 2.5, "task_model": pytest.approx(0.15)}
    inside, outside = split_errors(errors, np.zeros(4, dtype=bool))
    assert inside == {"demonstrations": None, "task_model": None}  # no query inside: null
    assert outside["demonstrations"] == 2.5


def test_extended_campaign_scores_inside_and_outside(tmp_path):
    # Grown by 5 % per side in 6-D, about half the region is the demonstrated box.
    scenario = apply_overrides(
        load_scenario("reaching"),
        ["evaluation.test_region=extended", "evaluation.extension=0.05"],
    )
    results = run_campaign(scenario, tmp_path, runs=1, trials=1, tests=6, seed=2, jobs=1,
                           progress=False, record=False)  # fmt: skip
    (record,) = results["per_run"]
    queries = np.asarray(record["queries"])
    # The reaching task has one cluster: the demonstrated region is the demos' bounding box.
    from tpdrake.campaign.run import run_seeds
    from tpdrake.drake.teachers import make_demonstrations

    demos = make_demonstrations(scenario, np.random.default_rng(run_seeds(2, 0)[0]))
    box = [(demos.task_params.min(axis=0), demos.task_params.max(axis=0))]
    inside = _in_boxes(queries, box)
    assert record["queries_inside"] == inside.tolist()
    assert 0 < inside.sum() < 6, "constructed so that both sides hold queries"
    for step in STEPS:
        per_query = np.asarray(record["errors_m"][step])
        assert record["errors_inside_m"][step] == pytest.approx(per_query[inside].mean())
        assert record["errors_outside_m"][step] == pytest.approx(per_query[~inside].mean())
        assert results["errors_inside_m"][step] == [record["errors_inside_m"][step]]
        assert results["errors_outside_m"][step] == [record["errors_outside_m"][step]]
    assert results["queries_inside"] == int(inside.sum())
    assert results["test_candidates_dropped"] == 0  # the point robot reaches the whole box


def test_progress_shows_runs_rate_and_eta_on_a_terminal_only(capsys):
    from tpdrake.campaign.pools import Progress

    bar = Progress(4, 1, trials=3, enabled=True)  # one run resumed
    bar.trial_done(0)
    time.sleep(0.05)
    bar.run_done()
    bar.close()
    shown = capsys.readouterr().err
    assert "runs:" in shown and "2/4" in shown
    assert re.search(r"\d+(\.\d+)?(run/s|s/run)", shown), shown  # the rate
    assert re.search(r"\d\d:\d\d<\d\d:\d\d", shown), shown  # elapsed < remaining (the ETA)
    # stderr captured here is no terminal: nothing is drawn.
    quiet = Progress(4, 0, trials=3)
    quiet.trial_done(0)
    quiet.run_done()
    quiet.close()
    assert capsys.readouterr().err == ""
