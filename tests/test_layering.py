"""The package's layers: every import points down or sideways, and no import closes a circle.

The layers, bottom to top, are the folders of ``tpdrake/`` (docs/architecture.md):
the base modules (errors, files, resources), ``numerics/``, ``config/``,
``learner/``, ``drake/``, ``campaign/``, ``cli/``. Every ``import``
statement counts, at module level, inside a function or under
``TYPE_CHECKING``: a function-level import may defer loading, never hide an
upward edge or a circle.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "tpdrake"

LAYERS = ("base", "numerics", "config", "learner", "drake", "campaign", "cli")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "base"  # the package itself
    if parts[1] in LAYERS:
        return parts[1]
    return "base"


def imported_modules(source: str, own: str, is_package: bool, modules: set[str]) -> set[str]:
    """The tpdrake modules that ``source`` (module ``own``) imports, anywhere in its body.

    ``from a import b`` counts ``a.b`` when that is a module, else ``a``.
    """
    package = own if is_package else own.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = parts[: len(parts) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] != "tpdrake":
                continue
            while name and name not in modules:  # the longest prefix that is a module
                name = name.rpartition(".")[0]
            if name and name != own:
                found.add(name)
    return found


def import_graph() -> dict[str, set[str]]:
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(p) for p in paths}
    return {
        module_name(p): imported_modules(
            p.read_text(), module_name(p), p.name == "__init__.py", modules
        )
        for p in paths
    }


def graph_edges_up(graph: dict[str, set[str]]) -> list[str]:
    rank = {name: i for i, name in enumerate(LAYERS)}
    return [
        f"{a} ({layer_of(a)}) imports {b} ({layer_of(b)})"
        for a, targets in graph.items()
        for b in sorted(targets)
        if rank[layer_of(b)] > rank[layer_of(a)]
        # A package's __init__ may name its own modules.
        and not b.startswith(a + ".")
    ]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_every_module_belongs_to_a_layer():
    top = {p.stem for p in PACKAGE.glob("*.py")} | {p.name for p in PACKAGE.iterdir() if p.is_dir()}
    expected_base = {"__init__", "errors", "files", "resources"}
    folders = {*LAYERS[1:], "_models", "_diagrams", "__pycache__"}
    assert top <= expected_base | folders, (
        f"a module outside the layers: {top - expected_base - folders}"
    )


def test_every_module_says_its_role_in_its_first_line():
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        docstring = ast.get_docstring(ast.parse(path.read_text())) or ""
        lines = docstring.splitlines()
        if not lines or not lines[0].strip() or (len(lines) > 1 and lines[1].strip()):
            missing.append(str(path.relative_to(PACKAGE)))
    assert missing == [], "modules whose docstring does not open with a one-line role"


def test_no_import_points_up():
    assert graph_edges_up(import_graph()) == []


def test_no_import_circle():
    assert find_cycle(import_graph()) is None


def test_checker_sees_an_upward_import_and_a_circle():
    graph = {
        "tpdrake.numerics.a": {"tpdrake.campaign.b"},
        "tpdrake.campaign.b": {"tpdrake.numerics.a"},
    }
    assert graph_edges_up(graph) == [
        "tpdrake.numerics.a (numerics) imports tpdrake.campaign.b (campaign)"
    ]
    assert find_cycle(graph) == ["tpdrake.campaign.b", "tpdrake.numerics.a", "tpdrake.campaign.b"]


def test_checker_reads_function_level_and_type_checking_imports():
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from tpdrake.config import scenario\n"
        "def f():\n    import tpdrake.cli\n"
        "from . import gmm\n"
        "from ..files import read_npz\n"
    )
    modules = {
        "tpdrake.config",
        "tpdrake.config.scenario",
        "tpdrake.cli",
        "tpdrake.files",
        "tpdrake.numerics.gmm",
        "tpdrake.numerics.probe",
    }
    found = imported_modules(source, "tpdrake.numerics.probe", False, modules)
    assert found == {
        "tpdrake.config",
        "tpdrake.config.scenario",
        "tpdrake.cli",
        "tpdrake.files",
        "tpdrake.numerics.gmm",
    }


@pytest.mark.parametrize(
    "modules",
    [
        "tpdrake.numerics.gmm, tpdrake.numerics.trajectory, tpdrake.numerics.task_model",
        "tpdrake.numerics.exploration, tpdrake.numerics.regions, tpdrake.numerics.demonstrations",
        "tpdrake.config, tpdrake.learner",
    ],
)
def test_numerics_config_and_learner_load_no_drake(modules):
    code = (
        "import sys\n"
        f"import {modules}\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('pydrake', 'matplotlib'))\n"
        "print(loaded)\n"
        "sys.exit(1 if loaded else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, (
        f"{modules} loaded {result.stdout.strip()} {result.stderr[-500:]}"
    )
