"""End-to-end runs of every `tpdrake` verb at a tiny size, and its bad-input contract."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tpdrake.cli import main
from tpdrake.demonstrations import Demonstrations, generate_reaching
from tpdrake.scenario import load_scenario
from tpdrake.task_model import TaskModel


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def reaching_demos_file(tmp_path_factory):
    """A demonstrations file written by hand in the documented format (plain np.savez)."""
    scenario = load_scenario("reaching")
    demos = generate_reaching(scenario.demonstrations, np.random.default_rng(7))
    path = tmp_path_factory.mktemp("demos") / "mine.npz"
    np.savez(path, t=demos.t, positions=demos.positions, task_params=demos.task_params)
    return path


@pytest.fixture(scope="module")
def reaching_model(reaching_demos_file, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.npz"
    assert main(["learn", "reaching", "--demos", str(reaching_demos_file), "--trials", "2",
                 "-o", str(path)]) == 0  # fmt: skip
    return path


def test_help_lists_every_verb(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for verb in ("demos", "learn", "reproduce", "evaluate", "diagram"):
        assert verb in out


@pytest.mark.parametrize("scenario, n_dof, n_params", [("reaching", 3, 6), ("wam", 4, 3)])
def test_demos_writes_a_valid_file(capsys, tmp_path, scenario, n_dof, n_params):
    path = tmp_path / "d.npz"
    code, out, _ = run_cli(capsys, "demos", scenario, "--count", 4, "--seed", 3, "-o", path)
    assert code == 0 and "wrote 4 demonstrations" in out
    demos = Demonstrations.load(path)
    assert demos.positions.shape == (4, 200, n_dof)
    assert demos.task_params.shape == (4, n_params)
    again = tmp_path / "again.npz"
    run_cli(capsys, "demos", scenario, "--count", 4, "--seed", 3, "-o", again)
    np.testing.assert_array_equal(Demonstrations.load(again).positions, demos.positions)


def test_learn_with_hand_written_demos_prints_trials(capsys, reaching_demos_file, tmp_path):
    path = tmp_path / "m.npz"
    code, out, _ = run_cli(
        capsys, "learn", "reaching", "--demos", reaching_demos_file, "--trials", 3, "-o", path
    )
    assert code == 0
    assert out.count("final-point error") == 3
    model = TaskModel.load(path, scenario="reaching", n_dof=3, n_params=6)
    assert model.n_traj == 32  # 2 K D with K = 4, D = 4


def test_reproduce_records_and_saves_the_trajectory(capsys, reaching_model, tmp_path):
    html = tmp_path / "rec.html"
    trajectory = tmp_path / "traj.npz"
    params = [0.0, 0.0, 0.05, 0.4, 0.0, 0.1]
    code, out, _ = run_cli(
        capsys, "reproduce", "reaching", "--model", reaching_model, "--params", *params,
        "--record", html, "--save-trajectory", trajectory,
    )  # fmt: skip
    assert code == 0
    report = json.loads(out)
    assert report["final_point_error_m"] < 0.05
    np.testing.assert_allclose(report["measured_task_params"][:3], params[:3], atol=1e-9)
    text = html.read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:500].lower()
    with np.load(trajectory) as data:
        q_desired = data["q_desired"]
        assert data["t"].shape[0] == q_desired.shape[0] and q_desired.shape[1] == 3
    np.testing.assert_allclose(q_desired[0], params[:3])
    # The desired trajectory ends within a few cm of the target, at rest.
    assert np.linalg.norm(q_desired[-1] - params[3:]) < 0.05


def test_diagram_writes_svg_with_source_digest(capsys, tmp_path):
    from tpdrake.diagrams import diagram_dot, svg_source_digest

    path = tmp_path / "d.svg"
    code, _, _ = run_cli(capsys, "diagram", "wam", "-o", path)
    assert code == 0
    import hashlib

    expected = hashlib.sha256(diagram_dot(load_scenario("wam")).encode()).hexdigest()
    assert svg_source_digest(path.read_text()) == expected
    assert "ds_gmr" in path.read_text()


@pytest.mark.parametrize("scenario", ["reaching", "wam"])
def test_evaluate_tiny_campaign(capsys, tmp_path, scenario):
    out_dir = tmp_path / "out"
    code, out, _ = run_cli(
        capsys, "evaluate", scenario, "--runs", 1, "--trials", 2, "--tests", 2, "--jobs", 1,
        "-o", out_dir,
    )  # fmt: skip
    assert code == 0, out
    results = json.loads((out_dir / "results.json").read_text())
    assert results["scenario"] == scenario and results["runs"] == 1 and results["seed"] == 0
    for step in ("demonstrations", "exploration", "task_model"):
        values = results["errors_m"][step]
        assert len(values) == 1 and 0 <= values[0] < 0.5
        assert len(results["per_run"][0]["errors_m"][step]) == 2
    assert results["wall_time_s"] > 0
    assert (out_dir / "errors.png").stat().st_size > 1000
    assert (out_dir / "paths.png").stat().st_size > 1000
    assert (out_dir / "recording.html").stat().st_size > 10000


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


def bad_demo_files(tmp_path):
    t = 0.01 * np.arange(50)
    good_positions = np.random.default_rng(0).normal(size=(3, 50, 3))
    good_params = np.random.default_rng(1).normal(size=(3, 6))
    nan_positions = good_positions.copy()
    nan_positions[1, 5, 2] = np.nan
    not_npz = tmp_path / "f.npz"
    not_npz.write_text("hello")
    return {
        "missing array": _write(tmp_path / "a.npz", t=t, positions=good_positions),
        "wrong shape": _write(
            tmp_path / "b.npz", t=t, positions=good_positions[0], task_params=good_params
        ),
        "NaN": _write(tmp_path / "c.npz", t=t, positions=nan_positions, task_params=good_params),
        "one demo": _write(
            tmp_path / "d.npz", t=t, positions=good_positions[:1], task_params=good_params[:1]
        ),
        "other dimensions": _write(
            tmp_path / "e.npz", t=t, positions=good_positions[..., :2], task_params=good_params
        ),
        "not npz": not_npz,
    }


@pytest.mark.parametrize(
    "what", ["missing array", "wrong shape", "NaN", "one demo", "other dimensions", "not npz"]
)
@pytest.mark.parametrize("verb", ["learn", "evaluate"])
def test_bad_demonstrations_exit_2_and_write_nothing(capsys, tmp_path, what, verb):
    path = bad_demo_files(tmp_path)[what]
    output = tmp_path / ("m.npz" if verb == "learn" else "outdir")
    code, _, err = run_cli(capsys, verb, "reaching", "--demos", path, "-o", output)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"tpdrake {verb}: error:")
    assert "Traceback" not in err
    assert not output.exists()


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["evaluate", "nosuch", "-o", "{out}"], "unknown scenario"),
        (["evaluate", "reaching", "--runs", "0", "-o", "{out}"], "--runs must be >= 1"),
        (["learn", "reaching", "--trials", "-1", "-o", "{out}"], "--trials must be >= 0"),
        (["demos", "reaching", "--count", "1", "-o", "{out}"], "--count must be >= 2"),
        (["reproduce", "wam", "--model", "{model}", "--params", "0", "0", "0"], "'reaching'"),
        (["reproduce", "reaching", "--model", "{model}", "--params", "1", "2"], "needs 6 values"),
        (["reproduce", "reaching", "--model", "{out}", "--params", "1"], "no such model file"),
    ],
)
def test_bad_arguments_exit_2(capsys, tmp_path, reaching_model, argv, fragment):
    out = tmp_path / "never"
    argv = [a.format(out=out, model=reaching_model) for a in argv]
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_console_script_reports_without_traceback(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "tpdrake.cli", "learn", "reaching", "--demos",
         str(tmp_path / "none.npz"), "-o", str(tmp_path / "m.npz")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "no such demonstrations file" in result.stderr


def test_unplannable_scenario_is_a_one_line_error(capsys, tmp_path):
    from tpdrake.scenario import DIAGRAMS_DIR

    text = (DIAGRAMS_DIR / "wam.yaml").read_text()
    assert "target_abs_y: [0.2, 0.4]" in text
    scenario = tmp_path / "inside.yaml"
    # Targets inside the pillar (|y| <= 0.05 m): no collision-free reach exists.
    scenario.write_text(text.replace("target_abs_y: [0.2, 0.4]", "target_abs_y: [0.0, 0.02]"))
    output = tmp_path / "d.npz"
    code, _, err = run_cli(capsys, "demos", scenario, "--count", 2, "-o", output)
    assert code == 2
    assert "could not plan WAM demonstration" in err and len(err.strip().splitlines()) == 1
    assert not output.exists()


def test_demonstrations_of_another_length_and_clock_set_the_trial_timing(capsys, tmp_path):
    """A recording at 50 Hz for 3 s, stamped with wall-clock times, works end to end."""
    scenario = load_scenario("reaching")
    config = scenario.demonstrations
    from dataclasses import replace

    slow = replace(config, n_samples=151, dt=0.02)  # 3 s instead of 1.99 s
    demos = generate_reaching(slow, np.random.default_rng(3))
    path = tmp_path / "recorded.npz"
    np.savez(path, t=demos.t + 1.7e9, positions=demos.positions, task_params=demos.task_params)
    model_path = tmp_path / "m.npz"
    code, _, err = run_cli(
        capsys, "learn", "reaching", "--demos", path, "--trials", 4, "-o", model_path
    )
    assert code == 0, err
    model = TaskModel.load(model_path)
    assert model.motion_samples == 151 and model.motion_dt == pytest.approx(0.02, rel=1e-9)
    trajectory = tmp_path / "traj.npz"
    query = demos.task_params[0]
    code, out, err = run_cli(
        capsys, "reproduce", "reaching", "--model", model_path, "--params", *query,
        "--save-trajectory", trajectory,
    )  # fmt: skip
    assert code == 0, err
    with np.load(trajectory) as data:
        # The reference covers the demonstrated 3 s at the plant's period.
        assert data["t"][-1] == pytest.approx(3.0)
    # A demonstrated query is reproduced to within a few centimetres.
    assert json.loads(out)["final_point_error_m"] < 0.05
