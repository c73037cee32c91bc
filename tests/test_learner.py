"""The three steps of the paper (tpdrake.learner) with an ideal and with fake executors."""

import numpy as np
import pytest

from tpdrake.demonstrations import generate_reaching
from tpdrake.learner import IdealExecutor, evaluate_predictor, learn
from tpdrake.scenario import load_scenario
from tpdrake.task_model import elitist_regression

N_TRAJ = 32  # K = 4 components over [t, x, y, z]: 2 K D = 32


def reaching_demos_for(scenario, seed):
    return generate_reaching(scenario.demonstrations, np.random.default_rng(seed))


class OffsetExecutor:
    """Pretends every trial lands at ``query + offset``; records what it was given."""

    def __init__(self, offset, result=None):
        self.offset = np.asarray(offset, dtype=float)
        self.result = result
        self.calls = []

    def execute(self, model, task_params):
        self.calls.append((model.to_vector(), np.array(task_params)))
        if self.result is not None:
            return self.result
        return task_params + self.offset


OFFSET = np.array([0.0, 0.0, 0.0, 0.01, -0.02, 0.005])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_step_reduces_the_final_point_error(reaching_scenario, seed):
    # IdealExecutor at dt = 0.01 (the demonstrations' period) gives the same errors as
    # the default 1 ms to within 0.02 mm (measured, seeds 0-2) at a tenth of the cost.
    # 30 test queries, not 10: steps 2 and 3 are close, and with 10 queries the order
    # of the two is noise for some runs (seed 0: 1.60 / 1.59 mm; seed 6 with other
    # queries: 1.50 / 1.67 mm). Measured with these queries, step 1 / 2 / 3:
    #   seed 0: 18.0 / 2.08 / 1.36 mm, seed 1: 15.5 / 2.50 / 1.79 mm,
    #   seed 2: 18.4 / 2.35 / 1.68 mm (seeds 3-7: step 3 below step 2 by 13-47 %).
    scenario = reaching_scenario
    assert scenario.trajectory.n_components == 4 and scenario.exploration.n_trials == 50
    demos = reaching_demos_for(scenario, seed)
    executor = IdealExecutor(scenario, dt=0.01)
    result = learn(demos, scenario, executor, np.random.default_rng(seed))
    queries = result.query_mixture.sample(30, np.random.default_rng(300 + seed))
    mean_errors = [
        evaluate_predictor(result.predictor(step), queries, executor)[0].mean()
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
        on_trial=lambda index, trial: seen.append(index),
    )
    n_demos = reaching_demos.n_demos
    assert seen == list(range(6))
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
    errors, measured = evaluate_predictor(result.step3, queries, OffsetExecutor(OFFSET))
    np.testing.assert_array_equal(measured, queries + OFFSET)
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


@pytest.mark.parametrize(
    ("returned", "match"),
    [
        (np.array([0.0, 0.0, np.nan, 0.4, 0.0, 0.1]), r"finite: False"),
        (np.array([0.4, 0.0, 0.1]), r"shape \(3,\).*expected \(6,\)"),
    ],
    ids=["nan", "wrong_shape"],
)
def test_a_bad_executor_result_raises(reaching_scenario, reaching_demos, returned, match):
    executor = OffsetExecutor(OFFSET, result=returned)
    with pytest.raises(RuntimeError, match=match):
        learn(reaching_demos, reaching_scenario, executor, np.random.default_rng(0), n_trials=3)
    assert len(executor.calls) == 1  # the first bad trial stops the learning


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
    measured = executor.execute(model, query)
    times, positions = executor.rollout(model, query)
    assert times[-1] == pytest.approx(reaching_scenario.duration + 0.5)
    np.testing.assert_array_equal(measured[:3], query[:3])  # starts at rest at x[p] start
    np.testing.assert_array_equal(measured[3:], positions[-1])


def test_ideal_executor_refuses_a_joint_space_task():
    with pytest.raises(ValueError, match="3-DOF Cartesian"):
        IdealExecutor(load_scenario("wam"))


def test_demonstrations_timed_unlike_the_scenario_are_refused_with_the_remedy(
    reaching_scenario, reaching_demos
):
    from dataclasses import replace

    from tpdrake.learner import timed_like

    other = reaching_scenario.replace(
        demonstrations=replace(reaching_scenario.demonstrations, n_samples=150)
    )
    with pytest.raises(ValueError, match=r"timed_like\(scenario, demos\)"):
        learn(reaching_demos, other, IdealExecutor(other, dt=0.01), np.random.default_rng(0))
    fitted = timed_like(other, reaching_demos)
    assert fitted.demonstrations.n_samples == reaching_demos.n_samples
    assert fitted.duration == pytest.approx(reaching_demos.t[-1] - reaching_demos.t[0])
    assert timed_like(reaching_scenario, reaching_demos) is reaching_scenario
