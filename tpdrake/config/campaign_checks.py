"""Checks of the campaign's sections: ``evaluation`` and ``robustness`` (``tpdrake evaluate``).

Part of :func:`tpdrake.config.validation.validate_scenario`, kept apart
because only campaigns read these sections; whether the robot has the pushed
link is checked where the plant is built
(:func:`tpdrake.campaign.robustness.check_robustness`).
"""

import math
from collections.abc import Callable

from tpdrake.config.schema import ROBUSTNESS_CASES, TEST_REGIONS, Scenario

Fail = Callable[[str, str], None]
"""``fail(key, what)`` raises a :class:`~tpdrake.config.schema.ScenarioError` naming ``key``."""


def validate_robustness(scenario: Scenario, fail: Fail) -> None:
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


def validate_evaluation(scenario: Scenario, fail: Fail) -> None:
    """The campaign: run and test counts, checkpoints, the test region and its GMM."""
    evaluation = scenario.evaluation
    if evaluation.runs < 1 or evaluation.tests < 1 or evaluation.recorded_reproductions < 0:
        fail("evaluation", "needs runs >= 1, tests >= 1 and recorded_reproductions >= 0")
    if any(n < 0 for n in evaluation.checkpoints):
        fail("evaluation.checkpoints", f"are {evaluation.checkpoints}; trial counts must be >= 0")
    if evaluation.test_region not in TEST_REGIONS:
        fail(
            "evaluation.test_region",
            f"is {evaluation.test_region!r}; use one of {', '.join(TEST_REGIONS)}",
        )
    if not (math.isfinite(evaluation.extension) and evaluation.extension >= 0):
        fail("evaluation.extension", f"is {evaluation.extension}; use a fraction >= 0")
    if evaluation.max_candidates_per_test < 1:
        fail("evaluation.max_candidates_per_test", "must be >= 1")
    components = evaluation.test_query_components
    if isinstance(components, str):
        if components not in ("exploration", "auto"):
            fail(
                "evaluation.test_query_components",
                f"is {components!r}; use exploration, auto or an integer >= 1",
            )
    elif not 1 <= components <= scenario.demonstrations.count:
        fail(
            "evaluation.test_query_components",
            f"is {components}; use an integer from 1 to the {scenario.demonstrations.count} "
            "demonstrations, auto or exploration",
        )
