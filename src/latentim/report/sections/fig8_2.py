"""Section 8.2, Figure 8.2: every method's weighted MSE over the probe steps, and from which
step LatentIM stays significantly below EffectIM."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.config.report import ReportConfig
from latentim.contract import FIG8_2
from latentim.report import ch8_figures, ch8_tables
from latentim.report.cells import mse_text
from latentim.report.claims import Claim, verdict_for
from latentim.report.content import SectionContent
from latentim.report.html import UndefinedNotes, figure_html, fmt_p, table_html
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values

GRID = FIG8_2
ANCHOR = "sec8_2"
TITLE = "Section 8.2 — overall prediction performance"


@dataclass(kw_only=True)
class OverallPerformance(SectionContent):
    """Figure 8.2 (a) and (b), their tables and the claims of Section 8.2."""

    last_step: pd.DataFrame  # method, mean, std, n; lowest mean first
    significance: pd.DataFrame  # Fig. 8.2(b) per probe step; empty with < 2 of the trio
    first_significant: int | None  # the step from which LatentIM stays below EffectIM
    probe_every: int | None  # steps between probes (None: a single probe)
    fig8_2b_alpha: float
    levene_alpha: float
    claims: list[Claim]

    def summary_claims(self) -> list[Claim]:
        return self.claims


def _probe_every(wmse: pd.DataFrame) -> int | None:
    steps = np.unique(wmse.loc[wmse["step"] >= 0, "step"])
    return int(np.diff(steps).min()) if steps.size > 1 else None


def _last_step(wmse: pd.DataFrame) -> pd.DataFrame:
    final = ch8_tables.last_step(wmse)
    return (
        final.groupby("method")["wmse"]
        .agg(mean="mean", std="std", n="count")
        .reindex(ch8_figures.method_order(final["method"]))
        .reset_index()
        .sort_values("mean")
    )


def _ranking_claims(last: pd.DataFrame) -> list[Claim]:
    """Fig. 8.2(a): the thesis's best method lowest, its worst highest."""
    names = ch8_figures.METHOD_NAMES
    ranking = " < ".join(
        f"{names[m]} {v:.6f}" for m, v in zip(last["method"], last["mean"], strict=True)
    )
    methods = set(last["method"])
    best, worst = thesis_values.FIG8_2A_BEST, thesis_values.FIG8_2A_WORST
    n_methods = len(thesis_values.FIG8_2_METHODS)
    claims = []
    if {best} < methods:
        claims.append(
            Claim(
                "Fig. 8.2(a)",
                f"{names[best]} gives the lowest weighted MSE of all methods",
                f"lowest of the {n_methods}",
                ranking,
                verdict_for(last["method"].iloc[0] == best),
            )
        )
    if {worst} < methods:
        claims.append(
            Claim(
                "Fig. 8.2(a)",
                f"{names[worst]} performs the worst",
                f"highest of the {n_methods}",
                f"highest: {names[last['method'].iloc[-1]]}",
                verdict_for(last["method"].iloc[-1] == worst),
            )
        )
    return claims


def _stays_significant_claim(sig: pd.DataFrame, first: int | None, alpha: float) -> Claim:
    """Fig. 8.2(b): LatentIM below EffectIM at ``alpha`` from a step on (thesis: t = 50)."""
    last_p = float(sig["p_L_E"].iloc[-1])
    latent_lower = "diff_L_E" not in sig or float(sig["diff_L_E"].iloc[-1]) < 0
    if first is not None:
        ours = f"from t = {first} on (last step p = {fmt_p(last_p)})"
    elif latent_lower:
        ours = f"never stays significant (last step p = {fmt_p(last_p)})"
    else:
        ours = f"no: EffectIM is the lower one at the last step (p = {fmt_p(last_p)})"
    step = thesis_values.FIG8_2B_STEP
    return Claim(
        "Fig. 8.2(b)",
        f"LatentIM beats EffectIM with p < {alpha:g} from a step on",
        f"after t = {step}",
        ours,
        verdict_for(first is not None and first <= step, last_p),
    )


