"""Teachers that form their regions online (latentim.online): R-IAC's interest and
split by hand, Chapter 5's rules through the same interface, and whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.synthetic import synthetic_data
from latentim.iac.splitting import PotentialErrorSplit, VarianceSplit
from latentim.online.alp_gmm import (
    AlpGmmSpec,
    assign_cells,
    fit_gmm,
    point_alp,
    run_alp_gmm,
)
from latentim.online.regions import (
    IACSplit,
    OnlineSpec,
    ProgressSplit,
    RegionPoints,
    riac_interest,
    run_online,
)


def test_interest_by_hand() -> None:
    e = np.array([9.0, 5.0, 4.0, 3.0, 1.0, 1.0])
    # window 4: older half (4, 3) mean 3.5, newer half (1, 1) mean 1
    assert riac_interest(e, 4) == pytest.approx(2.5)
    # window 5 > 4 points of a region of 6: older (5, 4, 3), newer (1, 1)
    assert riac_interest(e, 5) == pytest.approx(4.0 - 1.0)
    assert riac_interest(e[:2], 4) == 0.0
    assert riac_interest(-e, 4) == pytest.approx(2.5)  # absolute: rising errors count too


def two_halves(n: int = 400, seed: int = 0) -> RegionPoints:
    """(S, A) uniform in [0, 1]^13; left of x[:, 4] = 0.6 the errors fall with arrival
    time (learnable), right of it they are noise around a constant."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, 13))
    t = np.arange(n) / n
    learnable = x[:, 4] < 0.6
    errors = np.where(learnable, 1.0 - 0.9 * t, 0.5 + rng.normal(0, 0.02, n))
    return RegionPoints(x, rng.uniform(size=(n, 5)), errors)


def test_riac_splits_where_the_progress_differs() -> None:
    cut = ProgressSplit(window=400, min_points=20).find_split(two_halves())
    assert cut is not None and cut.dim == 4
    assert cut.value == pytest.approx(0.6, abs=0.1)


def test_riac_needs_min_points_on_each_side() -> None:
    assert ProgressSplit(window=400, min_points=300).find_split(two_halves()) is None


def test_chapter5_rules_cut_where_the_effect_jumps() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(size=(200, 13))
    y = np.where(x[:, [2]] < 0.3, 0.0, 1.0) + rng.normal(0, 0.01, (200, 5))
    points = RegionPoints(x, y, np.zeros(200))
    v_iac = IACSplit(VarianceSplit()).find_split(points)
    assert v_iac is not None and v_iac.dim == 2 and v_iac.value == pytest.approx(0.3, abs=0.08)
    # PE-IAC scores the children's online KNN errors: any cut of dimension 2 below the
    # jump leaves a pure child, so it picks the dimension, not necessarily the jump
    pe_iac = IACSplit(PotentialErrorSplit(k=5)).find_split(points)
    assert pe_iac is not None and pe_iac.dim == 2 and pe_iac.value <= 0.3 + 0.08


@pytest.fixture(scope="module")
def data():
    return synthetic_data(n=600, n_regions=2, seed=3)


CFG = ExplorationConfig(hidden_units=16, K=32, steps=30, probe_every=10)


@pytest.mark.parametrize(
    "rule",
    [
        ProgressSplit(window=60, min_points=5),
        IACSplit(VarianceSplit()),
        IACSplit(PotentialErrorSplit()),
    ],
    ids=["riac", "v-iac", "pe-iac"],
)
def test_an_online_run_grows_regions_that_partition_the_pool(data, rule) -> None:
    spec = OnlineSpec(seed=5, steps=30, K=32, kappa=16, max_points=60, rule=rule)
    rec = run_online(data, spec, CFG)
    assert len(rec.splits) >= 1 and rec.n_regions[-1] == len(rec.leaves) == 1 + len(rec.splits)
    pools = np.concatenate([leaf.pool for leaf in rec.leaves])
    np.testing.assert_array_equal(np.sort(pools), np.arange(len(data.x)))  # each point once
    for leaf in rec.leaves:  # every point a leaf took lies in it, with its error
        assert set(leaf.taken) <= set(leaf.pool.tolist()) and len(leaf.taken) == len(leaf.errors)
    assert set(rec.chosen) <= {r for s in rec.splits for r in s[4:]} | {0}
    assert rec.probe_steps.tolist() == [0, 10, 20, 30] and np.isfinite(rec.wmse).all()


