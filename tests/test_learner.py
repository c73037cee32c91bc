"""The three steps of the paper (tpdrake.learner) with an ideal and with fake executors."""

from dataclasses import replace

import numpy as np
import pytest

from tpdrake.config import load_scenario
from tpdrake.learner import (
    IdealExecutor,
    TrialOutcome,
    encode,
    evaluate_predictor,
    learn,
    reaching_demonstrations,
    spring_damper_for,
)
from tpdrake.numerics.demonstrations import generate_reaching
from tpdrake.numerics.elitist import elitist_regression
from tpdrake.numerics.trajectory import TrajectoryModel

N_TRAJ = 32  # K = 4 components over [t, x, y, z]: 2 K D = 32


def reaching_demos_for(scenario, seed):
    return reaching_demonstrations(scenario.demonstrations, np.random.default_rng(seed))


class OffsetExecutor:
    """Pretends every trial lands at ``query + offset``; records what it was given.

    Its diagnostics are the call's number, so a test can tell whose they are.
    """

    def __init__(self, offset, result=None):
        self.offset = np.asarray(offset, dtype=float)
        self.result = result
        self.calls = []

    def execute(self, model, task_params):
        self.calls.append((model.to_vector(), np.array(task_params)))
        measured = task_params + self.offset if self.result is None else self.result
        return TrialOutcome(measured, diagnostics=len(self.calls) - 1)


OFFSET = np.array([0.0, 0.0, 0.0, 0.01, -0.02, 0.005])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_step_reduces_the_final_point_error(reaching_scenario, seed):
    # IdealExecutor at dt = 0.01 (the demonstrations' period) stands in for the default
    # 1 ms at a tenth of the cost. 30 test queries, not 10: steps 2 and 3 are close, and
    # with few queries their order is noise.
    scenario = reaching_scenario
    assert scenario.trajectory.n_components == 4 and scenario.exploration.n_trials == 50
    demos = reaching_demos_for(scenario, seed)
    executor = IdealExecutor(scenario, dt=0.01)
    result = learn(demos, scenario, executor, np.random.default_rng(seed))
    queries = result.query_mixture.sample(30, np.random.default_rng(300 + seed))
    mean_errors = [
        evaluate_predictor(result.predictor(step), queries, executor, scenario.layout)[0].mean()
        for step in (1, 2, 3)
    ]
    assert mean_errors[0] > mean_errors[1] > mean_errors[2]
    assert mean_errors[0] > 0.01  # the demonstrations alone miss by centimetres
    assert mean_errors[2] < 0.005  # the task model lands within a few millimetres


def test_dataset_grows_by_measured_parameters(reaching_scenario, reaching_demos):
    executor = OffsetExecutor(OFFSET)
    seen = []
    result = learn(
        reaching_demos,
        reaching_scenario,
        executor,
        np.random.default_rng(0),
        n_trials=6,
        on_trial=lambda index, trial: seen.append((index, trial.diagnostics)),
    )
    n_demos = reaching_demos.n_demos
    # Each trial carries the diagnostics its own execution returned.
    assert seen == [(k, k) for k in range(6)]
    assert [trial.diagnostics for trial in result.trials] == list(range(6))
    assert len(result.trials) == len(executor.calls) == 6
    assert result.dataset.shape == (n_demos + 6, N_TRAJ + 6)
    np.testing.assert_array_equal(result.dataset[:n_demos], result.encoded.task_vectors)
    np.testing.assert_array_equal(result.step1.task_vectors, result.encoded.task_vectors)
    np.testing.assert_array_equal(result.step2.task_vectors, result.dataset)
    for k, (trial, (vector, query)) in enumerate(zip(result.trials, executor.calls, strict=True)):
        row = result.dataset[n_demos + k]
        np.testing.assert_array_equal(trial.query, query)
        np.testing.assert_array_equal(trial.measured, query + OFFSET)
        np.testing.assert_array_equal(row[N_TRAJ:], query + OFFSET)  # measured, not query
        assert not np.array_equal(row[N_TRAJ:], query)
        np.testing.assert_array_equal(row[:N_TRAJ], vector)
        np.testing.assert_array_equal(trial.vector, vector)
        assert trial.error == pytest.approx(np.linalg.norm(OFFSET[3:]))
        # Trial k was regressed on the demonstrations and the k trials before it.
        expected = elitist_regression(
            result.dataset[: n_demos + k],
            N_TRAJ,
            query,
            fraction=reaching_scenario.exploration.elite_fraction,
            regularization=reaching_scenario.exploration.elite_regularization,
        )
        np.testing.assert_allclose(vector, expected, rtol=0, atol=1e-12)


