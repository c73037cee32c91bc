"""Errors that tell the truth: every class of bad input is exit 2 with one line naming the file
or field and writing nothing; anything else is a bug, exit 1 with its traceback."""

import importlib
import os
import pkgutil
import sys
import zipfile

import numpy as np
import pytest

import tpdrake
import tpdrake.cli as cli
import tpdrake.cli.arguments as cli_arguments
import tpdrake.cli.parser as cli_parser
from tpdrake.config import SCENARIOS_DIR
from tpdrake.errors import UserError
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.task_model import TaskModel

REACHING_PARAMS = ["0.0", "0.0", "0.05", "0.4", "0.0", "0.1"]


def run_cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_user_error(capsys, argv, fragment, *never_written):
    """Exit 2, exactly one stderr line ``tpdrake VERB: error: ...`` holding ``fragment``, no
    traceback, and none of ``never_written`` exists afterwards."""
    code, out, err = run_cli(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"tpdrake {argv[0]}: error: "), lines[0]
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in err and out == ""
    for path in never_written:
        assert not path.exists(), path
    return lines[0]


def _all_subclasses(base: type) -> set[type]:
    found = set()
    for child in base.__subclasses__():
        found |= {child} | _all_subclasses(child)
    return found


def _import_every_tpdrake_module() -> list[str]:
    """Import every module of the package, so every exception class is defined; their names."""
    names = [
        info.name
        for info in pkgutil.walk_packages(tpdrake.__path__, "tpdrake.")
        if not info.name.endswith(".__main__")  # running it is the command itself
    ]
    for name in names:
        importlib.import_module(name)
    return names


def test_every_user_error_type_derives_from_the_one_base():
    """Every exception class of tpdrake whose name says it is an error of the input is a
    UserError (and a ValueError, so an older ``except ValueError`` still catches it)."""
    modules = _import_every_tpdrake_module()
    assert "tpdrake.drake.planning" in modules and "tpdrake.cli" in modules
    defined = {
        value
        for name in modules
        for value in vars(sys.modules[name]).values()
        if isinstance(value, type)
        and issubclass(value, Exception)
        and value.__module__.startswith("tpdrake.")
    }
    user_errors = _all_subclasses(UserError)
    assert user_errors <= defined | {UserError}
    # The project's own error types: every one is a user error, none is forgotten.
    own = {error for error in defined if error.__name__.endswith("Error")}
    assert own - user_errors - {UserError} == set(), "an error type that forgot its base"
    for error_type in user_errors:
        assert issubclass(error_type, ValueError), error_type
    # The ones the commands raise by name are among them.
    names = {error.__name__ for error in user_errors}
    assert {"ScenarioError", "DemonstrationError", "PlanningError", "FitError"} <= names
    assert {"ModelFileError", "ExplorationError", "UsageError", "LimitError"} <= names
    assert not issubclass(ValueError, UserError)


# Bugs: exit 1 and the traceback, never dressed as bad input.


@pytest.mark.parametrize(
    "error", [IndexError("index 7 is out of bounds"), ValueError("operands could not broadcast")]
)
def test_an_internal_error_is_exit_1_with_its_traceback(capsys, monkeypatch, tmp_path, error):
    def broken(args):
        raise error

    monkeypatch.setattr(cli_parser, "cmd_diagram", broken)
    code, _, err = run_cli(capsys, "diagram", "reaching", "-o", tmp_path / "d.svg")
    assert code == 1
    assert err.startswith("Traceback (most recent call last):")
    assert "in broken" in err  # the traceback reaches the failing frame
    last = err.strip().splitlines()[-1]
    assert last.startswith("tpdrake diagram: internal error (a bug in tpdrake, not in your input)")
    assert f"{type(error).__name__}: {error}" in last
    assert "tpdrake diagram: error:" not in err


def test_keyboard_interrupt_is_130(capsys, monkeypatch, tmp_path):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_parser, "cmd_diagram", interrupted)
    code, _, err = run_cli(capsys, "diagram", "reaching", "-o", tmp_path / "d.svg")
    assert code == 130 and err.strip() == "tpdrake: interrupted"


# Scenario files and every value in them.


