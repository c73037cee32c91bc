"""The built-in strategies by name: the one table that names, validation and make_strategy read."""

from tpdrake.numerics.exploration.base import BuiltinStrategy, ExplorationContext, ExplorationError
from tpdrake.numerics.exploration.candidates import (
    LeastExploredStrategy,
    MaxErrorStrategy,
    UncertaintyStrategy,
)
from tpdrake.numerics.exploration.demonstrated import DemonstratedStrategy
from tpdrake.numerics.exploration.frontier import FrontierStrategy
from tpdrake.numerics.exploration.learning_progress import LearningProgressStrategy
from tpdrake.numerics.exploration.settings import StrategyConfig

STRATEGIES: dict[str, type[BuiltinStrategy]] = {
    strategy.name: strategy
    for strategy in (
        DemonstratedStrategy,
        LeastExploredStrategy,
        MaxErrorStrategy,
        UncertaintyStrategy,
        LearningProgressStrategy,
        FrontierStrategy,
    )
}
"""Every built-in strategy class by its ``name`` (``exploration.strategy``)."""

STRATEGY_NAMES = tuple(STRATEGIES)
"""Names of the built-in strategies, the paper's first."""


def make_strategy(
    name: str, context: ExplorationContext, settings: StrategyConfig
) -> BuiltinStrategy:
    """The built-in strategy ``name`` for ``context`` with ``settings``.

    Parameters
    ----------
    name : str
        One of :data:`STRATEGY_NAMES`.
    context : ExplorationContext
        What the learner knows when exploration starts.
    settings : StrategyConfig
        The strategies' settings (``exploration.strategies``).

    Raises
    ------
    ExplorationError
        Unknown name (the message lists the known ones).
    """
    try:
        strategy = STRATEGIES[name]
    except KeyError:
        raise ExplorationError(
            f"unknown exploration strategy {name!r}; use one of {', '.join(STRATEGY_NAMES)}"
        ) from None
    return strategy.from_context(context, settings)
