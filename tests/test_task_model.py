"""Elitist regression, model selection and the task model against plain computations."""

import math

import numpy as np
import pytest
from gmr import GMM
from scipy.stats import multivariate_normal

from tpdrake.numerics.elitist import elite_indices, elitist_regression
from tpdrake.numerics.features import QuadraticFeatures
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.model_file import MODEL_FORMAT_VERSION, ModelFileError
from tpdrake.numerics.selection import (
    choose_input_features,
    cv_regression_score,
    n_gmm_parameters,
    select_n_components,
)
from tpdrake.numerics.task_model import (
    OUT_OF_DISTRIBUTION_PROBABILITY,
    TaskModel,
    fit_task_model,
)


def linear_dataset(rng, n_points=40, n_traj=8, n_params=3):
    """Task vectors [x_t, x_p] with x_t = A x_p + b exactly; returns (vectors, A, b)."""
    x_p = rng.uniform(-1.0, 1.0, size=(n_points, n_params))
    A = rng.normal(size=(n_traj, n_params))
    b = rng.normal(size=n_traj)
    return np.hstack([x_p @ A.T + b, x_p]), A, b


def brute_force_elite(task_params, query, count):
    """The ``count`` nearest points by Euclidean distance, ties by index (plain sort)."""
    order = sorted(range(len(task_params)), key=lambda i: (math.dist(task_params[i], query), i))
    return order[:count]


# --- elite selection -------------------------------------------------------------------


@pytest.mark.parametrize(("n_points", "expected_count"), [(12, 6), (13, 6), (62, 31), (3, 2)])
def test_elite_is_the_nearest_half_by_euclidean_distance(n_points, expected_count):
    rng = np.random.default_rng(n_points)
    task_params = rng.normal(size=(n_points, 6))
    query = rng.normal(size=6)
    indices = elite_indices(task_params, query, 0.5)
    assert len(indices) == expected_count  # N = floor(P / 2), at least 2
    assert list(indices) == brute_force_elite(task_params, query, expected_count)


def test_elite_ties_break_by_index():
    task_params = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [3.0, 3.0]])
    assert list(elite_indices(task_params, np.zeros(2), 0.5)) == [0, 1]
    assert list(elite_indices(task_params, np.zeros(2), 1.0)) == [0, 1, 2, 3, 4]


# --- elitist regression ------------------------------------------------------------------


def test_elitist_regression_recovers_an_exact_linear_map():
    rng = np.random.default_rng(1)
    task_vectors, A, b = linear_dataset(rng)
    for query in rng.uniform(-1.2, 1.2, size=(5, 3)):  # including slight extrapolation
        x_t = elitist_regression(task_vectors, 8, query, fraction=0.5, regularization=1e-12)
        np.testing.assert_allclose(x_t, A @ query + b, rtol=0, atol=1e-8)


def test_elitist_regression_is_least_squares_on_the_elite_only():
    # A non-linear map: the local (elite) fit differs from a global one.
    rng = np.random.default_rng(2)
    x_p = rng.uniform(-1.0, 1.0, size=(30, 2))
    x_t = np.column_stack([np.sin(2 * x_p[:, 0]) + x_p[:, 1] ** 2, x_p[:, 0] * x_p[:, 1]])
    task_vectors = np.hstack([x_t, x_p])
    query = np.array([0.3, -0.4])

    def least_squares_prediction(rows):
        design = np.hstack([np.ones((len(rows), 1)), x_p[rows]])
        coefficients, *_ = np.linalg.lstsq(design, x_t[rows], rcond=None)
        return np.concatenate([[1.0], query]) @ coefficients

    elite = brute_force_elite(x_p, query, 15)
    predicted = elitist_regression(task_vectors, 2, query, regularization=1e-12)
    np.testing.assert_allclose(predicted, least_squares_prediction(elite), atol=1e-8)
    global_fit = least_squares_prediction(list(range(30)))
    assert np.linalg.norm(predicted - global_fit) > 1e-2


def test_elitist_regression_rejects_bad_input():
    task_vectors, _, _ = linear_dataset(np.random.default_rng(0))
    with pytest.raises(ValueError, match="query must be 3 finite task parameters"):
        elitist_regression(task_vectors, 8, np.zeros(2))
    with pytest.raises(ValueError, match="query must be 3 finite"):
        elitist_regression(task_vectors, 8, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="Sigma_0"):
        elitist_regression(task_vectors, 8, np.zeros(3), regularization=0.0)
    bad = task_vectors.copy()
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        elitist_regression(bad, 8, np.zeros(3))


# --- TaskModel GMR (Eq. 15-17) -----------------------------------------------------------

