"""Scenario files (tpdrake.config): the built-ins, typed loading, validation, resolution."""

import ast
import dataclasses
import inspect
import json
import math
import subprocess
import sys

import pytest
from pydrake.common.yaml import yaml_load

from tpdrake.config import (
    SCENARIOS_DIR,
    Scenario,
    ScenarioError,
    apply_overrides,
    load_scenario,
    scenario_path,
    schema,
    validate_scenario,
)
from tpdrake.numerics.exploration import STRATEGY_NAMES, StrategyConfig
from tpdrake.numerics.features import INPUT_FEATURES
from tpdrake.numerics.gmm import COVARIANCE_PRIORS
from tpdrake.numerics.selection import SELECTION_CRITERIA
from tpdrake.resources import builtin_scenarios, diagrams_dir

REACHING_YAML = (SCENARIOS_DIR / "reaching.yaml").read_text()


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
    assert scenario.name == "wam" and scenario.demonstrations.generator == "planner"
    assert scenario.demonstrations.count == 10
    assert scenario.n_dof == 4 and not scenario.start_in_task_params
    assert scenario.n_task_params == 3  # the target
    assert scenario.trajectory.n_components == 3  # N_t = 2 K (1 + 4) = 30
    assert scenario.exploration.n_trials == 30
    assert scenario.task_model.n_components == 2  # K*: left and right of the obstacle
    assert len(scenario.plant.obstacles) == 1


@pytest.mark.parametrize(
    "name", ["reaching", "wam", "push", "reaching-paper", "wam-paper", "push-paper"]
)
def test_builtin_scenario_values_are_the_files_values(name):
    # Every number of the typed load equals the untyped YAML (nothing dropped or defaulted).
    raw = yaml_load(filename=str(SCENARIOS_DIR / f"{name}.yaml"))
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
    ("old", "new", "shown"),
    [
        ("count: 12", "count: twelve", "'twelve'"),  # the loader names the value
        ("gravity: true", "gravity: 3", "'gravity'"),  # ... or the key
        ("kp: [", "kp: 7 #[", "not iterable"),
    ],
    ids=["int", "bool", "list"],
)
def test_wrong_type_is_an_error_naming_the_file(tmp_path, old, new, shown):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    message = str(error.value)
    assert message.startswith(f"{path}: ") and shown in message and "\n" not in message


