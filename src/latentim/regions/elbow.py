"""The elbow of a score curve (Section 6.4): the maximum distance to the chord (Kneedle).

Both axes are scaled to [0, 1]; the elbow is the point farthest from the straight
line through the first and last points (Satopaa et al. 2011, "Kneedle", for a
concave increasing curve such as the GMM log-likelihood against component count).

>>> find_elbow([1, 2, 3, 4, 5, 6], [0.0, 5.0, 8.0, 8.5, 8.8, 9.0])
3
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from latentim.errors import DataError


def chord_distances(ks: Sequence[float], scores: Sequence[float]) -> np.ndarray:
    """Distance of each normalised point (k, score) to the chord from the first to the last."""
    k = np.asarray(ks, dtype=np.float64)
    s = np.asarray(scores, dtype=np.float64)
    if k.ndim != 1 or k.shape != s.shape or len(k) < 3:
        raise DataError(f"elbow: need at least 3 (k, score) pairs, got {len(k)} and {len(s)}")
    if not np.all(np.isfinite(s)):
        raise DataError("elbow: the score curve contains NaN or inf")
    kn = (k - k[0]) / (k[-1] - k[0])
    span = s[-1] - s[0]
    sn = (s - s[0]) / span if span != 0 else s - s[0]
    # Chord from (0, 0) to (1, 1): distance = |sn - kn| / sqrt(2); sign: above the chord.
    return (sn - kn) / np.sqrt(2.0)


def find_elbow(ks: Sequence[int], scores: Sequence[float]) -> int:
    """The k of the point farthest above the chord (for a concave curve, its knee)."""
    d = chord_distances(ks, scores)
    return int(np.asarray(ks)[int(np.argmax(d))])
