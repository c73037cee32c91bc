"""DS-GMR trajectories (tpdrake.numerics.trajectory) against closed forms, scipy and invariants."""

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete
from scipy.stats import norm

from tpdrake.numerics.demonstrations import reaching_paths
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.trajectory import (
    END_OF_MOTION,
    SpringDamper,
    TimeGMR,
    TrajectoryModel,
    attractor_clock,
    attractor_hold_time,
    encode_demonstrations,
    principal_vectors,
)

KP = 100.0
KV = float(np.sqrt(2.0 * KP))  # the authors' gain: damping ratio 1/sqrt(2)


def random_spd(rng: np.random.Generator, dim: int) -> np.ndarray:
    factor = rng.normal(size=(dim, dim))
    return factor @ factor.T + 0.1 * np.eye(dim)


def random_time_mixture(rng: np.random.Generator, n_components: int, dim: int):
    """A mixture over [t, y] with components spread over t in [0, 2]."""
    means = rng.normal(size=(n_components, dim))
    means[:, 0] = np.linspace(0.2, 1.8, n_components)
    covariances = np.array([random_spd(rng, dim) for _ in range(n_components)])
    covariances[:, 0, :] *= 0.3  # narrower in time, so the components overlap little
    covariances[:, :, 0] *= 0.3
    priors = rng.uniform(0.5, 1.5, n_components)
    return GaussianMixture(priors / priors.sum(), means, covariances)


# --- SpringDamper.attractor ------------------------------------------------------------


def test_attractor_of_sinusoids_matches_closed_form():
    # a_d(t) = A_d sin(w_d t + phi_d). In the interior (samples 2..M-3) np.gradient is
    # a central difference, which on a sinusoid is exact up to the factor
    # s = sin(w h)/(w h): a' -> s a', and applied twice a'' -> s^2 a''.
    h, n_samples = 0.01, 200
    t = h * np.arange(n_samples)
    amplitude = np.array([0.3, -0.1, 0.05])
    omega = np.array([1.0, 3.0, 7.0])
    phase = np.array([0.2, 1.0, -0.5])
    arg = omega * t[:, None] + phase
    a = amplitude * np.sin(arg)
    da = amplitude * omega * np.cos(arg)
    dda = -amplitude * omega**2 * np.sin(arg)
    y = SpringDamper(KP, KV).attractor(a, h)
    interior = slice(2, n_samples - 2)

    s = np.sin(omega * h) / (omega * h)
    y_discrete = a + (KV * s * da + s**2 * dda) / KP
    np.testing.assert_allclose(y[interior], y_discrete[interior], rtol=0, atol=1e-11)

    # Against the continuous y = a + (Kv a' + a'')/Kp the error is second order in h:
    # 1 - s <= (w h)^2 / 6 and 1 - s^2 <= (w h)^2 / 3 give a rigorous bound.
    y_exact = a + (KV * da + dda) / KP
    bound = (KV * h**2 / 6 * amplitude * omega**3 + h**2 / 3 * amplitude * omega**4) / KP
    error = np.abs(y - y_exact)[interior]
    assert np.all(error <= np.abs(bound) + 1e-12)
    assert error.max() > 0.1 * np.abs(bound).max()  # the bound is tight, not vacuous


