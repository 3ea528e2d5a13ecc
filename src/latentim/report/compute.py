"""The Chapter 8 report as data: :func:`compute_report` runs every section present.

Records in, a :class:`Chapter8Report` out (tables, figures, claims and one content object
per section); nothing is drawn to PNG or HTML and no file is written here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from latentim.report.thesis import chapter8 as thesis_values
from latentim.report.records import Experiment, weighted_probe_errors, with_run_info
from latentim.report.sections import custom_grids as custom_grid
from latentim.report.sections import (
    developmental_order,
    fig8_2,
    table8_1,
    table8_2,
)
from latentim.report.sections import region_contents as regions
from latentim.report.sections import strategy_comparison as strategies
from latentim.report.header import ReportProvenance, report_provenance
from latentim.config.report import ReportConfig
from latentim.errors import DataError
from latentim.report.claims import MISSING, Claim
from latentim.report.content import Report

# What each of the thesis's grids holds, for the overview and the list of missing grids.
GRID_CONTENT = {
    "fig8_2": "Figures 8.2-8.4, Sections 8.2-8.3",
    "table8_1": "Table 8.1, Figure 8.5",
    "table8_2": "Table 8.2",
    "strategies": "Section 8.4.3 (IME / FC / SGS)",
}


@dataclass
class Chapter8Report(Report):
    """The report's sections, plus what its summary shows: the grids run and missing."""

    missing: list[str] = field(default_factory=list)  # thesis grids not in the folders
    overview: pd.DataFrame = field(default_factory=pd.DataFrame)  # one row per grid run
    provenance: ReportProvenance | None = None


def grid_overview(exp: Experiment) -> pd.DataFrame:
    """One row per grid: what it holds, runs, conditions, runs per condition, steps."""
    rows = []
    for grid in exp.grids:
        runs = exp.grid_runs(grid)
        per_cond = runs.groupby(["method", "strategy", "epsilon", "n_regions"]).size()
        rows.append(
            dict(
                grid=grid,
                content=GRID_CONTENT.get(grid, "weighted MSE per condition"),
                runs=len(runs),
                conditions=len(per_cond),
                runs_per_condition=f"{per_cond.min()}-{per_cond.max()}"
                if per_cond.min() != per_cond.max()
                else str(per_cond.min()),
                thesis_runs=str(thesis_values.THESIS_N_RUNS.get(grid, "—")),
                steps=int(runs["steps"].max()),
                folders=", ".join(sorted({Path(source).name for source in runs["source"]})),
            )
        )
    return pd.DataFrame(rows)


def compute_report(exp: Experiment, settings: ReportConfig | None = None) -> Chapter8Report:
    """Every table, figure, claim and section of the grids present in ``exp``."""
    settings = settings or ReportConfig()
    wmse = with_run_info(weighted_probe_errors(exp.probes), exp.runs)
    if wmse.empty:
        raise DataError("the experiment folders hold no probe records; nothing to report")
    report = Chapter8Report(overview=grid_overview(exp), provenance=report_provenance(exp))
    region_contents = regions.compute(exp)
    if region_contents is not None:
        report.add(regions.ANCHOR, regions.TITLE, region_contents)
    for grid in exp.grids:
        if grid == fig8_2.GRID:
            performance = fig8_2.compute(wmse, settings)
            report.add(fig8_2.ANCHOR, fig8_2.TITLE, performance)
            order = developmental_order.compute(exp, settings)
            report.add(developmental_order.ANCHOR, developmental_order.TITLE, order)
            report.claims += [*performance.claims, *order.claims]
        elif grid == table8_1.GRID:
            epsilon = table8_1.compute(exp, wmse, settings)
            report.add(table8_1.ANCHOR, table8_1.TITLE, epsilon)
            report.claims += epsilon.claims
        elif grid == table8_2.GRID:
            clusters = table8_2.compute(wmse, settings)
            report.add(table8_2.ANCHOR, table8_2.TITLE, clusters)
            report.claims += clusters.claims
        elif grid == strategies.GRID:
            chosen = strategies.compute(wmse)
            report.add(strategies.ANCHOR, strategies.TITLE, chosen)
            report.claims += chosen.claims
        else:
            report.add(grid, custom_grid.title(grid), custom_grid.compute(wmse, grid))
    for grid, content in GRID_CONTENT.items():
        if grid not in exp.grids:
            report.missing.append(grid)
            report.claims.append(Claim(content, f"grid {grid} was not run", "—", "—", MISSING))
    return report
