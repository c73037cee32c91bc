"""The demonstrations of a scenario, from the teacher its ``demonstrations.generator`` names.

Three teachers: minimum-jerk Cartesian reaches
(:func:`tpdrake.learner.reaching_demonstrations`, numpy), the WAM
reaches planned with Drake (:func:`tpdrake.drake.planning.generate_wam_demonstrations`)
and the pushing teacher simulated in Drake
(:func:`tpdrake.drake.pushing.generate_push_demonstrations`). The choice lives
on the Drake side, above both Drake teachers, because two of the three need
Drake; :mod:`tpdrake.numerics.demonstrations` loads none.
"""

import numpy as np

from tpdrake.config import Scenario
from tpdrake.drake.planning import generate_wam_demonstrations
from tpdrake.drake.pushing import generate_push_demonstrations
from tpdrake.learner import reaching_demonstrations
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations


def make_demonstrations(
    scenario: Scenario, rng: np.random.Generator, count: int | None = None
) -> Demonstrations:
    """Generate the scenario's demonstrations by its ``demonstrations.generator``.

    ``reaching``: minimum-jerk Cartesian reaches; ``wam``: planned
    (:func:`tpdrake.drake.planning.generate_wam_demonstrations`); ``push``: the
    pushing teacher in Drake. ``count`` overrides ``demonstrations.count``.

    Returns
    -------
    Demonstrations
        ``t`` (M,), ``positions`` (count, M, n_dof), ``task_params`` (count, Np).

    Raises
    ------
    DemonstrationError
        Fewer than 2 demonstrations asked for, or a teacher that failed.
    """
    config = scenario.demonstrations
    count = config.count if count is None else count
    if count < 2:
        raise DemonstrationError(f"need at least 2 demonstrations, asked for {count}")
    if config.generator == "reaching":
        return reaching_demonstrations(config, rng, count)
    if config.generator == "push":
        return generate_push_demonstrations(scenario, count, rng)
    return generate_wam_demonstrations(scenario, count, rng)