def _scenario_file(tmp_path, name, old, new):
    text = (SCENARIOS_DIR / f"{name}.yaml").read_text()
    assert old in text
    path = tmp_path / f"bad_{name}.yaml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("name", "old", "new", "fragment"),
    [
        ("reaching", "time_step: 0.002", "time_step: .nan", "plant.time_step is not a finite"),
        ("reaching", "seed: 0", "seed: -3", "seed is -3"),
        ("reaching", "time_step: 0.002", "time_step: 0.003", "give one that divides 0.01 s"),
        ("reaching", "kp: [2500.0, 2500.0, 2500.0]", "kp: [2500.0, 0.0, 2500.0]", "plant.kp"),
        (
            "wam",
            "acceleration_limits: [10.0, 10.0, 10.0, 10.0]",
            "acceleration_limits: [10.0, 10.0, 10.0]",
            "plant.acceleration_limits needs 4 entries",
        ),
        ("reaching", "start_posture: []", "start_posture: [0.0, 0.0, 0.0]", "reaching makes"),
        ("wam", "target_x: [0.5, 0.7]", "target_x: [0.7, 0.5]", "demonstrations.planner.target_x"),
        ("wam", "control_points: 10", "control_points: 2", "planner.solver.control_points is 2"),
        ("wam", "generator: planner", "generator: wam", "'wam' is now called 'planner'"),
        ("wam", "  planner:\n", "  wam:\n", "demonstrations.wam is now demonstrations.planner"),
        (
            "wam",
            "generator: planner",
            "generator: none",
            "generator is none, so the scenario generates no demonstrations: give yours",
        ),
        ("wam", "query_components: 2", "query_components: 20", "more than the 10 demonstrations"),
        ("reaching", "n_components: 4", "n_components: 400", "trajectory.n_components is 400"),
        ("reaching", "max_iter: 200\n  tol", "max_iter: -1\n  tol", "needs max_iter >= 0"),
    ],
)
def test_bad_scenario_values_are_named(capsys, tmp_path, name, old, new, fragment):
    path = _scenario_file(tmp_path, name, old, new)
    output = tmp_path / "d.npz"
    line = assert_user_error(capsys, ["demos", path, "-o", output], fragment, output)
    assert str(path) in line  # the message names the file


# The robot and object models a scenario names (checked on the Drake side).


@pytest.mark.parametrize(
    ("scenario", "override", "fragment"),
    [
        ("reaching", "plant.model=/no/such/robot.urdf", "plant.model '/no/such/robot.urdf' is not"),
        ("reaching", "plant.model=package://tpdrake/nosuch.urdf", "cannot be read"),
        ("reaching", "plant.model={bad_urdf}", "cannot be read"),
        ("reaching", "plant.tip_frame=nosuch", "plant.tip_frame 'nosuch' is no frame"),
        ("reaching", "plant.model=package://tpdrake/wam4.urdf", "plant.kp has 3 gains but"),
        ("wam", "plant.start_posture=[0.0, -2.5, 0.0, 1.5]", "outside joint 'wam_joint_2'"),
        ("reaching", "plant.objects=[{model: nosuch.sdf}]", "plant.objects[0].model 'nosuch.sdf'"),
        ("push", "measurement.body=nosuch", "measurement.body 'nosuch' is no body"),
    ],
)
def test_bad_models_are_named(capsys, tmp_path, scenario, override, fragment):
    bad_urdf = tmp_path / "broken.urdf"
    bad_urdf.write_text("<robot name='x'><link name='a'></robot>")
    output = tmp_path / "m.npz"
    argv = ["learn", scenario, "--set", override.replace("{bad_urdf}", str(bad_urdf)), "-o", output]
    assert_user_error(capsys, argv, fragment, output)


def test_a_folder_named_like_a_scenario_does_not_hide_it(capsys, tmp_path, monkeypatch):
    """After `tpdrake evaluate push -o push` the folder `push` is no scenario file."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "reaching").mkdir()
    code, _, err = run_cli(capsys, "diagram", "reaching", "-o", tmp_path / "d.svg")
    assert code == 0, err


# Demonstration files.


def _wam_posture_path(n_demos=3, n_samples=50):
    """Joint paths within the WAM's limits (radians)."""
    s = np.linspace(0.0, 1.0, n_samples)[None, :, None]
    start = np.array([0.0, -0.2, 0.0, 1.5])
    goals = np.array([[0.5, 0.8, 0.1, 1.7], [-0.5, 0.9, -0.1, 1.6], [0.3, 0.7, 0.0, 1.8]])
    positions = start + (goals[:n_demos, None, :] - start) * s
    t = 0.01 * np.arange(n_samples)
    targets = np.random.default_rng(0).uniform(0.3, 0.6, size=(n_demos, 3))
    return t, positions, targets


