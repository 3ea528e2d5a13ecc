"""Section 8.1: what each region holds (apertures, objects, lifted objects, Δφz spread),
each region's purity and object uniformity, and the two verdicts on the latent regions
(:mod:`latentim.report.section81`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd

from latentim.report import ch8_tables, section81
from latentim.report.cells import percent_text
from latentim.report.claims import Claim
from latentim.report.content import SectionContent
from latentim.report.html import esc, table_html
from latentim.report.records import Experiment, region_count
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values

ANCHOR = "regions"
TITLE = "Section 8.1 — what the regions contain"


@dataclass(kw_only=True)
class RegionContents(SectionContent):
    """Every region former's regions (``region_purity``); ``shown``: those on the page."""

    shown: pd.DataFrame  # the LatentIM regions at the region count its runs explored
    uniformity: pd.DataFrame  # section81.region_uniformity of the shown regions
    claims: list[Claim]  # the kinds and the strict verdict (none without latent regions)

    def summary_claims(self) -> list[Claim]:
        return self.claims


def compute(exp: Experiment) -> RegionContents:
    """Section 8.1 from the experiment's ``regions.parquet``."""
    purity = ch8_tables.region_purity(exp.regions)
    uniformity = section81.region_uniformity(purity)
    # Show the region count the LatentIM runs explored (5 in the thesis); the CSV has all.
    k = region_count(exp.runs, "latent") or thesis_values.N_REGIONS
    mine = ((purity["method"] == "latent") & (purity["n_regions"] == k)).to_numpy()
    latent = purity[mine]
    claims = []
    if mine.any():
        kinds = tuple(str(v) for v in latent.sort_values("region")["label"])
        claims = [section81.kinds_claim(kinds), section81.strict_claim(uniformity[mine])]
    return RegionContents(
        tables={"region_purity": purity, "region_uniformity": uniformity},
        shown=latent if not latent.empty else purity,
        uniformity=uniformity[mine] if mine.any() else uniformity,
        claims=claims,
    )


def render(section: RegionContents, png: Mapping[str, bytes]) -> str:
    """The section's HTML (it has no figure)."""
    shown = section.shown
    share_cols = [c for c in shown.columns if c.startswith("share_")]
    cols = ["n_regions", "name", "label", "n_points", *share_cols]
    if "dphi_std_deg" in shown:
        cols.append("dphi_std_deg")
    view = shown[[c for c in cols if c in shown.columns]].reset_index(drop=True)
    extra = ["purity_aperture", "purity_lift", "purity_kind_min"]
    uniform = section.uniformity.reset_index(drop=True)
    if len(uniform) == len(view):
        view = view.assign(**{c: uniform[c] for c in extra},
                           objects_uniform=uniform["objects_uniform"])  # fmt: skip
    percent = {c: percent_text for c in [*share_cols, *extra]}
    verdicts = "".join(
        f"<li>{esc(c.claim)}: <b>{esc(c.verdict)}</b> ({esc(c.ours)})</li>" for c in section.claims
    )
    tolerance = section81.OBJECT_SHARE_TOLERANCE
    return (
        "<p>What each region holds (Section 8.1): shares of the end-effector apertures, the "
        "objects and of lifted objects, and the spread of Δφz. Labels are descriptive only, "
        "as in the thesis. All region formers' rows are in <code>region_purity.csv</code>.</p>"
        + table_html(view, formats=percent, left=["name", "label"])
        + "<p class='note'>Purity: the dominant aperture's share, the share on the label's "
        "side of lifting, and the share certainly of the kind (their sum − 1; the table "
        "holds the shares one by one). Objects uniform: every object's share within 1/3 ± "
        f'{tolerance:g} (the thesis: "a uniform distribution in all features"; the data '
        "set's objects are a third each). Every region former's rows: "
        "<code>region_uniformity.csv</code>.</p>" + (f"<ul>{verdicts}</ul>" if verdicts else "")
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
