"""Query strategies (tpdrake.numerics.exploration): constructed cases and an ideal-executor task."""

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from tpdrake.config import ScenarioError, load_scenario, validate_scenario
from tpdrake.learner import IdealExecutor, encode, exploration_context, scenario_strategy
from tpdrake.numerics.demonstrations import Demonstrations, reaching_paths
from tpdrake.numerics.elitist import elitist_regression
from tpdrake.numerics.exploration import (
    STRATEGIES,
    STRATEGY_NAMES,
    DemonstratedStrategy,
    ExplorationError,
    FrontierStrategy,
    LearningProgressStrategy,
    LeastExploredStrategy,
    MaxErrorStrategy,
    StrategyConfig,
    TrialHistory,
    UncertaintyStrategy,
    central_samples,
    first_reachable,
    make_strategy,
)
from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.layout import TaskLayout
from tpdrake.numerics.regions import Region, demonstrated_region
from tpdrake.numerics.trajectory import TrajectoryModel

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
N_TRAJ = 6  # a short synthetic trajectory vector
GOAL_3D = TaskLayout(0, 3)  # a synthetic task whose parameters are a 3-D goal
GOAL_2D = TaskLayout(0, 2)


def two_sided_mixture():
    """Targets left (y > 0) and right (y < 0) of a pillar, as in the WAM scenario."""
    return GaussianMixture(
        np.array([0.5, 0.5]),
        np.array([[0.6, 0.3, 0.4], [0.6, -0.3, 0.4]]),
        np.tile(np.diag([0.05, 0.05, 0.05]) ** 2, (2, 1, 1)),
    )


def synthetic_rows(task_params, rng):
    """Task vectors [x[t], x[p]] with x[t] a smooth function of x[p], shape (P, N_t + 3)."""
    p = np.asarray(task_params)
    traj = np.column_stack(
        [p, np.sin(3 * p[:, 0]) + p[:, 1] ** 2, p[:, 2] * p[:, 0], p[:, 1] * p[:, 2]]
    )
    return np.hstack([traj + 1e-4 * rng.standard_normal(traj.shape), p])


def synthetic_context(seed=0, reachable=None):
    """A WAM-like context over a synthetic 3-D task (goal only), the WAM's settings."""
    rng = np.random.default_rng(seed)
    mixture = two_sided_mixture()
    demos = mixture.sample(10, rng)
    rows = [row for row in synthetic_rows(demos, rng)]
    context = exploration_context(
        load_scenario("wam"), demos, mixture, N_TRAJ, lambda: np.asarray(rows), reachable
    )
    assert context.layout == TaskLayout(0, 3)
    return context, rows


def fake_measurement(query):
    """The trial lands off its target by an amount that grows with x (a deterministic law)."""
    return query + np.array([0.0, 0.05 * max(query[0] - 0.55, 0.0), 0.002])


def drive(name, seed, n_trials=12, reachable=None, scenario=None, measure=None):
    """Loop propose -> measure (default: fake_measurement) -> observe; the proposals (n, 3)."""
    scenario = load_scenario("wam") if scenario is None else scenario
    scenario.exploration.strategy = name
    context, rows = synthetic_context(0, reachable)
    strategy = scenario_strategy(scenario, context)
    rng = np.random.default_rng(seed)
    proposals = []
    for _ in range(n_trials):
        query = strategy.propose(rng)
        measured = (fake_measurement if measure is None else measure)(query)
        rows.append(synthetic_rows(measured[None], rng)[0])
        strategy.observe(query, measured, True)
        proposals.append(query)
    return np.array(proposals), strategy


def wam_scenario_without_drake():
    """The WAM scenario's settings (read without building anything)."""
    return load_scenario("wam")


