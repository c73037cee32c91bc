"""Checks of the scenario's ``robustness`` section (``tpdrake evaluate --robustness``).

Kept apart from :mod:`tpdrake.config.validation` because the section is read
by one command only; whether the robot has the pushed link is checked where
the plant is built (:func:`tpdrake.campaign.robustness.check_robustness`).
"""

import math
from collections.abc import Callable

from tpdrake.config.schema import ROBUSTNESS_CASES, Scenario


def validate_robustness(scenario: Scenario, fail: Callable[[str, str], None]) -> None:
    """Raise through ``fail(key, what)`` on the first unusable value of ``scenario.robustness``."""
    config = scenario.robustness
    unknown = [case for case in config.cases if case not in ROBUSTNESS_CASES]
    if unknown or not config.cases or len(set(config.cases)) != len(config.cases):
        fail(
            "robustness.cases",
            f"is {config.cases}; list each of {', '.join(ROBUSTNESS_CASES)} at most once, "
            "at least one",
        )
    if config.queries < 0:
        fail("robustness.queries", f"is {config.queries}; give a count >= 0 (0 = all)")
    for key in ("jump_at", "push_at"):
        value = getattr(config, key)
        if not 0.0 <= value < 1.0:
            fail(f"robustness.{key}", f"is {value}; give a fraction of the motion in [0, 1)")
    if config.jump_size <= 0:
        fail("robustness.jump_size", f"is {config.jump_size}; give a distance > 0 [m]")
    if config.push_force < 0 or config.push_duration <= 0:
        fail(
            "robustness",
            f"push_force {config.push_force} N must be >= 0 and push_duration "
            f"{config.push_duration} s > 0",
        )
    direction = config.push_direction
    if len(direction) != 3 or math.hypot(*direction) == 0.0:
        fail(
            "robustness.push_direction",
            f"is {direction}; give 3 numbers, not all zero (a world direction)",
        )
    if config.start_offset < 0:
        fail("robustness.start_offset", f"is {config.start_offset}; give a size >= 0")
    if config.recovered <= 0:
        fail("robustness.recovered", f"is {config.recovered}; give a distance > 0 [m]")
