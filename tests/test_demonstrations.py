"""Demonstrations (tpdrake.numerics.demonstrations): checks, files and the reaching generator."""

from types import SimpleNamespace

import numpy as np
import pytest

from tpdrake.numerics.demonstrations import (
    DemonstrationError,
    Demonstrations,
    generate_reaching,
    minimum_jerk,
    reaching_paths,
)


def valid_arrays(n_demos=3, n_samples=6, n_dof=2, n_params=4):
    rng = np.random.default_rng(0)
    return {
        "t": 0.1 * np.arange(n_samples),
        "positions": rng.normal(size=(n_demos, n_samples, n_dof)),
        "task_params": rng.normal(size=(n_demos, n_params)),
    }


def with_changes(**changes):
    arrays = valid_arrays()
    arrays.update(changes)
    return arrays


def nan_at(name, index):
    array = valid_arrays()[name].copy()
    array[index] = np.nan
    return array


# --- validation --------------------------------------------------------------------------


def test_valid_demonstrations_are_copied_and_read_only():
    arrays = valid_arrays()
    demos = Demonstrations(**arrays)
    assert (demos.n_demos, demos.n_samples, demos.n_dof, demos.n_task_params) == (3, 6, 2, 4)
    assert demos.dt == pytest.approx(0.1)
    arrays["positions"][0, 0, 0] = 99.0  # the caller's array is not aliased
    assert demos.positions[0, 0, 0] != 99.0
    with pytest.raises(ValueError, match="read-only"):
        demos.positions[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        (with_changes(t=np.zeros((2, 3))), "t must be a 1-D array of at least 3"),
        (
            with_changes(t=np.arange(2.0), positions=np.zeros((3, 2, 2))),
            "t must be a 1-D array of at least 3",
        ),
        (with_changes(positions=np.zeros((6, 2))), r"positions must have shape \(P, M, n_dof\)"),
        (with_changes(t=0.1 * np.arange(5)), "6 samples per demonstration but t has 5"),
        (with_changes(positions=np.zeros((3, 6, 0))), "at least one degree of freedom"),
        (with_changes(task_params=np.zeros((2, 4))), r"task_params must have shape \(P=3, Np\)"),
        (with_changes(task_params=np.zeros(3)), r"task_params must have shape \(P=3, Np\)"),
        (with_changes(task_params=np.zeros((3, 0))), "at least one column"),
        (with_changes(positions=nan_at("positions", (1, 2, 0))), "positions contains NaN or inf"),
        (with_changes(task_params=np.full((3, 4), np.inf)), "task_params contains NaN or inf"),
        (with_changes(t=nan_at("t", 4)), "t contains NaN or inf"),
        (
            with_changes(positions=np.zeros((1, 6, 2)), task_params=np.zeros((1, 4))),
            "need at least 2 demonstrations, got 1",
        ),
        (with_changes(t=np.array([0.0, 0.1, 0.2, 0.35, 0.4, 0.5])), "uniformly spaced"),
        (with_changes(t=-0.1 * np.arange(6)), "uniformly spaced and increasing"),
        (
            with_changes(positions=np.ones((3, 6, 2)), task_params=np.ones((3, 4))),
            "all demonstrations are identical",
        ),
    ],
    ids=[
        "t_2d",
        "t_too_short",
        "positions_2d",
        "sample_count_mismatch",
        "no_dof",
        "task_params_rows",
        "task_params_1d",
        "task_params_no_columns",
        "nan_positions",
        "inf_task_params",
        "nan_t",
        "one_demo",
        "non_uniform_t",
        "decreasing_t",
        "identical_demos",
    ],
)
def test_invalid_demonstrations_raise(arrays, match):
    with pytest.raises(DemonstrationError, match=match):
        Demonstrations(**arrays)


def test_uniform_t_may_start_anywhere_and_carry_round_off():
    t = 3.0 + 0.01 * np.arange(6)  # steps differ by ~1e-15 after the addition
    demos = Demonstrations(**with_changes(t=t))
    assert demos.dt == pytest.approx(0.01)


