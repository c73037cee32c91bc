"""The additive (PbDlib) tensor EM against a plain-loop transcription of PbDlib's EM_tensorGMM.

The reference below follows PbDlib's MATLAB ``EM_tensorGMM`` / ``computeGamma``
statement by statement: Python loops over iterations, components, frames and
datapoints, densities in the linear domain (as PbDlib's ``gaussPDF``), the
regularisation ``+ eye * diagRegFact`` and its stopping rule. It shares no
code with the library.
"""

import math

import numpy as np
import pytest

from tpdrake.numerics.gmm import fit_gmm, fit_tensor_gmm

REALMIN = np.finfo(float).tiny  # MATLAB's realmin


def gauss_pdf(x, mu, sigma):
    """PbDlib's gaussPDF for one datapoint: exp(-d^T Sigma^-1 d / 2) / sqrt((2 pi)^D |Sigma|)."""
    diff = x - mu
    quadratic = float(diff @ np.linalg.solve(sigma, diff))
    return math.exp(-0.5 * quadratic) / math.sqrt(
        (2.0 * math.pi) ** len(x) * abs(np.linalg.det(sigma))
    )


def pbdlib_em_tensor_gmm(data, priors, mu, sigma, diag_reg_fact, nb_min_steps, nb_max_steps,
                         max_diff_ll):  # fmt: skip
    """EM_tensorGMM. data (P, M, D) is PbDlib's Data(D, P, M); mu (P, K, D); sigma (P, K, D, D).

    Returns priors, mu, sigma, the LL history and the number of M-steps run.
    """
    n_frames, n_data, n_var = data.shape
    n_states = len(priors)
    priors = [float(p) for p in priors]
    mu = [[np.array(mu[m][i], dtype=float) for i in range(n_states)] for m in range(n_frames)]
    sigma = [[np.array(sigma[m][i], dtype=float) for i in range(n_states)] for m in range(n_frames)]
    ll = []
    for nb_iter in range(1, nb_max_steps + 1):
        # E-step (computeGamma)
        lik = [[1.0] * n_data for _ in range(n_states)]
        for i in range(n_states):
            for m in range(n_frames):
                for n in range(n_data):
                    lik[i][n] *= gauss_pdf(data[m, n], mu[m][i], sigma[m][i])
            for n in range(n_data):
                lik[i][n] *= priors[i]
        gamma = [[0.0] * n_data for _ in range(n_states)]
        for n in range(n_data):
            total = 0.0
            for i in range(n_states):
                total += lik[i][n]
            for i in range(n_states):
                gamma[i][n] = lik[i][n] / (total + REALMIN)
        gamma2 = [[0.0] * n_data for _ in range(n_states)]
        for i in range(n_states):
            row_sum = 0.0
            for n in range(n_data):
                row_sum += gamma[i][n]
            for n in range(n_data):
                gamma2[i][n] = gamma[i][n] / row_sum
        # M-step
        for i in range(n_states):
            total = 0.0
            for n in range(n_data):
                total += gamma[i][n]
            priors[i] = total / n_data
            for m in range(n_frames):
                new_mu = np.zeros(n_var)
                for n in range(n_data):
                    new_mu += data[m, n] * gamma2[i][n]
                mu[m][i] = new_mu
                new_sigma = np.zeros((n_var, n_var))
                for n in range(n_data):
                    tmp = data[m, n] - new_mu
                    new_sigma += gamma2[i][n] * np.outer(tmp, tmp)
                sigma[m][i] = new_sigma + np.eye(n_var) * diag_reg_fact
        # average log-likelihood (of the parameters before this M-step)
        total = 0.0
        for n in range(n_data):
            column = 0.0
            for i in range(n_states):
                column += lik[i][n]
            total += math.log(column)
        ll.append(total / n_data)
        if nb_iter > nb_min_steps:
            if ll[nb_iter - 1] - ll[nb_iter - 2] < max_diff_ll or nb_iter == nb_max_steps - 1:
                break
    return np.array(priors), np.array(mu), np.array(sigma), np.array(ll), nb_iter


def demonstrations(rng, n_demos=3, n_samples=40):
    """Time plus a noisy 2-D path per demonstration, shape (P, M, 3)."""
    t = np.linspace(0.0, 1.0, n_samples)
    demos = []
    for j in range(n_demos):
        y1 = np.sin(2.0 * np.pi * t + 0.3 * j) + 0.05 * rng.normal(size=n_samples)
        y2 = (1.0 + 0.2 * j) * t**2 + 0.05 * rng.normal(size=n_samples)
        demos.append(np.column_stack([t, y1, y2]))
    return np.array(demos)


