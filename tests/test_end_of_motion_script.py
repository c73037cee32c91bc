"""scripts/end_of_motion.py at a tiny size: two paired reaching campaigns, measured."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tpdrake.campaign.folder import model_path, run_path
from tpdrake.cli import main
from tpdrake.config import apply_overrides, load_scenario
from tpdrake.drake.reference import REST_SPEED, rest_index, trial_reference
from tpdrake.numerics.task_model import TaskModel

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "end_of_motion.py"


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """Paired tiny reaching campaigns: the paper's end and the braked one."""
    root = tmp_path_factory.mktemp("end_of_motion")
    folders = {}
    for mode in ("extrapolate", "brake"):
        folders[mode] = root / mode
        argv = ["evaluate", "reaching", "--runs", "1", "--trials", "1", "--tests", "2",
                "--jobs", "1", "--no-record", "--set", f"trajectory.end_of_motion={mode}",
                "-o", str(folders[mode])]  # fmt: skip
        assert main(argv) == 0
    return folders


def test_the_script_measures_each_reproductions_end_and_pairs_the_campaigns(campaigns, tmp_path):
    out = tmp_path / "summary.json"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), str(campaigns["extrapolate"]), str(campaigns["brake"]),
         "-o", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads(out.read_text())
    first, second = summary["campaigns"]
    assert (first["end_of_motion"], second["end_of_motion"]) == ("extrapolate", "brake")
    assert first["reproductions"] == second["reproductions"] == 2
    # An independent recomputation of one campaign's speeds at the end of the motion
    # and of the settle phase, and of when it comes to rest.
    scenario = apply_overrides(load_scenario("reaching"), ["trajectory.end_of_motion=brake"])
    at_end, rests = [], []
    for run in range(1):
        model = TaskModel.load(model_path(campaigns["brake"], run), scenario="reaching",
                               n_dof=3, n_params=6)  # fmt: skip
        queries = json.loads(run_path(campaigns["brake"], run).read_text())["queries"]
        for query in np.asarray(queries):
            reference = trial_reference(scenario, model.predict(query), query)
            end = round(scenario.duration / scenario.plant.time_step)
            at_end.append(np.abs(reference.v[end]).max())
            rest = rest_index(reference.t, reference.v)
            rests.append(reference.t[rest] - scenario.duration)
    assert second["speed_at_motion_end"]["median"] == pytest.approx(np.median(at_end))
    assert second["rest_after_motion_end_s"]["median"] == pytest.approx(np.median(rests))
    assert second["not_at_rest"] == 0
    assert summary["speed_up_threshold"] == REST_SPEED
    # The pair: the same runs (seeds, demonstrations, queries), errors per step.
    (pair,) = summary["pairs"]
    assert (pair["before"], pair["after"], pair["overrides"]) == ("extrapolate", "brake", [])
    for step, stats in pair["steps"].items():
        assert stats["runs"] == 1 and 0 <= stats["improved"] <= 1
        errors = json.loads((campaigns["brake"] / "results.json").read_text())["errors_m"][step]
        assert stats["after"]["median"] == pytest.approx(np.median(errors))
    assert "| reaching | scenario | task_model |" in result.stdout


def test_the_script_refuses_a_folder_without_a_campaign(tmp_path):
    result = subprocess.run(
        [sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    assert result.stderr.strip() == (
        f"end_of_motion.py: error: {tmp_path}: no campaign.json there (give a tpdrake evaluate "
        "folder)"
    )


def test_the_script_measures_the_demonstrations_own_models_under_every_end(tmp_path):
    """Reaching's demonstrations' own models: the braked ones rest nearest the demonstrated
    end, the held ones farthest (short of it), and the independent check of one of them."""
    out = tmp_path / "demos.json"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--demonstrations", "reaching", "--runs", "1",
         "-o", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    modes = json.loads(out.read_text())["demonstrations"]["modes"]
    assert set(modes) == {"extrapolate", "hold", "brake"}
    rest = {mode: each["rest_to_demonstrated_end_tip_m"]["median"] for mode, each in modes.items()}
    assert rest["brake"] < rest["extrapolate"] < rest["hold"]
    # The point robot's joints are its tip: the two distances agree within sqrt(3).
    for each in modes.values():
        assert each["reproductions"] == 12
        joint = each["rest_to_demonstrated_end_joint"]["median"]
        assert joint <= each["rest_to_demonstrated_end_tip_m"]["median"] + 1e-12
    assert "| reaching | brake |" in result.stdout