def test_wam_demonstrations_in_degrees_are_refused_naming_the_joint(capsys, tmp_path):
    t, positions, targets = _wam_posture_path()
    path = tmp_path / "degrees.npz"
    np.savez(path, t=t, positions=np.rad2deg(positions), task_params=targets)
    output = tmp_path / "m.npz"
    line = assert_user_error(
        capsys, ["learn", "wam", "--demos", path, "-o", output], "look like degrees", output
    )
    assert str(path) in line and "'wam_joint_" in line and "radians" in line


def test_demonstrations_just_beyond_a_limit_name_the_joint_its_limits_and_value(capsys, tmp_path):
    t, positions, targets = _wam_posture_path()
    positions[1, 30, 3] = 3.2  # the elbow's upper limit is 3.1 rad
    path = tmp_path / "beyond.npz"
    np.savez(path, t=t, positions=positions, task_params=targets)
    output = tmp_path / "m.npz"
    line = assert_user_error(
        capsys, ["learn", "wam", "--demos", path, "-o", output], "'wam_joint_4'", output
    )
    assert "positions[1, 30, 3] = 3.2 rad" in line and "[-0.9, 3.1] rad" in line
    assert "degrees" not in line


def test_check_within_limits_in_numpy():
    t, positions, targets = _wam_posture_path()
    demos = Demonstrations(t=t, positions=positions, task_params=targets)
    lower, upper = np.array([-2.6, -2.0, -2.8, -0.9]), np.array([2.6, 2.0, 2.8, 3.1])
    names, revolute = ["a", "b", "c", "d"], np.ones(4, dtype=bool)
    demos.check_within_limits(lower, upper, names, revolute)  # within: no error
    with pytest.raises(
        DemonstrationError, match=r"0\.9 rad lies outside joint 'b''s limits \[-2, 0\.5\] rad"
    ):
        demos.check_within_limits(lower, np.array([2.6, 0.5, 2.8, 3.1]), names, revolute)
    with pytest.raises(DemonstrationError, match=r"0\.9 m lies outside joint 'b'") as info:
        demos.check_within_limits(lower, np.array([2.6, 0.5, 2.8, 3.1]), names, ~revolute)
    assert "degrees" not in str(info.value)  # metres never look like degrees


@pytest.mark.parametrize("what", ["truncated", "text", "strings", "empty"])
def test_damaged_demonstration_files(capsys, tmp_path, what):
    t, positions, targets = _wam_posture_path()
    path = tmp_path / "d.npz"
    np.savez(path, t=t, positions=positions, task_params=targets)
    if what == "truncated":
        path.write_bytes(path.read_bytes()[:-200])
    elif what == "text":
        path.write_text("t,q1,q2\n0,1,2\n")
    elif what == "strings":
        np.savez(path, t=t, positions=positions.astype(str), task_params=targets)
    else:
        path.write_bytes(b"")
    fragment = "holds values of type" if what == "strings" else "not a readable .npz"
    output = tmp_path / "m.npz"
    line = assert_user_error(capsys, ["learn", "wam", "--demos", path, "-o", output], fragment)
    assert str(path) in line and not output.exists()


# Model files.


def _reaching_model_file(path):
    """A valid reaching MODEL.npz written without learning (K = 4, D = 4: N_t = 32, Np = 6)."""
    n_features = 38
    mixture = GaussianMixture(np.ones(1), np.zeros((1, n_features)), np.eye(n_features)[None])
    TaskModel("reaching", mixture, 32, np.full(4, 0.25), 1e-4).save(path)
    return path


