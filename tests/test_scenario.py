"""Scenario files (tpdrake.scenario): the built-ins, typed loading, validation, resolution."""

import math

import pytest
from pydrake.common.yaml import yaml_load

from tpdrake.scenario import (
    DIAGRAMS_DIR,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_path,
    validate_scenario,
)

REACHING_YAML = (DIAGRAMS_DIR / "reaching.yaml").read_text()


def write_variant(tmp_path, old, new, name="variant.yaml"):
    assert REACHING_YAML.count(old) == 1, old
    path = tmp_path / name
    path.write_text(REACHING_YAML.replace(old, new))
    return path


def test_reaching_scenario_matches_the_paper_setup():
    scenario = load_scenario("reaching")
    assert isinstance(scenario, Scenario) and scenario.name == "reaching"
    assert scenario.demonstrations.count == 12  # P
    assert scenario.n_dof == 3 and scenario.start_in_task_params
    assert scenario.n_task_params == 6  # start and end point
    assert scenario.trajectory.n_components == 4  # K: N_t = 2 K (1 + 3) = 32
    assert scenario.exploration.n_trials == 50
    assert scenario.trajectory.damping_gain == pytest.approx(math.sqrt(200.0))
    assert scenario.duration == pytest.approx(199 * 0.01)


def test_wam_scenario_matches_the_paper_setup():
    scenario = load_scenario("wam")
    assert scenario.name == "wam" and scenario.demonstrations.generator == "wam"
    assert scenario.demonstrations.count == 10
    assert scenario.n_dof == 4 and not scenario.start_in_task_params
    assert scenario.n_task_params == 3  # the target
    assert scenario.trajectory.n_components == 3  # N_t = 2 K (1 + 4) = 30
    assert scenario.exploration.n_trials == 30
    assert scenario.task_model.n_components == 2  # K*: left and right of the obstacle
    assert len(scenario.plant.obstacles) == 1


@pytest.mark.parametrize("name", ["reaching", "wam", "push"])
def test_builtin_scenario_values_are_the_files_values(name):
    # Every number of the typed load equals the untyped YAML (nothing dropped or defaulted).
    raw = yaml_load(filename=str(DIAGRAMS_DIR / f"{name}.yaml"))
    scenario = load_scenario(name)

    def compare(typed, data, where):
        for key, value in data.items():
            field = getattr(typed, key)
            if isinstance(value, dict):
                compare(field, value, f"{where}.{key}")
            elif isinstance(value, list) and value and isinstance(value[0], dict):
                for i, item in enumerate(value):
                    compare(field[i], item, f"{where}.{key}[{i}]")
            else:
                assert field == value, f"{where}.{key}"

    compare(scenario, raw, name)


def test_unknown_key_is_an_error_naming_the_file(tmp_path):
    path = write_variant(tmp_path, "  settle: 0.5\n", "  settle: 0.5\n  setle_time: 0.2\n")
    with pytest.raises(ScenarioError, match=r"setle_time.*unknown") as error:
        load_scenario(path)
    assert str(error.value).startswith(str(path))


@pytest.mark.parametrize(
    ("old", "new"),
    [("count: 12", "count: twelve"), ("gravity: true", "gravity: 3"), ("kp: [", "kp: 7 #[")],
    ids=["int", "bool", "list"],
)
def test_wrong_type_is_an_error_naming_the_file(tmp_path, old, new):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(error.value).startswith(f"{path}: ")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("kd: [100.0, 100.0, 100.0]", "kd: [100.0, 100.0]", "plant.kd has 2 entries but plant.kp"),
        ("elite_fraction: 0.5", "elite_fraction: 0.0", r"exploration\.elite_fraction must be"),
        ("generator: reaching", "generator: spline", "use 'reaching', 'wam' or 'push'"),
        ("time_step: 0.002", "time_step: 0.0", r"plant\.time_step must be > 0"),
        ("count: 12", "count: 1", r"demonstrations\.count must be at least 2"),
    ],
    ids=["kd_length", "elite_fraction", "generator", "time_step", "count"],
)
def test_inconsistent_value_is_an_error_naming_the_file(tmp_path, old, new, match):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ScenarioError, match=match) as error:
        load_scenario(path)
    assert str(error.value).startswith(f"{path}: ")


def test_empty_start_posture_needs_a_point_robot():
    scenario = load_scenario("wam")
    scenario.plant.start_posture = []
    with pytest.raises(ScenarioError, match="only for a 3-DOF Cartesian point robot"):
        validate_scenario(scenario, source="wam.yaml")


def test_a_scenario_loads_from_a_path(tmp_path):
    path = write_variant(tmp_path, "name: reaching", "name: my_reaching", name="mine.yml")
    assert load_scenario(path).name == "my_reaching"
    assert load_scenario(str(path)).name == "my_reaching"


def test_scenario_path_resolves_names_and_paths(tmp_path):
    assert scenario_path("reaching") == DIAGRAMS_DIR / "reaching.yaml"
    assert scenario_path("wam") == DIAGRAMS_DIR / "wam.yaml"
    own = tmp_path / "own.yaml"
    own.write_text(REACHING_YAML)
    assert scenario_path(own) == own
    assert scenario_path(str(own)) == own
    with pytest.raises(ScenarioError, match="does not exist"):
        scenario_path(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="does not exist"):
        scenario_path(tmp_path)  # a folder, not a file


def test_unknown_name_lists_the_builtins():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'reach': give one of") as error:
        load_scenario("reach")
    listed = str(error.value).split("give one of ")[1].split(" or a path")[0].split(", ")
    assert {"reaching", "wam"} <= set(listed)
