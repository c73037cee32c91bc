"""Scenario loading: names and paths to files, typed YAML reading, ``--set`` overrides.

Files are read with :func:`pydrake.common.yaml.yaml_load_typed` against
:class:`~tpdrake.config.schema.Scenario`, so an unknown key or a wrong type
is an error, and then validated (:mod:`tpdrake.config.validation`). An
override given on the command line goes through the same typed reader, so it
is checked exactly like the same value in a file. pydrake's YAML module is
imported inside the functions that read YAML: importing the configuration
(``tpdrake --help``) loads no pydrake.
"""

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path

from tpdrake.config.schema import RENAMED_FIELDS, Scenario, ScenarioError
from tpdrake.config.validation import renamed_fields_message, validate_scenario
from tpdrake.resources import builtin_scenarios, diagrams_dir

SCENARIOS_DIR = diagrams_dir()
"""Folder of the built-in scenario files (``reaching.yaml``, ``wam.yaml``, ...):
the checkout's ``diagrams/``, or its copy inside an installed wheel."""

_LOADER_ERRORS = (RuntimeError, ValueError, TypeError, AssertionError)
"""What ``yaml_load_typed`` raises for an unknown key, a wrong type or bad YAML."""


def scenario_path(name_or_path: str | Path) -> Path:
    """Resolve a scenario name (``reaching``, ``wam``) or a file path.

    A file of that name wins over a built-in scenario; a folder does not (the
    ``-o push`` folder of an earlier ``tpdrake evaluate push``).

    Raises
    ------
    ScenarioError
        A missing file, a folder, or an unknown name (the message lists the
        built-in scenarios).
    """
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix in (".yaml", ".yml") or candidate.is_file():
        if not candidate.is_file():
            raise ScenarioError(f"scenario file {text!r} does not exist")
        return candidate
    builtin = SCENARIOS_DIR / f"{text}.yaml"
    if not builtin.is_file() and candidate.exists():
        raise ScenarioError(
            f"scenario file {text!r} does not exist (that is a folder); give a .yaml file or "
            "the name of a built-in scenario"
        )
    if not builtin.is_file():
        names = ", ".join(builtin_scenarios())
        raise ScenarioError(
            f"unknown scenario {text!r}: give one of {names} or a path to a .yaml file"
        )
    return builtin


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by name or path.

    Raises
    ------
    ScenarioError
        Unknown name, missing file, unknown key, wrong type or an
        inconsistent value; the message names the file and the problem.
    """
    from pydrake.common.yaml import yaml_load_typed

    path = scenario_path(name_or_path)
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    except _LOADER_ERRORS as error:
        message = renamed_fields_message(_untyped_yaml(path)) or _first_line(error)
        raise ScenarioError(f"{path}: {message}") from None
    _resolve_package_paths(scenario, path.parent)
    validate_scenario(scenario, source=str(path))
    return scenario


def _resolve_package_paths(scenario: Scenario, folder: Path) -> None:
    """Make the relative folders of ``plant.package_paths`` relative to ``folder``.

    A scenario file names its packages' folders relative to itself, so that
    the file and its models move together; the loaded scenario holds absolute
    folders, which mean the same from any working folder and worker process.
    """
    paths = scenario.plant.package_paths
    for name, text in paths.items():
        if text and not Path(text).expanduser().is_absolute():
            paths[name] = str((folder / text).resolve())
        elif text:
            paths[name] = str(Path(text).expanduser())


def apply_overrides(scenario: Scenario, overrides: Sequence[str]) -> Scenario:
    """A copy of ``scenario`` with fields set by ``KEY=VALUE`` strings (CLI ``--set``).

    ``KEY`` is the dotted path of a field (``exploration.strategy``,
    ``evaluation.checkpoints``, ``plant.obstacles[0].size``); ``VALUE`` is
    parsed as YAML (``0.5``, ``auto``, ``[5, 10]``). The whole scenario is
    then read again with the typed loader of the scenario files and
    validated, so an override is checked exactly like the same value in a
    YAML file.

    Raises
    ------
    ScenarioError
        ``KEY=VALUE`` malformed, an unknown key, a value of the wrong type, or
        an inconsistent result; the message names the key.
    """
    from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

    data = dataclasses.asdict(scenario)
    for text in overrides:
        key, equals, value_text = text.partition("=")
        key = key.strip()
        if not equals or not key or not value_text.strip():
            raise ScenarioError(f"--set {text!r}: give KEY=VALUE, e.g. exploration.n_trials=50")
        try:
            value = yaml_load(data=value_text)
        except Exception as error:  # the YAML parser's own error types
            raise ScenarioError(f"--set {key}: {value_text!r} is not a YAML value") from error
        container, name = _override_target(data, key)
        container[name] = value  # type: ignore[index]
        try:
            yaml_load_typed(schema=Scenario, data=yaml_dump(data))
        except _LOADER_ERRORS as error:
            raise ScenarioError(
                f"--set {key}: {value_text!r} does not fit ({_first_line(error)})"
            ) from None
    result = yaml_load_typed(schema=Scenario, data=yaml_dump(data))
    validate_scenario(result, source="--set " + " ".join(overrides))
    return result


def _untyped_yaml(path: Path) -> object:
    """The file as plain YAML data (None when it does not parse), to name renamed fields."""
    from pydrake.common.yaml import yaml_load

    try:
        return yaml_load(filename=str(path))
    except Exception:  # the YAML parser's own error types: the typed loader reports them
        return None


def _first_line(error: Exception) -> str:
    """The first line of an error's message (the loader's are several lines long)."""
    text = str(error).strip()
    return text.splitlines()[0] if text else repr(error)


def _override_target(data: dict, key: str) -> tuple[dict | list, str | int]:
    """The container and the name (or index) in ``data`` that the dotted ``key`` names."""
    node: dict | list = data
    parts = key.split(".")
    target: tuple[dict | list, str | int] | None = None
    for depth, part in enumerate(parts):
        match = re.fullmatch(r"([A-Za-z_]\w*)((?:\[\d+\])*)", part)
        if match is None or not isinstance(node, dict) or match[1] not in node:
            where = ".".join([*parts[:depth], match[1] if match else part])
            renamed = RENAMED_FIELDS.get(where)
            if renamed is not None:
                raise ScenarioError(f"--set {key}: {where} is now {renamed}; rename it")
            raise ScenarioError(f"--set {key}: unknown scenario field {where!r}")
        container: dict | list = node
        name: str | int = match[1]
        for index_text in re.findall(r"\[(\d+)\]", match[2]):
            value = container[name]  # type: ignore[index]
            index = int(index_text)
            if not isinstance(value, list) or index >= len(value):
                raise ScenarioError(f"--set {key}: {match[1]} has no entry [{index}]")
            container, name = value, index
        target = (container, name)
        node = container[name]  # type: ignore[index]
    assert target is not None
    return target
