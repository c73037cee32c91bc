"""Scenario writing: a :class:`~tpdrake.config.schema.Scenario` as a commented YAML file.

The inverse of :func:`tpdrake.config.loading.load_scenario` for the files
``tpdrake init`` writes: every field of every section, each under the comment
its dataclass carries in :mod:`tpdrake.config.schema` (read from the class's
source, so a field added or re-documented there is written with its new
comment and default without an edit here), followed by the caller's own note
where the value is the caller's choice (``plant.kp``: the gain rule).
Reading the text back with the typed loader gives the same scenario.
"""

import ast
import dataclasses
import inspect
import json
import math
import re
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from typing import Any

from tpdrake.config.schema import Scenario

INDENT = "  "
"""One level of the YAML's block indentation."""

_PLAIN_STRING = re.compile(r"[A-Za-z_./][A-Za-z0-9_.\-/]*")
"""Strings written without quotes (names, paths without spaces or colons)."""

_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}
"""Plain words a YAML reader takes for something other than a string."""


@cache
def field_comments(cls: Any) -> dict[str, list[str]]:
    """The comment lines above each field of the dataclass ``cls``, by field name.

    Read from the class's own source (the schema's dataclasses, and the
    numerics' settings it embeds), the lines without their ``#``.
    """
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # no source (a class made at run time)
        return {}
    lines = source.splitlines()
    (node,) = ast.parse(source).body
    assert isinstance(node, ast.ClassDef)
    comments: dict[str, list[str]] = {}
    for item in node.body:
        if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
            above: list[str] = []
            row = item.lineno - 2  # the line above, zero-based
            while row >= 0 and lines[row].strip().startswith("#"):
                above.insert(0, lines[row].strip()[1:].strip())
                row -= 1
            comments[item.target.id] = above
    return comments


def format_scalar(value) -> str:
    """One YAML scalar that the typed loader reads back as ``value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"a scenario holds finite numbers only, got {value}")
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if "." not in mantissa:
            mantissa += ".0"  # 1e-06 -> 1.0e-06: a float to every YAML reader
        return f"{mantissa}e{exponent}" if exponent else mantissa
    if isinstance(value, str):
        plain = _PLAIN_STRING.fullmatch(value) and value.lower() not in _YAML_WORDS
        return value if plain else json.dumps(value)  # a JSON string is a YAML string
    raise TypeError(f"no YAML scalar for {type(value).__name__}")


def _flow(values: Iterable) -> str:
    return "[" + ", ".join(format_scalar(v) for v in values) + "]"


def _is_scalar(value) -> bool:
    return isinstance(value, bool | int | float | str)


def _comment(lines: Sequence[str], depth: int) -> list[str]:
    pad = INDENT * depth
    return [f"{pad}# {line}".rstrip() for line in lines]


def _value_lines(name: str, value, depth: int, path: str, notes) -> list[str]:
    """``name: value`` at ``depth``, nested blocks below it."""
    pad = INDENT * depth
    if dataclasses.is_dataclass(value):
        return [f"{pad}{name}:", *_dataclass_lines(value, depth + 1, path, notes)]
    if isinstance(value, Mapping):
        if not value:
            return [f"{pad}{name}: {{}}"]
        body = [f"{pad}{INDENT}{format_scalar(k)}: {format_scalar(v)}" for k, v in value.items()]
        return [f"{pad}{name}:", *body]
    if isinstance(value, list | tuple):
        if all(_is_scalar(item) for item in value):
            return [f"{pad}{name}: {_flow(value)}"]
        lines = [f"{pad}{name}:"]
        for index, item in enumerate(value):
            inner = _dataclass_lines(item, depth + 2, f"{path}[{index}]", notes, comments=False)
            first = inner[0].lstrip()
            lines.append(f"{pad}{INDENT}- {first}")
            lines.extend(inner[1:])
        return lines
    return [f"{pad}{name}: {format_scalar(value)}"]


def _dataclass_lines(node, depth: int, path: str, notes, comments: bool = True) -> list[str]:
    cls: type = type(node)
    documented = field_comments(cls)
    lines: list[str] = []
    for item in dataclasses.fields(node):
        dotted = f"{path}.{item.name}" if path else item.name
        if dotted in notes.omit:
            continue
        if comments:
            lines += _comment(notes.comment(dotted, documented.get(item.name, [])), depth)
        lines += _value_lines(item.name, getattr(node, item.name), depth, dotted, notes)
    return lines


@dataclasses.dataclass(frozen=True)
class Notes:
    """What a writer says beside the schema's comments.

    Attributes
    ----------
    comments : dict of str to list of str
        Comment lines by dotted field path (``plant.kp``), written instead of
        the schema's comment of that field.
    extra : dict of str to list of str
        Comment lines by dotted field path, written after the field's comment.
    omit : frozenset of str
        Dotted paths of fields left out (they take their defaults on reading).
    header : list of str
        Comment lines at the top of the file.
    """

    comments: Mapping[str, Sequence[str]] = dataclasses.field(default_factory=dict)
    extra: Mapping[str, Sequence[str]] = dataclasses.field(default_factory=dict)
    omit: frozenset[str] = frozenset()
    header: Sequence[str] = ()

    def comment(self, path: str, documented: Sequence[str]) -> list[str]:
        """The comment lines of the field at ``path``, whose own comment is ``documented``."""
        return [*self.comments.get(path, documented), *self.extra.get(path, ())]


def scenario_yaml(scenario: Scenario, notes: Notes | None = None) -> str:
    """The YAML text of ``scenario``, every field under its comment.

    Top-level sections are separated by a blank line; a field's comment is
    ``notes.comments[path]`` when given, else the schema's. Reading the text
    with :func:`pydrake.common.yaml.yaml_load_typed` against
    :class:`Scenario` gives back ``scenario`` (fields in ``notes.omit``
    excepted: they read as their defaults).
    """
    notes = Notes() if notes is None else notes
    lines = _comment(notes.header, 0) + ([""] if notes.header else [])
    documented = field_comments(Scenario)
    for item in dataclasses.fields(scenario):
        if item.name in notes.omit:
            continue
        value = getattr(scenario, item.name)
        if lines and lines[-1] and dataclasses.is_dataclass(value):
            lines.append("")
        lines += _comment(notes.comment(item.name, documented.get(item.name, [])), 0)
        lines += _value_lines(item.name, value, 0, item.name, notes)
    return "\n".join(lines) + "\n"
