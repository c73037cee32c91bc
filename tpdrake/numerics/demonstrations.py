"""The demonstrations dataset: validation, NPZ load/save, and the reaching generator.

A demonstration set is ``t`` (M,) uniform sample times [s], ``positions``
(P, M, n_dof) sampled joint (or Cartesian) positions and ``task_params``
(P, Np) the task parameters of each demonstration. Users bring their own
recorded demonstrations as an ``.npz`` with exactly these three arrays.

The arm planner needs Drake and lives in :mod:`tpdrake.drake.planning`.
"""

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from tpdrake.errors import UserError
from tpdrake.files import read_npz, save_npz_atomic

REQUIRED_ARRAYS = ("t", "positions", "task_params")


class DemonstrationError(UserError, ValueError):
    """Demonstrations that cannot be used (the message says why and what to do)."""


def _real_array(name: str, value) -> np.ndarray:
    """``value`` as a new float array, or a DemonstrationError naming the array."""
    array = np.asarray(value)
    if array.dtype.kind not in "biuf":  # bool, integer, unsigned, float
        raise DemonstrationError(f"{name} holds values of type {array.dtype}; give real numbers")
    return np.array(array, dtype=float)


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """A validated set of demonstrations.

    Parameters
    ----------
    t : array, shape (M,)
        Uniformly spaced sample times [s], starting anywhere, increasing.
    positions : array, shape (P, M, n_dof)
        Demonstrated positions, one trajectory per demonstration.
    task_params : array, shape (P, Np)
        Task parameters of each demonstration (e.g. start and end point).
    """

    t: np.ndarray
    positions: np.ndarray
    task_params: np.ndarray

    def __post_init__(self) -> None:
        t = _real_array("t", self.t)
        positions = _real_array("positions", self.positions)
        task_params = _real_array("task_params", self.task_params)
        if t.ndim != 1 or t.size < 3:
            raise DemonstrationError(
                f"t must be a 1-D array of at least 3 sample times, got shape {t.shape}"
            )
        if positions.ndim != 3:
            raise DemonstrationError(
                f"positions must have shape (P, M, n_dof), got shape {positions.shape}"
            )
        n_demos, n_samples, n_dof = positions.shape
        if n_samples != t.size:
            raise DemonstrationError(
                f"positions has {n_samples} samples per demonstration but t has {t.size}"
            )
        if n_dof < 1:
            raise DemonstrationError("positions must have at least one degree of freedom")
        if n_demos < 2:
            raise DemonstrationError(
                f"need at least 2 demonstrations, got {n_demos}: record more demonstrations"
            )
        if task_params.ndim != 2 or task_params.shape[0] != n_demos:
            raise DemonstrationError(
                f"task_params must have shape (P={n_demos}, Np), got shape {task_params.shape}"
            )
        if task_params.shape[1] < 1:
            raise DemonstrationError("task_params must have at least one column")
        for name, array in (("t", t), ("positions", positions), ("task_params", task_params)):
            if not np.all(np.isfinite(array)):
                raise DemonstrationError(f"{name} contains NaN or inf values; clean the recording")
        steps = np.diff(t)
        # Uniform to 1e-6 of a step, or to the rounding of the time stamps
        # themselves (a recording stamped with clock times near 1.7e9 s).
        rounding = 16 * np.finfo(float).eps * float(np.abs(t).max())
        mean_step = (t[-1] - t[0]) / (t.size - 1)
        if np.any(steps <= 0) or not np.allclose(
            steps, mean_step, rtol=1e-6, atol=max(rounding, 1e-12)
        ):
            raise DemonstrationError(
                "t must be uniformly spaced and increasing; resample the recording"
            )
        if np.ptp(positions, axis=0).max() < 1e-12 and np.ptp(task_params, axis=0).max() < 1e-12:
            raise DemonstrationError(
                "all demonstrations are identical: demonstrate the task for different "
                "task parameters"
            )
        for array in (t, positions, task_params):
            array.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "task_params", task_params)

    @property
    def n_demos(self) -> int:
        """P, the number of demonstrations."""
        return self.positions.shape[0]

    @property
    def n_samples(self) -> int:
        """M, the number of samples per demonstration."""
        return self.positions.shape[1]

    @property
    def n_dof(self) -> int:
        """Number of position dimensions."""
        return self.positions.shape[2]

    @property
    def n_task_params(self) -> int:
        """Np, the number of task parameters."""
        return self.task_params.shape[1]

    @property
    def dt(self) -> float:
        """Sampling period [s] (the mean step, robust to rounded time stamps)."""
        return float((self.t[-1] - self.t[0]) / (self.n_samples - 1))

    def save(self, path: str | os.PathLike) -> None:
        """Write the three arrays to ``path`` (.npz), atomically."""
        save_npz_atomic(path, t=self.t, positions=self.positions, task_params=self.task_params)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Demonstrations":
        """Read and validate an ``.npz`` with arrays ``t``, ``positions``, ``task_params``.

        Raises
        ------
        DemonstrationError
            Missing file or arrays, wrong shapes, non-finite values, too few
            demonstrations; the message names the file.
        """
        path = Path(path)
        if not path.is_file():
            raise DemonstrationError(f"{path}: no such demonstrations file")
        try:
            arrays = read_npz(path)
        except ValueError as error:
            raise DemonstrationError(f"{path}: {error}") from None
        missing = [name for name in REQUIRED_ARRAYS if name not in arrays]
        if missing:
            raise DemonstrationError(
                f"{path}: missing array(s) {', '.join(missing)}; a demonstrations "
                "file needs t (M,), positions (P, M, n_dof), task_params (P, Np)"
            )
        arrays = {name: arrays[name] for name in REQUIRED_ARRAYS}
        try:
            return cls(**arrays)
        except DemonstrationError as error:
            raise DemonstrationError(f"{path}: {error}") from None

    def check_fits(self, n_dof: int, n_task_params: int, source: str = "demonstrations") -> None:
        """Raise if the dimensions do not fit a scenario's robot and task."""
        if self.n_dof != n_dof:
            raise DemonstrationError(
                f"{source}: positions have {self.n_dof} degrees of freedom but the scenario's "
                f"robot has {n_dof}"
            )
        if self.n_task_params != n_task_params:
            raise DemonstrationError(
                f"{source}: task_params have {self.n_task_params} columns but the scenario "
                f"expects {n_task_params}"
            )

    def check_within_limits(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        names: "tuple[str, ...] | list[str]",
        revolute: np.ndarray,
        source: str = "demonstrations",
    ) -> None:
        """Raise if a demonstrated position lies outside its joint's position limits.

        Parameters
        ----------
        lower, upper : array, shape (n_dof,)
            Position limits of each joint [rad or m] (``-inf`` / ``inf``: none),
            e.g. from :func:`tpdrake.drake.robots.joint_limits`.
        names : sequence of str, length n_dof
            Joint names, for the message.
        revolute : array of bool, shape (n_dof,)
            Which joints are revolute (their positions are angles in radians).
        source : str
            What the demonstrations are (a file name), for the message.

        Raises
        ------
        DemonstrationError
            Naming the first joint (in joint order) with a position outside its
            limits, the limits, the farthest value, its demonstration and sample.
            Angles beyond ``2 pi`` in magnitude are said to look like degrees.
        """
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        revolute = np.asarray(revolute, dtype=bool)
        if not lower.shape == upper.shape == revolute.shape == (self.n_dof,):
            raise ValueError(f"limits must have shape ({self.n_dof},), one per joint")
        # How far each sample lies beyond its joint's limits (0 within them).
        beyond = np.maximum(lower - self.positions, self.positions - upper)  # (P, M, n_dof)
        outside = (beyond > 0).any(axis=(0, 1))
        if not outside.any():
            return
        joint = int(np.argmax(outside))
        demo, sample = np.unravel_index(np.argmax(beyond[:, :, joint]), beyond.shape[:2])
        value = float(self.positions[demo, sample, joint])
        unit = "rad" if revolute[joint] else "m"
        message = (
            f"{source}: positions[{demo}, {sample}, {joint}] = {value:.4g} {unit} lies outside "
            f"joint {names[joint]!r}'s limits [{lower[joint]:.4g}, {upper[joint]:.4g}] {unit}"
        )
        largest = float(np.abs(self.positions[:, :, revolute]).max(initial=0.0))
        if revolute[joint] and largest > 2.0 * np.pi:
            message += (
                f"; angles up to {largest:.4g} look like degrees: give joint positions in "
                "radians (np.deg2rad)"
            )
        else:
            message += "; give positions in the robot's joint order and units, within its limits"
        raise DemonstrationError(message)


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk phase 10 s^3 - 15 s^4 + 6 s^5 for s in [0, 1]."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def reaching_paths(
    t: np.ndarray, starts: np.ndarray, ends: np.ndarray, lift_gain: float
) -> np.ndarray:
    """Bell-shaped 3D reaches from each start to each end point.

    The straight minimum-jerk path is lifted along +z by
    ``lift_gain * |end - start|^2 * 16 s^2 (1 - s)^2`` (s = normalised time):
    zero velocity at both ends, and a dependence on the task parameters that
    is not linear, as in human reaching.

    Parameters
    ----------
    t : array, shape (M,)
    starts, ends : array, shape (P, 3)

    Returns
    -------
    positions : array, shape (P, M, 3)
    """
    s = (t - t[0]) / (t[-1] - t[0])
    phase = minimum_jerk(s)[None, :, None]
    paths = starts[:, None, :] + (ends - starts)[:, None, :] * phase
    reach_sq = np.sum((ends - starts) ** 2, axis=1)
    bump = 16.0 * s**2 * (1.0 - s) ** 2
    paths[:, :, 2] += lift_gain * reach_sq[:, None] * bump[None, :]
    return paths


