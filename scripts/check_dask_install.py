"""Run a tiny campaign on a Dask LocalCluster and check where its workers' tpdrake came from.

Starts ``distributed.LocalCluster`` (worker processes, one thread each),
runs ``tpdrake evaluate`` (the console script of this Python's environment)
once through the cluster's scheduler and once locally with ``--jobs 1``, and
checks that

- the Dask campaign wrote ``results.json`` with the requested runs, equal to
  the local campaign's errors (the runs are seeded: same numbers wherever
  they run; ``--no-compare`` skips the local campaign);
- the workers ran tpdrake (``tpdrake.campaign.run``, whose ``execute_run``
  the campaign sends them, is loaded in them) from the same files as this
  process, and, with ``--expect-under DIR``, from under ``DIR`` (``.ci/run``
  passes the site-packages of the venv where it installed the wheel, so the
  check fails if a worker imports a checkout).

Run it from an empty folder, so nothing there can shadow the installed
package (``.ci/run`` does, with the wheel venv's Python)::

    cd "$(mktemp -d)" && /path/to/venv/bin/python /path/to/check_dask_install.py \\
        --expect-under /path/to/venv/lib/python3.12/site-packages

Prints one line per check; exits 1 with the reason if one fails.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

WORKER_MODULE = "tpdrake.campaign.run"
"""The module whose ``execute_run`` the campaign sends to its workers."""


def tpdrake_module_files() -> dict[str, str]:
    """The file of every loaded ``tpdrake`` module of this process, by module name."""
    return {
        name: str(Path(module.__file__).resolve())
        for name, module in list(sys.modules.items())
        if name.split(".")[0] == "tpdrake" and getattr(module, "__file__", None)
    }


def run_campaign(tpdrake: Path, out: Path, args: argparse.Namespace, *extra: str) -> dict:
    """``tpdrake evaluate`` at the requested size into ``out``; its results.json."""
    command = [
        str(tpdrake), "evaluate", args.scenario, "--runs", str(args.runs),
        "--trials", str(args.trials), "--tests", str(args.tests), "--no-record",
        "-o", str(out), *extra,
    ]  # fmt: skip
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        raise SystemExit(
            f"FAIL: {' '.join(command)} exited {completed.returncode}:\n{completed.stderr}"
        )
    results_path = out / "results.json"
    if not results_path.is_file():
        raise SystemExit(f"FAIL: {' '.join(command)} wrote no {results_path}")
    return json.loads(results_path.read_text())


def check(args: argparse.Namespace) -> None:
    """All the checks of the module docstring; SystemExit with the reason on failure."""
    from distributed import Client, LocalCluster

    import tpdrake

    here = Path(tpdrake.__file__).resolve().parent
    print(f"this process: tpdrake from {here}")
    if args.expect_under is not None and not here.is_relative_to(args.expect_under.resolve()):
        raise SystemExit(f"FAIL: this process imports tpdrake from {here}, not {args.expect_under}")
    tpdrake_cli = Path(sys.executable).parent / "tpdrake"
    if not tpdrake_cli.is_file():
        raise SystemExit(f"FAIL: no tpdrake console script beside {sys.executable}")

    out = args.out.resolve()
    with (
        LocalCluster(
            n_workers=args.workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        print(f"cluster: {args.workers} workers at {cluster.scheduler_address}")
        dask = run_campaign(
            tpdrake_cli, out / "dask", args, "--scheduler", cluster.scheduler_address
        )
        files_by_worker = client.run(tpdrake_module_files)

    ran = {w: files for w, files in files_by_worker.items() if WORKER_MODULE in files}
    if not ran:
        raise SystemExit(f"FAIL: no worker loaded {WORKER_MODULE}: the runs did not go to Dask")
    expected = here.joinpath(*WORKER_MODULE.split(".")[1:]).with_suffix(".py")
    for worker, files in ran.items():
        if Path(files[WORKER_MODULE]) != expected:
            raise SystemExit(f"FAIL: worker {worker} ran {files[WORKER_MODULE]}, not {expected}")
        print(f"worker {worker}: tpdrake from {Path(files['tpdrake']).parent}")

    per_run = dask.get("per_run", [])
    if dask.get("runs") != args.runs or len(per_run) != args.runs:
        raise SystemExit(
            f"FAIL: results.json has runs={dask.get('runs')} and {len(per_run)} run records, "
            f"expected {args.runs}"
        )
    print(f"results.json: {args.runs} runs")
    if args.compare:
        local = run_campaign(tpdrake_cli, out / "local", args, "--jobs", "1")
        if dask["errors_m"] != local["errors_m"]:
            raise SystemExit(
                f"FAIL: Dask and local campaigns differ: {dask['errors_m']} vs {local['errors_m']}"
            )
        print("errors equal to a local --jobs 1 campaign")
    print("OK")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenario", default="reaching", help="built-in scenario name")
    parser.add_argument("--runs", type=int, default=2, help="runs of the campaign")
    parser.add_argument("--trials", type=int, default=3, help="exploration trials per run")
    parser.add_argument("--tests", type=int, default=2, help="test queries per run and step")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    parser.add_argument(
        "--expect-under",
        type=Path,
        default=None,
        help="folder the workers' tpdrake must be imported from (e.g. a venv's site-packages)",
    )
    parser.add_argument(
        "--no-compare",
        dest="compare",
        action="store_false",
        help="skip the local --jobs 1 campaign and the comparison with it",
    )
    parser.add_argument("--out", type=Path, default=Path("dask_check"), help="output folder")
    check(parser.parse_args(argv))


if __name__ == "__main__":
    main()
