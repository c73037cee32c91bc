"""The paper's sampler: every exploration query drawn from the demonstrated distribution."""

import numpy as np

from tpdrake.numerics.exploration.base import ExplorationContext
from tpdrake.numerics.exploration.settings import StrategyConfig
from tpdrake.numerics.gmm import GaussianMixture


class DemonstratedStrategy:
    """The paper's strategy: every query drawn from the demonstrated distribution."""

    name = "demonstrated"

    def __init__(self, mixture: GaussianMixture):
        self.mixture = mixture

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        return self.mixture.sample(1, rng)[0]

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        """The paper's sampler does not adapt."""

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "DemonstratedStrategy":
        """The sampler of ``context.query_mixture`` (it has no settings)."""
        return cls(context.query_mixture)