def test_evaluate_predictor_measures_the_final_point_distance(reaching_scenario, reaching_demos):
    result = learn(
        reaching_demos,
        reaching_scenario,
        OffsetExecutor(OFFSET),
        np.random.default_rng(0),
        n_trials=0,
    )
    assert result.dataset.shape == (reaching_demos.n_demos, N_TRAJ + 6)
    queries = result.query_mixture.sample(4, np.random.default_rng(1))
    errors, outcomes = evaluate_predictor(
        result.step3, queries, OffsetExecutor(OFFSET), reaching_scenario.layout
    )
    np.testing.assert_array_equal([o.measured for o in outcomes], queries + OFFSET)
    assert [o.diagnostics for o in outcomes] == [0, 1, 2, 3]  # in query order
    np.testing.assert_allclose(errors, np.linalg.norm(OFFSET[3:]), rtol=1e-12)


def test_same_seed_gives_identical_results(reaching_scenario, reaching_demos):
    executor = IdealExecutor(reaching_scenario, dt=0.01)

    def run(seed):
        return learn(
            reaching_demos, reaching_scenario, executor, np.random.default_rng(seed), n_trials=8
        )

    first, second, other = run(4), run(4), run(5)
    np.testing.assert_array_equal(first.dataset, second.dataset)
    np.testing.assert_array_equal(first.query_mixture.means, second.query_mixture.means)
    for name in ("priors", "means", "covariances"):
        np.testing.assert_array_equal(
            getattr(first.step3.mixture, name), getattr(second.step3.mixture, name)
        )
    assert not np.array_equal(first.trials[0].query, other.trials[0].query)


@pytest.mark.parametrize("outcomes", ["recorded", "measured"])
@pytest.mark.parametrize(
    ("returned", "match"),
    [
        (np.array([0.0, 0.0, np.nan, 0.4, 0.0, 0.1]), r"finite: False"),
        (np.array([0.4, 0.0, 0.1]), r"shape \(3,\).*expected \(6,\)"),
    ],
    ids=["nan", "wrong_shape"],
)
def test_a_bad_executor_result_raises(reaching_scenario, reaching_demos, returned, match, outcomes):
    # With measured outcomes the first execution is a demonstration's replay.
    scenario = reaching_scenario.replace(
        exploration=replace(reaching_scenario.exploration, demonstration_outcomes=outcomes)
    )
    executor = OffsetExecutor(OFFSET, result=returned)
    with pytest.raises(RuntimeError, match=match):
        learn(reaching_demos, scenario, executor, np.random.default_rng(0), n_trials=3)
    assert len(executor.calls) == 1  # the first bad execution stops the learning


def test_ideal_executor_measures_start_and_end(reaching_scenario, reaching_demos):
    result = learn(
        reaching_demos,
        reaching_scenario,
        OffsetExecutor(OFFSET),
        np.random.default_rng(0),
        n_trials=0,
    )
    executor = IdealExecutor(reaching_scenario, dt=0.01)
    query = reaching_demos.task_params[3]
    model = result.step1.predict(query)
    outcome = executor.execute(model, query)
    measured = outcome.measured
    assert outcome.diagnostics is None  # the ideal executor observes nothing else
    times, positions = executor.rollout(model, query)
    assert times[-1] == pytest.approx(reaching_scenario.duration + 0.5)
    np.testing.assert_array_equal(measured[:3], query[:3])  # starts at rest at x[p] start
    np.testing.assert_array_equal(measured[3:], positions[-1])