@pytest.mark.parametrize("name", STRATEGY_NAMES)
def test_each_strategy_is_deterministic_for_a_seed(name):
    first, strategy = drive(name, seed=5)
    second, _ = drive(name, seed=5)
    other, _ = drive(name, seed=6)
    assert type(strategy) is STRATEGIES[name] and strategy.name == name
    assert first.shape == (12, 3) and np.all(np.isfinite(first))
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("name", STRATEGY_NAMES)
def test_each_strategy_proposes_near_the_demonstrations_and_adapts_to_outcomes(name):
    # What makes a query strategy: proposals of the task's shape near what it was shown
    # (the WAM's targets, within 0.5 m of the two centres), and, but for the paper's
    # sampler, proposals that depend on the measured outcomes.
    proposals, _ = drive(name, seed=2, n_trials=20)
    centres = two_sided_mixture().means
    nearest = np.linalg.norm(proposals[:, None] - centres[None], axis=2).min(axis=1)
    assert np.all(nearest < 0.5), nearest.max()
    perfect, _ = drive(name, seed=2, n_trials=20, measure=lambda query: query)
    assert np.array_equal(perfect, proposals) == (name == "demonstrated")


@pytest.mark.parametrize("name", ["least_explored", "max_error", "uncertainty"])
def test_candidate_strategies_propose_inside_the_central_demonstrated_distribution(name):
    scenario = wam_scenario_without_drake()
    coverage = scenario.exploration.strategies.candidate_coverage
    proposals, strategy = drive(name, seed=1, n_trials=20, scenario=scenario)
    mixture = strategy.mixture
    limit = chi2.ppf(coverage, 3)
    labels = np.argmax(mixture.log_component_densities(proposals), axis=1)
    for query, k in zip(proposals, labels, strict=True):
        residual = np.linalg.solve(mixture.cholesky[k], query - mixture.means[k])
        assert residual @ residual <= limit + 1e-9


def test_central_samples_keep_the_coverage_ellipsoid_and_its_share():
    mixture = two_sided_mixture()
    samples = central_samples(mixture, 4000, np.random.default_rng(0), 0.9)
    labels = np.argmax(mixture.log_component_densities(samples), axis=1)
    squared = np.array(
        [
            np.sum(np.linalg.solve(mixture.cholesky[k], x - mixture.means[k]) ** 2)
            for x, k in zip(samples, labels, strict=True)
        ]
    )
    assert squared.max() <= chi2.ppf(0.9, 3)
    # Inside the ellipsoid the law is unchanged: the median radius is the 45 % quantile.
    assert np.median(squared) == pytest.approx(chi2.ppf(0.45, 3), rel=0.06)
    every = central_samples(mixture, 10, np.random.default_rng(0), 1.0)
    np.testing.assert_array_equal(every, mixture.sample(10, np.random.default_rng(0)))


def test_least_explored_picks_the_candidate_farthest_from_the_explored_points():
    mixture = GaussianMixture(np.ones(1), np.array([[0.0, 0.0, 0.0]]), np.eye(3)[None] * 0.01)
    # Everything explored lies at x < 0: the farthest candidate has the largest x.
    explored = np.column_stack([np.linspace(-0.3, -0.05, 8), np.zeros(8), np.zeros(8)])
    strategy = LeastExploredStrategy(mixture, explored, candidates=50, layout=GOAL_3D)
    candidates = strategy.draw_candidates(np.random.default_rng(7))
    proposal = strategy.propose(np.random.default_rng(7))
    distances = np.linalg.norm(candidates[:, None, :] - explored[None], axis=2).min(axis=1)
    np.testing.assert_array_equal(proposal, candidates[np.argmax(distances)])
    assert proposal[0] > 0.1
    # A trial there counts as explored: the next proposal moves elsewhere.
    strategy.observe(proposal, proposal, True)
    assert np.linalg.norm(strategy.propose(np.random.default_rng(7)) - proposal) > 0.05
    # A rejected trial counts by its query (it was tried), not by where it ended.
    rejected = LeastExploredStrategy(mixture, explored, candidates=50, layout=GOAL_3D)
    rejected.observe(proposal, proposal + 5.0, False)
    np.testing.assert_array_equal(rejected.explored()[-1], proposal)


