"""Where to explore next: the query strategies of step 2 (paper II-D and footnote 1).

The paper samples every exploration query from the distribution of the
demonstrated task parameters (:class:`DemonstratedStrategy`, the default of
``diagrams/*.yaml``). Its discussion names the next step: let the robot
choose the most useful task parameters, "samplings directed to areas showing
the least exploration, to areas of highest reproduction errors, or to areas
where the learning curve is the fastest", and use the model's covariance. A
strategy is any object with (:class:`QueryStrategy`)

- ``propose(rng) -> task_params (Np,)``: the next query, and
- ``observe(query, measured, accepted)``: what that trial achieved (the
  measured task parameters (Np,); ``accepted`` is False for a trial left out
  of the dataset, e.g. one that touched the obstacle).

Built-in strategies (``exploration.strategy``; settings in
``exploration.strategies``, :class:`StrategyConfig`), one module per family:

- ``demonstrated`` (:mod:`.demonstrated`): the paper's sampler.
- ``least_explored``, ``max_error``, ``uncertainty`` (:mod:`.candidates`):
  the best of candidates drawn from the demonstrated distribution, scored by
  distance to the explored points, by the errors of the nearest past trials,
  or by the elitist regression's predictive covariance.
- ``learning_progress`` (:mod:`.learning_progress`): SAGG-RIAC cells picked by
  their competence progress.
- ``frontier`` (:mod:`.frontier`): goal babbling outward from the
  demonstrated region toward a target region.

Every built-in strategy but ``demonstrated`` never proposes task parameters
that ``reachable`` rejects. :mod:`.base` holds what they share,
:mod:`.registry` the table of names: :func:`make_strategy` builds a strategy
by name from an :class:`ExplorationContext` (what the learner knows,
:func:`tpdrake.learner.exploration_context` fills it in from a scenario) and
a :class:`StrategyConfig`; a user passes their own object to
:func:`tpdrake.learner.learn` as ``strategy=``.

No Drake imports here: reachability (for the WAM, Drake's IK) comes in as a
callable.
"""

from tpdrake.numerics.exploration.base import (
    BuiltinStrategy,
    ExplorationContext,
    ExplorationError,
    QueryStrategy,
    TrialHistory,
    central_samples,
    first_reachable,
)
from tpdrake.numerics.exploration.candidates import (
    CANDIDATE_ROUNDS,
    CandidateStrategy,
    LeastExploredStrategy,
    MaxErrorStrategy,
    UncertaintyStrategy,
)
from tpdrake.numerics.exploration.demonstrated import DemonstratedStrategy
from tpdrake.numerics.exploration.frontier import FrontierStrategy, demonstrated_widths
from tpdrake.numerics.exploration.learning_progress import Cell, LearningProgressStrategy
from tpdrake.numerics.exploration.registry import STRATEGIES, STRATEGY_NAMES, make_strategy
from tpdrake.numerics.exploration.settings import StrategyConfig

__all__ = [
    "CANDIDATE_ROUNDS",
    "STRATEGIES",
    "STRATEGY_NAMES",
    "BuiltinStrategy",
    "CandidateStrategy",
    "Cell",
    "DemonstratedStrategy",
    "ExplorationContext",
    "ExplorationError",
    "FrontierStrategy",
    "LearningProgressStrategy",
    "LeastExploredStrategy",
    "MaxErrorStrategy",
    "QueryStrategy",
    "StrategyConfig",
    "TrialHistory",
    "UncertaintyStrategy",
    "central_samples",
    "demonstrated_widths",
    "first_reachable",
    "make_strategy",
]
