"""The single-Gaussian type and the linear-algebra helpers against independent references.

References: scipy.stats.multivariate_normal (densities), gmr's MVN (conditioning),
the closed-form conditional written with numpy.linalg.solve, brute-force distances.
"""

import numpy as np
import pytest
import scipy.stats
from gmr import MVN

from tpdrake.numerics.gaussian import Gaussian
from tpdrake.numerics.linalg import squared_distances, squared_mahalanobis


def random_spd(rng, n, batch=()):
    a = rng.normal(size=(*batch, n, n))
    return a @ np.swapaxes(a, -1, -2) / n + 0.5 * np.eye(n)


def closed_form_conditional(mean, covariance, inputs, x):
    """mu_O + S_OI S_II^-1 (x - mu_I) and S_OO - S_OI S_II^-1 S_IO with np.linalg.solve."""
    outputs = [d for d in range(mean.size) if d not in inputs]
    s_ii = covariance[np.ix_(inputs, inputs)]
    s_oi = covariance[np.ix_(outputs, inputs)]
    s_oo = covariance[np.ix_(outputs, outputs)]
    conditional_mean = mean[outputs] + s_oi @ np.linalg.solve(s_ii, x - mean[inputs])
    return conditional_mean, s_oo - s_oi @ np.linalg.solve(s_ii, s_oi.T)


def test_log_density_is_scipys_for_one_and_a_batch():
    rng = np.random.default_rng(0)
    means, covariances = rng.normal(size=(3, 4)), random_spd(rng, 4, (3,))
    X = rng.normal(size=(6, 4))
    batch = Gaussian(means, covariances).log_density(X)  # (3, 6)
    for k in range(3):
        reference = scipy.stats.multivariate_normal(means[k], covariances[k]).logpdf(X)
        np.testing.assert_allclose(batch[k], reference, rtol=1e-12)
        np.testing.assert_allclose(
            Gaussian(means[k], covariances[k]).log_density(X), reference, rtol=1e-12
        )


def test_squared_mahalanobis_is_the_quadratic_form():
    rng = np.random.default_rng(1)
    mean, covariance = rng.normal(size=5), random_spd(rng, 5)
    X = rng.normal(size=(7, 5))
    expected = [float((x - mean) @ np.linalg.solve(covariance, x - mean)) for x in X]
    np.testing.assert_allclose(Gaussian(mean, covariance).squared_mahalanobis(X), expected)


def test_marginal_keeps_the_sub_blocks_in_the_order_given():
    rng = np.random.default_rng(2)
    mean, covariance = rng.normal(size=5), random_spd(rng, 5)
    marginal = Gaussian(mean, covariance).marginal([3, 0])
    np.testing.assert_array_equal(marginal.mean, mean[[3, 0]])
    np.testing.assert_array_equal(marginal.covariance, covariance[np.ix_([3, 0], [3, 0])])


@pytest.mark.parametrize("inputs", [[0], [1, 3], [4, 0, 2]])
def test_condition_is_gmrs_mvn_condition_and_the_closed_form(inputs):
    rng = np.random.default_rng(len(inputs))
    mean, covariance = rng.normal(size=5), random_spd(rng, 5)
    gaussian = Gaussian(mean, covariance)
    X = rng.normal(size=(4, len(inputs)))
    many = gaussian.condition(inputs, X)
    for n, x in enumerate(X):
        expected_mean, expected_covariance = closed_form_conditional(mean, covariance, inputs, x)
        reference = MVN(mean=mean, covariance=covariance).condition(inputs, x)
        one = gaussian.condition(inputs, x)
        for conditional_mean in (many.mean[n], one.mean):
            np.testing.assert_allclose(conditional_mean, expected_mean, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(conditional_mean, reference.mean, rtol=1e-10, atol=1e-12)
        for conditional_covariance in (many.covariance, one.covariance):
            np.testing.assert_allclose(conditional_covariance, expected_covariance, atol=1e-12)
            np.testing.assert_allclose(conditional_covariance, reference.covariance, atol=1e-10)


def test_a_batch_conditions_each_gaussian_on_its_own_point():
    rng = np.random.default_rng(3)
    means, covariances = rng.normal(size=(4, 5)), random_spd(rng, 5, (4,))
    points = rng.normal(size=(4, 2))
    batch = Gaussian(means, covariances).condition([1, 2], points[:, None, :])
    assert batch.mean.shape == (4, 1, 3) and batch.covariance.shape == (4, 3, 3)
    for k in range(4):
        single = Gaussian(means[k], covariances[k]).condition([1, 2], points[k])
        np.testing.assert_allclose(batch.mean[k, 0], single.mean, atol=1e-12)
        np.testing.assert_allclose(batch.covariance[k], single.covariance, atol=1e-12)


def test_condition_needs_only_the_input_block_to_be_positive_definite():
    """Three points in 6-D: the full covariance is singular, the regularised input block is not."""
    rng = np.random.default_rng(4)
    points = rng.normal(size=(3, 6))
    mean = points.mean(axis=0)
    covariance = np.cov(points.T, bias=True)
    covariance[4:, 4:] += 1e-3 * np.eye(2)
    gaussian = Gaussian(mean, covariance)
    x = rng.normal(size=2)
    expected_mean, _ = closed_form_conditional(mean, covariance, [4, 5], x)
    np.testing.assert_allclose(gaussian.condition([4, 5], x).mean, expected_mean, atol=1e-10)
    with pytest.raises(ValueError, match="not symmetric positive-definite"):
        _ = gaussian.cholesky


def test_invalid_gaussians_and_queries_are_refused():
    with pytest.raises(ValueError, match="shape"):
        Gaussian(np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match="NaN or inf"):
        Gaussian(np.array([0.0, np.nan]), np.eye(2))
    gaussian = Gaussian(np.zeros(3), np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="input block"):
        gaussian.condition([1], np.zeros(1))
    with pytest.raises(ValueError, match="every dimension"):
        gaussian.condition([0, 1, 2], np.zeros(3))
    with pytest.raises(ValueError, match="without repeats"):
        gaussian.marginal([0, 0])
    with pytest.raises(ValueError, match="lie in"):
        gaussian.marginal([3])


def test_squared_distances_are_brute_force_and_never_negative():
    rng = np.random.default_rng(5)
    X, Y = rng.normal(size=(6, 4)) * 1e3, rng.normal(size=(5, 4)) * 1e3
    brute = np.array([[np.sum((x - y) ** 2) for y in Y] for x in X])
    np.testing.assert_allclose(squared_distances(X, Y), brute, rtol=1e-9)
    assert np.all(squared_distances(X, X) >= 0.0)


def test_squared_mahalanobis_sums_over_frames():
    rng = np.random.default_rng(6)
    n_frames, n_components, n_features, n_points = 3, 2, 4, 5
    covariances = random_spd(rng, n_features, (n_frames, n_components))
    whitening = np.linalg.inv(np.linalg.cholesky(covariances))
    residuals = rng.normal(size=(n_frames, n_components, n_features, n_points))
    expected = np.zeros((n_components, n_points))
    for j in range(n_frames):
        for k in range(n_components):
            for n in range(n_points):
                r = residuals[j, k, :, n]
                expected[k, n] += r @ np.linalg.solve(covariances[j, k], r)
    np.testing.assert_allclose(squared_mahalanobis(whitening, residuals), expected, rtol=1e-12)
