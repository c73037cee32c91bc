"""Trajectories for the real arm: time scaling in closed form, the robot's limits, the refusal,
and the reference that a trial follows, ended at rest."""

import dataclasses
import json
import re

import numpy as np
import pytest

from tpdrake.cli import main
from tpdrake.config import load_scenario
from tpdrake.drake.export import (
    Efforts,
    ExportLimits,
    InverseDynamics,
    JointTrajectory,
    NotAtRestError,
    export_reproduction,
    limit_violations,
    prepare_export,
    smallest_time_scale,
    time_scaled,
)
from tpdrake.drake.reference import REST_ACCELERATION, REST_SPEED, moving, rest_index
from tpdrake.drake.robots import JointLimits, joint_limits
from tpdrake.drake.simulation import DrakeExecutor
from tpdrake.learner import encode
from tpdrake.numerics.demonstrations import Demonstrations, minimum_jerk

DT = 0.002  # the WAM's plant period [s]
START = np.array([0.0, 0.5, 0.0, 1.5])  # a WAM posture, elbow bent [rad]


@pytest.fixture(scope="module")
def wam():
    return load_scenario("wam")


@pytest.fixture(scope="module")
def dynamics(wam):
    return InverseDynamics(wam)


def oscillation(joint, amplitude, frequency, duration=2.0):
    """The WAM at START, joint ``joint`` moving by ``amplitude sin(frequency t)`` [rad, rad/s]."""
    t = DT * np.arange(round(duration / DT) + 1)
    q = np.tile(START, (t.size, 1))
    v = np.zeros_like(q)
    q[:, joint] += amplitude * np.sin(frequency * t)
    v[:, joint] = amplitude * frequency * np.cos(frequency * t)
    return JointTrajectory(t, q, v)


def test_the_wam_limits_are_its_urdf_limits(wam):
    limits = joint_limits(wam.plant)
    assert limits.names == ("wam_joint_1", "wam_joint_2", "wam_joint_3", "wam_joint_4")
    np.testing.assert_array_equal(limits.position_lower, [-2.6, -2.0, -2.8, -0.9])
    np.testing.assert_array_equal(limits.position_upper, [2.6, 2.0, 2.8, 3.1])
    np.testing.assert_array_equal(limits.velocity, [3.0, 3.0, 3.0, 3.0])
    np.testing.assert_array_equal(limits.effort, [25.0, 20.0, 15.0, 15.0])
    assert limits.unit(0, "effort") == "N·m" and limits.unit(0, "acceleration") == "rad/s^2"


