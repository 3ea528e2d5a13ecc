"""EffectIM's effect spaces (docs/preregistration.md §4): regions from the full effect, from
its position alone and from its rotation alone, compared on the last-step weighted MSE.

Not one of the thesis's analyses: grid ``effect_spaces`` (EffectIM, EffectIM-position,
EffectIM-rotation; IME; N = 20 each at paper scale). The error is Section 8.2's weighted
MSE under the thesis's probe; the test is the chapter's (one-way ANOVA, then Tukey HSD or
Games-Howell by Levene's test, Section 8.2), with Kruskal-Wallis beside it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.config.report import ReportConfig
from latentim.contract import EFFECT_SPACES
from latentim.report import ch8_figures, ch8_tables
from latentim.report.cells import mse_text
from latentim.report.content import SectionContent
from latentim.report.html import UndefinedNotes, esc, figure_html, fmt_p, table_html
from latentim.report.section import ReportContext
from latentim.statistics import compare_groups, kruskal_wallis, t_interval

GRID = EFFECT_SPACES
ANCHOR = "effect_spaces"
TITLE = "EffectIM's regions cut on the full effect, its position or its rotation"
CI_LEVEL = 0.95
# What each space clusters, for the page.
SPACE_COLUMNS = {
    "effect": "Δx, Δy, Δz, sin Δφz, cos Δφz (the thesis's EffectIM)",
    "effect_position": "Δx, Δy, Δz",
    "effect_rotation": "sin Δφz, cos Δφz",
}
REGION_DETAIL = ("n_points", "label", "share_lifted", "dphi_std_deg")


@dataclass(kw_only=True)
class EffectSpaces(SectionContent):
    """The last-step error of each effect space, the tests over them, their regions."""

    last_step: pd.DataFrame  # method, space, n, mean, std, ci_low, ci_high
    tests: pd.DataFrame  # one row: ANOVA F, dfs, p, Levene p, post-hoc, Kruskal H, p, reasons
    pairs: pd.DataFrame  # the post-hoc pairs (statistics.posthoc_pairs)
    regions: pd.DataFrame  # each space's regions at the explored k (regions.parquet rows)
    step: int  # the last probe step


def _last_step_table(final: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Mean, std and the 95 % t-interval of the last-step weighted MSE per space."""
    stats = final.groupby("method")["wmse"].agg(n="count", mean="mean", std="std")
    stats = stats.reindex(order).reset_index()
    low, high = t_interval(stats["mean"], stats["std"], stats["n"], CI_LEVEL)
    return stats.assign(space=stats["method"].map(SPACE_COLUMNS), ci_low=low, ci_high=high)[
        ["method", "space", "n", "mean", "std", "ci_low", "ci_high"]
    ]


def _tests(final: pd.DataFrame, order: list[str], levene_alpha: float) -> tuple[dict, pd.DataFrame]:
    cmp = compare_groups(final, "wmse", "method", order, "auto", levene_alpha)
    groups = [final.loc[final["method"] == m, "wmse"].to_numpy() for m in order]
    kw = kruskal_wallis(groups)
    row = {
        "F": cmp.anova.f,
        "df_between": cmp.anova.df_between,
        "df_within": cmp.anova.df_within,
        "p_anova": cmp.anova.p,
        "levene_p": cmp.levene.p,
        "posthoc": cmp.pairs["test"].iloc[0] if len(cmp.pairs) else "",
        "H": kw.h,
        "df_kruskal": kw.df,
        "p_kruskal": kw.p,
        "anova_reason": cmp.anova.reason,
        "kruskal_reason": kw.reason,
    }
    return row, cmp.pairs


def _regions(regions: pd.DataFrame, order: list[str], k: int | None) -> pd.DataFrame:
    if regions.empty or k is None:
        return pd.DataFrame()
    rows = regions[regions["method"].isin(order) & (regions["n_regions"] == k)]
    keep = ["method", "region", *(c for c in REGION_DETAIL if c in rows.columns)]
    rows = rows[keep].drop_duplicates(["method", "region"])
    rank = {m: i for i, m in enumerate(order)}
    return rows.sort_values(
        ["method", "region"], key=lambda c: c.map(rank) if c.name == "method" else c
    ).reset_index(drop=True)


