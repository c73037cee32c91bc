"""``exploration.query_components: auto``: the query GMM sized by BIC among the counts its
demonstrations can carry, validated, and recorded per run."""

import json

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from tpdrake import cli
from tpdrake.config import ScenarioError, load_scenario
from tpdrake.config.loading import apply_overrides
from tpdrake.learner import fit_query_mixture
from tpdrake.numerics.selection import query_components_cap, select_query_components

REG = 1e-6


def two_clusters(rng: np.random.Generator, per_cluster: int = 5) -> np.ndarray:
    """Points around (0, 0, 0) and (0, 0.5, 0), spread 0.05: the WAM's ten targets, five on
    each side of its pillar, ten spreads apart."""
    centres = np.repeat([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]], per_cluster, axis=0)
    return centres + 0.05 * rng.standard_normal(centres.shape)


def test_two_well_separated_clusters_get_two_components():
    for seed in range(5):
        data = two_clusters(np.random.default_rng(seed))
        selection = select_query_components(data, 4, rng=np.random.default_rng(seed))
        assert selection.n_components == 2
        np.testing.assert_array_equal(selection.candidates, [1, 2])  # 10 // (3 + 1)


def test_one_blob_gets_one_component_and_its_bic_is_the_closed_form():
    data = np.random.default_rng(4).standard_normal((60, 2))
    selection = select_query_components(data, 4, rng=np.random.default_rng(0), reg_covar=REG)
    assert selection.n_components == 1
    # BIC(1) = -2 sum log N(x; mean, ML covariance + reg I) + (2 + 3) log P.
    mean = data.mean(axis=0)
    covariance = np.cov(data.T, bias=True) + REG * np.eye(2)
    log_likelihood = multivariate_normal(mean, covariance).logpdf(data).sum()
    expected = -2.0 * log_likelihood + 5 * np.log(60)
    assert selection.scores[0] == pytest.approx(expected, rel=1e-9)
    assert np.all(selection.scores[1:] > selection.scores[0])


def test_the_same_seed_gives_the_same_choice():
    data = two_clusters(np.random.default_rng(1), per_cluster=10)
    first = select_query_components(data, 4, rng=np.random.default_rng(9))
    second = select_query_components(data, 4, rng=np.random.default_rng(9))
    assert first.n_components == second.n_components
    np.testing.assert_array_equal(first.scores, second.scores)


@pytest.mark.parametrize(
    ("n_points", "n_params", "max_components", "candidates"),
    [
        (6, 2, 4, [1, 2]),  # 6 // 3: each component keeps Np + 1 = 3 points
        (3, 3, 4, [1]),  # fewer demonstrations than one component needs: 1
        (10, 3, 4, [1, 2]),  # the WAM's 10 demonstrations of 3 task parameters
        (40, 2, 3, [1, 2, 3]),  # the data allows 13: max_components caps
    ],
)
def test_the_candidates_are_capped_by_the_demonstrations(
    n_points, n_params, max_components, candidates
):
    data = np.random.default_rng(2).standard_normal((n_points, n_params))
    assert query_components_cap(n_points, n_params) == max(1, n_points // (n_params + 1))
    selection = select_query_components(data, max_components, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(selection.candidates, candidates)


def test_an_uncapped_bic_would_split_the_clusters_to_collapse():
    """Why the cap: 10 points in 3-D, 4 components of 2-3 points each buy the best BIC."""
    from tpdrake.numerics.selection import select_n_components

    data = two_clusters(np.random.default_rng(3))
    uncapped = select_n_components(data, 4, rng=np.random.default_rng(0), criterion="bic")
    capped = select_query_components(data, 4, rng=np.random.default_rng(0))
    assert uncapped.n_components > 2
    assert capped.n_components == 2


def test_fit_query_mixture_sizes_the_wams_demonstrations_by_the_data():
    scenario = load_scenario("wam")
    assert scenario.exploration.query_components == 2  # pinned by the built-in
    auto = apply_overrides(scenario, ["exploration.query_components=auto"])
    data = two_clusters(np.random.default_rng(6))
    first = fit_query_mixture(data, auto, np.random.default_rng(3))
    again = fit_query_mixture(data, auto, np.random.default_rng(3))
    assert first.n_components == 2
    np.testing.assert_array_equal(first.means, again.means)
    one = apply_overrides(auto, ["exploration.max_query_components=1"])
    assert fit_query_mixture(data, one, np.random.default_rng(3)).n_components == 1


def test_auto_is_the_default_and_the_built_in_scenarios_pin_their_counts():
    from tpdrake.config import Scenario

    assert Scenario().exploration.query_components == "auto"
    assert Scenario().exploration.max_query_components == 4
    pinned = {"reaching": 1, "wam": 2, "push": 1}
    for name, count in pinned.items():
        for variant in (name, f"{name}-paper"):
            assert load_scenario(variant).exploration.query_components == count, variant


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("exploration.query_components=many", "exploration.query_components is 'many'"),
        ("exploration.query_components=0", "exploration.query_components is 0"),
        ("exploration.query_components=20", "more than the 10 demonstrations"),
        ("exploration.max_query_components=0", "exploration.max_query_components is 0"),
        ("evaluation.test_query_components=some", "evaluation.test_query_components is 'some'"),
        ("evaluation.test_query_components=0", "evaluation.test_query_components is 0"),
        ("evaluation.test_query_components=11", "from 1 to the 10 demonstrations"),
    ],
)
def test_bad_values_are_one_line_scenario_errors(override, fragment):
    with pytest.raises(ScenarioError) as raised:
        apply_overrides(load_scenario("wam"), [override])
    message = str(raised.value)
    assert fragment in message and "\n" not in message


def test_test_queries_can_keep_their_gmm_whatever_the_exploration_uses():
    """evaluation.test_query_components fixes the test queries' GMM: campaigns that
    differ in exploration.query_components are then scored on the same queries."""
    from tpdrake.campaign.run import draw_test_queries

    wam = load_scenario("wam")
    data = two_clusters(np.random.default_rng(6))

    def queries(*overrides):
        scenario = apply_overrides(wam, list(overrides))
        return draw_test_queries(scenario, data, 5, np.random.default_rng(1))

    one = queries("exploration.query_components=1")
    two = queries("exploration.query_components=2")
    assert not np.array_equal(one.queries, two.queries)  # by default they follow it
    fixed = [
        queries(f"exploration.query_components={n}", "evaluation.test_query_components=2")
        for n in (1, "auto")
    ]
    for each in fixed:
        np.testing.assert_array_equal(each.queries, two.queries)
        assert each.components == 2


def test_check_sizes_leaves_auto_to_the_data():
    from tpdrake.cli.arguments import check_sizes

    auto = apply_overrides(load_scenario("wam"), ["exploration.query_components=auto"])
    check_sizes(auto, 2, 0)  # auto caps itself by the demonstrations
    with pytest.raises(ScenarioError, match="query_components is 2, more than the 1"):
        check_sizes(load_scenario("wam"), 1, 0)


def test_a_tiny_evaluate_with_auto_records_the_counts(tmp_path, capsys):
    out = tmp_path / "wam"
    code = cli.main(
        [
            "evaluate", "wam", "--runs", "1", "--trials", "2", "--tests", "2", "--jobs", "1",
            "--no-record", "--set", "exploration.query_components=auto", "-o", str(out),
        ]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    results = json.loads((out / "results.json").read_text())
    # The WAM's planned targets lie left and right of the pillar: two clusters.
    assert results["query_components"] == [{"exploration": 2, "test": 2}]
    assert all(np.isfinite(results["errors_m"]["task_model"]))
