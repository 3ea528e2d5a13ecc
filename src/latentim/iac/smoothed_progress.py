"""Learning progress of a region from its error list (Section 5.2.4, Eq. 5.1-5.4).

The index ``t`` of the thesis runs over the region's own error list (5.2.4: the list
"does not follow a regular time pattern"), so ``e(t+1)`` is the last error in the list.

>>> errors = [4.0] * 20 + [1.0] * 26
>>> round(learning_progress(errors, theta=30, tau=5), 3)
0.5
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray


def prediction_error(outcome: NDArray[np.float64], prediction: NDArray[np.float64]) -> NDArray:
    """Eq. 5.1: ``e = ||S(t+1) - S'(t+1)||^2``, one value per row."""
    diff = np.asarray(outcome, dtype=np.float64) - np.asarray(prediction, dtype=np.float64)
    return np.einsum("...d,...d->...", diff, diff)


def smoothed_error(
    errors: Sequence[float] | NDArray[np.float64],
    theta: int,
    lag: int = 0,
    divisor: Literal["theta", "window"] = "theta",
) -> float:
    """Eq. 5.2 (``lag = 0``) and Eq. 5.3 (``lag = tau``): ``sum_{i=0..theta} e(t+1-lag-i) / theta``.

    The sum has theta+1 terms; ``divisor='theta'`` divides by theta as the thesis writes,
    ``'window'`` by theta+1. The list must hold at least ``theta + 1 + lag`` errors.
    """
    e = np.asarray(errors, dtype=np.float64)
    end = e.size - lag
    start = end - (theta + 1)
    if start < 0:
        raise ValueError(f"need {theta + 1 + lag} errors, have {e.size}")
    return float(e[start:end].sum() / (theta if divisor == "theta" else theta + 1))


def learning_progress(
    errors: Sequence[float] | NDArray[np.float64],
    theta: int,
    tau: int,
    divisor: Literal["theta", "window"] = "theta",
) -> float:
    """Eq. 5.4: ``L(t+1) = <e(t+1-tau)> - <e(t+1)>`` (positive when the error falls).

    A region with fewer than ``theta + tau + 1`` errors has no measurable progress
    yet: its LP is 0 (see docs/iac.md).
    """
    if len(errors) < theta + tau + 1:
        return 0.0
    older = smoothed_error(errors, theta, lag=tau, divisor=divisor)
    recent = smoothed_error(errors, theta, lag=0, divisor=divisor)
    return older - recent
