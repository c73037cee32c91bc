"""Goal babbling (Rolf, Steil & Gienger 2010): grow the explored region outward, toward a target.

``frontier`` (:class:`FrontierStrategy`): steps from reached points toward
targets drawn in a target region (by default the demonstrated region grown by
``evaluation.extension``), each step growing after a success and shrinking
after a bad miss. Its steps are measured in widths of the demonstrated
region (:func:`demonstrated_widths`).
"""

import numpy as np

from tpdrake.numerics.exploration.base import (
    ExplorationContext,
    ExplorationError,
    TrialHistory,
    check_reachable,
    first_reachable,
)
from tpdrake.numerics.exploration.settings import DEFAULTS, StrategyConfig
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.linalg import squared_distances
from tpdrake.numerics.regions import Reachable, Region, demonstrated_region


def demonstrated_widths(region: Region) -> np.ndarray:
    """Mean width of the region's boxes per dimension, shape (Np,), zeros replaced.

    A dimension in which every box is flat takes the largest mean width (or
    1 when all are flat), so it still has a unit.
    """
    widths = region.widths.mean(axis=0)
    fallback = widths.max() if widths.max() > 0 else 1.0
    return np.where(widths > 0, widths, fallback)


class FrontierStrategy:
    """Grow the explored region outward from the demonstrated one, toward a target region.

    Goal babbling in the spirit of Rolf, Steil & Gienger (IEEE TAMD 2010) and
    SAGG-RIAC's region growth. *Anchors* are the task parameters reached with
    a small error: the demonstrations, then the measured task parameters of
    every accepted trial whose final-point error is at most ``miss_error``
    (kept if inside the target region). Each anchor has its own step.
    A proposal draws ``targets`` points uniformly in the target region; for
    each, the nearest anchor ``a`` (distances in widths of the demonstrated
    region per dimension) steps toward it by the anchor's step, or reaches it
    if it is closer than that; the first such point that lies inside the
    target region and that ``reachable`` accepts is proposed. A step that
    ``reachable`` rejects shrinks that anchor's step. After the trial, its
    anchor's step grows by ``grow`` if the trial landed within ``miss_error``
    (and the measured point becomes an anchor with that step) or shrinks by
    ``shrink`` after a bad miss or a rejected trial, within ``[min_step,
    max_step]``. Early proposals lie just beyond the demonstrated region;
    as anchors spread, the proposals cover the reachable target region.

    Parameters
    ----------
    demo_task_params : array, shape (P, Np)
        The first anchors.
    target : Region
        Where proposals may lie.
    scale : array, shape (Np,)
        Unit of the step per dimension [task-parameter units], e.g. the
        demonstrated region's widths.
    step, min_step, max_step : float
        Initial step and its bounds, in units of ``scale``.
    shrink, grow : float
        Step factors after a bad miss (in (0, 1]) and after a success (>= 1).
    miss_error : float
        Final-point error above which a trial misses badly [m].
    targets : int
        Target points drawn per proposal.
    reachable : callable, optional
        ``reachable(task_params (N, Np)) -> bool (N,)``.
    layout : TaskLayout
        Where the goal sits in the task parameters (for the trials' errors).
    """

    name = "frontier"

    def __init__(
        self,
        demo_task_params: np.ndarray,
        target: Region,
        scale: np.ndarray,
        *,
        step: float = DEFAULTS.frontier_step,
        min_step: float = DEFAULTS.frontier_min_step,
        max_step: float = DEFAULTS.frontier_max_step,
        shrink: float = DEFAULTS.frontier_shrink,
        grow: float = DEFAULTS.frontier_grow,
        miss_error: float = DEFAULTS.miss_error,
        targets: int = DEFAULTS.frontier_targets,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        if not 0 < min_step <= step <= max_step:
            raise ValueError("frontier needs 0 < min_step <= step <= max_step")
        if not (0 < shrink <= 1 and grow >= 1 and miss_error > 0 and targets >= 1):
            raise ValueError("frontier needs shrink in (0, 1], grow >= 1, miss_error > 0")
        demo_task_params = np.asarray(demo_task_params, dtype=float)
        self.scale = np.asarray(scale, dtype=float)
        if self.scale.shape != (target.n_params,) or not np.all(self.scale > 0):
            raise ValueError(f"scale must be {target.n_params} positive widths")
        inside = target.contains(demo_task_params)
        if not inside.any():
            raise ExplorationError(
                "frontier: no demonstration lies in the target region; give a region "
                "(exploration.region) that holds the demonstrated one"
            )
        self.target = target
        self.min_step, self.max_step = float(min_step), float(max_step)
        self.shrink, self.grow = float(shrink), float(grow)
        self.miss_error = float(miss_error)
        self.n_targets = int(targets)
        self.reachable = reachable
        self._anchors = demo_task_params[inside].copy()
        self._steps = np.full(self._anchors.shape[0], float(step))
        self._pending: tuple[np.ndarray, int] | None = None
        self.history = TrialHistory(layout)

    @property
    def anchors(self) -> np.ndarray:
        """Reached task parameters the steps start from, shape (A, Np) (a copy)."""
        return self._anchors.copy()

    @property
    def steps(self) -> np.ndarray:
        """Step of every anchor [widths of ``scale``], shape (A,) (a copy)."""
        return self._steps.copy()

    @property
    def pending_anchor(self) -> int | None:
        """Index of the anchor the last proposal stepped from (None once it is observed)."""
        return None if self._pending is None else self._pending[1]

    def _nearest_anchor(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of the nearest anchor and its scaled distance for each point (N, Np)."""
        squared = squared_distances(points / self.scale, self._anchors / self.scale)
        nearest = np.argmin(squared, axis=1)
        return nearest, np.sqrt(squared[np.arange(points.shape[0]), nearest])

    def _shrink(self, anchor: int) -> None:
        self._steps[anchor] = max(self.min_step, self._steps[anchor] * self.shrink)

    def candidates(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step toward each of ``targets`` uniform target points.

        Returns
        -------
        points : array, shape (T', Np)
            The steps that stay inside the target region, in draw order.
        anchors : array of int, shape (T',)
            The anchor each step starts from.
        stepped : array of bool, shape (T',)
            False where the target itself was within the step (proposed as is).
        """
        goals = self.target.sample_uniform(self.n_targets, rng)
        nearest, distances = self._nearest_anchor(goals)
        steps = self._steps[nearest]
        stepped = distances > steps
        fraction = np.where(stepped, steps / np.maximum(distances, 1e-300), 1.0)
        start = self._anchors[nearest]
        points = start + fraction[:, None] * (goals - start)
        keep = self.target.contains(points)
        return points[keep], nearest[keep], stepped[keep]

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        points, anchors, stepped = self.candidates(rng)
        chosen = None
        if self.reachable is None:
            chosen = 0 if points.shape[0] else None
        else:
            start, chunk = 0, 1
            while start < points.shape[0]:
                stop = min(points.shape[0], start + chunk)
                accepted = check_reachable(self.reachable, points[start:stop])
                # A step into what the robot cannot reach: shorter steps from that anchor.
                for anchor in np.unique(anchors[start:stop][~accepted & stepped[start:stop]]):
                    self._shrink(int(anchor))
                if accepted.any():
                    chosen = start + int(np.argmax(accepted))
                    break
                start, chunk = stop, 4 * chunk
        if chosen is None:
            # No step is usable: propose a reached point again (an anchor the robot reaches).
            order = rng.permutation(self._anchors.shape[0])
            index = first_reachable(self._anchors[order], self.reachable)
            if index is None:
                raise ExplorationError(
                    "frontier: no step and no reached point is reachable; raise "
                    "exploration.strategies.frontier_targets or check the reachability test"
                )
            query, anchor = self._anchors[order[index]].copy(), int(order[index])
        else:
            query, anchor = points[chosen], int(anchors[chosen])
        self._pending = (query.copy(), anchor)
        return query

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        self.history.add(query, measured, accepted)
        query = self.history.queries[-1]
        if self._pending is not None and np.array_equal(self._pending[0], query):
            anchor = self._pending[1]
        else:
            anchor = int(self._nearest_anchor(query[None])[0][0])
        self._pending = None
        if accepted and self.history.errors[-1] <= self.miss_error:
            self._steps[anchor] = min(self.max_step, self._steps[anchor] * self.grow)
            reached = self.history.measured[-1]
            if self.target.contains(reached[None])[0]:
                self._anchors = np.vstack([self._anchors, reached])
                self._steps = np.append(self._steps, self._steps[anchor])
        else:
            self._shrink(anchor)

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "FrontierStrategy":
        """The strategy toward ``context.region``, or the demonstrated region grown by
        ``context.extension``; steps in widths of the demonstrated region."""
        demonstrated = demonstrated_region(context.demo_task_params, context.query_mixture)
        target = (
            context.region if context.region is not None else demonstrated.grow(context.extension)
        )
        return cls(
            context.demo_task_params,
            target,
            demonstrated_widths(demonstrated),
            step=settings.frontier_step,
            min_step=settings.frontier_min_step,
            max_step=settings.frontier_max_step,
            shrink=settings.frontier_shrink,
            grow=settings.frontier_grow,
            miss_error=settings.miss_error,
            targets=settings.frontier_targets,
            reachable=context.reachable,
            layout=context.layout,
        )
