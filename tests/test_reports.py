"""Campaign reports: results.json summaries, the strategy comparison, and the plots (drawn
on matplotlib Figures, never through pyplot), paths.png with the scenario's obstacle."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tpdrake.campaign.plots import (
    plot_errors,
    plot_learning_curve,
    plot_learning_curves,
    plot_paths,
)
from tpdrake.campaign.summaries import (
    STEP_NUMBERS,
    STEPS,
    compare_results,
    comparison_markdown,
    step_title,
    summarise,
)
from tpdrake.config import BoxObstacle, load_scenario
from tpdrake.drake.boxes import box_corners, box_faces

PNG = b"\x89PNG\r\n\x1a\n"


def fake_campaign(runs: int = 3) -> dict:
    """A results.json as summarise writes it, from random run records."""
    rng = np.random.default_rng(3)
    records = [
        {
            "mean_error_m": {step: float(rng.uniform(0.001, 0.02)) for step in STEPS},
            "test_contacts": {step: 0 for step in STEPS},
            "exploration_contacts": 0,
            "exploration_discarded": 0,
            "exploration_trial_errors_m": [0.01],
            "learning_curve": {
                "trials": [0, 5, 10],
                "exploration": rng.uniform(0.001, 0.02, size=3).tolist(),
                "task_model": rng.uniform(0.001, 0.02, size=3).tolist(),
            },
            "task_model_components": 1,
            "test_candidates_dropped": 0,
        }
        for _ in range(runs)
    ]
    return summarise(load_scenario("reaching"), records, runs=runs, seed=0, trials=10, tests=2)


def test_summary_statistics_match_numpy():
    reaching = load_scenario("reaching")
    rng = np.random.default_rng(0)
    records = [
        {
            "mean_error_m": {step: float(rng.uniform()) for step in STEPS},
            "test_contacts": {step: int(rng.integers(3)) for step in STEPS},
            "exploration_contacts": 1,
            "exploration_discarded": 1,
            "exploration_trial_errors_m": [0.1, 0.2],
            "learning_curve": {
                "trials": [0, 1, 2],
                "exploration": rng.uniform(size=3).tolist(),
                "task_model": rng.uniform(size=3).tolist(),
            },
            "task_model_components": int(rng.integers(1, 4)),
            "test_candidates_dropped": 2,
        }
        for _ in range(7)
    ]
    summary = summarise(reaching, records, runs=7, seed=0, trials=2, tests=1)
    for step in STEPS:
        values = [r["mean_error_m"][step] for r in records]
        assert summary["summary"][step]["median_m"] == pytest.approx(np.median(values))
        assert summary["summary"][step]["q1_m"] == pytest.approx(np.quantile(values, 0.25))
        assert summary["summary"][step]["q3_m"] == pytest.approx(np.quantile(values, 0.75))
        assert summary["test_contacts"][step] == sum(r["test_contacts"][step] for r in records)
    assert summary["exploration_trials"] == 14
    assert summary["test_candidates_dropped"] == 14
    assert summary["task_model_components"] == [r["task_model_components"] for r in records]
    # The learning curve, transposed: one list of R run errors per checkpoint.
    assert summary["learning_curve"]["trials"] == [0, 1, 2]
    for step in ("exploration", "task_model"):
        for k in range(3):
            values = [r["learning_curve"][step][k] for r in records]
            assert summary["learning_curve"][step][k] == values
            stats = summary["learning_curve_summary"][step][k]
            assert stats["median_m"] == pytest.approx(np.median(values))
            assert stats["q3_m"] == pytest.approx(np.quantile(values, 0.75))


def _fake_results(strategy, finals, curve, contacts):
    """A results.json for compare_results: per-run step-3 errors, step-3 curve medians."""
    stats = [{"median_m": m, "q1_m": m, "q3_m": m, "mean_m": m, "max_m": m} for m in curve]
    return {
        "scenario": "wam",
        "strategy": strategy,
        "runs": len(finals),
        "errors_m": {"task_model": finals},
        "summary": {"task_model": {"median_m": float(np.median(finals))}},
        "learning_curve": {"trials": [5, 10, 20]},
        "learning_curve_summary": {"exploration": stats, "task_model": stats},
        "exploration_contacts": contacts,
        "exploration_discarded": contacts,
        "exploration_trials": 60,
        "test_contacts": {"task_model": 0},
        "task_model_components": [2] * len(finals),
    }


def test_comparison_counts_trials_to_the_papers_median_and_flags_contacts():
    results = {
        "demonstrated": _fake_results("demonstrated", [0.01, 0.012, 0.008], [0.02, 0.015, 0.01], 2),
        "max_error": _fake_results("max_error", [0.006, 0.011, 0.004], [0.012, 0.009, 0.006], 5),
        "uncertainty": _fake_results("uncertainty", [0.020, 0.013, 0.009], [0.03, 0.02, 0.013], 1),
    }  # fmt: skip
    comparison = compare_results(results)
    comparison.update(scenario="wam", runs=3, trials=20, tests=10, test_region="demonstrated")
    per = comparison["per_strategy"]
    assert comparison["reference_final_task_model_median_m"] == 0.010
    assert per["demonstrated"]["trials_to_reference"] == 20
    assert per["max_error"]["trials_to_reference"] == 10  # 9 mm <= 10 mm at 10 trials
    assert per["uncertainty"]["trials_to_reference"] is None
    assert per["max_error"]["more_contacts_than_reference"]
    assert not per["uncertainty"]["more_contacts_than_reference"]
    paired = per["max_error"]["paired_task_model_difference_m"]
    assert paired["runs_better"] == 3 and paired["median_m"] == pytest.approx(-0.004)
    text = comparison_markdown(comparison)
    rows = {
        line.split(" | ")[0].strip("| "): line
        for line in text.splitlines()
        if line.startswith("| ")
    }
    assert "| 12.0 | 9.0 | 6.0 | 10 | 5 of 60 (5) |" in rows["max_error"]
    assert "touches the obstacle more often than demonstrated (5 vs 2)" in rows["max_error"]
    assert "| not reached |" in rows["uncertainty"]
    assert "more often" not in rows["uncertainty"]
    # Without the paper's strategy there is no reference.
    alone = compare_results({"max_error": results["max_error"]})
    assert alone["reference"] is None
    assert alone["per_strategy"]["max_error"]["trials_to_reference"] is None


def test_comparison_table_of_an_extended_region_has_inside_and_outside():
    results = {}
    for name, (inside, outside) in {
        "demonstrated": (0.004, 0.041),
        "frontier": (0.0045, None),
    }.items():
        result = _fake_results(name, [0.01, 0.02], [0.03, 0.02, 0.015], 0)
        result.update(
            tests=10,
            queries_inside=7,
            test_candidates_dropped=3,
            summary_inside={"task_model": {"median_m": inside}},
            summary_outside={"task_model": None if outside is None else {"median_m": outside}},
        )
        results[name] = result
    comparison = compare_results(results)
    comparison.update(scenario="wam", runs=2, trials=20, tests=10, test_region="extended")
    text = comparison_markdown(comparison)
    assert "| demonstrated | 4.0 | 41.0 | 7 of 20 | 3 |" in text
    assert "| frontier | 4.5 | n/a | 7 of 20 | 3 |" in text  # no run had an outside query


def test_plots_are_written_without_pyplot_or_a_change_of_backend(tmp_path):
    """In a fresh interpreter whose backend is set to pdf: every plot writes a PNG
    through its own Agg canvas, pyplot is never imported, the backend stays pdf, and
    Drake is never loaded (the obstacles' geometry is plain numpy)."""
    results = fake_campaign()
    (tmp_path / "results.json").write_text(json.dumps(results))
    code = textwrap.dedent(
        f"""
        import json, sys
        from pathlib import Path
        import matplotlib
        matplotlib.rcParams["backend"] = "pdf"
        from tpdrake.campaign import plots
        from tpdrake.config import BoxObstacle
        out = Path({str(tmp_path)!r})
        results = json.loads((out / "results.json").read_text())
        plots.plot_errors(results, out / "errors.png")
        plots.plot_learning_curve(results, out / "curve.png")
        plots.plot_learning_curves({{"a": results, "b": results}}, out / "curves.png")
        path = [[0.3, 0.2, 0.5], [0.6, 0.3, 0.4]]
        obstacles = [BoxObstacle(center=[0.45, 0.0, 0.45], size=[0.2, 0.1, 0.9])]
        plots.plot_paths([path], [path], [[0.6, 0.3, 0.4]], out / "paths.png", (), obstacles)
        plots.plot_paths([path], [path], [[0.6, 0.3, 0.4]], out / "above.png", [path])
        print(json.dumps({{
            "pyplot": "matplotlib.pyplot" in sys.modules,
            "pydrake": "pydrake" in sys.modules,
            "backend": matplotlib.get_backend(),
        }}))
        """
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    state = json.loads(run.stdout.strip().splitlines()[-1])
    assert state == {"pyplot": False, "pydrake": False, "backend": "pdf"}
    for name in ("errors", "curve", "curves", "paths", "above"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG, name


def test_plots_return_figures_on_their_own_agg_canvas(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    results = fake_campaign()
    figures = [
        plot_errors(results, tmp_path / "errors.png"),
        plot_learning_curve(results, tmp_path / "curve.png"),
        plot_learning_curves({"a": results, "b": results}, tmp_path / "curves.png"),
    ]
    for figure in figures:
        assert isinstance(figure.canvas, FigureCanvasAgg)
    # The box plots: one per step, labelled by the step's number.
    (boxes,) = figures[0].axes
    assert [label.get_text() for label in boxes.get_xticklabels()] == ["1", "2", "3"]
    # The learning curve draws the medians of the summary, in mm, labelled by step.
    (axes,) = figures[1].axes
    legend = [text.get_text() for text in axes.get_legend().get_texts()]
    assert legend == ["step 2 (exploration)", "step 3 (task model)"]
    line = axes.get_lines()[1]  # step 3
    medians = [s["median_m"] * 1000 for s in results["learning_curve_summary"]["task_model"]]
    np.testing.assert_allclose(line.get_ydata(), medians)
    np.testing.assert_array_equal(line.get_xdata(), [0, 5, 10])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.png", "curves.png", "errors.png"]


def test_box_faces_are_the_six_faces_of_the_box():
    box = BoxObstacle(center=[0.5, 0.0, 0.45], size=[0.2, 0.1, 0.9])
    faces = box_faces(box)
    assert faces.shape == (6, 4, 3)
    corners = np.unique(faces.reshape(-1, 3), axis=0)
    assert corners.shape == (8, 3)  # every corner, each on three faces
    np.testing.assert_allclose(corners.min(axis=0), [0.4, -0.05, 0.0])
    np.testing.assert_allclose(corners.max(axis=0), [0.6, 0.05, 0.9])
    for face in faces:
        # Planar and axis-aligned: one coordinate is constant, at the box's min or max.
        constant = np.ptp(face, axis=0) == 0
        assert constant.sum() == 1
        axis = int(np.argmax(constant))
        assert face[0, axis] in (corners.min(axis=0)[axis], corners.max(axis=0)[axis])
    centroids = faces.mean(axis=1)
    np.testing.assert_allclose(centroids.mean(axis=0), box.center)
    # The corners are those of the faces, corner k on the + side where bit j of k is set.
    np.testing.assert_array_equal(np.unique(box_corners(box), axis=0), corners)
    for k, corner in enumerate(box_corners(box)):
        signs = np.sign(corner - np.asarray(box.center))
        np.testing.assert_array_equal(signs > 0, [bool(k & 1), bool(k & 2), bool(k & 4)])


def test_the_steps_results_keys_map_to_the_learners_step_numbers():
    assert STEPS == ("demonstrations", "exploration", "task_model")  # results.json keys
    assert [STEP_NUMBERS[name] for name in STEPS] == [1, 2, 3]
    assert [step_title(name) for name in STEPS] == [
        "step 1 (demonstrations)",
        "step 2 (exploration)",
        "step 3 (task model)",
    ]


def obstacle_artists(figure):
    """Artists of the figure whose gid names an obstacle."""
    return [a for a in figure.findobj() if (a.get_gid() or "").startswith("obstacle_")]


def test_paths_plot_draws_the_wam_pillar(tmp_path):
    (pillar,) = load_scenario("wam").plant.obstacles
    path = np.array([[0.3, 0.0, 0.9], [0.6, 0.3, 0.4]])
    figure = plot_paths([path], [path + 0.01], [[0.6, 0.3, 0.4]], tmp_path / "p.png",
                        obstacles=[pillar])  # fmt: skip
    (artist,) = obstacle_artists(figure)
    assert artist.get_gid() == "obstacle_0"
    assert len(artist.get_paths()) == 6  # one polygon per face of the box
    # The axes span the pillar: floor to top.
    (axes,) = figure.axes
    low, high = axes.get_zlim()
    assert low <= 0.0 and high >= 0.9
    assert (tmp_path / "p.png").read_bytes()[:8] == PNG
    # Without obstacles, none is drawn.
    assert obstacle_artists(plot_paths([path], [path], [[0.6, 0.3, 0.4]], tmp_path / "q.png")) == []


def test_paths_from_above_draw_the_obstacle_footprint(tmp_path):
    box = BoxObstacle(center=[0.5, -0.2, 0.1], size=[0.2, 0.1, 0.2])
    path = np.array([[0.3, 0.0, 0.1], [0.6, 0.1, 0.1]])
    figure = plot_paths([path], [path], [[0.6, 0.1, 0.1]], tmp_path / "p.png", [path], [box])
    (footprint,) = obstacle_artists(figure)
    np.testing.assert_allclose(footprint.get_xy(), [0.4, -0.25])
    assert footprint.get_width() == pytest.approx(0.2)
    assert footprint.get_height() == pytest.approx(0.1)
