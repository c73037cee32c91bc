"""A campaign's resumable results folder: its manifest, one file per finished run, the outputs.

Layout of ``DIR``:

- ``campaign.json``: the manifest, the fingerprint of the campaign's arguments
  (results format, scenario, runs, trials, tests, seed, demonstrations'
  digest); a folder holding another campaign is refused;
- ``runs/run_NNN.json``: each finished run's record, written last, with
  ``runs/run_NNN_model.npz`` (its step-3 model) and for run 0
  ``runs/run_000_recording.npz`` (the recording's queries and demonstrations);
- ``results.json``, ``errors.png``, ``learning_curve.png``, with
  ``--robustness`` ``robustness.png``, and, when recorded, ``paths.png`` and
  ``recording.html``, once every run is there.

Every file is written atomically (a temporary file renamed over the name),
so whatever stands under a final name is complete: a campaign killed at any
moment resumes with the runs whose record exists.
"""

import hashlib
import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from tpdrake.campaign.plots import plot_errors, plot_learning_curve, plot_paths, plot_robustness
from tpdrake.campaign.robustness import summarise_robustness
from tpdrake.campaign.run import CampaignError, RunSpec
from tpdrake.campaign.summaries import summarise
from tpdrake.config import Scenario
from tpdrake.drake.recording import ReproducedPaths, record_reproductions
from tpdrake.files import save_npz_atomic, write_text_atomic
from tpdrake.numerics.demonstrations import Demonstrations
from tpdrake.numerics.task_model import TaskModel

RESULTS_FORMAT_VERSION = 2
"""Version of the folder's file formats; a folder of another version is refused."""


def fingerprint(
    scenario: Scenario,
    runs: int,
    trials: int,
    tests: int,
    seed: int,
    demos: Demonstrations | None,
    robustness: bool = False,
) -> dict:
    """campaign.json: what a campaign's numbers depend on (the demonstrations by digest)."""
    digest = None
    if demos is not None:
        hasher = hashlib.sha256()
        for array in (demos.t, demos.positions, demos.task_params):
            hasher.update(np.ascontiguousarray(array).tobytes())
        digest = hasher.hexdigest()
    return {
        "format_version": RESULTS_FORMAT_VERSION,
        "scenario": asdict(scenario),
        "runs": runs,
        "trials": trials,
        "tests": tests,
        "seed": seed,
        "demos_sha256": digest,
        "robustness": robustness,
    }


def write_json_atomic(path: Path, data) -> None:
    """Write JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def run_path(out_dir: Path, index: int) -> Path:
    """The record of run ``index``: ``runs/run_NNN.json``."""
    return out_dir / "runs" / f"run_{index:03d}.json"


def model_path(out_dir: Path, index: int) -> Path:
    """The step-3 model of run ``index``: ``runs/run_NNN_model.npz``."""
    return out_dir / "runs" / f"run_{index:03d}_model.npz"


def recording_inputs_path(out_dir: Path) -> Path:
    """Run 0's recording queries and demonstrations: ``runs/run_000_recording.npz``."""
    return out_dir / "runs" / "run_000_recording.npz"


