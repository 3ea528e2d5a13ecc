"""Eq. 5.1-5.4 against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.iac.smoothed_progress import learning_progress, prediction_error, smoothed_error


def test_prediction_error_is_squared_euclidean() -> None:
    out = prediction_error(np.array([[1.0, 2.0], [0.0, 0.0]]), np.array([[4.0, 6.0], [1.0, 1.0]]))
    np.testing.assert_allclose(out, [25.0, 2.0])


def test_lp_by_hand_small_window() -> None:
    # theta = 2, tau = 1: <e(t+1)> = (e[-1] + e[-2] + e[-3]) / 2, <e(t+1-tau)> one step older.
    errors = [9.0, 7.0, 5.0, 4.0]
    recent = (4.0 + 5.0 + 7.0) / 2
    older = (5.0 + 7.0 + 9.0) / 2
    assert smoothed_error(errors, theta=2) == pytest.approx(recent)
    assert smoothed_error(errors, theta=2, lag=1) == pytest.approx(older)
    assert learning_progress(errors, theta=2, tau=1) == pytest.approx(older - recent)
    # 'window' divides the theta + 1 terms by theta + 1 instead
    assert learning_progress(errors, theta=2, tau=1, divisor="window") == pytest.approx(
        (older - recent) * 2 / 3
    )


def test_lp_thesis_parameters_by_hand() -> None:
    rng = np.random.default_rng(0)
    e = rng.random(80)
    theta, tau = 30, 5
    recent = e[-31:].sum() / 30
    older = e[-36:-5].sum() / 30
    assert learning_progress(e, theta, tau) == pytest.approx(older - recent)
    # only the last theta + tau + 1 errors matter
    assert learning_progress(e[-36:], theta, tau) == pytest.approx(older - recent)


def test_lp_sign_falling_error_is_progress() -> None:
    falling = np.linspace(10, 1, 50)
    assert learning_progress(falling, 30, 5) > 0
    assert learning_progress(falling[::-1], 30, 5) < 0
    assert learning_progress(np.full(50, 3.0), 30, 5) == 0.0


def test_short_error_list_has_zero_lp() -> None:
    assert learning_progress([], 30, 5) == 0.0
    assert learning_progress([5.0] * 35, 30, 5) == 0.0
    assert learning_progress([5.0] * 35 + [0.0], 30, 5) != 0.0
    with pytest.raises(ValueError, match="need 36 errors"):
        smoothed_error([1.0] * 35, theta=30, lag=5)
