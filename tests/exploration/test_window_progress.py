"""Eq. 6.1-6.2 against hand computations, including short histories."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.exploration.window_progress import learning_progress, mean_error


def test_full_history_matches_hand_computation() -> None:
    # theta = 2: gamma(t+1) = mean(e[-3:]), gamma(t+1-theta) = mean(e[-5:-2]).
    e = np.array([9.0, 7.0, 6.0, 4.0, 3.0, 1.0])
    gamma_now = (4.0 + 3.0 + 1.0) / 3
    gamma_old = (7.0 + 6.0 + 4.0) / 3
    assert learning_progress(e, theta=2) == pytest.approx(gamma_old - gamma_now)
    assert mean_error(e, end=5, theta=2) == pytest.approx(gamma_now)


def test_only_last_2_theta_plus_1_errors_matter() -> None:
    tail = np.array([5.0, 4.0, 4.5, 2.0, 1.0])
    assert learning_progress(np.r_[100.0, -50.0, tail], 2) == pytest.approx(
        learning_progress(tail, 2)
    )


def test_increasing_errors_give_negative_lp() -> None:
    assert learning_progress(np.arange(10.0), theta=3) < 0


def test_short_history_truncates_windows() -> None:
    # 3 errors, theta = 16: lag = 2, gamma_now = mean(all), gamma_old = e[0].
    e = np.array([0.9, 0.5, 0.4])
    assert learning_progress(e, 16) == pytest.approx(0.9 - 0.6)
    # Between theta+1 and 2*theta+1 errors: old window ends at n-1-theta.
    e = np.array([8.0, 6.0, 5.0, 3.0])  # theta = 2: old = mean(e[0:2]), now = mean(e[1:4])
    assert learning_progress(e, 2) == pytest.approx(7.0 - 14.0 / 3)
    assert learning_progress(np.array([0.3]), 16) == 0.0


def test_unexplored_first_is_nan_until_full_history() -> None:
    e = np.linspace(1, 0, 32)
    assert np.isnan(learning_progress(e, 16, "unexplored_first"))
    assert np.isfinite(learning_progress(np.r_[e, 0.0], 16, "unexplored_first"))


def test_no_errors_is_nan_and_bad_theta_raises() -> None:
    assert np.isnan(learning_progress(np.array([]), 16))
    with pytest.raises(ValueError, match="theta = 0"):
        learning_progress(np.array([1.0, 2.0]), 0)
