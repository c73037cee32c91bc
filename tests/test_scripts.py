"""Every script in scripts/ runs at a tiny size."""

import subprocess
import sys
from pathlib import Path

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
        assert (tmp_path / scenario / "results.json").is_file()
        assert (tmp_path / scenario / "errors.png").is_file()
        for step in ("1 demonstrations", "2 exploration", "3 task model"):
            assert f"| {scenario} | {step} |" in summary
