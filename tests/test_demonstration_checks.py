"""The user's demonstrations against the scenario (tpdrake.drake.demonstration_checks), and
which demonstrations a recording draws, against closed forms."""

import dataclasses
import math

import numpy as np
import pytest

from tpdrake.cli import main
from tpdrake.config import SCENARIOS_DIR, load_scenario
from tpdrake.drake import recording
from tpdrake.drake.demonstration_checks import (
    check_demonstrations,
    end_at_rest_warning,
    settling_offsets,
    start_tolerances,
)
from tpdrake.drake.robots import joint_limits
from tpdrake.drake.simulation import TipKinematics
from tpdrake.drake.teachers import make_demonstrations
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations, minimum_jerk

KP = 100.0
KV = math.sqrt(2.0 * KP)  # the built-in scenarios' spring-damper (damping 0: sqrt(2 Kp))


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def reaching():
    return load_scenario("reaching")


@pytest.fixture(scope="module")
def wam():
    return load_scenario("wam")


def reaching_ramps(velocities, accelerations=None, n_samples=101, dt=0.01) -> Demonstrations:
    """Point-robot demonstrations x(t) = s + v t + a t^2 / 2 from s = (0, 0.05 i, 0.05)."""
    t = dt * np.arange(n_samples)
    velocities = np.asarray(velocities, dtype=float)
    accelerations = np.zeros_like(velocities) if accelerations is None else accelerations
    starts = np.array([[0.0, 0.05 * i, 0.05] for i in range(len(velocities))])
    positions = (
        starts[:, None, :]
        + velocities[:, None, :] * t[None, :, None]
        + 0.5 * np.asarray(accelerations)[:, None, :] * t[None, :, None] ** 2
    )
    return Demonstrations(t, positions, np.hstack([starts, positions[:, -1, :]]))


# --- the end: the model settles (Kv v + a) / Kp past a demonstration still moving -----------


def test_settling_offset_is_kv_v_plus_a_over_kp(reaching):
    velocity = np.array([[0.1, 0.0, 0.0], [0.0, -0.05, 0.02]])
    acceleration = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, -0.2]])
    demos = reaching_ramps(velocity, acceleration)
    end_velocity = velocity + acceleration * demos.t[-1]
    expected = (KV * end_velocity + acceleration) / KP  # exact: quadratics differentiate exactly
    np.testing.assert_allclose(settling_offsets(demos, reaching), expected, atol=1e-12)


def test_a_spring_damper_on_the_demonstrated_attractor_settles_that_far_past_the_end(reaching):
    """Independently of the offset's formula: Eq. 1 integrated along the demonstration's
    attractor, held after its last sample, comes to rest at the attractor's end."""
    demos = reaching_ramps([[0.2, 0.0, -0.1], [0.0, 0.1, 0.0]])
    dt = 1e-4
    fine_t = np.arange(0.0, demos.t[-1] + 3.0, dt)
    for j in range(demos.n_demos):
        # The attractor of the ramp, x + Kv v / Kp, sampled finely and held at its end.
        x = demos.positions[j]
        velocity = (x[-1] - x[0]) / (demos.t[-1] - demos.t[0])
        y = np.array(
            [np.interp(np.minimum(fine_t, demos.t[-1]), demos.t, x[:, k]) for k in range(3)]
        )
        y = y.T + KV * velocity / KP
        a, v = x[0].copy(), np.zeros(3)
        for y_n in y:  # semi-implicit Euler
            v += dt * (KP * (y_n - a) - KV * v)
            a += dt * v
        np.testing.assert_allclose(a - x[-1], settling_offsets(demos, reaching)[j], atol=2e-4)


def test_the_end_warning_names_the_worst_demonstration_its_speed_and_distance(reaching):
    velocity = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.3, 0.4]])  # |v| 0, 0.1, 0.5
    demos = reaching_ramps(velocity)
    limits = joint_limits(reaching.plant)
    line = end_at_rest_warning(demos, reaching, lambda q: q, limits, "mine.npz")
    assert line is not None and "\n" not in line
    distance = KV * 0.5 / KP  # the point robot's tip is its joint position
    assert line.startswith("mine.npz: 2 of 3 demonstrations do not end at rest; demonstration 2 ")
    assert "ends at 0.5 m/s" in line
    assert f"settles about {distance:.3g} m past its end" in line
    assert f"({distance * 1000:.1f} mm at the tip" in line
    # A motion that stops (minimum-jerk: at rest at its end): no warning, though the
    # one-sided differences at its last sample give an attractor a little past it.
    still = reaching_ramps(np.zeros((2, 3)))
    t = still.t
    stops = still.positions + minimum_jerk(t / t[-1])[None, :, None] * np.array([0.3, 0.0, 0.0])
    still = Demonstrations(t, stops, np.hstack([stops[:, 0], stops[:, -1]]))
    assert 0 < np.abs(settling_offsets(still, reaching)).max() < 2e-3
    assert end_at_rest_warning(still, reaching, lambda q: q, limits) is None


