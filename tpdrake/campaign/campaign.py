"""The paper's campaign (section III), run or resumed into a folder: ``tpdrake evaluate``.

A campaign is R independent runs of the three steps (:mod:`tpdrake.campaign.run`),
executed in this process, worker processes or on Dask
(:mod:`tpdrake.campaign.pools`) and stored run by run in a resumable folder
(:mod:`tpdrake.campaign.folder`), whose results.json, plots and recording come
from :mod:`tpdrake.campaign.summaries`, :mod:`tpdrake.campaign.plots` and
:mod:`tpdrake.drake.recording`. The names: the package and everything in it
say *campaign* (:func:`run_campaign`, :class:`CampaignError`); ``evaluate`` is
the command-line verb that runs one, ``compare`` the one that runs a
campaign per strategy (:func:`tpdrake.campaign.comparison.run_comparison`).
"""

import os
import time
from collections.abc import Sequence
from pathlib import Path

from tpdrake.campaign.folder import CampaignFolder
from tpdrake.campaign.pools import connect_dask, execute_runs
from tpdrake.campaign.robustness import check_robustness
from tpdrake.campaign.run import CampaignError
from tpdrake.config import Scenario
from tpdrake.learner import scenario_timed_like
from tpdrake.numerics.demonstrations import Demonstrations


def check_arguments(
    scenario: Scenario,
    *,
    runs: int,
    trials: int,
    tests: int,
    jobs: int,
    demos: Demonstrations | None,
) -> Scenario:
    """Refuse arguments a campaign cannot run with; the scenario timed like ``demos``.

    Raises
    ------
    CampaignError
        Counts out of range, demonstrations of another shape than the
        scenario's, or learning-curve checkpoints beyond the trial count.
    """
    if runs < 1 or tests < 1 or trials < 0 or jobs < 1:
        raise CampaignError("need runs >= 1, tests >= 1, trials >= 0 and jobs >= 1")
    beyond = [n for n in scenario.evaluation.checkpoints if n > trials]
    if beyond:
        raise CampaignError(
            f"--checkpoints (evaluation.checkpoints) {max(beyond)} is beyond the {trials} "
            f"trials of a run; give trial counts up to {trials}"
        )
    if demos is not None:
        demos.check_fits(scenario.n_dof, scenario.n_task_params, source="--demos")
        scenario = scenario_timed_like(scenario, demos)
    return scenario


def run_campaign(
    scenario: Scenario,
    out_dir: str | os.PathLike,
    *,
    runs: int,
    trials: int,
    tests: int,
    seed: int,
    jobs: int = 1,
    demos: Demonstrations | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    record: bool = True,
    overrides: Sequence[str] = (),
    robustness: bool = False,
) -> dict:
    """Run (or resume) a campaign into ``out_dir`` and write its results.

    Writes ``runs/run_NNN.json`` per finished run, then ``results.json``,
    ``errors.png``, ``learning_curve.png``, and with ``record``
    ``paths.png`` and ``recording.html``. Re-running with the same
    arguments skips finished runs; other arguments on a folder holding a
    campaign are refused. ``overrides`` (the command line's ``KEY=VALUE``
    scenario changes, already applied to ``scenario``) is recorded in
    results.json. ``robustness`` runs the scenario's robustness cases on
    every run's step-3 model (:mod:`tpdrake.campaign.robustness`): results.json
    gains a ``robustness`` object and the folder ``robustness.png``.

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    scenario = check_arguments(
        scenario, runs=runs, trials=trials, tests=tests, jobs=jobs, demos=demos
    )
    if robustness:
        check_robustness(scenario)
    folder = CampaignFolder(
        scenario,
        Path(out_dir),
        runs=runs,
        trials=trials,
        tests=tests,
        seed=seed,
        demos=demos,
        overrides=overrides,
        robustness=robustness,
    )
    folder.check()
    # Connect first: an unreachable scheduler must leave no folder behind.
    client = connect_dask(scheduler) if scheduler else None
    started = time.perf_counter()
    specs = folder.open()
    execute_runs(
        specs,
        folder.store,
        total_runs=runs,
        jobs=jobs,
        client=client,
        progress=progress,
        trials=trials,
    )
    return folder.finish(started=started, jobs=jobs, record=record)
