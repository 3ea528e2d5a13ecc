"""Table 8.2: the three methods' last-step weighted MSE for each number of clusters, and
which mean is significantly the lowest."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.config.report import ReportConfig
from latentim.contract import TABLE8_2
from latentim.report import ch8_figures, ch8_tables
from latentim.report.cells import PAIRS, beside_thesis, mse_text, pair_cells
from latentim.report.claims import Claim, verdict_for
from latentim.report.content import SectionContent
from latentim.report.html import UndefinedNotes, table_html
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values

GRID = TABLE8_2
ANCHOR = "table8_2"
TITLE = "Table 8.2 — number of clusters"


@dataclass(kw_only=True)
class ClusterCount(SectionContent):
    """Table 8.2 (one row per number of clusters) and its claims."""

    table: pd.DataFrame  # ch8_tables.table8_2
    claims: list[Claim]

    def summary_claims(self) -> list[Claim]:
        return self.claims


def _lowest_claim(row: pd.Series) -> Claim | None:
    """The method whose mean is significantly the lowest, beside the thesis's italics."""
    k = int(row["n_regions"])
    thesis = thesis_values.TABLE8_2.get(k)
    if not thesis:
        return None
    names = ch8_figures.METHOD_NAMES
    lowest = row["lowest_significant"]
    return Claim(
        f"Table 8.2, {k} clusters",
        "lowest mean that is significantly lowest",
        names.get(thesis.lowest, "none") if thesis.lowest else "none",
        names.get(str(lowest), "none") if lowest else "none",
        verdict_for(lowest == thesis.lowest, *(row.get(f"p_{key}", np.nan) for key in PAIRS)),
    )


def compute(wmse: pd.DataFrame, settings: ReportConfig) -> ClusterCount:
    """Table 8.2 from the ``table8_2`` grid's runs."""
    table = ch8_tables.table8_2(wmse[wmse["grid"] == GRID], levene_alpha=settings.levene_alpha)
    claims = [c for _, row in table.iterrows() if (c := _lowest_claim(row)) is not None]
    return ClusterCount(tables={GRID: table}, table=table, claims=claims)


def _view(table: pd.DataFrame, notes: UndefinedNotes) -> pd.DataFrame:
    """Table 8.2 as the page shows it: ours, the thesis's in grey below; italic: lowest."""
    rows = []
    for _, row in table.iterrows():
        k = int(row["n_regions"])
        thesis = thesis_values.TABLE8_2.get(k)
        lowest = row["lowest_significant"]
        cells = pair_cells(row, notes)
        entry: dict[str, str] = {"clusters": str(k)}
        for m in ch8_tables.TRIO:
            mu = mse_text(row[f"mu_{m}"])
            ours = (f"<i><b>{mu}</b></i>" if lowest == m else mu) + f" ± {mse_text(row[f'sd_{m}'])}"
            theirs = None
            if thesis:
                tmu = mse_text(thesis.mean(m))
                theirs = (
                    f"<i>{tmu}</i>" if thesis.lowest == m else tmu
                ) + f" ± {mse_text(thesis.sd(m))}"
            entry[f"{ch8_figures.METHOD_NAMES[m]} μ ± σ"] = beside_thesis(ours, theirs)
        diffs = thesis_values.TABLE8_2_DIFFS.get(k)
        for j, key in enumerate(PAIRS):
            theirs = f"{diffs[j]:+.5f}{thesis.stars[j]}" if thesis and diffs else None
            entry[f"μ({key[0]}) − μ({key[2]})"] = beside_thesis(cells[key], theirs)
        rows.append(entry)
    return pd.DataFrame(rows)


def render(section: ClusterCount, png: Mapping[str, bytes]) -> str:
    """The section's HTML (it has no figure)."""
    notes = UndefinedNotes()
    view = _view(section.table, notes)
    return (
        "<p>Mean ± std of the last-step weighted MSE per number of clusters; ANOVA + Tukey "
        "HSD pairs. <i>Italic</i>: the lowest mean that differs significantly "
        f"(p &lt; {ch8_tables.SIGNIFICANCE_LEVEL:g}) from both others. "
        "<span class='th'>Grey: the thesis's value.</span></p>"
        + table_html(view, raw=list(view.columns))
        + notes.html()
    )


class ClusterCountSection:
    """The section, when the runs hold grid ``table8_2``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> ClusterCount:
        return compute(context.wmse, context.settings)

    def render(self, content: ClusterCount, png: Mapping[str, bytes]) -> str:
        return render(content, png)