def test_max_error_picks_the_area_where_past_trials_missed_most():
    mixture = GaussianMixture(np.ones(1), np.zeros((1, 3)), np.eye(3)[None] * 0.01)
    strategy = MaxErrorStrategy(
        mixture, np.zeros((2, 3)), candidates=100, neighbours=3, layout=GOAL_3D
    )
    # Before `neighbours` trials it falls back to the least explored candidate.
    candidates = strategy.draw_candidates(np.random.default_rng(2))
    first = strategy.propose(np.random.default_rng(2))
    np.testing.assert_array_equal(first, candidates[np.argmax(np.linalg.norm(candidates, axis=1))])
    # Trials on a grid in y: those at y > 0 missed by 30 mm, those at y < 0 by 1 mm.
    for y in np.linspace(-0.2, 0.2, 9):
        query = np.array([0.0, y, 0.0])
        miss = 0.03 if y > 0 else 0.001
        strategy.observe(query, query + np.array([miss, 0.0, 0.0]), True)
    np.testing.assert_allclose(strategy.history.errors[:2], 0.001)
    for seed in range(5):
        assert strategy.propose(np.random.default_rng(seed))[1] > 0
    # The prediction is the mean error of the k nearest trials (brute force).
    probe = np.array([[0.0, 0.12, 0.0], [0.0, -0.15, 0.01]])
    queries = strategy.history.queries
    nearest = np.argsort(np.linalg.norm(probe[:, None] - queries[None], axis=2), axis=1)[:, :3]
    np.testing.assert_allclose(
        strategy.predicted_errors(probe), strategy.history.errors[nearest].mean(axis=1)
    )


def test_uncertainty_picks_the_sparse_area_where_the_conditional_covariance_is_largest():
    rng = np.random.default_rng(4)
    # Dense, exactly linear data at x < 0; a few points at x > 0 where x[t] is curved.
    dense = rng.uniform([-0.5, -0.2, -0.2], [0.0, 0.2, 0.2], size=(60, 3))
    sparse = rng.uniform([0.0, -0.2, -0.2], [0.5, 0.2, 0.2], size=(6, 3))

    def trajectory(p):
        return np.column_stack([p @ np.array([1.0, 2.0, -1.0]), 5.0 * np.maximum(p[:, 0], 0) ** 2])

    dataset = np.hstack([trajectory(np.vstack([dense, sparse])), np.vstack([dense, sparse])])
    mixture = GaussianMixture(np.ones(1), np.zeros((1, 3)), np.diag([0.3, 0.1, 0.1])[None] ** 2)
    strategy = UncertaintyStrategy(
        mixture, dense, lambda: dataset, 2, candidates=100, elite_fraction=0.25, layout=GOAL_3D
    )
    candidates = strategy.draw_candidates(np.random.default_rng(0))
    traces = strategy.scores(candidates)
    proposal = strategy.propose(np.random.default_rng(0))
    np.testing.assert_array_equal(proposal, candidates[np.argmax(traces)])
    assert proposal[0] > 0.1
    assert traces[candidates[:, 0] > 0.1].mean() > 10 * traces[candidates[:, 0] < -0.1].mean()


def test_learning_progress_splits_a_full_cell_at_the_median_of_its_widest_dimension():
    mixture = GaussianMixture(np.ones(1), np.zeros((1, 2)), np.eye(2)[None] * 0.1)
    demos = np.array([[-1.0, -0.25], [1.0, 0.25]])  # widest along x
    strategy = LearningProgressStrategy(mixture, demos, capacity=4, margin=0.0, layout=GOAL_2D)
    xs = [-0.8, -0.6, 0.1, 0.5, 0.7]
    for x in xs:
        assert len(strategy.cells) == 1
        query = np.array([x, 0.0])
        strategy.observe(query, query + np.array([0.01, 0.0]), True)
    assert len(strategy.cells) == 2
    low, high = strategy.cells
    assert low.upper[0] == high.lower[0] == pytest.approx(np.median(xs))
    np.testing.assert_array_equal(low.lower, [-1.0, -0.25])
    np.testing.assert_array_equal(high.upper, [1.0, 0.25])
    assert low.trials == [0, 1, 2] and high.trials == [3, 4]