@pytest.mark.parametrize(
    ("old", "new", "unknown"),
    [
        ("name: reaching\n", "name: reaching\nextra: 1\n", "extra"),
        (
            # Inside the numerics' own dataclass embedded in the schema.
            "  discard_contact_trials: true\n",
            "  discard_contact_trials: true\n  strategies:\n    candidates: 5\n    candidatez: 3\n",
            "candidatez",
        ),
    ],
    ids=["top_level", "strategies"],
)
def test_unknown_key_fails_at_any_depth(tmp_path, old, new, unknown):
    path = write_variant(tmp_path, old, new)
    with pytest.raises(ScenarioError, match=rf"\['{unknown}'\] were unknown"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("kd: [100.0, 100.0, 100.0]", "kd: [100.0, 100.0]", "plant.kd has 2 entries but plant.kp"),
        ("elite_fraction: 0.5", "elite_fraction: 0.0", r"exploration\.elite_fraction must be"),
        ("generator: reaching", "generator: spline", "use 'reaching', 'planner', 'push' or 'none'"),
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
    assert scenario_path("reaching") == SCENARIOS_DIR / "reaching.yaml"
    assert scenario_path("wam") == SCENARIOS_DIR / "wam.yaml"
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


# --set: overrides by dotted path, checked like the YAML (tpdrake.config.apply_overrides).


def _differences(first, second, where=""):
    """Dotted paths of the leaves where two asdict() trees differ."""
    if isinstance(first, dict):
        return [p for key in first for p in _differences(first[key], second[key], f"{where}.{key}")]
    if isinstance(first, list) and first and isinstance(first[0], dict):
        return [
            p for i, (a, b) in enumerate(zip(first, second, strict=True))
            for p in _differences(a, b, f"{where}[{i}]")
        ]  # fmt: skip
    return [] if first == second else [where.lstrip(".")]


@pytest.mark.parametrize("name", ["reaching", "wam"])
def test_overriding_every_field_with_its_own_value_gives_the_same_scenario(name):
    scenario = load_scenario(name)
    leaves = []

    def collect(data, where):
        for key, value in data.items():
            if isinstance(value, dict):
                collect(value, f"{where}{key}.")
            elif isinstance(value, list) and value and isinstance(value[0], dict):
                for i, item in enumerate(value):
                    collect(item, f"{where}{key}[{i}].")
            else:
                leaves.append((f"{where}{key}", value))

    collect(dataclasses.asdict(scenario), "")
    assert len(leaves) > 60
    # Written the way a user types them: YAML text (JSON is YAML; strings plain).
    texts = [
        f"{key}={value if isinstance(value, str) and value else json.dumps(value)}"
        for key, value in leaves
    ]
    assert apply_overrides(scenario, texts) == scenario


def test_overrides_change_exactly_the_named_fields():
    scenario = load_scenario("wam")
    changed = apply_overrides(
        scenario,
        [
            "exploration.n_trials=12",
            "task_model.n_components=auto",
            "evaluation.checkpoints=[5, 10]",
            "plant.obstacles[0].size=[0.2, 0.1, 0.5]",
            "plant.kp[1]=9000",
            "simulation.settle=1",  # an int where a float is expected, as in YAML
        ],
    )
    assert changed.exploration.n_trials == 12
    assert changed.task_model.n_components == "auto"
    assert changed.evaluation.checkpoints == [5, 10]
    assert changed.plant.obstacles[0].size == [0.2, 0.1, 0.5]
    assert changed.plant.kp == [scenario.plant.kp[0], 9000.0, *scenario.plant.kp[2:]]
    assert changed.simulation.settle == 1.0 and isinstance(changed.simulation.settle, float)
    assert sorted(_differences(dataclasses.asdict(scenario), dataclasses.asdict(changed))) == [
        "evaluation.checkpoints",
        "exploration.n_trials",
        "plant.kp",
        "plant.obstacles[0].size",
        "simulation.settle",
        "task_model.n_components",
    ]
    assert scenario.exploration.n_trials == 30  # the input is not modified


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("exploration.n_trails=3", r"^--set exploration.n_trails: unknown scenario field"),
        ("explorations.n_trials=3", r"unknown scenario field 'explorations'"),
        ("plant.kp.x=1", r"unknown scenario field 'plant.kp.x'"),
        (
            "plant.obstacles[3].size=[1, 1, 1]",
            r"^--set plant.obstacles\[3\].size: .*no entry \[3\]",
        ),
        ("demonstrations.count=twelve", r"^--set demonstrations.count: 'twelve' does not fit"),
        ("demonstrations.count=12.5", r"^--set demonstrations.count: '12.5' does not fit"),
        ("simulation.settle=[1]", r"^--set simulation.settle: .*does not fit"),
        ("plant.gravity=3", r"^--set plant.gravity: .*does not fit"),
        ("exploration.n_trials", r"give KEY=VALUE"),
        ("exploration.n_trials=", r"give KEY=VALUE"),
        ("plant.kp=[1,", r"^--set plant.kp: .*not a YAML value"),
        ("evaluation.test_region=far", r"evaluation.test_region is 'far'"),
        ("exploration.strategy=random", r"exploration.strategy is 'random'; use one of"),
        ("evaluation.checkpoints=[5, -1]", r"evaluation.checkpoints .*must be >= 0"),
        ("evaluation.extension=-0.1", r"evaluation.extension is -0.1"),
        ("task_model.n_components=many", r"task_model.n_components is 'many'"),
        ("task_model.selection=aic", r"task_model.selection is 'aic'"),
        (
            "task_model.input_features=cubic",
            r"task_model.input_features is 'cubic'; use linear, quadratic or auto",
        ),
        (
            "exploration.demonstration_outcomes=replayed",
            r"exploration.demonstration_outcomes is 'replayed'; use one of recorded, measured",
        ),
    ],
)
def test_bad_overrides_are_one_line_errors_naming_the_key(override, match):
    with pytest.raises(ScenarioError, match=match) as error:
        apply_overrides(load_scenario("reaching"), [override])
    message = str(error.value)
    assert "\n" not in message
    assert override.partition("=")[0].split("[")[0].split(".")[0] in message


@pytest.mark.parametrize("name", ["reaching-paper", "wam-paper", "push-paper"])
def test_paper_scenarios_keep_the_papers_protocol(name):
    # The README's paper columns are the paper's: its test queries, no learning curve.
    # Its method's choices (sampler, recorded outcomes, K*, ...) are tests/test_presets.py's,
    # which also holds each best-settings scenario to these.
    scenario = load_scenario(name)
    assert scenario.evaluation.test_region == "demonstrated"
    assert scenario.evaluation.checkpoints == []


def test_auto_input_features_need_the_regression_criterion_for_auto_components():
    base = ["task_model.input_features=auto", "task_model.n_components=auto"]
    with pytest.raises(ScenarioError, match="compares held-out regression errors") as error:
        apply_overrides(load_scenario("wam"), [*base, "task_model.selection=cv"])
    assert "\n" not in str(error.value)
    scenario = apply_overrides(load_scenario("wam"), [*base, "task_model.selection=cv_regression"])
    assert scenario.task_model.input_features == "auto"


def _listed(message: str, after: str) -> list[str]:
    """The comma-separated names an error message lists after ``after`` ("a, b or c" too)."""
    text = message.split(after, 1)[1].replace(" or ", ", ")
    return [name.strip() for name in text.split(",")]


