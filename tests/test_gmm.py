"""Tests of tpdrake.numerics.gmm against independent references.

References: scikit-learn's GaussianMixture (EM), scipy.stats (densities and a
plain-loop tensor EM written here), the gmr library and the closed-form
Gaussian conditional (GMR), scipy.integrate.quad (normalisation).
"""

import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.special
import scipy.stats
from gmr import GMM
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from sklearn.exceptions import ConvergenceWarning as SklearnConvergenceWarning
from sklearn.mixture import GaussianMixture as SklearnGaussianMixture

from tpdrake.numerics.gmm import (
    ConvergenceWarning,
    GaussianMixture,
    fit_gmm,
    fit_tensor_gmm,
)

ADVICE = "decrease n_components or increase reg_covar"


def clustered_data(rng, n_per_cluster=100, n_features=3, n_clusters=3, spread=4.0):
    """Well-separated Gaussian clusters with random shapes, shape (n_clusters * n, D)."""
    blocks = []
    for index in range(n_clusters):
        shape = rng.normal(size=(n_features, n_features)) * 0.5 + np.eye(n_features)
        centre = spread * index * np.ones(n_features) + rng.normal(size=n_features)
        blocks.append(rng.normal(size=(n_per_cluster, n_features)) @ shape.T + centre)
    return np.concatenate(blocks)


def random_spd(rng, n_components, n_features):
    """Well-conditioned random SPD matrices, shape (K, D, D): A A^T / D + I."""
    a = rng.normal(size=(n_components, n_features, n_features))
    return a @ np.swapaxes(a, -1, -2) / n_features + np.eye(n_features)


def random_mixture(rng, n_components, n_features):
    priors = rng.uniform(0.5, 1.5, size=n_components)
    return GaussianMixture(
        priors / priors.sum(),
        rng.normal(size=(n_components, n_features)),
        random_spd(rng, n_components, n_features),
    )


# ---------------------------------------------------------------------------
# fit_gmm vs scikit-learn
# ---------------------------------------------------------------------------


def sklearn_from(init, n_iter, reg_covar):
    return SklearnGaussianMixture(
        n_components=init.n_components,
        covariance_type="full",
        reg_covar=reg_covar,
        max_iter=n_iter,
        tol=0.0,
        weights_init=init.priors,
        means_init=init.means,
        precisions_init=np.linalg.inv(init.covariances),  # reference code may invert
        init_params="random_from_data",  # overridden by the three *_init above
    )