def time_bins(data, n_states, diag_reg_fact):
    """Time-based initialisation: per-frame mean and biased covariance of K index bins."""
    n_frames, n_data, n_var = data.shape
    mu = np.zeros((n_frames, n_states, n_var))
    sigma = np.zeros((n_frames, n_states, n_var, n_var))
    for i in range(n_states):
        members = [n for n in range(n_data) if (n * n_states) // n_data == i]
        for m in range(n_frames):
            points = data[m, members]
            mu[m, i] = points.mean(axis=0)
            centred = points - mu[m, i]
            sigma[m, i] = centred.T @ centred / len(members) + np.eye(n_var) * diag_reg_fact
    return np.full(n_states, 1.0 / n_states), mu, sigma


@pytest.mark.parametrize(
    ("reg", "tol", "min_steps", "max_steps"),
    [
        (1e-4, 1e-5, 5, 100),  # stops on the likelihood gain
        (1e-8, 1e-12, 5, 9),  # stops at nbMaxSteps - 1
        (1e-3, 1e-3, 2, 100),  # a loose threshold: stops early
    ],
)
def test_additive_tensor_em_equals_pbdlib(reg, tol, min_steps, max_steps):
    rng = np.random.default_rng(7)
    data = demonstrations(rng)
    init = time_bins(data, 3, reg)
    priors, mu, sigma, ll, n_steps = pbdlib_em_tensor_gmm(
        data, *init, diag_reg_fact=reg, nb_min_steps=min_steps, nb_max_steps=max_steps,
        max_diff_ll=tol,
    )  # fmt: skip
    fit = fit_tensor_gmm(
        data,
        3,
        init=init,
        covariance_prior="additive",
        reg_covar=reg,
        tol=tol,
        min_iter=min_steps,
        max_iter=max_steps - 1,
    )
    assert fit.n_iter == n_steps
    np.testing.assert_allclose(fit.priors, priors, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.means, mu, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.covariances, sigma, rtol=0, atol=1e-12)
    # PbDlib's LL(n) is the log-likelihood before M-step n: all but the last entry here
    np.testing.assert_allclose(fit.log_likelihood[:-1], ll, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fit.objective, fit.log_likelihood)


def test_additive_default_initialisation_is_time_bins_plus_reg_identity():
    data = demonstrations(np.random.default_rng(3))
    init = time_bins(data, 4, 1e-4)
    from_bins = fit_tensor_gmm(data, 4, init=init, covariance_prior="additive", reg_covar=1e-4)
    default = fit_tensor_gmm(data, 4, covariance_prior="additive", reg_covar=1e-4)
    np.testing.assert_allclose(default.log_likelihood, from_bins.log_likelihood, atol=1e-12)
    np.testing.assert_allclose(default.means, from_bins.means, atol=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 11])
def test_additive_log_likelihood_never_decreases_without_regularisation(seed):
    """Without reg_covar the additive M-step is exact EM: the likelihood never goes down."""
    data = demonstrations(np.random.default_rng(seed), n_demos=4, n_samples=60)
    fit = fit_tensor_gmm(data, 4, covariance_prior="additive", reg_covar=0.0, tol=0.0, max_iter=60)
    assert fit.n_iter == 60
    assert np.all(np.diff(fit.log_likelihood) >= -1e-12 * np.abs(fit.log_likelihood[1:]))


def test_additive_regularisation_can_lower_the_likelihood_where_map_never_does():
    """+ reg I on unequal shares maximises no fixed objective; the MAP objective rises."""
    data = demonstrations(np.random.default_rng(1), n_demos=4, n_samples=60)
    additive = fit_tensor_gmm(
        data, 4, covariance_prior="additive", reg_covar=1e-4, tol=0.0, max_iter=30
    )
    assert np.diff(additive.log_likelihood).min() < -1e-6
    map_fit = fit_tensor_gmm(data, 4, reg_covar=1e-4, tol=0.0, max_iter=30)
    assert np.all(np.diff(map_fit.objective) >= -1e-12 * np.abs(map_fit.objective[1:]))


def test_fit_gmm_additive_is_the_tensor_fit_with_one_frame():
    rng = np.random.default_rng(5)
    X = demonstrations(rng, n_demos=1, n_samples=80)[0]
    start = fit_gmm(X, 3, rng=rng, max_iter=0, tol=0.0, covariance_prior="additive", reg_covar=1e-4)
    mixture = start.mixture
    single = fit_gmm(X, 3, init=mixture, covariance_prior="additive", reg_covar=1e-4, min_iter=5)
    tensor = fit_tensor_gmm(
        X[None],
        3,
        init=(mixture.priors, mixture.means[None], mixture.covariances[None]),
        covariance_prior="additive",
        reg_covar=1e-4,
        min_iter=5,
    )
    assert single.n_iter == tensor.n_iter > 5
    # (the tensor fit renormalises the priors of its init: round-off apart)
    np.testing.assert_allclose(single.mixture.means, tensor.means[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(single.log_likelihood, tensor.log_likelihood, rtol=0, atol=1e-12)


def test_map_and_additive_differ_only_through_unequal_shares():
    """With reg_covar = 0 both M-steps are plain EM: the same fit bit for bit."""
    data = demonstrations(np.random.default_rng(2))
    map_fit = fit_tensor_gmm(data, 3, reg_covar=0.0, tol=0.0, max_iter=15)
    additive = fit_tensor_gmm(
        data, 3, reg_covar=0.0, tol=0.0, max_iter=15, covariance_prior="additive"
    )
    np.testing.assert_array_equal(map_fit.covariances, additive.covariances)
    with_reg = fit_tensor_gmm(data, 3, reg_covar=1e-2, tol=0.0, max_iter=15)
    additive_reg = fit_tensor_gmm(
        data, 3, reg_covar=1e-2, tol=0.0, max_iter=15, covariance_prior="additive"
    )
    assert not np.allclose(with_reg.covariances, additive_reg.covariances, rtol=0, atol=1e-9)


def test_unknown_covariance_prior_is_refused():
    data = demonstrations(np.random.default_rng(0))
    with pytest.raises(ValueError, match="covariance_prior"):
        fit_tensor_gmm(data, 2, covariance_prior="diagonal")
    with pytest.raises(ValueError, match="min_iter"):
        fit_tensor_gmm(data, 2, min_iter=-1)
