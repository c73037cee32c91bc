"""Where tpdrake's data files are: the robot models and the built-in scenarios.

The product keeps them in two top-level folders of the source tree,
``models/`` (the ROS-style package ``tpdrake``: URDF, SDFormat,
``package.xml``) and ``diagrams/`` (the scenario YAMLs and their rendered
SVGs). A built wheel carries them inside the package, as
``tpdrake/_models/`` and ``tpdrake/_diagrams/`` (``pyproject.toml`` maps the
folders there). Both are found from the ``tpdrake`` that was imported, with
:func:`importlib.resources.files`: inside it (an installed wheel), else beside
it (a source checkout, imported through an editable install or
``PYTHONPATH``), so a checkout always reads its own files.

This module imports nothing but the standard library.
"""

from importlib.resources import files
from pathlib import Path

INSTALLED_MODELS = "_models"
"""Name of the models folder inside an installed ``tpdrake`` package."""

INSTALLED_DIAGRAMS = "_diagrams"
"""Name of the scenarios folder inside an installed ``tpdrake`` package."""


def _data_dir(installed: str, checkout: str) -> Path:
    """``tpdrake/<installed>`` if present, else ``<checkout>`` beside the package."""
    package = files("tpdrake")
    if not isinstance(package, Path):
        raise RuntimeError(
            f"tpdrake is imported from {package}, not from a folder; Drake reads the models "
            "from files: install tpdrake as files (pip install, not a zip)"
        )
    for folder in (package / installed, package.parent / checkout):
        if folder.is_dir():
            return folder.resolve()
    raise RuntimeError(
        f"tpdrake's data folder is missing: neither {package / installed} (installed wheel) nor "
        f"{package.parent / checkout} (source checkout) exists; reinstall tpdrake"
    )


def models_dir() -> Path:
    """The folder of the robot and object models, registered as package ``tpdrake``."""
    return _data_dir(INSTALLED_MODELS, "models")


def diagrams_dir() -> Path:
    """The folder of the built-in scenario files (``<name>.yaml``)."""
    return _data_dir(INSTALLED_DIAGRAMS, "diagrams")


def builtin_scenarios() -> list[str]:
    """Names of the built-in scenarios (``reaching``, ``wam``, ...), sorted."""
    return sorted(path.stem for path in diagrams_dir().glob("*.yaml"))
