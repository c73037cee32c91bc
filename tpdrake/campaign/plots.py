"""Figures of a campaign: the paper's box plots, learning curves, tip paths with the obstacles.

Drawn with matplotlib's object API on a :class:`~matplotlib.figure.Figure`
with its own Agg canvas: pyplot and its process-wide backend are never
touched, so a caller's interactive session or backend stays as it was.
matplotlib is imported inside the functions (a command that draws nothing
never loads it). Each ``plot_*`` writes its file atomically and returns the
figure. No Drake here: the tip paths come from the caller
(:func:`tpdrake.drake.recording.record_reproductions` hands them over).
"""

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tpdrake.campaign.summaries import CURVE_STEPS, STEP_NUMBERS, STEPS, step_title
from tpdrake.config import BoxObstacle
from tpdrake.drake.boxes import box_faces
from tpdrake.files import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

OBSTACLE_COLOR = "0.55"
"""Obstacles in the paths plot: grey, like their Meshcat visual geometry."""


def new_figure(width: float, height: float) -> "Figure":
    """A figure of ``width`` x ``height`` inches at 120 dpi with its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(figure)
    return figure


def save_figure(figure: "Figure", path: Path) -> "Figure":
    """Lay out ``figure`` and write it to ``path`` atomically (format from the suffix)."""
    figure.tight_layout()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format=path.suffix.lstrip(".") or "png")
    return figure


def plot_errors(results: dict, path: Path) -> "Figure":
    """Box plots of the per-run errors of each step (the paper's Figs. 2-3), in mm."""
    figure = new_figure(4.5, 3.5)
    axes = figure.add_subplot()
    data = [np.asarray(results["errors_m"][name]) * 1000.0 for name in STEPS]
    axes.boxplot(data, tick_labels=[str(STEP_NUMBERS[name]) for name in STEPS])
    axes.set_xlabel("step")
    axes.set_ylabel("final-point error [mm]")
    axes.set_title(
        f"{results['scenario']}: {results['runs']} runs, {results['trials']} trials",
        fontsize=10,
    )
    axes.grid(axis="y", alpha=0.3)
    return save_figure(figure, path)


ROBUSTNESS_TITLES = {
    "target_jump": ("target jump", "planned", "jumped"),
    "push": ("push", "undisturbed", "pushed"),
    "start_offset": ("start offset", "nominal", "offset"),
}
"""Each robustness case's title and its boxes' labels (reference, disturbed) in robustness.png."""


def plot_robustness(results: dict, path: Path) -> "Figure":
    """Per robustness case, box plots of the per-run errors against their paired references, in mm.

    One logarithmic error axis for every case, spanning at least a decade
    around the data, so that the cases compare at a glance and equal errors
    look equal.
    """
    robustness = results["robustness"]
    cases = [case for case in ROBUSTNESS_TITLES if case in robustness]
    figure = new_figure(2.2 * len(cases) + 1.0, 3.6)
    data = {
        case: [
            np.asarray(robustness[case]["reference_errors_m"]) * 1000.0,
            np.asarray(robustness[case]["errors_m"]) * 1000.0,
        ]
        for case in cases
    }
    values = np.concatenate([np.concatenate(pair) for pair in data.values()])
    values = values[values > 0]
    limits = (values.min() / 3.0, values.max() * 3.0) if values.size else (1e-3, 1e3)
    first = None
    for k, case in enumerate(cases):
        axes = figure.add_subplot(1, len(cases), k + 1, sharey=first)
        first = first or axes
        title, reference, disturbed = ROBUSTNESS_TITLES[case]
        axes.boxplot(data[case], tick_labels=[reference, disturbed])
        axes.set_yscale("log")
        axes.set_ylim(*limits)
        entry = robustness[case]
        axes.set_title(f"{title}\n{entry['contacts']} contacts", fontsize=9)
        if k == 0:
            axes.set_ylabel("final-point error [mm]")
        axes.grid(axis="y", alpha=0.3)
    figure.suptitle(f"{results['scenario']}: {results['runs']} paired runs", fontsize=10)
    return save_figure(figure, path)


def _band(axes, trials, stats, label, color) -> None:
    """Median line and interquartile band of per-checkpoint statistics, in mm."""
    median = [s["median_m"] * 1000.0 for s in stats]
    axes.fill_between(
        trials,
        [s["q1_m"] * 1000.0 for s in stats],
        [s["q3_m"] * 1000.0 for s in stats],
        color=color,
        alpha=0.2,
        linewidth=0,
    )
    axes.plot(trials, median, marker="o", markersize=3, color=color, label=label)


def plot_learning_curve(results: dict, path: Path) -> "Figure":
    """Steps 2 and 3 against the trial count: median and interquartile band over runs."""
    figure = new_figure(5, 3.5)
    axes = figure.add_subplot()
    trials = results["learning_curve"]["trials"]
    for name, color in zip(CURVE_STEPS, ("tab:blue", "tab:red"), strict=True):
        _band(axes, trials, results["learning_curve_summary"][name], step_title(name), color)
    axes.set_xlabel("exploration trials")
    axes.set_ylabel("final-point error [mm]")
    axes.set_title(
        f"{results['scenario']} ({results['strategy']}): {results['runs']} runs", fontsize=10
    )
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    return save_figure(figure, path)


def plot_learning_curves(
    results: dict[str, dict], path: Path, step: str = "task_model"
) -> "Figure":
    """One curve per strategy (median and interquartile band over runs) for ``step``."""
    figure = new_figure(5.5, 3.8)
    axes = figure.add_subplot()
    from matplotlib import colormaps

    colors = colormaps["tab10"]
    first = next(iter(results.values()))
    for k, (name, result) in enumerate(results.items()):
        trials = result["learning_curve"]["trials"]
        _band(axes, trials, result["learning_curve_summary"][step], name, colors(k % 10))
    axes.set_xlabel("exploration trials")
    axes.set_ylabel(f"{step_title(step)} error [mm]")
    axes.set_title(f"{first['scenario']}: {first['runs']} paired runs", fontsize=10)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    return save_figure(figure, path)


def plot_paths(
    demo_tips,
    reproduced,
    queries,
    path: Path,
    body_paths=(),
    obstacles: Sequence[BoxObstacle] = (),
) -> "Figure":
    """3D plot: demonstrated tip paths (grey), reproductions (red), targets (black),
    obstacles (grey boxes, each artist's gid ``obstacle_<i>``).

    With the paths of a measured body (``body_paths``, blue; the push task's
    box), a view from above instead, ``queries`` being the goal points (N, 3).

    Parameters
    ----------
    demo_tips, reproduced : list of array, shape (M, 3)
        Tip paths in the world [m].
    queries : array, shape (N, Np)
        Their last three entries are the targets [m] (from above: goal points (N, 3)).
    body_paths : list of array, shape (M, 3)
    obstacles : sequence of BoxObstacle
        The scenario's ``plant.obstacles``.
    """
    if len(body_paths):
        return _plot_paths_from_above(demo_tips, reproduced, queries, path, body_paths, obstacles)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    figure = new_figure(5, 4.5)
    axes = figure.add_subplot(projection="3d")
    for tips in demo_tips:
        axes.plot(*np.asarray(tips).T, color="0.6", linewidth=1)
    for tips in reproduced:
        axes.plot(*np.asarray(tips).T, color="tab:red", linewidth=2)
    targets = np.asarray(queries)[:, -3:]
    axes.scatter(*targets.T, color="k", marker="x")
    for i, obstacle in enumerate(obstacles):
        faces = box_faces(obstacle)
        box = Poly3DCollection(
            faces, facecolor=OBSTACLE_COLOR, edgecolor="0.35", alpha=0.35, linewidth=0.5
        )
        box.set_gid(f"obstacle_{i}")
        axes.add_collection3d(box)
        axes.auto_scale_xyz(*faces.reshape(-1, 3).T, had_data=True)
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.set_zlabel("z [m]")
    return save_figure(figure, path)


def _plot_paths_from_above(
    demo_tips, reproduced, goals, path: Path, body_paths, obstacles: Sequence[BoxObstacle]
) -> "Figure":
    """x-y plot of the tip paths (grey, red), the body's paths (blue), goals (black)
    and the obstacles' footprints."""
    from matplotlib.patches import Rectangle

    figure = new_figure(6, 2.6)
    axes = figure.add_subplot()
    for i, obstacle in enumerate(obstacles):
        (x, y, _), (width, depth, _) = obstacle.center, obstacle.size
        corner = (x - 0.5 * width, y - 0.5 * depth)
        footprint = Rectangle(corner, width, depth, facecolor=OBSTACLE_COLOR, alpha=0.5)
        footprint.set_gid(f"obstacle_{i}")
        axes.add_patch(footprint)
    for tips in demo_tips:
        axes.plot(*np.asarray(tips)[:, :2].T, color="0.6", linewidth=1)
    for tips in reproduced:
        axes.plot(*np.asarray(tips)[:, :2].T, color="tab:red", linewidth=2)
    for positions in body_paths:
        axes.plot(*np.asarray(positions)[:, :2].T, color="tab:blue", linewidth=2)
    axes.scatter(*np.asarray(goals)[:, :2].T, color="k", marker="x", zorder=3)
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.grid(alpha=0.3)
    return save_figure(figure, path)
