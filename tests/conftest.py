"""Shared fixtures: the built-in reaching scenario and a small demonstration set from it."""

import numpy as np
import pytest

from tpdrake.config import Scenario, load_scenario
from tpdrake.learner import reaching_demonstrations
from tpdrake.numerics.demonstrations import Demonstrations


@pytest.fixture
def reaching_scenario() -> Scenario:
    """The built-in reaching scenario (a fresh, mutable copy for each test)."""
    return load_scenario("reaching")


@pytest.fixture(scope="session")
def reaching_demos() -> Demonstrations:
    """The reaching scenario's 12 demonstrations for seed 0 (immutable, shared)."""
    scenario = load_scenario("reaching")
    return reaching_demonstrations(scenario.demonstrations, np.random.default_rng(0))
