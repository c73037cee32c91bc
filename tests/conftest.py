"""Shared fixtures: the built-in reaching scenario and a small demonstration set from it."""

import numpy as np
import pytest

from tpdrake.demonstrations import Demonstrations, generate_reaching
from tpdrake.scenario import Scenario, load_scenario


@pytest.fixture
def reaching_scenario() -> Scenario:
    """The built-in reaching scenario (a fresh, mutable copy for each test)."""
    return load_scenario("reaching")


@pytest.fixture(scope="session")
def reaching_demos() -> Demonstrations:
    """The reaching scenario's 12 demonstrations for seed 0 (immutable, shared)."""
    scenario = load_scenario("reaching")
    config = scenario.demonstrations
    ranges = config.reaching
    return generate_reaching(
        config.count,
        config.n_samples,
        config.dt,
        ranges.start_low,
        ranges.start_high,
        ranges.end_low,
        ranges.end_high,
        ranges.lift_gain,
        np.random.default_rng(0),
    )
