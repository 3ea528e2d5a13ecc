"""A grid that is none of the thesis's (``latentim explore --grid NAME``): its weighted MSE
over the steps and a last-step table per condition."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from latentim.report import ch8_figures, ch8_tables
from latentim.report.cells import mse_text
from latentim.report.html import figure_html, table_html
from latentim.report.content import SectionContent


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


def render(section: CustomGrid, png: dict[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    return figure_html(
        png[section.grid], f"Weighted MSE of the runs of grid {section.grid}."
    ) + table_html(
        section.last_step,
        left=["method", "strategy"],
        formats={"mean": mse_text, "std": mse_text},
    )
