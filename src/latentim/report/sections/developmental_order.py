"""Section 8.3, Figures 8.3 and 8.4: the regions' learning progress, the Kruskal-Wallis test
over them, the points A, B, ... and the developmental order of the LatentIM regions."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import kendalltau

from latentim.config.report import ReportConfig
from latentim.contract import FIG8_2, THESIS_RUNS
from latentim.report import ch8_development, ch8_figures
from latentim.report.cells import percent_text
from latentim.report.ch8_development import DevelopmentalOrder, LPCube
from latentim.report.claims import INDICATIVE, Claim, indicative_if_out_of_reach, verdict_for
from latentim.report.content import SectionContent
from latentim.report.html import esc, figure_html, fmt_p, table_html
from latentim.report.records import Experiment
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter8 as thesis_values
from latentim.statistics import smallest_kruskal_p

GRID = FIG8_2
ANCHOR = "sec8_3"
TITLE = "Section 8.3 — developmental order of skills"


@dataclass(kw_only=True)
class DevelopmentalOrderContent(SectionContent):
    """Section 8.3's figures, tests and claims; the LatentIM fields are None without its runs."""

    settings: ReportConfig  # the window, the points' rule and level the captions name
    n_runs: int  # LatentIM runs in the mean (0 without any)
    labels: dict[int, str]  # region -> "R1 l_pinch"
    points: pd.DataFrame | None  # point, step, leader, start, end, margin
    orderings: pd.DataFrame | None  # point, step, ordering, leader
    order: DevelopmentalOrder | None
    claims: list[Claim]

    def summary_claims(self) -> list[Claim]:
        return self.claims


def plain_label(label: str) -> str:
    """'R3 l_pinch' -> 'l_pinch'.

    >>> plain_label("R3 l_pinch"), plain_label("R3")
    ('l_pinch', 'R3')
    """
    parts = label.split(" ", 1)
    return parts[1] if len(parts) == 2 else label


def _kruskal_claim(
    h: float,
    p: float,
    df: int,
    reason: str,
    requested: tuple[int, int],
    tested: str,
    n_runs: int = 0,
) -> Claim:
    """Sec. 8.3: Kruskal-Wallis over the regions' LP (thesis: H(4), p < 0.01); indicative
    when ``n_runs`` (one value per run and region) is below the thesis's and cannot reach
    its p (:func:`~latentim.report.claims.indicative_if_out_of_reach`)."""
    lo, hi = requested
    alpha = thesis_values.KRUSKAL_P
    floor = smallest_kruskal_p([n_runs] * (df + 1)) if n_runs else float("nan")
    ours = (
        f"H({df}) undefined: {reason}"
        if reason
        else f"H({df}) = {h:.2f}, p = {fmt_p(p)} on {tested}"
    )
    verdict = indicative_if_out_of_reach(
        verdict_for(bool(p < alpha), p), n_runs, THESIS_RUNS.get(GRID), floor, alpha
    )
    if verdict == INDICATIVE:
        ours += f" ({n_runs} runs per region give p ≥ {fmt_p(floor)} whatever the data)"
    return Claim(
        "Sec. 8.3",
        f"Kruskal-Wallis over the regions' LP on t = [{lo}, {hi}]",
        f"H({thesis_values.KRUSKAL_DF}), p < {alpha:g}",
        ours,
        verdict,
    )


def _order_claim(order: DevelopmentalOrder, cube: LPCube) -> Claim:
    """Sec. 8.3: the LP peaks of the mean curves in the thesis's order."""
    names = [plain_label(cube.labels[r]) for r in order.mean_order]
    thesis = thesis_values.DEVELOPMENTAL_ORDER
    # without the thesis's labels (no regions.parquet) or any LP, nothing to compare
    comparable = set(names) == set(thesis) and bool(np.isfinite(cube.lp).any())
    tau_text = ""
    if comparable:
        tau = kendalltau(range(len(names)), [names.index(x) for x in thesis])
        tau_text = f"; Kendall's τ with the thesis's order = {tau.statistic:.2f}"
    return Claim(
        "Sec. 8.3",
        "Developmental order of the LatentIM regions (LP peaks)",
        ", ".join(thesis),
        ", ".join(names)
        + f" (Kendall's W = {order.kendall_w:.2f} over {len(cube.run_ids)} runs{tau_text})",
        verdict_for(tuple(names) == thesis, 1.0 if comparable else float("nan")),
    )