N_TRAJ = 4  # K = 1 trajectory component over D = 2 ([t, y] with one DOF): 2 K D = 4
N_PARAMS = 2


@pytest.fixture
def two_component_model():
    rng = np.random.default_rng(5)
    dim = N_TRAJ + N_PARAMS
    means = rng.normal(size=(2, dim))
    means[0, N_TRAJ:] = [-0.5, 0.0]
    means[1, N_TRAJ:] = [0.5, 0.3]
    covariances = []
    for _ in range(2):
        factor = rng.normal(size=(dim, dim))
        covariances.append(0.2 * factor @ factor.T + 0.05 * np.eye(dim))
    mixture = GaussianMixture(np.array([0.3, 0.7]), means, np.array(covariances))
    return TaskModel(
        scenario="reaching",
        mixture=mixture,
        n_traj=N_TRAJ,
        trajectory_priors=np.array([1.0]),
        reconstruction_covar=1e-4,
    )


def closed_form_gmr(mixture, query):
    """Eq. 16-17 with normalised h_i, written out with scipy and np.linalg.solve."""
    t, p = slice(0, N_TRAJ), slice(N_TRAJ, None)
    densities = np.array(
        [
            mixture.priors[i]
            * multivariate_normal(mixture.means[i, p], mixture.covariances[i][p, p]).pdf(query)
            for i in range(mixture.n_components)
        ]
    )
    h = densities / densities.sum()
    conditional_means = [
        mixture.means[i, t]
        + mixture.covariances[i][t, p]
        @ np.linalg.solve(mixture.covariances[i][p, p], query - mixture.means[i, p])
        for i in range(mixture.n_components)
    ]
    return h, h @ np.array(conditional_means)