class CampaignFolder:
    """One campaign's folder: its fingerprint, finished runs and final outputs."""

    def __init__(
        self,
        scenario: Scenario,
        out_dir: Path,
        *,
        runs: int,
        trials: int,
        tests: int,
        seed: int,
        demos: Demonstrations | None,
        overrides: Sequence[str],
        robustness: bool = False,
    ):
        self.scenario = scenario
        self.out_dir = out_dir
        self.runs, self.trials, self.tests, self.seed = runs, trials, tests, seed
        self.demos = demos
        self.overrides = list(overrides)
        self.robustness = robustness
        self.fingerprint = fingerprint(scenario, runs, trials, tests, seed, demos, robustness)
        self.first_run: dict | None = None
        self.pending: list[int] = []

    @property
    def manifest(self) -> Path:
        return self.out_dir / "campaign.json"

    def check(self) -> None:
        """Refuse a folder that is not one or holds a campaign with other arguments."""
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise CampaignError(f"{self.out_dir} exists and is not a folder; give another -o DIR")
        if not self.manifest.exists():
            return
        try:
            stored = json.loads(self.manifest.read_text())
        except json.JSONDecodeError:
            stored = None
        version = stored.get("format_version") if isinstance(stored, dict) else None
        if version != RESULTS_FORMAT_VERSION:
            raise CampaignError(
                f"{self.out_dir} holds a campaign in results format {version}, this tpdrake "
                f"writes format {RESULTS_FORMAT_VERSION}; use another -o DIR or delete that one"
            )
        if stored != self.fingerprint:
            raise CampaignError(
                f"{self.out_dir} holds a campaign with other arguments (scenario, --set, runs, "
                "trials, tests, seed, demonstrations or --robustness); use another -o DIR or "
                "delete that one"
            )

    def open(self) -> list[RunSpec]:
        """Write the manifest if new; the specs of the runs still missing."""
        if not self.manifest.exists():
            write_json_atomic(self.manifest, self.fingerprint)
        self.pending = [i for i in range(self.runs) if not run_path(self.out_dir, i).exists()]
        recorded = self.scenario.evaluation.recorded_reproductions
        return [
            RunSpec(
                self.scenario,
                i,
                self.seed,
                self.trials,
                self.tests,
                self.demos,
                recorded,
                self.robustness,
            )
            for i in self.pending
        ]

    def store(self, output: dict) -> None:
        """Write one finished run (model, recording inputs of run 0, record last)."""
        index = output["record"]["run"]
        output["model"].save(model_path(self.out_dir, index))
        if index == 0:
            self.first_run = output
            save_npz_atomic(
                recording_inputs_path(self.out_dir),
                queries=output["recording_queries"],
                t=output["demos"].t,
                positions=output["demos"].positions,
                task_params=output["demos"].task_params,
            )
        write_json_atomic(run_path(self.out_dir, index), output["record"])

    def finish(self, *, started: float, jobs: int, record: bool) -> dict:
        """Summarise every run into results.json, the plots and (optionally) the recording."""
        records = [json.loads(run_path(self.out_dir, i).read_text()) for i in range(self.runs)]
        results = summarise(
            self.scenario,
            records,
            runs=self.runs,
            seed=self.seed,
            trials=self.trials,
            tests=self.tests,
        )
        if self.robustness:
            results["robustness"] = summarise_robustness(self.scenario, records)
            plot_robustness(results, self.out_dir / "robustness.png")
        results["overrides"] = self.overrides
        results["wall_time_s"] = time.perf_counter() - started
        results["jobs"] = jobs
        results["resumed_runs"] = self.runs - len(self.pending)
        plot_errors(results, self.out_dir / "errors.png")
        plot_learning_curve(results, self.out_dir / "learning_curve.png")
        if record:
            self._record()
        write_json_atomic(self.out_dir / "results.json", results)
        return results

    def _record(self) -> None:
        """recording.html and paths.png: run 0's model on its recording queries, in Drake."""

        model = (
            self.first_run["model"]
            if self.first_run
            else TaskModel.load(model_path(self.out_dir, 0))
        )
        with np.load(recording_inputs_path(self.out_dir)) as data:
            demo_arrays = {key: data[key] for key in data.files}
        queries = demo_arrays.pop("queries")

        def draw(paths: ReproducedPaths) -> None:
            plot_paths(
                paths.demonstrated,
                paths.reproduced,
                paths.targets,
                self.out_dir / "paths.png",
                paths.bodies,
                self.scenario.plant.obstacles,
            )

        record_reproductions(
            self.scenario,
            model,
            Demonstrations(**demo_arrays),
            queries,
            html_path=self.out_dir / "recording.html",
            on_paths=draw,
        )