def compute(exp: Experiment, settings: ReportConfig) -> DevelopmentalOrderContent:
    """Section 8.3 from the LP records of the Fig. 8.2 grid's runs."""
    window, mode = settings.smoothing_window, settings.smoothing_mode
    runs = exp.grid_runs(GRID)
    tables: dict[str, pd.DataFrame] = {}
    figures = {}
    panels = []
    for method in ("latent", "effect", "random"):
        cube = ch8_development.cube_for(runs, exp.steps, exp.regions, method)
        if cube is not None and len(cube.run_ids):
            panels.append((ch8_figures.METHOD_NAMES[method], cube, 0))
    if panels:
        figures["fig8_3"] = ch8_figures.lp_single_runs(panels, window, mode)
    cube = ch8_development.cube_for(runs, exp.steps, exp.regions, "latent")
    if cube is None or not cube.steps.size:
        return DevelopmentalOrderContent(
            tables=tables, figures=figures, settings=settings, n_runs=0, labels={},
            points=None, orderings=None, order=None, claims=[],
        )  # fmt: skip

    mean, std = ch8_development.mean_lp(cube, window, mode)
    points = ch8_development.leader_points(mean, cube.steps, settings.min_leader_segment)
    figures["fig8_4"] = ch8_figures.fig8_4(cube, mean, std, points)
    tables["fig8_4_mean_lp"] = pd.DataFrame(
        {
            "step": np.repeat(cube.steps, mean.shape[0]),
            "region": np.tile(np.arange(mean.shape[0]), cube.steps.size),
            "mean_lp": mean.T.ravel(),
            "std_lp": std.T.ravel(),
        }
    )
    h, p, df, kw_summary = ch8_development.lp_kruskal(cube, settings.kruskal_interval)
    lo, hi = settings.kruskal_interval
    tested = f"[{lo}, {min(hi, int(cube.steps.max()))}]"  # the runs may end before ``hi``
    tables["fig8_4_kruskal"] = kw_summary.assign(H=h, df=df, p=p, interval=tested)
    reason = str(kw_summary["reason"].iloc[0]) if len(kw_summary) else ""
    claims = [
        _kruskal_claim(h, p, df, reason, settings.kruskal_interval, tested, len(cube.run_ids))
    ]

    tests = ch8_development.point_tests(cube, points, window, mode)
    orderings = None
    if not tests.empty:
        orderings = ch8_development.point_orderings(tests, settings.point_alpha)
        tables["fig8_4_point_tests"] = tests
        tables["fig8_4_point_orderings"] = orderings
    order = ch8_development.developmental_order(cube, window, mode)
    tables["developmental_order_per_run"] = order.per_run
    tables["developmental_order_precedence"] = order.precedence.reset_index(names="region")
    claims.append(_order_claim(order, cube))
    return DevelopmentalOrderContent(
        tables=tables,
        figures=figures,
        settings=settings,
        n_runs=len(cube.run_ids),
        labels=cube.labels,
        points=points,
        orderings=orderings,
        order=order,
        claims=claims,
    )


def _kruskal_html(kruskal: pd.DataFrame) -> str:
    df = int(kruskal["df"].iloc[0])
    why = str(kruskal["reason"].iloc[0])
    result = (
        f"H({df}) = {kruskal['H'].iloc[0]:.2f}, p = {fmt_p(float(kruskal['p'].iloc[0]))}"
        if not why
        else f"H({df}) <span class='undef'>undefined</span> ({esc(why)})"
    )
    lo, hi = thesis_values.KRUSKAL_INTERVAL
    return (
        "<h3>Kruskal-Wallis over the regions' LP</h3>"
        f"<p>{result} on steps {esc(kruskal['interval'].iloc[0])}; "
        "one sample per run and region: the run's mean LP over the interval. "
        f"Thesis: H({thesis_values.KRUSKAL_DF}), p &lt; {thesis_values.KRUSKAL_P:g} "
        f"on [{lo}, {hi}].</p>"
        + table_html(kruskal[["label", "median_lp", "mean_lp"]], left=["label"])
    )