@pytest.mark.parametrize("end_of_motion", ["extrapolate", "hold", "brake"])
def test_ideal_executor_ends_the_motion_as_the_scenario_says(
    reaching_scenario, reaching_demos, end_of_motion
):
    scenario = reaching_scenario.replace(
        trajectory=replace(reaching_scenario.trajectory, end_of_motion=end_of_motion)
    )
    model = encode(reaching_demos, scenario).model(0)
    query = reaching_demos.task_params[0]
    executor = IdealExecutor(scenario, dt=0.01)
    _, positions = executor.rollout(model, query)
    duration = scenario.duration + scenario.simulation.settle
    expected = {
        mode: model.rollout(
            spring_damper_for(scenario), query[:3], duration, 0.01,
            hold_after=scenario.duration, end_of_motion=mode,
        )[1]
        for mode in ("extrapolate", "hold", "brake")
    }  # fmt: skip
    np.testing.assert_array_equal(positions, expected[end_of_motion])
    for mode, other in expected.items():  # the three ends land apart
        if mode != end_of_motion:
            assert np.linalg.norm(other[-1] - positions[-1]) > 1e-4, mode


def test_ideal_executor_refuses_a_joint_space_task():
    with pytest.raises(ValueError, match="3-DOF Cartesian"):
        IdealExecutor(load_scenario("wam"))


def test_demonstrations_timed_unlike_the_scenario_are_refused_with_the_remedy(
    reaching_scenario, reaching_demos
):
    from tpdrake.learner import scenario_timed_like

    other = reaching_scenario.replace(
        demonstrations=replace(reaching_scenario.demonstrations, n_samples=150)
    )
    with pytest.raises(ValueError, match=r"scenario_timed_like\(scenario, demos\)"):
        learn(reaching_demos, other, IdealExecutor(other, dt=0.01), np.random.default_rng(0))
    fitted = scenario_timed_like(other, reaching_demos)
    assert fitted.demonstrations.n_samples == reaching_demos.n_samples
    assert fitted.duration == pytest.approx(reaching_demos.t[-1] - reaching_demos.t[0])
    assert scenario_timed_like(reaching_scenario, reaching_demos) is reaching_scenario


class ScriptedStrategy:
    """Proposes given queries in order and records what it is told."""

    def __init__(self, queries):
        self.queries = [np.asarray(q, dtype=float) for q in queries]
        self.proposed = []
        self.observed = []

    def propose(self, rng):
        query = self.queries[len(self.proposed)]
        self.proposed.append(query)
        return query

    def observe(self, query, measured, accepted):
        self.observed.append((np.array(query), np.array(measured), accepted))


def test_a_user_strategy_chooses_the_queries_and_hears_every_outcome(
    reaching_scenario, reaching_demos
):
    queries = reaching_demos.task_params[:5] + 0.01
    strategy = ScriptedStrategy(queries)
    executor = OffsetExecutor(OFFSET)
    # Trial 2 is rejected (as one touching the obstacle would be).
    result = learn(
        reaching_demos,
        reaching_scenario,
        executor,
        np.random.default_rng(0),
        n_trials=5,
        strategy=strategy,
        accept_trial=lambda trial: not np.array_equal(trial.query, queries[2]),
    )
    assert len(strategy.observed) == 5
    for k, (query, measured, accepted) in enumerate(strategy.observed):
        np.testing.assert_array_equal(query, queries[k])
        np.testing.assert_array_equal(executor.calls[k][1], queries[k])  # what ran
        np.testing.assert_array_equal(measured, queries[k] + OFFSET)  # what was measured
        assert accepted == (k != 2) == result.trials[k].accepted
    n_demos = reaching_demos.n_demos
    assert result.dataset.shape[0] == n_demos + 4
    np.testing.assert_array_equal(
        result.dataset[n_demos:, N_TRAJ:], np.delete(queries, 2, 0) + OFFSET
    )


