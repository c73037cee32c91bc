"""The models and scenarios travel with the package.

In a checkout (editable install or PYTHONPATH) tpdrake reads the top-level
``models/`` and ``diagrams/``; a built wheel carries them as
``tpdrake/_models`` and ``tpdrake/_diagrams`` and, installed, reads those.
``package://tpdrake/...`` resolves to the model files in both.
"""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from pydrake.multibody.parsing import PackageMap

import tpdrake
from tpdrake.config import load_scenario, scenario_path
from tpdrake.drake.robots import PACKAGE_NAME, add_tpdrake_package
from tpdrake.resources import builtin_scenarios, diagrams_dir, models_dir

REPO = Path(__file__).resolve().parent.parent
MODEL_FILES = sorted(p.name for p in (REPO / "models").iterdir() if p.is_file())
SCENARIOS = sorted(p.stem for p in (REPO / "diagrams").glob("*.yaml"))


def _model_urls(name: str) -> list[str]:
    """Every model URL or path a built-in scenario names (robot, then objects)."""
    plant = load_scenario(name).plant
    return [plant.model, *(item.model for item in plant.objects)]


def test_the_tests_import_this_checkout():
    # The lookups below are checked against this checkout's folders.
    assert Path(tpdrake.__file__).resolve().parent == REPO / "tpdrake"
    assert {"package.xml", "point3.urdf", "wam4.urdf"} <= set(MODEL_FILES)
    assert {"reaching", "wam", "push"} <= set(SCENARIOS)


def test_checkout_lookup_finds_every_scenario_and_model():
    assert models_dir() == REPO / "models"
    assert diagrams_dir() == REPO / "diagrams"
    assert builtin_scenarios() == SCENARIOS
    for name in SCENARIOS:
        assert scenario_path(name) == REPO / "diagrams" / f"{name}.yaml"
        assert load_scenario(name).name == name


def test_package_urls_resolve_to_the_model_files():
    package_map = PackageMap.MakeEmpty()
    add_tpdrake_package(package_map)
    # package.xml names the package the URLs use.
    assert ET.parse(REPO / "models" / "package.xml").getroot().findtext("name") == PACKAGE_NAME
    for name in MODEL_FILES:
        resolved = Path(package_map.ResolveUrl(f"package://{PACKAGE_NAME}/{name}"))
        assert resolved == REPO / "models" / name
    urls = [url for name in SCENARIOS for url in _model_urls(name)]
    assert all(url.startswith(f"package://{PACKAGE_NAME}/") for url in urls)
    for url in urls:
        assert Path(package_map.ResolveUrl(url)).is_file(), url


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of this checkout's sources (the checkout is not written)."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("tpdrake", "models", "diagrams"):
        shutil.copytree(REPO / name, source / name, ignore=ignore)
    # Without build isolation when the backend is here (fast, offline), else pip fetches it.
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("setuptools") else []
    command = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", *isolation]
    subprocess.run(
        [*command, "-w", str(root / "dist"), str(source)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (built,) = (root / "dist").glob("tpdrake-*.whl")
    return built


def test_wheel_carries_the_modules_models_and_scenarios(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "tpdrake").rglob("*.py"))
    assert [m for m in modules if m not in names] == []
    assert [n for n in MODEL_FILES if f"tpdrake/_models/{n}" not in names] == []
    assert [n for n in SCENARIOS if f"tpdrake/_diagrams/{n}.yaml" not in names] == []
    # Nothing of the checkout beside the package: no tests, scripts or results.
    assert {n.split("/")[0] for n in names} == {
        "tpdrake",
        f"tpdrake-{tpdrake.__version__}.dist-info",
    }


def test_installed_wheel_reads_its_own_models_and_scenarios(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    empty = tmp_path / "empty"
    empty.mkdir()
    code = textwrap.dedent(
        f"""
        from pathlib import Path
        from pydrake.multibody.parsing import PackageMap
        from pydrake.multibody.plant import MultibodyPlant
        import tpdrake
        from tpdrake.drake.objects import add_scene_objects
        from tpdrake.resources import builtin_scenarios, models_dir
        from tpdrake.drake.robots import add_robot, add_tpdrake_package
        from tpdrake.config import load_scenario, scenario_path

        package = Path({str(site)!r}) / "tpdrake"
        assert Path(tpdrake.__file__).resolve().parent == package, tpdrake.__file__
        assert models_dir() == package / "_models", models_dir()
        assert builtin_scenarios() == {SCENARIOS!r}, builtin_scenarios()
        package_map = PackageMap.MakeEmpty()
        add_tpdrake_package(package_map)
        url = package_map.ResolveUrl("package://tpdrake/wam4.urdf")
        assert Path(url) == package / "_models" / "wam4.urdf", url
        for name in {SCENARIOS!r}:
            assert scenario_path(name) == package / "_diagrams" / (name + ".yaml")
            scenario = load_scenario(name)
            plant = MultibodyPlant(time_step=0.001)
            add_robot(plant, scenario.plant)
            add_scene_objects(plant, scenario.plant)
            plant.Finalize()
            assert plant.num_positions() > 0
        print("ok")
        """
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=empty, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_dask_check_script_runs_a_local_cluster(tmp_path):
    # .ci/run runs it on the installed wheel; here on this checkout, one worker, tiny, and
    # without the local campaign (test_evaluation compares Dask with one process).
    script = REPO / "scripts" / "check_dask_install.py"
    size = ["--runs", "2", "--trials", "1", "--tests", "1", "--workers", "1", "--no-compare"]
    result = subprocess.run(
        [sys.executable, str(script), *size, "--expect-under", str(REPO), "--out", "check"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"tpdrake from {REPO / 'tpdrake'}" in result.stdout
    assert result.stdout.strip().endswith("OK")
    results = json.loads((tmp_path / "check" / "dask" / "results.json").read_text())
    assert results["runs"] == 2 and len(results["per_run"]) == 2
    # A tpdrake from elsewhere than --expect-under fails, naming both.
    result = subprocess.run(
        [sys.executable, str(script), "--expect-under", str(tmp_path)],
        cwd=tmp_path, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 1
    assert f"imports tpdrake from {REPO / 'tpdrake'}, not {tmp_path}" in result.stderr