def test_an_online_run_is_the_same_twice_and_depends_on_its_seed(data) -> None:
    spec = OnlineSpec(seed=5, steps=20, K=32, kappa=16, max_points=60,
                      rule=ProgressSplit(window=60, min_points=5))  # fmt: skip
    a, b = run_online(data, spec, CFG), run_online(data, spec, CFG)
    np.testing.assert_array_equal(a.chosen, b.chosen)
    np.testing.assert_array_equal(a.wmse, b.wmse)
    assert a.splits == b.splits
    other = run_online(data, OnlineSpec(**{**spec.__dict__, "seed": 6}), CFG)
    assert not np.array_equal(a.wmse, other.wmse)


# ------------------------------------------------------------------ ALP-GMM


def test_point_alp_is_the_change_against_the_nearest_earlier_point() -> None:
    x_old = np.array([[0.0, 0.0], [1.0, 1.0]])
    e_old = np.array([0.4, 0.9])
    x_new = np.array([[0.1, 0.0], [0.9, 1.2], [0.6, 0.6]])
    e_new = np.array([0.1, 1.0, 0.5])
    np.testing.assert_allclose(point_alp(x_new, e_new, x_old, e_old), [0.3, 0.1, 0.4])
    np.testing.assert_allclose(point_alp(x_new, e_new, x_old[:0], e_old[:0]), 0.0)


def test_cells_follow_the_components_in_state_action_space() -> None:
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.normal(0, 0.05, (50, 2)), rng.normal(0.1, 0.01, 50)])
    b = np.column_stack([rng.normal(1, 0.05, (50, 2)), rng.normal(0.8, 0.01, 50)])
    gmm = fit_gmm(np.vstack([a, b]), max_components=4, seed=0)
    cells = assign_cells(gmm, np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert cells[0] != cells[1]
    # the component around (1, 1) carries the higher mean ALP: the proportional choice's
    assert gmm.means_[cells[1], -1] > gmm.means_[cells[0], -1]


def test_an_alp_gmm_run_refits_on_schedule_and_its_cells_partition_the_pool(data) -> None:
    spec = AlpGmmSpec(seed=2, steps=24, K=32, kappa=16, fit_points=96, max_components=4)
    rec = run_alp_gmm(data, spec, CFG.model_copy(update={"steps": 24}))
    # 32 bootstrap points, then 16 a step: 96 new points by steps 4, 10, 16; later a
    # small cell may run out of new points (recycled ones are no new points), so >= 6 apart
    steps = [s for s, _ in rec.refits]
    assert steps[:3] == [4, 10, 16] and bool((np.diff(steps) >= 6).all())
    assert all(1 <= k <= 4 for _, k in rec.refits)  # the components that got pool points
    assert rec.n_regions[-1] == len(rec.cells) == rec.refits[-1][1]
    pools = np.concatenate([cell.pool for cell in rec.cells])
    np.testing.assert_array_equal(np.sort(pools), np.arange(len(data.x)))
    taken = [p for cell in rec.cells for p in cell.taken]
    assert len(taken) == len(set(taken)) <= 32 + 16 * 24  # each point once, in one cell
    assert np.isfinite(rec.wmse).all()
    again = run_alp_gmm(data, spec, CFG.model_copy(update={"steps": 24}))
    np.testing.assert_array_equal(rec.chosen, again.chosen)
    np.testing.assert_array_equal(rec.wmse, again.wmse)
