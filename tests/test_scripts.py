"""Every script in scripts/ runs at a tiny size."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def test_reproduce_paper_tiny(tmp_path):
    result = subprocess.run(
        [
            sys.executable, str(SCRIPTS / "reproduce_paper.py"), "--out", str(tmp_path),
            "--runs", "1", "--trials", "1", "--tests", "1", "--jobs", "1",
        ],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = (tmp_path / "summary.md").read_text()
    for scenario in ("reaching", "wam"):
        results = json.loads((tmp_path / scenario / "results.json").read_text())
        assert results["scenario"] == f"{scenario}-paper"  # the paper's settings
        assert (tmp_path / scenario / "errors.png").is_file()
        for step in ("step 1 (demonstrations)", "step 2 (exploration)", "step 3 (task model)"):
            assert f"| {scenario} | {step} |" in summary


def test_sweep_task_model_refits_the_campaigns_own_datasets(tmp_path):
    import json

    from tpdrake.cli import main

    tiny = ["--runs", "2", "--trials", "2", "--tests", "2"]
    campaign_dir = tmp_path / "campaign"
    assert main(["evaluate", "reaching", *tiny, "--jobs", "1", "--no-record",
                 "-o", str(campaign_dir)]) == 0  # fmt: skip
    campaign = json.loads((campaign_dir / "results.json").read_text())
    out = tmp_path / "sweep.json"
    result = subprocess.run(
        [
            sys.executable, str(SCRIPTS / "sweep_task_model.py"), "reaching", *tiny,
            "--variant", "same=task_model.n_components=1",
            "--variant", "quadratic=task_model.input_features=quadratic",
            "-o", str(out),
        ],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    sweep = json.loads(out.read_text())
    errors = [run["errors_m"] for run in sweep["per_run"]]
    # The sweep's runs are the campaign's runs (same seeds, data, test queries).
    np.testing.assert_allclose(
        [each["campaign"] for each in errors], campaign["errors_m"]["task_model"], rtol=1e-12
    )
    # One Gaussian does not depend on EM's initialisation: refitting the scenario's
    # own K* = 1 on the returned dataset gives the campaign's model back.
    np.testing.assert_allclose(
        [each["same"] for each in errors], [each["campaign"] for each in errors], rtol=1e-6
    )
    assert all(each["quadratic"] != each["campaign"] for each in errors)
    assert "| quadratic |" in result.stdout
    bad = subprocess.run(
        [sys.executable, str(SCRIPTS / "sweep_task_model.py"), "reaching",
         "--variant", "x=exploration.n_trials=3", "-o", str(tmp_path / "bad.json")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "not a task_model field" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.json").exists()


def test_campaign_summary_keeps_the_step_statistics_of_a_campaign(tmp_path):
    from tpdrake.cli import main

    campaign_dir = tmp_path / "campaign"
    assert main(["evaluate", "reaching-paper", "--runs", "3", "--trials", "2", "--tests", "2",
                 "--jobs", "1", "--no-record", "-o", str(campaign_dir)]) == 0  # fmt: skip
    script = str(SCRIPTS / "campaign_summary.py")
    result = subprocess.run(
        [sys.executable, script, str(campaign_dir), "--command", "the command"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    results = json.loads((campaign_dir / "results.json").read_text())
    summary = json.loads((campaign_dir / "summary.json").read_text())
    assert summary["command"] == "the command" and summary["runs"] == 3
    assert "robustness" not in summary  # only a campaign run with --robustness has it
    for step, errors in results["errors_m"].items():
        stats = summary["errors_mm"][step]
        assert stats["median_mm"] == round(float(np.median(errors)) * 1000, 4)
        assert stats["max_mm"] == round(max(errors) * 1000, 4) and stats["n"] == 3
    missing = subprocess.run(
        [sys.executable, script, str(tmp_path / "nowhere"), "--command", "c"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
