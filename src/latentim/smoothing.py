"""The "alpha = 16 time windows" smoothing of Figures 8.3-8.5: a moving average.

The thesis does not say where the window sits. The default is *centred*, so that a
smoothed curve peaks at the same step as the signal it smooths (a trailing window
delays every feature by (alpha - 1) / 2 steps, which would shift the points A-D and the
peak times of the developmental order). ``mode="trailing"`` gives the causal variant.
NaNs (LP still undefined) are skipped; the window shrinks at the edges instead of
padding, so the first and last steps are averages of fewer values.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from latentim.config.report import SmoothingMode

THESIS_WINDOW = 16


def moving_average(
    values: np.ndarray, window: int = THESIS_WINDOW, mode: SmoothingMode = "centred"
) -> np.ndarray:
    """Moving average along the last axis, NaN-aware, same shape as ``values``.

    Centred with an even window covers ``window // 2`` steps before and
    ``window // 2 - 1`` after (pandas' convention).

    >>> moving_average(np.array([0.0, 0.0, 3.0, 0.0]), window=3).tolist()
    [0.0, 1.0, 1.0, 1.5]
    >>> moving_average(np.array([0.0, 3.0, 0.0]), window=2, mode="trailing").tolist()
    [0.0, 1.5, 1.5]
    """
    if window < 1:
        raise ValueError(f"smoothing window = {window}: must be >= 1")
    if mode not in ("centred", "trailing"):
        raise ValueError(f"smoothing mode = {mode!r}: expected 'centred' or 'trailing'")
    arr = np.asarray(values, dtype=float)
    if arr.shape[-1] == 0 or window == 1:
        return arr.copy()
    flat = arr.reshape(-1, arr.shape[-1])
    frame = pd.DataFrame(flat.T)
    smoothed = frame.rolling(window, min_periods=1, center=(mode == "centred")).mean()
    return smoothed.to_numpy().T.reshape(arr.shape)
