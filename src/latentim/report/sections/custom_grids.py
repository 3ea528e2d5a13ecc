"""The grids that are none of the thesis's (``latentim explore --grid NAME``): each one's
weighted MSE over the steps and a last-step table per condition."""

from __future__ import annotations

from collections.abc import Callable, Mapping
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


CONDITION_PARTS = ("method", "strategy", "epsilon", "n_regions")


def conditions(runs_wmse: pd.DataFrame) -> pd.Series:
    """Each row's condition, named by what varies in the grid: ``LatentIM``, or
    ``LatentIM, greedy_lp`` when the grid runs several strategies (a plug-in's among
    them), ``..., ε = 0.5`` and ``..., 4 regions`` likewise; one line each in the figure.

    >>> df = pd.DataFrame({"method": ["latent", "halves"], "strategy": ["ime", "greedy_lp"],
    ...                    "epsilon": [0.5, 0.5], "n_regions": [5, 5]})
    >>> list(conditions(df))
    ['LatentIM, ime', 'halves, greedy_lp']
    """
    varying = [c for c in CONDITION_PARTS if runs_wmse[c].nunique() > 1] or ["method"]
    if "method" not in varying:
        varying.insert(0, "method")
    text: dict[str, Callable[[object], str]] = {
        "method": lambda v: ch8_figures.METHOD_NAMES[str(v)],
        "strategy": str,
        "epsilon": lambda v: f"ε = {v:g}",
        "n_regions": lambda v: f"{v} regions",
    }
    rows = runs_wmse[varying].itertuples(index=False)
    return pd.Series(
        [", ".join(text[c](v) for c, v in zip(varying, row, strict=True)) for row in rows],
        index=runs_wmse.index,
        dtype=object,
    )


def compute(wmse: pd.DataFrame, grid: str) -> CustomGrid:
    """The section of ``grid`` from the weighted MSE of its runs."""
    runs_wmse = wmse[wmse["grid"] == grid]
    runs_wmse = runs_wmse.assign(condition=conditions(runs_wmse))
    over_steps = ch8_tables.summary_over_steps(runs_wmse, by="condition")
    final = ch8_tables.last_step(runs_wmse)
    by_condition = final.groupby(["method", "strategy", "epsilon", "n_regions"])["wmse"]
    last = by_condition.agg(mean="mean", std="std", n="count").reset_index()
    return CustomGrid(
        tables={f"{grid}_wmse_over_steps": over_steps, f"{grid}_last_step": last},
        figures={
            grid: ch8_figures.error_over_steps(
                over_steps, "condition", sorted(over_steps["condition"].unique()), title=title(grid)
            )
        },
        grid=grid,
        last_step=last,
    )


def render(section: CustomGrid, png: Mapping[str, bytes]) -> str:
    """One grid's HTML; ``png`` holds the report's rendered figures."""
    return (
        f"<h3>{esc(title(section.grid))}</h3>"
        + figure_html(
            png[section.grid],
            f"Weighted MSE of the runs of grid {section.grid}, one line per condition.",
        )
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
