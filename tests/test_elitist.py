"""The elite selection and the elitist predictive traces against plain per-query computations."""

import numpy as np
import pytest

from tpdrake.numerics.elitist import (
    elite_count,
    elite_gaussian,
    elite_indices,
    elitist_predictive_traces,
    elitist_regression,
)

N_TRAJ = 5


def dataset(rng, n_points=30, n_params=3):
    params = rng.uniform(-1.0, 1.0, size=(n_points, n_params))
    curved = np.column_stack(
        [np.sin(2.0 * params[:, 0]), params[:, 1] ** 2, params.sum(axis=1), params[:, 2] ** 3]
    )
    traj = np.hstack([curved, rng.normal(scale=0.05, size=(n_points, 1))])
    return np.hstack([traj, params])


def plain_trace(task_vectors, query, fraction, regularization):
    """One query: nearest points by a sorted list of distances, np.cov, solves."""
    params = task_vectors[:, N_TRAJ:]
    order = sorted(range(len(params)), key=lambda n: (float(np.sum((params[n] - query) ** 2)), n))
    count = elite_count(len(params), fraction)
    elite = task_vectors[order[:count]]
    cov = np.cov(elite.T, bias=True)
    s_tt, s_tp = cov[:N_TRAJ, :N_TRAJ], cov[:N_TRAJ, N_TRAJ:]
    s_pp = cov[N_TRAJ:, N_TRAJ:] + regularization * np.eye(len(query))
    offset = query - elite[:, N_TRAJ:].mean(axis=0)
    spread = np.trace(s_tt - s_tp @ np.linalg.solve(s_pp, s_tp.T))
    return spread * (1.0 + (1.0 + offset @ np.linalg.solve(s_pp, offset)) / count)


@pytest.mark.parametrize("fraction", [0.5, 0.3])
def test_predictive_traces_are_the_plain_computation(fraction):
    rng = np.random.default_rng(0)
    data = dataset(rng)
    queries = rng.uniform(-1.2, 1.2, size=(20, 3))
    traces = elitist_predictive_traces(data, N_TRAJ, queries, fraction=fraction)
    expected = [plain_trace(data, q, fraction, 1e-6) for q in queries]
    np.testing.assert_allclose(traces, expected, rtol=1e-9)


def test_batched_elite_selection_is_the_per_query_one():
    rng = np.random.default_rng(1)
    params = rng.normal(size=(25, 2))
    queries = rng.normal(size=(10, 2))
    batch = elite_indices(params, queries, 0.5)
    assert batch.shape == (10, 12)
    for query, indices in zip(queries, batch, strict=True):
        np.testing.assert_array_equal(indices, elite_indices(params, query, 0.5))


def test_elite_selection_orders_far_offset_near_ties_exactly():
    """Far from the origin the expanded |x|^2 - 2 x.y + |y|^2 loses the digits that order them."""
    params = 1e8 + np.array([[0.0], [1.0], [2.0], [3.0], [4.0], [5.0]])
    query = np.array([1e8 + 1.4])
    np.testing.assert_array_equal(elite_indices(params, query, 0.5), [1, 2, 0])
    np.testing.assert_array_equal(elite_indices(params, query[None], 0.5), [[1, 2, 0]])


def test_regression_and_traces_use_the_same_elite_gaussian():
    """The regression is the conditional mean, the trace the conditional spread, of one Gaussian."""
    rng = np.random.default_rng(2)
    data = dataset(rng)
    query = np.array([0.2, -0.3, 0.1])
    gaussian = elite_gaussian(data, N_TRAJ, elite_indices(data[:, N_TRAJ:], query, 0.5), 1e-6)
    conditional = gaussian.condition(range(N_TRAJ, data.shape[1]), query)
    np.testing.assert_array_equal(elitist_regression(data, N_TRAJ, query), conditional.mean)
    count = elite_count(len(data), 0.5)
    d2 = gaussian.marginal(range(N_TRAJ, data.shape[1])).squared_mahalanobis(query[None])[0]
    expected = np.trace(conditional.covariance) * (1.0 + (1.0 + d2) / count)
    np.testing.assert_allclose(
        elitist_predictive_traces(data, N_TRAJ, query[None]), [expected], rtol=1e-10
    )


def test_exactly_linear_data_leave_no_spread():
    rng = np.random.default_rng(3)
    params = rng.normal(size=(20, 3))
    linear = np.hstack([params @ rng.normal(size=(3, N_TRAJ)) + 1.0, params])
    traces = elitist_predictive_traces(linear, N_TRAJ, params[:4], regularization=1e-12)
    assert np.all(traces < 1e-9)