def test_fit_gmm_matches_sklearn_after_same_iterations():
    # reg_covar = 0: plain EM, which scikit-learn runs (with reg_covar > 0 our
    # E-step weights the components, see test_penalised_objective_*).
    rng = np.random.default_rng(0)
    X = clustered_data(rng)
    reg_covar, n_iter = 0.0, 15
    init = fit_gmm(X, 3, rng=np.random.default_rng(1), max_iter=0, tol=0).mixture
    ours = fit_gmm(X, 3, init=init, max_iter=n_iter, tol=0, reg_covar=reg_covar)
    reference = sklearn_from(init, n_iter, reg_covar)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SklearnConvergenceWarning)
        reference.fit(X)
    # Same arithmetic up to summation order: agreement to ~1e-12 after 15 iterations.
    np.testing.assert_allclose(ours.mixture.priors, reference.weights_, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ours.mixture.means, reference.means_, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(
        ours.mixture.covariances, reference.covariances_, rtol=1e-10, atol=1e-10
    )
    # sklearn's lower_bound_ is the log-likelihood before its last M-step.
    assert ours.n_iter == n_iter and len(ours.log_likelihood) == n_iter + 1
    np.testing.assert_allclose(ours.log_likelihood[n_iter - 1], reference.lower_bound_, rtol=1e-12)
    np.testing.assert_allclose(ours.log_likelihood[-1], reference.score(X), rtol=1e-12)
    np.testing.assert_array_equal(ours.objective, ours.log_likelihood)


def test_fit_gmm_converges_at_least_as_well_as_sklearn():
    rng = np.random.default_rng(1)
    X = clustered_data(rng, n_features=4)
    ours = fit_gmm(X, 3, rng=np.random.default_rng(0), n_init=3, max_iter=500, tol=1e-9)
    reference = SklearnGaussianMixture(
        3, covariance_type="full", n_init=3, max_iter=500, tol=1e-9, random_state=0
    ).fit(X)
    assert ours.converged
    assert ours.log_likelihood[-1] >= reference.score(X) - 1e-7


def map_objective(mixture, X, reg_covar):
    """Mean log-likelihood (scipy) - reg / (2 K) sum_i tr(inv(Sigma_i)): the MAP objective / N."""
    terms = [
        np.log(prior) + scipy.stats.multivariate_normal(mean, cov).logpdf(X)
        for prior, mean, cov in zip(mixture.priors, mixture.means, mixture.covariances, strict=True)
    ]
    traces = sum(np.trace(np.linalg.inv(cov)) for cov in mixture.covariances)  # may invert
    log_prior = -0.5 * reg_covar / mixture.n_components * traces
    return scipy.special.logsumexp(np.stack(terms), axis=0).mean() + log_prior


@pytest.mark.parametrize("reg_covar", [0.0, 1e-6, 0.3])
def test_histories_are_those_of_returned_mixture(reg_covar):
    X = clustered_data(np.random.default_rng(2))
    result = fit_gmm(X, 3, rng=np.random.default_rng(0), max_iter=7, tol=0, reg_covar=reg_covar)
    np.testing.assert_allclose(
        result.log_likelihood[-1], result.mixture.log_pdf(X).mean(), rtol=1e-13
    )
    np.testing.assert_allclose(
        result.objective[-1], map_objective(result.mixture, X, reg_covar), rtol=1e-12
    )
    if reg_covar > 0.1:  # the penalty is visible
        assert result.objective[-1] < result.log_likelihood[-1] - 0.1


# ---------------------------------------------------------------------------
# Densities
# ---------------------------------------------------------------------------


def test_log_pdf_matches_scipy_mixture_sum():
    rng = np.random.default_rng(3)
    mixture = random_mixture(rng, 4, 5)
    X = rng.normal(size=(50, 5)) * 2
    reference = sum(
        prior * scipy.stats.multivariate_normal(mean, cov).pdf(X)
        for prior, mean, cov in zip(mixture.priors, mixture.means, mixture.covariances, strict=True)
    )
    np.testing.assert_allclose(mixture.log_pdf(X), np.log(reference), rtol=1e-12)
    components = mixture.log_component_densities(X)
    assert components.shape == (50, 4)
    np.testing.assert_allclose(
        components[:, 1],
        np.log(mixture.priors[1])
        + scipy.stats.multivariate_normal(mixture.means[1], mixture.covariances[1]).logpdf(X),
        rtol=1e-12,
    )


def test_responsibilities_sum_to_one():
    rng = np.random.default_rng(4)
    mixture = random_mixture(rng, 3, 4)
    X = rng.normal(size=(100, 4)) * 5
    responsibilities = np.exp(mixture.log_component_densities(X) - mixture.log_pdf(X)[:, None])
    np.testing.assert_allclose(responsibilities.sum(axis=1), 1.0, rtol=1e-13)


def test_one_dimensional_density_integrates_to_one():
    mixture = GaussianMixture([0.2, 0.5, 0.3], [[-2.0], [0.5], [3.0]], [[[0.3]], [[1.0]], [[0.05]]])
    total, error = scipy.integrate.quad(
        lambda x: float(np.exp(mixture.log_pdf([[x]])[0])), -np.inf, np.inf, limit=200
    )
    assert abs(total - 1.0) < 1e-8 + error


def test_marginal_density_matches_scipy():
    rng = np.random.default_rng(5)
    mixture = random_mixture(rng, 2, 4)
    dims = [3, 1]
    marginal = mixture.marginal(dims)
    X = rng.normal(size=(20, 2))
    reference = sum(
        prior * scipy.stats.multivariate_normal(mean[dims], cov[np.ix_(dims, dims)]).pdf(X)
        for prior, mean, cov in zip(mixture.priors, mixture.means, mixture.covariances, strict=True)
    )
    np.testing.assert_allclose(marginal.log_pdf(X), np.log(reference), rtol=1e-12)


def test_sample_moments_and_determinism():
    mixture = GaussianMixture(
        [0.3, 0.7], [[0.0, 0.0], [4.0, 1.0]], [np.eye(2), [[1.0, 0.5], [0.5, 2.0]]]
    )
    samples = mixture.sample(40_000, np.random.default_rng(0))
    assert samples.shape == (40_000, 2)
    expected_mean = mixture.priors @ mixture.means
    np.testing.assert_allclose(samples.mean(axis=0), expected_mean, atol=0.05)
    np.testing.assert_array_equal(
        mixture.sample(10, np.random.default_rng(3)), mixture.sample(10, np.random.default_rng(3))
    )
    assert mixture.sample(0, np.random.default_rng(0)).shape == (0, 2)
    for not_a_generator in (None, 3):
        with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
            mixture.sample(10, not_a_generator)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------
# GMR: predict and condition
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n_components", "n_features", "input_dims"),
    [
        (3, 5, [0, 2]),
        (2, 33, [0, 1, 2]),
        (4, 38, [32, 33, 34, 35, 36, 37]),
        (3, 38, [5, 0, 17, 36, 2, 11]),  # unordered, scattered inputs
        (1, 4, [1]),
    ],
)
def test_predict_matches_gmr_library(n_components, n_features, input_dims):
    rng = np.random.default_rng(n_features + n_components)
    mixture = random_mixture(rng, n_components, n_features)
    X = mixture.sample(200, rng)[:, input_dims]
    reference = GMM(
        n_components,
        priors=mixture.priors,
        means=mixture.means,
        covariances=mixture.covariances,
    ).predict(np.array(input_dims), X)
    prediction = mixture.predict(input_dims, X)
    assert prediction.shape == (200, n_features - len(input_dims))
    np.testing.assert_allclose(prediction, reference, rtol=1e-9, atol=1e-10)
    # The cached regression is reused and gives the same answer.
    np.testing.assert_array_equal(mixture.predict(input_dims, X), prediction)
    np.testing.assert_array_equal(
        mixture.output_dims(input_dims), np.setdiff1d(np.arange(n_features), input_dims)
    )