# --- files ----------------------------------------------------------------------------------


def test_npz_round_trip(tmp_path):
    demos = Demonstrations(**valid_arrays())
    path = tmp_path / "demos.npz"
    demos.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["demos.npz"]  # no temporary left over
    loaded = Demonstrations.load(path)
    for name in ("t", "positions", "task_params"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(demos, name))
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == ["positions", "t", "task_params"]


def test_load_rejects_bad_files(tmp_path):
    partial = tmp_path / "partial.npz"
    arrays = valid_arrays()
    np.savez(partial, t=arrays["t"], positions=arrays["positions"])
    with pytest.raises(DemonstrationError, match=r"missing array\(s\) task_params") as error:
        Demonstrations.load(partial)
    assert str(partial) in str(error.value)

    text = tmp_path / "notes.npz"
    text.write_text("t, x, y, z\n")
    with pytest.raises(DemonstrationError, match=r"not a readable \.npz file"):
        Demonstrations.load(text)

    single = tmp_path / "positions.npy"
    np.save(single, arrays["positions"])
    with pytest.raises(DemonstrationError, match=r"single \.npy array, not an \.npz archive"):
        Demonstrations.load(single)

    with pytest.raises(DemonstrationError, match="no such demonstrations file"):
        Demonstrations.load(tmp_path / "missing.npz")

    invalid = tmp_path / "one.npz"
    np.savez(invalid, t=arrays["t"], positions=arrays["positions"][:1], task_params=[[0.0]])
    with pytest.raises(DemonstrationError, match="need at least 2 demonstrations") as error:
        Demonstrations.load(invalid)
    assert str(error.value).startswith(str(invalid))


def test_check_fits():
    demos = Demonstrations(**valid_arrays(n_dof=3, n_params=6))
    demos.check_fits(3, 6)
    with pytest.raises(
        DemonstrationError, match=r"mine\.npz: positions have 3 degrees of freedom .* has 4"
    ):
        demos.check_fits(4, 6, source="mine.npz")
    with pytest.raises(DemonstrationError, match=r"task_params have 6 columns but .* expects 3"):
        demos.check_fits(3, 3)


# --- the reaching generator ------------------------------------------------------------------

RANGES = {
    "start_low": [-0.1, -0.1, 0.0],
    "start_high": [0.1, 0.1, 0.1],
    "end_low": [0.3, -0.2, 0.0],
    "end_high": [0.5, 0.2, 0.2],
}


def generate(seed, count=12, n_samples=200, dt=0.01, lift_gain=1.0):
    ranges = SimpleNamespace(**RANGES, lift_gain=lift_gain)  # any object with these fields
    t = dt * np.arange(n_samples)
    return generate_reaching(t, count, ranges, np.random.default_rng(seed))


def test_reaching_paths_start_and_end_at_the_task_parameters():
    demos = generate(0)
    starts, ends = demos.task_params[:, :3], demos.task_params[:, 3:]
    assert demos.positions.shape == (12, 200, 3) and demos.dt == pytest.approx(0.01)
    np.testing.assert_allclose(demos.positions[:, 0], starts, rtol=0, atol=1e-15)
    np.testing.assert_allclose(demos.positions[:, -1], ends, rtol=0, atol=1e-15)
    assert np.all((starts >= RANGES["start_low"]) & (starts <= RANGES["start_high"]))
    assert np.all((ends >= RANGES["end_low"]) & (ends <= RANGES["end_high"]))


