"""The example of a user's arm (examples/seven_dof/), its whole path through the command line
at a tiny size: init, the demonstrations script, learn, evaluate, compare, reproduce with a
recording."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tpdrake import cli
from tpdrake.config import load_scenario
from tpdrake.numerics.demonstrations import Demonstrations

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "seven_dof"
INIT = [
    "init", "examples/seven_dof/seven_dof.urdf", "--tip", "arm_tool",
    "--package", "seven_dof=examples/seven_dof",
    "--start-posture", "0", "0.5", "0", "1.6", "0", "0.6", "0",
    "-o", "examples/seven_dof/seven_dof.yaml",
]  # fmt: skip
"""The command of examples/seven_dof/README.md that wrote the committed scenario, run
from the checkout's root."""


def run(capsys, *argv) -> str:
    code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured.out


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    """A copy of the example's model files in a checkout-like folder (no scenario yet)."""
    root = tmp_path_factory.mktemp("checkout")
    target = root / "examples" / "seven_dof"
    target.mkdir(parents=True)
    for name in ("seven_dof.urdf", "package.xml", "make_demos.py"):
        shutil.copy(EXAMPLE / name, target / name)
    return root


def test_the_readme_gives_the_command_of_the_committed_scenario():
    readme = (EXAMPLE / "README.md").read_text()
    words = [word for word in readme.split() if word != "\\"]  # no line continuations
    assert "tpdrake " + " ".join(INIT) in " ".join(words)


def test_the_whole_path(copy, capsys, monkeypatch):
    monkeypatch.chdir(copy)
    # init writes the committed scenario, byte for byte (the method's settings are the
    # schema's defaults: after a change of them, re-run the README's command).
    run(capsys, *INIT)
    scenario_file = copy / "examples" / "seven_dof" / "seven_dof.yaml"
    committed = (EXAMPLE / "seven_dof.yaml").read_text()
    assert scenario_file.read_text() == committed, (
        "examples/seven_dof/seven_dof.yaml is not what tpdrake init writes now: re-run the "
        "command of examples/seven_dof/README.md from the checkout's root"
    )
    scenario = load_scenario(scenario_file)
    assert scenario.n_dof == 7 and scenario.demonstrations.generator == "none"

    # The demonstrations script, as a user runs it.
    demos_file = copy / "demos.npz"
    script = copy / "examples" / "seven_dof" / "make_demos.py"
    result = subprocess.run(
        [sys.executable, script, scenario_file, "--count", "6", "-o", demos_file],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    demos = Demonstrations.load(demos_file)
    start = np.asarray(scenario.plant.start_posture)
    np.testing.assert_allclose(demos.positions[:, 0], np.broadcast_to(start, (6, 7)))
    np.testing.assert_allclose(demos.positions[:, -1], demos.positions[:, -2])  # at rest
    box = scenario.demonstrations.planner
    tolerance = box.target_tolerance
    assert np.all(demos.task_params[:, 0] >= box.target_x[0] - tolerance)
    assert np.all(demos.task_params[:, 0] <= box.target_x[1] + tolerance)

    tiny = ["--demos", demos_file, "--trials", "3"]
    model = copy / "model.npz"
    out = run(capsys, "learn", scenario_file, *tiny, "-o", model)
    assert "written to" in out

    evaluation = copy / "evaluate"
    run(capsys, "evaluate", scenario_file, *tiny, "--runs", "2", "--tests", "2", "--jobs", "1",
        "--no-record", "-o", evaluation)  # fmt: skip
    results = json.loads((evaluation / "results.json").read_text())
    for step in ("demonstrations", "exploration", "task_model"):
        errors = results["errors_m"][step]
        assert len(errors) == 2 and all(0 < e < 0.1 for e in errors), (step, errors)

    # least_explored asks the generic reachability check of a fixed-start arm.
    comparison = copy / "compare"
    run(capsys, "compare", scenario_file, *tiny, "--strategies", "demonstrated,least_explored",
        "--runs", "1", "--tests", "2", "--jobs", "1", "-o", comparison)  # fmt: skip
    assert (comparison / "least_explored" / "results.json").is_file()

    recording = copy / "replay.html"
    params = [str(v) for v in demos.task_params[0]]
    out = run(capsys, "reproduce", scenario_file, "--model", model, "--params", *params,
              "--record", recording, "--demos", demos_file)  # fmt: skip
    report = json.loads(out)
    assert report["final_point_error_m"] < 0.05
    html = recording.read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower()