def _points_html(section: DevelopmentalOrderContent) -> str:
    assert section.points is not None and section.orderings is not None
    settings = section.settings
    out = [
        "<h3>Points: who leads, and which orderings are significant</h3>",
        "<p class='note'>A point is each stretch of steps in which one region has the "
        f"maximum smoothed mean LP (stretches shorter than {settings.min_leader_segment} steps "
        "ignored), taken where the leader's margin is largest. Mann-Whitney U (two-sided) "
        "between the runs' smoothed LP of each pair of regions at that step; "
        f"'&gt;' = significant at {settings.point_alpha:g}, '~' = not.</p>",
    ]
    tests = section.tables.get("fig8_4_point_tests")
    floor = float(tests["min_p"].min()) if tests is not None and len(tests) else 0.0
    if not floor < settings.point_alpha:
        out.append(
            f"<p class='note'><b>With {section.n_runs} runs no "
            f"ordering can be significant</b>: the smallest two-sided p is "
            f"{fmt_p(floor)} ≥ {settings.point_alpha:g}, whatever the data.</p>"
        )
    merged = section.orderings.merge(section.points[["point", "start", "end"]], on="point")
    thesis_points = thesis_values.POINTS
    merged["thesis"] = [
        esc(thesis_points[p].statement) if p in thesis_points else "—" for p in merged["point"]
    ]
    merged["ordering"] = [esc(o) for o in merged["ordering"]]
    merged["stretch"] = [f"{a}-{b}" for a, b in zip(merged["start"], merged["end"], strict=True)]
    out.append(
        table_html(
            merged[["point", "step", "stretch", "ordering", "thesis"]],
            left=["ordering", "thesis"],
            raw=["ordering", "thesis"],
        )
    )
    return "".join(out)


def _order_html(section: DevelopmentalOrderContent) -> str:
    order, labels, points = section.order, section.labels, section.points
    assert order is not None
    out = ["<h3>Developmental order</h3>"]
    peaks = ", ".join(f"{esc(labels[r])} (t = {order.mean_peaks[r]})" for r in order.mean_order)
    if points is not None and len(points):
        leaders = " → ".join(f"{p.point} {esc(labels[int(p.leader)])}" for p in points.itertuples())
        out.append(f"<p>Order of leadership (the points): {leaders}.</p>")
    out.append(
        f"<p>Order of the LP peaks on the mean curve: {peaks}. Thesis: "
        f"{', '.join(thesis_values.DEVELOPMENTAL_ORDER)}.</p>"
        f"<p>Consistency over {section.n_runs} runs: Kendall's W = "
        f"{order.kendall_w:.3f} (p = {fmt_p(order.kendall_p)}; 1 = every run has the same "
        f"order); {100 * order.share_same_as_mean:.0f}% of runs have exactly the mean "
        f"order, {100 * order.share_same_first:.0f}% start with the same region. "
        "Share of runs in which the row region peaks before the column region:</p>"
    )
    precedence = order.precedence.reset_index(names="region")
    out.append(
        table_html(
            precedence,
            left=["region"],
            formats={c: percent_text for c in precedence.columns if c != "region"},
        )
    )
    return "".join(out)


def render(section: DevelopmentalOrderContent, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    settings = section.settings
    window = f"α = {settings.smoothing_window}, {settings.smoothing_mode} moving average"
    out = []
    if "fig8_3" in png:
        out.append(
            figure_html(
                png["fig8_3"],
                "Figure 8.3: each region's LP in one run (the lowest run id of each method), "
                f"{window}.",
            )
        )
    if "fig8_4" in png and section.order is not None:
        out.append(
            figure_html(
                png["fig8_4"],
                f"Figure 8.4: LatentIM mean LP per region over {section.n_runs} runs ± std, "
                f"{window}. Dashed lines: the points A, B, ... (see below).",
            )
        )
        out.append(_kruskal_html(section.tables["fig8_4_kruskal"]))
    if section.orderings is not None and section.points is not None:
        out.append(_points_html(section))
    if section.order is not None:
        out.append(_order_html(section))
    return "".join(out)


class DevelopmentalOrderSection:
    """The section, when the runs hold grid ``fig8_2``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> DevelopmentalOrderContent:
        return compute(context.experiment, context.settings)

    def render(self, content: DevelopmentalOrderContent, png: Mapping[str, bytes]) -> str:
        return render(content, png)