def test_attractor_of_minimum_jerk_matches_taylor_error_exactly():
    # a(t) = d m(t/T), m the minimum-jerk quintic. On a quintic the Taylor series of
    # the central differences terminates: in the interior
    #   velocity     = a' + h^2/6 a''' + h^4/120 a^(5)
    #   acceleration = a'' + h^2/3 a''''      (central difference of step 2h)
    h, duration = 0.01, 1.99
    t = h * np.arange(200)
    s = t / duration
    distance = np.array([0.4, -0.2])
    m = [
        10 * s**3 - 15 * s**4 + 6 * s**5,
        (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
        (60 * s - 180 * s**2 + 120 * s**3) / duration**2,
        (60 - 360 * s + 360 * s**2) / duration**3,
        (-360 + 720 * s) / duration**4,
        np.full_like(s, 720.0) / duration**5,
    ]
    a, da, dda, d3a, d4a, d5a = (np.outer(mk, distance) for mk in m)
    y = SpringDamper(KP, KV).attractor(a, h)
    y_exact = a + (KV * da + dda) / KP
    predicted_error = (KV * (h**2 / 6 * d3a + h**4 / 120 * d5a) + h**2 / 3 * d4a) / KP
    interior = slice(2, -2)
    np.testing.assert_allclose(
        (y - y_exact)[interior], predicted_error[interior], rtol=0, atol=1e-10
    )


def test_attractor_error_order_interior_and_ends():
    # Interior: second order (central differences). The two end samples: first order
    # (the one-sided second-order velocity is differenced again, which loses one
    # order); with first-order one-sided velocities the acceleration there would not
    # converge at all. A sinusoid with a'' != 0 at both ends exposes this.
    spring_damper = SpringDamper(KP, KV)
    errors = []
    for h in (0.01, 0.005, 0.0025):
        t = np.arange(0.0, 2.0 + h / 2, h)
        a = 0.3 * np.sin(3.0 * t + 0.2)
        y_exact = a + (KV * 0.9 * np.cos(3.0 * t + 0.2) - 2.7 * np.sin(3.0 * t + 0.2)) / KP
        error = np.abs(spring_damper.attractor(a[:, None], h)[:, 0] - y_exact)
        errors.append((error[2:-2].max(), max(error[0], error[-1])))
    for coarse, fine in itertools.pairwise(errors):
        assert coarse[0] / fine[0] == pytest.approx(4.0, rel=0.02)
        assert coarse[1] / fine[1] == pytest.approx(2.0, rel=0.1)


def test_attractor_broadcasts_over_leading_axes(reaching_demos):
    spring_damper = SpringDamper(KP, KV)
    batch = spring_damper.attractor(reaching_demos.positions, reaching_demos.dt)
    assert batch.shape == reaching_demos.positions.shape
    for j in (0, 5, 11):
        single = spring_damper.attractor(reaching_demos.positions[j], reaching_demos.dt)
        np.testing.assert_array_equal(batch[j], single)


# --- SpringDamper.discretize and rollout ---------------------------------------------


@pytest.mark.parametrize(("stiffness", "damping", "dt"), [(KP, KV, 0.01), (400.0, 5.0, 0.003)])
def test_discretize_equals_scipy_zero_order_hold(stiffness, damping, dt):
    a_c = np.array([[0.0, 1.0], [-stiffness, -damping]])
    b_c = np.array([[0.0], [stiffness]])
    a_d, b_d, *_ = cont2discrete((a_c, b_c, np.eye(2), np.zeros((2, 1))), dt, method="zoh")
    transition, gain = SpringDamper(stiffness, damping).discretize(dt)
    np.testing.assert_allclose(transition, a_d, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gain, b_d[:, 0], rtol=1e-12, atol=1e-14)


def test_discretize_equals_fine_rk45_with_constant_input():
    dt, y = 0.05, 0.7
    state = np.array([0.2, -1.5])
    solution = solve_ivp(
        lambda _, x: [x[1], KP * (y - x[0]) - KV * x[1]],
        (0.0, dt),
        state,
        method="RK45",
        rtol=1e-11,
        atol=1e-13,
    )
    transition, gain = SpringDamper(KP, KV).discretize(dt)
    np.testing.assert_allclose(transition @ state + gain * y, solution.y[:, -1], atol=1e-9)


def underdamped_error(t, e0, v0, stiffness, damping):
    """Closed-form e(t) = a(t) - y of e'' + Kv e' + Kp e = 0, damping ratio < 1."""
    omega = np.sqrt(stiffness)
    zeta = damping / (2 * omega)
    omega_d = omega * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * omega * t) * (
        e0 * np.cos(omega_d * t) + (v0 + zeta * omega * e0) / omega_d * np.sin(omega_d * t)
    )


