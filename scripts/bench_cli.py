"""Start-up time of the ``tpdrake`` command line against a bare ``import numpy``.

A user who types ``tpdrake --help`` or mistypes an argument waits for the
interpreter to start and the parser to be built; nothing else should load
then (no SciPy, no Drake). Each command is a fresh interpreter, run
``--repeats`` times, interleaved (each round runs every command once, so a
burst of load on a shared machine hits all alike); the best time counts:

- ``import numpy``: ``python -c "import numpy"``, the baseline;
- ``tpdrake --help``;
- ``tpdrake evaluate --help`` (the longest help text, with the strategy and
  test-region names);
- ``tpdrake bad argument``: ``tpdrake evaluate`` without its required
  arguments, which argparse refuses with exit 2.

``ratio`` is the command's best time over the baseline's; the aim is at most
:data:`RATIO_AIM`.

Usage::

    python scripts/bench_cli.py [--repeats N] [--json OUT.json]
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

RATIO_AIM = 2.0
"""A command-line answer takes at most this many times a bare ``import numpy``."""

CLI = [sys.executable, "-m", "tpdrake.cli"]

COMMANDS = (
    ("import numpy", [sys.executable, "-c", "import numpy"], 0),
    ("tpdrake --help", [*CLI, "--help"], 0),
    ("tpdrake evaluate --help", [*CLI, "evaluate", "--help"], 0),
    ("tpdrake bad argument", [*CLI, "evaluate"], 2),
)
"""(row name, command, expected exit status); the first row is the baseline."""

ROW_KEYS = ("name", "best_s", "ratio", "aim")
"""Keys of every row :func:`bench_cli` returns (``ratio`` = best / the baseline's best)."""


def time_once(command: list[str], expected_status: int) -> float:
    """Wall time [s] of one run of ``command``; it must exit with ``expected_status``."""
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if result.returncode != expected_status:
        raise RuntimeError(
            f"{' '.join(command)} exited {result.returncode}, expected {expected_status}: "
            f"{result.stderr.strip()[-500:]}"
        )
    return elapsed


def bench_cli(repeats: int = 5) -> list[dict]:
    """Best of ``repeats`` interleaved rounds of every command of :data:`COMMANDS`.

    Returns
    -------
    rows : list of dict
        One per command, with the keys :data:`ROW_KEYS`; the first is the baseline
        (ratio 1).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    best = [float("inf")] * len(COMMANDS)
    for _ in range(repeats):
        for i, (_, command, status) in enumerate(COMMANDS):
            best[i] = min(best[i], time_once(command, status))
    baseline = best[0]
    rows = []
    for (name, _, _), seconds in zip(COMMANDS, best, strict=True):
        ratio = seconds / baseline
        aim = (
            ""
            if name == COMMANDS[0][0]
            else f"<= {RATIO_AIM:g}x: " + ("met" if ratio <= RATIO_AIM else "missed")
        )
        rows.append({"name": name, "best_s": seconds, "ratio": ratio, "aim": aim})
    return rows


def print_rows(rows: list[dict]) -> None:
    """The rows as a table: name, best time [ms], ratio to the baseline, aim."""
    print(f"{'command':<26} {'best':>9} {'ratio':>7}  aim")
    for row in rows:
        print(
            f"{row['name']:<26} {row['best_s'] * 1000:>6.0f} ms {row['ratio']:>6.2f}x  {row['aim']}"
        )


def run(*, repeats: int, json_path: Path | None) -> list[dict]:
    """Measure, print the table, write ``json_path`` if given; the rows."""
    rows = bench_cli(repeats)
    print_rows(rows)
    if json_path is not None:
        json_path.write_text(json.dumps({"repeats": repeats, "rows": rows}, indent=2) + "\n")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=5, help="rounds; the best counts")
    parser.add_argument("--json", type=Path, metavar="OUT", help="also write the rows as JSON")
    args = parser.parse_args(argv)
    run(repeats=args.repeats, json_path=args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