class ReachingRanges(Protocol):
    """Where reaching demonstrations start and end, and how much they lift.

    Any object with these attributes, e.g. a scenario's
    ``demonstrations.reaching``.
    """

    @property
    def start_low(self) -> Sequence[float]:
        """Lower corner of the box start points are drawn from [m], 3 values."""
        ...

    @property
    def start_high(self) -> Sequence[float]:
        """Upper corner of the start box [m], 3 values."""
        ...

    @property
    def end_low(self) -> Sequence[float]:
        """Lower corner of the box end points are drawn from [m], 3 values."""
        ...

    @property
    def end_high(self) -> Sequence[float]:
        """Upper corner of the end box [m], 3 values."""
        ...

    @property
    def lift_gain(self) -> float:
        """Peak lift per squared reach distance [1/m] (:func:`reaching_paths`)."""
        ...


def generate_reaching(
    t: np.ndarray, count: int, ranges: ReachingRanges, rng: np.random.Generator
) -> Demonstrations:
    """Random minimum-jerk 3D reaching demonstrations (paper III-A).

    Start and end points are uniform in the boxes of ``ranges`` (the starts
    drawn first, then the ends); the paths follow :func:`reaching_paths`.
    Task parameters are ``[start (3), end (3)]`` (Np = 6).

    Parameters
    ----------
    t : array, shape (M,)
        Sample times [s].
    count : int
        Number of demonstrations P.
    ranges : ReachingRanges
        The start and end boxes and the lift gain.
    rng : numpy.random.Generator
    """
    t = np.asarray(t, dtype=float)
    starts = rng.uniform(ranges.start_low, ranges.start_high, size=(count, 3))
    ends = rng.uniform(ranges.end_low, ranges.end_high, size=(count, 3))
    positions = reaching_paths(t, starts, ends, ranges.lift_gain)
    return Demonstrations(t=t, positions=positions, task_params=np.hstack([starts, ends]))