def test_the_default_strategy_is_the_scenarios(reaching_scenario, reaching_demos):
    from tpdrake.numerics.exploration import DemonstratedStrategy

    assert reaching_scenario.exploration.strategy == "demonstrated"
    executor = IdealExecutor(reaching_scenario, dt=0.01)
    default = learn(
        reaching_demos, reaching_scenario, executor, np.random.default_rng(3), n_trials=4
    )
    # The named strategy passed explicitly, over the mixture the learner fitted, runs
    # the same learning: the default is the scenario's strategy, nothing else.
    explicit = learn(
        reaching_demos,
        reaching_scenario,
        executor,
        np.random.default_rng(3),
        n_trials=4,
        strategy=DemonstratedStrategy(default.query_mixture),
    )
    np.testing.assert_array_equal(default.dataset, explicit.dataset)


def test_default_queries_are_reproducible_and_follow_the_query_mixture(
    reaching_scenario, reaching_demos
):
    def queries(seed, n_trials):
        result = learn(reaching_demos, reaching_scenario, OffsetExecutor(OFFSET),
                       np.random.default_rng(seed), n_trials=n_trials)  # fmt: skip
        return np.array([trial.query for trial in result.trials]), result.query_mixture

    first, mixture = queries(3, 60)
    again, _ = queries(3, 60)
    other, _ = queries(4, 4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[:4], other)
    # The paper's sampler: draws of the one-Gaussian query mixture, so the squared
    # Mahalanobis distances of the 60 queries follow a chi-square law with Np = 6
    # degrees of freedom (mean 6, standard error of the mean sqrt(12 / 60) = 0.45).
    assert mixture.n_components == 1
    offsets = np.linalg.solve(mixture.cholesky[0], (first - mixture.means[0]).T)
    squared = np.sum(offsets**2, axis=0)
    assert abs(squared.mean() - 6.0) < 4 * np.sqrt(12.0 / 60)
    assert np.mean(squared <= 5.348) == pytest.approx(0.5, abs=0.2)  # the chi2(6) median


def test_reaching_demonstrations_take_the_scenarios_sampling_and_boxes(reaching_scenario):
    config = reaching_scenario.demonstrations
    demos = reaching_demonstrations(config, np.random.default_rng(2), count=3)
    t = config.dt * np.arange(config.n_samples)
    expected = generate_reaching(t, 3, config.reaching, np.random.default_rng(2))
    np.testing.assert_array_equal(demos.t, expected.t)
    np.testing.assert_array_equal(demos.positions, expected.positions)
    assert reaching_demonstrations(config, np.random.default_rng(2)).n_demos == config.count


def test_exploration_context_carries_the_scenarios_settings(reaching_scenario, reaching_demos):
    from tpdrake.learner import exploration_context, fit_query_mixture

    task_params = encode(reaching_demos, reaching_scenario).task_params
    mixture = fit_query_mixture(task_params, reaching_scenario, np.random.default_rng(0))
    rows = np.zeros((2, N_TRAJ + 6))
    context = exploration_context(reaching_scenario, task_params, mixture, N_TRAJ, lambda: rows)
    exploration = reaching_scenario.exploration
    assert context.layout == reaching_scenario.layout
    assert context.elite_fraction == exploration.elite_fraction
    assert context.elite_regularization == exploration.elite_regularization
    assert context.extension == reaching_scenario.evaluation.extension
    assert context.reachable is None and context.region is None
    assert context.dataset() is rows and context.query_mixture is mixture


@pytest.mark.parametrize("proposal", [np.zeros(3), np.full(6, np.nan)], ids=["wrong_shape", "nan"])
def test_a_bad_proposal_stops_the_learning_with_the_strategy_named(
    reaching_scenario, reaching_demos, proposal
):
    executor = OffsetExecutor(OFFSET)
    with pytest.raises(RuntimeError, match=r"ScriptedStrategy proposed task parameters"):
        learn(
            reaching_demos,
            reaching_scenario,
            executor,
            np.random.default_rng(0),
            n_trials=2,
            strategy=ScriptedStrategy([proposal]),
        )
    assert executor.calls == []


