"""evaluate --robustness: the scenario's section, the cases of a run, results.json and the CLI."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tpdrake.campaign.robustness import (
    RobustnessError,
    check_robustness,
    clear_offset,
    push_link,
    robustness_seed,
    run_cases,
    summarise_robustness,
)
from tpdrake.campaign.run import RunSpec, execute_run, robustness_executors_for, run_seeds
from tpdrake.cli import main
from tpdrake.config import ScenarioError, load_scenario, validate_scenario


def _with_robustness(scenario, **changes):
    return scenario.replace(robustness=dataclasses.replace(scenario.robustness, **changes))


@pytest.fixture(scope="module")
def reaching():
    return load_scenario("reaching")


@pytest.fixture(scope="module")
def reaching_run(reaching):
    """A tiny reaching run with its robustness cases."""
    return execute_run(RunSpec(reaching, 0, 3, trials=4, tests=3, robustness=True))


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"cases": ["target_jump", "wobble"]}, "robustness.cases"),
        ({"cases": []}, "robustness.cases"),
        ({"cases": ["push", "push"]}, "robustness.cases"),
        ({"queries": -1}, "robustness.queries"),
        ({"jump_at": 1.0}, "robustness.jump_at"),
        ({"push_at": -0.1}, "robustness.push_at"),
        ({"jump_size": 0.0}, "robustness.jump_size"),
        ({"push_force": -1.0}, "robustness push_force"),
        ({"push_duration": 0.0}, "robustness push_force"),
        ({"push_direction": [0.0, 0.0, 0.0]}, "robustness.push_direction"),
        ({"push_direction": [1.0, 0.0]}, "robustness.push_direction"),
        ({"start_offset": -0.2}, "robustness.start_offset"),
        ({"recovered": 0.0}, "robustness.recovered"),
    ],
)
def test_bad_robustness_settings_are_refused_naming_the_field(reaching, changes, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        validate_scenario(_with_robustness(reaching, **changes), "test")


def test_cases_a_scenario_cannot_run_are_refused_before_any_run():
    with pytest.raises(RobustnessError, match="target_jump"):
        check_robustness(_with_robustness(load_scenario("push"), cases=["target_jump"]))
    with pytest.raises(RobustnessError, match=r"push_link 'nose' is not a link.*wam_tool"):
        check_robustness(_with_robustness(load_scenario("wam"), push_link="nose"))
    check_robustness(load_scenario("push"))  # its own section leaves the jump out


def test_the_push_acts_on_the_tip_frames_body_by_default():
    assert push_link(load_scenario("wam")) == "wam_tool"
    assert push_link(load_scenario("reaching")) == "point_tool"
    assert push_link(_with_robustness(load_scenario("wam"), push_link="wam_link_3")) == "wam_link_3"


def test_the_robustness_stream_is_apart_from_the_runs_streams():
    children = np.random.SeedSequence([4, 2]).spawn(6)
    assert robustness_seed(4, 2).spawn_key == children[5].spawn_key
    assert [s.spawn_key for s in run_seeds(4, 2)] == [c.spawn_key for c in children[:5]]


def test_a_runs_references_are_its_own_step3_trials(reaching, reaching_run):
    record = reaching_run["record"]
    robustness = record["robustness"]
    step3 = record["errors_m"]["task_model"]
    assert robustness["queries"] == 3
    # Undisturbed in the push-capable diagram: the campaign's own trials, bit for bit.
    assert robustness["push"]["reference_errors_m"] == step3
    assert robustness["start_offset"]["reference_errors_m"] == step3
    jump = robustness["target_jump"]
    np.testing.assert_allclose(jump["jump_m"], reaching.robustness.jump_size, rtol=1e-12)
    assert robustness["start_offset"]["start_offset"] == [reaching.robustness.start_offset] * 3
    # A 5 cm offset on each of the point's three axes shifts its start by 5 sqrt(3) cm.
    np.testing.assert_allclose(robustness["start_offset"]["tip_shift_m"], 0.05 * np.sqrt(3))
    # The built-in reaching push moves the point at least 5 cm off its path.
    assert min(robustness["push"]["peak_deviation_m"]) >= 0.05
    for case in ("target_jump", "push", "start_offset"):
        assert len(robustness[case]["errors_m"]) == 3


def test_the_jump_reference_is_a_trial_planned_for_the_new_target(reaching, reaching_run):
    model = reaching_run["model"]
    queries = np.asarray(reaching_run["record"]["queries"])
    seed = robustness_seed(3, 0)
    executors = robustness_executors_for(reaching)
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    new_query = queries[0].copy()
    new_query[3:] += reaching.robustness.jump_size * direction
    planned = executors.drake.run(model.predict(new_query), new_query)
    expected = reaching.layout.final_point_error(new_query, planned.measured)
    record = reaching_run["record"]["robustness"]
    assert record["target_jump"]["reference_errors_m"][0] == expected


def test_zero_size_disturbances_give_the_references(reaching, reaching_run):
    scenario = _with_robustness(
        reaching, cases=["push", "start_offset"], push_force=0.0, start_offset=0.0, queries=2
    )
    record = run_cases(
        scenario,
        robustness_executors_for(scenario),
        reaching_run["model"],
        np.asarray(reaching_run["record"]["queries"]),
        robustness_seed(3, 0),
    )
    assert record["queries"] == 2 and "target_jump" not in record
    for case in ("push", "start_offset"):
        assert record[case]["errors_m"] == record[case]["reference_errors_m"]
    assert record["push"]["peak_deviation_m"] == [0.0, 0.0]
    assert record["push"]["recovery_time_s"] == [0.0, 0.0]


def test_the_cases_do_not_change_each_others_draws(reaching, reaching_run):
    only = _with_robustness(reaching, cases=["start_offset"])
    record = run_cases(
        only,
        robustness_executors_for(only),
        reaching_run["model"],
        np.asarray(reaching_run["record"]["queries"]),
        robustness_seed(3, 0),
    )
    assert record["start_offset"] == reaching_run["record"]["robustness"]["start_offset"]


def test_an_offset_start_inside_the_pillar_is_passed_over():
    """Of the 16 sign patterns of 0.2 rad around the WAM's start, some put the arm in the
    pillar: the first clear one in the candidates' order is run."""
    from itertools import product

    wam = load_scenario("wam")
    executor = robustness_executors_for(wam).drake
    start = np.asarray(wam.plant.start_posture)
    patterns = 0.2 * np.array(list(product([-1.0, 1.0], repeat=4)))
    distance = executor.path_diagnostics.obstacle_distance
    touching = [p for p in patterns if distance(start + p) <= 0.0]
    clear = [p for p in patterns if distance(start + p) > 0.0]
    assert touching and clear
    candidates = np.array([touching[0], *touching[1:2], clear[0], clear[1]])
    passed, offset = clear_offset(executor, start, candidates)
    assert passed == min(len(touching), 2)
    np.testing.assert_array_equal(offset, clear[0])
    # None clear: the last candidate, counted as passed over.
    assert clear_offset(executor, start, np.array(touching[:2]))[0] == 1


