"""SAGG-RIAC (Baranes & Oudeyer 2013): explore the task region's cells where competence improves.

``learning_progress`` (:class:`LearningProgressStrategy`): cells of the task
region split as trials arrive; a cell is picked by its competence progress;
the query is drawn inside it.
"""

from dataclasses import dataclass

import numpy as np

from tpdrake.numerics.exploration.base import (
    ExplorationContext,
    ExplorationError,
    TrialHistory,
    first_reachable,
)
from tpdrake.numerics.exploration.settings import DEFAULTS, StrategyConfig
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.regions import Reachable


@dataclass
class Cell:
    """A cell of :class:`LearningProgressStrategy`: a box and the trials aimed into it.

    Attributes
    ----------
    lower, upper : array, shape (Np,)
        Corners of the box.
    trials : list of int
        Indices of the trials whose query lies in the box, in arrival order.
    """

    lower: np.ndarray
    upper: np.ndarray
    trials: list[int]

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Whether each point of X (N, Np) lies in the (closed) box, shape (N,)."""
        return np.all((X >= self.lower) & (X <= self.upper), axis=1)


class LearningProgressStrategy:
    """SAGG-RIAC: explore the cells of the task region where competence improves fastest.

    The region (the demonstrated task parameters' bounding box grown by
    ``margin`` of its width on every side) is tiled by cells, initially one.
    A trial belongs to the cell holding its query (clipped into the region).
    A cell holding more than ``capacity`` trials splits in two along its
    widest dimension (in widths of the region) at the median of its trials'
    queries; each half keeps its trials. A cell's progress is
    ``|mean error of the older half - mean error of the newer half|`` over
    its last ``window`` trials (0 with fewer than two). A proposal picks a
    cell with probability ``(1 - random_share) softmax(progress / (temperature
    max progress)) + random_share / n_cells`` (uniform when no cell has
    progressed), then the first of ``draws`` samples of the demonstrated
    distribution inside that cell that ``reachable`` accepts; with none
    inside, the first reachable of ``draws`` uniform samples in the cell.
    Baranes & Oudeyer, Robotics and Autonomous Systems 61 (2013).

    Parameters
    ----------
    mixture : GaussianMixture
        The demonstrated distribution, dimension Np.
    demo_task_params : array, shape (P, Np)
    capacity, window : int
    random_share, temperature, margin : float
    draws : int
    reachable : callable, optional
        ``reachable(task_params (N, Np)) -> bool (N,)``.
    layout : TaskLayout
        Where the goal sits in the task parameters (for the trials' errors).
    """

    name = "learning_progress"

    def __init__(
        self,
        mixture: GaussianMixture,
        demo_task_params: np.ndarray,
        *,
        capacity: int = DEFAULTS.cell_capacity,
        window: int = DEFAULTS.progress_window,
        random_share: float = DEFAULTS.random_share,
        temperature: float = DEFAULTS.progress_temperature,
        margin: float = DEFAULTS.cell_margin,
        draws: int = DEFAULTS.cell_draws,
        reachable: Reachable | None = None,
        layout: TaskLayout,
    ):
        if capacity < 2 or window < 2 or draws < 1:
            raise ValueError("learning progress needs capacity >= 2, window >= 2 and draws >= 1")
        if not (0 <= random_share <= 1 and temperature > 0 and margin >= 0):
            raise ValueError("learning progress needs random_share in [0, 1], temperature > 0")
        demo_task_params = np.asarray(demo_task_params, dtype=float)
        self.mixture = mixture
        self.capacity = int(capacity)
        self.window = int(window)
        self.random_share = float(random_share)
        self.temperature = float(temperature)
        self.draws = int(draws)
        self.reachable = reachable
        lower, upper = demo_task_params.min(axis=0), demo_task_params.max(axis=0)
        width = upper - lower
        self.lower, self.upper = lower - margin * width, upper + margin * width
        self.scale = np.where(width > 0, width, 1.0)
        self.cells = [Cell(self.lower.copy(), self.upper.copy(), [])]
        self.history = TrialHistory(layout)

    def _cell_of(self, point: np.ndarray) -> int:
        point = np.clip(point, self.lower, self.upper)[None]
        for index, cell in enumerate(self.cells):
            if cell.contains(point)[0]:
                return index
        raise AssertionError("the cells tile the region")  # pragma: no cover

    def progress(self) -> np.ndarray:
        """Competence progress of every cell [m], shape (n_cells,)."""
        values = np.zeros(len(self.cells))
        for index, cell in enumerate(self.cells):
            recent = self.history.errors[cell.trials[-self.window :]]
            if recent.size >= 2:
                half = recent.size // 2
                values[index] = abs(recent[:half].mean() - recent[half:].mean())
        return values

    def cell_probabilities(self) -> np.ndarray:
        """Probability of picking each cell at the next proposal, shape (n_cells,)."""
        progress = self.progress()
        n_cells = progress.size
        if progress.max() > 0:
            logits = progress / (self.temperature * progress.max())
            softmax = np.exp(logits - logits.max())
            softmax /= softmax.sum()
        else:
            softmax = np.full(n_cells, 1.0 / n_cells)
        return (1.0 - self.random_share) * softmax + self.random_share / n_cells

    def propose(self, rng: np.random.Generator) -> np.ndarray:
        cell = self.cells[int(rng.choice(len(self.cells), p=self.cell_probabilities()))]
        draws = self.mixture.sample(self.draws, rng)
        uniform = rng.uniform(cell.lower, cell.upper, size=(self.draws, cell.lower.size))
        in_region = np.all((draws >= self.lower) & (draws <= self.upper), axis=1)
        # The cell's share of the demonstrated distribution, else uniform in the cell,
        # else (nothing reachable in the cell) anywhere in the region.
        for points in (draws[cell.contains(draws)], uniform, draws[in_region]):
            chosen = first_reachable(points, self.reachable)
            if chosen is not None:
                return points[chosen]
        raise ExplorationError(
            f"learning_progress: none of {2 * self.draws} draws is reachable; raise "
            "exploration.strategies.cell_draws or check the reachability test"
        )

    def _split(self, index: int) -> None:
        cell = self.cells[index]
        queries = self.history.queries[cell.trials]
        dim = int(np.argmax((cell.upper - cell.lower) / self.scale))
        cut = float(np.median(queries[:, dim]))
        if not cell.lower[dim] < cut < cell.upper[dim]:
            cut = 0.5 * (cell.lower[dim] + cell.upper[dim])
        low_upper, high_lower = cell.upper.copy(), cell.lower.copy()
        low_upper[dim] = high_lower[dim] = cut
        below = np.clip(queries, self.lower, self.upper)[:, dim] <= cut
        trials = np.asarray(cell.trials)
        self.cells[index : index + 1] = [
            Cell(cell.lower.copy(), low_upper, trials[below].tolist()),
            Cell(high_lower, cell.upper.copy(), trials[~below].tolist()),
        ]

    def observe(self, query: np.ndarray, measured: np.ndarray, accepted: bool) -> None:
        self.history.add(query, measured, accepted)
        index = self._cell_of(self.history.queries[-1])
        self.cells[index].trials.append(len(self.history) - 1)
        if len(self.cells[index].trials) > self.capacity:
            self._split(index)

    @classmethod
    def from_context(
        cls, context: ExplorationContext, settings: StrategyConfig
    ) -> "LearningProgressStrategy":
        """The strategy over the demonstrated box with the cell settings of ``settings``."""
        return cls(
            context.query_mixture,
            context.demo_task_params,
            capacity=settings.cell_capacity,
            window=settings.progress_window,
            random_share=settings.random_share,
            temperature=settings.progress_temperature,
            margin=settings.cell_margin,
            draws=settings.cell_draws,
            reachable=context.reachable,
            layout=context.layout,
        )