def test_checkpoint_counts_are_sorted_distinct_and_end_with_the_trial_count():
    from tpdrake.learner import checkpoint_counts

    assert checkpoint_counts([20, 5, 5, 10], 20) == [5, 10, 20]
    with pytest.raises(ValueError, match="checkpoint 50 is beyond the 30 trials"):
        checkpoint_counts([5, 10, 50], 30)
    assert checkpoint_counts([], 7) == [7]
    assert checkpoint_counts([0], 0) == [0]
    with pytest.raises(ValueError, match=">= 0"):
        checkpoint_counts([-1], 5)


def test_checkpoints_record_the_dataset_and_do_not_change_the_learning(
    reaching_scenario, reaching_demos
):
    from tpdrake.learner import make_elitist

    executor = IdealExecutor(reaching_scenario, dt=0.01)
    n_demos = reaching_demos.n_demos
    accept = lambda trial: trial.query[3] > 0.35  # noqa: E731  (some trials rejected)
    plain = learn(reaching_demos, reaching_scenario, executor, np.random.default_rng(2),
                  n_trials=6, accept_trial=accept)  # fmt: skip
    curve = learn(reaching_demos, reaching_scenario, executor, np.random.default_rng(2),
                  n_trials=6, accept_trial=accept, checkpoints=[4, 0, 2])  # fmt: skip
    np.testing.assert_array_equal(curve.dataset, plain.dataset)
    np.testing.assert_array_equal(curve.step3.mixture.means, plain.step3.mixture.means)
    assert [c.trials for c in curve.checkpoints] == [0, 2, 4, 6]
    assert [c.trials for c in plain.checkpoints] == [6]
    accepted = np.cumsum([0] + [t.accepted for t in curve.trials])
    assert 0 < accepted[-1] < 6  # the filter did reject some
    assert [c.n_rows for c in curve.checkpoints] == [n_demos + accepted[n] for n in (0, 2, 4, 6)]
    # The last checkpoint is the final model itself, not a refit.
    step2, step3 = curve.predictors_at(curve.checkpoints[-1], np.random.default_rng(99))
    assert step2 is curve.step2 and step3 is curve.step3
    # An earlier one: elitist regression on the first rows, a task model fitted on them.
    early = curve.checkpoints[1]
    step2, step3 = curve.predictors_at(early, np.random.default_rng(99))
    np.testing.assert_array_equal(step2.task_vectors, curve.dataset[: early.n_rows])
    expected = make_elitist(curve.dataset[: early.n_rows], curve.encoded, reaching_scenario)
    query = reaching_demos.task_params[0] + 0.02
    np.testing.assert_array_equal(step2.predict(query).to_vector(),
                                  expected.predict(query).to_vector())  # fmt: skip
    own = learn(reaching_demos, reaching_scenario, executor, np.random.default_rng(2),
                n_trials=2, accept_trial=accept)  # fmt: skip
    np.testing.assert_array_equal(own.dataset, curve.dataset[: early.n_rows])
    assert step3.mixture.means.shape[1] == N_TRAJ + 6


def test_auto_task_model_size_passes_through(reaching_scenario, reaching_demos):
    scenario = reaching_scenario.replace(
        task_model=replace(reaching_scenario.task_model, n_components="auto", max_components=3)
    )
    result = learn(reaching_demos, scenario, IdealExecutor(scenario, dt=0.01),
                   np.random.default_rng(0), n_trials=4)  # fmt: skip
    selection = result.step3.selection
    assert selection is not None and list(selection.candidates) == [1, 2, 3]
    assert result.step3.mixture.n_components == selection.n_components


def _measured(scenario):
    import dataclasses

    explo = dataclasses.replace(scenario.exploration, demonstration_outcomes="measured")
    return scenario.replace(exploration=explo)