def test_time_scaling_in_closed_form():
    t = DT * np.arange(1001)
    q = np.stack([np.sin(3 * t), np.cos(2 * t)], axis=1)
    v = np.stack([3 * np.cos(3 * t), -2 * np.sin(2 * t)], axis=1)
    trajectory = JointTrajectory(t, q, v)
    assert time_scaled(trajectory, 1.0, DT) is trajectory
    # An integer S: every S-th sample is an original one, exactly q and v / S.
    slow = time_scaled(trajectory, 2.0, DT)
    np.testing.assert_allclose(slow.t, DT * np.arange(2001), rtol=0, atol=1e-12)
    np.testing.assert_allclose(slow.q[::2], q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(slow.v[::2], v / 2.0, rtol=0, atol=1e-12)
    # Any S: q(t / S) and v(t / S) / S of the analytic curve, between samples too.
    scale = 1.7
    slow = time_scaled(trajectory, scale, DT)
    assert slow.t[-1] == pytest.approx(scale * t[-1], abs=DT / 2)
    tau = np.minimum(slow.t / scale, t[-1])
    np.testing.assert_allclose(slow.q[:, 0], np.sin(3 * tau), atol=1e-9)
    np.testing.assert_allclose(slow.v[:, 0], 3 * np.cos(3 * tau) / scale, atol=1e-7)
    np.testing.assert_allclose(slow.accelerations[1:-1, 0], -9 * np.sin(3 * tau[1:-1]) / scale**2,
                               atol=1e-4)  # fmt: skip
    with pytest.raises(ValueError, match=">= 1"):
        time_scaled(trajectory, 0.5, DT)


def test_efforts_are_drakes_equations_of_motion(dynamics):
    """static = -tau_g(q), dynamic = M(q) a + C(q, v) v, from Drake's mass matrix and bias term."""
    trajectory = oscillation(1, 0.3, 5.0, duration=0.1)
    efforts = dynamics.efforts(trajectory)
    plant, context = dynamics.plant, dynamics.plant.CreateDefaultContext()
    for k in (0, 17, 50):
        plant.SetPositions(context, trajectory.q[k])
        plant.SetVelocities(context, trajectory.v[k])
        mass = plant.CalcMassMatrix(context)
        expected = mass @ trajectory.accelerations[k] + plant.CalcBiasTerm(context)
        np.testing.assert_allclose(efforts.dynamic[k], expected, atol=1e-10)
        np.testing.assert_allclose(
            efforts.static[k], -plant.CalcGravityGeneralizedForces(context), atol=1e-12
        )
    # Holding the arm still takes gravity's torques only: elbow joints 2 and 4 carry load.
    assert np.all(np.abs(efforts.static[:, [1, 3]]) > 0.5)


def test_export_refuses_a_trajectory_over_the_velocity_limit(wam, dynamics):
    fast = oscillation(0, 2.0, 2.0)  # joint 1 at up to 4 rad/s, the URDF allows 3
    export = prepare_export(fast, wam, dynamics=dynamics)
    assert not export.passes
    (violation,) = export.violations  # accelerations (8 rad/s^2) and efforts stay within
    assert (violation.quantity, violation.joint) == ("velocity", "wam_joint_1")
    assert violation.value == pytest.approx(4.0) and violation.limit == 3.0
    assert violation.time == 0.0 and violation.unit == "rad/s"
    limits = ExportLimits(dynamics.limits, np.asarray(wam.plant.acceleration_limits))
    assert smallest_time_scale(fast, dynamics.efforts(fast), limits) == pytest.approx(4.0 / 3.0)
    assert export.suggested_time_scale == 1.34
    summary = export.summary()
    assert (
        "joint 'wam_joint_1': velocity 4 rad/s at t = 0.000 s, beyond its limit 3 rad/s" in summary
    )
    assert "--time-scale 1.34 (the smallest that passes)" in summary
    # Slowed down enough it passes, its speed / S; a little less is not enough.
    slow = prepare_export(fast, wam, time_scale=1.34, dynamics=dynamics)
    assert slow.passes and slow.trajectory.t[-1] == pytest.approx(1.34 * 2.0, abs=DT)
    assert slow.peak_fraction["velocity"] == pytest.approx(4.0 / 1.34 / 3.0, rel=1e-6)
    assert not prepare_export(fast, wam, time_scale=1.3, dynamics=dynamics).passes


def test_the_smallest_time_scale_for_an_effort_limit(wam, dynamics):
    """Joint 2 swinging at up to 29 rad/s^2 needs more than its 20 N·m: slowing down by S
    divides the dynamic effort by S^2; the closed-form S passes, 3 % less does not."""
    generous = wam.replace(plant=dataclasses.replace(wam.plant, acceleration_limits=[100.0] * 4))
    swing = oscillation(1, 0.3, 9.9)  # 2.97 rad/s: within the velocity limit
    export = prepare_export(swing, generous, dynamics=dynamics)
    assert [(v.quantity, v.joint) for v in export.violations] == [("effort", "wam_joint_2")]
    assert abs(export.violations[0].value) > 20.0 and export.violations[0].unit == "N·m"
    limits = ExportLimits(dynamics.limits, np.asarray(generous.plant.acceleration_limits))
    efforts = dynamics.efforts(swing)
    scale = smallest_time_scale(swing, efforts, limits)
    assert scale is not None and scale > 1.1
    # At that S the worst original sample lies exactly on the limit.
    scaled_total = efforts.static + efforts.dynamic / scale**2
    assert np.max(np.abs(scaled_total[:, 1])) == pytest.approx(20.0, rel=1e-9)
    # The resampled trajectory, its efforts recomputed by Drake, agrees.
    assert prepare_export(swing, generous, time_scale=scale * 1.01, dynamics=dynamics).passes
    assert not prepare_export(swing, generous, time_scale=scale * 0.97, dynamics=dynamics).passes
    assert export.suggested_time_scale == pytest.approx(scale, abs=0.011)


def test_no_time_scale_fixes_a_position_beyond_its_limit(wam, dynamics):
    beyond = oscillation(3, 1.8, 1.0)  # the elbow reaches 3.3 rad, the URDF stops at 3.1
    export = prepare_export(beyond, wam, dynamics=dynamics)
    position = export.violations[0]
    assert (position.quantity, position.joint, position.limit) == ("position", "wam_joint_4", 3.1)
    assert position.value == pytest.approx(3.3, abs=1e-3)
    assert position.time == pytest.approx(np.pi / 2, abs=DT)
    assert export.suggested_time_scale is None
    assert "no slower timing fixes this" in export.summary()


def _one_joint(effort_limit=10.0, velocity=100.0):
    limits = JointLimits(
        ("j",), ("revolute",), np.array([-10.0]), np.array([10.0]), np.array([velocity]),
        np.array([effort_limit]),
    )  # fmt: skip
    return ExportLimits(limits, np.array([1e6]))


@pytest.mark.parametrize(
    ("static", "dynamic", "expected"),
    [
        (5.0, 20.0, 2.0),  # (10 - 5) / 20 = 1 / S^2
        (5.0, -20.0, 1.0 / np.sqrt(0.75)),  # (10 + 5) / 20
        (5.0, 4.0, 1.0),  # within already
        (12.0, 1.0, None),  # gravity alone is over the limit
    ],
)
def test_smallest_time_scale_for_efforts_in_closed_form(static, dynamic, expected):
    trajectory = JointTrajectory(np.array([0.0, 1.0, 2.0]), np.zeros((3, 1)), np.zeros((3, 1)))
    efforts = Efforts(np.full((3, 1), static), np.full((3, 1), dynamic))
    limits = _one_joint()
    scale = smallest_time_scale(trajectory, efforts, limits)
    if expected is None:
        assert scale is None
        return
    assert scale == pytest.approx(expected)
    over = limit_violations(trajectory, Efforts(efforts.static, efforts.dynamic / scale**2), limits)
    assert over == []


def test_violations_list_each_joint_and_quantity_once_with_its_worst_sample():
    t = np.linspace(0.0, 1.0, 5)
    v = np.array([[0.0], [150.0], [-180.0], [120.0], [0.0]])
    trajectory = JointTrajectory(t, np.zeros((5, 1)), v)
    efforts = Efforts(np.zeros((5, 1)), np.array([[0.0], [0.0], [-30.0], [0.0], [0.0]]))
    found = limit_violations(trajectory, efforts, _one_joint())
    assert [(f.quantity, f.value, f.time) for f in found] == [
        ("velocity", -180.0, 0.5),
        ("effort", -30.0, 0.5),
    ]


# --- The reference a trial follows, ended at rest ---------------------------------------


@pytest.fixture(scope="module")
def wam_models(wam):
    """Trajectory models (K = 3, the scenario's) of four joint-space minimum-jerk WAM reaches
    from the start posture that end at rest, like the planner's demonstrations."""
    start = np.asarray(wam.plant.start_posture)
    goals = start + np.array(
        [[0.6, 1.0, 0.1, 0.2], [-0.6, 0.9, -0.1, 0.3], [0.4, 1.1, 0.0, 0.0], [-0.4, 0.8, 0.1, 0.1]]
    )
    config = wam.demonstrations
    t = config.dt * np.arange(config.n_samples)
    phase = minimum_jerk(t / t[-1])[None, :, None]
    positions = start + (goals - start)[:, None, :] * phase
    demos = Demonstrations(t, positions, goals[:, :3])
    encoded = encode(demos, wam)
    return [encoded.model(j) for j in range(demos.n_demos)]


def desired_log(executor: DrakeExecutor) -> np.ndarray:
    """The desired states (S, 2 n_dof) the DS-GMR system fed the controller in the last
    trial: the logger's samples (one per plant step) and the final state if not logged."""
    trial = executor.trial_diagram
    root = executor.simulator.get_context()
    log = trial.desired_log.FindLog(root)
    logged = log.data().T
    if log.sample_times()[-1] < root.get_time() - 1e-9:  # the last update is not logged
        final = trial.ds_gmr.GetMyContextFromRoot(root).get_discrete_state(0).get_value()
        logged = np.vstack([logged, final])
    return logged


@pytest.mark.parametrize("end_of_motion", ["extrapolate", "brake"])
def test_an_exported_wam_trajectory_is_the_trials_reference_and_ends_at_rest(
    wam, dynamics, wam_models, end_of_motion
):
    """Sample for sample (bit for bit: the same update on the same numbers) the file's
    q_desired and v_desired are the desired state a Drake WAM trial feeds its controller;
    the file ends at the first sample from which the reference stays at rest.

    The file cannot see the robot: it is the open-loop reference. The trial
    runs open loop too, because this reach touches the pillar, where the
    default coupling would reset the spring-damper to the stopped arm."""
    scenario = wam.replace(
        trajectory=dataclasses.replace(wam.trajectory, end_of_motion=end_of_motion),
        simulation=dataclasses.replace(wam.simulation, coupling="open_loop"),
    )
    model = wam_models[0]
    query = np.zeros(3)  # the WAM starts at its posture: the query does not enter
    export = export_reproduction(scenario, model, query, dynamics=dynamics)
    assert export.passes, export.violations
    file = export.trajectory
    ending = export.ending
    assert ending is not None
    executor = DrakeExecutor(scenario)
    executor.run(model, query)
    trial = desired_log(executor)
    n_dof, period = scenario.n_dof, scenario.plant.time_step
    assert trial.shape[0] == round((scenario.duration + scenario.simulation.settle) / period) + 1
    assert file.t.size <= trial.shape[0]
    np.testing.assert_array_equal(file.t, period * np.arange(file.t.size))
    np.testing.assert_array_equal(file.q, trial[: file.t.size, :n_dof])
    np.testing.assert_array_equal(file.v, trial[: file.t.size, n_dof:])
    # It starts at rest at the start posture and ends at rest: every joint's speed and
    # acceleration within the tolerances at its last sample, and after it in the trial.
    np.testing.assert_array_equal(file.q[0], scenario.plant.start_posture)
    np.testing.assert_array_equal(file.v[0], np.zeros(n_dof))
    assert np.all(np.abs(file.v[-1]) < REST_SPEED)
    assert np.all(np.abs(file.accelerations[-1]) <= REST_ACCELERATION)
    rest = trial[file.t.size - 1 :]
    assert np.all(np.abs(rest[:, n_dof:]) <= REST_SPEED)
    # Not one sample earlier: the sample before the last is still moving.
    times = period * np.arange(trial.shape[0])
    assert moving(times, trial[:, n_dof:])[file.t.size - 2]
    assert ending.hold_start == file.t[-1] > ending.motion_end == scenario.duration
    assert ending.final_speed == np.abs(file.v[-1]).max()
    expected_hold = model.attractor_hold_time(scenario.duration, end_of_motion)
    assert ending.attractor_hold == expected_hold


def test_the_paper_wam_reference_speeds_up_before_the_motions_end_and_braked_does_not(
    wam, wam_models
):
    """Past the last component's mean time the paper's attractor follows that component's
    line: the reference's speed rises again before the motion's end. Braked, it falls."""
    from tpdrake.drake.reference import trial_reference

    period = wam.plant.time_step
    for model in wam_models:
        end = round(wam.duration / period)
        window = slice(round(model.last_mean_time / period), end + 1)
        speeds = {}
        for mode in ("extrapolate", "brake"):
            scenario = wam.replace(
                trajectory=dataclasses.replace(wam.trajectory, end_of_motion=mode)
            )
            reference = trial_reference(scenario, model, np.zeros(3))
            speeds[mode] = np.linalg.norm(reference.v[window], axis=1)
        paper, braked = speeds["extrapolate"], speeds["brake"]
        assert paper[-1] > 1.2 * paper.min()  # it speeds up again
        assert np.all(np.diff(braked[braked.argmax() :]) < 0)  # it slows down to the end
        assert braked[-1] < 0.5 * paper[-1]


@pytest.mark.parametrize("end_of_motion", ["extrapolate", "brake"])
def test_a_reference_still_moving_at_the_end_of_the_settle_phase_is_refused(
    wam, dynamics, wam_models, end_of_motion
):
    """With 50 ms to settle the WAM's reference still moves: refused in one line naming the
    joint, its speed and the time, with the settle time that lets it come to rest, and
    the braking end of motion when the motion does not brake already."""
    wam = wam.replace(trajectory=dataclasses.replace(wam.trajectory, end_of_motion=end_of_motion))
    short = wam.replace(simulation=dataclasses.replace(wam.simulation, settle=0.05))
    with pytest.raises(NotAtRestError) as refusal:
        export_reproduction(short, wam_models[1], np.zeros(3), dynamics=dynamics)
    message = str(refusal.value)
    assert "\n" not in message
    brake = ", or end the motion at rest with --set trajectory.end_of_motion=brake"
    match = re.search(
        r"still moves at the end of the settle phase \(t = (\S+) s, simulation.settle 0.05 s\): "
        r"joint '(wam_joint_\d)' at (\S+) rad/s and (\S+) rad/s\^2 \(at rest: every joint "
        r"below 0.01 rad/s and 0.1 rad/s\^2\); it comes to rest with --set "
        r"simulation.settle=(\S+) \(the trials settle as long\)"
        + (re.escape(brake) if end_of_motion != "brake" else "")
        + "$",
        message,
    )
    assert match is not None, message
    assert float(match[1]) == pytest.approx(wam.duration + 0.05)
    assert float(match[3]) > REST_SPEED or float(match[4]) > REST_ACCELERATION
    # The settle time it names is enough, and 0.1 s less is not.
    settle = float(match[5])
    for enough, value in ((True, settle), (False, settle - 0.1)):
        scenario = wam.replace(simulation=dataclasses.replace(wam.simulation, settle=value))
        if enough:
            assert export_reproduction(scenario, wam_models[1], np.zeros(3), dynamics=dynamics)
        else:
            with pytest.raises(NotAtRestError):
                export_reproduction(scenario, wam_models[1], np.zeros(3), dynamics=dynamics)


def test_rest_is_the_first_sample_from_which_speed_and_acceleration_stay_within():
    t = 0.01 * np.arange(8)
    v = np.array([[0.0], [0.5], [0.2], [0.05], [0.005], [0.02], [0.004], [0.004]])
    # From sample 6 on: speeds 0.004 and accelerations (one-sided at the end) 0 or
    # central (0.004 - 0.02) / 0.02 = -0.8 at sample 6 itself.
    flags = moving(t, v)
    assert flags.tolist() == [True, True, True, True, True, True, True, False]
    assert rest_index(t, v) == 7
    # Within 1 rad/s^2 sample 6 is at rest, but not as the last sample of the file: its
    # one-sided difference there is (0.004 - 0.02) / 0.01 = -1.6.
    assert rest_index(t, v, acceleration=1.0) == 7
    assert rest_index(t, v, acceleration=2.0) == 6
    assert rest_index(t[:6], v[:6]) is None  # its last sample moves at 0.02
    assert rest_index(t[:2], np.zeros((2, 1))) == 1  # at rest throughout: two samples
    # The truncated file's last acceleration (a one-sided difference) is at rest too.
    t = 0.01 * np.arange(4)
    v = np.array([[0.5], [0.0], [0.0008], [0.0]])
    assert moving(t, v).tolist() == [True, True, False, False]
    index = rest_index(t, v, speed=0.01, acceleration=0.1)
    assert not moving(t[: index + 1], v[: index + 1], 0.01, 0.1)[-1]
    assert index == 2


# --- reproduce --save-trajectory: the file's keys and the summary ------------------------


@pytest.fixture(scope="module")
def reaching_model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.npz"
    assert main(["learn", "reaching", "--trials", "0", "-o", str(path)]) == 0
    return path


PARAMS = ["0.0", "0.0", "0.05", "0.4", "0.0", "0.1"]


def test_the_saved_trajectory_says_when_the_motion_ends_and_the_hold_begins(
    capsys, reaching_model_file, tmp_path
):
    path = tmp_path / "traj.npz"
    argv = ["reproduce", "reaching", "--model", str(reaching_model_file), "--params", *PARAMS]
    assert main([*argv, "--save-trajectory", str(path), "--time-scale", "2"]) == 0
    saved = json.loads(capsys.readouterr().out)["saved_trajectory"]
    scenario = load_scenario("reaching")
    with np.load(path) as data:
        assert set(data.files) == {
            "t", "q_desired", "v_desired", "motion_end", "attractor_hold", "hold_start",
            "rest_speed", "rest_acceleration",
        }  # fmt: skip
        t, v = data["t"], data["v_desired"]
        assert data["motion_end"] == pytest.approx(2.0 * scenario.duration)
        assert data["attractor_hold"] == pytest.approx(2.0 * scenario.duration)
        assert data["hold_start"] == t[-1] > data["motion_end"]
        assert data["rest_speed"] == REST_SPEED and data["rest_acceleration"] == REST_ACCELERATION
        assert np.all(np.abs(v[-1]) < REST_SPEED / 2.0)  # slowed down twice
    assert saved["motion_end_s"] == pytest.approx(2.0 * scenario.duration)
    assert saved["at_rest_s"] == pytest.approx(t[-1]) == pytest.approx(saved["duration_s"])
    assert saved["final_speed"] == pytest.approx(np.abs(v[-1]).max())
    assert set(saved["peak_fraction_of_limits"]) == {
        "position",
        "velocity",
        "acceleration",
        "effort",
    }


def test_reproduce_refuses_a_trajectory_still_moving_with_exit_2(
    capsys, reaching_model_file, tmp_path
):
    path = tmp_path / "traj.npz"
    argv = ["reproduce", "reaching", "--model", str(reaching_model_file), "--params", *PARAMS]
    code = main([*argv, "--save-trajectory", str(path), "--set", "simulation.settle=0.05"])
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert code == 2 and captured.out == "" and not path.exists()
    assert line.startswith(f"tpdrake reproduce: error: --save-trajectory {path}: the reference ")
    assert "joint 'point_" in line and " m/s and " in line and line.endswith("nothing written")