def test_learning_progress_prefers_the_cell_whose_errors_fall():
    mixture = GaussianMixture(np.ones(1), np.zeros((1, 2)), np.eye(2)[None] * 0.3)
    demos = np.array([[-1.0, -0.25], [1.0, 0.25]])
    strategy = LearningProgressStrategy(
        mixture,
        demos,
        capacity=5,
        window=8,
        random_share=0.1,
        temperature=0.25,
        margin=0.0,
        layout=GOAL_2D,
    )
    # Alternate: left trials improve from 40 mm to 5 mm, right ones stay at 20 mm. The
    # first split (6 trials) falls at x = 0, between the two sides.
    left_errors = np.linspace(0.04, 0.005, 8)
    for k in range(8):
        for x, error in ((-0.5 - 0.01 * k, left_errors[k]), (0.5 + 0.01 * k, 0.02)):
            query = np.array([x, 0.0])
            strategy.observe(query, query + np.array([0.0, error]), True)
    assert len(strategy.cells) >= 3
    progress = strategy.progress()
    left = [i for i, c in enumerate(strategy.cells) if c.upper[0] <= 0.0]
    right = [i for i, c in enumerate(strategy.cells) if c.lower[0] >= 0.0]
    assert left and right and len(left) + len(right) == len(strategy.cells)
    assert progress[left].max() > 0.01 and progress[right].max() == pytest.approx(0.0)
    rng = np.random.default_rng(0)
    proposals = np.array([strategy.propose(rng) for _ in range(300)])
    assert np.all(np.abs(proposals) <= [1.0, 0.25])  # inside the region
    assert np.mean(proposals[:, 0] < 0) > 0.8
    np.testing.assert_allclose(strategy.cell_probabilities().sum(), 1.0)


def test_learning_progress_queries_respect_reachability():
    mixture = GaussianMixture(np.ones(1), np.zeros((1, 2)), np.eye(2)[None] * 0.3)
    demos = np.array([[-1.0, -0.25], [1.0, 0.25]])
    strategy = LearningProgressStrategy(
        mixture, demos, capacity=4, reachable=lambda X: X[:, 0] > 0.5, layout=GOAL_2D
    )
    rng = np.random.default_rng(1)
    proposals = np.array([strategy.propose(rng) for _ in range(50)])
    assert np.all(proposals[:, 0] > 0.5)


def test_first_reachable_asks_lazily():
    asked = []

    def reachable(points):
        asked.append(points.shape[0])
        return points[:, 0] > 9.5

    points = np.arange(30.0)[:, None]
    assert first_reachable(points, reachable) == 10
    assert asked == [1, 4, 16]
    assert first_reachable(points, None) == 0
    assert first_reachable(points, lambda p: np.zeros(len(p), bool)) is None


# The frontier on a constructed ideal-executor task: a point robot (3 prismatic joints,
# positions = tip) that starts at a fixed point and reaches targets left and right of a
# pillar. Reachable: outside the pillar's footprint |y| < PILLAR_Y, x in PILLAR_X.
START = np.array([0.3, 0.0, 0.4])
PILLAR_X, PILLAR_Y = (0.35, 0.65), 0.15


def pillar_reachable(X):
    X = np.atleast_2d(X)
    return ~((np.abs(X[:, 1]) < PILLAR_Y) & (X[:, 0] > PILLAR_X[0]) & (X[:, 0] < PILLAR_X[1]))


