"""The alpha = 16 moving average: hand-computed windows, invariants, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.smoothing import moving_average


def test_trailing_window_hand_computed():
    x = np.array([4.0, 0.0, 2.0, 6.0])
    assert moving_average(x, 2, "trailing").tolist() == [4.0, 2.0, 1.0, 4.0]


def test_centred_even_window_takes_half_before_half_minus_one_after():
    x = np.arange(6.0)
    # window 4 at i covers i-2 .. i+1, shrinking at the edges
    assert moving_average(x, 4, "centred").tolist() == [0.5, 1.0, 1.5, 2.5, 3.5, 4.0]


def test_constant_and_window_one_are_unchanged():
    x = np.full(30, 0.25)
    assert np.allclose(moving_average(x, 16), x)
    y = np.random.default_rng(0).normal(size=10)
    assert np.array_equal(moving_average(y, 1), y)


def test_centred_keeps_a_symmetric_peak_in_place_trailing_delays_it():
    t = np.arange(200.0)
    bump = np.exp(-0.5 * ((t - 80) / 10) ** 2)
    assert int(np.argmax(moving_average(bump, 15, "centred"))) == 80
    assert int(np.argmax(moving_average(bump, 15, "trailing"))) == 80 + 7


def test_nan_is_skipped_and_shape_kept_along_last_axis():
    x = np.array([[np.nan, 1.0, 3.0], [2.0, 2.0, 2.0]])
    out = moving_average(x, 2, "trailing")
    assert out.shape == x.shape
    assert np.isnan(out[0, 0])
    assert out[0, 1] == 1.0 and out[0, 2] == 2.0
    assert np.allclose(out[1], 2.0)


@pytest.mark.parametrize(("window", "mode"), [(0, "centred"), (4, "forward")])
def test_bad_arguments_raise(window, mode):
    with pytest.raises(ValueError, match="smoothing"):
        moving_average(np.zeros(5), window, mode)
