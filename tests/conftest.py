"""Shared fixtures: the paper's reaching scenario and demonstrations, a tiny WAM run."""

import numpy as np
import pytest

from tpdrake.config import Scenario, load_scenario
from tpdrake.learner import reaching_demonstrations
from tpdrake.numerics.demonstrations import Demonstrations


@pytest.fixture
def reaching_scenario() -> Scenario:
    """The paper's reaching scenario, ``reaching-paper`` (a fresh, mutable copy for each test).

    The learner's tests spell out the paper's three steps: queries from the
    demonstrated distribution, the demonstrations' rows with their recorded task
    parameters, the attractor extrapolated to the motion's end. A test of
    another choice sets it on this scenario.
    """
    return load_scenario("reaching-paper")


@pytest.fixture(scope="session")
def reaching_demos() -> Demonstrations:
    """The reaching scenarios' 12 demonstrations for seed 0 (immutable, shared): the same
    in ``reaching`` and ``reaching-paper``."""
    scenario = load_scenario("reaching-paper")
    return reaching_demonstrations(scenario.demonstrations, np.random.default_rng(0))


@pytest.fixture(scope="session")
def wam_run() -> dict:
    """A tiny WAM campaign run (run 0, seed 0, 2 trials, 1 test query), as
    :func:`tpdrake.campaign.run.execute_run` returns it: its step-3 model and record."""
    from tpdrake.campaign.run import RunSpec, execute_run

    return execute_run(RunSpec(load_scenario("wam"), 0, 0, 2, 1))
