"""Benchmarks of tpdrake against baselines, measured side by side in one process.

Every row measures our implementation and a baseline on the same input and
reports the ratio ``baseline / ours`` (above 1: ours is faster, or smaller).
Times are the best of ``--repeat`` runs with ``time.perf_counter`` unless a
row says otherwise; a row's ``unit`` says what ``ours_s`` and ``baseline_s``
hold (``"s"``, or ``"MiB"`` for the memory rows). Figures quoted from the
literature instead of measured would be marked ``quoted`` (there are none). The table is printed and
merged, section by section, into ``results/benchmarks.json`` (written
atomically; sections from other runs survive).

Sections live in the ``SECTIONS`` registry: a section is a function
``bench_<name>(config: BenchConfig) -> list[Row]``; add one there to extend
the benchmark.

- ``numerics``: EM, tensor EM and GMR of :mod:`tpdrake.numerics.gmm` against
  scikit-learn and gmr; aim: the tensor EM in at most 14 ms per 100
  iterations (P = 10, M = 200, D = 5, K = 3).
- ``drake``: a WAM and a reaching trial through ``DrakeExecutor.run`` against
  the implicit-PD plant alone, a sampled trial (implicit PD, diagnostics
  sampled from Python every 10 ms) and a C++ ``TrajectorySource`` replaying
  the same desired states (``scripts/bench_drake.py``, which also runs on its
  own and says what each row aims at).
- ``campaign``: a reaching and a WAM campaign (4 runs, the scenario's trials
  and tests) at ``jobs=1`` against ``jobs=2``; aim: a speed-up of at least
  1.8 on 2 cores. Minutes at full size; one timing each.
- ``memory``: peak resident memory of ``tpdrake evaluate wam --jobs 2`` (the
  scenario's full campaign), against an idle ``import pydrake.all`` process.
  Many minutes at full size.

``--quick`` runs tiny sizes of every section (well under a minute in total;
used by the tests).

Examples::

    python scripts/benchmark.py                  # all sections, full size
    python scripts/benchmark.py --only numerics --repeat 10
    python scripts/benchmark.py --only drake --only campaign
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib.util
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from tpdrake.files import write_text_atomic

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO_ROOT / "results" / "benchmarks.json"

# Aims, quoted in the notes of the rows they apply to (docs/benchmarks.md says where
# they come from).
TENSOR_EM_AIM = 14e-3  # fit_tensor_gmm, P=10, M=200, D=5, K=3, 100 iterations, at most [s]
CAMPAIGN_SPEEDUP_AIM = 1.8  # campaign time at --jobs 1 / at --jobs 2, at least
CAMPAIGN_JOBS = 2  # worker processes of the parallel campaign and memory runs


@dataclass(frozen=True)
class BenchConfig:
    """What every section gets: repetitions and whether to run tiny sizes."""

    repeat: int  # timed runs per measurement; the best is kept
    quick: bool  # tiny sizes, for the test of this script
    blas_threads: int | None = 1  # BLAS threads per process (None: library default)


@dataclass(frozen=True)
class Row:
    """One benchmark: ours against one baseline.

    ``ours_s`` and ``baseline_s`` are in ``unit``: seconds by default (hence
    the names, kept as the JSON keys), ``"MiB"`` for the memory rows.
    """

    name: str  # what is measured
    size: str  # problem size, human-readable
    ours_s: float  # best time of ours [s], or our measured value [unit]
    baseline: str  # what we compare against
    baseline_s: float  # best time of the baseline [s] (or the quoted figure), or its value [unit]
    quoted: bool = False  # True: baseline_s is a published figure, not measured here
    note: str = ""
    unit: str = "s"  # unit of ours_s and baseline_s: "s" or "MiB"

    @property
    def ratio(self) -> float:
        """``baseline_s / ours_s``: how many times faster (or smaller) ours is."""
        return self.baseline_s / self.ours_s

    def as_json(self) -> dict[str, Any]:
        return {**asdict(self), "ratio": self.ratio}


def best_time(function: Callable[[], object], repeat: int) -> float:
    """Best wall-clock time of ``repeat`` calls of ``function`` [s], after one warm-up call."""
    return compare(function, repeat=repeat)[0]


def compare(*functions: Callable[[], object], repeat: int) -> list[float]:
    """Best wall-clock times [s] of ``functions``, timed interleaved.

    After one warm-up call each, every round times each function once, so that
    a burst of load on a shared machine hits ours and the baseline alike.

    Parameters
    ----------
    *functions : callables without arguments
    repeat : int
        Rounds; the best time of each function is kept.

    Returns
    -------
    best : list of float, one per function
    """
    for function in functions:
        function()
    best = [float("inf")] * len(functions)
    for _ in range(repeat):
        for index, function in enumerate(functions):
            start = time.perf_counter()
            function()
            best[index] = min(best[index], time.perf_counter() - start)
    return best


# ---------------------------------------------------------------------------
# Section "numerics": tpdrake.numerics.gmm against scikit-learn, gmr and PbDlib
# ---------------------------------------------------------------------------


def _clustered(rng: np.random.Generator, n_samples: int, n_features: int, n_components: int):
    """Gaussian clusters, shape (n_samples, n_features)."""
    labels = rng.integers(n_components, size=n_samples)
    centres = 3.0 * rng.normal(size=(n_components, n_features))
    return centres[labels] + rng.normal(size=(n_samples, n_features))


def _trajectories(rng: np.random.Generator, n_demos: int, n_steps: int, n_features: int):
    """[t, y] datapoints of smooth noisy demonstrations, shape (P, M, D)."""
    t = np.linspace(0.0, 2.0, n_steps)
    data = np.empty((n_demos, n_steps, n_features))
    data[:, :, 0] = t
    phases = rng.uniform(0.0, np.pi, size=(n_demos, n_features - 1, 1))
    data[:, :, 1:] = np.swapaxes(np.sin(2.0 * t + phases), 1, 2)
    data[:, :, 1:] += 0.02 * rng.normal(size=(n_demos, n_steps, n_features - 1))
    return data


def _sklearn_em(init, n_iter: int):
    """A scikit-learn GaussianMixture that starts from ``init`` and runs ``n_iter`` EM steps."""
    from sklearn.mixture import GaussianMixture as SklearnGaussianMixture

    return SklearnGaussianMixture(
        n_components=init.n_components,
        covariance_type="full",
        reg_covar=1e-6,
        max_iter=n_iter,
        tol=0.0,
        weights_init=init.priors,
        means_init=init.means,
        precisions_init=np.linalg.inv(init.covariances),
        init_params="random_from_data",  # cheap; overridden by the three *_init
    )


def _fit_quietly(model, X: np.ndarray) -> None:
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(X)


def bench_numerics(config: BenchConfig) -> list[Row]:
    """EM (plain and tensor) and GMR of :mod:`tpdrake.numerics.gmm` against the baselines."""
    from gmr import GMM

    from tpdrake.numerics.gmm import GaussianMixture, fit_gmm, fit_tensor_gmm

    rng = np.random.default_rng(0)
    repeat = config.repeat
    rows = []

    # EM: same data, same initial parameters, same fixed number of iterations.
    n_samples, n_features, n_components = (200, 3, 3) if config.quick else (2000, 5, 3)
    n_iter = 5 if config.quick else 100
    X = _clustered(rng, n_samples, n_features, n_components)
    init = fit_gmm(X, n_components, rng=np.random.default_rng(0), max_iter=0, tol=0).mixture
    ours_s, baseline_s = compare(
        lambda: fit_gmm(X, n_components, init=init, max_iter=n_iter, tol=0),
        lambda: _fit_quietly(_sklearn_em(init, n_iter), X),
        repeat=repeat,
    )
    rows.append(
        Row(
            name="fit_gmm (EM)",
            size=f"N={n_samples}, D={n_features}, K={n_components}, {n_iter} iterations",
            ours_s=ours_s,
            baseline="sklearn GaussianMixture.fit",
            baseline_s=baseline_s,
            note="same initial parameters, tol=0",
        )
    )

    # GMR: 33-D mixture (the WAM task space), K=2, conditioning on 3 dims.
    n_features, n_components, n_queries = (12, 2, 200) if config.quick else (33, 2, 10_000)
    input_dims = [0, 1, 2]
    a = rng.normal(size=(n_components, n_features, n_features))
    covariances = a @ np.swapaxes(a, -1, -2) / n_features + np.eye(n_features)
    means = rng.normal(size=(n_components, n_features))
    priors = np.array([0.4, 0.6])
    mixture = GaussianMixture(priors, means, covariances)
    baseline_gmm = GMM(n_components, priors=priors, means=means, covariances=covariances)
    queries = rng.normal(size=(n_queries, len(input_dims)))
    indices = np.array(input_dims)
    warm_s, cold_s, gmr_s = compare(
        lambda: mixture.predict(input_dims, queries),
        lambda: GaussianMixture(priors, means, covariances).predict(input_dims, queries),
        lambda: baseline_gmm.predict(indices, queries),
        repeat=repeat,
    )
    size = f"{n_queries} queries, D={n_features}, K={n_components}, 3 inputs"
    rows.append(
        Row(
            name="GaussianMixture.predict (GMR)",
            size=size,
            ours_s=warm_s,
            baseline="gmr GMM.predict",
            baseline_s=gmr_s,
            note="regression matrices cached on the mixture",
        )
    )
    rows.append(
        Row(
            name="GaussianMixture(...).predict, cold",
            size=size,
            ours_s=cold_s,
            baseline="gmr GMM.predict",
            baseline_s=gmr_s,
            note="includes validation, Cholesky factors and the regression cache",
        )
    )
    one_query = queries[:1]
    calls = 20 if config.quick else 1000
    ours_s, baseline_s = compare(
        lambda: [mixture.predict(input_dims, one_query) for _ in range(calls)],
        lambda: [baseline_gmm.predict(indices, one_query) for _ in range(calls)],
        repeat=repeat,
    )
    rows.append(
        Row(
            name="GaussianMixture.predict, 1 query",
            size=f"{calls} calls, D={n_features}, K={n_components}",
            ours_s=ours_s,
            baseline="gmr GMM.predict",
            baseline_s=baseline_s,
            note="per-call overhead",
        )
    )

    # Tensor GMM: P demonstrations of M steps of [t, y], shared priors.
    n_demos, n_steps, n_features, n_components = (3, 40, 3, 3) if config.quick else (10, 200, 5, 3)
    n_iter = 5 if config.quick else 100
    data = _trajectories(rng, n_demos, n_steps, n_features)
    pooled = data.reshape(-1, n_features)
    pooled_init = fit_gmm(
        pooled, n_components, rng=np.random.default_rng(0), max_iter=0, tol=0
    ).mixture
    tensor_s, baseline_s = compare(
        lambda: fit_tensor_gmm(data, n_components, max_iter=n_iter, tol=0),
        lambda: _fit_quietly(_sklearn_em(pooled_init, n_iter), pooled),
        repeat=repeat,
    )
    size = f"P={n_demos}, M={n_steps}, D={n_features}, K={n_components}, {n_iter} iterations"
    per_100 = tensor_s * 100 / n_iter
    aim = (
        ""
        if config.quick
        else (
            f"; aim <= {1e3 * TENSOR_EM_AIM:.0f} ms per 100 iterations: "
            + ("met" if per_100 <= TENSOR_EM_AIM else "MISSED")
        )
    )
    rows.append(
        Row(
            name="fit_tensor_gmm (EM, Eq. 5-10)",
            size=size,
            ours_s=tensor_s,
            baseline=f"sklearn GaussianMixture.fit on the {n_demos * n_steps} pooled points",
            baseline_s=baseline_s,
            note="baseline fits a plain GMM of the same data volume, not the tensor model; "
            f"ours {1e3 * per_100:.1f} ms per 100 iterations{aim}",
        )
    )
    return rows


# ---------------------------------------------------------------------------
# Section "drake": the DS-GMR LeafSystem against Drake's C++ TrajectorySource
# ---------------------------------------------------------------------------


def _load_script(name: str):
    """The module ``scripts/<name>.py`` (the scripts folder is not a package)."""
    path = Path(__file__).resolve().parent / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"tpdrake_script_{name}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def bench_drake(config: BenchConfig) -> list[Row]:
    """The rows of ``scripts/bench_drake.py`` (measured there, side by side), as :class:`Row`.

    bench_drake reports ``ours / baseline`` and names its rows
    ``"<ours> vs <baseline>"``; each row's aim and verdict (if any) go into the note.
    """
    measured = _load_script("bench_drake").bench_drake(quick=config.quick, repeats=config.repeat)
    rows = []
    for row in measured:
        name, _, baseline = row["name"].partition(" vs ")
        slowdown = row["ours_s"] / row["baseline_s"]
        verdict = (
            f"slowdown x{slowdown:.2f}" if slowdown >= 1.0 else f"x{1.0 / slowdown:.3g} faster"
        )
        aim = f"; aim {row['aim']}" if row["aim"] else ""
        rows.append(
            Row(
                name=name,
                size="scenario " + (name.split()[0] if name.startswith("reaching") else "wam"),
                ours_s=row["ours_s"],
                baseline=baseline or "baseline",
                baseline_s=row["baseline_s"],
                note=f"{verdict}{aim}; {row['note']}",
            )
        )
    return rows


# ---------------------------------------------------------------------------
# Section "campaign": run_campaign at --jobs 1 against --jobs 2
# ---------------------------------------------------------------------------

BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _blas_threads_of_new_processes(threads: int | None) -> Iterator[None]:
    """Processes started in this block use ``threads`` BLAS/OpenMP threads.

    threadpoolctl limits only this process; worker processes read these
    variables when they load their BLAS. None changes nothing.
    """
    if threads is None:
        yield
        return
    saved = {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}
    os.environ.update({name: str(threads) for name in BLAS_THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _campaign(scenario, *, runs: int, trials: int, tests: int, jobs: int) -> dict:
    """``results.json`` of a campaign run into a temporary folder (seed 0, nothing recorded)."""
    from tpdrake.campaign.campaign import run_campaign

    with tempfile.TemporaryDirectory(prefix="tpdrake-benchmark-") as folder:
        return run_campaign(
            scenario,
            folder,
            runs=runs,
            trials=trials,
            tests=tests,
            seed=0,
            jobs=jobs,
            progress=False,
            record=False,
        )


def _campaign_errors(results: dict) -> tuple:
    """Every error of a campaign: per step and run, and per step, run and test query."""
    return results["errors_m"], [record["errors_m"] for record in results["per_run"]]


def bench_campaign(config: BenchConfig) -> list[Row]:
    """Wall time of a reaching and a WAM campaign at ``jobs=1`` against ``jobs=2``.

    The time is the campaign's own ``wall_time_s`` (the runs, without the
    error plot), one timing each: a full-size campaign takes minutes. Raises
    RuntimeError if the two campaigns' errors differ in any bit.
    """
    from tpdrake.config import load_scenario

    rows = []
    for name in ["reaching"] if config.quick else ["reaching", "wam"]:
        scenario = load_scenario(name)
        if config.quick:
            runs, trials, tests = 2, 1, 1
        else:
            runs, trials, tests = 4, scenario.exploration.n_trials, scenario.evaluation.tests
        size = dict(runs=runs, trials=trials, tests=tests)
        with _blas_threads_of_new_processes(config.blas_threads):
            serial = _campaign(scenario, **size, jobs=1)
            parallel = _campaign(scenario, **size, jobs=CAMPAIGN_JOBS)
        if _campaign_errors(serial) != _campaign_errors(parallel):
            raise RuntimeError(
                f"{name} campaign: errors_m differ between --jobs 1 and --jobs {CAMPAIGN_JOBS}; "
                "a run's result must not depend on the process it runs in"
            )
        speedup = serial["wall_time_s"] / parallel["wall_time_s"]
        rows.append(
            Row(
                name=f"{name} campaign, --jobs {CAMPAIGN_JOBS}",
                size=f"{runs} runs x {trials} trials x {tests} tests",
                ours_s=parallel["wall_time_s"],
                baseline="the same campaign at --jobs 1",
                baseline_s=serial["wall_time_s"],
                note=f"speed-up x{speedup:.2f} on {CAMPAIGN_JOBS} workers "
                f"({os.cpu_count()} cores), aim >= {CAMPAIGN_SPEEDUP_AIM}; errors_m identical "
                f"at --jobs 1 and {CAMPAIGN_JOBS}; one timing each",
            )
        )
    return rows


# ---------------------------------------------------------------------------
# Section "memory": peak resident memory of `tpdrake evaluate wam --jobs 2`
# ---------------------------------------------------------------------------

MEBIBYTE = 1024**2  # [bytes]
MEMORY_SAMPLE_PERIOD = 0.05  # time between two samples of /proc [s]


@dataclass(frozen=True)
class PeakMemory:
    """Peak resident memory of a command and the processes it started."""

    largest_process: int  # peak RSS of its largest single process [bytes], exact (wait4)
    sum_of_peaks: int | None  # sum of every process's peak RSS (VmHWM) [bytes], sampled
    peak_total: int | None  # largest total RSS of the tree at one sample [bytes]
    processes: int  # processes of the tree seen while sampling


def _parent_pids() -> dict[int, int]:
    """The parent pid of every process, from ``/proc/<pid>/stat``."""
    parents = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
        except OSError:  # the process ended meanwhile
            continue
        # After the command name, which is in parentheses and may hold spaces:
        # state, parent pid, ...
        parents[int(entry.name)] = int(stat[stat.rindex(")") + 2 :].split()[1])
    return parents


def _process_tree(root: int) -> list[int]:
    """``root`` and all its descendants."""
    children: dict[int, list[int]] = {}
    for pid, parent in _parent_pids().items():
        children.setdefault(parent, []).append(pid)
    tree, pending = [], [root]
    while pending:
        pid = pending.pop()
        tree.append(pid)
        pending.extend(children.get(pid, ()))
    return tree


def _resident_bytes(pid: int) -> tuple[int, int] | None:
    """``(VmRSS, VmHWM)`` of a process [bytes]; None once it has ended."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return None
    values = {}
    for line in lines:
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            values[key] = int(value.split()[0]) * 1024  # reported in kB
    if len(values) < 2:  # a zombie has no memory lines
        return None
    return values["VmRSS"], values["VmHWM"]


