"""task_model.retrieval: the mode retrieval against the GMR mean, closed forms and the scenario."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from tpdrake.config import ScenarioError, apply_overrides, load_scenario
from tpdrake.learner import fit_task_model_for
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.task_model import RETRIEVALS, TaskModel, fit_task_model

LINES = (
    (np.array([1.0, -2.0]), np.array([0.5, -1.0])),
    (np.array([-3.0, 4.0]), np.array([-2.0, 0.25])),
)
"""(a_i, b_i) of the two components' regressions x[t] = a_i + b_i x[p]."""


def two_component_model(retrieval):
    """A task model of N_t = 2 outputs on one task parameter, components at x[p] = -5 and 5.

    Component i: x[t] = a_i + b_i x[p] plus noise; the covariances are built so
    that Sigma_tp / Sigma_pp = b_i exactly.
    """
    means, covariances = [], []
    for centre, (a, b) in zip((-5.0, 5.0), LINES, strict=True):
        var_p = 1.5
        cov = np.zeros((3, 3))
        cov[:2, :2] = np.outer(b, b) * var_p + 0.01 * np.eye(2)
        cov[:2, 2] = cov[2, :2] = b * var_p
        cov[2, 2] = var_p
        means.append(np.concatenate([a + b * centre, [centre]]))
        covariances.append(cov)
    mixture = GaussianMixture(np.array([0.4, 0.6]), np.array(means), np.array(covariances))
    return TaskModel(
        scenario="test",
        mixture=mixture,
        n_traj=2,
        trajectory_priors=np.array([1.0]),
        reconstruction_covar=1e-4,
        retrieval=retrieval,
    )


def plain_gmr(model, x):
    """Responsibilities and component regressions of a 1-D-input model, in plain numpy."""
    m = model.mixture
    components = list(zip(m.priors, m.means, m.covariances, strict=True))
    dens = np.array([p * norm.pdf(x, mu[2], np.sqrt(c[2, 2])) for p, mu, c in components])
    weights = dens / dens.sum()
    regressions = np.array([mu[:2] + c[:2, 2] / c[2, 2] * (x - mu[2]) for _, mu, c in components])
    return weights, regressions


def test_retrievals_are_mean_and_mode():
    assert RETRIEVALS == ("mean", "mode")
    with pytest.raises(ValueError, match="retrieval is 'median'"):
        two_component_model("median")


def test_mode_equals_mean_exactly_for_one_component():
    rng = np.random.default_rng(3)
    x_p = rng.uniform(-1.0, 1.0, size=(30, 2))
    vectors = np.hstack([x_p @ rng.normal(size=(2, 4)) + 0.01 * rng.normal(size=(30, 4)), x_p])
    mean_model = fit_task_model(
        vectors, 4, np.array([0.5, 0.5]), scenario="t", n_components=1, rng=rng
    )
    mode_model = dataclasses.replace(mean_model, retrieval="mode")
    queries = rng.uniform(-1.5, 1.5, size=(20, 2))
    np.testing.assert_array_equal(
        mode_model.predict_vectors(queries), mean_model.predict_vectors(queries)
    )
    mean, cov = mean_model.predict_with_covariance(queries[0])
    mode_mean, mode_cov = mode_model.predict_with_covariance(queries[0])
    np.testing.assert_allclose(mode_mean, mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mode_cov, cov, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("query", "nearer"), [(-4.0, 0), (-0.5, 0), (0.7, 1), (6.0, 1)])
def test_mode_is_the_nearer_components_regression(query, nearer):
    mode_model = two_component_model("mode")
    weights, regressions = plain_gmr(mode_model, query)
    assert int(np.argmax(weights)) == nearer == mode_model.mode_component(np.array([query]))
    # Closed form of the nearer component: a + b x[p].
    a, b = LINES[nearer]
    got = mode_model.predict_vectors(np.array([[query]]))[0]
    np.testing.assert_allclose(got, a + b * query, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, regressions[nearer], rtol=0, atol=1e-12)
    cond_mean, cond_cov = mode_model.predict_with_covariance(np.array([query]))
    np.testing.assert_allclose(cond_mean, got, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cond_cov, 0.01 * np.eye(2), rtol=0, atol=1e-12)  # Schur complement