def critically_damped_error(t, e0, v0, stiffness, damping):
    omega = np.sqrt(stiffness)
    assert damping == pytest.approx(2 * omega)
    return (e0 + (v0 + omega * e0) * t) * np.exp(-omega * t)


def overdamped_error(t, e0, v0, stiffness, damping):
    root = np.sqrt(damping**2 - 4 * stiffness)
    r1, r2 = (-damping + root) / 2, (-damping - root) / 2
    c1 = (v0 - r2 * e0) / (r1 - r2)
    return c1 * np.exp(r1 * t) + (e0 - c1) * np.exp(r2 * t)


@pytest.mark.parametrize(
    ("damping", "closed_form"),
    [
        (KV, underdamped_error),
        (2 * np.sqrt(KP), critically_damped_error),
        (30.0, overdamped_error),
    ],
    ids=["authors_sqrt2Kp", "critical", "overdamped"],
)
@pytest.mark.parametrize("start_velocity", [0.0, 0.8])
def test_rollout_to_constant_attractor_matches_closed_form(damping, closed_form, start_velocity):
    # ZOH is exact for a constant attractor: the samples equal the continuous solution.
    dt, n_steps = 0.01, 600
    goal = np.array([0.4, -0.1, 0.25])
    start = np.array([0.0, 0.05, 0.1])
    velocity0 = np.full(3, start_velocity)
    positions, velocities = SpringDamper(KP, damping).rollout(
        np.tile(goal, (n_steps, 1)), start, dt, start_velocity=velocity0
    )
    t = dt * np.arange(n_steps + 1)[:, None]
    expected = goal + closed_form(t, start - goal, velocity0, KP, damping)
    np.testing.assert_allclose(positions, expected, rtol=0, atol=1e-10)
    # The velocity is the derivative of the closed form (central difference check).
    ep = closed_form(t + 1e-6, start - goal, velocity0, KP, damping)
    em = closed_form(t - 1e-6, start - goal, velocity0, KP, damping)
    np.testing.assert_allclose(velocities, (ep - em) / 2e-6, rtol=0, atol=1e-6)
    # Converged after 6 s (slowest decay e^{-t/tau} has tau <= 0.27 s for these gains).
    np.testing.assert_allclose(positions[-1], goal, atol=1e-4)
    np.testing.assert_allclose(velocities[-1], 0.0, atol=1e-3)


def test_rollout_of_demonstration_attractor_reproduces_demonstration(reaching_demos):
    # Driving the spring-damper with y_k held over [t_k, t_k + dt] (ZOH) delays the
    # attractor by dt/2 on average, so the path lags by about (dt/2) |a'|; the finite
    # differences add only O(dt^2). Measured: max error = 1.006-1.008 (dt/2) max|a'|
    # (about 2.5 mm), 0.06 mm at the end where the demonstration is at rest.
    spring_damper = SpringDamper(KP, KV)
    dt = reaching_demos.dt
    y = spring_damper.attractor(reaching_demos.positions, dt)
    for j in range(reaching_demos.n_demos):
        demo = reaching_demos.positions[j]
        positions, _ = spring_damper.rollout(y[j, :-1], demo[0], dt)
        error = np.linalg.norm(positions - demo, axis=1)
        max_speed = np.linalg.norm(np.gradient(demo, dt, axis=0), axis=1).max()
        assert error.max() <= 1.05 * (dt / 2) * max_speed
        assert error[-1] < 1e-4


