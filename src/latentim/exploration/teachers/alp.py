"""Absolute learning progress over the fixed regions (Portelas et al. 2019, "Teacher
algorithms for curriculum learning of Deep RL in continuously parameterized
environments", Section 4 and Algorithm 1, ALP-GMM).

ALP-GMM's reward is ALP = |r_new - r_old|, the absolute change of the competence on
nearby tasks. Over the thesis's fixed regions the change of competence is the thesis's
learning progress (Eq. 6.1, signed), so the region's ALP is |LP_n|: an error that rises
(forgetting) draws the teacher as much as one that falls. Two choosers on it:

* :class:`AlpGreedy`: epsilon-greedy, the share ``alp_random_share`` of uniformly random
  regions, else the region of largest |LP| (IME's rule on |LP|);
* :class:`AlpProportional`: ALP-GMM's choice of a Gaussian, "proportionally to its mean
  ALP" (``proportional_choice``), with the same random share (ALP-GMM's
  ``random_task_ratio`` = 0.2); all |LP| zero gives a uniform choice, as there.

An undefined LP (NaN) counts as +inf, as for IME: such regions are tried first.

>>> int(AlpGreedy(0.0).select(0, np.array([0.1, -0.3]), np.random.default_rng(0)))
1
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def absolute_lp(lp: np.ndarray) -> np.ndarray:
    """ALP of each region, |LP_n| (Eq. 6.1 made absolute as ALP-GMM's reward); NaN stays."""
    return np.abs(lp)


def proportional_probabilities(alp: np.ndarray) -> np.ndarray:
    """p_n = ALP_n / sum ALP; uniform when every ALP is 0; NaN regions share p = 1.

    >>> proportional_probabilities(np.array([1.0, 3.0])).tolist()
    [0.25, 0.75]
    """
    undefined = np.isnan(alp)
    if undefined.any():
        return undefined / undefined.sum()
    total = alp.sum()
    if total == 0.0:
        return np.full(len(alp), 1.0 / len(alp))
    return alp / total


def _check_share(share: float) -> None:
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"alp_random_share = {share} is outside [0, 1]")


def _greedy(values: np.ndarray, rng: np.random.Generator, tie_break: str) -> int:
    # selection.greedy's rule (NaN = +inf, ties at random or lowest); not imported, as
    # selection imports this module to register it
    v = np.where(np.isnan(values), np.inf, values)
    best = np.flatnonzero(v == v.max())
    if len(best) == 1 or tie_break == "lowest":
        return int(best[0])
    return int(best[rng.integers(len(best))])


@dataclass(frozen=True)
class AlpGreedy:
    """epsilon-greedy on |LP|: a uniformly random region with probability ``random_share``."""

    random_share: float
    tie_break: str = "random"

    def __post_init__(self) -> None:
        _check_share(self.random_share)

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        # the uniform draw happens every step, as IME's, so the stream does not depend on it
        if rng.random() < self.random_share:
            return int(rng.integers(len(lp)))
        return _greedy(absolute_lp(lp), rng, self.tie_break)


@dataclass(frozen=True)
class AlpProportional:
    """ALP-GMM's proportional choice on |LP|, a random region with ``random_share``."""

    random_share: float

    def __post_init__(self) -> None:
        _check_share(self.random_share)

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        if rng.random() < self.random_share:
            return int(rng.integers(len(lp)))
        return int(rng.choice(len(lp), p=proportional_probabilities(absolute_lp(lp))))
