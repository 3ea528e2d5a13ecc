"""The KNN expert: hand-computed neighbours, scaling, and partial_fit == fit."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.iac.experts import KNNExpert


def test_knn_mean_of_k_nearest_by_hand() -> None:
    x = np.array([[0.0], [1.0], [2.0], [10.0]])
    y = np.array([[0.0], [10.0], [20.0], [100.0]])
    knn = KNNExpert(k=2).fit(x, y)
    np.testing.assert_allclose(knn.predict(np.array([[1.4], [9.0]])), [[15.0], [60.0]])
    # fewer exemplars than k: the mean of all of them
    np.testing.assert_allclose(KNNExpert(k=10).fit(x, y).predict(np.array([[0.0]])), [[32.5]])
    with pytest.raises(ValueError, match="no exemplars"):
        KNNExpert().predict(x)


def test_scaling_changes_the_neighbours() -> None:
    x = np.array([[0.0, 0.0], [0.0, 5.0], [1.0, 0.0]])
    y = np.array([[1.0], [2.0], [3.0]])
    q = np.array([[0.6, 3.0]])
    # raw: d2 = 9.36, 4.36, 9.16 -> the second; y scaled by 0.1: 0.45, 0.40, 0.25 -> the third
    assert KNNExpert(k=1).fit(x, y).predict(q)[0, 0] == 2.0
    assert KNNExpert(k=1, scale=np.array([1.0, 0.1])).fit(x, y).predict(q)[0, 0] == 3.0


def test_partial_fit_equals_fit_on_everything() -> None:
    rng = np.random.default_rng(0)
    x, y, q = rng.random((300, 5)), rng.random((300, 2)), rng.random((50, 5))
    scale = np.array([0.5, 0.5, 1.0, 0.125, 0.125])
    whole = KNNExpert(k=5, scale=scale).fit(x, y)
    grown = KNNExpert(k=5, scale=scale).fit(x[:10], y[:10])
    for i in range(10, 300):
        grown.partial_fit(x[i], y[i])
    assert grown.n_samples == 300
    np.testing.assert_array_equal(grown.predict(q), whole.predict(q))