def test_unknown_strategy_lists_the_registrys_names():
    with pytest.raises(ScenarioError) as error:
        apply_overrides(load_scenario("reaching"), ["exploration.strategy=curious"])
    assert _listed(str(error.value), "use one of ") == list(STRATEGY_NAMES)


def test_unknown_input_features_list_the_registrys_names():
    with pytest.raises(ScenarioError) as error:
        apply_overrides(load_scenario("reaching"), ["task_model.input_features=cubic"])
    assert _listed(str(error.value), "; use ") == list(INPUT_FEATURES)


def test_unknown_covariance_prior_lists_the_ems_choices():
    with pytest.raises(ScenarioError) as error:
        apply_overrides(load_scenario("reaching"), ["trajectory.covariance_prior=ridge"])
    assert _listed(str(error.value), "use one of ") == list(COVARIANCE_PRIORS)


def test_unknown_selection_criterion_lists_the_registrys_names():
    with pytest.raises(ScenarioError) as error:
        apply_overrides(load_scenario("reaching"), ["task_model.selection=aic"])
    assert _listed(str(error.value), "; use ") == list(SELECTION_CRITERIA)


@pytest.mark.parametrize(
    ("key", "names"),
    [
        ("exploration.strategy", STRATEGY_NAMES),
        ("task_model.input_features", INPUT_FEATURES),
        ("task_model.selection", SELECTION_CRITERIA),
    ],
)
def test_every_registered_name_is_accepted(key, names):
    # The validation takes its choices from the numerics' registries, not from a copy.
    section, name = key.split(".")
    for value in names:
        scenario = apply_overrides(load_scenario("reaching"), [f"{key}={value}"])
        assert getattr(getattr(scenario, section), name) == value


def test_set_reaches_the_fields_of_the_embedded_strategy_settings():
    scenario = load_scenario("wam")
    changed = apply_overrides(
        scenario,
        ["exploration.strategies.candidates=500", "exploration.strategies.frontier_step=0.5"],
    )
    strategies = changed.exploration.strategies
    assert type(strategies) is StrategyConfig  # the numerics' dataclass, not a copy
    assert strategies.candidates == 500
    assert strategies.frontier_step == 0.5 and isinstance(strategies.frontier_step, float)
    assert dataclasses.replace(strategies, candidates=10, frontier_step=0.25) == StrategyConfig()
    with pytest.raises(ScenarioError, match=r"exploration.strategies.candidates must be >= 1"):
        apply_overrides(scenario, ["exploration.strategies.candidates=0"])
    with pytest.raises(ScenarioError, match=r"unknown scenario field"):
        apply_overrides(scenario, ["exploration.strategies.candidatez=3"])


@pytest.mark.parametrize(
    ("name", "n_start", "n_goal"), [("reaching", 3, 3), ("wam", 0, 3), ("push", 0, 2)]
)
def test_layout_follows_the_start_posture_and_the_measured_dims(name, n_start, n_goal):
    scenario = load_scenario(name)
    layout = scenario.layout
    assert (layout.n_start, layout.n_goal) == (n_start, n_goal)
    assert n_goal == len(scenario.measurement.dims)
    assert scenario.n_task_params == n_start + n_goal
    assert scenario.start_in_task_params == (not scenario.plant.start_posture)


def test_scenarios_dir_holds_the_builtin_scenarios():
    assert SCENARIOS_DIR == diagrams_dir()
    assert {"reaching", "wam", "push"} <= set(builtin_scenarios())
    for name in builtin_scenarios():
        assert scenario_path(name) == SCENARIOS_DIR / f"{name}.yaml"


def test_every_schema_field_has_a_comment():
    # A comment line right above every field: a reader of a scenario file finds the
    # unit and the meaning of each key in the schema.
    lines = inspect.getsource(schema).splitlines()
    tree = ast.parse("\n".join(lines))
    classes = [node for node in tree.body if isinstance(node, ast.ClassDef)]
    fields = [
        (cls.name, item.target.id, item.lineno)
        for cls in classes
        for item in cls.body
        if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
    ]
    assert len(fields) > 80
    uncommented = [
        f"{c}.{f}" for c, f, line in fields if not lines[line - 2].strip().startswith("#")
    ]
    assert uncommented == []


def test_importing_the_config_loads_neither_pydrake_nor_scipy():
    # The CLI imports the config to build --help: pydrake's YAML reader is loaded
    # only when a scenario is read, and the numerics' registries come without scipy.
    code = "import sys, tpdrake.config; print(sorted({m.split('.')[0] for m in sys.modules}))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    loaded = set(ast.literal_eval(result.stdout))
    assert {"tpdrake", "numpy"} <= loaded
    assert not loaded & {"pydrake", "scipy", "matplotlib"}
