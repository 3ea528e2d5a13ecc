"""V-IAC and PE-IAC split rules on small data whose best cut is known; online KNN errors."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.iac.experts import KNNExpert, knn_online_errors
from latentim.iac.splitting import (
    PotentialErrorSplit,
    VarianceSplit,
    candidate_cuts,
    potential_errors,
    weighted_variance_scores,
)


def brute_online_errors(x, y, rank, side, k):
    """One KNN per exemplar, trained on the earlier exemplars of its side: the definition."""
    out = np.full(len(x), np.nan)
    for i in range(len(x)):
        m = (side == side[i]) & (rank < rank[i])
        if m.any():
            p = KNNExpert(k=k).fit(x[m], y[m]).predict(x[i : i + 1])[0]
            out[i] = ((y[i] - p) ** 2).sum()
    return out


@pytest.mark.parametrize("max_columns", [2, 8, 1000])
def test_online_errors_match_one_knn_per_exemplar(max_columns: int) -> None:
    rng = np.random.default_rng(1)
    n = 150
    x, y, rank = rng.random((n, 3)), rng.random((n, 2)), rng.permutation(n)
    sides = x[None, :, 1] < np.array([0.05, 0.5, 0.95])[:, None]
    fast = knn_online_errors(x, y, rank, sides, k=3, max_columns=max_columns)
    for c in range(3):
        np.testing.assert_allclose(fast[c], brute_online_errors(x, y, rank, sides[c], 3))
    # exactly one exemplar per child has nothing to predict from
    assert (np.isnan(fast).sum(axis=1) == 2).all()


def test_candidate_cuts_quantiles_and_ties() -> None:
    v = np.arange(12, dtype=float)
    np.testing.assert_allclose(candidate_cuts(v, 3), [2.5, 5.5, 8.5])
    np.testing.assert_allclose(candidate_cuts(v, 3, "uniform"), [2.75, 5.5, 8.25])
    # many points on a wall: no cut may leave a side empty
    walls = np.array([0.0] * 10 + [3.0, 8.0])
    cuts = candidate_cuts(walls, 5)
    assert all(((walls < c).any() and (walls >= c).any()) for c in cuts)
    assert candidate_cuts(np.ones(5), 3).size == 0


def test_weighted_variance_by_hand() -> None:
    y = np.array([[0.0, 1.0], [2.0, 1.0], [4.0, 5.0], [6.0, 9.0]])
    left = np.array([[True, True, False, False], [True, False, False, False]])
    # cut 1: |L| Var = 2 * (1 + 0), |R| Var = 2 * (1 + 4) -> 12
    # cut 2: L = one point -> 0; R = 3 * (var(2,4,6) + var(1,5,9)) = 3 * (8/3 + 32/3) = 40
    np.testing.assert_allclose(weighted_variance_scores(y, left), [12.0, 40.0])


def test_variance_split_finds_the_step() -> None:
    rng = np.random.default_rng(0)
    x = rng.random((400, 3))
    y = np.where(x[:, [2]] < 0.5, 0.0, 5.0) + 0.01 * rng.standard_normal((400, 2))
    split = VarianceSplit(n_cut_values=9).find_split(x, y, np.arange(400))
    assert split is not None and split.dim == 2
    assert split.value == pytest.approx(0.5, abs=0.06)
    assert split.left_errors is None


def test_potential_errors_literal_formula() -> None:
    e = np.array([[np.nan, 1.0, 2.0, np.nan, 4.0, 8.0]])
    left = np.array([[True, True, True, False, False, False]])
    # min(sum_L / n, sum_R / n) with n = 6 (the region being split); NaN adds nothing
    assert potential_errors(e, left, "min_child")[0] == pytest.approx(min(3 / 6, 12 / 6))
    assert potential_errors(e, left, "sum_children")[0] == pytest.approx(15 / 6)


def _step_data(n: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    return rng, x


def test_pe_split_min_child_finds_the_predictable_part() -> None:
    # y is constant where x1 is below its first quartile and noise elsewhere: the
    # literal rule (smallest child error sum) must cut dimension 1 at that quartile.
    rng, x = _step_data()
    q = candidate_cuts(x[:, 1], 3)[0]
    y = np.where(x[:, [1]] < q, 0.0, rng.random((200, 2)) * 4)
    rule = PotentialErrorSplit(k=3, n_cut_values=3, aggregate="min_child")
    split = rule.find_split(x, y, rng.permutation(200))
    assert split is not None and (split.dim, split.value) == (1, pytest.approx(q))
    assert split.score == pytest.approx(0.0)


def test_pe_split_sum_children_finds_the_step() -> None:
    rng, x = _step_data(seed=1)
    mid = candidate_cuts(x[:, 0], 3)[1]
    y = np.where(x[:, [0]] < mid, 0.0, 5.0) * np.ones((200, 2))
    rule = PotentialErrorSplit(k=3, n_cut_values=3, aggregate="sum_children")
    split = rule.find_split(x, y, rng.permutation(200))
    assert split is not None and (split.dim, split.value) == (0, pytest.approx(mid))
    assert split.score == pytest.approx(0.0)


def test_pe_children_errors_are_their_online_errors_in_collection_order() -> None:
    rng = np.random.default_rng(5)
    n = 120
    x, y = rng.random((n, 2)), rng.random((n, 2))
    order = rng.permutation(n) + 1000  # memory indices: collection time
    split = PotentialErrorSplit(k=2, n_cut_values=4).find_split(x, y, order)
    assert split is not None and split.left_errors is not None and split.right_errors is not None
    side = x[:, split.dim] < split.value
    expected = brute_online_errors(x, y, order, side, 2)
    by_time = np.argsort(order)
    np.testing.assert_allclose(split.left_errors, expected[by_time][side[by_time]])
    np.testing.assert_allclose(split.right_errors, expected[by_time][~side[by_time]])


def test_pe_sorted_order_trains_along_the_cut_dimension() -> None:
    rng = np.random.default_rng(6)
    n = 80
    x, y = rng.random((n, 2)), rng.random((n, 2))
    rule = PotentialErrorSplit(k=2, n_cut_values=3, online_order="sorted")
    split = rule.find_split(x, y, np.arange(n))
    assert split is not None and split.left_errors is not None
    side = x[:, split.dim] < split.value
    expected = brute_online_errors(x, y, np.argsort(np.argsort(x[:, split.dim])), side, 2)
    np.testing.assert_allclose(split.left_errors, expected[side])
