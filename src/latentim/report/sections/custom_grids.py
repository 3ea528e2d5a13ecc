"""The grids that are none of the thesis's (``latentim explore --grid NAME``): each one's
weighted MSE over the steps and a last-step table per condition."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd

from latentim.contract import ANALYSIS_GRIDS, THESIS_GRIDS
from latentim.report import ch8_figures, ch8_tables
from latentim.report.cells import mse_text
from latentim.report.content import SectionContent
from latentim.report.html import esc, figure_html, table_html
from latentim.report.section import ReportContext

ANCHOR = "other_grids"
TITLE = "Other grids"


@dataclass(kw_only=True)
class CustomGrid(SectionContent):
    """One grid's figure and last-step table (mean, std, n per condition)."""

    grid: str
    last_step: pd.DataFrame


def title(grid: str) -> str:
    return f"Grid {grid}"


def compute(wmse: pd.DataFrame, grid: str) -> CustomGrid:
    """The section of ``grid`` from the weighted MSE of its runs."""
    runs_wmse = wmse[wmse["grid"] == grid]
    over_steps = ch8_tables.summary_over_steps(runs_wmse, by="method")
    final = ch8_tables.last_step(runs_wmse)
    by_condition = final.groupby(["method", "strategy", "epsilon", "n_regions"])["wmse"]
    last = by_condition.agg(mean="mean", std="std", n="count").reset_index()
    return CustomGrid(
        tables={f"{grid}_wmse_over_steps": over_steps, f"{grid}_last_step": last},
        figures={grid: ch8_figures.error_over_steps(over_steps, "method", title=title(grid))},
        grid=grid,
        last_step=last,
    )


def render(section: CustomGrid, png: Mapping[str, bytes]) -> str:
    """One grid's HTML; ``png`` holds the report's rendered figures."""
    return (
        f"<h3>{esc(title(section.grid))}</h3>"
        + figure_html(png[section.grid], f"Weighted MSE of the runs of grid {section.grid}.")
        + table_html(
            section.last_step,
            left=["method", "strategy"],
            formats={"mean": mse_text, "std": mse_text},
        )
    )


@dataclass(kw_only=True)
class CustomGrids(SectionContent):
    """Every other grid's part, in the order of the experiment's grids."""

    grids: list[CustomGrid]


def custom_grids(context: ReportContext) -> list[str]:
    """The grids of the runs that are none of the thesis's (an analysis grid has its own
    section)."""
    own = {*THESIS_GRIDS, *ANALYSIS_GRIDS}
    return [grid for grid in context.experiment.grids if grid not in own]


class CustomGridsSection:
    """The grids that are none of the thesis's, one part each."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return bool(custom_grids(context))

    def compute(self, context: ReportContext) -> CustomGrids:
        parts = [compute(context.wmse, grid) for grid in custom_grids(context)]
        tables = {name: df for part in parts for name, df in part.tables.items()}
        figures = {name: fig for part in parts for name, fig in part.figures.items()}
        return CustomGrids(tables=tables, figures=figures, grids=parts)

    def render(self, content: CustomGrids, png: Mapping[str, bytes]) -> str:
        return "".join(render(part, png) for part in content.grids)