def test_the_end_warning_threshold_is_rest_tolerance_at_the_tip(reaching):
    tolerance = reaching.demonstrations.rest_tolerance
    speed = tolerance * KP / KV  # settles exactly rest_tolerance past the end
    demos = reaching_ramps([[0.0, 0.0, 0.0], [speed * 1.01, 0.0, 0.0]])
    limits = joint_limits(reaching.plant)
    assert end_at_rest_warning(demos, reaching, lambda q: q, limits) is not None
    looser = reaching.replace(
        demonstrations=dataclasses.replace(reaching.demonstrations, rest_tolerance=1.02 * tolerance)
    )
    assert end_at_rest_warning(demos, looser, lambda q: q, limits) is None


def test_the_tip_distance_of_an_arm_is_its_forward_kinematics(wam):
    """A WAM demonstration ending while its base yaw still turns at w rad/s: the model
    settles Kv w / Kp further round, so the tip moves on a chord 2 r sin(theta / 2),
    r its distance from the vertical axis of joint 1."""
    t = 0.01 * np.arange(120)
    start = np.array(wam.plant.start_posture)
    rates = [0.0, 0.2]
    positions = np.array([start + np.outer(t, [w, 0.0, 0.0, 0.0]) for w in rates])
    demos = Demonstrations(t, positions, np.array([[0.6, 0.3, 0.4], [0.6, 0.3, 0.4]]))
    tips = TipKinematics(wam)
    line = end_at_rest_warning(demos, wam, tips, joint_limits(wam.plant))
    theta = KV * 0.2 / KP
    end_tip = tips(positions[1, -1:])[0]
    chord = 2.0 * math.hypot(end_tip[0], end_tip[1]) * math.sin(theta / 2.0)
    assert line is not None and "1 of 2 demonstrations" in line
    assert f"settles about {theta:.3g} rad past its end in joint space" in line
    assert f"({chord * 1000:.1f} mm at the tip" in line


def test_generated_demonstrations_of_the_arm_planner_pass(wam):
    demos = make_demonstrations(wam, np.random.default_rng(3), count=2)
    assert check_demonstrations(demos, wam) == []


# --- the start: refused beyond acceleration limit / Kp ------------------------------------


def wam_demos_from(wam, offset: np.ndarray) -> Demonstrations:
    """Two minimum-jerk WAM reaches at rest at both ends, the second from start + offset."""
    t = 0.01 * np.arange(100)
    start = np.array(wam.plant.start_posture)
    goal = start + np.array([0.5, 0.3, 0.0, 0.2])
    phase = minimum_jerk(t / t[-1])[:, None]
    paths = [start + phase * (goal - start), start + offset + phase * (goal - start - offset)]
    return Demonstrations(t, np.array(paths), np.array([[0.6, 0.3, 0.4], [0.6, 0.3, 0.41]]))


def test_the_start_tolerance_is_the_acceleration_limit_over_kp(wam):
    np.testing.assert_allclose(start_tolerances(wam, np.array(wam.plant.acceleration_limits)), 0.1)
    inside = wam_demos_from(wam, np.array([0.0, 0.099, 0.0, 0.0]))
    assert check_demonstrations(inside, wam) == []
    beyond = wam_demos_from(wam, np.array([0.0, -0.101, 0.0, 0.0]))
    with pytest.raises(DemonstrationError) as error:
        check_demonstrations(beyond, wam, "mine.npz")
    message = str(error.value)
    assert message.startswith("mine.npz: demonstration 1 starts 0.101 rad (joint-space distance)")
    assert "-0.101 rad on joint 'wam_joint_2', beyond its tolerance 0.1 rad" in message
    stiffer = wam.replace(trajectory=dataclasses.replace(wam.trajectory, stiffness=200.0))
    with pytest.raises(DemonstrationError, match=r"tolerance 0\.05 rad"):
        check_demonstrations(wam_demos_from(wam, np.array([0.0, 0.06, 0.0, 0.0])), stiffer)


