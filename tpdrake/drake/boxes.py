"""Corners of the scenario's box obstacles, for what draws them (recordings, paths plots).

Plain numpy on :class:`~tpdrake.config.BoxObstacle`: no Drake is
loaded, so the campaign's plots use it without starting pydrake.
"""

import numpy as np

from tpdrake.config import BoxObstacle

BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
"""The six faces as indices of :func:`box_corners`, each corner list going round the face."""


def box_corners(obstacle: BoxObstacle) -> np.ndarray:
    """The eight corners (8, 3) of an axis-aligned box obstacle in the world [m].

    Corner ``k`` lies on the positive side of x, y, z where bits 0, 1, 2 of
    ``k`` are set.
    """
    center = np.asarray(obstacle.center, dtype=float)
    half = 0.5 * np.asarray(obstacle.size, dtype=float)
    signs = np.array(
        [[1 if k & 1 else -1, 1 if k & 2 else -1, 1 if k & 4 else -1] for k in range(8)]
    )
    return center + half * signs


def box_faces(obstacle: BoxObstacle) -> np.ndarray:
    """The six faces (6, 4, 3) of an axis-aligned box obstacle, corners in the world [m]."""
    return box_corners(obstacle)[np.array(BOX_FACES)]