def compute(wmse: pd.DataFrame, settings: ReportConfig) -> OverallPerformance:
    """Section 8.2 from the weighted MSE of every run and probe step (``wmse``)."""
    runs_wmse = wmse[wmse["grid"] == GRID]
    over_steps = ch8_tables.summary_over_steps(runs_wmse)
    last = _last_step(runs_wmse)
    tables = {"fig8_2a_wmse_over_steps": over_steps, "fig8_2a_last_step": last}
    figures = {"fig8_2a": ch8_figures.fig8_2a(over_steps, thesis_values.FIG8_2A_END)}
    claims = _ranking_claims(last)

    trio = [m for m in ch8_tables.TRIO if m in set(last["method"])]
    sig = (
        ch8_tables.significance_over_steps(runs_wmse, trio, levene_alpha=settings.levene_alpha)
        if len(trio) >= 2
        else pd.DataFrame()
    )
    first = None
    if not sig.empty:
        tables["fig8_2b_significance"] = sig
        figures["fig8_2b"] = ch8_figures.fig8_2b(sig)
        first = ch8_tables.first_step_staying_significant(
            sig, ("latent", "effect"), settings.fig8_2b_alpha
        )
        if "p_L_E" in sig:
            claims.append(_stays_significant_claim(sig, first, settings.fig8_2b_alpha))
    return OverallPerformance(
        tables=tables,
        figures=figures,
        last_step=last,
        significance=sig,
        first_significant=first,
        probe_every=_probe_every(runs_wmse),
        fig8_2b_alpha=settings.fig8_2b_alpha,
        levene_alpha=settings.levene_alpha,
        claims=claims,
    )


def _p_values_table(sig: pd.DataFrame) -> str:
    """Every probe step's p-values, "undefined" with a note where a test is."""
    show = sig[
        [c for c in sig.columns if c == "step" or c == "test" or c.startswith("p_") or c == "F"]
    ].copy()
    notes = UndefinedNotes()
    p_cols = [c for c in show.columns if c.startswith("p_")]
    for c in p_cols:
        test, why = ("ANOVA", "anova_reason") if c == "p_anova" else ("post-hoc", "posthoc_reason")
        reasons = sig[why] if why in sig else pd.Series("", index=sig.index)
        show[c] = [notes.cell(fmt_p(v), r, test) for v, r in zip(sig[c], reasons, strict=True)]
    return table_html(show, left=["test"], raw=p_cols) + notes.html()


def render(section: OverallPerformance, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    every = (
        f"every {section.probe_every} exploration steps"
        if section.probe_every is not None
        else "one probe step"
    )
    out = [
        f"<p>Weighted MSE of each run at every probe ({every}, over all "
        "data, regions weighted by size); bootstrapping excluded.</p>"
    ]
    if "fig8_2a" in png:
        out.append(
            figure_html(
                png["fig8_2a"],
                "Figure 8.2(a): weighted MSE, mean ± std over runs. Diamonds: the thesis's "
                f"last-step means (Table 8.2, {thesis_values.N_REGIONS} clusters, "
                "the same setting).",
            )
        )
    last = section.last_step
    out.append("<h3>Last probe step</h3>")
    out.append(
        table_html(
            last.assign(method=last["method"].map(ch8_figures.METHOD_NAMES)),
            left=["method"],
            formats={"mean": mse_text, "std": mse_text},
        )
    )
    if "fig8_2b" in png:
        levene = f"{section.levene_alpha:g}"
        out.append(
            figure_html(
                png["fig8_2b"],
                "Figure 8.2(b): one-way ANOVA over LatentIM, EffectIM, RandomIM at each "
                f"probe step, then Tukey HSD (Levene p ≥ {levene}, or Levene undefined) or "
                f"Games-Howell (Levene p < {levene}).",
            )
        )
        first = section.first_significant
        alpha = f"p &lt; {section.fig8_2b_alpha:g}"
        ours = (
            f"LatentIM is significantly better than EffectIM ({alpha}) from step {first} to the end"
            if first is not None
            else "There is no step from which LatentIM is significantly better than "
            f"EffectIM ({alpha}) at every probe to the end"
        )
        out.append(
            f"<p>{ours}; thesis: after t = {thesis_values.FIG8_2B_STEP}, "
            f"p &lt; {thesis_values.FIG8_2B_ALPHA:g}.</p>"
        )
        out.append(
            "<details><summary>p-values at every probe step</summary>"
            + _p_values_table(section.significance)
            + "</details>"
        )
    return "".join(out)


class OverallPerformanceSection:
    """The section, when the runs hold grid ``fig8_2``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> OverallPerformance:
        return compute(context.wmse, context.settings)

    def render(self, content: OverallPerformance, png: Mapping[str, bytes]) -> str:
        return render(content, png)
