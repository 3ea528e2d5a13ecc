"""How the report's tables print a value: an MSE, a share, ours beside the thesis's.

>>> mse_text(0.0071214), percent_text(0.25), beside_thesis("0.1", "0.2")
('0.007121', '25%', "0.1<br><span class='th'>0.2</span>")
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from latentim.report.html import UndefinedNotes

PAIRS = ("L_E", "L_R", "E_R")  # LatentIM - EffectIM, LatentIM - RandomIM, EffectIM - RandomIM


def mse_text(value: object) -> str:
    return "—" if not isinstance(value, float) or np.isnan(value) else f"{value:.6f}"


def percent_text(value: object) -> str:
    return "—" if not isinstance(value, int | float) or np.isnan(value) else f"{100 * value:.0f}%"


def beside_thesis(ours: str, thesis: str | None) -> str:
    """A table cell: our value, the thesis's below it in grey (already-escaped HTML)."""
    return ours if thesis is None else f"{ours}<br><span class='th'>{thesis}</span>"


def pair_cells(row: pd.Series, notes: UndefinedNotes | None = None) -> dict[str, str]:
    """μ(a) − μ(b) with the pair's stars, or "undefined" (with a note) where p is."""
    out = {}
    for key in PAIRS:
        diff = f"{row.get(f'diff_{key}', float('nan')):+.5f}"
        why = row.get(f"reason_{key}", "")
        test = (
            str(row.get("posthoc", ""))
            .replace("tukey", "Tukey HSD")
            .replace("games-howell", "Games-Howell")
        )
        if notes is not None and isinstance(why, str) and why:
            out[key] = f"{diff} {notes.cell('', why, test)}"
        else:
            out[key] = f"{diff}{row.get(f'stars_{key}', '')}"
    return out


def f_text(row: pd.Series) -> str:
    """'F(2, 87) = 12.34', or 'F(2, 3) undefined (why)' for a degenerate ANOVA."""
    head = f"F({row['df_between']}, {row['df_within']})"
    why = row.get("anova_reason", "")
    if isinstance(why, str) and why:
        return f"{head} undefined ({why})"
    return f"{head} = {row['F']:.2f}"