def test_task_model_gmr_matches_closed_form(two_component_model):
    model = two_component_model
    assert (model.n_params, model.n_dof, model.param_dims) == (2, 1, [4, 5])
    queries = np.array([[-0.5, 0.0], [0.0, 0.15], [0.4, 0.2], [1.5, -1.0]])
    predicted = model.predict_vectors(queries)
    assert predicted.shape == (4, N_TRAJ)
    weights = []
    for query, row in zip(queries, predicted, strict=True):
        h, expected = closed_form_gmr(model.mixture, query)
        weights.append(h)
        np.testing.assert_allclose(row, expected, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(model.predict(query).to_vector(), expected, atol=1e-10)
    weights = np.array(weights)
    assert weights[:, 0].max() > 0.2 and weights[:, 1].max() > 0.2  # both components matter


def test_task_model_rejects_a_query_of_the_wrong_size(two_component_model):
    with pytest.raises(ValueError, match="takes 2 task parameters, got 3"):
        two_component_model.predict_vectors(np.zeros((1, 3)))


# --- TaskModel.save / load -----------------------------------------------------------------


def test_save_load_round_trip(two_component_model, tmp_path):
    path = tmp_path / "model.npz"
    two_component_model.save(path)
    with np.load(path, allow_pickle=False) as data:  # arrays only, no pickled objects
        assert all(data[name].dtype != object for name in data.files)
    loaded = TaskModel.load(path, scenario="reaching", n_dof=1, n_params=2)
    assert loaded.scenario == "reaching"
    assert loaded.n_traj == N_TRAJ
    assert loaded.reconstruction_covar == two_component_model.reconstruction_covar
    for name in ("priors", "means", "covariances"):
        np.testing.assert_array_equal(
            getattr(loaded.mixture, name), getattr(two_component_model.mixture, name)
        )
    np.testing.assert_array_equal(loaded.trajectory_priors, [1.0])
    query = np.array([[0.1, 0.2]])
    np.testing.assert_array_equal(
        loaded.predict_vectors(query), two_component_model.predict_vectors(query)
    )


def rewrite(path, **changes):
    """Rewrite an .npz with some arrays replaced (value None drops the array)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    for name, value in changes.items():
        if value is None:
            arrays.pop(name)
        else:
            arrays[name] = value
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    ("load_kwargs", "changes", "match"),
    [
        ({"scenario": "wam"}, {}, "learnt in scenario 'reaching', not 'wam'"),
        ({"n_dof": 3}, {}, "n_dof = 1 but the scenario needs 3"),
        ({"n_params": 6}, {}, "n_params = 2 but the scenario needs 6"),
        (
            {},
            {"format_version": np.array(MODEL_FORMAT_VERSION + 1)},
            f"format version {MODEL_FORMAT_VERSION + 1}",
        ),
        ({}, {"input_features": np.array("cubic")}, "input_features is not linear or quadratic"),
        ({}, {"feature_scale": None}, r"missing feature_scale\)"),
        ({}, {"covariances": None}, r"missing covariances\)"),
        ({}, {"scenario": None, "n_dof": None}, "missing scenario, n_dof"),
        ({}, {"n_params": np.array(5)}, "stored dimensions do not match"),
        ({}, {"covariances": np.zeros((2, 6, 6))}, "inconsistent model arrays"),
    ],
    ids=[
        "other_scenario",
        "other_n_dof",
        "other_n_params",
        "format_version",
        "unknown_features",
        "missing_feature_scale",
        "missing_array",
        "missing_arrays",
        "wrong_stored_dims",
        "singular_covariances",
    ],
)
def test_load_refuses(two_component_model, tmp_path, load_kwargs, changes, match):
    path = tmp_path / "model.npz"
    two_component_model.save(path)
    if changes:
        rewrite(path, **changes)
    with pytest.raises(ModelFileError, match=match) as error:
        TaskModel.load(path, **load_kwargs)
    assert str(path) in str(error.value)


def test_load_refuses_files_that_are_not_model_npz(tmp_path):
    text = tmp_path / "model.npz"
    text.write_text("not an archive\n")
    with pytest.raises(ModelFileError, match=r"not a readable \.npz"):
        TaskModel.load(text)
    single = tmp_path / "array.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(ModelFileError, match=r"single \.npy array, not an \.npz archive"):
        TaskModel.load(single)
    with pytest.raises(ModelFileError, match="no such model file"):
        TaskModel.load(tmp_path / "missing.npz")
    other = tmp_path / "demos.npz"
    np.savez(other, t=np.arange(3.0))
    with pytest.raises(ModelFileError, match="not a tpdrake model"):
        TaskModel.load(other)


# --- fit_task_model -------------------------------------------------------------------------


def test_fit_task_model_with_one_component_is_global_linear_regression():
    rng = np.random.default_rng(4)
    task_vectors, A, b = linear_dataset(rng, n_points=30, n_traj=4, n_params=2)
    model = fit_task_model(
        task_vectors,
        4,
        np.array([1.0]),
        scenario="test",
        n_components=1,
        rng=np.random.default_rng(0),
        reg_covar=1e-12,
    )
    queries = rng.uniform(-1.0, 1.0, size=(4, 2))
    np.testing.assert_allclose(model.predict_vectors(queries), queries @ A.T + b, atol=1e-7)
    np.testing.assert_allclose(model.mixture.means[0], task_vectors.mean(axis=0), atol=1e-12)


def test_fit_task_model_refuses_more_components_than_task_vectors():
    task_vectors, _, _ = linear_dataset(np.random.default_rng(0), n_points=3, n_traj=4)
    with pytest.raises(ValueError, match="4 task-model components for 3 task vectors"):
        fit_task_model(
            task_vectors,
            4,
            np.array([1.0]),
            scenario="test",
            n_components=4,
            rng=np.random.default_rng(0),
        )


# --- K* sized by the data (select_n_components, n_components="auto") ----------------------


def separated_mixture(rng, n_components, n_per_component=40, n_features=4, separation=8.0):
    """Full-rank isotropic clusters, unit spread, centres ``separation`` apart."""
    centres = separation * np.eye(n_features)[:n_components]
    return np.vstack([rng.normal(c, 1.0, size=(n_per_component, n_features)) for c in centres])


def local_linear_mixture(rng, n_components, n_points=60, n_traj=32, n_params=6, noise=1e-3):
    """Task-like data, few points in many dimensions: per cluster x_t = A x_p + b + noise,
    x_p uniform in a 0.2-wide box, the boxes 0.6 apart (reaching: 62 points of 38-D)."""
    counts = np.diff(np.linspace(0, n_points, n_components + 1).astype(int))
    rows = []
    for i, count in enumerate(counts):
        x_p = rng.uniform(-0.1, 0.1, size=(count, n_params))
        x_p[:, 0] += 0.6 * i
        A, b = rng.normal(size=(n_traj, n_params)), rng.normal(size=n_traj)
        x_t = x_p @ A.T + b + noise * rng.normal(size=(count, n_traj))
        rows.append(np.hstack([x_t, x_p]))
    return np.vstack(rows)


@pytest.mark.parametrize("true_k", [1, 2, 3])
@pytest.mark.parametrize(
    "make", [separated_mixture, local_linear_mixture], ids=["full_rank_4d", "local_linear_38d"]
)
def test_auto_finds_the_number_of_components_of_a_known_mixture(make, true_k):
    for seed in range(3):
        data = make(np.random.default_rng(seed), true_k)
        selection = select_n_components(data, 4, rng=np.random.default_rng(seed))
        assert selection.criterion == "cv" and selection.n_folds == 5
        assert list(selection.candidates) == [1, 2, 3, 4]
        assert selection.n_components == true_k, selection.scores
        assert np.argmax(selection.scores) == true_k - 1


def test_bic_misses_two_clusters_in_few_points_of_high_dimension_and_cv_does_not():
    # The WAM's regime: about 40 task vectors of 33-D in two clusters (left and right).
    data = local_linear_mixture(np.random.default_rng(0), 2, n_points=40, n_traj=30, n_params=3)
    bic = select_n_components(data, 4, rng=np.random.default_rng(0), criterion="bic")
    cv = select_n_components(data, 4, rng=np.random.default_rng(0), criterion="cv")
    assert (bic.n_components, cv.n_components) == (1, 2)
    # The penalty per added component, m_1 log P, exceeds its likelihood gain.
    assert n_gmm_parameters(1, 33) * np.log(40) > np.diff(bic.scores).max() > 0


def test_bic_scores_are_the_closed_form_for_one_gaussian():
    data = separated_mixture(np.random.default_rng(3), 1, n_per_component=50)
    selection = select_n_components(data, 1, rng=np.random.default_rng(0), criterion="bic")
    mean, covariance = data.mean(axis=0), np.cov(data.T, bias=True) + 1e-6 * np.eye(4)
    log_likelihood = multivariate_normal(mean, covariance).logpdf(data).sum()
    assert n_gmm_parameters(1, 4) == 4 + 10
    np.testing.assert_allclose(
        selection.scores, [-2 * log_likelihood + 14 * np.log(50)], rtol=1e-10
    )
    assert selection.n_folds == 0


def test_cv_scores_are_held_out_log_likelihoods_for_one_gaussian():
    data = separated_mixture(np.random.default_rng(4), 1, n_per_component=23)
    selection = select_n_components(data, 1, rng=np.random.default_rng(7), n_folds=4)
    # The documented folds: np.array_split of rng.permutation(P), rng drawn first.
    folds = np.array_split(np.random.default_rng(7).permutation(23), 4)
    total = 0.0
    for fold in folds:
        training = np.delete(data, fold, axis=0)
        covariance = np.cov(training.T, bias=True) + 1e-6 * np.eye(4)
        total += multivariate_normal(training.mean(axis=0), covariance).logpdf(data[fold]).sum()
    np.testing.assert_allclose(selection.scores, [total / 23], rtol=1e-10)


def test_cv_regression_scores_are_held_out_least_squares_errors_for_one_gaussian():
    # K = 1: GMR is the linear regression of x[t] on x[p] fitted on the training folds
    # (reg_covar = 0 here, so it is exactly ordinary least squares with an intercept).
    rng = np.random.default_rng(5)
    data = local_linear_mixture(rng, 1, n_points=30, n_traj=5, n_params=2, noise=0.05)
    selection = select_n_components(
        data,
        1,
        rng=np.random.default_rng(9),
        n_folds=3,
        criterion="cv_regression",
        n_traj=5,
        reg_covar=0.0,
    )
    folds = np.array_split(np.random.default_rng(9).permutation(30), 3)
    total = 0.0
    for fold in folds:
        training = np.delete(data, fold, axis=0)
        design = np.hstack([training[:, 5:], np.ones((len(training), 1))])
        coefficients, *_ = np.linalg.lstsq(design, training[:, :5], rcond=None)
        held_out = np.hstack([data[fold, 5:], np.ones((len(fold), 1))])
        total += np.sum((held_out @ coefficients - data[fold, :5]) ** 2)
    assert selection.criterion == "cv_regression"
    np.testing.assert_allclose(selection.scores, [-total / 30], rtol=1e-8)


@pytest.mark.parametrize("true_k", [1, 2, 3])
def test_cv_regression_finds_the_number_of_local_linear_maps(true_k):
    for seed in range(3):
        data = local_linear_mixture(np.random.default_rng(seed), true_k, n_points=60)
        selection = select_n_components(
            data, 4, rng=np.random.default_rng(seed), criterion="cv_regression", n_traj=32
        )
        assert selection.n_components == true_k, selection.scores


def test_cv_regression_needs_the_trajectory_columns():
    data = local_linear_mixture(np.random.default_rng(0), 1, n_points=20, n_traj=4, n_params=2)
    with pytest.raises(ValueError, match="cv_regression needs 0 < n_traj < 6"):
        select_n_components(data, 2, rng=np.random.default_rng(0), criterion="cv_regression")


def test_candidates_are_capped_by_the_training_folds():
    data = separated_mixture(np.random.default_rng(0), 1, n_per_component=6)
    selection = select_n_components(data, 10, rng=np.random.default_rng(0), n_folds=3)
    assert list(selection.candidates) == [1, 2, 3, 4]  # 4 points per training set


def test_fit_task_model_auto_records_k_and_the_scores_deterministically():
    data = local_linear_mixture(np.random.default_rng(1), 2, n_points=40, n_traj=8, n_params=3)

    def fit(seed):
        return fit_task_model(
            data,
            8,
            np.array([0.5, 0.5]),
            scenario="test",
            n_components="auto",
            max_components=3,
            rng=np.random.default_rng(seed),
        )

    model = fit(11)
    assert model.selection is not None
    assert model.mixture.n_components == model.selection.n_components == 2
    assert list(model.selection.candidates) == [1, 2, 3]
    again = fit(11)
    np.testing.assert_array_equal(again.selection.scores, model.selection.scores)
    np.testing.assert_array_equal(again.mixture.means, model.mixture.means)
    fixed = fit_task_model(
        data, 8, np.array([0.5, 0.5]), scenario="test", n_components=2, rng=np.random.default_rng(0)
    )
    assert fixed.selection is None


def test_selection_rejects_bad_settings():
    data = separated_mixture(np.random.default_rng(0), 1)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_components is 'five'; use an integer >= 1 or auto"):
        fit_task_model(data, 2, np.array([1.0]), scenario="t", n_components="five", rng=rng)
    with pytest.raises(ValueError, match="criterion is 'aic'; use one of cv, cv_regression, bic"):
        select_n_components(data, 2, rng=np.random.default_rng(0), criterion="aic")
    with pytest.raises(ValueError, match="max_components is 0"):
        select_n_components(data, 0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="1 cross-validation folds for 40 task vectors"):
        select_n_components(data, 2, rng=np.random.default_rng(0), n_folds=1)


# --- how sure the model is: predict_with_covariance, out_of_distribution ------------------


def test_predict_with_covariance_matches_the_gmr_library(two_component_model):
    model = two_component_model
    reference = GMM(
        n_components=2,
        priors=model.mixture.priors,
        means=model.mixture.means,
        covariances=model.mixture.covariances,
    )
    for query in ([-0.5, 0.0], [0.0, 0.15], [1.5, -1.0]):
        mean, covariance = model.predict_with_covariance(np.array(query))
        expected = reference.condition(model.param_dims, np.array(query)).to_mvn()
        np.testing.assert_allclose(mean, expected.mean, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(covariance, expected.covariance, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(mean, model.predict_vectors(np.array([query]))[0], atol=1e-12)
        assert covariance.shape == (N_TRAJ, N_TRAJ)
        np.testing.assert_array_equal(covariance, covariance.T)
        assert np.linalg.eigvalsh(covariance).min() > 0


def test_predict_with_covariance_of_one_gaussian_is_the_schur_complement():
    rng = np.random.default_rng(8)
    factor = rng.normal(size=(6, 6))
    covariance = factor @ factor.T + 0.1 * np.eye(6)
    means = rng.normal(size=(1, 6))
    model = TaskModel(
        scenario="t",
        mixture=GaussianMixture(np.array([1.0]), means, covariance[None]),
        n_traj=N_TRAJ,
        trajectory_priors=np.array([1.0]),
        reconstruction_covar=1e-4,
    )
    t, p = slice(0, N_TRAJ), slice(N_TRAJ, None)
    query = np.array([0.3, -0.2])
    mean, conditional = model.predict_with_covariance(query)
    gain = covariance[t, p] @ np.linalg.inv(covariance[p, p])
    np.testing.assert_allclose(mean, means[0, t] + gain @ (query - means[0, p]), atol=1e-12)
    np.testing.assert_allclose(conditional, covariance[t, t] - gain @ covariance[p, t], atol=1e-12)
    with pytest.raises(ValueError, match="takes 2 task parameters, got shape"):
        model.predict_with_covariance(np.zeros(3))


def test_mahalanobis_distances_match_a_plain_solve(two_component_model):
    model = two_component_model
    query = np.array([0.7, -0.4])
    expected = []
    for mean, covariance in zip(model.mixture.means, model.mixture.covariances, strict=True):
        residual = query - mean[N_TRAJ:]
        expected.append(np.sqrt(residual @ np.linalg.solve(covariance[N_TRAJ:, N_TRAJ:], residual)))
    np.testing.assert_allclose(model.task_mahalanobis_distances(query), expected, rtol=1e-12)
    assert model.out_of_distribution(query)[1] == pytest.approx(min(expected), rel=1e-12)


def test_out_of_distribution_threshold_is_the_chi_square_quantile(two_component_model):
    threshold = two_component_model.out_of_distribution_threshold()
    assert threshold == pytest.approx(np.sqrt(13.815510557964274))  # chi2(0.999, 2 dof)
    assert two_component_model.out_of_distribution_threshold(0.5) == pytest.approx(
        np.sqrt(2 * np.log(2))  # chi2 with 2 dof is exponential with mean 2
    )


def test_default_threshold_flags_queries_drawn_from_the_model_at_the_quantile_rate():
    """Task parameters drawn from a one-component model are flagged with probability 1 - p.

    The default quantile makes the warning rare on queries like the training data.
    """
    rng = np.random.default_rng(3)
    dim = N_TRAJ + N_PARAMS
    factor = rng.normal(size=(dim, dim))
    mixture = GaussianMixture(
        np.ones(1), rng.normal(size=(1, dim)), [factor @ factor.T + np.eye(dim)]
    )
    model = TaskModel(
        scenario="t", mixture=mixture, n_traj=N_TRAJ, trajectory_priors=np.ones(1),
        reconstruction_covar=1e-4,
    )  # fmt: skip
    n_draws = 1500
    draws = mixture.marginal(model.param_dims).sample(n_draws, rng)
    for probability in (0.9, None):  # None: the default quantile
        rate = 1.0 - (probability or OUT_OF_DISTRIBUTION_PROBABILITY)
        flagged = sum(model.out_of_distribution(query, probability)[0] for query in draws)
        # binomial: within 4 standard deviations (and 2 queries for the default's rare flags)
        assert abs(flagged - n_draws * rate) <= max(4.0 * np.sqrt(n_draws * rate), 2.0)
    assert model.out_of_distribution(mixture.means[0, N_TRAJ:])[0] is False


def box_model(rng, n_params, n_points=400):
    """A K* = 1 task model fitted on task parameters uniform in the unit box [0, 1]^Np."""
    x_p = rng.uniform(0.0, 1.0, size=(n_points, n_params))
    x_t = np.column_stack([x_p.sum(axis=1), x_p[:, 0] - x_p[:, -1], x_p[:, 0] ** 2, x_p[:, 1]])
    return fit_task_model(
        np.hstack([x_t, x_p]), 4, np.array([1.0]), scenario="t", n_components=1, rng=rng
    )


@pytest.mark.parametrize("n_params", [3, 6])
def test_out_of_distribution_fires_far_away_and_not_on_demonstrated_queries(n_params):
    rng = np.random.default_rng(n_params)
    model = box_model(rng, n_params)
    # Demonstrated: the centre, random points and every corner of the box stay inside.
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * n_params)).reshape(n_params, -1).T
    for query in np.vstack(
        [np.full((1, n_params), 0.5), rng.uniform(size=(50, n_params)), corners]
    ):
        outside, distance = model.out_of_distribution(query)
        assert not outside and distance <= model.out_of_distribution_threshold()
    # Half the box's width beyond it in one dimension: inside; in two at once: outside.
    one_out = np.full(n_params, 0.5)
    one_out[0] = 1.5
    assert not model.out_of_distribution(one_out)[0]
    two_out = one_out.copy()
    two_out[1] = 1.5
    assert model.out_of_distribution(two_out)[0]
    # Far away (2 m): outside.
    outside, distance = model.out_of_distribution(np.full(n_params, 2.5))
    assert outside and distance > 3 * model.out_of_distribution_threshold()


def test_out_of_distribution_warning_names_the_distance_and_the_threshold():
    model = box_model(np.random.default_rng(0), 3)
    assert model.out_of_distribution_warning(np.full(3, 0.5)) is None
    message = model.out_of_distribution_warning(np.array([2.5, 2.5, 2.5]))
    distance = model.out_of_distribution(np.array([2.5, 2.5, 2.5]))[1]
    assert message is not None and "\n" not in message
    assert f"Mahalanobis distance {distance:.2f}" in message
    assert "beyond 4.03, the chi-square 0.999 quantile for 3 parameters" in message
    assert "linear extrapolation" in message


# --- quadratic input features ---------------------------------------------------------------


def fit_model(task_vectors, n_traj, *, seed=0, **options):
    """fit_task_model with one trajectory component's priors and scenario "test"."""
    options.setdefault("n_components", 1)
    return fit_task_model(task_vectors, n_traj, np.array([1.0]), scenario="test",
                          rng=np.random.default_rng(seed), **options)  # fmt: skip


def quadratic_dataset(rng, n_points=50, n_traj=6, n_params=3):
    """Task vectors whose trajectory part is an exact quadratic of the task parameters."""
    x_p = rng.uniform(0.2, 0.6, size=(n_points, n_params))
    pairs = [(i, j) for i in range(n_params) for j in range(i, n_params)]
    A = rng.normal(size=(n_traj, n_params))
    B = rng.normal(size=(n_traj, len(pairs))) * 5.0
    b = rng.normal(size=n_traj)

    def truth(x):
        x = np.atleast_2d(x)
        monomials = np.column_stack([x[:, i] * x[:, j] for i, j in pairs])
        return x @ A.T + monomials @ B.T + b

    return np.hstack([truth(x_p), x_p]), truth


def test_quadratic_features_are_the_monomials_of_the_standardised_parameters():
    features = QuadraticFeatures(np.array([1.0, -2.0]), np.array([0.5, 4.0]))
    x = np.array([[2.0, 2.0], [1.0, -2.0]])
    expected = []
    for row in x:  # plain loops
        z = [(row[0] - 1.0) / 0.5, (row[1] + 2.0) / 4.0]
        w = (0.5 + 4.0) / 2  # the mean scale
        expected.append([row[0], row[1], w * z[0] * z[0], w * z[0] * z[1], w * z[1] * z[1]])
    np.testing.assert_allclose(features(x), expected)
    assert features.n_params == 2 and features.n_inputs == 5
    fitted = QuadraticFeatures.fit(np.array([[1.0, 3.0], [3.0, 3.0]]))
    np.testing.assert_allclose(fitted.centre, [2.0, 3.0])
    np.testing.assert_allclose(fitted.scale, [1.0, 1.0])  # a constant column gets scale 1
    with pytest.raises(ValueError, match="scale finite and > 0"):
        QuadraticFeatures(np.zeros(2), np.array([1.0, 0.0]))


def test_quadratic_task_model_with_one_component_is_least_squares_on_the_monomials():
    rng = np.random.default_rng(11)
    task_vectors, truth = quadratic_dataset(rng)
    n_traj = 6
    quadratic = fit_model(task_vectors, n_traj, reg_covar=1e-14, input_features="quadratic")
    linear = fit_model(task_vectors, n_traj, reg_covar=1e-14)
    queries = rng.uniform(0.2, 0.6, size=(5, 3))
    # Independent: ordinary least squares on [1, x, x_i x_j] (raw monomials).
    x_p = task_vectors[:, n_traj:]
    pairs = [(i, j) for i in range(3) for j in range(i, 3)]

    def design(x):
        return np.column_stack([np.ones(len(x)), x, *[x[:, i] * x[:, j] for i, j in pairs]])

    coefficients, *_ = np.linalg.lstsq(design(x_p), task_vectors[:, :n_traj], rcond=None)
    np.testing.assert_allclose(
        quadratic.predict_vectors(queries), design(queries) @ coefficients, atol=1e-6
    )
    np.testing.assert_allclose(quadratic.predict_vectors(queries), truth(queries), atol=1e-6)
    assert np.abs(linear.predict_vectors(queries) - truth(queries)).max() > 1e-3
    assert quadratic.input_features == "quadratic" and quadratic.n_params == 3
    assert quadratic.mixture.n_features == n_traj + 9
    assert quadratic.param_dims == [6, 7, 8] and quadratic.input_dims == list(range(6, 15))
    mean, covariance = quadratic.predict_with_covariance(queries[0])
    np.testing.assert_allclose(mean, quadratic.predict_vectors(queries[:1])[0], atol=1e-12)
    assert covariance.shape == (n_traj, n_traj)


def test_quadratic_model_out_of_distribution_uses_the_task_parameters_only():
    rng = np.random.default_rng(12)
    task_vectors, _ = quadratic_dataset(rng, n_points=200)
    model = fit_model(task_vectors, 6, input_features="quadratic")
    x_p = task_vectors[:, 6:]
    query = np.array([0.5, 0.3, 0.4])
    covariance = np.cov(x_p.T, bias=True) + 1e-6 * np.eye(3)
    expected = np.sqrt((query - x_p.mean(0)) @ np.linalg.solve(covariance, query - x_p.mean(0)))
    np.testing.assert_allclose(model.task_mahalanobis_distances(query), [expected], rtol=1e-6)
    assert model.out_of_distribution_warning(x_p[0]) is None
    warning = model.out_of_distribution_warning(np.array([2.0, 2.0, 2.0]))
    assert warning is not None and "quadratic extrapolation" in warning


def test_quadratic_model_round_trip_and_version_1_files_read_as_linear(
    two_component_model, tmp_path
):
    rng = np.random.default_rng(13)
    task_vectors, _ = quadratic_dataset(rng)
    model = fit_model(task_vectors, 6, n_components=2, input_features="quadratic")
    path = tmp_path / "quadratic.npz"
    model.save(path)
    loaded = TaskModel.load(path, scenario="test", n_params=3)
    assert loaded.input_features == "quadratic"
    np.testing.assert_array_equal(loaded.features.centre, model.features.centre)
    queries = rng.uniform(0.2, 0.6, size=(4, 3))
    np.testing.assert_array_equal(loaded.predict_vectors(queries), model.predict_vectors(queries))
    old = tmp_path / "version1.npz"
    two_component_model.save(old)
    rewrite(
        old,
        format_version=np.array(1),
        input_features=None,
        feature_centre=None,
        feature_scale=None,
    )
    read = TaskModel.load(old)
    assert read.input_features == "linear"
    np.testing.assert_array_equal(
        read.predict_vectors(np.array([[0.1, 0.2]])),
        two_component_model.predict_vectors(np.array([[0.1, 0.2]])),
    )


def test_cv_regression_score_of_one_gaussian_is_held_out_least_squares():
    rng = np.random.default_rng(14)
    task_vectors, _ = quadratic_dataset(rng, n_points=30)
    folds = np.array_split(rng.permutation(30), 5)
    score = cv_regression_score(task_vectors, 6, 1, folds, np.random.default_rng(0),
                                {"reg_covar": 1e-12})  # fmt: skip
    total = 0.0
    for fold in folds:  # independent: ordinary least squares with an intercept
        train = np.setdiff1d(np.arange(30), fold)
        design = np.column_stack([np.ones(train.size), task_vectors[train, 6:]])
        coefficients, *_ = np.linalg.lstsq(design, task_vectors[train, :6], rcond=None)
        held = np.column_stack([np.ones(len(fold)), task_vectors[fold, 6:]])
        total += np.sum((held @ coefficients - task_vectors[fold, :6]) ** 2)
    np.testing.assert_allclose(score, -total / 30, rtol=1e-6)


def test_auto_input_features_pick_quadratic_for_a_bend_and_linear_for_few_noisy_points():
    rng = np.random.default_rng(15)
    bent, _ = quadratic_dataset(rng, n_points=60)
    chosen, scores, _ = choose_input_features(bent, 6, 1, rng=np.random.default_rng(1))
    assert chosen == "quadratic" and scores["quadratic"] > scores["linear"]
    model = fit_model(bent, 6, seed=2, input_features="auto")
    assert model.input_features == "quadratic"
    assert set(model.feature_scores) == {"linear", "quadratic"}
    # A linear map seen through noise at 12 points: 10 quadratic coefficients per output
    # on ~10 training points fit the noise.
    flat, _, _ = linear_dataset(rng, n_points=12, n_traj=6, n_params=3)
    flat[:, :6] += rng.normal(scale=0.05, size=(12, 6))
    chosen, scores, _ = choose_input_features(flat, 6, 1, rng=np.random.default_rng(3))
    assert chosen == "linear" and scores["linear"] > scores["quadratic"]
    model = fit_model(flat, 6, seed=4, input_features="auto")
    assert model.input_features == "linear" and model.features is None
    with pytest.raises(ValueError, match="selection cv_regression"):
        fit_model(flat, 6, n_components="auto", seed=4, input_features="auto", selection="cv")


def test_auto_inputs_and_auto_components_choose_k_once_with_the_inputs():
    rng = np.random.default_rng(16)
    bent, _ = quadratic_dataset(rng, n_points=80)
    chosen, scores, selection = choose_input_features(
        bent,
        6,
        "auto",
        rng=np.random.default_rng(5),
        max_components=3,
        fit_options={
            "n_init": 5,
            "max_iter": 200,
            "tol": 1e-8,
            "reg_covar": 1e-6,
        },  # fit_task_model's
    )
    assert chosen == "quadratic"
    assert selection is not None and selection.criterion == "cv_regression"
    assert float(selection.scores.max()) == scores["quadratic"]
    assert selection.n_components == int(selection.candidates[np.argmax(selection.scores)])
    model = fit_model(bent, 6, n_components="auto", max_components=3, seed=5,
                      input_features="auto")  # fmt: skip
    # The model keeps that selection: K* is not chosen a second time.
    assert model.selection is not None
    np.testing.assert_array_equal(model.selection.scores, selection.scores)
    assert model.mixture.n_components == selection.n_components
