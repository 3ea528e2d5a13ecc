"""Section 8.1: what each region holds (apertures, objects, lifted objects, Δφz spread)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd

from latentim.report import ch8_tables
from latentim.report.cells import percent_text
from latentim.report.content import SectionContent
from latentim.report.html import table_html
from latentim.report.records import Experiment, region_count
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values

ANCHOR = "regions"
TITLE = "Section 8.1 — what the regions contain"


@dataclass(kw_only=True)
class RegionContents(SectionContent):
    """Every region former's regions (``region_purity``); ``shown``: those on the page."""

    shown: pd.DataFrame  # the LatentIM regions at the region count its runs explored


def compute(exp: Experiment) -> RegionContents:
    """Section 8.1 from the experiment's ``regions.parquet``."""
    purity = ch8_tables.region_purity(exp.regions)
    # Show the region count the LatentIM runs explored (5 in the thesis); the CSV has all.
    k = region_count(exp.runs, "latent") or thesis_values.N_REGIONS
    latent = purity[(purity["method"] == "latent") & (purity["n_regions"] == k)]
    return RegionContents(
        tables={"region_purity": purity}, shown=latent if not latent.empty else purity
    )


def render(section: RegionContents, png: Mapping[str, bytes]) -> str:
    """The section's HTML (it has no figure)."""
    shown = section.shown
    share_cols = [c for c in shown.columns if c.startswith("share_")]
    cols = ["n_regions", "name", "label", "n_points", *share_cols]
    if "dphi_std_deg" in shown:
        cols.append("dphi_std_deg")
    view = shown[[c for c in cols if c in shown.columns]]
    return (
        "<p>What each region holds (Section 8.1): shares of the end-effector apertures, the "
        "objects and of lifted objects, and the spread of Δφz. Labels are descriptive only, "
        "as in the thesis. All region formers' rows are in <code>region_purity.csv</code>.</p>"
        + table_html(view, formats={c: percent_text for c in share_cols}, left=["name", "label"])
    )


class RegionContentsSection:
    """Section 8.1, when the experiment folders hold ``regions.parquet``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return not context.experiment.regions.empty

    def compute(self, context: ReportContext) -> RegionContents:
        return compute(context.experiment)

    def render(self, content: RegionContents, png: Mapping[str, bytes]) -> str:
        return render(content, png)
