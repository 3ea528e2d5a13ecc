"""A thesis claim set beside our measurement, and the verdict on it.

Every report judges claims the same way: **reproduced** or **differs** by what the claim
says, **untestable** when a p-value it rests on is undefined (NaN: too few runs or steps,
no labels), **missing** when what would test it was not run, and **indicative** when it
rests on a test that, with fewer runs than the thesis used, cannot reach the thesis's
alpha whatever the data (:func:`indicative_if_out_of_reach`).

>>> verdict_for(True, 0.003), verdict_for(False), verdict_for(True, float("nan"))
('reproduced', 'differs', 'untestable')
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

REPRODUCED, DIFFERS, MISSING = "reproduced", "differs", "missing"
UNTESTABLE = "untestable"  # too few runs / steps for the test (p undefined), or no labels
INDICATIVE = "indicative"  # fewer runs than the thesis: its alpha is out of the test's reach
VERDICTS: tuple[str, ...] = (REPRODUCED, DIFFERS, INDICATIVE, MISSING, UNTESTABLE)


@dataclass
class Claim:
    """One thesis claim set beside our measurement (plain text; HTML writers escape it)."""

    where: str
    claim: str
    thesis: str
    ours: str
    verdict: str


def verdict_for(ok: bool, *p_values: float) -> str:
    """reproduced / differs; untestable when a p the claim rests on is undefined (NaN)."""
    if any(not np.isfinite(p) for p in p_values):
        return UNTESTABLE
    return REPRODUCED if ok else DIFFERS


def indicative_if_out_of_reach(
    verdict: str, runs: int, thesis_runs: int | None, smallest_p: float, alpha: float
) -> str:
    """``verdict``, or **indicative** in place of *differs* when the claim's test had fewer
    runs than the thesis's and no data of that size could have reached the thesis's
    ``alpha``.

    "Out of reach" is computed, not guessed: ``smallest_p`` is the smallest p the test can
    give at our group sizes, that of complete separation (Mann-Whitney's exact
    1 / C(n1 + n2, n1), Kruskal-Wallis's H of ranks that do not overlap,
    :mod:`latentim.statistics`). If it is not below ``alpha``, a p >= alpha says nothing
    about the claim: the thesis's own data, at our N, would have "differed" too. The
    measurement (means, direction) is shown, the verdict counted apart from *differs*. Both
    conditions are needed: at the thesis's N the same p is a real difference. Parametric
    tests (ANOVA, Tukey HSD, Games-Howell) have no such floor (any alpha is reached by a
    small enough spread within groups), so their claims keep *reproduced* / *differs*;
    and the thesis's N unknown (``None``) leaves the verdict as it is.

    >>> indicative_if_out_of_reach(DIFFERS, 2, 30, 1 / 6, 0.01)
    'indicative'
    >>> indicative_if_out_of_reach(DIFFERS, 30, 30, 1 / 6, 0.01)  # the thesis's N: it differs
    'differs'
    >>> indicative_if_out_of_reach(DIFFERS, 3, 40, 0.009, 0.01)  # reachable at this N
    'differs'
    """
    if verdict != DIFFERS or thesis_runs is None or runs >= thesis_runs:
        return verdict
    return INDICATIVE if np.isfinite(smallest_p) and smallest_p >= alpha else verdict


def count_verdicts(claims: Sequence[Claim], verdicts: Sequence[str] = VERDICTS) -> dict[str, int]:
    """How many of ``claims`` have each verdict, in the order of ``verdicts``."""
    return {v: sum(c.verdict == v for c in claims) for v in verdicts}


def claims_frame(claims: Sequence[Claim]) -> pd.DataFrame:
    """One row per claim: where, claim, thesis, ours, verdict (``claims.csv``)."""
    return pd.DataFrame([asdict(c) for c in claims])