def test_a_start_away_from_the_start_point_of_its_task_parameters_is_refused(reaching):
    demos = reaching_ramps(np.zeros((2, 3)))
    shifted = Demonstrations(
        demos.t,
        demos.positions,
        demos.task_params + np.array([[0.0] * 6, [0.2, 0, 0, 0, 0, 0]]),
    )
    with pytest.raises(
        DemonstrationError, match=r"demonstration 1 starts 0.2 m .* its start point"
    ):
        check_demonstrations(shifted, reaching)


def test_learn_refuses_a_demonstration_off_the_start_and_warns_of_one_still_moving(
    capsys, tmp_path, wam, reaching
):
    off = tmp_path / "off.npz"
    wam_demos_from(wam, np.array([0.3, 0.0, 0.0, 0.0])).save(off)
    output = tmp_path / "m.npz"
    code, out, err = run_cli(capsys, "learn", "wam", "--demos", off, "-o", output)
    assert code == 2 and out == "" and not output.exists()
    (line,) = err.strip().splitlines()
    assert line.startswith("tpdrake learn: error: ") and "demonstration 1 starts 0.3 rad" in line
    moving = tmp_path / "moving.npz"
    rng = np.random.default_rng(0)
    ramps = reaching_ramps(rng.uniform(0.05, 0.1, (8, 3)))
    reaches = rng.uniform([0.3, -0.2, 0.0], [0.5, 0.2, 0.2], (8, 3))
    reach = minimum_jerk(ramps.t / ramps.t[-1])[None, :, None] * reaches[:, None, :]
    positions = ramps.positions + reach  # reaches that drift on at a constant speed
    task_params = np.hstack([positions[:, 0], positions[:, -1]])
    Demonstrations(ramps.t, positions, task_params).save(moving)
    code, out, err = run_cli(
        capsys, "learn", "reaching", "--demos", moving, "--trials", 0, "-o", output
    )
    assert code == 0, err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"tpdrake learn: warning: {moving}: 8 of 8 demonstrations")


# --- generator none, and the demonstrations a recording draws ------------------------------


@pytest.fixture(scope="module")
def reaching_model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("none")
    demos = folder / "demos.npz"
    assert main(["demos", "reaching", "--count", "4", "-o", str(demos)]) == 0
    model = folder / "m.npz"
    assert (
        main(["learn", "reaching", "--demos", str(demos), "--trials", "0", "-o", str(model)]) == 0
    )
    none = folder / "none.yaml"
    text = (SCENARIOS_DIR / "reaching.yaml").read_text()
    none.write_text(text.replace("generator: reaching", "generator: none"))
    return demos, model, none


@pytest.fixture
def drawn(monkeypatch):
    """The demonstrations each recording is given; the trials run, no Meshcat."""
    seen = []
    original = recording.record_reproductions

    def record(scenario, model, demos, queries, *, html_path, on_paths=None):
        seen.append(demos)
        return original(scenario, model, demos, queries, html_path=None)

    monkeypatch.setattr(recording, "record_reproductions", record)
    return seen


PARAMS = ["0.0", "0.0", "0.05", "0.4", "0.0", "0.1"]


def test_a_recording_draws_the_users_generated_or_no_demonstrations(
    capsys, tmp_path, reaching_model, drawn, reaching
):
    demos_path, model, none = reaching_model
    html = tmp_path / "r.html"
    base = ["reproduce", "--model", model, "--params", *PARAMS, "--record", html]
    code, _, err = run_cli(capsys, base[0], none, *base[1:])
    assert code == 0, err
    assert drawn[-1] is None and "draws none; give --demos" in err
    code, _, err = run_cli(capsys, base[0], "reaching", *base[1:])
    assert code == 0, err
    generated = make_demonstrations(reaching, np.random.default_rng(reaching.seed))
    np.testing.assert_array_equal(drawn[-1].positions, generated.positions)
    assert "12 demonstrations generated by demonstrations.generator reaching (seed 0)" in err
    code, _, err = run_cli(capsys, base[0], none, *base[1:], "--demos", demos_path)
    assert code == 0, err
    np.testing.assert_array_equal(drawn[-1].positions, Demonstrations.load(demos_path).positions)
    assert "generated" not in err and "draws none" not in err


@pytest.mark.parametrize("verb", ["learn", "evaluate", "compare"])
def test_without_a_generator_the_commands_need_demos(capsys, tmp_path, reaching_model, verb):
    _, _, none = reaching_model
    extra = {"learn": [], "evaluate": ["--runs", 1], "compare": ["--strategies", "demonstrated"]}
    code, out, err = run_cli(capsys, verb, none, *extra[verb], "-o", tmp_path / "out")
    assert code == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert "demonstrations.generator is none" in line and "--demos" in line
