"""Table 8.1 and Figure 8.5: the effect of ε on the three methods' last-step weighted MSE,
and Section 8.4.1's "LatentIM does not change across ε > 0"."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.config.report import ReportConfig
from latentim.contract import TABLE8_1, THESIS_RUNS
from latentim.report import ch8_development, ch8_figures, ch8_tables
from latentim.report.cells import PAIRS, beside_thesis, f_text, mse_text, pair_cells
from latentim.report.claims import Claim, verdict_for
from latentim.report.content import SectionContent
from latentim.report.html import UndefinedNotes, figure_html, fmt_p, table_html
from latentim.report.records import Experiment
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values
from latentim.statistics import one_way_anova

GRID = TABLE8_1
ANCHOR = "table8_1"
TITLE = "Table 8.1 and Figure 8.5 — effect of ε"


@dataclass(kw_only=True)
class EpsilonEffect(SectionContent):
    """Table 8.1 (one row per ε), Figure 8.5 and their claims."""

    table: pd.DataFrame  # ch8_tables.table8_1
    smoothing_window: int  # Figure 8.5's
    claims: list[Claim]

    def summary_claims(self) -> list[Claim]:
        return self.claims


def _epsilon_claim(row: pd.Series) -> Claim:
    """Table 8.1, one ε: LatentIM < EffectIM < RandomIM, every Tukey pair significant."""
    eps = float(row["epsilon"])
    thesis = thesis_values.TABLE8_1.get(round(eps, 3))
    bound = thesis_values.TABLE8_1_PAIR_P
    ok = all(row.get(f"p_{k}", 1.0) < bound for k in PAIRS) and (
        row["mu_latent"] < row["mu_effect"] < row["mu_random"]
    )
    names = ch8_figures.METHOD_NAMES
    order = " < ".join(names[m] for m in sorted(ch8_tables.TRIO, key=lambda m: row[f"mu_{m}"]))
    df_between, df_within = thesis_values.TABLE8_1_DF
    return Claim(
        f"Table 8.1, ε = {eps:g}",
        " < ".join(names[m] for m in ch8_tables.TRIO) + f", every Tukey pair p < {bound:g}",
        f"every pair {thesis_values.TABLE8_1_PAIR_STARS}; "
        f"F({df_between}, {df_within}) = {thesis.f:.2f}"
        if thesis
        else "ε not in the thesis",
        f"{order}; {f_text(row)}; pairs "
        + " ".join(f"{k.replace('_', '-')} {row.get(f'stars_{k}', '')}" for k in PAIRS),
        verdict_for(bool(ok), *(row.get(f"p_{k}", np.nan) for k in PAIRS)),
    )


def _latent_across_epsilon_claim(runs_wmse: pd.DataFrame) -> Claim | None:
    """Section 8.4.1: "except for ε = 0, the performance of LatentIM does not change
    significantly" (ANOVA of its last-step MSE over ε > 0)."""
    final = ch8_tables.last_step(runs_wmse)
    latent = final[(final["method"] == "latent") & (final["epsilon"] > 0)]
    groups = [g["wmse"].to_numpy() for _, g in latent.groupby("epsilon")]
    if len(groups) < 2:
        return None
    anova = one_way_anova(groups)
    head = f"ANOVA F({anova.df_between}, {anova.df_within})"
    return Claim(
        "Sec. 8.4.1",
        "LatentIM's last-step MSE does not change significantly across ε > 0",
        "not significant",
        f"{head} undefined: {anova.reason}"
        if anova.reason
        else f"{head} = {anova.f:.2f}, p = {fmt_p(anova.p)}",
        verdict_for(bool(anova.p >= ch8_tables.SIGNIFICANCE_LEVEL), anova.p),
    )