def test_reaching_paths_are_at_rest_at_both_ends():
    # Over a first (last) step of h the displacement of a path with zero end velocity
    # is O(h^2): the lift contributes 16 gain |d|^2 (h/T)^2, the quintic 10 |d| (h/T)^3.
    demos = generate(1)
    reach = np.linalg.norm(demos.task_params[:, 3:] - demos.task_params[:, :3], axis=1)
    s1 = 1.0 / (demos.n_samples - 1)
    bound = 16.0 * reach**2 * s1**2 + 10.0 * reach * s1**3 + 1e-15
    first = np.linalg.norm(demos.positions[:, 1] - demos.positions[:, 0], axis=1)
    last = np.linalg.norm(demos.positions[:, -1] - demos.positions[:, -2], axis=1)
    assert np.all(first <= bound) and np.all(last <= bound)
    # The same with a tiny step: velocity (p(h) - p(0)) / h -> 0.
    h = 1e-7
    t = np.array([0.0, h, 1.0 - h, 1.0])
    paths = reaching_paths(t, demos.task_params[:, :3], demos.task_params[:, 3:], 1.0)
    assert np.abs((paths[:, 1] - paths[:, 0]) / h).max() < 1e-5
    assert np.abs((paths[:, 3] - paths[:, 2]) / h).max() < 1e-5


def test_minimum_jerk_profile_without_lift():
    # Without lift the path is a straight minimum-jerk reach: peak speed 1.875 |d| / T
    # at mid-motion, and the path is affine in the task parameters.
    t = np.linspace(0.0, 2.0, 2001)
    starts = np.array([[0.0, 0.0, 0.0], [0.1, -0.1, 0.05]])
    ends = np.array([[0.4, 0.0, 0.0], [0.3, 0.2, 0.15]])
    paths = reaching_paths(t, starts, ends, lift_gain=0.0)
    speed = np.linalg.norm(np.gradient(paths, t, axis=1), axis=2)
    reach = np.linalg.norm(ends - starts, axis=1)
    np.testing.assert_allclose(speed.max(axis=1), 1.875 * reach / 2.0, rtol=1e-5)
    np.testing.assert_array_equal(speed.argmax(axis=1), [1000, 1000])
    middle = reaching_paths(t, starts.mean(0, keepdims=True), ends.mean(0, keepdims=True), 0.0)
    np.testing.assert_allclose(middle[0], paths.mean(axis=0), atol=1e-15)
    assert minimum_jerk(np.array([0.0, 0.5, 1.0])) == pytest.approx([0.0, 0.5, 1.0])


def test_lift_grows_with_the_square_of_the_reach():
    t = np.linspace(0.0, 2.0, 201)  # sample 100 is mid-motion
    start = np.array([[0.0, 0.0, 0.0]])
    direction = np.array([[0.6, 0.0, 0.8]])  # unit vector
    lifts = []
    for distance in (0.1, 0.2, 0.4):
        end = start + distance * direction
        lifted = reaching_paths(t, start, end, lift_gain=1.5)[0]
        straight = reaching_paths(t, start, end, lift_gain=0.0)[0]
        offset = lifted - straight
        np.testing.assert_array_equal(offset[:, :2], 0.0)  # only z is lifted
        assert np.all(offset[:, 2] >= 0) and offset[:, 2].argmax() == 100
        lifts.append(offset[100, 2])
    # Peak lift = gain |d|^2 at mid-motion: quadratic, so not affine in the task parameters.
    np.testing.assert_allclose(lifts, 1.5 * np.array([0.1, 0.2, 0.4]) ** 2, rtol=1e-12)
    assert lifts[1] / lifts[0] == pytest.approx(4.0) and lifts[2] / lifts[1] == pytest.approx(4.0)


def test_generate_reaching_is_deterministic_in_the_seed():
    first, second, other = generate(3), generate(3), generate(4)
    np.testing.assert_array_equal(first.positions, second.positions)
    np.testing.assert_array_equal(first.task_params, second.task_params)
    assert not np.allclose(first.task_params, other.task_params)


def test_generate_reaching_follows_its_arguments():
    demos = generate(5, count=4, n_samples=51, dt=0.02, lift_gain=0.0)
    assert demos.n_demos == 4 and demos.n_samples == 51 and demos.dt == pytest.approx(0.02)
    np.testing.assert_allclose(demos.t, 0.02 * np.arange(51), rtol=0, atol=0)
    # Without lift, the paths are the straight minimum-jerk reaches between the points.
    expected = reaching_paths(demos.t, demos.task_params[:, :3], demos.task_params[:, 3:], 0.0)
    np.testing.assert_array_equal(demos.positions, expected)