def test_demonstration_reproduction_error_is_first_order_in_dt():
    # The ZOH lag (dt/2)|a'| halves when the sampling period halves.
    starts = np.array([[0.0, 0.0, 0.05]])
    ends = np.array([[0.4, 0.1, 0.15]])
    spring_damper = SpringDamper(KP, KV)
    max_errors = []
    for dt in (0.01, 0.005):
        t = dt * np.arange(round(1.99 / dt) + 1)
        demo = reaching_paths(t, starts, ends, lift_gain=1.0)[0]
        y = spring_damper.attractor(demo, dt)
        positions, _ = spring_damper.rollout(y[:-1], demo[0], dt)
        max_errors.append(np.linalg.norm(positions - demo, axis=1).max())
    assert max_errors[0] / max_errors[1] == pytest.approx(2.0, rel=0.05)


# --- TimeGMR ---------------------------------------------------------------------------


def test_time_gmr_equals_mixture_predict_and_weights_sum_to_one():
    rng = np.random.default_rng(3)
    mixture = random_time_mixture(rng, n_components=4, dim=4)
    gmr = TimeGMR(mixture)
    times = np.linspace(-0.5, 2.5, 301)
    np.testing.assert_allclose(gmr(times), mixture.predict([0], times[:, None]), atol=1e-12)
    weights = gmr.weights(times)
    assert weights.shape == (times.size, 4)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    # h_i(t) = pi_i N(t | mu_i^t, Sigma_i^tt) / sum_k (...), with scipy's density.
    densities = np.column_stack(
        [
            mixture.priors[i]
            * norm.pdf(times, mixture.means[i, 0], np.sqrt(mixture.covariances[i, 0, 0]))
            for i in range(4)
        ]
    )
    np.testing.assert_allclose(
        weights, densities / densities.sum(axis=1, keepdims=True), rtol=1e-9, atol=1e-14
    )


def test_time_gmr_single_component_is_the_regression_line():
    mean = np.array([1.0, 0.5, -0.2])
    covariance = np.array([[0.25, 0.1, -0.05], [0.1, 0.3, 0.0], [-0.05, 0.0, 0.2]])
    gmr = TimeGMR(GaussianMixture(np.ones(1), mean[None], covariance[None]))
    t = np.array([0.0, 1.0, 3.0])
    expected = mean[1:] + np.outer(t - mean[0], covariance[1:, 0] / covariance[0, 0])
    np.testing.assert_allclose(gmr(t), expected, atol=1e-14)


# --- TrajectoryModel <-> vector ------------------------------------------------------


@pytest.mark.parametrize(("n_components", "dim", "size"), [(4, 4, 32), (3, 5, 30)])
def test_trajectory_vector_round_trip_and_layout(n_components, dim, size):
    rng = np.random.default_rng(n_components)
    priors = rng.uniform(0.5, 1.0, n_components)
    priors /= priors.sum()
    means = rng.normal(size=(n_components, dim))
    directions = rng.normal(size=(n_components, dim))
    model = TrajectoryModel(priors, means, directions, reconstruction_covar=1e-3)
    vector = model.to_vector()
    assert model.vector_size == vector.size == 2 * n_components * dim == size
    assert model.n_components == n_components and model.n_dof == dim - 1
    for i in range(n_components):  # Eq. 11: [mu_1, w_1, ..., mu_K, w_K]
        np.testing.assert_array_equal(vector[2 * dim * i : 2 * dim * i + dim], means[i])
        np.testing.assert_array_equal(vector[2 * dim * i + dim : 2 * dim * (i + 1)], directions[i])
    back = TrajectoryModel.from_vector(vector, priors, reconstruction_covar=1e-3)
    np.testing.assert_array_equal(back.means, means)
    np.testing.assert_array_equal(back.directions, directions)
    np.testing.assert_array_equal(back.priors, priors)
    np.testing.assert_array_equal(back.to_vector(), vector)
    for i in range(n_components):  # Sigma_i = w_i w_i^T + sigma_rec I
        expected = np.outer(directions[i], directions[i]) + 1e-3 * np.eye(dim)
        np.testing.assert_allclose(back.mixture.covariances[i], expected, atol=1e-15)


