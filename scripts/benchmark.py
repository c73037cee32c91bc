"""Benchmarks of tpdrake against baselines, timed side by side in one process.

Every row times our implementation and a baseline on the same input (best of
``--repeat`` runs with ``time.perf_counter``) and reports the ratio
``baseline / ours`` (above 1: ours is faster). Figures quoted from the
literature instead of measured are marked ``quoted``. The table is printed and
merged, section by section, into ``results/benchmarks.json`` (written
atomically; sections from other runs survive).

Sections live in the ``SECTIONS`` registry: a section is a function
``bench_<name>(config: BenchConfig) -> list[Row]``; add one there to extend
the benchmark. ``--quick`` runs tiny sizes (used by the tests).

Examples::

    python scripts/benchmark.py                  # all sections, full size
    python scripts/benchmark.py --only numerics --repeat 10
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO_ROOT / "results" / "benchmarks.json"

# PbDlib (Octave) tensor-GMM EM, as quoted for the paper's setting (P = 10
# demonstrations, M = 200 steps, K = 3): 13 ms per iteration. Not measured here.
PBDLIB_OCTAVE_SECONDS_PER_ITERATION = 13e-3


@dataclass(frozen=True)
class BenchConfig:
    """What every section gets: repetitions and whether to run tiny sizes."""

    repeat: int  # timed runs per measurement; the best is kept
    quick: bool  # tiny sizes, for the test of this script


@dataclass(frozen=True)
class Row:
    """One benchmark: ours against one baseline."""

    name: str  # what is timed
    size: str  # problem size, human-readable
    ours_s: float  # best time of ours [s]
    baseline: str  # what we compare against
    baseline_s: float  # best time of the baseline [s] (or the quoted figure)
    quoted: bool = False  # True: baseline_s is a published figure, not measured here
    note: str = ""

    @property
    def ratio(self) -> float:
        """``baseline_s / ours_s``: how many times faster ours is."""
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
# Section "numerics": tpdrake.gmm against scikit-learn, gmr and PbDlib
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
    """EM (plain and tensor) and GMR of :mod:`tpdrake.gmm` against the baselines."""
    from gmr import GMM

    from tpdrake.gmm import GaussianMixture, fit_gmm, fit_tensor_gmm

    rng = np.random.default_rng(0)
    repeat = config.repeat
    rows = []

    # EM: same data, same initial parameters, same fixed number of iterations.
    n_samples, n_features, n_components = (200, 3, 3) if config.quick else (2000, 5, 3)
    n_iter = 5 if config.quick else 100
    X = _clustered(rng, n_samples, n_features, n_components)
    init = fit_gmm(X, n_components, rng=0, max_iter=0, tol=0).mixture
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
    pooled_init = fit_gmm(pooled, n_components, rng=0, max_iter=0, tol=0).mixture
    tensor_s, baseline_s = compare(
        lambda: fit_tensor_gmm(data, n_components, max_iter=n_iter, tol=0),
        lambda: _fit_quietly(_sklearn_em(pooled_init, n_iter), pooled),
        repeat=repeat,
    )
    size = f"P={n_demos}, M={n_steps}, D={n_features}, K={n_components}, {n_iter} iterations"
    rows.append(
        Row(
            name="fit_tensor_gmm (EM, Eq. 5-10)",
            size=size,
            ours_s=tensor_s,
            baseline=f"sklearn GaussianMixture.fit on the {n_demos * n_steps} pooled points",
            baseline_s=baseline_s,
            note="baseline fits a plain GMM of the same data volume, not the tensor model",
        )
    )
    rows.append(
        Row(
            name="fit_tensor_gmm (EM, Eq. 5-10)",
            size=size,
            ours_s=tensor_s,
            baseline="PbDlib Octave, 13 ms/iteration (quoted, not measured)",
            baseline_s=PBDLIB_OCTAVE_SECONDS_PER_ITERATION * n_iter,
            quoted=True,
            note=f"target: < 25 ms per 100 iterations; ours "
            f"{1e3 * tensor_s * 100 / n_iter:.1f} ms per 100",
        )
    )
    return rows


SECTIONS: dict[str, Callable[[BenchConfig], list[Row]]] = {
    "numerics": bench_numerics,
}


# ---------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------


def format_table(section: str, rows: Sequence[Row]) -> str:
    """A plain-text table of ``rows``."""
    header = f"{'benchmark':38s} {'ours [ms]':>10s} {'baseline [ms]':>14s} {'ratio':>8s}  baseline"
    lines = [f"== {section} ==", header, "-" * len(header)]
    for row in rows:
        label = row.baseline + (" [quoted]" if row.quoted else "")
        lines.append(
            f"{row.name:38s} {1e3 * row.ours_s:10.3f} {1e3 * row.baseline_s:14.3f} "
            f"{row.ratio:7.1f}x  {label}"
        )
        lines.append(f"{'':38s} {row.size}" + (f"; {row.note}" if row.note else ""))
    return "\n".join(lines)


def write_results(out: Path, sections: dict[str, dict[str, Any]]) -> None:
    """Merge ``sections`` into the JSON file ``out`` (other sections kept), atomically."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    merged: dict[str, Any] = {}
    if out.exists():
        try:
            existing = json.loads(out.read_text())
        except (OSError, json.JSONDecodeError):
            existing = None
        if isinstance(existing, dict):
            merged.update(existing)
    merged.update(sections)
    descriptor, temporary = tempfile.mkstemp(dir=out.parent, prefix=out.name, suffix=".tmp")
    try:
        with os.fdopen(descriptor, "w") as stream:
            json.dump(merged, stream, indent=2, sort_keys=True)
            stream.write("\n")
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, out)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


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
        Timed runs per measurement (the best is kept), >= 1.
    out : path or None
        JSON file to merge the results into; None writes nothing.
    quick : bool
        Tiny sizes (seconds in total), for the tests of this script.
    blas_threads : int or None
        BLAS/OpenMP threads for ours and the baselines alike (threadpoolctl);
        None leaves the libraries' defaults. One thread by default: on a
        loaded machine multi-threaded OpenBLAS calls on small matrices stall
        for whole scheduler slices, which would time the machine, not the code.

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
    config = BenchConfig(repeat=repeat, quick=quick)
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
