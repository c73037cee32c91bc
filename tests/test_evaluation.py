"""The campaign: determinism across worker counts, resuming, refusing, Dask, summaries."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tpdrake.evaluation import STEPS, CampaignError, run_campaign, summarise
from tpdrake.files import read_npz
from tpdrake.scenario import load_scenario

TINY = dict(runs=2, trials=2, tests=2, seed=5)


@pytest.fixture(scope="module")
def reaching():
    return load_scenario("reaching")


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


def test_summary_statistics_match_numpy(reaching):
    rng = np.random.default_rng(0)
    records = [
        {
            "mean_error_m": {step: float(rng.uniform()) for step in STEPS},
            "test_contacts": {step: int(rng.integers(3)) for step in STEPS},
            "exploration_contacts": 1,
            "exploration_discarded": 1,
            "exploration_trial_errors_m": [0.1, 0.2],
        }
        for _ in range(7)
    ]
    summary = summarise(reaching, records, runs=7, seed=0, trials=2, tests=1)
    for step in STEPS:
        values = [r["mean_error_m"][step] for r in records]
        assert summary["summary"][step]["median_m"] == pytest.approx(np.median(values))
        assert summary["summary"][step]["q1_m"] == pytest.approx(np.quantile(values, 0.25))
        assert summary["summary"][step]["q3_m"] == pytest.approx(np.quantile(values, 0.75))
        assert summary["test_contacts"][step] == sum(r["test_contacts"][step] for r in records)
    assert summary["exploration_trials"] == 14


def test_other_arguments_on_an_existing_folder_are_refused(reaching, tmp_path):
    run_campaign(reaching, tmp_path, jobs=1, progress=False, record=False, **TINY)
    other = dict(TINY, seed=6)
    with pytest.raises(CampaignError, match="other arguments"):
        run_campaign(reaching, tmp_path, jobs=1, progress=False, record=False, **other)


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


def test_dask_local_cluster_gives_the_same_results(reaching, one_process, tmp_path):
    distributed = pytest.importorskip("distributed")
    os.environ.setdefault("DASK_DISTRIBUTED__WORKER__DAEMON", "False")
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
