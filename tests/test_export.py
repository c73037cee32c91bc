"""Trajectories for the real arm: time scaling in closed form, the robot's limits, the refusal."""

import dataclasses

import numpy as np
import pytest

from tpdrake.config import load_scenario
from tpdrake.drake.export import (
    Efforts,
    ExportLimits,
    InverseDynamics,
    JointTrajectory,
    limit_violations,
    prepare_export,
    smallest_time_scale,
    time_scaled,
)
from tpdrake.drake.robots import JointLimits, joint_limits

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
