"""The report as data: :func:`compute_report` runs every section that applies to the runs.

Records in, a :class:`Chapter8Report` out (tables, figures, claims and one content object
per section, in the order of :data:`~latentim.report.sections.SECTIONS`); nothing is drawn
to PNG or HTML and no file is written here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from latentim.config.report import ReportConfig
from latentim.contract import (
    EFFECT_SPACES,
    FIG8_2,
    STRATEGIES,
    TABLE8_1,
    TABLE8_2,
    TEACHERS_GRID,
    THESIS_RUNS,
)
from latentim.errors import DataError
from latentim.report.claims import MISSING, Claim
from latentim.report.content import Report
from latentim.report.header import ReportProvenance, report_provenance
from latentim.report.records import Experiment, weighted_probe_errors, with_run_info
from latentim.report.section import AnySection, ReportContext
from latentim.report.sections import SECTIONS

if TYPE_CHECKING:
    from latentim.report.sensitivity import SensitivityResult

# What each of the thesis's grids holds, for the overview and the list of missing grids.
GRID_CONTENT = {
    FIG8_2: "Figures 8.2-8.4, Sections 8.2-8.3",
    TABLE8_1: "Table 8.1, Figure 8.5",
    TABLE8_2: "Table 8.2",
    STRATEGIES: "Section 8.4.3 (IME / FC / SGS)",
}
# The named grids that are none of the thesis's: in the overview, never "missing".
ANALYSIS_CONTENT = {
    EFFECT_SPACES: "EffectIM's effect spaces (docs/preregistration.md §4)",
    TEACHERS_GRID: "other teachers on LatentIM's regions (docs/teachers.md)",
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
                content={**GRID_CONTENT, **ANALYSIS_CONTENT}.get(
                    grid, "weighted MSE per condition"
                ),
                runs=len(runs),
                conditions=len(per_cond),
                runs_per_condition=f"{per_cond.min()}-{per_cond.max()}"
                if per_cond.min() != per_cond.max()
                else str(per_cond.min()),
                thesis_runs=str(THESIS_RUNS.get(grid, "—")),
                steps=int(runs["steps"].max()),
                folders=", ".join(sorted({Path(source).name for source in runs["source"]})),
            )
        )
    return pd.DataFrame(rows)


def compute_report(
    exp: Experiment,
    settings: ReportConfig | None = None,
    *,
    iac_dir: Path | None = None,
    sensitivity: SensitivityResult | None = None,
    sections: Sequence[AnySection] | None = None,
) -> Chapter8Report:
    """Every table, figure, claim and section that applies to ``exp`` (``sections``: those
    of :data:`~latentim.report.sections.SECTIONS` unless given), plus Chapter 5 from
    ``iac_dir`` and the variants' section from ``sensitivity`` when given."""
    settings = settings or ReportConfig()
    wmse = with_run_info(weighted_probe_errors(exp.probes), exp.runs)
    if wmse.empty:
        raise DataError("the experiment folders hold no probe records; nothing to report")
    context = ReportContext(exp, wmse, settings, iac_dir, sensitivity)
    report = Chapter8Report(overview=grid_overview(exp), provenance=report_provenance(exp))
    for section in SECTIONS if sections is None else sections:
        if section.applies(context):
            report.add(section, section.compute(context))
    # Grids missing from a rerun of the thesis; a report of other grids only (a plug-in's)
    # is no rerun, and misses none.
    rerun = any(grid in exp.grids for grid in GRID_CONTENT)
    for grid, content in GRID_CONTENT.items():
        if rerun and grid not in exp.grids:
            report.missing.append(grid)
            report.claims.append(Claim(content, f"grid {grid} was not run", "—", "—", MISSING))
    return report