def test_predict_one_component_equals_closed_form_conditional():
    rng = np.random.default_rng(6)
    mean = rng.normal(size=6)
    covariance = random_spd(rng, 1, 6)[0]
    mixture = GaussianMixture([1.0], mean[None], covariance[None])
    inputs, outputs = [4, 1], [0, 2, 3, 5]
    X = rng.normal(size=(30, 2))
    sigma_oi = covariance[np.ix_(outputs, inputs)]
    sigma_ii = covariance[np.ix_(inputs, inputs)]
    expected = mean[outputs] + np.linalg.solve(sigma_ii, (X - mean[inputs]).T).T @ sigma_oi.T
    np.testing.assert_allclose(mixture.predict(inputs, X), expected, rtol=1e-12, atol=1e-13)

    conditional = mixture.condition(inputs, X[0])
    expected_cov = covariance[np.ix_(outputs, outputs)] - sigma_oi @ np.linalg.solve(
        sigma_ii, sigma_oi.T
    )
    np.testing.assert_allclose(conditional.covariances[0], expected_cov, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(conditional.means[0], expected[0], rtol=1e-12, atol=1e-13)


def test_condition_weights_sum_to_one_and_mean_equals_predict():
    rng = np.random.default_rng(7)
    mixture = random_mixture(rng, 4, 7)
    input_dims = [0, 3]
    for x in mixture.sample(5, rng)[:, input_dims]:
        conditional = mixture.condition(input_dims, x)
        assert conditional.n_components == 4 and conditional.n_features == 5
        np.testing.assert_allclose(conditional.priors.sum(), 1.0, rtol=1e-14)
        np.testing.assert_allclose(
            conditional.priors @ conditional.means,
            mixture.predict(input_dims, x[None])[0],
            rtol=1e-12,
            atol=1e-13,
        )


def test_predict_far_query_gives_finite_nearest_component():
    mixture = GaussianMixture([0.5, 0.5], [[0.0, 0.0], [1.0, 10.0]], [np.eye(2) * 1e-2] * 2)
    prediction = mixture.predict([0], [[1e3], [-1e3]])
    assert np.all(np.isfinite(prediction))
    np.testing.assert_allclose(prediction[:, 0], [10.0, 0.0], atol=1e-12)  # nearest component


# ---------------------------------------------------------------------------
# Tensor GMM
# ---------------------------------------------------------------------------


def reference_tensor_em(data, priors, means, covariances, n_iter, reg_covar):
    """Eq. 5-10 with plain loops and scipy.stats densities (no log domain, small P).

    The M-step adds reg_covar M / (K N_i) I to the covariances of component i (the
    MAP M-step, see tpdrake.numerics.gmm._run_em). Returns the parameters and the histories
    of the objective (log-likelihood + log-prior, per time step) and of the
    log-likelihood.
    """
    n_demos, n_samples, n_features = data.shape
    n_components = priors.size
    priors, means, covariances = priors.copy(), means.copy(), covariances.copy()

    def e_step():
        joint = np.ones((n_samples, n_components))
        for n in range(n_samples):
            for i in range(n_components):
                joint[n, i] = priors[i]
                for j in range(n_demos):
                    joint[n, i] *= scipy.stats.multivariate_normal(
                        means[j, i], covariances[j, i]
                    ).pdf(data[j, n])
        totals = joint.sum(axis=1)
        log_likelihood = np.mean(np.log(totals))
        traces = sum(
            np.trace(np.linalg.inv(c)) for c in covariances.reshape(-1, *covariances.shape[2:])
        )
        objective = log_likelihood - 0.5 * reg_covar / n_components * traces
        return objective, log_likelihood, joint / totals[:, None]

    objective, log_likelihood, gamma = e_step()
    objectives, log_likelihoods = [objective], [log_likelihood]
    for _ in range(n_iter):
        for i in range(n_components):
            nk = gamma[:, i].sum()
            priors[i] = nk / n_samples
            for j in range(n_demos):
                means[j, i] = sum(gamma[n, i] * data[j, n] for n in range(n_samples)) / nk
                covariances[j, i] = sum(
                    gamma[n, i] * np.outer(data[j, n] - means[j, i], data[j, n] - means[j, i])
                    for n in range(n_samples)
                ) / nk + reg_covar * n_samples / (n_components * nk) * np.eye(n_features)
        objective, log_likelihood, gamma = e_step()
        objectives.append(objective)
        log_likelihoods.append(log_likelihood)
    return priors, means, covariances, np.array(objectives), np.array(log_likelihoods)


def trajectory_data(rng, n_demos, n_samples, n_features):
    """Noisy smooth curves with time as dimension 0, shape (P, M, D)."""
    t = np.linspace(0.0, 2.0, n_samples)
    data = np.empty((n_demos, n_samples, n_features))
    data[:, :, 0] = t
    for d in range(1, n_features):
        phase = rng.uniform(0, np.pi, size=(n_demos, 1))
        data[:, :, d] = np.sin(2 * t + phase) + 0.05 * rng.normal(size=(n_demos, n_samples))
    return data


def test_tensor_time_based_initialisation():
    rng = np.random.default_rng(8)
    data = trajectory_data(rng, 2, 31, 3)
    reg_covar = 1e-3
    start = fit_tensor_gmm(data, 3, max_iter=0, tol=0, reg_covar=reg_covar)
    assert start.n_iter == 0 and start.log_likelihood.shape == (1,)
    np.testing.assert_allclose(start.priors, 1 / 3)
    bins = [slice(0, 11), slice(11, 21), slice(21, 31)]  # floor(n K / M)
    for j in range(2):
        for i, selection in enumerate(bins):
            block = data[j, selection]
            share = 31 / (3 * len(block))  # the MAP M-step's M / (K N_i)
            np.testing.assert_allclose(start.means[j, i], block.mean(axis=0), rtol=1e-13)
            np.testing.assert_allclose(
                start.covariances[j, i],
                np.cov(block.T, bias=True) + share * reg_covar * np.eye(3),
                rtol=1e-12,
                atol=1e-15,
            )


@pytest.mark.parametrize("reg_covar", [0.0, 1e-4, 1e-2])
def test_tensor_em_matches_plain_loop_reference(reg_covar):
    rng = np.random.default_rng(9)
    data = trajectory_data(rng, 3, 25, 2)
    n_iter = 4
    start = fit_tensor_gmm(data, 3, max_iter=0, tol=0, reg_covar=max(reg_covar, 1e-4))
    ours = fit_tensor_gmm(data, 3, max_iter=n_iter, tol=0, reg_covar=reg_covar, init=start)
    priors, means, covariances, objectives, log_likelihoods = reference_tensor_em(
        data, start.priors, start.means, start.covariances, n_iter, reg_covar
    )
    np.testing.assert_allclose(ours.priors, priors, rtol=1e-10)
    np.testing.assert_allclose(ours.means, means, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ours.covariances, covariances, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.objective, objectives, rtol=1e-11)
    np.testing.assert_allclose(ours.log_likelihood, log_likelihoods, rtol=1e-11)
    assert ours.means.shape == (3, 3, 2) and ours.covariances.shape == (3, 3, 2, 2)
    mixture = ours.mixture(1)
    np.testing.assert_array_equal(mixture.means, ours.means[1])
    np.testing.assert_allclose(mixture.priors, ours.priors, rtol=1e-15)  # renormalised


def test_tensor_with_one_demo_equals_fit_gmm_from_same_init():
    rng = np.random.default_rng(10)
    data = trajectory_data(rng, 1, 80, 3)
    tensor = fit_tensor_gmm(data, 4, max_iter=12, tol=0, reg_covar=1e-5)
    start = fit_tensor_gmm(data, 4, max_iter=0, tol=0, reg_covar=1e-5)
    plain = fit_gmm(data[0], 4, init=start.mixture(0), max_iter=12, tol=0, reg_covar=1e-5)
    np.testing.assert_allclose(plain.mixture.priors, tensor.priors, rtol=1e-14)
    np.testing.assert_allclose(plain.mixture.means, tensor.means[0], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(
        plain.mixture.covariances, tensor.covariances[0], rtol=1e-13, atol=1e-16
    )
    np.testing.assert_allclose(plain.objective, tensor.objective, rtol=1e-14)
    np.testing.assert_allclose(plain.log_likelihood, tensor.log_likelihood, rtol=1e-14)


def never_decreases(history):
    """Non-decreasing to round-off (1e-12 relative)."""
    return np.all(np.diff(history) >= -1e-12 * np.maximum(1.0, np.abs(history[1:])))


def test_tensor_many_demos_does_not_underflow():
    rng = np.random.default_rng(11)
    data = trajectory_data(rng, 60, 100, 4)  # products of 60 densities underflow linearly
    result = fit_tensor_gmm(data, 3, max_iter=20, reg_covar=1e-4)
    assert np.all(np.isfinite(result.log_likelihood)) and np.all(np.isfinite(result.objective))
    assert never_decreases(result.objective)


# EM never decreases its objective: the log-likelihood for reg_covar = 0, the
# penalised objective for reg_covar > 0, also where reg_covar dominates the
# covariances (0.1 against unit-variance data with few points per component).
# The examples keep >= 3 (D + 1) points per component.
REG_COVARS = st.sampled_from([0.0, 1e-6, 1e-3, 0.1])


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_demos=st.integers(1, 4),
    n_features=st.integers(1, 3),
    n_components=st.integers(1, 4),
    points_per_feature=st.integers(3, 6),
    reg_covar=REG_COVARS,
)
def test_tensor_objective_never_decreases(
    seed, n_demos, n_features, n_components, points_per_feature, reg_covar
):
    n_samples = n_components * points_per_feature * (n_features + 1)
    data = np.random.default_rng(seed).normal(size=(n_demos, n_samples, n_features))
    try:
        fit = fit_tensor_gmm(data, n_components, max_iter=8, tol=0, reg_covar=reg_covar)
    except ValueError as error:  # reg_covar = 0: a bin of a few points can collapse
        assert reg_covar == 0 and ADVICE in str(error)
        assume(False)
    assert np.all(np.isfinite(fit.objective))
    assert never_decreases(fit.objective)
    if reg_covar == 0:
        np.testing.assert_array_equal(fit.objective, fit.log_likelihood)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_components=st.integers(1, 4), reg_covar=REG_COVARS)