def test_from_vector_rejects_a_vector_of_the_wrong_size():
    with pytest.raises(ValueError, match="multiple of 8"):
        TrajectoryModel.from_vector(np.zeros(30), np.full(4, 0.25))


# --- principal_vectors ---------------------------------------------------------------


def test_principal_vectors_give_best_rank_one_approximation():
    rng = np.random.default_rng(7)
    covariances = np.array([[random_spd(rng, 4) for _ in range(3)] for _ in range(2)])
    w = principal_vectors(covariances)
    assert w.shape == (2, 3, 4)
    for j in range(2):
        for i in range(3):
            # Eckart-Young: the best rank-1 approximation is s_1 u_1 u_1^T (SVD).
            u, singular, _ = np.linalg.svd(covariances[j, i])
            best = singular[0] * np.outer(u[:, 0], u[:, 0])
            np.testing.assert_allclose(np.outer(w[j, i], w[j, i]), best, atol=1e-12)
            assert w[j, i, 0] >= 0


def test_principal_vectors_orient_a_constructed_negative_eigenvector():
    v = np.array([-0.6, 0.8, 0.0])  # principal direction pointing back in time
    covariance = 4.0 * np.outer(v, v) + np.diag([0.01, 0.01, 0.02])
    w = principal_vectors(covariance)
    eigenvalue = np.linalg.eigvalsh(covariance)[-1]
    np.testing.assert_allclose(w, -np.sqrt(eigenvalue) * v, atol=1e-12)


# --- encode_demonstrations ------------------------------------------------------------


@pytest.fixture(scope="module")
def encoded(reaching_demos):
    return encode_demonstrations(reaching_demos, 4, SpringDamper(KP, KV))


def test_encoding_shapes_and_shared_priors(encoded, reaching_demos):
    n_demos, n_traj = reaching_demos.n_demos, 2 * 4 * 4
    assert encoded.vectors.shape == (n_demos, n_traj)
    assert encoded.priors.shape == (4,)
    assert encoded.priors.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(encoded.priors > 0)
    np.testing.assert_array_equal(encoded.task_params, reaching_demos.task_params)
    assert encoded.task_vectors.shape == (n_demos, n_traj + 6)
    np.testing.assert_array_equal(encoded.task_vectors[:, n_traj:], reaching_demos.task_params)
    # Each vector holds the fit's means and the oriented principal vectors (Eq. 11).
    for j in (0, 7):
        model = encoded.model(j)
        np.testing.assert_array_equal(model.means, encoded.fit.means[j])
        np.testing.assert_allclose(
            model.directions, principal_vectors(encoded.fit.covariances[j]), atol=0
        )
        assert np.all(model.directions[:, 0] >= 0)


def test_encoding_runs_the_em_to_convergence(encoded):
    # The EM objective (penalised by reg_covar, see tpdrake.numerics.gmm.fit_gmm) never
    # decreases, and the fit runs until its gain is below the tol of 1e-8.
    history = encoded.fit.objective
    assert encoded.fit.converged and history.size > 2
    assert np.all(np.diff(history) >= -1e-12 * np.abs(history[1:]))
    assert np.diff(history)[-1] < 1e-8 <= np.diff(history)[-2]


def test_encoded_demonstrations_end_near_their_end_points(encoded, reaching_demos):
    # K = 4 components over a 2-s reach give a piecewise-linear-in-time attractor
    # whose last segment cannot follow the attractor's curvature into the rest point.
    # Measured over seeds 0-3: max 12.7-13.0 mm, mean 7.0-7.9 mm (12 demos each).
    # Bound: 2 cm max, 1 cm mean (5% / 2.5% of the ~0.4 m reach).
    spring_damper = SpringDamper(KP, KV)
    duration = reaching_demos.t[-1] - reaching_demos.t[0]
    errors = []
    for j in range(reaching_demos.n_demos):
        _, positions, _ = encoded.model(j).rollout(
            spring_damper, reaching_demos.positions[j, 0], duration + 0.5, 0.01, duration
        )
        np.testing.assert_array_equal(positions[0], reaching_demos.positions[j, 0])
        errors.append(np.linalg.norm(positions[-1] - reaching_demos.task_params[j, 3:]))
    assert max(errors) < 0.02
    assert np.mean(errors) < 0.01


