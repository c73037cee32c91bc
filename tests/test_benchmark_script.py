"""Smoke test of scripts/benchmark.py at its tiny (--quick) size."""

import importlib.util
import json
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


def test_quick_numerics_writes_rows_with_positive_ratios(benchmark_module, tmp_path):
    out = tmp_path / "results" / "benchmarks.json"
    out.parent.mkdir()
    out.write_text(json.dumps({"other": {"rows": [{"name": "kept"}]}}))
    benchmark_module.run(sections=["numerics"], quick=True, repeat=1, out=out)
    results = json.loads(out.read_text())
    assert results["other"] == {"rows": [{"name": "kept"}]}  # other sections survive
    section = results["numerics"]
    assert section["quick"] is True and section["repeat"] == 1
    rows = section["rows"]
    assert {row["name"] for row in rows} == NUMERICS_ROWS
    for row in rows:
        assert row["ours_s"] > 0 and row["baseline_s"] > 0 and row["ratio"] > 0
    quoted = [row for row in rows if row["quoted"]]
    assert len(quoted) == 1 and "PbDlib" in quoted[0]["baseline"]
    assert not list(out.parent.glob("*.tmp"))  # the atomic write left no temporary


def test_main_runs_quick_and_rejects_unknown_section(benchmark_module, tmp_path, capsys):
    out = tmp_path / "benchmarks.json"
    assert (
        benchmark_module.main(["--quick", "--repeat", "1", "--only", "numerics", "-o", str(out)])
        == 0
    )
    assert "numerics" in json.loads(out.read_text())
    assert "fit_gmm (EM)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as error:
        benchmark_module.main(["--only", "no-such-section"])
    assert error.value.code == 2
    with pytest.raises(ValueError, match="unknown sections"):
        benchmark_module.run(sections=["no-such-section"], out=None)