def _rewrite(path, **changes):
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    arrays.update(changes)
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    ("damage", "fragment"),
    [
        ("missing", "no such model file"),
        ("truncated", "not a readable .npz"),
        ("corrupt", "not a readable .npz"),
        ("version array", "format_version is not one integer"),
        ("negative dt", "motion_dt is not one positive number"),
        ("NaN prior", "trajectory_priors are not finite"),
        ("object scenario", "not a readable .npz"),
        ("other scenario", "learnt in scenario 'wam', not 'reaching'"),
    ],
)
def test_bad_model_files(capsys, tmp_path, damage, fragment):
    path = _reaching_model_file(tmp_path / "model.npz")
    if damage == "missing":
        path.unlink()
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "corrupt":
        data = bytearray(path.read_bytes())
        data[5000:5100] = b"\xff" * 100  # inside the covariances' data
        path.write_bytes(bytes(data))
        with pytest.raises(zipfile.BadZipFile, match="CRC"):  # what read_npz turns into a message
            np.load(path)["covariances"]
    elif damage == "version array":
        _rewrite(path, format_version=np.array([1, 1]))
    elif damage == "negative dt":
        _rewrite(path, motion_dt=np.array(-0.01))
    elif damage == "NaN prior":
        _rewrite(path, trajectory_priors=np.array([0.25, np.nan, 0.25, 0.25]))
    elif damage == "object scenario":
        _rewrite(path, scenario=np.array([{"name": "reaching"}], dtype=object))
    else:
        _rewrite(path, scenario=np.array("wam"))
    trajectory = tmp_path / "traj.npz"
    argv = ["reproduce", "reaching", "--model", path, "--params", *REACHING_PARAMS,
            "--save-trajectory", trajectory]  # fmt: skip
    line = assert_user_error(capsys, argv, fragment, trajectory)
    assert str(path) in line


# --params and the other options.


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--params", "nan", "0", "0", "0.4", "0", "0.1"], "--params must be finite"),
        (["--params", "1", "2"], "--params needs 6 values"),
        (["--params", *REACHING_PARAMS, "--time-scale", "0.5"], "--time-scale must be"),
        (["--params", *REACHING_PARAMS, "--time-scale", "inf"], "--time-scale must be"),
        (["--params", *REACHING_PARAMS, "--ignore-limits"], "apply to --save-trajectory"),
    ],
)
def test_bad_reproduce_options(capsys, tmp_path, extra, fragment):
    model = _reaching_model_file(tmp_path / "model.npz")
    assert_user_error(capsys, ["reproduce", "reaching", "--model", model, *extra], fragment)


@pytest.mark.parametrize("verb", ["demos", "learn", "evaluate"])
def test_negative_seed(capsys, tmp_path, verb):
    output = tmp_path / "out"
    assert_user_error(capsys, [verb, "reaching", "--seed", "-1", "-o", output], "--seed", output)


# Output paths: checked before any work.


def test_output_file_that_is_a_folder(capsys, tmp_path):
    folder = tmp_path / "existing"
    folder.mkdir()
    assert_user_error(capsys, ["demos", "reaching", "-o", folder], "is a folder; give a file")
    assert list(folder.iterdir()) == []


@pytest.mark.parametrize("verb", ["evaluate", "compare"])
def test_output_folder_that_is_a_file(capsys, tmp_path, verb):
    existing = tmp_path / "results.txt"
    existing.write_text("keep me")
    argv = [verb, "reaching", "-o", existing]
    if verb == "compare":
        argv[2:2] = ["--strategies", "demonstrated"]
    assert_user_error(capsys, argv, "exists and is not a folder")
    assert existing.read_text() == "keep me"


def test_output_below_a_file(capsys, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert_user_error(
        capsys, ["learn", "reaching", "-o", blocker / "sub" / "m.npz"], "is a file, not a folder"
    )
    assert blocker.read_text() == "x"


def test_unwritable_output_folder(capsys, tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(
        cli_arguments.os,
        "access",
        lambda path, mode: False if path == locked else real_access(path, mode),
    )
    output = locked / "new" / "d.npz"
    assert_user_error(
        capsys, ["demos", "reaching", "-o", output], f"no permission to write in {locked}"
    )
    assert not (locked / "new").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in any folder")
def test_read_only_output_folder(capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert_user_error(capsys, ["demos", "reaching", "-o", locked / "d.npz"], "no permission")
    finally:
        locked.chmod(0o700)


def test_an_output_never_overwrites_an_input(capsys, tmp_path):
    t, positions, targets = _wam_posture_path()
    demos = tmp_path / "mine.npz"
    np.savez(demos, t=t, positions=positions, task_params=targets)
    before = demos.read_bytes()
    assert_user_error(
        capsys, ["learn", "wam", "--demos", demos, "-o", demos], "is also the --demos file"
    )
    assert demos.read_bytes() == before
    model = _reaching_model_file(tmp_path / "model.npz")
    same = tmp_path / "out.npz"
    argv = ["reproduce", "reaching", "--model", model, "--params", *REACHING_PARAMS,
            "--record", same, "--save-trajectory", same]  # fmt: skip
    assert_user_error(capsys, argv, "are the same file", same)
