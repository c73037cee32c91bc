"""The MODEL.npz format of a learnt task model: arrays only, versioned, checked on reading.

:func:`write_model_file` stores what a :class:`~tpdrake.numerics.task_model.TaskModel`
needs as named arrays (no pickles); :func:`read_model_file` reads them back
with ``allow_pickle=False``, refuses files of another version, another
scenario or other dimensions with a :class:`ModelFileError` that says what to
do, and checks every array's kind before building anything from it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from tpdrake.errors import UserError
from tpdrake.files import read_npz, save_npz_atomic
from tpdrake.numerics.features import QuadraticFeatures
from tpdrake.numerics.gmm import GaussianMixture

__all__ = [
    "MODEL_FORMAT_VERSION",
    "RETRIEVALS",
    "ModelFile",
    "ModelFileError",
    "read_model_file",
    "write_model_file",
]

MODEL_FORMAT_VERSION = 2
"""Version of the MODEL.npz layout written by :func:`write_model_file` (2: with
``input_features``; version-1 files, linear inputs, are still read). The
optional ``retrieval`` array (a name of :data:`RETRIEVALS`) needs no new
version: a file without it is read as ``"mean"``, the only retrieval such
files were used with."""

RETRIEVALS = ("mean", "mode")
"""How a task model reads a query's trajectory vector from ``p(x[t] | x[p])``.