def test_measured_demonstration_outcomes_replay_each_demonstrations_own_model(
    reaching_scenario, reaching_demos
):
    scenario = _measured(reaching_scenario)
    executor = OffsetExecutor(OFFSET)
    result = learn(reaching_demos, scenario, executor, np.random.default_rng(0), n_trials=3)
    n_demos = reaching_demos.n_demos
    # The first P executions are the demonstrations' own models for their own task
    # parameters, then the exploration trials.
    assert len(executor.calls) == n_demos + 3 and len(result.replays) == n_demos
    encoded = result.encoded
    for k, (vector, query) in enumerate(executor.calls[:n_demos]):
        np.testing.assert_allclose(vector, encoded.vectors[k], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(query, encoded.task_params[k])
    # Their rows store what was achieved (query + offset), not what was recorded.
    np.testing.assert_array_equal(result.dataset[:n_demos, :N_TRAJ], encoded.vectors)
    np.testing.assert_allclose(
        result.dataset[:n_demos, N_TRAJ:], encoded.task_params + OFFSET, rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(result.step1.task_vectors, result.dataset[:n_demos])
    assert len(result.trials) == 3


def test_a_rejected_replay_keeps_the_recorded_task_parameters(reaching_scenario, reaching_demos):
    scenario = _measured(reaching_scenario)
    first = reaching_demos.task_params[0]
    result = learn(
        reaching_demos,
        scenario,
        OffsetExecutor(OFFSET),
        np.random.default_rng(0),
        n_trials=2,
        accept_trial=lambda trial: not np.array_equal(trial.query, first),
    )
    assert [replay.accepted for replay in result.replays] == [False] + [True] * (
        reaching_demos.n_demos - 1
    )
    np.testing.assert_array_equal(result.dataset[0], result.encoded.task_vectors[0])
    np.testing.assert_allclose(result.dataset[1, N_TRAJ:], result.encoded.task_params[1] + OFFSET)


def test_measured_outcomes_with_the_ideal_executor_store_the_rollouts_end(reaching_scenario):
    scenario = _measured(reaching_scenario)
    demos = reaching_demos_for(scenario, 3)
    executor = IdealExecutor(scenario, dt=0.01)
    result = learn(demos, scenario, executor, np.random.default_rng(3), n_trials=0)
    for k, replay in enumerate(result.replays):
        np.testing.assert_array_equal(replay.vector, result.encoded.vectors[k])
        model = TrajectoryModel.from_vector(
            replay.vector, result.encoded.priors, result.encoded.reconstruction_covar
        )
        _, positions = executor.rollout(model, demos.task_params[k])
        np.testing.assert_allclose(result.dataset[k, -3:], positions[-1], rtol=0, atol=1e-12)
    # The demonstrations' own models miss their recorded targets by millimetres: that
    # is the inconsistency the measured outcomes remove from the dataset.
    misses = np.linalg.norm(result.dataset[:, -3:] - demos.task_params[:, -3:], axis=1)
    assert np.median(misses) > 1e-3


@pytest.mark.parametrize("prior", ["map", "additive"])
def test_encode_fits_the_tensor_gmm_with_the_scenarios_covariance_prior(reaching_scenario, prior):
    from tpdrake.config import apply_overrides
    from tpdrake.numerics.gmm import fit_tensor_gmm
    from tpdrake.numerics.trajectory import attractor_datapoints

    settings = [f"trajectory.covariance_prior={prior}", "trajectory.min_iter=3"]
    scenario = apply_overrides(reaching_scenario, settings)
    demos = reaching_demos_for(scenario, 0)
    config = scenario.trajectory
    expected = fit_tensor_gmm(
        attractor_datapoints(demos, spring_damper_for(scenario)),
        config.n_components,
        max_iter=config.max_iter,
        tol=config.tol,
        reg_covar=config.reg_covar,
        covariance_prior=prior,
        min_iter=3,
    )
    fit = encode(demos, scenario).fit
    np.testing.assert_array_equal(fit.priors, expected.priors)
    np.testing.assert_array_equal(fit.means, expected.means)
    np.testing.assert_array_equal(fit.covariances, expected.covariances)