def test_encoding_is_deterministic(encoded, reaching_demos):
    again = encode_demonstrations(reaching_demos, 4, SpringDamper(KP, KV))
    np.testing.assert_array_equal(again.vectors, encoded.vectors)
    np.testing.assert_array_equal(again.priors, encoded.priors)
    np.testing.assert_array_equal(again.fit.objective, encoded.fit.objective)


def test_encoding_refuses_more_components_than_samples(reaching_demos):
    with pytest.raises(ValueError, match=r"decrease trajectory\.n_components"):
        encode_demonstrations(reaching_demos, reaching_demos.n_samples + 1, SpringDamper())


# --- How the attractor ends (trajectory.end_of_motion) --------------------------------

STEP = 1e-3  # a fine grid for the clocks' derivatives [s]


def test_extrapolate_is_the_attractor_held_at_the_motions_end_bit_for_bit(encoded, reaching_demos):
    """The paper's end: GMR up to T, then y(T); the rollout is the one written out here."""
    duration = reaching_demos.t[-1] - reaching_demos.t[0]
    spring_damper = SpringDamper(KP, KV)
    model = encoded.model(3)
    times = 0.002 * np.arange(round((duration + 0.5) / 0.002) + 1)
    np.testing.assert_array_equal(
        model.attractor_clock(times, duration, "extrapolate"), np.minimum(times, duration)
    )
    start = reaching_demos.positions[3, 0]
    got = model.rollout(spring_damper, start, duration + 0.5, 0.002, duration, "extrapolate")
    positions, velocities = spring_damper.rollout(
        model.attractor(np.minimum(times[:-1], duration)), start, 0.002
    )
    np.testing.assert_array_equal(got[0], times)
    np.testing.assert_array_equal(got[1], positions)
    np.testing.assert_array_equal(got[2], velocities)
    assert model.attractor_hold_time(duration, "extrapolate") == duration


def test_brake_slows_the_clock_to_a_stop_at_the_motions_end():
    """c = t up to t_K, then rate 1 falling linearly to 0 at T, then constant (s + T) / 2."""
    last_mean, motion_end = 1.5, 2.0
    times = STEP * np.arange(3001)
    clock = attractor_clock(times, motion_end, last_mean, "brake")
    before = times <= last_mean
    np.testing.assert_array_equal(clock[before], times[before])
    rate = np.gradient(clock, STEP)
    # The rate: continuous, 1 at t_K, 0 at T, linear in between (a quadratic clock).
    braking = (times > last_mean + STEP) & (times < motion_end - STEP)
    expected = (motion_end - times[braking]) / (motion_end - last_mean)
    np.testing.assert_allclose(rate[braking], expected, atol=1e-9)
    assert np.max(np.abs(np.diff(rate))) < 3 * STEP / (motion_end - last_mean)
    after = times >= motion_end
    np.testing.assert_allclose(clock[after], 0.5 * (last_mean + motion_end), rtol=0, atol=1e-15)
    assert np.all(np.diff(clock) >= 0)
    assert attractor_hold_time(motion_end, last_mean, "brake") == motion_end


def test_hold_keeps_the_attractor_at_the_last_mean_time():
    times = STEP * np.arange(3001)
    clock = attractor_clock(times, 2.0, 1.5, "hold")
    np.testing.assert_array_equal(clock, np.minimum(times, 1.5))
    assert attractor_hold_time(2.0, 1.5, "hold") == 1.5
    # A last mean beyond the motion's end changes nothing; one before 0 holds y(0).
    for mode in END_OF_MOTION:
        np.testing.assert_array_equal(
            attractor_clock(times, 2.0, 2.4, mode), np.minimum(times, 2.0)
        )
    np.testing.assert_array_equal(attractor_clock(times, 2.0, -0.3, "hold"), 0.0 * times)