def test_fit_gmm_objective_never_decreases(seed, n_components, reg_covar):
    X = np.random.default_rng(seed).normal(size=(60, 2))
    rng = np.random.default_rng(seed)
    try:
        fit = fit_gmm(X, n_components, rng=rng, max_iter=10, tol=0, reg_covar=reg_covar)
    except ValueError as error:  # ~2% of seeds: a k-means cluster of 1-2 outliers
        assert ADVICE in str(error)
        assume(False)
    assert never_decreases(fit.objective)


# ---------------------------------------------------------------------------
# Stopping, warnings, determinism
# ---------------------------------------------------------------------------


def test_tol_zero_runs_all_iterations_and_tol_stops_early():
    X = clustered_data(np.random.default_rng(12))
    full = fit_gmm(X, 3, rng=np.random.default_rng(0), max_iter=30, tol=0)
    assert full.n_iter == 30 and full.objective.shape == (31,) and not full.converged
    assert full.log_likelihood.shape == (31,)
    early = fit_gmm(X, 3, rng=np.random.default_rng(0), max_iter=500, tol=1e-4)
    assert early.converged and early.n_iter < 500
    assert np.diff(early.objective)[-1] < 1e-4
    assert np.all(np.diff(early.objective)[:-1] >= 1e-4)