The conditional mixture given the query is the same either way (GMR's).

``"mean"``: its mean, GMR (Eq. 15-17), the paper's. ``"mode"``: the conditional
mean of its most responsible component (largest ``h_i(x[p])``). Why a mode:
when the demonstrations hold two incompatible solutions for neighbouring
queries (an arm passing an obstacle on either side, with the elbow left or
right), the components of the two sides overlap in task space, and between
them the mean averages two joint-space paths into one that follows neither
(and may cross the obstacle); a component's conditional mean is the
regression of one side, a path of the kind demonstrated. The price: the
retrieved trajectory jumps where the most responsible component changes,
whereas the mean is smooth in the query. With one component, or where one
component's responsibility is 1, the two agree.
"""


class ModelFileError(UserError, ValueError):
    """A model file that cannot be loaded (the message says why)."""


class ModelFile(NamedTuple):
    """The checked contents of a model file (see :class:`tpdrake.numerics.task_model.TaskModel`)."""

    scenario: str
    mixture: GaussianMixture
    n_traj: int
    n_params: int
    n_dof: int
    trajectory_priors: np.ndarray
    reconstruction_covar: float
    motion_samples: int
    motion_dt: float
    features: QuadraticFeatures | None
    retrieval: str = "mean"


def write_model_file(path: str | os.PathLike, contents: ModelFile) -> None:
    """Write a model as arrays only (atomically); read it with :func:`read_model_file`."""
    features = contents.features
    save_npz_atomic(
        path,
        format_version=np.array(MODEL_FORMAT_VERSION),
        scenario=np.array(contents.scenario),
        n_traj=np.array(contents.n_traj),
        n_params=np.array(contents.n_params),
        n_dof=np.array(contents.n_dof),
        priors=contents.mixture.priors,
        means=contents.mixture.means,
        covariances=contents.mixture.covariances,
        trajectory_priors=np.asarray(contents.trajectory_priors, dtype=float),
        reconstruction_covar=np.array(contents.reconstruction_covar),
        motion_samples=np.array(contents.motion_samples),
        motion_dt=np.array(contents.motion_dt),
        input_features=np.array("linear" if features is None else "quadratic"),
        feature_centre=np.zeros(0) if features is None else features.centre,
        feature_scale=np.zeros(0) if features is None else features.scale,
        retrieval=np.array(contents.retrieval),
    )


def read_model_file(
    path: str | os.PathLike,
    *,
    scenario: str | None = None,
    n_dof: int | None = None,
    n_params: int | None = None,
) -> ModelFile:
    """Read a model file (``allow_pickle=False``) and check it fits.

    Parameters
    ----------
    path : path
    scenario : str, optional
        The scenario the model must have been learnt in.
    n_dof, n_params : int, optional
        The dimensions the scenario needs.

    Raises
    ------
    ModelFileError
        Missing file or arrays, another format version, another scenario,
        dimensions that do not fit, or arrays of the wrong kinds.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    try:
        arrays = read_npz(path)
    except ValueError as error:
        raise ModelFileError(f"{path}: {error}") from None
    required = (
        "format_version", "scenario", "n_traj", "n_params", "n_dof", "priors", "means",
        "covariances", "trajectory_priors", "reconstruction_covar", "motion_samples",
        "motion_dt",
    )  # fmt: skip
    missing = [name for name in required if name not in arrays]
    if missing:
        raise ModelFileError(
            f"{path}: not a tpdrake model (missing {', '.join(missing)}); "
            "write one with `tpdrake learn`"
        )
    _check_model_arrays(path, arrays)
    version = int(arrays["format_version"])
    if version not in (1, MODEL_FORMAT_VERSION):
        raise ModelFileError(
            f"{path}: model format version {version}, this tpdrake reads "
            f"{MODEL_FORMAT_VERSION}; learn the model again"
        )
    stored_scenario = str(arrays["scenario"])
    if scenario is not None and stored_scenario != scenario:
        raise ModelFileError(
            f"{path}: model was learnt in scenario {stored_scenario!r}, not {scenario!r}; "
            f"use it with scenario {stored_scenario!r} or learn one for {scenario!r}"
        )
    for name, expected in (("n_dof", n_dof), ("n_params", n_params)):
        if expected is not None and int(arrays[name]) != expected:
            raise ModelFileError(
                f"{path}: model has {name} = {int(arrays[name])} but the scenario needs "
                f"{expected}; learn the model again for this scenario"
            )
    features = _read_features(path, arrays, version)
    # Files written before the model kept its retrieval used the GMR mean.
    retrieval = "mean"
    if "retrieval" in arrays:
        stored = arrays["retrieval"]
        if stored.shape != () or stored.dtype.kind != "U":
            raise ModelFileError(f"{path}: retrieval is not one name; learn the model again")
        retrieval = str(stored)
    try:
        mixture = GaussianMixture(arrays["priors"], arrays["means"], arrays["covariances"])
    except ValueError as error:
        raise ModelFileError(f"{path}: inconsistent model arrays ({error})") from None
    return ModelFile(
        scenario=stored_scenario,
        mixture=mixture,
        n_traj=int(arrays["n_traj"]),
        n_params=int(arrays["n_params"]),
        n_dof=int(arrays["n_dof"]),
        trajectory_priors=arrays["trajectory_priors"],
        reconstruction_covar=float(arrays["reconstruction_covar"]),
        motion_samples=int(arrays["motion_samples"]),
        motion_dt=float(arrays["motion_dt"]),
        features=features,
        retrieval=retrieval,
    )


def _read_features(
    path: Path, arrays: dict[str, np.ndarray], version: int
) -> QuadraticFeatures | None:
    """The input features of a model file (version 1 files: linear)."""
    if version == 1:
        return None
    missing = [
        name for name in ("input_features", "feature_centre", "feature_scale") if name not in arrays
    ]
    if missing:
        raise ModelFileError(
            f"{path}: not a tpdrake model (missing {', '.join(missing)}); "
            "write one with `tpdrake learn`"
        )
    kind = arrays["input_features"]
    if kind.shape != () or kind.dtype.kind != "U" or str(kind) not in ("linear", "quadratic"):
        raise ModelFileError(
            f"{path}: input_features is not linear or quadratic; the file is "
            "damaged or not a tpdrake model: learn it again with `tpdrake learn`"
        )
    if str(kind) == "linear":
        return None
    try:
        return QuadraticFeatures(arrays["feature_centre"], arrays["feature_scale"])
    except (ValueError, TypeError) as error:
        raise ModelFileError(f"{path}: damaged quadratic features ({error})") from None


def _check_model_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Raise a ModelFileError unless the model file's arrays have the written kinds and values.

    Scalars: ``format_version``, ``n_traj``, ``n_params``, ``n_dof``,
    ``motion_samples`` integers; ``reconstruction_covar``, ``motion_dt`` positive
    finite numbers; ``scenario`` a string. Arrays: real numbers (their shapes
    are checked by :class:`GaussianMixture` and :class:`TaskModel`);
    ``trajectory_priors`` (K,) finite and non-negative.
    """

    def fail(what: str) -> ModelFileError:
        return ModelFileError(
            f"{path}: {what}; the file is damaged or not a tpdrake model: learn it again "
            "with `tpdrake learn`"
        )

    for name in ("format_version", "n_traj", "n_params", "n_dof", "motion_samples"):
        if arrays[name].shape != () or arrays[name].dtype.kind not in "iu":
            raise fail(f"{name} is not one integer")
    for name in ("reconstruction_covar", "motion_dt"):
        value = arrays[name]
        if value.shape != () or value.dtype.kind not in "iuf" or not float(value) > 0:
            raise fail(f"{name} is not one positive number")
        if not np.isfinite(value):
            raise fail(f"{name} is not finite")
    if arrays["scenario"].shape != () or arrays["scenario"].dtype.kind != "U":
        raise fail("scenario is not one name")
    for name in ("priors", "means", "covariances", "trajectory_priors"):
        if arrays[name].dtype.kind not in "iuf":
            raise fail(f"{name} holds values of type {arrays[name].dtype}, not real numbers")
    priors = arrays["trajectory_priors"]
    if priors.ndim != 1 or priors.size < 1:
        raise fail(f"trajectory_priors has shape {priors.shape}, not (K,)")
    if not (np.all(np.isfinite(priors)) and np.all(priors >= 0)):
        raise fail("trajectory_priors are not finite and non-negative")
    if int(arrays["motion_samples"]) < 3:
        raise fail("motion_samples is below 3")
