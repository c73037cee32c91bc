"""Regions of task-parameter space: unions of axis-aligned boxes.

The *demonstrated region* is the union of one box per cluster of the
demonstrated task parameters: each demonstration is assigned to its most
likely component of the query mixture (the GMM queries are sampled from), and
a component's box spans its demonstrations (one box for the reaching task;
one per side of the pillar for the WAM). :meth:`Region.grow` pushes every
side of every box out by a fraction of that box's width (the extended test
region, and the target region of the ``frontier`` strategy);
:meth:`Region.contains` splits test queries into inside and outside;
:meth:`Region.sample` draws uniformly over the union, optionally keeping only
the task parameters a ``reachable`` callable accepts.

No Drake imports here: reachability (for the WAM, Drake's IK) comes in as a
callable ``reachable(task_params (N, Np)) -> bool (N,)``.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tpdrake.errors import UserError
from tpdrake.numerics.gmm import GaussianMixture

Reachable = Callable[[np.ndarray], np.ndarray]
"""``reachable(task_params (N, Np)) -> bool (N,)``: which task parameters the robot can reach."""


class RegionError(UserError, ValueError):
    """A region that cannot be built or sampled (the message says what to change)."""


@dataclass(frozen=True, eq=False)
class Region:
    """A union of closed axis-aligned boxes in task-parameter space.

    Parameters
    ----------
    boxes : array, shape (B, 2, Np)
        ``boxes[b, 0]`` is the lower corner of box ``b``, ``boxes[b, 1]`` its
        upper corner (``lower <= upper``; a zero width is allowed). Stored as
        a read-only copy.

    Raises
    ------
    RegionError
        Wrong shape, non-finite corners, or a lower corner above the upper one.
    """

    boxes: np.ndarray

    def __post_init__(self) -> None:
        boxes = np.array(self.boxes, dtype=float)
        if boxes.ndim != 3 or boxes.shape[0] < 1 or boxes.shape[1] != 2 or boxes.shape[2] < 1:
            raise RegionError(f"region boxes must have shape (B, 2, Np), got {boxes.shape}")
        if not np.all(np.isfinite(boxes)):
            raise RegionError("region boxes contain NaN or inf")
        if np.any(boxes[:, 0] > boxes[:, 1]):
            raise RegionError("region boxes need lower corner <= upper corner in every dimension")
        boxes.flags.writeable = False
        object.__setattr__(self, "boxes", boxes)

    @property
    def n_boxes(self) -> int:
        """Number of boxes ``B``."""
        return self.boxes.shape[0]

    @property
    def n_params(self) -> int:
        """Dimension ``Np`` of the task parameters."""
        return self.boxes.shape[2]

    @property
    def lower(self) -> np.ndarray:
        """Lower corners, shape (B, Np)."""
        return self.boxes[:, 0]

    @property
    def upper(self) -> np.ndarray:
        """Upper corners, shape (B, Np)."""
        return self.boxes[:, 1]

    @property
    def widths(self) -> np.ndarray:
        """Edge lengths of every box, shape (B, Np)."""
        return self.boxes[:, 1] - self.boxes[:, 0]

    @property
    def volumes(self) -> np.ndarray:
        """Volume of every box, shape (B,) (overlaps counted in each box)."""
        return np.prod(self.widths, axis=1)

    @property
    def bounds(self) -> np.ndarray:
        """The bounding box of the union, shape (2, Np): lower and upper corner."""
        return np.stack([self.lower.min(axis=0), self.upper.max(axis=0)])

    def _check_points(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_params:
            raise ValueError(f"points must have shape (N, {self.n_params}), got {X.shape}")
        return X

    def box_membership(self, X: np.ndarray) -> np.ndarray:
        """Which boxes hold each point (closed boxes: the boundary is inside).

        Parameters
        ----------
        X : array, shape (N, Np)

        Returns
        -------
        inside : array of bool, shape (N, B)
        """
        X = self._check_points(X)
        above = X[:, None, :] >= self.lower[None, :, :]
        below = X[:, None, :] <= self.upper[None, :, :]
        return np.all(above & below, axis=2)

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Whether each point lies in the union of the boxes (boundary included).

        Parameters
        ----------
        X : array, shape (N, Np)

        Returns
        -------
        inside : array of bool, shape (N,)
        """
        return self.box_membership(X).any(axis=1)

    def grow(self, fraction: float) -> "Region":
        """Every box pushed out by ``fraction`` of its own width on every side.

        A box of width ``w`` along a dimension becomes ``(1 + 2 fraction) w``
        wide there, with the same centre (``fraction = 0.5``: twice as wide).
        Growth is per box, so grown boxes may overlap.

        Parameters
        ----------
        fraction : float
            >= 0.
        """
        if not fraction >= 0:
            raise RegionError(f"region growth must be >= 0, got {fraction}")
        margin = fraction * self.widths
        return Region(np.stack([self.lower - margin, self.upper + margin], axis=1))

    def sample_uniform(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points uniform over the union of the boxes (overlaps not counted twice).

        A box is picked with probability proportional to its volume (all
        equally if every box is flat), a point drawn uniformly in it, and kept
        with probability ``1 / (number of boxes holding it)``.

        Returns
        -------
        samples : array, shape (n, Np)
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        volumes = self.volumes
        weights = volumes / volumes.sum() if volumes.sum() > 0 else np.full(self.n_boxes, 1.0)
        weights = weights / weights.sum()
        kept: list[np.ndarray] = []
        have = 0
        while have < n:
            need = int(n) - have
            boxes = rng.choice(self.n_boxes, size=need, p=weights)
            points = rng.uniform(self.lower[boxes], self.upper[boxes])
            if self.n_boxes > 1:
                holders = self.box_membership(points).sum(axis=1)
                points = points[rng.random(need) * holders < 1.0]
            kept.append(points)
            have += points.shape[0]
        return np.concatenate(kept)[:n] if kept else np.empty((0, self.n_params))

    def sample(
        self,
        n: int,
        rng: np.random.Generator,
        reachable: Reachable | None = None,
        max_tries: int | None = None,
    ) -> tuple[np.ndarray, int]:
        """``n`` points uniform over the union, keeping only those ``reachable`` accepts.

        Candidates are drawn with :meth:`sample_uniform` in rounds of exactly
        the number still needed, so ``reachable`` (possibly costly, e.g. IK)
        never sees a surplus candidate.

        Parameters
        ----------
        n : int
            Number of samples.
        rng : numpy.random.Generator
        reachable : callable, optional
            ``reachable(task_params (N, Np)) -> bool (N,)``; None keeps all.
        max_tries : int, optional
            Most candidates given to ``reachable`` (default ``100 n``).

        Returns
        -------
        samples : array, shape (n, Np)
            Uniform over the reachable part of the region, in draw order.
        dropped : int
            Candidates ``reachable`` rejected.

        Raises
        ------
        RegionError
            Fewer than ``n`` reachable points within ``max_tries`` candidates.
        """
        if reachable is None:
            return self.sample_uniform(n, rng), 0
        limit = 100 * int(n) if max_tries is None else int(max_tries)
        kept: list[np.ndarray] = []
        have = tried = 0
        while have < n:
            need = min(int(n) - have, limit - tried)
            if need <= 0:
                raise RegionError(
                    f"only {have} of {n} region samples are reachable after {tried} candidates: "
                    "shrink the region (e.g. evaluation.extension) or allow more tries"
                )
            candidates = self.sample_uniform(need, rng)
            accepted = np.asarray(reachable(candidates), dtype=bool).reshape(-1)
            if accepted.shape != (need,):
                raise ValueError(f"reachable returned shape {accepted.shape}, expected ({need},)")
            kept.append(candidates[accepted])
            have += int(accepted.sum())
            tried += need
        samples = np.concatenate(kept) if kept else np.empty((0, self.n_params))
        return samples, tried - have


def assign_components(task_params: np.ndarray, mixture: GaussianMixture) -> np.ndarray:
    """Most likely component of the mixture for each task-parameter vector.

    Parameters
    ----------
    task_params : array, shape (P, Np)
    mixture : GaussianMixture
        Over the task parameters (dimension Np).

    Returns
    -------
    labels : array of int, shape (P,)
    """
    return np.argmax(mixture.log_component_densities(task_params), axis=1)


def demonstrated_region(task_params: np.ndarray, mixture: GaussianMixture) -> Region:
    """The union of per-cluster boxes spanning the demonstrated task parameters.

    Each demonstration goes to its most likely component of ``mixture`` (the
    query mixture); every component holding at least one demonstration gives
    the box from the smallest to the largest of its demonstrations' values in
    each dimension. Boxes come in component order.

    Parameters
    ----------
    task_params : array, shape (P, Np)
        Task parameters of the demonstrations.
    mixture : GaussianMixture
        GMM over the demonstrated task parameters.

    Returns
    -------
    region : Region
        One box per populated component.
    """
    task_params = np.asarray(task_params, dtype=float)
    if task_params.ndim != 2 or task_params.shape[0] < 1:
        raise RegionError(f"task parameters must have shape (P, Np), got {task_params.shape}")
    if mixture.n_features != task_params.shape[1]:
        raise RegionError(
            f"the mixture has {mixture.n_features} dimensions, the task parameters "
            f"{task_params.shape[1]}"
        )
    labels = assign_components(task_params, mixture)
    boxes = [
        np.stack([task_params[labels == k].min(axis=0), task_params[labels == k].max(axis=0)])
        for k in range(mixture.n_components)
        if np.any(labels == k)
    ]
    return Region(np.stack(boxes))
