"""End-to-end runs of every `tpdrake` verb at a tiny size, and its bad-input contract."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from tpdrake.cli import main
from tpdrake.config import load_scenario
from tpdrake.learner import reaching_demonstrations
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.task_model import TaskModel


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def reaching_demos_file(tmp_path_factory):
    """A demonstrations file written by hand in the documented format (plain np.savez)."""
    scenario = load_scenario("reaching")
    demos = reaching_demonstrations(scenario.demonstrations, np.random.default_rng(7))
    path = tmp_path_factory.mktemp("demos") / "mine.npz"
    np.savez(path, t=demos.t, positions=demos.positions, task_params=demos.task_params)
    return path


@pytest.fixture(scope="module")
def reaching_model(reaching_demos_file, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.npz"
    assert main(["learn", "reaching", "--demos", str(reaching_demos_file), "--trials", "2",
                 "-o", str(path)]) == 0  # fmt: skip
    return path


VERBS = {"demos", "learn", "reproduce", "evaluate", "compare", "diagram", "init"}
"""The documented subcommands (README, docs/usage.md, the docstring of tpdrake.cli)."""


def test_help_lists_every_verb(capsys):
    import argparse

    from tpdrake import cli

    (subcommands,) = [
        action
        for action in cli.build_parser()._actions
        if isinstance(action, argparse._SubParsersAction)
    ]
    assert set(subcommands.choices) == VERBS
    documented = set(re.findall(r"^    tpdrake (\w+) ", cli.__doc__ or "", flags=re.MULTILINE))
    assert documented == VERBS
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    # One line per verb in the commands section: "    VERB   its help" (or the help below).
    listed = set(re.findall(r"^    (\w+)(?: {2,}\S|$)", out, flags=re.MULTILINE))
    assert listed == VERBS


def test_the_parser_loads_no_scipy_drake_or_matplotlib():
    """``--help`` and argument errors need only the parser: no heavy library is imported."""
    code = (
        "import sys\n"
        "from tpdrake.cli import build_parser\n"
        "build_parser()\n"
        "heavy = ('scipy', 'pydrake', 'matplotlib', 'dask')\n"
        "print(sorted({m.split('.')[0] for m in sys.modules if m.split('.')[0] in heavy}))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_bench_cli_measures_every_command(tmp_path):
    from pathlib import Path

    script = Path(__file__).resolve().parent.parent / "scripts" / "bench_cli.py"
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [sys.executable, str(script), "--repeats", "1", "--json", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    rows = json.loads(out.read_text())["rows"]
    names = [row["name"] for row in rows]
    assert set(names) == {
        "import numpy", "tpdrake --help", "tpdrake evaluate --help", "tpdrake bad argument"
    }  # fmt: skip
    by_name = {row["name"]: row for row in rows}
    assert by_name["import numpy"]["ratio"] == 1.0
    for row in rows:
        assert math.isfinite(row["best_s"]) and row["best_s"] > 0.0
        assert math.isfinite(row["ratio"]) and row["ratio"] > 0.0
        assert row["ratio"] == pytest.approx(row["best_s"] / by_name["import numpy"]["best_s"])
        assert row["name"] in result.stdout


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
    from tpdrake.drake.diagrams import diagram_dot, svg_source_digest

    path = tmp_path / "d.svg"
    code, _, _ = run_cli(capsys, "diagram", "wam", "-o", path)
    assert code == 0
    import hashlib

    expected = hashlib.sha256(diagram_dot(load_scenario("wam")).encode()).hexdigest()
    assert svg_source_digest(path.read_text()) == expected
    assert "ds_gmr" in path.read_text()


@pytest.mark.parametrize("scenario", ["reaching", "wam", "reaching-paper", "wam-paper"])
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
    from tpdrake.config import SCENARIOS_DIR

    text = (SCENARIOS_DIR / "wam.yaml").read_text()
    assert "target_abs_y: [0.2, 0.4]" in text
    scenario = tmp_path / "inside.yaml"
    # Targets inside the pillar (|y| <= 0.05 m): no collision-free reach exists.
    scenario.write_text(text.replace("target_abs_y: [0.2, 0.4]", "target_abs_y: [0.0, 0.02]"))
    output = tmp_path / "d.npz"
    code, _, err = run_cli(capsys, "demos", scenario, "--count", 2, "-o", output)
    assert code == 2
    assert "could not plan demonstration" in err and len(err.strip().splitlines()) == 1
    assert not output.exists()


def test_demonstrations_of_another_length_and_clock_set_the_trial_timing(capsys, tmp_path):
    """A recording at 50 Hz for 3 s, stamped with wall-clock times, works end to end."""
    scenario = load_scenario("reaching")
    config = scenario.demonstrations
    from dataclasses import replace

    slow = replace(config, n_samples=151, dt=0.02)  # 3 s instead of 1.99 s
    demos = reaching_demonstrations(slow, np.random.default_rng(3))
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
        # The reference covers the demonstrated 3 s at the plant's period, then comes to rest.
        assert data["motion_end"] == pytest.approx(3.0)
        assert 3.0 < data["t"][-1] == data["hold_start"] <= 3.0 + scenario.simulation.settle
    # A demonstrated query is reproduced to within a few centimetres.
    assert json.loads(out)["final_point_error_m"] < 0.05


# --set, --strategy, --checkpoints, --test-region; compare; the out-of-distribution warning.


def test_set_and_shorthands_reach_the_campaign_and_are_recorded(capsys, tmp_path):
    out_dir = tmp_path / "out"
    code, out, err = run_cli(
        capsys, "evaluate", "reaching", "--runs", 1, "--trials", 1, "--tests", 1, "--jobs", 1,
        "--no-record", "--set", "exploration.elite_fraction=0.6", "--set",
        "task_model.n_init=2", "--strategy", "demonstrated", "--checkpoints", "0", "-o", out_dir,
    )  # fmt: skip
    assert code == 0, err
    results = json.loads((out_dir / "results.json").read_text())
    assert results["overrides"] == [
        "exploration.elite_fraction=0.6",
        "task_model.n_init=2",
        "exploration.strategy=demonstrated",
        "evaluation.checkpoints=[0]",
    ]
    stored = json.loads((out_dir / "campaign.json").read_text())["scenario"]
    assert stored["exploration"]["elite_fraction"] == 0.6
    assert stored["task_model"]["n_init"] == 2
    assert results["learning_curve"]["trials"] == [0, 1]
    assert "learning curve, step-3 median after N trials: 0:" in out
    assert (out_dir / "learning_curve.png").stat().st_size > 1000


def test_learn_takes_set_and_strategy(capsys, reaching_demos_file, tmp_path):
    path = tmp_path / "m.npz"
    code, out, err = run_cli(
        capsys, "learn", "reaching", "--demos", reaching_demos_file, "--set",
        "exploration.n_trials=2", "--set", "task_model.n_components=2", "--strategy",
        "demonstrated", "-o", path,
    )  # fmt: skip
    assert code == 0, err
    assert out.count("final-point error") == 2  # exploration.n_trials from --set
    assert TaskModel.load(path).mixture.n_components == 2
    assert "(strategy demonstrated)" in out


def test_learn_and_reproduce_with_quadratic_inputs(capsys, reaching_demos_file, tmp_path):
    path = tmp_path / "quadratic.npz"
    code, out, err = run_cli(
        capsys, "learn", "reaching", "--demos", reaching_demos_file, "--set",
        "exploration.n_trials=2", "--set", "task_model.input_features=quadratic", "-o", path,
    )  # fmt: skip
    assert code == 0, err
    model = TaskModel.load(path, scenario="reaching")
    assert model.input_features == "quadratic"
    assert model.mixture.n_features == model.n_traj + 6 + 21  # Np = 6: 21 monomials
    with np.load(reaching_demos_file) as data:
        demonstrated = data["task_params"][0]
    code, out, err = run_cli(
        capsys, "reproduce", "reaching", "--model", path, "--params", *demonstrated
    )
    assert code == 0, err
    assert json.loads(out)["final_point_error_m"] < 0.05


@pytest.mark.parametrize("verb", ["learn", "evaluate", "compare", "reproduce"])
@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("exploration.n_trails=5", "--set exploration.n_trails: unknown scenario field"),
        ("exploration.n_trials=many", "--set exploration.n_trials: 'many' does not fit"),
        ("evaluation.test_region=far", "evaluation.test_region is 'far'"),
    ],
    ids=["unknown_key", "wrong_type", "bad_value"],
)
def test_bad_set_exits_2_with_one_line_naming_the_key(
    capsys, tmp_path, reaching_model, verb, override, fragment
):
    output = tmp_path / "never"
    argv = {
        "learn": ["learn", "reaching", "-o", output],
        "evaluate": ["evaluate", "reaching", "-o", output],
        "compare": ["compare", "reaching", "--strategies", "demonstrated", "-o", output],
        "reproduce": ["reproduce", "reaching", "--model", reaching_model, "--params", *[0.1] * 6,
                      "--save-trajectory", output],
    }[verb]  # fmt: skip
    code, out, err = run_cli(capsys, *argv, "--set", override)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"tpdrake {verb}: error:")
    assert fragment in lines[0]
    assert not output.exists() and out == ""


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["evaluate", "reaching", "--checkpoints", "5,x"], "--checkpoints takes comma-separated"),
        (["evaluate", "reaching", "--strategy", "random"], "exploration.strategy is 'random'"),
        (["compare", "reaching", "--strategies", "demonstrated,nope"], "exploration.strategy is"),
        (["compare", "reaching", "--strategies", "demonstrated,demonstrated"], "twice"),
        (["compare", "reaching", "--strategies", ","], "comma-separated list"),
        (["evaluate", "reaching", "--checkpoints", "-5"], "evaluation.checkpoints"),
    ],
)
def test_bad_strategy_and_checkpoint_options_exit_2(capsys, tmp_path, argv, fragment):
    output = tmp_path / "never"
    code, _, err = run_cli(capsys, *argv, "-o", output)
    assert code == 2
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not output.exists()


def test_reproduce_warns_outside_the_training_data_only(
    capsys, reaching_model, reaching_demos_file
):
    with np.load(reaching_demos_file) as data:
        demonstrated = data["task_params"][0]
    code, out, err = run_cli(
        capsys, "reproduce", "reaching", "--model", reaching_model, "--params", *demonstrated
    )
    assert code == 0 and "warning" not in err
    assert json.loads(out)["final_point_error_m"] < 0.05
    far = demonstrated + np.array([0.0, 0.0, 0.0, 0.4, 0.4, 0.3])
    code, out, err = run_cli(capsys, "reproduce", "reaching", "--model", reaching_model,
                             "--params", *far)  # fmt: skip
    assert code == 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tpdrake reproduce: warning:")
    assert "linear extrapolation" in lines[0] and "Mahalanobis distance" in lines[0]
    assert "measured_task_params" in json.loads(out)  # it still reproduces


COMPARED = ["--runs", 2, "--trials", 3, "--tests", 2, "--checkpoints", "1", "--seed", 4]
VOLATILE = {"wall_time_s", "resumed_runs", "jobs"}


def _stable(results):
    return {key: value for key, value in results.items() if key not in VOLATILE}


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    """A tiny comparison on the paper's reaching settings (recorded demonstration outcomes:
    no replays, so a comparison with measured ones can be paired with it)."""
    out_dir = tmp_path_factory.mktemp("compare") / "cmp"
    code = main(["compare", "reaching-paper", "--strategies", "demonstrated,least_explored",
                 *map(str, COMPARED), "--jobs", "1", "-o", str(out_dir)])  # fmt: skip
    assert code == 0
    return out_dir


def test_compare_writes_every_output_and_pairs_the_runs(comparison):
    for name in ("comparison.json", "summary.md", "learning_curves.png"):
        assert (comparison / name).is_file()
    data = json.loads((comparison / "comparison.json").read_text())
    assert data["strategies"] == ["demonstrated", "least_explored"]
    assert data["reference"] == "demonstrated"
    first, second = (
        json.loads((comparison / name / "results.json").read_text()) for name in data["strategies"]
    )
    assert first["strategy"] == "demonstrated" and second["strategy"] == "least_explored"
    for a, b in zip(first["per_run"], second["per_run"], strict=True):
        assert a["queries"] == b["queries"]  # the same test queries
        assert a["errors_m"]["demonstrations"] == b["errors_m"]["demonstrations"]  # same demos
        assert a["exploration_queries"] != b["exploration_queries"]  # explored differently
    summary = (comparison / "summary.md").read_text()
    assert "| demonstrated |" in summary and "| least_explored |" in summary
    assert "trials to demonstrated's final median" in summary
    median = np.median(first["errors_m"]["task_model"]) * 1000
    (row,) = [line for line in summary.splitlines() if line.startswith("| demonstrated |")]
    assert row.split(" | ")[2] == f"{median:.1f}"  # its final (3-trial) median
    assert not (comparison / "demonstrated" / "recording.html").exists()  # skipped by default


def test_compare_gives_each_strategy_what_evaluate_gives_it(capsys, comparison, tmp_path):
    out_dir = tmp_path / "alone"
    code, _, err = run_cli(capsys, "evaluate", "reaching-paper", "--strategy", "least_explored",
                           *COMPARED, "--jobs", 1, "--no-record", "-o", out_dir)  # fmt: skip
    assert code == 0, err
    alone = json.loads((out_dir / "results.json").read_text())
    compared = json.loads((comparison / "least_explored" / "results.json").read_text())
    for key in ("errors_m", "learning_curve", "task_model_components", "summary"):
        assert alone[key] == compared[key], key
    for a, b in zip(alone["per_run"], compared["per_run"], strict=True):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {
            k: v for k, v in b.items() if k != "wall_time_s"
        }


def test_compare_resumes_to_identical_results(capsys, comparison):
    before = json.loads((comparison / "comparison.json").read_text())
    per_strategy = {
        name: json.loads((comparison / name / "results.json").read_text())
        for name in before["strategies"]
    }
    # As after a kill: one run of one strategy and the final files missing.
    (comparison / "least_explored" / "runs" / "run_001.json").unlink()
    (comparison / "comparison.json").unlink()
    (comparison / "least_explored" / "results.json").unlink()
    code, out, err = run_cli(capsys, "compare", "reaching-paper", "--strategies",
                             "demonstrated,least_explored", *COMPARED, "--jobs", 2,
                             "-o", comparison)  # fmt: skip
    assert code == 0, err
    after = json.loads((comparison / "comparison.json").read_text())
    assert after["resumed_runs"] == 3
    assert _stable(after) == _stable(before)
    for name, results in per_strategy.items():
        again = json.loads((comparison / name / "results.json").read_text())
        assert again["errors_m"] == results["errors_m"]
        assert again["learning_curve"] == results["learning_curve"]
    assert "| least_explored |" in out


def test_a_reference_campaign_gives_what_the_comparisons_own_reference_gives(
    capsys, comparison, tmp_path
):
    own = json.loads((comparison / "comparison.json").read_text())
    code, _, err = run_cli(capsys, "compare", "reaching-paper", "--strategies", "least_explored",
                           *COMPARED, "--jobs", 1, "--reference", comparison / "demonstrated",
                           "-o", tmp_path / "against")  # fmt: skip
    assert code == 0, err
    against = json.loads((tmp_path / "against" / "comparison.json").read_text())
    assert against["reference"].startswith("demonstrated")
    assert (
        against["reference_final_task_model_median_m"]
        == (own["reference_final_task_model_median_m"])
    )
    ours, theirs = against["per_strategy"]["least_explored"], own["per_strategy"]["least_explored"]
    for key in ("trials_to_reference", "paired_task_model_difference_m", "learning_curve_median_m"):
        assert ours[key] == theirs[key], key


def test_measured_outcomes_compared_with_the_papers_settings(capsys, comparison, tmp_path):
    code, out, err = run_cli(capsys, "compare", "reaching-paper", "--strategies", "demonstrated",
                             *COMPARED, "--jobs", 1, "--reference", comparison / "demonstrated",
                             "--set", "exploration.demonstration_outcomes=measured",
                             "-o", tmp_path / "measured")  # fmt: skip
    assert code == 0, err
    results = json.loads((tmp_path / "measured" / "demonstrated" / "results.json").read_text())
    paper = json.loads((comparison / "demonstrated" / "results.json").read_text())
    for ours, theirs in zip(results["per_run"], paper["per_run"], strict=True):
        assert ours["queries"] == theirs["queries"]  # paired: the same test queries
        assert ours["demonstration_replays"] == ours["n_demos"] == theirs["n_demos"]
        assert theirs["demonstration_replays"] == 0
    assert results["demonstration_replays"] == 2 * paper["per_run"][0]["n_demos"]
    assert "replays its 12 demonstrations' own models" in out


def test_an_unpaired_reference_is_refused_before_any_run(capsys, comparison, tmp_path):
    arguments = [a if a != 2 else 3 for a in COMPARED]  # other --runs and --tests
    code, _, err = run_cli(capsys, "compare", "reaching-paper", "--strategies", "demonstrated",
                           *arguments, "--reference", comparison / "demonstrated",
                           "-o", tmp_path / "unpaired")  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "not paired with this comparison: its runs is 2, here 3" in err
    assert not (tmp_path / "unpaired").exists()
    code, _, err = run_cli(capsys, "compare", "reaching-paper", "--strategies", "demonstrated",
                           *COMPARED, "--reference", tmp_path, "-o", tmp_path / "x")  # fmt: skip
    assert code == 2 and "no results.json there" in err


# reproduce --save-trajectory: the robot's limits, --time-scale, --ignore-limits.

PARAMS = [0.0, 0.0, 0.05, 0.4, 0.0, 0.1]


def _reproduce(capsys, model, path, *extra):
    return run_cli(capsys, "reproduce", "reaching", "--model", model, "--params", *PARAMS,
                   "--save-trajectory", path, *extra)  # fmt: skip


def test_save_trajectory_refuses_one_over_a_limit_and_passes_slowed_down(
    capsys, reaching_model, tmp_path
):
    slow_arm = ["--set", "plant.acceleration_limits=[0.5, 0.5, 0.5]"]  # [m/s^2]
    refused, record = tmp_path / "refused.npz", tmp_path / "rec.html"
    code, out, err = _reproduce(capsys, reaching_model, refused, *slow_arm, "--record", record)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith(f"tpdrake reproduce: error: --save-trajectory {refused}: ")
    match = re.search(
        r"exceeds joint 'point_[xyz]': acceleration (\S+) m/s\^2 at t = (\S+) s, beyond its "
        r"limit 0.5 m/s\^2 \(scenario plant.acceleration_limits\).*--time-scale (\S+) \(the "
        r"smallest that passes\)",
        lines[0],
    )
    assert match is not None, lines[0]
    value, scale = abs(float(match[1])), float(match[3])
    # The closed form at the original's samples, rounded up to 0.01 and raised by 1 % steps
    # while the resampled trajectory still overshoots (documented in ExportCheck).
    assert value > 0.5 and np.sqrt(value / 0.5) <= scale <= 1.03 * np.sqrt(value / 0.5) + 0.01
    assert not refused.exists() and not record.exists()
    # With the suggested time scale it passes and is written.
    passed = tmp_path / "passed.npz"
    code, out, err = _reproduce(capsys, reaching_model, passed, *slow_arm, "--time-scale", scale)
    assert code == 0, err
    saved = json.loads(out)["saved_trajectory"]
    assert saved["time_scale"] == scale and saved["limits_exceeded"] == []
    assert 0.9 < saved["peak_fraction_of_limits"]["acceleration"] <= 1.0
    # --ignore-limits writes it anyway, with a warning.
    ignored = tmp_path / "ignored.npz"
    code, out, err = _reproduce(capsys, reaching_model, ignored, *slow_arm, "--ignore-limits")
    assert code == 0 and ignored.is_file()
    (warning,) = err.strip().splitlines()
    assert warning.startswith("tpdrake reproduce: warning: the trajectory exceeds joint 'point_")
    assert "written anyway (--ignore-limits)" in warning
    assert json.loads(out)["saved_trajectory"]["limits_exceeded"]


def test_time_scaled_trajectory_file_in_closed_form(capsys, reaching_model, tmp_path):
    """Slowed down 3x: three times as long, every third sample the original's position and
    its velocity / 3."""
    original, slow = tmp_path / "original.npz", tmp_path / "slow.npz"
    assert _reproduce(capsys, reaching_model, original)[0] == 0
    assert _reproduce(capsys, reaching_model, slow, "--time-scale", 3)[0] == 0
    with np.load(original) as a, np.load(slow) as b:
        dt = a["t"][1] - a["t"][0]
        assert b["t"].size == 3 * (a["t"].size - 1) + 1
        np.testing.assert_allclose(b["t"], dt * np.arange(b["t"].size), atol=1e-12)
        np.testing.assert_allclose(b["q_desired"][::3], a["q_desired"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(b["v_desired"][::3], a["v_desired"] / 3, rtol=0, atol=1e-12)
