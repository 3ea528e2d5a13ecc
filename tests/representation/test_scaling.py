"""Per-feature [0, 1] scaling: invertible, fitted once, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.errors import DataError
from latentim.representation.scaling import MinMaxScaling, SAEScaling


def test_scaling_maps_the_fitted_range_to_unit_interval_and_back() -> None:
    x = np.random.default_rng(0).normal(size=(100, 5)) * [1, 10, 0.01, 3, 100]
    s = MinMaxScaling.fit(x)
    y = s.transform(x)
    np.testing.assert_allclose(y.min(axis=0), 0.0, atol=1e-7)
    np.testing.assert_allclose(y.max(axis=0), 1.0, atol=1e-6)
    # float32 storage: errors of order 1e-7 of each feature's range
    np.testing.assert_allclose((s.inverse(y) - x) / np.ptp(x, axis=0), 0.0, atol=1e-6)


def test_hand_computed_values_constant_feature_and_clipping() -> None:
    s = MinMaxScaling.fit(np.array([[0.0, 5.0], [4.0, 5.0]]))
    np.testing.assert_allclose(s.transform(np.array([[1.0, 5.0]])), [[0.25, 0.0]])
    np.testing.assert_allclose(s.transform(np.array([[8.0, 5.0]])), [[1.0, 0.0]])  # clipped
    unclipped = MinMaxScaling(s.minimum, s.maximum, clip=False)
    np.testing.assert_allclose(unclipped.transform(np.array([[8.0, 5.0]])), [[2.0, 0.0]])


def test_sae_scaling_round_trips_through_arrays() -> None:
    rng = np.random.default_rng(1)
    s = SAEScaling.fit(rng.normal(size=(20, 8)), rng.normal(size=(20, 5)), rng.normal(size=(20, 5)))
    back = SAEScaling.from_arrays(s.to_arrays())
    x = rng.normal(size=(3, 5))
    np.testing.assert_array_equal(back.effect.transform(x), s.effect.transform(x))


@pytest.mark.parametrize(
    ("x", "match"),
    [(np.zeros((0, 3)), "non-empty"), (np.array([[1.0, np.inf]]), "NaN or inf")],
)
def test_bad_input(x: np.ndarray, match: str) -> None:
    with pytest.raises(DataError, match=match):
        MinMaxScaling.fit(x, name="effect")