def reg_dominated_trajectories(seed):
    """Demonstrations with one dimension whose variance (~1e-6) is below reg_covar = 1e-4."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, 100)
    return np.stack(
        [
            np.stack(
                [
                    t,
                    np.sin(t + rng.uniform()),
                    1e-3 * np.cos(3 * t) + 1e-4 * rng.normal(size=t.size),
                ],
                axis=-1,
            )
            for _ in range(3)
        ]
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_fit_runs_past_dips_of_the_likelihood_to_convergence(seed):
    # Where reg_covar dominates a covariance the log-likelihood dips (the earlier
    # rule stopped there); the objective keeps rising and the fit converges.
    data = reg_dominated_trajectories(seed)
    fit = fit_tensor_gmm(data, 4, max_iter=500, tol=1e-10, reg_covar=1e-4)
    assert fit.converged and 0 <= np.diff(fit.objective)[-1] < 1e-10
    assert never_decreases(fit.objective)
    dips = np.flatnonzero(np.diff(fit.log_likelihood) < -1e-8)
    assert dips.size > 0 and dips[0] + 1 < fit.n_iter
    # Stopping is all tol does: tol = 0 follows the same iterations.
    plain = fit_tensor_gmm(data, 4, max_iter=fit.n_iter, tol=0, reg_covar=1e-4)
    np.testing.assert_array_equal(plain.objective, fit.objective)
    np.testing.assert_array_equal(plain.means, fit.means)
    np.testing.assert_array_equal(plain.covariances, fit.covariances)


def test_m_step_maximises_the_map_bound():
    # One EM iteration from `init`: the new parameters maximise the EM bound of the
    # MAP objective, sum_{n,i} gamma_ni log(pi_i N(x_n | mu_i, Sigma_i))
    # - (c / 2) sum_i tr(inv(Sigma_i)), c = r N / K, gamma the responsibilities at
    # `init`. Perturbed parameters, and "+ r I" whatever the component's share,
    # score lower. Unequal clusters (60, 20, 10 points) make the shares differ.
    rng = np.random.default_rng(21)
    X = np.concatenate(
        [rng.normal(size=(size, 2)) * scale + 5.0 * index
         for index, (size, scale) in enumerate([(60, 1.0), (20, 0.3), (10, 0.2)])]
    )  # fmt: skip
    reg_covar, n_samples, n_components = 0.05, X.shape[0], 3
    init = GaussianMixture([0.5, 0.3, 0.2], [[0.0, 0.0], [5.0, 5.0], [10.0, 10.0]], [np.eye(2)] * 3)
    gamma = np.exp(init.log_component_densities(X) - init.log_pdf(X)[:, None])  # (N, K)

    def bound(priors, means, covariances):
        log_densities = np.stack(
            [np.log(priors[i]) + scipy.stats.multivariate_normal(means[i], covariances[i]).logpdf(X)
             for i in range(n_components)], axis=1
        )  # fmt: skip
        traces = sum(np.trace(np.linalg.inv(c)) for c in covariances)
        return np.sum(gamma * log_densities) - 0.5 * reg_covar * n_samples / n_components * traces

    step = fit_gmm(X, 3, init=init, max_iter=1, tol=0, reg_covar=reg_covar).mixture
    best = bound(step.priors, step.means, step.covariances)
    nk = gamma.sum(axis=0)
    assert nk.max() / nk.min() > 4  # the shares differ
    for _ in range(20):
        priors = step.priors * np.exp(0.05 * rng.normal(size=3))
        a = 0.05 * rng.normal(size=(3, 2, 2))
        covariances = (
            step.covariances + a @ np.swapaxes(a, -1, -2) - 0.02 * np.eye(2) * rng.uniform()
        )
        means = step.means + 0.02 * rng.normal(size=(3, 2))
        assert bound(priors / priors.sum(), means, covariances) < best
        assert bound(step.priors, step.means, covariances) < best
    unscaled = step.covariances - (reg_covar * n_samples / (n_components * nk) - reg_covar)[
        :, None, None
    ] * np.eye(2)  # S_i + r I
    assert bound(step.priors, step.means, unscaled) < best - 1e-3


def test_objective_rises_from_a_less_regularised_init():
    # An init regularised with 1e-6 fitted with reg_covar = 1e-4: the first
    # M-step inflates the covariances and lowers the likelihood; the objective
    # (the one EM maximises) still rises.
    X = clustered_data(np.random.default_rng(0))
    init = fit_gmm(X, 3, rng=np.random.default_rng(1), max_iter=0, tol=0, reg_covar=1e-6).mixture
    fit = fit_gmm(X, 3, init=init, reg_covar=1e-4)
    assert fit.converged and fit.n_iter >= 1
    assert fit.log_likelihood[1] < fit.log_likelihood[0]
    assert never_decreases(fit.objective)
    np.testing.assert_allclose(fit.log_likelihood[0], init.log_pdf(X).mean(), rtol=1e-13)
    np.testing.assert_allclose(fit.objective[0], map_objective(init, X, 1e-4), rtol=1e-12)


def test_non_convergence_warns():
    X = clustered_data(np.random.default_rng(13))
    with pytest.warns(ConvergenceWarning, match="max_iter"):
        result = fit_gmm(X, 3, rng=np.random.default_rng(0), max_iter=1, tol=1e-12)
    assert not result.converged
    with pytest.warns(ConvergenceWarning, match="max_iter"):
        fit_tensor_gmm(trajectory_data(np.random.default_rng(0), 2, 40, 2), 3, max_iter=1)


def test_same_seed_gives_identical_fit_and_rng_is_required():
    X = clustered_data(np.random.default_rng(14), n_clusters=4)
    first = fit_gmm(X, 4, rng=np.random.default_rng(7), n_init=3, max_iter=20)
    second = fit_gmm(X, 4, rng=np.random.default_rng(7), n_init=3, max_iter=20)
    for name in ("priors", "means", "covariances"):
        np.testing.assert_array_equal(getattr(first.mixture, name), getattr(second.mixture, name))
    np.testing.assert_array_equal(first.objective, second.objective)
    for not_a_generator in (None, 7, np.random.RandomState(7)):
        with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
            fit_gmm(X, 4, rng=not_a_generator)  # type: ignore[arg-type]
    fit_gmm(X, 4, init=first.mixture, max_iter=1)  # no randomness: no generator needed


def test_restarts_keep_the_best():
    # The restarts draw their k-means++ seeds one after the other from the one
    # generator; fitted separately from the same stream, the best of them is
    # what n_init keeps.
    X = clustered_data(np.random.default_rng(15), n_clusters=5, spread=2.0)
    stream = np.random.default_rng(0)
    single = [fit_gmm(X, 5, rng=stream, max_iter=50, tol=0) for _ in range(4)]
    objectives = [result.objective[-1] for result in single]
    assert max(objectives) - min(objectives) > 0.01  # the restarts differ
    best = fit_gmm(X, 5, rng=np.random.default_rng(0), n_init=4, max_iter=50, tol=0)
    winner = single[int(np.argmax(objectives))]
    np.testing.assert_array_equal(best.objective, winner.objective)
    np.testing.assert_array_equal(best.mixture.means, winner.mixture.means)


def test_mixture_is_immutable_and_copies_inputs():
    means = np.zeros((1, 2))
    mixture = GaussianMixture([1.0], means, [np.eye(2)])
    means[0, 0] = 5.0
    assert mixture.means[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        mixture.means[0, 0] = 1.0
    with pytest.raises(AttributeError):
        mixture.priors = np.ones(1)  # type: ignore[misc]


def test_priors_are_renormalised():
    mixture = GaussianMixture([0.5, 0.5 + 5e-7], np.zeros((2, 1)), np.ones((2, 1, 1)))
    assert mixture.priors.sum() == pytest.approx(1.0, abs=1e-15)


# ---------------------------------------------------------------------------
# Bad input: clear errors, never NaN
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("X", "n_components", "match"),
    [
        (np.zeros(10), 1, "2-D"),
        (np.zeros((2, 3, 4)), 1, "2-D"),
        (np.array([[0.0, 1.0], [np.nan, 2.0]]), 1, "NaN or inf"),
        (np.array([[0.0, 1.0], [np.inf, 2.0]]), 1, "NaN or inf"),
        (np.zeros((5, 2)), 0, "n_components"),
        (np.arange(8.0).reshape(4, 2), 5, "more components"),
    ],
)
def test_fit_gmm_rejects_bad_input(X, n_components, match):
    with pytest.raises(ValueError, match=match):
        fit_gmm(X, n_components, rng=np.random.default_rng(0))


def test_fit_gmm_identical_points_without_regularisation_raise_advice():
    X = np.ones((20, 3))
    with pytest.raises(ValueError, match=ADVICE):
        fit_gmm(X, 2, rng=np.random.default_rng(0), reg_covar=0.0)
    with pytest.raises(ValueError, match=ADVICE):
        fit_tensor_gmm(np.ones((2, 20, 3)), 2, reg_covar=0.0)


def test_fit_gmm_identical_points_with_regularisation_are_finite():
    result = fit_gmm(np.ones((20, 3)), 2, rng=np.random.default_rng(0), reg_covar=1e-6)
    for array in (result.mixture.priors, result.mixture.means, result.mixture.covariances):
        assert np.all(np.isfinite(array))
    assert np.all(np.isfinite(result.log_likelihood))


def test_fit_gmm_rejects_mismatched_init_and_bad_parameters():
    X = np.random.default_rng(0).normal(size=(30, 2))
    init = GaussianMixture([1.0], np.zeros((1, 2)), [np.eye(2)])
    with pytest.raises(ValueError, match="init has K=1"):
        fit_gmm(X, 2, init=init)
    with pytest.raises(ValueError, match="reg_covar"):
        fit_gmm(X, 1, reg_covar=-1.0)
    with pytest.raises(ValueError, match="tol"):
        fit_gmm(X, 1, tol=-1.0)
    with pytest.raises(ValueError, match="n_init"):
        fit_gmm(X, 1, n_init=0)
    with pytest.raises(TypeError, match="rng"):
        fit_gmm(X, 1, rng="seed")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("data", "n_components", "match"),
    [
        (np.zeros((10, 2)), 1, "3-D"),
        (np.full((2, 10, 2), np.nan), 1, "NaN or inf"),
        (np.zeros((2, 3, 2)), 4, "more components"),
        (np.zeros((2, 3, 2)), 0, "n_components"),
    ],
)
def test_fit_tensor_gmm_rejects_bad_input(data, n_components, match):
    with pytest.raises(ValueError, match=match):
        fit_tensor_gmm(data, n_components)


def test_fit_tensor_gmm_rejects_bad_init():
    data = trajectory_data(np.random.default_rng(0), 2, 20, 2)
    with pytest.raises(ValueError, match="means must have shape"):
        fit_tensor_gmm(data, 2, init=(np.ones(2) / 2, np.zeros((2, 2, 3)), np.ones((2, 2, 2, 2))))
    with pytest.raises(TypeError, match="init"):
        fit_tensor_gmm(data, 2, init="time")


@pytest.mark.parametrize(
    ("priors", "means", "covariances", "match"),
    [
        ([0.5, 0.6], np.zeros((2, 2)), [np.eye(2)] * 2, "sum to 1"),
        ([1.5, -0.5], np.zeros((2, 2)), [np.eye(2)] * 2, ">= 0"),
        ([1.0], np.zeros((2, 2)), [np.eye(2)], "means must have shape"),
        ([1.0], np.zeros((1, 2)), [np.eye(3)], "covariances must have shape"),
        ([1.0], [[np.nan, 0.0]], [np.eye(2)], "NaN or inf"),
        ([1.0], np.zeros((1, 2)), [[[1.0, 2.0], [2.0, 1.0]]], "positive-definite"),
        ([1.0], np.zeros((1, 2)), [[[1.0, 0.5], [0.0, 1.0]]], "not symmetric"),
        ([1.0], np.zeros((1, 2)), [np.zeros((2, 2))], "positive-definite"),
    ],
)
def test_mixture_rejects_bad_parameters(priors, means, covariances, match):
    with pytest.raises(ValueError, match=match):
        GaussianMixture(priors, means, covariances)


def test_predict_rejects_bad_queries():
    mixture = GaussianMixture([1.0], np.zeros((1, 3)), [np.eye(3)])
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        mixture.predict([0, 1], np.zeros(2))
    with pytest.raises(ValueError, match="NaN or inf"):
        mixture.predict([0], [[np.nan]])
    with pytest.raises(ValueError, match="lie in"):
        mixture.predict([3], [[0.0]])
    with pytest.raises(ValueError, match="repeats"):
        mixture.predict([1, 1], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="every dimension"):
        mixture.predict([0, 1, 2], [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"x must have shape \(1,\)"):
        mixture.condition([0], [[0.0]])
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        mixture.log_pdf(np.zeros((4, 2)))


def test_a_degenerate_fit_is_a_user_error_with_the_settings_to_change():
    from tpdrake.errors import UserError
    from tpdrake.numerics.gmm import FitError

    rng = np.random.default_rng(0)
    # Two identical points per component and no regularisation: singular covariances.
    data = np.repeat(np.array([[0.0, 0.0], [5.0, 5.0]]), 2, axis=0)
    with pytest.raises(FitError, match="increase reg_covar") as error:
        fit_gmm(data, 2, rng=rng, reg_covar=0.0)
    assert isinstance(error.value, UserError) and isinstance(error.value, ValueError)
    with pytest.raises(FitError, match=r"more components \(5\) than datapoints \(4\)"):
        fit_gmm(data, 5, rng=rng)
