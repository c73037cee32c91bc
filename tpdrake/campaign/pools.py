"""Where a campaign's runs execute: this process, a pool of worker processes, or Dask.

Runs are independent and seeded by their :class:`~tpdrake.campaign.run.RunSpec`
alone, so one process, ``--jobs J`` spawned worker processes and a Dask
cluster give bit-for-bit the same records; only the order in which they
finish differs, and each finished run is handed to the caller as it comes.
Per worker process the executor, the reachability check and recent
demonstrations are built once (:mod:`tpdrake.campaign.run`).
"""

import sys
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

from tqdm import tqdm

from tpdrake.campaign.run import CampaignError, RunSpec, execute_run


class Progress:
    """The campaign's progress on stderr through tqdm: runs done, rate and ETA,
    and in one process the current run's trial. Off when stderr is not a
    terminal, unless ``enabled`` says otherwise."""

    def __init__(self, total_runs: int, done_runs: int, trials: int, enabled: bool | None = None):
        self.trials = trials
        self._bar = tqdm(
            total=total_runs,
            initial=done_runs,
            desc="runs",
            unit="run",
            file=sys.stderr,
            dynamic_ncols=True,
            disable=not (sys.stderr.isatty() if enabled is None else enabled),
        )

    def trial_done(self, index: int) -> None:
        """Trial ``index`` (from 0) of the current run is done."""
        if not self._bar.disable:
            self._bar.set_postfix_str(f"trial {index + 1}/{self.trials}", refresh=False)
            self._bar.update(0)  # redraws at most every tqdm's mininterval

    def run_done(self) -> None:
        self._bar.set_postfix_str("", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def _iter_local(specs: list[RunSpec], jobs: int, progress: Progress) -> Iterable[dict]:
    if jobs <= 1:
        for spec in specs:
            yield execute_run(spec, on_trial=progress.trial_done)
        return
    # Spawned, not forked: a worker builds its own Drake diagrams from the spec.
    context = get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = [pool.submit(execute_run, spec) for spec in specs]
        for future in as_completed(futures):
            yield future.result()


def connect_dask(scheduler: str):
    """A Dask client of the scheduler at ``scheduler``, or a clear CampaignError."""
    try:
        from distributed import Client
    except ImportError:
        raise CampaignError(
            "--scheduler needs the Dask `distributed` package: pip install 'tpdrake[dask]'"
        ) from None
    try:
        return Client(scheduler, timeout="5s")
    except (OSError, TimeoutError) as error:
        raise CampaignError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None


def _iter_dask(specs: list[RunSpec], client) -> Iterable[dict]:
    from distributed import as_completed as dask_completed

    with client:
        futures = client.map(execute_run, specs, pure=False)
        for future in dask_completed(futures):
            yield future.result()


def execute_runs(
    specs: list[RunSpec],
    store: Callable[[dict], None],
    *,
    total_runs: int,
    jobs: int,
    client,
    progress: bool | None,
    trials: int,
) -> None:
    """Run ``specs`` in one pool and ``store`` each finished run's output as it comes.

    Parameters
    ----------
    specs : list of RunSpec
        The runs still to do, in the order they are queued.
    store : callable
        ``store(output)`` with :func:`~tpdrake.campaign.run.execute_run`'s output.
    total_runs : int
        Runs of the whole campaign, finished ones included (for the progress bar).
    jobs : int
        Worker processes (1: this process); ignored with a Dask ``client``.
    client : distributed.Client or None
        Sends the runs to its cluster instead.
    progress : bool or None
        Show the progress bar; None: when stderr is a terminal.
    trials : int
        Exploration trials per run (for the progress bar).
    """
    bar = Progress(total_runs, total_runs - len(specs), trials, progress)
    outputs = _iter_dask(specs, client) if client else _iter_local(specs, jobs, bar)
    try:
        for output in outputs:
            store(output)
            bar.run_done()
    finally:
        bar.close()
