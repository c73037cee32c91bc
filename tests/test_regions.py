"""Task-parameter regions (tpdrake.numerics.regions): boxes, growth, membership, sampling."""

import numpy as np
import pytest

from tpdrake.numerics.gmm import GaussianMixture
from tpdrake.numerics.regions import Region, RegionError, assign_components, demonstrated_region

# Two boxes in 2-D, apart: [0, 1] x [0, 2] and [3, 5] x [1, 2].
TWO_BOXES = np.array([[[0.0, 0.0], [1.0, 2.0]], [[3.0, 1.0], [5.0, 2.0]]])


def test_contains_is_exact_on_constructed_points():
    region = Region(TWO_BOXES)
    points = np.array(
        [
            [0.5, 1.0],  # inside box 0
            [0.0, 0.0],  # corner of box 0 (closed boxes)
            [1.0, 2.0],  # opposite corner
            [4.0, 1.5],  # inside box 1
            [5.0, 1.0],  # corner of box 1
            [2.0, 1.0],  # in the gap between the boxes
            [4.0, 0.5],  # below box 1, beside box 0's range
            [1.0 + 1e-12, 1.0],  # just outside box 0
            [-1e-12, 1.0],
        ]
    )
    expected = [True, True, True, True, True, False, False, False, False]
    np.testing.assert_array_equal(region.contains(points), expected)
    membership = region.box_membership(points)
    np.testing.assert_array_equal(membership[:, 0], [1, 1, 1, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(membership[:, 1], [0, 0, 0, 1, 1, 0, 0, 0, 0])


def test_grow_pushes_every_side_out_by_a_fraction_of_the_box_width():
    region = Region(TWO_BOXES)
    grown = region.grow(0.5)
    np.testing.assert_allclose(grown.widths, 2.0 * region.widths)
    np.testing.assert_allclose(
        grown.lower + grown.upper, region.lower + region.upper
    )  # same centres
    np.testing.assert_allclose(grown.boxes[0], [[-0.5, -1.0], [1.5, 3.0]])
    np.testing.assert_allclose(grown.boxes[1], [[2.0, 0.5], [6.0, 2.5]])
    # A point half a width beyond box 0's side is in the grown region only.
    point = np.array([[1.5, 1.0]])
    assert not region.contains(point)[0] and grown.contains(point)[0]
    assert not grown.contains(np.array([[1.5 + 1e-9, 1.0]]))[0]  # box 1 starts at x = 2
    np.testing.assert_array_equal(region.grow(0.0).boxes, region.boxes)
    np.testing.assert_allclose(grown.bounds, [[-0.5, -1.0], [6.0, 3.0]])
    with pytest.raises(RegionError, match="growth"):
        region.grow(-0.1)


def test_uniform_samples_cover_the_union_evenly_even_where_boxes_overlap():
    # [0, 2] x [0, 1] and [1, 3] x [0, 1] overlap on [1, 2]: the union is [0, 3] x [0, 1],
    # so a third of uniform samples fall in the overlap (picking a box, then a point in
    # it, without the correction would put half there).
    region = Region(np.array([[[0.0, 0.0], [2.0, 1.0]], [[1.0, 0.0], [3.0, 1.0]]]))
    samples = region.sample_uniform(30000, np.random.default_rng(0))
    assert samples.shape == (30000, 2) and region.contains(samples).all()
    for low in (0.0, 1.0, 2.0):
        share = np.mean((samples[:, 0] >= low) & (samples[:, 0] < low + 1.0))
        assert share == pytest.approx(1.0 / 3.0, abs=0.01)
    # Disjoint boxes: shares proportional to the volumes (2 and 2 here, then 2 and 6).
    counts = Region(TWO_BOXES).box_membership(
        Region(TWO_BOXES).sample_uniform(20000, np.random.default_rng(1))
    )
    assert counts[:, 0].mean() == pytest.approx(0.5, abs=0.015)
    wide = Region(np.array([[[0.0, 0.0], [1.0, 2.0]], [[3.0, 0.0], [6.0, 2.0]]]))
    share = wide.box_membership(wide.sample_uniform(20000, np.random.default_rng(2)))[:, 0]
    assert share.mean() == pytest.approx(0.25, abs=0.015)


class CountingReachable:
    """Reachable iff x < limit; records how many candidates it was asked about."""

    def __init__(self, limit):
        self.limit = limit
        self.asked = 0

    def __call__(self, X):
        self.asked += X.shape[0]
        return X[:, 0] < self.limit


def test_sample_keeps_only_reachable_points_and_counts_the_dropped_ones():
    region = Region(np.array([[[0.0, 0.0], [2.0, 1.0]]]))
    reachable = CountingReachable(0.5)  # a quarter of the box
    samples, dropped = region.sample(200, np.random.default_rng(3), reachable=reachable)
    assert samples.shape == (200, 2)
    assert np.all(samples[:, 0] < 0.5) and region.contains(samples).all()
    # Every candidate asked about is either returned or dropped: no surplus evaluations.
    assert reachable.asked == 200 + dropped
    assert dropped / reachable.asked == pytest.approx(0.75, abs=0.05)
    again, dropped_again = region.sample(200, np.random.default_rng(3), reachable=reachable)
    np.testing.assert_array_equal(again, samples)
    assert dropped_again == dropped
    plain, none_dropped = region.sample(5, np.random.default_rng(3))
    assert plain.shape == (5, 2) and none_dropped == 0


def test_sample_fails_clearly_when_too_little_is_reachable():
    region = Region(np.array([[[0.0, 0.0], [2.0, 1.0]]]))
    with pytest.raises(RegionError, match="reachable after 50 candidates"):
        region.sample(3, np.random.default_rng(0), reachable=CountingReachable(-1.0), max_tries=50)


def test_demonstrated_region_is_one_box_per_cluster_of_the_query_mixture():
    rng = np.random.default_rng(4)
    left = rng.uniform([0.5, 0.2, 0.3], [0.7, 0.4, 0.5], size=(5, 3))
    right = left * np.array([1.0, -1.0, 1.0])
    demos = np.vstack([left, right])
    mixture = GaussianMixture(
        np.array([0.5, 0.5]),
        np.array([[0.6, -0.3, 0.4], [0.6, 0.3, 0.4]]),
        np.tile(0.01 * np.eye(3), (2, 1, 1)),
    )
    np.testing.assert_array_equal(assign_components(demos, mixture), [1] * 5 + [0] * 5)
    region = demonstrated_region(demos, mixture)
    assert region.n_boxes == 2 and region.n_params == 3
    np.testing.assert_array_equal(region.boxes[1], [left.min(axis=0), left.max(axis=0)])
    np.testing.assert_array_equal(region.boxes[0], [right.min(axis=0), right.max(axis=0)])
    assert region.contains(demos).all()
    # Between the sides (y = 0) lies outside: the two sides are not one box.
    assert not region.contains(np.array([[0.6, 0.0, 0.4]]))[0]
    # A component that no demonstration belongs to gives no box.
    one_sided = demonstrated_region(left, mixture)
    assert one_sided.n_boxes == 1


def test_region_input_errors():
    with pytest.raises(RegionError, match="shape"):
        Region(np.zeros((2, 3)))
    with pytest.raises(RegionError, match="lower corner"):
        Region(np.array([[[1.0, 0.0], [0.0, 1.0]]]))
    with pytest.raises(RegionError, match="NaN"):
        Region(np.array([[[np.nan, 0.0], [1.0, 1.0]]]))
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        Region(TWO_BOXES).contains(np.zeros((3, 3)))
    region = Region(TWO_BOXES)
    assert region.boxes.flags.writeable is False
