"""The paper's settings one switch away: each built-in ``X`` and its ``X-paper``.

``X`` holds the best settings measured for its task; ``X-paper`` the paper's.
They must differ in the method's choices listed here and nowhere else (the
same robot, scene, demonstrations, encoding sizes and protocol), so a
campaign of each on the same seed is a paired comparison and ``X-paper``
keeps reproducing the README's paper column.
"""

import dataclasses

import pytest

from tpdrake.config import load_scenario
from tpdrake.config.loading import scenario_path

# The paper's choice of every field in which a best-settings scenario departs from it.
PAPER_CHOICES = {
    "exploration.strategy": "demonstrated",
    "exploration.demonstration_outcomes": "recorded",
    "task_model.input_features": "linear",
    "trajectory.max_iter": 200,
    "trajectory.tol": 1e-8,
    "trajectory.end_of_motion": "extrapolate",
    "trajectory.covariance_prior": "map",
    "simulation.coupling": "open_loop",
}

# Per task: the fields whose best measured value is not the paper's, and that value.
BEST_DEPARTURES = {
    "reaching": {
        "exploration.strategy": "least_explored",
        "exploration.demonstration_outcomes": "measured",
        "trajectory.end_of_motion": "brake",
        "simulation.coupling": "reset",
    },
    "wam": {
        "exploration.strategy": "least_explored",
        "exploration.demonstration_outcomes": "measured",
        "task_model.input_features": "quadratic",
        "trajectory.end_of_motion": "brake",
        "simulation.coupling": "reset",
    },
    "push": {
        "exploration.strategy": "least_explored",
        "exploration.demonstration_outcomes": "measured",
        "task_model.input_features": "quadratic",
        "trajectory.max_iter": 5,
        "trajectory.tol": 0.0,
        "trajectory.end_of_motion": "brake",
        "simulation.coupling": "reset",
    },
}

# K* of the paper (reaching: one component; WAM: one per side of the pillar)
# and of the push task, which follows the WAM's.
PAPER_COMPONENTS = {"reaching": 1, "wam": 2, "push": 2}


def _flat(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@pytest.mark.parametrize("task", sorted(BEST_DEPARTURES))
def test_best_and_paper_scenarios_differ_only_in_the_listed_method_choices(task):
    best = _flat(dataclasses.asdict(load_scenario(task)))
    paper = _flat(dataclasses.asdict(load_scenario(f"{task}-paper")))
    assert best.keys() == paper.keys()
    differing = {key for key in best if best[key] != paper[key]}
    assert differing == {"name"} | set(BEST_DEPARTURES[task])
    for key, value in BEST_DEPARTURES[task].items():
        assert best[key] == value
        assert paper[key] == PAPER_CHOICES[key]


@pytest.mark.parametrize("task", sorted(BEST_DEPARTURES))
def test_paper_scenarios_hold_the_paper_choices_explicitly(task):
    """The paper files name every choice, so a change of the schema's defaults cannot move them."""
    scenario = load_scenario(f"{task}-paper")
    flat = _flat(dataclasses.asdict(scenario))
    for key, value in PAPER_CHOICES.items():
        assert flat[key] == value, key
    assert scenario.task_model.n_components == PAPER_COMPONENTS[task]
    assert scenario.name == f"{task}-paper"
    text = scenario_path(f"{task}-paper").read_text()
    for key in PAPER_CHOICES:
        assert f"  {key.split('.')[-1]}:" in text, key