def test_end_of_motion_names_are_checked():
    with pytest.raises(ValueError, match="use one of extrapolate, hold, brake"):
        attractor_clock(np.zeros(2), 2.0, 1.0, "stop")
    with pytest.raises(ValueError, match="use one of"):
        attractor_hold_time(2.0, 1.0, "stop")
    with pytest.raises(ValueError, match="needs the motion's end"):
        attractor_clock(np.zeros(2), None, 1.0, "brake")


def test_each_end_equals_the_papers_before_the_last_mean_and_is_constant_after_its_hold(
    encoded, reaching_demos
):
    duration = reaching_demos.t[-1] - reaching_demos.t[0]
    model = encoded.model(0)
    last_mean = model.last_mean_time
    assert last_mean == model.means[:, 0].max() and 0 < last_mean < duration
    times = 0.01 * np.arange(round((duration + 0.5) / 0.01) + 1)
    papers = model.attractor(np.minimum(times, duration))
    for mode in ("hold", "brake"):
        attractor = model.attractor(model.attractor_clock(times, duration, mode))
        before = times <= last_mean
        np.testing.assert_array_equal(attractor[before], papers[before])
        held = times >= model.attractor_hold_time(duration, mode)
        np.testing.assert_allclose(attractor[held], attractor[held][:1].repeat(held.sum(), 0),
                                   rtol=0, atol=1e-15)  # fmt: skip
        assert not np.allclose(attractor[-1], papers[-1], atol=1e-4)
    # brake stops the attractor where GMR is at (t_K + T) / 2, at rest.
    braked = model.attractor(model.attractor_clock(times, duration, "brake"))
    np.testing.assert_allclose(
        braked[-1], model.attractor(np.array([0.5 * (last_mean + duration)]))[0], atol=1e-15
    )
    # Its speed falls with the clock's rate, (T - t) / (T - t_K), to 0 at T.
    speed = np.linalg.norm(np.gradient(braked, 0.01, axis=0), axis=1)
    k_end, k_last = round(duration / 0.01), round(last_mean / 0.01)
    assert speed[k_end - 1] < 2 * 0.01 / (duration - last_mean) * speed[k_last]
    np.testing.assert_allclose(speed[k_end + 1 :], 0.0, atol=1e-12)


def test_braked_reproductions_end_at_rest_nearer_the_demonstrated_end(encoded, reaching_demos):
    """At the motion's end the paper's attractor still moves along the last component's
    line and the arm with it; braked, the reproduction is slower there and rests nearer
    the demonstrated end point."""
    duration = reaching_demos.t[-1] - reaching_demos.t[0]
    spring_damper = SpringDamper(KP, KV)
    n_motion = round(duration / 0.01)
    ends = {}
    for mode in ("extrapolate", "brake"):
        speeds, errors = [], []
        for j in range(reaching_demos.n_demos):
            _, positions, velocities = encoded.model(j).rollout(
                spring_damper, reaching_demos.positions[j, 0], duration + 0.5, 0.01, duration,
                mode,
            )  # fmt: skip
            speeds.append(np.linalg.norm(velocities[n_motion]))
            errors.append(np.linalg.norm(positions[-1] - reaching_demos.positions[j, -1]))
        ends[mode] = np.array(speeds), np.array(errors)
    # (seeds 0-3: 0.04 against 0.06 m/s, and 2.7-2.9 against 3.6-4.3 mm on average)
    assert np.all(ends["brake"][0] < 0.8 * ends["extrapolate"][0])
    assert np.mean(ends["brake"][1]) < 0.8 * np.mean(ends["extrapolate"][1])