def point_task(seed):
    scenario = load_scenario("reaching")
    scenario.plant.start_posture = list(START)
    scenario.trajectory.n_components = 3
    scenario.exploration.query_components = 2
    scenario.exploration.strategy = "frontier"
    validate_scenario(scenario)
    rng = np.random.default_rng(seed)
    side = np.repeat([1.0, -1.0], 4)
    ends = np.column_stack(
        [rng.uniform(0.5, 0.7, 8), side * rng.uniform(0.2, 0.4, 8), rng.uniform(0.3, 0.5, 8)]
    )
    t = scenario.demonstrations.dt * np.arange(scenario.demonstrations.n_samples)
    positions = reaching_paths(t, np.tile(START, (8, 1)), ends, 1.0)
    return scenario, Demonstrations(t=t, positions=positions, task_params=ends)


def outside_distance(region, X):
    """Distance of each point to the nearest box of the region, in that box's widths."""
    excess = np.maximum(region.lower[None] - X[:, None], X[:, None] - region.upper[None])
    return np.min(np.linalg.norm(np.maximum(excess, 0.0) / region.widths[None], axis=2), axis=1)


def test_frontier_moves_outward_on_an_ideal_executor_task_and_never_proposes_the_unreachable():
    from tpdrake.learner import fit_query_mixture

    scenario, demos = point_task(0)
    encoded = encode(demos, scenario)
    mixture = fit_query_mixture(demos.task_params, scenario, np.random.default_rng(0))
    rows = [row for row in encoded.task_vectors]
    n_traj = encoded.vectors.shape[1]
    context = exploration_context(
        scenario, demos.task_params, mixture, n_traj, lambda: np.asarray(rows), pillar_reachable
    )
    assert context.layout == scenario.layout == TaskLayout(0, 3)  # a fixed start
    strategy = scenario_strategy(scenario, context)
    assert isinstance(strategy, FrontierStrategy)
    demonstrated = demonstrated_region(demos.task_params, mixture)
    assert demonstrated.n_boxes == 2
    np.testing.assert_allclose(strategy.target.boxes, demonstrated.grow(0.5).boxes)
    executor = IdealExecutor(scenario, dt=0.01)
    rng = np.random.default_rng(1)
    proposals = []
    for _ in range(24):
        query = strategy.propose(rng)
        vector = elitist_regression(np.asarray(rows), n_traj, query)
        model = TrajectoryModel.from_vector(vector, encoded.priors, encoded.reconstruction_covar)
        measured = executor.execute(model, query).measured
        rows.append(np.concatenate([vector, measured]))
        strategy.observe(query, measured, True)
        proposals.append(query)
    proposals = np.array(proposals)
    assert pillar_reachable(proposals).all()
    assert strategy.target.contains(proposals).all()
    distance = outside_distance(demonstrated, proposals)
    assert distance[-8:].mean() > 1.5 * distance[:8].mean()
    assert distance[-8:].mean() > 0.1
    # The reached points spread: successful trials became anchors.
    assert strategy.anchors.shape[0] > demos.n_demos + 10


def frontier_on_a_line(**settings):
    """A 3-D frontier from two demonstrations on the x axis, target region x in [-1, 3]."""
    demos = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    target = Region(np.array([[[-1.0, -1.0, -1.0], [3.0, 2.0, 2.0]]]))
    return FrontierStrategy(demos, target, np.ones(3), layout=GOAL_3D, **settings)


