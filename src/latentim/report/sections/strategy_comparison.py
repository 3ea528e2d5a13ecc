"""Section 8.4.3: the exploration strategies IME, FC and SGS, their Δy and Δφz errors at
the last step (one-sided Mann-Whitney U) and at the first (Kruskal-Wallis)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import pandas as pd

from latentim.contract import STRATEGIES
from latentim.report import ch8_figures, ch8_tables
from latentim.report.claims import INDICATIVE, Claim, indicative_if_out_of_reach, verdict_for
from latentim.report.content import SectionContent
from latentim.report.header import thesis_runs
from latentim.report.html import UndefinedNotes, esc, figure_html, fmt_p, table_html
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values
from latentim.statistics import kruskal_wallis

GRID = STRATEGIES
ANCHOR = "sec8_4_3"
TITLE = "Section 8.4.3 — exploration strategies"
THESIS_MEANS = {"dy_cm": thesis_values.STRATEGY_DY_CM, "dphi_deg": thesis_values.STRATEGY_DPHI_DEG}
THESIS_P = {"dy_cm": thesis_values.STRATEGY_DY_P, "dphi_deg": thesis_values.STRATEGY_DPHI_P}
UNITS = {"dy_cm": "cm", "dphi_deg": "°"}
CHANNEL_NAMES = {"dy_cm": "Δy", "dphi_deg": "Δφz"}


@dataclass(kw_only=True)
class Strategies(SectionContent):
    """Section 8.4.3's figure, tests and claims."""

    tests: pd.DataFrame  # ch8_tables.strategy_tests
    means: pd.DataFrame  # channel, strategy, ours, thesis: the last-step error means
    claims: list[Claim]

    def summary_claims(self) -> list[Claim]:
        return self.claims


def _last_step_means(tests: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for channel in THESIS_MEANS:
        means: dict[str, float] = {}
        for rec in tests[tests["channel"] == channel].itertuples():
            means.setdefault(str(rec.a), float(rec.mean_a))
            means.setdefault(str(rec.b), float(rec.mean_b))
        for strategy, mu in means.items():
            rows.append(
                dict(
                    channel=channel,
                    strategy=strategy.upper(),
                    ours=mu,
                    thesis=THESIS_MEANS[channel].get(strategy, float("nan")),
                )
            )
    return pd.DataFrame(rows)


def _pair_claims(tests: pd.DataFrame) -> list[Claim]:
    """Each pair the thesis tests: "the error of a is less than b's", p below its bound."""
    claims = []
    for channel in THESIS_MEANS:
        thesis_means = THESIS_MEANS[channel]
        for rec in tests[tests["channel"] == channel].itertuples():
            bound = THESIS_P[channel].get((str(rec.a), str(rec.b)))
            if bound is None:
                continue
            # too few runs for the bound: no data could reach it, so p says nothing
            p_text = f"p undefined: {rec.reason}" if rec.reason else f"p = {fmt_p(rec.p_less)}"
            verdict = indicative_if_out_of_reach(
                verdict_for(bool(rec.p_less < bound), rec.p_less),
                min(int(rec.n_a), int(rec.n_b)),
                thesis_runs(GRID)[0],
                float(rec.min_p_less),
                bound,
            )
            if verdict == INDICATIVE:
                p_text += (
                    f" ({rec.n_a} and {rec.n_b} runs give p ≥ "
                    f"{fmt_p(rec.min_p_less)} whatever the data)"
                )
            a, b = str(rec.a), str(rec.b)
            claims.append(
                Claim(
                    "Sec. 8.4.3",
                    f"{CHANNEL_NAMES[channel]} error of {a.upper()} is less than {b.upper()}'s",
                    f"{thesis_means[a]:g} vs {thesis_means[b]:g} {UNITS[channel]}, p < {bound:g}",
                    f"{rec.mean_a:.3f} vs {rec.mean_b:.3f} {UNITS[channel]}, {p_text}",
                    verdict,
                )
            )
    return claims


def _first_step_claim(runs_wmse: pd.DataFrame) -> Claim:
    """ "in the first step of the exploration performances are not significantly different"."""
    first = runs_wmse[runs_wmse["step"] == runs_wmse["step"].min()]
    kw = kruskal_wallis([g["wmse"].to_numpy() for _, g in first.groupby("strategy")])
    return Claim(
        "Sec. 8.4.3",
        "At the first step the strategies do not differ (weighted MSE, Kruskal-Wallis)",
        "not significant",
        f"H({kw.df}) undefined: {kw.reason}"
        if kw.reason
        else f"H({kw.df}) = {kw.h:.2f}, p = {fmt_p(kw.p)}",
        verdict_for(bool(not kw.p < ch8_tables.SIGNIFICANCE_LEVEL), kw.p),
    )


def compute(wmse: pd.DataFrame) -> Strategies:
    """Section 8.4.3 from the ``strategies`` grid's runs."""
    runs_wmse = wmse[wmse["grid"] == GRID]
    over_steps = ch8_tables.summary_over_steps(runs_wmse, by="strategy")
    tests = ch8_tables.strategy_tests(runs_wmse)
    return Strategies(
        tables={"strategies_wmse_over_steps": over_steps, "strategies_mann_whitney": tests},
        figures={"strategies": ch8_figures.fig_strategies(over_steps)},
        tests=tests,
        means=_last_step_means(tests),
        claims=[*_pair_claims(tests), _first_step_claim(runs_wmse)],
    )


def render(section: Strategies, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    tests = section.tests
    notes = UndefinedNotes()
    view = tests.assign(
        a=tests["a"].str.upper(),
        b=tests["b"].str.upper(),
        p_less=[
            notes.cell(esc(fmt_p(p)), r, "Mann-Whitney U")
            for p, r in zip(tests["p_less"], tests["reason"], strict=True)
        ],
        p_two_sided=[
            notes.cell(esc(fmt_p(p)), r, "Mann-Whitney U")
            for p, r in zip(tests["p_two_sided"], tests["reason"], strict=True)
        ],
    )
    columns = [
        "channel", "a", "b", "n_a", "n_b", "mean_a", "mean_b",
        "U", "p_less", "stars", "min_p_less", "p_two_sided",
    ]  # fmt: skip
    return (
        figure_html(
            png["strategies"],
            "Weighted MSE of IME (LP), FC (fixed curriculum) and "
            "SGS (single goal space, all selected regions pooled), mean ± std.",
        )
        + "<h3>Last step: error means (Δy in cm, Δφz in degrees)</h3>"
        + table_html(
            section.means,
            left=["channel", "strategy"],
            formats={"ours": lambda v: f"{v:.3f}", "thesis": lambda v: f"{v:g}"},
        )
        + "<h3>Mann-Whitney U: is the error of a less than that of b?</h3>"
        + table_html(
            view[columns],
            raw=["p_less", "p_two_sided"],
            formats={"min_p_less": fmt_p},
            headers={"min_p_less": "smallest p possible (a < b)"},
            left=["channel", "a", "b"],
        )
        + notes.html()
        + "<p class='note'>Smallest possible p: that of complete separation, "
        "1 / C(n_a + n_b, n_a). A claim whose bound is below it cannot be tested with "
        "these runs (untestable).</p>"
    )


class StrategyComparisonSection:
    """The section, when the runs hold grid ``strategies``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> Strategies:
        return compute(context.wmse)

    def render(self, content: Strategies, png: Mapping[str, bytes]) -> str:
        return render(content, png)
