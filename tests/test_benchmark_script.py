"""Smoke test of scripts/benchmark.py: every section at its tiny (--quick) size."""

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "benchmark.py"


@pytest.fixture(scope="module")
def benchmark_module():
    spec = importlib.util.spec_from_file_location("benchmark_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


NUMERICS_ROWS = {
    "fit_gmm (EM)",
    "GaussianMixture.predict (GMR)",
    "GaussianMixture(...).predict, cold",
    "GaussianMixture.predict, 1 query",
    "fit_tensor_gmm (EM, Eq. 5-10)",
}


@pytest.fixture(scope="module")
def quick_results(benchmark_module, tmp_path_factory):
    """Every section at quick size, merged into a JSON file that holds another section."""
    out = tmp_path_factory.mktemp("results") / "benchmarks.json"
    out.write_text(json.dumps({"other": {"rows": [{"name": "kept"}]}}))
    rows = benchmark_module.run(quick=True, repeat=1, out=out)
    return rows, out


def test_quick_run_writes_every_section_with_positive_finite_ratios(
    benchmark_module, quick_results
):
    rows, out = quick_results
    results = json.loads(out.read_text())
    assert results["other"] == {"rows": [{"name": "kept"}]}  # other sections survive
    assert [path.name for path in out.parent.iterdir()] == [out.name]  # no temporary left
    assert (
        set(rows) == set(benchmark_module.SECTIONS) == {"numerics", "drake", "campaign", "memory"}
    )
    for name in benchmark_module.SECTIONS:
        section = results[name]
        assert section["quick"] is True and section["repeat"] == 1
        assert section["rows"], name
        assert len(section["rows"]) == len(rows[name])
        for row in section["rows"]:
            assert row["ours_s"] > 0 and row["baseline_s"] > 0, row
            assert math.isfinite(row["ratio"]) and row["ratio"] > 0, row
            assert row["unit"] in ("s", "MiB")


def test_quick_numerics_rows(quick_results):
    _, out = quick_results
    rows = json.loads(out.read_text())["numerics"]["rows"]
    assert {row["name"] for row in rows} == NUMERICS_ROWS
    assert all(row["unit"] == "s" for row in rows)
    assert not any(row["quoted"] for row in rows)  # every figure is measured here


DRAKE_ROWS = {
    ("wam trial DrakeExecutor.run", "implicit-PD plant"),
    ("wam trial DrakeExecutor.run", "sampled trial"),
    ("wam trial AdvanceTo: DS-GMR LeafSystem", "C++ TrajectorySource"),
    ("reaching trial DrakeExecutor.run", "sampled trial"),
    ("attractor per step: table lookup", "TimeGMR(one time)"),
}
"""bench_drake's rows as (ours, baseline): its ``"<ours> vs <baseline>"`` names split."""


def test_quick_drake_rows_come_from_bench_drake(quick_results):
    rows, out = quick_results
    drake = {(row.name, row.baseline): row for row in rows["drake"]}
    assert set(drake) == DRAKE_ROWS and len(rows["drake"]) == len(DRAKE_ROWS)
    for (name, _), row in drake.items():
        scenario = "reaching" if name.startswith("reaching") else "wam"
        assert row.size == f"scenario {scenario}"
        assert row.unit == "s" and 0 < row.ours_s < 10 and 0 < row.baseline_s < 10
        # The verdict in the note agrees with the two measured times.
        slowdown = row.ours_s / row.baseline_s
        verdict = f"slowdown x{slowdown:.2f}" if slowdown >= 1 else f"x{1 / slowdown:.3g} faster"
        assert row.note.startswith(verdict + ";"), row.note
    # Rows with an aim carry it and its verdict.
    assert "aim <= " in drake[("wam trial DrakeExecutor.run", "implicit-PD plant")].note
    # The JSON holds the same rows, with ratio = baseline / ours.
    written = json.loads(out.read_text())["drake"]["rows"]
    assert {(row["name"], row["baseline"]) for row in written} == DRAKE_ROWS
    for row in written:
        assert row["ratio"] == pytest.approx(row["baseline_s"] / row["ours_s"])


def test_drake_rows_turn_bench_drakes_ratio_around(benchmark_module, monkeypatch):
    # bench_drake reports ours / baseline; a Row's ratio is baseline / ours.
    class FakeBenchDrake:
        @staticmethod
        def bench_drake(quick, repeats):
            return [
                {"name": "slow vs fast", "ours_s": 0.3, "baseline_s": 0.1, "ratio": 3.0,
                 "note": "n1", "aim": "slowdown <= 1.3: MISSED"},
                {"name": "reaching fast vs slow", "ours_s": 0.1, "baseline_s": 0.4,
                 "ratio": 0.25, "note": "n2", "aim": ""},
            ]  # fmt: skip

    monkeypatch.setattr(benchmark_module, "_load_script", lambda name: FakeBenchDrake)
    slow, fast = benchmark_module.bench_drake(benchmark_module.BenchConfig(repeat=1, quick=True))
    assert (slow.name, slow.baseline, slow.size) == ("slow", "fast", "scenario wam")
    assert slow.ratio == pytest.approx(1 / 3)
    assert slow.note == "slowdown x3.00; aim slowdown <= 1.3: MISSED; n1"
    assert (fast.name, fast.baseline, fast.size) == ("reaching fast", "slow", "scenario reaching")
    assert fast.ratio == pytest.approx(4.0) and fast.note == "x4 faster; n2"


def test_quick_campaign_checks_jobs_give_the_same_errors(quick_results):
    rows, _ = quick_results
    (row,) = rows["campaign"]  # quick: reaching only
    assert row.name.startswith("reaching campaign")
    assert row.size == "2 runs x 1 trials x 1 tests"


def test_campaign_refuses_different_errors(benchmark_module, monkeypatch):
    def fake_campaign(scenario, *, runs, trials, tests, jobs):
        errors = {"demonstrations": [0.1 * jobs]}
        return {"errors_m": errors, "per_run": [{"errors_m": errors}], "wall_time_s": 1.0}

    monkeypatch.setattr(benchmark_module, "_campaign", fake_campaign)
    config = benchmark_module.BenchConfig(repeat=1, quick=True)
    with pytest.raises(RuntimeError, match="errors_m differ"):
        benchmark_module.bench_campaign(config)


def test_quick_memory_rows_are_in_mebibytes(benchmark_module, quick_results):
    rows, _ = quick_results
    memory = rows["memory"]
    assert memory[0].name == "wam campaign, largest process"
    for row in memory:
        assert row.unit == "MiB" and "idle pydrake process" in row.baseline
    # An idle pydrake process is tens of MiB at least; a campaign worker is larger.
    assert memory[0].baseline_s > 20 and memory[0].ours_s > memory[0].baseline_s
    assert "MiB" in benchmark_module.format_table("memory", memory)


def test_peak_memory_does_not_inherit_the_benchmarks_own_peak(benchmark_module):
    # Linux carries the forking process's high-water mark into the child's
    # ru_maxrss; the measurement must not report this process's size.
    ballast = b"\x01" * (256 * 1024**2)
    small = benchmark_module.peak_memory([sys.executable, "-c", "pass"], cwd=Path.cwd())
    assert small.largest_process < 100 * 1024**2 < len(ballast)
    del ballast
    with pytest.raises(RuntimeError, match="exited with 3"):
        benchmark_module.peak_memory(
            [sys.executable, "-c", "import sys; sys.exit(3)"], cwd=Path.cwd()
        )


def test_main_runs_quick_and_rejects_unknown_section(benchmark_module, tmp_path, capsys):
    out = tmp_path / "benchmarks.json"
    assert (
        benchmark_module.main(["--quick", "--repeat", "1", "--only", "numerics", "-o", str(out)])
        == 0
    )
    assert set(json.loads(out.read_text())) == {"numerics"}
    assert "fit_gmm (EM)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as error:
        benchmark_module.main(["--only", "no-such-section"])
    assert error.value.code == 2
    with pytest.raises(ValueError, match="unknown sections"):
        benchmark_module.run(sections=["no-such-section"], out=None)