def test_frontier_steps_shrink_after_bad_misses_and_grow_after_successes():
    strategy = frontier_on_a_line(step=0.4, min_step=0.05, max_step=0.8, miss_error=0.02)
    rng = np.random.default_rng(0)
    query = strategy.propose(rng)
    anchor = strategy.pending_anchor
    assert np.linalg.norm(query - strategy.anchors[anchor]) <= 0.4 + 1e-12
    strategy.observe(query, query + np.array([0.1, 0.0, 0.0]), True)  # a 100 mm miss
    assert strategy.pending_anchor is None
    assert strategy.steps[anchor] == pytest.approx(0.2)
    assert strategy.anchors.shape[0] == 2  # a miss reaches nothing
    query = strategy.propose(rng)
    anchor = strategy.pending_anchor
    before = strategy.steps[anchor]
    strategy.observe(query, query, False)  # rejected (e.g. a contact): shrink as well
    assert strategy.steps[anchor] == pytest.approx(max(0.05, 0.5 * before))
    query = strategy.propose(rng)
    anchor = strategy.pending_anchor
    before = strategy.steps[anchor]
    strategy.observe(query, query + np.array([0.001, 0, 0]), True)  # within miss_error
    assert strategy.steps[anchor] == pytest.approx(min(0.8, 1.5 * before))
    assert strategy.anchors.shape[0] == 3
    np.testing.assert_allclose(strategy.anchors[-1], query + np.array([0.001, 0, 0]))
    assert strategy.steps[-1] == strategy.steps[anchor]
    for _ in range(20):  # shrinking stops at min_step
        strategy.observe(strategy.anchors[0], strategy.anchors[0] + 1.0, True)
    assert strategy.steps[0] == pytest.approx(0.05)


def test_frontier_never_proposes_what_is_unreachable_and_shrinks_those_steps():
    # Only x <= 1.2 is reachable: every step past it is refused.
    strategy = frontier_on_a_line(step=0.5, reachable=lambda X: X[:, 0] <= 1.2)
    rng = np.random.default_rng(2)
    for _ in range(30):
        query = strategy.propose(rng)
        assert query[0] <= 1.2 and strategy.target.contains(query[None])[0]
        strategy.observe(query, query, True)
    assert strategy.steps.min() < 0.5


def test_frontier_falls_back_to_a_reached_point_and_fails_clearly():
    only_demos = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    strategy = frontier_on_a_line(
        reachable=lambda X: np.all(np.isin(X, only_demos), axis=1), targets=3
    )
    query = strategy.propose(np.random.default_rng(0))
    assert any(np.array_equal(query, demo) for demo in only_demos)
    stuck = frontier_on_a_line(reachable=lambda X: np.zeros(len(X), bool))
    with pytest.raises(ExplorationError, match="no step and no reached point is reachable"):
        stuck.propose(np.random.default_rng(0))
    with pytest.raises(ExplorationError, match="no demonstration lies in the target region"):
        FrontierStrategy(
            only_demos + 10.0,
            Region(np.array([[[0.0] * 3, [1.0] * 3]])),
            np.ones(3),
            layout=GOAL_3D,
        )


def test_candidate_strategies_skip_unreachable_candidates():
    def left_only(X):
        return X[:, 1] > 0

    for name in ("least_explored", "max_error", "uncertainty"):
        proposals, _ = drive(name, seed=3, reachable=left_only)
        assert np.all(proposals[:, 1] > 0), name
    context, _ = synthetic_context(0, reachable=lambda X: np.zeros(len(X), bool))
    expected = r"none of 10 x 10 candidates is reachable.*--strategy demonstrated"
    with pytest.raises(ExplorationError, match=expected):
        make_strategy("least_explored", context, StrategyConfig()).propose(np.random.default_rng(0))


def test_the_registry_is_the_one_table_of_names():
    assert (
        STRATEGY_NAMES
        == tuple(STRATEGIES)
        == (
            "demonstrated",
            "least_explored",
            "max_error",
            "uncertainty",
            "learning_progress",
            "frontier",
        )
    )
    context, _ = synthetic_context(0)
    for name, strategy_class in STRATEGIES.items():
        assert strategy_class.name == name
        assert type(make_strategy(name, context, StrategyConfig())) is strategy_class
    assert isinstance(
        make_strategy("demonstrated", context, StrategyConfig()), DemonstratedStrategy
    )
    with pytest.raises(
        ExplorationError, match="'nonsense'; use one of demonstrated, least_explored"
    ):
        make_strategy("nonsense", context, StrategyConfig())
    with pytest.raises(ValueError):  # an ExplorationError is a ValueError
        make_strategy("Demonstrated", context, StrategyConfig())