@pytest.mark.parametrize("query", [-4.0, -0.5, 0.0, 0.7, 6.0])
def test_mean_is_the_responsibility_weighted_average(query):
    mean_model = two_component_model("mean")
    weights, regressions = plain_gmr(mean_model, query)
    np.testing.assert_allclose(
        mean_model.predict_vectors(np.array([[query]]))[0], weights @ regressions, atol=1e-10
    )
    # The mode differs from the mean by the other component's share of the gap.
    mode = dataclasses.replace(mean_model, retrieval="mode").predict_vectors(np.array([[query]]))
    chosen = int(np.argmax(weights))
    other = 1 - chosen
    gap = weights[other] * (regressions[chosen] - regressions[other])
    np.testing.assert_allclose(mode[0] - weights @ regressions, gap, atol=1e-10)


def test_several_queries_choose_their_own_components():
    model = two_component_model("mode")
    queries = np.array([[-3.0], [3.0], [-6.0]])
    expected = [plain_gmr(model, q[0])[1][0 if q[0] < 0 else 1] for q in queries]
    np.testing.assert_allclose(model.predict_vectors(queries), expected, atol=1e-12)


def test_the_model_file_keeps_the_retrieval(tmp_path):
    model = two_component_model("mode")
    model.save(tmp_path / "mode.npz")
    loaded = TaskModel.load(tmp_path / "mode.npz")
    assert loaded.retrieval == "mode"
    np.testing.assert_array_equal(
        loaded.predict_vectors(np.array([[0.3]])), model.predict_vectors(np.array([[0.3]]))
    )
    # A file written before the model kept its retrieval is read as the GMR mean.
    with np.load(tmp_path / "mode.npz") as data:
        arrays = {key: data[key] for key in data.files if key != "retrieval"}
    np.savez(tmp_path / "old.npz", **arrays)
    assert TaskModel.load(tmp_path / "old.npz").retrieval == "mean"


def test_the_scenario_option_round_trips_and_reaches_the_fit():
    scenario = load_scenario("wam")
    assert scenario.task_model.retrieval == "mean"
    mode = apply_overrides(scenario, ["task_model.retrieval=mode"])
    assert mode.task_model.retrieval == "mode"
    assert mode.replace(task_model=scenario.task_model) == scenario
    rng = np.random.default_rng(0)
    x_p = rng.uniform(-1.0, 1.0, size=(12, 1))
    vectors = np.hstack([x_p @ rng.normal(size=(1, 4)), x_p])
    config = dataclasses.replace(mode.task_model, n_components=1, input_features="linear")
    fitted = fit_task_model_for(
        mode.replace(task_model=config), vectors, 4, np.array([0.5, 0.5]), 1e-4, rng
    )
    assert fitted.retrieval == "mode"


def test_a_wrong_retrieval_is_a_one_line_scenario_error():
    message = r"task_model\.retrieval.*'median'.*mean.*mode"
    with pytest.raises(ScenarioError, match=message) as error:
        apply_overrides(load_scenario("reaching"), ["task_model.retrieval=median"])
    assert "\n" not in str(error.value)


def test_the_script_runs_both_retrievals_on_the_same_queries(tmp_path):
    script = Path(__file__).resolve().parent.parent / "scripts" / "retrieval_modes.py"
    out = tmp_path / "summary.json"
    result = subprocess.run(
        [sys.executable, str(script), "--runs", "1", "--trials", "1", "--queries", "2",
         "-o", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "| centre (2) | mode |" in result.stdout
    data = json.loads(out.read_text())
    planner = load_scenario("wam").demonstrations.planner
    ranges = {"centre": (0.0, 0.1), "between": (0.1, 0.2), "demonstrated": planner.target_abs_y}
    record = data["per_run"][0]
    for name, (low, high) in ranges.items():
        queries = np.array(record[name]["queries"])
        assert queries.shape == (2, 3)
        assert np.all((low <= np.abs(queries[:, 1])) & (np.abs(queries[:, 1]) <= high))
        assert np.all(
            (planner.target_x[0] <= queries[:, 0]) & (queries[:, 0] <= planner.target_x[1])
        )
        for retrieval in RETRIEVALS:
            outcome = record[name][retrieval]
            assert outcome["mean_error_m"] == pytest.approx(np.mean(outcome["errors_m"]))
            assert outcome["contact_count"] == sum(outcome["contacts"])
            stats = data["summary"][name][retrieval]
            assert stats["mean_error_m"]["median"] == pytest.approx(outcome["mean_error_m"])
            assert stats["contacts"] == outcome["contact_count"]
        components = record["task_model_components"]
        assert all(0 <= j < components for j in record[name]["mode_components"])
        assert all(1.0 / components - 1e-12 <= h <= 1.0 for h in record[name]["max_responsibility"])
