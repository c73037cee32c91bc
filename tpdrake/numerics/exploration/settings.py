"""Settings of the built-in exploration strategies (``exploration.strategies`` of a scenario).

A plain dataclass, so the scenario schema embeds it and pydrake's
``yaml_load_typed`` loads it (unknown keys fail); the strategies read it in
their ``from_context`` and check their own values.
"""

from dataclasses import dataclass


@dataclass
class StrategyConfig:
    """Settings of the active-exploration strategies (:mod:`tpdrake.numerics.exploration`)."""

    # Candidates drawn from the demonstrated distribution per proposal
    # (least_explored, max_error, uncertainty); the best-scoring one that
    # `reachable` accepts is proposed. Few candidates keep the proposals spread
    # over the distribution: with many, the best score sits on the edge of the
    # coverage ellipsoid.
    candidates: int = 10
    # Candidates are kept only inside the ellipsoid holding this probability
    # mass of their component of the demonstrated distribution, in (0, 1]
    # (1: no limit); far-tail queries extrapolate the regression and miss
    # widely (least_explored, max_error, uncertainty).
    candidate_coverage: float = 0.95
    # Nearest past trials whose mean final-point error predicts a candidate's
    # error (max_error; with fewer trials it proposes the least explored one).
    neighbours: int = 3
    # Trials a cell holds before it splits in two, along its widest dimension
    # at the trials' median (learning_progress).
    cell_capacity: int = 8
    # Recent trials of a cell whose older and newer halves are compared: the
    # progress is |mean error (older) - mean error (newer)| [m] (learning_progress).
    progress_window: int = 8
    # Share of picks of a uniformly random cell instead of one by progress,
    # in [0, 1] (learning_progress).
    random_share: float = 0.2
    # Softmax temperature over the cells' progress, relative to the largest
    # progress (dimensionless, > 0; smaller: greedier) (learning_progress).
    progress_temperature: float = 0.25
    # Growth of the demonstrated task parameters' bounding box the cells tile,
    # on every side, as a fraction of its width per dimension (learning_progress).
    cell_margin: float = 0.1
    # Draws of the demonstrated distribution per proposal, the first inside
    # the picked cell taken; none inside: uniform in the cell (learning_progress).
    cell_draws: int = 200
    # Initial step from a reached point toward a target, in widths of the
    # demonstrated region per dimension (frontier; its target region is the
    # demonstrated region grown by evaluation.extension).
    frontier_step: float = 0.25
    # Smallest step after shrinking [demonstrated widths] (frontier).
    frontier_min_step: float = 0.02
    # Largest step after growing [demonstrated widths] (frontier).
    frontier_max_step: float = 1.0
    # Factor on an anchor's step after a bad miss, a contact or an unreachable
    # proposal, in (0, 1] (frontier).
    frontier_shrink: float = 0.5
    # Factor on an anchor's step after a trial within miss_error, >= 1 (frontier).
    frontier_grow: float = 1.5
    # Final-point error above which a trial misses badly [m] (frontier); a
    # trial within it adds its measured point to the reached ones.
    miss_error: float = 0.05
    # Targets drawn in the target region per proposal; each gives one step
    # from its nearest reached point, the first reachable one is proposed (frontier).
    frontier_targets: int = 20


DEFAULTS = StrategyConfig()
"""The default settings: the strategies' keyword defaults are read from it once, when defined."""