def compute(wmse: pd.DataFrame, regions: pd.DataFrame, settings: ReportConfig) -> EffectSpaces:
    """The section from the weighted MSE of the ``effect_spaces`` grid's runs."""
    runs_wmse = wmse[wmse["grid"] == GRID]
    order = ch8_figures.method_order(runs_wmse["method"].unique())
    over_steps = ch8_tables.summary_over_steps(runs_wmse)
    final = ch8_tables.last_step(runs_wmse)
    last = _last_step_table(final, order)
    row, pairs = _tests(final, order, settings.levene_alpha)
    counts = sorted(set(final["n_regions"]))
    k = int(counts[0]) if len(counts) == 1 else None
    figure = ch8_figures.error_over_steps(
        over_steps, "method", order=order, title="Weighted MSE by the space EffectIM's regions cut"
    )
    return EffectSpaces(
        tables={
            f"{GRID}_wmse_over_steps": over_steps,
            f"{GRID}_last_step": last,
            f"{GRID}_tests": pd.DataFrame([row]),
            f"{GRID}_pairs": pairs,
        },
        figures={GRID: figure},
        last_step=last,
        tests=pd.DataFrame([row]),
        pairs=pairs,
        regions=_regions(regions, order, k),
        step=int(final["step"].max()) if len(final) else 0,
    )


def _p(p: object) -> str:
    return esc(fmt_p(p))  # "<1e-16" is text, not markup


def _summary(section: EffectSpaces) -> str:
    """One sentence on what the numbers show: the lowest mean and whether the spaces differ."""
    last = section.last_step.dropna(subset=["mean"])
    if last.empty:
        return ""
    names = ch8_figures.METHOD_NAMES
    best = last.loc[last["mean"].idxmin()]
    test = section.tests.iloc[0]
    p, h_p = test["p_anova"], test["p_kruskal"]
    differ = bool(np.isfinite(p) and p < ch8_tables.SIGNIFICANCE_LEVEL)
    return (
        f"<p>Lowest mean at step {section.step}: {esc(names[str(best['method'])])} "
        f"({mse_text(best['mean'])}). The spaces {'differ' if differ else 'do not differ'} "
        f"at {ch8_tables.SIGNIFICANCE_LEVEL:g} (one-way ANOVA p = {_p(p)}; Kruskal-Wallis "
        f"p = {_p(h_p)}).</p>"
    )


def render(section: EffectSpaces, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    names = ch8_figures.METHOD_NAMES
    last = section.last_step.assign(method=section.last_step["method"].map(names))
    notes = UndefinedNotes()
    test = section.tests.iloc[0]
    tests = pd.DataFrame(
        [
            {
                "ANOVA F": notes.cell(f"{test['F']:.3g}", test["anova_reason"], "ANOVA"),
                "p (ANOVA)": notes.cell(_p(test["p_anova"]), test["anova_reason"], "ANOVA"),
                "post-hoc": esc(test["posthoc"]),
                "Kruskal-Wallis H": notes.cell(
                    f"{test['H']:.3g}", test["kruskal_reason"], "Kruskal-Wallis"
                ),
                "p (Kruskal-Wallis)": notes.cell(
                    _p(test["p_kruskal"]), test["kruskal_reason"], "Kruskal-Wallis"
                ),
            }
        ]
    )
    pairs = section.pairs.assign(a=section.pairs["a"].map(names), b=section.pairs["b"].map(names))[
        ["a", "b", "diff", "p", "stars", "test"]
    ]
    out = [
        "<p>EffectIM with its regions cut by the same GMM on three effect spaces "
        "(docs/preregistration.md §4; not an analysis of the thesis). Weighted MSE under the "
        "thesis's probe (Section 8.2); last step: mean, std and the "
        f"{CI_LEVEL:.0%} t-interval over runs.</p>",
        _summary(section),
    ]
    if GRID in png:
        out.append(figure_html(png[GRID], "Weighted MSE, mean ± std over runs."))
    out += [
        table_html(
            last,
            left=["method", "space"],
            formats={c: mse_text for c in ("mean", "std", "ci_low", "ci_high")},
            headers={"ci_low": "95 % CI low", "ci_high": "95 % CI high"},
        ),
        table_html(tests, raw=list(tests.columns)) + notes.html(),
        table_html(pairs, left=["a", "b", "test"], formats={"diff": mse_text, "p": _p}),
    ]
    if not section.regions.empty:
        regions = section.regions.assign(
            method=section.regions["method"].map(names), region=section.regions["region"] + 1
        )
        out.append(
            "<details><summary>The regions of each space (regions.parquet)</summary>"
            + table_html(regions, left=["method", "label"])
            + "</details>"
        )
    return "".join(out)


class EffectSpacesSection:
    """The section, when the runs hold grid ``effect_spaces``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> EffectSpaces:
        return compute(context.wmse, context.experiment.regions, context.settings)

    def render(self, content: EffectSpaces, png: Mapping[str, bytes]) -> str:
        return render(content, png)
