"""A thesis claim set beside our measurement, and the verdict on it.

Every report judges claims the same way: **reproduced** or **differs** by what the claim
says, **untestable** when a p-value it rests on is undefined (NaN: too few runs or steps,
no labels), **missing** when what would test it was not run.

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
VERDICTS: tuple[str, ...] = (REPRODUCED, DIFFERS, MISSING, UNTESTABLE)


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


def count_verdicts(claims: Sequence[Claim], verdicts: Sequence[str] = VERDICTS) -> dict[str, int]:
    """How many of ``claims`` have each verdict, in the order of ``verdicts``."""
    return {v: sum(c.verdict == v for c in claims) for v in verdicts}


def claims_frame(claims: Sequence[Claim]) -> pd.DataFrame:
    """One row per claim: where, claim, thesis, ours, verdict (``claims.csv``)."""
    return pd.DataFrame([asdict(c) for c in claims])