def test_the_summary_is_the_per_run_means_of_the_cases(reaching):
    scenario = _with_robustness(reaching, cases=["push", "start_offset"])

    def run(errors, references, deviations, times, contacts):
        return {
            "robustness": {
                "queries": len(errors),
                "push": {
                    "errors_m": errors,
                    "reference_errors_m": references,
                    "contacts": contacts,
                    "reference_contacts": 0,
                    "failures": contacts,
                    "peak_deviation_m": deviations,
                    "recovery_time_s": times,
                },
                "start_offset": {
                    "errors_m": references,
                    "reference_errors_m": references,
                    "contacts": 0,
                    "reference_contacts": 0,
                    "failures": 0,
                    "start_offset": [0.2, 0.2],
                    "tip_shift_m": [0.1, 0.3],
                },
            }
        }

    records = [
        run([0.002, 0.004], [0.001, 0.001], [0.06, 0.04], [0.3, None], 1),
        run([0.001, 0.001], [0.001, 0.001], [0.1, 0.1], [0.5, 0.7], 0),
    ]
    summary = summarise_robustness(scenario, records)
    push = summary["push"]
    assert push["errors_m"] == pytest.approx([0.003, 0.001])
    assert push["reference_errors_m"] == pytest.approx([0.001, 0.001])
    assert push["peak_deviation_m"] == pytest.approx([0.05, 0.1])
    assert push["contacts"] == 1 and push["failures"] == 1
    assert push["never_recovered"] == 1 and push["under_5cm"] == 1
    assert push["recovery_time"]["median"] == pytest.approx(0.5)
    assert push["runs_within_2x"] == 1  # ratios 3 and 1
    assert push["ratio"]["median"] == pytest.approx(2.0)
    assert summary["start_offset"]["tip_shift"]["median"] == pytest.approx(0.2)
    assert summary["start_offset"]["redrawn"] == 0
    assert summary["queries_per_run"] == [2, 2]
    assert "target_jump" not in summary


def test_evaluate_robustness_end_to_end(tmp_path, capsys):
    out = tmp_path / "reaching"
    arguments = ["evaluate", "reaching", "--runs", "2", "--trials", "3", "--tests", "2"]
    arguments += ["--jobs", "1", "--no-record", "--set", "robustness.queries=1"]
    assert main([*arguments, "--robustness", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "robustness target_jump" in printed and "robustness.png" in printed
    results = json.loads((out / "results.json").read_text())
    robustness = results["robustness"]
    for case, size in (
        ("target_jump", "jump_m"),
        ("push", "peak_deviation_m"),
        ("start_offset", "start_offset"),
    ):
        entry = robustness[case]
        assert len(entry["errors_m"]) == len(entry["reference_errors_m"]) == 2
        assert len(entry[size]) == 2 and isinstance(entry["contacts"], int)
    assert robustness["queries_per_run"] == [1, 1]
    assert (out / "robustness.png").stat().st_size > 0
    # results/ keeps a campaign's summary.json: the robustness object whole.
    script = Path(__file__).parents[1] / "scripts" / "campaign_summary.py"
    done = subprocess.run(
        [sys.executable, str(script), str(out), "--command", "c"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["robustness"] == robustness
    # The folder holds a robustness campaign: asking for a plain one there is refused.
    assert main([*arguments, "-o", str(out)]) == 2
    assert "--robustness" in capsys.readouterr().err


def test_evaluate_robustness_refuses_a_case_the_task_cannot_run(tmp_path, capsys):
    code = main(
        [
            "evaluate",
            "push",
            "--runs",
            "1",
            "--trials",
            "0",
            "--tests",
            "1",
            "--robustness",
            "--set",
            "robustness.cases=[target_jump]",
            "-o",
            str(tmp_path / "push"),
        ]
    )
    error = capsys.readouterr().err
    assert code == 2 and "target_jump" in error and "Traceback" not in error
    assert len(error.strip().splitlines()) == 1
    assert not (tmp_path / "push").exists()
