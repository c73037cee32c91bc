"""Checks of the scenario's robot: its model, gains, time step, control law, start, obstacles, base.

Part of :func:`tpdrake.config.validation.validate_scenario`, kept apart
because the robot's fields are the ones a user bringing an arm edits
(``tpdrake init`` writes them); whether the model files hold what the fields
name is checked where they are parsed (:mod:`tpdrake.drake.checks`).
"""

import math
import re
from collections.abc import Callable

from tpdrake.config.schema import CONTROL_MODES, MODELS_PACKAGE, Scenario

DIAGNOSTICS_PERIOD = 0.01
"""Period of a trial's diagnostic samples [s], ``DrakeExecutor``'s default
``sample_period``: ``plant.time_step`` must divide it."""

Fail = Callable[[str, str], None]
"""``fail(key, what)`` raises a :class:`~tpdrake.config.schema.ScenarioError` naming ``key``."""


def validate_plant(scenario: Scenario, fail: Fail) -> None:
    """Raise through ``fail`` on the first unusable value of ``scenario.plant``."""
    plant = scenario.plant
    if not plant.model or not plant.tip_frame:
        fail("plant", "needs a model (a URDF or SDFormat file) and its tip_frame")
    if not plant.kp or min(plant.kp) <= 0 or min(plant.kd, default=0.0) < 0:
        fail("plant.kp", "needs one gain > 0 per joint, and plant.kd one gain >= 0 per joint")
    limits = plant.acceleration_limits
    if limits and (len(limits) != len(plant.kp) or min(limits) <= 0):
        fail(
            "plant.acceleration_limits",
            f"needs {len(plant.kp)} entries > 0, one per joint [rad/s^2 or m/s^2], or none "
            "(the model's drake:acceleration limits)",
        )
    if len(plant.kd) != len(plant.kp):
        fail("plant.kd", f"has {len(plant.kd)} entries but plant.kp has {len(plant.kp)}")
    if plant.time_step <= 0:
        fail("plant.time_step", "must be > 0 (PD-controlled actuators need a discrete plant)")
    steps = round(DIAGNOSTICS_PERIOD / plant.time_step)
    if steps < 1 or not math.isclose(steps * plant.time_step, DIAGNOSTICS_PERIOD):
        fail(
            "plant.time_step",
            f"is {plant.time_step} s; give one that divides {DIAGNOSTICS_PERIOD} s "
            "(the period of the trials' diagnostics), e.g. 0.002 or 0.005",
        )
    if plant.control not in CONTROL_MODES:
        fail("plant.control", f"is {plant.control!r}; use {' or '.join(map(repr, CONTROL_MODES))}")
    if plant.start_posture and len(plant.start_posture) != len(plant.kp):
        fail("plant.start_posture", f"must have {len(plant.kp)} entries (one per joint)")
    if not plant.start_posture and len(plant.kp) != 3:
        fail("plant.start_posture", "may be empty only for a 3-DOF Cartesian point robot")
    for i, box in enumerate(plant.obstacles):
        if len(box.center) != 3 or len(box.size) != 3 or min(box.size) <= 0:
            fail(f"plant.obstacles[{i}]", "needs a 3-vector center and a positive 3-vector size")
    _validate_robot_placement(scenario, fail)


def _validate_robot_placement(scenario: Scenario, fail: Fail) -> None:
    """Where the robot's base is welded, and the packages its model files name."""
    plant = scenario.plant
    if len(plant.base_position) != 3 or len(plant.base_rpy) != 3:
        fail("plant.base_position", "and plant.base_rpy need 3 entries each ([x, y, z] m, rad)")
    moved = any(plant.base_position) or any(plant.base_rpy)
    if moved and not plant.start_posture:
        fail(
            "plant.base_position",
            "must stay at the origin (and plant.base_rpy zero) without a plant.start_posture: "
            "the Cartesian point robot's joint positions are its tip's world coordinates",
        )
    for name, folder in plant.package_paths.items():
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name) or not folder:
            fail(
                f"plant.package_paths.{name}",
                "needs a package name (letters, digits, _ . -) and a folder",
            )
        if name == MODELS_PACKAGE:
            fail(
                f"plant.package_paths.{name}",
                "is the project's own package (models/); give your package another name",
            )