def compute(exp: Experiment, wmse: pd.DataFrame, settings: ReportConfig) -> EpsilonEffect:
    """Table 8.1, Figure 8.5 and Section 8.4.1 from the ``table8_1`` grid's runs."""
    runs_wmse = wmse[wmse["grid"] == GRID]
    table = ch8_tables.table8_1(runs_wmse, levene_alpha=settings.levene_alpha)
    claims = [_epsilon_claim(row) for _, row in table.iterrows()]
    across = _latent_across_epsilon_claim(runs_wmse)
    if across is not None:
        claims.append(across)

    # Figure 8.5: one single LatentIM run per epsilon
    runs = exp.grid_runs(GRID)
    panels = []
    for eps, sub in runs[runs["method"] == "latent"].groupby("epsilon", sort=True):
        cube = ch8_development.cube_for(sub, exp.steps, exp.regions, "latent")
        if cube is not None and len(cube.run_ids):
            panels.append((f"LatentIM, ε = {eps:g}", cube, 0))
    figures = {}
    if panels:
        figures["fig8_5"] = ch8_figures.lp_single_runs(
            panels, settings.smoothing_window, settings.smoothing_mode
        )
    return EpsilonEffect(
        tables={GRID: table},
        figures=figures,
        table=table,
        smoothing_window=settings.smoothing_window,
        claims=claims,
    )


def _view(table: pd.DataFrame, notes: UndefinedNotes) -> pd.DataFrame:
    """Table 8.1 as the page shows it: ours, the thesis's in grey below."""
    stars = thesis_values.TABLE8_1_PAIR_STARS
    thesis_runs = str(THESIS_RUNS[GRID])
    rows = []
    for _, row in table.iterrows():
        eps = float(row["epsilon"])
        thesis = thesis_values.TABLE8_1.get(round(eps, 3))
        cells = pair_cells(row, notes)
        rows.append(
            {
                "ε": f"{eps:g}",
                "F": beside_thesis(
                    notes.cell(f"{row['F']:.2f}", row.get("anova_reason", ""), "ANOVA"),
                    f"{thesis.f:.2f}" if thesis else None,
                ),
                "μ(L)": beside_thesis(
                    mse_text(row["mu_latent"]), mse_text(thesis.mu_latent) if thesis else None
                ),
                "μ(E)": beside_thesis(
                    mse_text(row["mu_effect"]), mse_text(thesis.mu_effect) if thesis else None
                ),
                "μ(R)": beside_thesis(
                    mse_text(row["mu_random"]), mse_text(thesis.mu_random) if thesis else None
                ),
                "L−E": beside_thesis(cells["L_E"], stars if thesis else None),
                "L−R": beside_thesis(cells["L_R"], stars if thesis else None),
                "E−R": beside_thesis(cells["E_R"], stars if thesis else None),
                "N / method": beside_thesis(str(row["n_latent"]), thesis_runs),
                "Levene p": notes.cell(
                    fmt_p(row["levene_p"]), row.get("levene_reason", ""), "Levene's test"
                ),
            }
        )
    return pd.DataFrame(rows)


def render(section: EpsilonEffect, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    notes = UndefinedNotes()
    view = _view(section.table, notes)
    out = [
        "<p>Weighted MSE at the last exploration step; one-way ANOVA over the three methods "
        "and Tukey HSD pairs (as the thesis); Levene's p shows whether Tukey's equal-variance "
        "assumption holds. Differences are μ(a) − μ(b) with stars. "
        "<span class='th'>Grey: the thesis's value.</span></p>",
        table_html(view, raw=list(view.columns)),
        notes.html(),
    ]
    if "fig8_5" in png:
        out.append(
            figure_html(
                png["fig8_5"],
                "Figure 8.5: LP of the LatentIM regions in one run per ε "
                f"(α = {section.smoothing_window}).",
            )
        )
    return "".join(out)


class EpsilonEffectSection:
    """The section, when the runs hold grid ``table8_1``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> EpsilonEffect:
        return compute(context.experiment, context.wmse, context.settings)

    def render(self, content: EpsilonEffect, png: Mapping[str, bytes]) -> str:
        return render(content, png)
