"""Learning progress (Eq. 6.1-6.2 of the thesis), a pure function of a region's error list.

>>> round(learning_progress(np.array([4.0, 3.0, 2.0, 1.0, 0.0]), theta=1), 6)
1.0
"""

from __future__ import annotations

from typing import Literal

import numpy as np

ShortHistory = Literal["truncate", "unexplored_first"]


def mean_error(errors: np.ndarray, end: int, theta: int) -> float:
    """gamma_n at the record ``end`` (0-based), Eq. 6.2: the mean of e(end-theta..end).

    The window is truncated at the first record when fewer than theta+1 errors precede it.
    """
    start = max(0, end - theta)
    return float(np.mean(errors[start : end + 1]))


def learning_progress(
    errors: np.ndarray, theta: int, short_history: ShortHistory = "truncate"
) -> float:
    """LP_n(t+1) = gamma_n(t+1-theta) - gamma_n(t+1), Eq. 6.1, over a region's errors so far.

    ``errors[-1]`` is e_n(t+1). With the full history (at least 2*theta+1 errors) this is
    exactly Eq. 6.1-6.2. With fewer:

    * ``"truncate"``: both windows are cut at the first record, and the lag theta is
      shortened to the history's length (``min(theta, n-1)``), so after the 8 errors of
      bootstrapping LP = e(0) - mean(e(0..7)). One error gives 0.
    * ``"unexplored_first"``: NaN (undefined); the strategies treat NaN as +inf.

    No error at all is NaN in both modes.
    """
    if theta < 1:
        raise ValueError(f"theta = {theta}: the LP window must be >= 1")
    n = len(errors)
    if n == 0:
        return float("nan")
    if n < 2 * theta + 1 and short_history == "unexplored_first":
        return float("nan")
    lag = min(theta, n - 1)
    now = n - 1
    return mean_error(errors, now - lag, theta) - mean_error(errors, now, theta)