# Runs the command given after the file name and writes the ru_maxrss of its
# process tree to that file. Linux carries a process's high-water mark over
# fork and exec into the child's ru_maxrss, so the command is forked from this
# small process, not from the benchmark (whose own peak would be reported).
_MAXRSS_LAUNCHER = """\
import os, sys
pid = os.fork()
if pid == 0:
    os.execvp(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as stream:
    stream.write(str(usage.ru_maxrss))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def peak_memory(command: Sequence[str], *, cwd: Path) -> PeakMemory:
    """Run ``command`` to its end and measure the peak resident memory of its process tree.

    The largest single process comes from the kernel: ``ru_maxrss`` of
    ``wait4`` covers the command and every child it waited for (a floor of a
    few MiB: the small launcher it is forked from). Where ``/proc`` exists,
    ``VmRSS`` and ``VmHWM`` of every process of the tree are also sampled
    every ``MEMORY_SAMPLE_PERIOD``.

    Raises RuntimeError, with the end of its output, if ``command`` fails.
    """
    sample = Path("/proc/self/status").exists()
    high_water: dict[int, int] = {}
    peak_total = 0
    with tempfile.TemporaryDirectory(prefix="tpdrake-benchmark-") as folder:
        maxrss_file = Path(folder) / "maxrss"
        launcher = [sys.executable, "-I", "-S", "-c", _MAXRSS_LAUNCHER, str(maxrss_file)]
        log_path = Path(folder) / "output.log"
        with open(log_path, "wb") as log:
            # A session of its own, so that an interrupted benchmark can stop the whole tree.
            process = subprocess.Popen(
                [*launcher, *command],
                cwd=cwd,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            try:
                while process.poll() is None:
                    if sample:
                        total = 0
                        for member in _process_tree(process.pid)[1:]:  # without the launcher
                            resident = _resident_bytes(member)
                            if resident is not None:
                                total += resident[0]
                                high_water[member] = max(high_water.get(member, 0), resident[1])
                        peak_total = max(peak_total, total)
                    time.sleep(MEMORY_SAMPLE_PERIOD)
            except BaseException:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                raise
        if process.returncode != 0:
            output = log_path.read_text(errors="replace")[-3000:]
            raise RuntimeError(f"{' '.join(command)} exited with {process.returncode}:\n{output}")
        maxrss = int(maxrss_file.read_text())
    # ru_maxrss is in KiB on Linux, in bytes on macOS.
    largest = maxrss * (1 if sys.platform == "darwin" else 1024)
    return PeakMemory(
        largest_process=largest,
        sum_of_peaks=sum(high_water.values()) if high_water else None,
        peak_total=peak_total if high_water else None,
        processes=len(high_water),
    )


def bench_memory(config: BenchConfig) -> list[Row]:
    """Peak resident memory of a WAM campaign (``tpdrake evaluate``) against an idle pydrake.

    The campaign runs as a subprocess, ``--jobs 2 --no-record``, the
    scenario's full size (``--quick``: 1 run, 1 trial, 1 test), with this
    process's environment. The baseline is ``python -c "import pydrake.all"``.
    """
    from tpdrake.config import load_scenario

    scenario = load_scenario("wam")
    if config.quick:
        runs, trials, tests = 1, 1, 1
    else:
        runs = scenario.evaluation.runs
        trials, tests = scenario.exploration.n_trials, scenario.evaluation.tests
    idle = peak_memory([sys.executable, "-c", "import pydrake.all"], cwd=REPO_ROOT)
    with tempfile.TemporaryDirectory(prefix="tpdrake-benchmark-") as folder:
        command = [sys.executable, "-m", "tpdrake.cli", "evaluate", "wam"]
        command += [f"--jobs={CAMPAIGN_JOBS}", "--no-record", "-o", str(Path(folder) / "wam")]
        if config.quick:
            command += [f"--runs={runs}", f"--trials={trials}", f"--tests={tests}"]
        campaign = peak_memory(command, cwd=REPO_ROOT)
    size = f"{runs} runs x {trials} trials x {tests} tests, --jobs {CAMPAIGN_JOBS}"
    idle_bytes = idle.largest_process

    def row(name: str, peak_bytes: int, how: str) -> Row:
        return Row(
            name=name,
            size=size,
            ours_s=peak_bytes / MEBIBYTE,
            baseline="idle pydrake process (import pydrake.all)",
            baseline_s=idle_bytes / MEBIBYTE,
            unit="MiB",
            note=f"peak RSS x{peak_bytes / idle_bytes:.2f} the size of an idle pydrake "
            f"process; {how}",
        )

    rows = [
        row(
            "wam campaign, largest process",
            campaign.largest_process,
            "ru_maxrss from wait4 (the largest single process of the tree, exact)",
        )
    ]
    if campaign.sum_of_peaks is not None and campaign.peak_total is not None:
        rows.append(
            row(
                "wam campaign, process tree",
                campaign.sum_of_peaks,
                f"sum of the peak RSS (VmHWM) of the tree's {campaign.processes} processes, "
                f"sampled every {1e3 * MEMORY_SAMPLE_PERIOD:.0f} ms: an upper bound of the "
                "simultaneous peak (shared library pages count once per process); the sampled "
                f"total RSS peaked at {campaign.peak_total / MEBIBYTE:.0f} MiB",
            )
        )
    return rows


SECTIONS: dict[str, Callable[[BenchConfig], list[Row]]] = {
    "numerics": bench_numerics,
    "drake": bench_drake,
    "campaign": bench_campaign,
    "memory": bench_memory,
}


# ---------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------


def _format_value(value: float, unit: str) -> str:
    """``value`` for the table: seconds in ms (or us below 0.1 ms), anything else in its unit."""
    if unit == "s":
        return f"{1e3 * value:.3f} ms" if value >= 1e-4 else f"{1e6 * value:.3f} us"
    return f"{value:.1f} {unit}"


def format_table(section: str, rows: Sequence[Row]) -> str:
    """A plain-text table of ``rows``."""
    header = f"{'benchmark':38s} {'ours':>14s} {'baseline':>14s} {'ratio':>8s}  baseline"
    lines = [f"== {section} ==", header, "-" * len(header)]
    for row in rows:
        label = row.baseline + (" [quoted]" if row.quoted else "")
        lines.append(
            f"{row.name:38s} {_format_value(row.ours_s, row.unit):>14s} "
            f"{_format_value(row.baseline_s, row.unit):>14s} {row.ratio:7.3g}x  {label}"
        )
        lines.append(f"{'':38s} {row.size}" + (f"; {row.note}" if row.note else ""))
    return "\n".join(lines)


def write_results(out: Path, sections: dict[str, dict[str, Any]]) -> None:
    """Merge ``sections`` into the JSON file ``out`` (other sections kept), atomically."""
    out = Path(out)
    merged: dict[str, Any] = {}
    if out.exists():
        try:
            existing = json.loads(out.read_text())
        except (OSError, json.JSONDecodeError):
            existing = None
        if isinstance(existing, dict):
            merged.update(existing)
    merged.update(sections)
    write_text_atomic(out, json.dumps(merged, indent=2, sort_keys=True) + "\n")


def _environment() -> dict[str, str]:
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "machine": f"{platform.machine()} {platform.processor()}".strip(),
        "cpus": str(os.cpu_count()),
    }


def run(
    *,
    sections: Sequence[str] | None = None,
    repeat: int = 5,
    out: Path | str | None = DEFAULT_OUT,
    quick: bool = False,
    blas_threads: int | None = 1,
) -> dict[str, list[Row]]:
    """Run benchmark sections, print their tables and merge them into ``out``.

    Parameters
    ----------
    sections : sequence of str, optional
        Names from ``SECTIONS``; all of them by default.
    repeat : int
        Timed runs per measurement (the best is kept), >= 1; the campaign
        and memory sections measure once.
    out : path or None
        JSON file to merge the results into; None writes nothing.
    quick : bool
        Tiny sizes (under a minute for all sections), for the tests of this script.
    blas_threads : int or None
        BLAS/OpenMP threads for ours and the baselines alike (threadpoolctl,
        and the environment of the campaign section's worker processes);
        None leaves the libraries' defaults. One thread by default: on a
        loaded machine multi-threaded OpenBLAS calls on small matrices stall
        for whole scheduler slices, which would time the machine, not the code.
        The memory section runs ``tpdrake evaluate`` in this process's environment.

    Returns
    -------
    rows : dict of str to list of Row
        The rows of every section run.
    """
    names = list(SECTIONS) if sections is None else list(sections)
    unknown = [name for name in names if name not in SECTIONS]
    if unknown:
        raise ValueError(f"unknown sections {unknown}; available: {sorted(SECTIONS)}")
    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat}")
    config = BenchConfig(repeat=repeat, quick=quick, blas_threads=blas_threads)
    results: dict[str, list[Row]] = {}
    records: dict[str, dict[str, Any]] = {}
    for name in names:
        with threadpool_limits(limits=blas_threads):
            rows = SECTIONS[name](config)
        results[name] = rows
        print(format_table(name, rows), end="\n\n")
        records[name] = {
            "rows": [row.as_json() for row in rows],
            "repeat": repeat,
            "quick": quick,
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "environment": {**_environment(), "blas_threads": str(blas_threads)},
            "command": " ".join(sys.argv),
        }
    if out is not None:
        write_results(Path(out), records)
        print(f"wrote {out}")
    return results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--only",
        action="append",
        choices=sorted(SECTIONS),
        metavar="NAME",
        help=f"run only this section (repeatable); one of {sorted(SECTIONS)}",
    )
    parser.add_argument("--repeat", type=int, default=5, help="timed runs, best kept (default 5)")
    parser.add_argument("--quick", action="store_true", help="tiny sizes (for tests)")
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="BLAS threads for ours and the baselines (default 1; 0: library default)",
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=DEFAULT_OUT, help=f"JSON file (default {DEFAULT_OUT})"
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    run(
        sections=args.only,
        repeat=args.repeat,
        out=args.out,
        quick=args.quick,
        blas_threads=args.blas_threads or None,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
