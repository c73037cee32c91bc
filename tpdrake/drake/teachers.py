"""The demonstrations of a scenario, from the teacher its ``demonstrations.generator`` names.

Three teachers: minimum-jerk Cartesian reaches
(:func:`tpdrake.learner.reaching_demonstrations`, numpy), an arm's reaches
planned with Drake (:func:`tpdrake.drake.planning.generate_planned_demonstrations`)
and the pushing teacher simulated in Drake
(:func:`tpdrake.drake.pushing.generate_push_demonstrations`); ``none`` names
no teacher (the user brings demonstrations). The choice lives
on the Drake side, above both Drake teachers, because two of the three need
Drake; :mod:`tpdrake.numerics.demonstrations` loads none.
"""

import numpy as np

from tpdrake.config import Scenario, check_generator
from tpdrake.drake.planning import generate_planned_demonstrations
from tpdrake.drake.pushing import generate_push_demonstrations
from tpdrake.learner import reaching_demonstrations
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations


def make_demonstrations(
    scenario: Scenario, rng: np.random.Generator, count: int | None = None
) -> Demonstrations:
    """Generate the scenario's demonstrations by its ``demonstrations.generator``.

    ``reaching``: minimum-jerk Cartesian reaches; ``planner``: an arm's planned
    reaches (:func:`tpdrake.drake.planning.generate_planned_demonstrations`);
    ``push``: the pushing teacher in Drake. ``count`` overrides
    ``demonstrations.count``.

    Returns
    -------
    Demonstrations
        ``t`` (M,), ``positions`` (count, M, n_dof), ``task_params`` (count, Np).

    Raises
    ------
    DemonstrationError
        Fewer than 2 demonstrations asked for, or a teacher that failed.
    ScenarioError
        ``demonstrations.generator: none`` (no teacher: give demonstrations).
    """
    config = scenario.demonstrations
    if config.generator == "none":
        check_generator(scenario, source=f"scenario {scenario.name!r}")
    count = config.count if count is None else count
    if count < 2:
        raise DemonstrationError(f"need at least 2 demonstrations, asked for {count}")
    if config.generator == "reaching":
        return reaching_demonstrations(config, rng, count)
    if config.generator == "push":
        return generate_push_demonstrations(scenario, count, rng)
    return generate_planned_demonstrations(scenario, count, rng)
