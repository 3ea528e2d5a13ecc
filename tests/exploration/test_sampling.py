"""Sampling inside a region: without replacement while points are left, then new passes."""

from __future__ import annotations

import numpy as np

from latentim.exploration.sampling import RegionSampler, epoch_orders


def test_without_replacement_then_a_fresh_pass() -> None:
    points = np.arange(100, 150)
    s = RegionSampler(points, seed=4, region=2)
    first = np.concatenate([s.draw(16) for _ in range(3)] + [s.draw(2)])
    assert sorted(first.tolist()) == points.tolist()  # every point exactly once
    assert not s.exhausted and s.n_train == 50
    second = s.draw(16)
    assert s.exhausted and s.n_train == 50  # recycle: the training set stays distinct
    assert len(set(second.tolist())) == 16
    np.testing.assert_array_equal(s.training_set(), first)


def test_duplicate_mode_appends_repeats() -> None:
    s = RegionSampler(np.arange(10), seed=0, region=0, mode="duplicate")
    s.draw(8)
    s.draw(8)
    assert s.n_train == 16 and len(set(s.training_set().tolist())) == 10


def test_same_key_same_samples_other_region_other_samples() -> None:
    a = RegionSampler(np.arange(1000), seed=1, region=0).draw(16)
    b = RegionSampler(np.arange(1000), seed=1, region=0).draw(16)
    c = RegionSampler(np.arange(1000), seed=1, region=1).draw(16)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_epoch_orders_are_distinct_permutations() -> None:
    orders = epoch_orders(seed=0, global_step=3, region=1, n=40, epochs=5)
    assert orders.shape == (5, 40)
    assert all(sorted(o.tolist()) == list(range(40)) for o in orders)
    assert len({tuple(o) for o in orders}) == 5