def test_make_strategy_passes_the_settings_and_the_context():
    context, _ = synthetic_context(0)
    settings = StrategyConfig(candidates=7, candidate_coverage=0.8, neighbours=5, cell_capacity=3)
    max_error = make_strategy("max_error", context, settings)
    assert (max_error.n_candidates, max_error.coverage, max_error.neighbours) == (7, 0.8, 5)
    assert make_strategy("learning_progress", context, settings).capacity == 3
    uncertainty = make_strategy(
        "uncertainty", dataclasses.replace(context, elite_fraction=0.3), settings
    )
    assert uncertainty.elite_fraction == 0.3
    assert uncertainty.regularization == context.elite_regularization
    # frontier's target: the demonstrated region grown by the context's extension, or
    # an explicit region that replaces it.
    demonstrated = demonstrated_region(context.demo_task_params, context.query_mixture)
    grown = make_strategy("frontier", dataclasses.replace(context, extension=0.25), settings)
    np.testing.assert_allclose(grown.target.boxes, demonstrated.grow(0.25).boxes)
    region = Region(np.array([[[0.0, -1.0, 0.0], [1.0, 1.0, 1.0]]]))
    frontier = make_strategy("frontier", dataclasses.replace(context, region=region), settings)
    assert frontier.target is region


@pytest.mark.parametrize(
    "field, value",
    [
        ("candidates", 0),
        ("candidate_coverage", 0.0),
        ("neighbours", 0),
        ("cell_capacity", 1),
        ("progress_window", 1),
        ("random_share", 1.5),
        ("progress_temperature", 0.0),
        ("cell_margin", -0.1),
        ("cell_draws", 0),
        ("frontier_step", 2.0),
        ("frontier_shrink", 0.0),
        ("frontier_grow", 0.5),
        ("miss_error", 0.0),
        ("frontier_targets", 0),
    ],
)
def test_scenario_rejects_bad_strategy_settings(field, value):
    scenario = load_scenario("wam")
    setattr(scenario.exploration.strategies, field, value)
    with pytest.raises(ScenarioError, match=f"exploration.strategies.{field}"):
        validate_scenario(scenario)


def test_strategy_errors_are_over_the_scenarios_goal_coordinates():
    # Reaching: the last 3 of 6 parameters; push: both of its 2 (the box's x, y).
    history = TrialHistory(TaskLayout(3, 3))
    history.add(np.array([9.0, 9.0, 9.0, 0.0, 0.0, 0.0]), np.array([0, 0, 0, 3.0, 4.0, 0]), True)
    np.testing.assert_allclose(history.errors, [5.0])
    history = TrialHistory(TaskLayout(0, 2))
    history.add(np.array([0.0, 0.0]), np.array([3.0, 4.0]), True)
    np.testing.assert_allclose(history.errors, [5.0])


def test_bench_exploration_quick():
    result = subprocess.run(
        [sys.executable, str(SCRIPTS / "bench_exploration.py"), "--quick"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    rows = [line.split("|")[1:-1] for line in result.stdout.splitlines() if line.startswith("| ")]
    header, table = rows[0], {row[0].strip(): row for row in rows[1:]}
    assert [cell.strip() for cell in header] == [
        "strategy",
        "median [ms]",
        "best [ms]",
        "under 5 ms",
    ]
    assert sorted(table) == sorted(STRATEGY_NAMES) and len(rows) == 1 + len(STRATEGY_NAMES)
    for name, (_, median, best, verdict) in table.items():
        median_ms, best_ms = float(median), float(best)
        assert math.isfinite(median_ms) and 0 < best_ms <= median_ms, name
        assert verdict.strip() == ("yes" if median_ms < 5.0 else "no"), name
