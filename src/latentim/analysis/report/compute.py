"""The Chapter 8 report: every figure, table and test, as HTML + CSV + PNG in one folder.

:func:`compute_report` is pure (records in, a :class:`Report` of tables, figures, claims
and HTML sections out); :func:`build_report` loads the folders and writes the files.

Usage (writes ``report/index.html``)::

    build_report([Path("exp/fig8_2"), Path("exp/table8_1")], Path("report"))
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from pydantic import Field, field_validator
from scipy.stats import kendalltau

from latentim.analysis import ch8_figures as F
from latentim.analysis import ch8_tables as T
from latentim.analysis import thesis_values as TV
from latentim.analysis.record_reader import (
    Experiment,
    load_experiments,
    weighted_probe_errors,
    with_run_info,
)
from latentim.analysis.report_provenance import (
    ReportProvenance,
    provenance_html,
    report_provenance,
)
from latentim.config.base import StrictModel
from latentim.errors import DataError
from latentim.outputs import (
    OwnedFiles,
    check_output_path,
    refuse_other_outputs,
    remove_stale_staging,
    writer_lock,
)
from latentim.reporting.html import (
    UndefinedNotes,
    badge,
    esc,
    figure_html,
    figure_png,
    fmt_p,
    page,
    section,
    table_html,
)
from latentim.reporting.smoothing import SmoothingMode
from latentim.reporting.statistics import kruskal_wallis, one_way_anova

if TYPE_CHECKING:
    from latentim.analysis.sensitivity import SensitivityResult

REPRODUCED, DIFFERS, MISSING = "reproduced", "differs", "missing"
UNTESTABLE = "untestable"  # too few runs / steps for the test (p undefined), or no labels
GRID_CONTENT = {
    "fig8_2": "Figures 8.2-8.4, Sections 8.2-8.3",
    "table8_1": "Table 8.1, Figure 8.5",
    "table8_2": "Table 8.2",
    "strategies": "Section 8.4.3 (IME / FC / SGS)",
}


class ReportSettings(StrictModel):
    """The analysis choices the thesis leaves open (see docs/report.md)."""

    smoothing_window: int = Field(16, ge=1, description="alpha of the moving average")
    smoothing_mode: SmoothingMode = Field("centred", description="centred or trailing window")
    levene_alpha: float = Field(0.05, gt=0, lt=1, description="Tukey vs Games-Howell switch")
    fig8_2b_alpha: float = Field(0.001, gt=0, lt=1, description="'stays significant' level")
    kruskal_interval: tuple[int, int] = Field((0, 139), description="steps of the KW test")
    min_leader_segment: int = Field(5, ge=1, description="shortest leader run that is a point")
    point_alpha: float = Field(0.05, gt=0, lt=1, description="'>' vs '~' in point orderings")
    dpi: int = Field(110, ge=50, le=300)

    @field_validator("kruskal_interval")
    @classmethod
    def _ordered_interval(cls, v: tuple[int, int]) -> tuple[int, int]:
        if not 0 <= v[0] <= v[1]:
            raise ValueError(f"kruskal-from {v[0]} must be >= 0 and <= kruskal-to {v[1]}")
        return v


@dataclass
class Claim:
    """One thesis claim set beside our measurement."""

    where: str
    claim: str
    thesis: str
    ours: str
    verdict: str


@dataclass
class Report:
    """Everything the report shows, before any file is written."""

    claims: list[Claim] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    sections: list[tuple[str, str, Callable[[dict[str, bytes]], str]]] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    overview: pd.DataFrame = field(default_factory=pd.DataFrame)
    provenance: ReportProvenance | None = None


def _verdict(ok: bool, *p_values: float) -> str:
    """reproduced / differs; untestable when a p the claim rests on is undefined (NaN)."""
    if any(not np.isfinite(p) for p in p_values):
        return UNTESTABLE
    return REPRODUCED if ok else DIFFERS


def _plain_label(label: str) -> str:
    """'R3 l_pinch' -> 'l_pinch'."""
    parts = label.split(" ", 1)
    return parts[1] if len(parts) == 2 else label


def _mse(v: object) -> str:
    return "—" if not isinstance(v, float) or np.isnan(v) else f"{v:.6f}"


def _vs(ours: str, thesis: str | None) -> str:
    """A table cell: our value, the thesis's below it in grey (already-escaped HTML)."""
    return ours if thesis is None else f"{ours}<br><span class='th'>{thesis}</span>"


def _percent(v: object) -> str:
    return "—" if not isinstance(v, int | float) or np.isnan(v) else f"{100 * v:.0f}%"


def _overview(exp: Experiment) -> pd.DataFrame:
    rows = []
    for grid in exp.grids:
        runs = exp.grid_runs(grid)
        cond_cols = ["method", "strategy", "epsilon", "n_regions"]
        per_cond = runs.groupby(cond_cols).size()
        rows.append(
            dict(
                grid=grid,
                content=GRID_CONTENT.get(grid, "weighted MSE per condition"),
                runs=len(runs),
                conditions=len(per_cond),
                runs_per_condition=f"{per_cond.min()}-{per_cond.max()}"
                if per_cond.min() != per_cond.max()
                else str(per_cond.min()),
                thesis_runs=str(TV.THESIS_N_RUNS.get(grid, "—")),
                steps=int(runs["steps"].max()),
                folders=", ".join(sorted({Path(s).name for s in runs["source"]})),
            )
        )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ Section 8.2 and 8.3


def _fig8_2(rep: Report, exp: Experiment, wmse: pd.DataFrame, s: ReportSettings) -> None:
    runs = exp.grid_runs("fig8_2")
    w = wmse[wmse["grid"] == "fig8_2"]
    summary = T.summary_over_steps(w)
    rep.tables["fig8_2a_wmse_over_steps"] = summary
    rep.figures["fig8_2a"] = F.fig8_2a(summary, TV.FIG8_2A_END)
    final = T.last_step(w)
    last = (
        final.groupby("method")["wmse"]
        .agg(mean="mean", std="std", n="count")
        .reindex([m for m in F.METHOD_COLOURS if m in set(final["method"])])
        .reset_index()
        .sort_values("mean")
    )
    rep.tables["fig8_2a_last_step"] = last
    ranking = " < ".join(
        f"{F.METHOD_NAMES[m]} {v:.6f}" for m, v in zip(last["method"], last["mean"], strict=True)
    )
    methods = set(last["method"])
    if {"latent"} < methods:
        rep.claims.append(
            Claim(
                "Fig. 8.2(a)",
                "LatentIM gives the lowest weighted MSE of all methods",
                "lowest of the 5",
                ranking,
                _verdict(last["method"].iloc[0] == "latent"),
            )
        )
    if {"random"} < methods:
        rep.claims.append(
            Claim(
                "Fig. 8.2(a)",
                "RandomIM performs the worst",
                "highest of the 5",
                f"highest: {F.METHOD_NAMES[last['method'].iloc[-1]]}",
                _verdict(last["method"].iloc[-1] == "random"),
            )
        )

    trio = [m for m in T.TRIO if m in methods]
    sig = T.significance_over_steps(w, trio) if len(trio) >= 2 else pd.DataFrame()
    first = None
    if not sig.empty:
        rep.tables["fig8_2b_significance"] = sig
        rep.figures["fig8_2b"] = F.fig8_2b(sig)
        first = T.first_step_staying_significant(sig, ("latent", "effect"), s.fig8_2b_alpha)
        if "p_L_E" in sig:
            last_p = float(sig["p_L_E"].iloc[-1])
            latent_lower = "diff_L_E" not in sig or float(sig["diff_L_E"].iloc[-1]) < 0
            if first is not None:
                ours = f"from t = {first} on (last step p = {fmt_p(last_p)})"
            elif latent_lower:
                ours = f"never stays significant (last step p = {fmt_p(last_p)})"
            else:
                ours = f"no: EffectIM is the lower one at the last step (p = {fmt_p(last_p)})"
            rep.claims.append(
                Claim(
                    "Fig. 8.2(b)",
                    f"LatentIM beats EffectIM with p < {s.fig8_2b_alpha:g} from a step on",
                    f"after t = {TV.FIG8_2B_STEP}",
                    ours,
                    _verdict(first is not None and first <= TV.FIG8_2B_STEP, last_p),
                )
            )

    # Section 8.3: single runs (Fig. 8.3) and the LatentIM mean (Fig. 8.4)
    panels = []
    for method in ("latent", "effect", "random"):
        cube = T.cube_for(runs, exp.steps, exp.regions, method)
        if cube is not None and len(cube.run_ids):
            panels.append((F.METHOD_NAMES[method], cube, 0))
    if panels:
        rep.figures["fig8_3"] = F.lp_single_runs(panels, s.smoothing_window, s.smoothing_mode)
    cube = T.cube_for(runs, exp.steps, exp.regions, "latent")
    dev = points = orderings = None
    if cube is not None and cube.steps.size:
        mean, std = T.mean_lp(cube, s.smoothing_window, s.smoothing_mode)
        points = T.leader_points(mean, cube.steps, s.min_leader_segment)
        rep.figures["fig8_4"] = F.fig8_4(cube, mean, std, points)
        rep.tables["fig8_4_mean_lp"] = pd.DataFrame(
            {
                "step": np.repeat(cube.steps, mean.shape[0]),
                "region": np.tile(np.arange(mean.shape[0]), cube.steps.size),
                "mean_lp": mean.T.ravel(),
                "std_lp": std.T.ravel(),
            }
        )
        h, p, df, kw_summary = T.lp_kruskal(cube, s.kruskal_interval)
        lo, hi = s.kruskal_interval
        hi_eff = min(hi, int(cube.steps.max()))
        rep.tables["fig8_4_kruskal"] = kw_summary.assign(
            H=h, df=df, p=p, interval=f"[{lo}, {hi_eff}]"
        )
        kw_reason = str(kw_summary["reason"].iloc[0]) if len(kw_summary) else ""
        rep.claims.append(
            Claim(
                "Sec. 8.3",
                f"Kruskal-Wallis over the regions' LP on t = [{lo}, {hi}]",
                f"H(4), p < {TV.KRUSKAL_P:g}",
                f"H({df}) undefined: {kw_reason}"
                if kw_reason
                else f"H({df}) = {h:.2f}, p = {fmt_p(p)} on [{lo}, {hi_eff}]",
                _verdict(bool(p < TV.KRUSKAL_P), p),
            )
        )
        tests = T.point_tests(cube, points, s.smoothing_window, s.smoothing_mode)
        if not tests.empty:
            orderings = T.point_orderings(tests, s.point_alpha)
            rep.tables["fig8_4_point_tests"] = tests
            rep.tables["fig8_4_point_orderings"] = orderings
        dev = T.developmental_order(cube, s.smoothing_window, s.smoothing_mode)
        names = [_plain_label(cube.labels[r]) for r in dev.mean_order]
        # without the thesis's labels (no regions.parquet) or any LP, nothing to compare
        comparable = set(names) == set(TV.DEVELOPMENTAL_ORDER) and bool(np.isfinite(cube.lp).any())
        tau_text = ""
        if comparable:
            tau = kendalltau(range(len(names)), [names.index(x) for x in TV.DEVELOPMENTAL_ORDER])
            tau_text = f"; Kendall's τ with the thesis's order = {tau.statistic:.2f}"
        rep.tables["developmental_order_per_run"] = dev.per_run
        rep.tables["developmental_order_precedence"] = dev.precedence.reset_index(names="region")
        rep.claims.append(
            Claim(
                "Sec. 8.3",
                "Developmental order of the LatentIM regions (LP peaks)",
                ", ".join(TV.DEVELOPMENTAL_ORDER),
                ", ".join(names)
                + f" (Kendall's W = {dev.kendall_w:.2f} over {len(cube.run_ids)} runs{tau_text})",
                _verdict(
                    tuple(names) == TV.DEVELOPMENTAL_ORDER,
                    1.0 if comparable else float("nan"),
                ),
            )
        )

    def body(png: dict[str, bytes]) -> str:
        out = [
            "<p>Weighted MSE of each run at every probe (every 10 exploration steps, over all "
            "data, regions weighted by size); bootstrapping excluded.</p>"
        ]
        if "fig8_2a" in png:
            out.append(
                figure_html(
                    png["fig8_2a"],
                    "Figure 8.2(a): weighted MSE, mean ± std over runs. Diamonds: the thesis's "
                    "last-step means (Table 8.2, 5 clusters, the same setting).",
                )
            )
        out.append("<h3>Last probe step</h3>")
        out.append(
            table_html(
                last.assign(method=last["method"].map(F.METHOD_NAMES)),
                left=["method"],
                formats={"mean": _mse, "std": _mse},
            )
        )
        if "fig8_2b" in png:
            out.append(
                figure_html(
                    png["fig8_2b"],
                    "Figure 8.2(b): one-way ANOVA over LatentIM, EffectIM, RandomIM at each "
                    "probe step, "
                    "then Tukey HSD (Levene p ≥ 0.05, or Levene undefined) or Games-Howell "
                    "(Levene p < 0.05).",
                )
            )
            tested = "from step " + str(first) if first is not None else "at no step to the end"
            out.append(
                f"<p>LatentIM stays significantly better than EffectIM "
                f"(p &lt; {s.fig8_2b_alpha:g}) {tested}; thesis: after t = 50.</p>"
            )
            show = sig[
                [
                    c
                    for c in sig.columns
                    if c == "step" or c == "test" or c.startswith("p_") or c == "F"
                ]
            ].copy()
            notes = UndefinedNotes()
            p_cols = [c for c in show.columns if c.startswith("p_")]
            for c in p_cols:
                test, why = (
                    ("ANOVA", "anova_reason") if c == "p_anova" else ("post-hoc", "posthoc_reason")
                )
                reasons = sig[why] if why in sig else pd.Series("", index=sig.index)
                show[c] = [
                    notes.cell(fmt_p(v), r, test) for v, r in zip(sig[c], reasons, strict=True)
                ]
            out.append(
                "<details><summary>p-values at every probe step</summary>"
                + table_html(show, left=["test"], raw=p_cols)
                + notes.html()
                + "</details>"
            )
        return "".join(out)

    rep.sections.append(("sec8_2", "Section 8.2 — overall prediction performance", body))

    def body83(png: dict[str, bytes]) -> str:
        out = []
        win = f"α = {s.smoothing_window}, {s.smoothing_mode} moving average"
        if "fig8_3" in png:
            out.append(
                figure_html(
                    png["fig8_3"],
                    "Figure 8.3: each region's LP in one run (the lowest run id of each method), "
                    f"{win}.",
                )
            )
        if "fig8_4" in png and cube is not None:
            out.append(
                figure_html(
                    png["fig8_4"],
                    f"Figure 8.4: LatentIM mean LP per region over {len(cube.run_ids)} runs ± std, "
                    f"{win}. Dashed lines: the points A, B, ... (see below).",
                )
            )
            kw = rep.tables["fig8_4_kruskal"]
            out.append("<h3>Kruskal-Wallis over the regions' LP</h3>")
            why = str(kw["reason"].iloc[0])
            result = (
                f"H({int(kw['df'].iloc[0])}) = {kw['H'].iloc[0]:.2f}, "
                f"p = {fmt_p(float(kw['p'].iloc[0]))}"
                if not why
                else f"H({int(kw['df'].iloc[0])}) <span class='undef'>undefined</span> ({esc(why)})"
            )
            out.append(
                f"<p>{result} on steps {esc(kw['interval'].iloc[0])}; "
                "one sample per run and region: the run's mean LP over the interval. "
                "Thesis: H(4), p &lt; 0.01.</p>"
            )
            out.append(table_html(kw[["label", "median_lp", "mean_lp"]], left=["label"]))
        if orderings is not None and points is not None:
            out.append("<h3>Points: who leads, and which orderings are significant</h3>")
            out.append(
                "<p class='note'>A point is each stretch of steps in which one region has the "
                f"maximum smoothed mean LP (stretches shorter than {s.min_leader_segment} steps "
                "ignored), taken where the leader's margin is largest. Mann-Whitney U (two-sided) "
                "between the runs' smoothed LP of each pair of regions at that step; "
                f"'&gt;' = significant at {s.point_alpha:g}, '~' = not.</p>"
            )
            tests = rep.tables.get("fig8_4_point_tests")
            floor = float(tests["min_p"].min()) if tests is not None and len(tests) else 0.0
            if not floor < s.point_alpha:
                out.append(
                    f"<p class='note'><b>With {len(cube.run_ids) if cube else 0} runs no "
                    f"ordering can be significant</b>: the smallest two-sided p is "
                    f"{fmt_p(floor)} ≥ {s.point_alpha:g}, whatever the data.</p>"
                )
            merged = orderings.merge(points[["point", "start", "end"]], on="point")
            merged["thesis"] = [
                esc(TV.POINTS[p][1]) if p in TV.POINTS else "—" for p in merged["point"]
            ]
            merged["ordering"] = [esc(o) for o in merged["ordering"]]
            merged["stretch"] = [
                f"{a}-{b}" for a, b in zip(merged["start"], merged["end"], strict=True)
            ]
            out.append(
                table_html(
                    merged[["point", "step", "stretch", "ordering", "thesis"]],
                    left=["ordering", "thesis"],
                    raw=["ordering", "thesis"],
                )
            )
        if dev is not None and cube is not None:
            out.append("<h3>Developmental order</h3>")
            peaks = ", ".join(
                f"{esc(cube.labels[r])} (t = {dev.mean_peaks[r]})" for r in dev.mean_order
            )
            if points is not None and len(points):
                leaders = " → ".join(
                    f"{p.point} {esc(cube.labels[int(p.leader)])}" for p in points.itertuples()
                )
                out.append(f"<p>Order of leadership (the points): {leaders}.</p>")
            out.append(
                f"<p>Order of the LP peaks on the mean curve: {peaks}. Thesis: "
                f"{', '.join(TV.DEVELOPMENTAL_ORDER)}.</p>"
                f"<p>Consistency over {len(cube.run_ids)} runs: Kendall's W = "
                f"{dev.kendall_w:.3f} (p = {fmt_p(dev.kendall_p)}; 1 = every run has the same "
                f"order); {100 * dev.share_same_as_mean:.0f}% of runs have exactly the mean "
                f"order, {100 * dev.share_same_first:.0f}% start with the same region. "
                "Share of runs in which the row region peaks before the column region:</p>"
            )
            prec = dev.precedence.reset_index(names="region")
            out.append(
                table_html(
                    prec,
                    left=["region"],
                    formats={c: _percent for c in prec.columns if c != "region"},
                )
            )
        return "".join(out)

    rep.sections.append(("sec8_3", "Section 8.3 — developmental order of skills", body83))


# ------------------------------------------------------------------ Tables 8.1 and 8.2


def _pair_cells(row: pd.Series, notes: UndefinedNotes | None = None) -> dict[str, str]:
    """μ(a) − μ(b) with the pair's stars, or "undefined" (with a note) where p is."""
    out = {}
    for k in ("L_E", "L_R", "E_R"):
        diff = f"{row.get(f'diff_{k}', float('nan')):+.5f}"
        why = row.get(f"reason_{k}", "")
        test = (
            str(row.get("posthoc", ""))
            .replace("tukey", "Tukey HSD")
            .replace("games-howell", "Games-Howell")
        )
        if notes is not None and isinstance(why, str) and why:
            out[k] = f"{diff} {notes.cell('', why, test)}"
        else:
            out[k] = f"{diff}{row.get(f'stars_{k}', '')}"
    return out


def _f_text(row: pd.Series) -> str:
    """'F(2, 87) = 12.34', or 'F(2, 3) undefined (why)' for a degenerate ANOVA."""
    head = f"F({row['df_between']}, {row['df_within']})"
    why = row.get("anova_reason", "")
    if isinstance(why, str) and why:
        return f"{head} undefined ({why})"
    return f"{head} = {row['F']:.2f}"


def _table8_1(rep: Report, exp: Experiment, wmse: pd.DataFrame, s: ReportSettings) -> None:
    w = wmse[wmse["grid"] == "table8_1"]
    t81 = T.table8_1(w)
    rep.tables["table8_1"] = t81
    notes = UndefinedNotes()
    view = []
    for _, row in t81.iterrows():
        eps = float(row["epsilon"])
        th = TV.TABLE8_1.get(round(eps, 3))
        ok = all(row.get(f"p_{k}", 1.0) < 0.001 for k in ("L_E", "L_R", "E_R")) and (
            row["mu_latent"] < row["mu_effect"] < row["mu_random"]
        )
        order = " < ".join(F.METHOD_NAMES[m] for m in sorted(T.TRIO, key=lambda m: row[f"mu_{m}"]))
        rep.claims.append(
            Claim(
                f"Table 8.1, ε = {eps:g}",
                "LatentIM < EffectIM < RandomIM, every Tukey pair p < 0.001",
                f"every pair ***; F(2, 87) = {th[0]:.2f}" if th else "ε not in the thesis",
                f"{order}; {_f_text(row)}; pairs "
                + " ".join(
                    f"{k.replace('_', '-')} {row.get(f'stars_{k}', '')}"
                    for k in ("L_E", "L_R", "E_R")
                ),
                _verdict(bool(ok), *(row.get(f"p_{k}", np.nan) for k in ("L_E", "L_R", "E_R"))),
            )
        )
        cells = _pair_cells(row, notes)
        star = TV.TABLE8_1_PAIR_STARS
        view.append(
            {
                "ε": f"{eps:g}",
                "F": _vs(
                    notes.cell(f"{row['F']:.2f}", row.get("anova_reason", ""), "ANOVA"),
                    f"{th[0]:.2f}" if th else None,
                ),
                "μ(L)": _vs(_mse(row["mu_latent"]), _mse(th[1]) if th else None),
                "μ(E)": _vs(_mse(row["mu_effect"]), _mse(th[2]) if th else None),
                "μ(R)": _vs(_mse(row["mu_random"]), _mse(th[3]) if th else None),
                "L−E": _vs(cells["L_E"], star if th else None),
                "L−R": _vs(cells["L_R"], star if th else None),
                "E−R": _vs(cells["E_R"], star if th else None),
                "N / method": _vs(str(row["n_latent"]), "30"),
                "Levene p": notes.cell(
                    fmt_p(row["levene_p"]), row.get("levene_reason", ""), "Levene's test"
                ),
            }
        )
    view_df = pd.DataFrame(view)
    # Section 8.4.1: "except for eps = 0, the performance of LatentIM does not change significantly"
    final = T.last_step(w)
    lat = final[(final["method"] == "latent") & (final["epsilon"] > 0)]
    eps_groups = [g["wmse"].to_numpy() for _, g in lat.groupby("epsilon")]
    if len(eps_groups) >= 2:
        a = one_way_anova(eps_groups)
        rep.claims.append(
            Claim(
                "Sec. 8.4.1",
                "LatentIM's last-step MSE does not change significantly across ε > 0",
                "not significant",
                f"ANOVA F({a.df_between}, {a.df_within}) undefined: {a.reason}"
                if a.reason
                else f"ANOVA F({a.df_between}, {a.df_within}) = {a.f:.2f}, p = {fmt_p(a.p)}",
                _verdict(bool(a.p >= 0.05), a.p),
            )
        )

    # Figure 8.5: one single LatentIM run per epsilon
    runs = exp.grid_runs("table8_1")
    panels = []
    for eps, sub in runs[runs["method"] == "latent"].groupby("epsilon", sort=True):
        cube = T.cube_for(sub, exp.steps, exp.regions, "latent")
        if cube is not None and len(cube.run_ids):
            panels.append((f"LatentIM, ε = {eps:g}", cube, 0))
    if panels:
        rep.figures["fig8_5"] = F.lp_single_runs(panels, s.smoothing_window, s.smoothing_mode)

    def body(png: dict[str, bytes]) -> str:
        out = [
            "<p>Weighted MSE at the last exploration step; one-way ANOVA over the three methods "
            "and Tukey HSD pairs (as the thesis); Levene's p shows whether Tukey's equal-variance "
            "assumption holds. Differences are μ(a) − μ(b) with stars. "
            "<span class='th'>Grey: the thesis's value.</span></p>",
            table_html(view_df, raw=list(view_df.columns)),
            notes.html(),
        ]
        if "fig8_5" in png:
            out.append(
                figure_html(
                    png["fig8_5"],
                    "Figure 8.5: LP of the LatentIM regions in one run per ε "
                    f"(α = {s.smoothing_window}).",
                )
            )
        return "".join(out)

    rep.sections.append(("table8_1", "Table 8.1 and Figure 8.5 — effect of ε", body))


def _table8_2(rep: Report, exp: Experiment, wmse: pd.DataFrame, s: ReportSettings) -> None:
    t82 = T.table8_2(wmse[wmse["grid"] == "table8_2"])
    rep.tables["table8_2"] = t82
    notes = UndefinedNotes()
    view = []
    for _, row in t82.iterrows():
        k = int(row["n_regions"])
        th = TV.TABLE8_2.get(k)
        lowest = row["lowest_significant"]
        cells = _pair_cells(row, notes)
        entry: dict[str, str] = {"clusters": str(k)}
        for i, m in enumerate(T.TRIO):
            mu = _mse(row[f"mu_{m}"])
            ours = (f"<i><b>{mu}</b></i>" if lowest == m else mu) + f" ± {_mse(row[f'sd_{m}'])}"
            theirs = None
            if th:
                tmu = _mse(th[2 * i])
                theirs = (f"<i>{tmu}</i>" if th[9] == m else tmu) + f" ± {_mse(th[2 * i + 1])}"
            entry[f"{F.METHOD_NAMES[m]} μ ± σ"] = _vs(ours, theirs)
        d = TV.TABLE8_2_DIFFS.get(k)
        for j, key in enumerate(("L_E", "L_R", "E_R")):
            theirs = f"{d[j]:+.5f}{th[6 + j]}" if th and d else None
            entry[f"μ({key[0]}) − μ({key[2]})"] = _vs(cells[key], theirs)
        view.append(entry)
        if th:
            rep.claims.append(
                Claim(
                    f"Table 8.2, {k} clusters",
                    "lowest mean that is significantly lowest",
                    F.METHOD_NAMES.get(str(th[9]), "none") if th[9] else "none",
                    F.METHOD_NAMES.get(str(lowest), "none") if lowest else "none",
                    _verdict(
                        lowest == th[9], *(row.get(f"p_{k}", np.nan) for k in ("L_E", "L_R", "E_R"))
                    ),
                )
            )
    view_df = pd.DataFrame(view)

    def body(png: dict[str, bytes]) -> str:
        return (
            "<p>Mean ± std of the last-step weighted MSE per number of clusters; ANOVA + Tukey "
            "HSD pairs. <i>Italic</i>: the lowest mean that differs significantly (p &lt; 0.05) "
            "from both others. <span class='th'>Grey: the thesis's value.</span></p>"
            + table_html(view_df, raw=list(view_df.columns))
            + notes.html()
        )

    rep.sections.append(("table8_2", "Table 8.2 — number of clusters", body))


# ------------------------------------------------------------------ Section 8.4.3


def _strategies(rep: Report, exp: Experiment, wmse: pd.DataFrame, s: ReportSettings) -> None:
    w = wmse[wmse["grid"] == "strategies"]
    summary = T.summary_over_steps(w, by="strategy")
    rep.tables["strategies_wmse_over_steps"] = summary
    rep.figures["strategies"] = F.fig_strategies(summary)
    tests = T.strategy_tests(w)
    rep.tables["strategies_mann_whitney"] = tests
    thesis_means = {"dy_cm": TV.STRATEGY_DY_CM, "dphi_deg": TV.STRATEGY_DPHI_DEG}
    thesis_p = {"dy_cm": TV.STRATEGY_DY_P, "dphi_deg": TV.STRATEGY_DPHI_P}
    unit = {"dy_cm": "cm", "dphi_deg": "°"}
    means_rows = []
    for channel in ("dy_cm", "dphi_deg"):
        sub = tests[tests["channel"] == channel]
        means: dict[str, float] = {}
        for rec in sub.itertuples():
            means.setdefault(str(rec.a), float(rec.mean_a))
            means.setdefault(str(rec.b), float(rec.mean_b))
        for strat, mu in means.items():
            means_rows.append(
                dict(
                    channel=channel,
                    strategy=strat.upper(),
                    ours=mu,
                    thesis=thesis_means[channel].get(strat, float("nan")),
                )
            )
        for rec in sub.itertuples():
            bound = thesis_p[channel].get((str(rec.a), str(rec.b)))
            if bound is None:
                continue
            name = "Δy" if channel == "dy_cm" else "Δφz"
            # too few runs for the bound: no data could reach it, so the claim is not tested
            powerless = not rec.reason and not rec.min_p_less < bound
            p_text = f"p undefined: {rec.reason}" if rec.reason else f"p = {fmt_p(rec.p_less)}"
            if powerless:
                p_text += (
                    f" (untestable: {rec.n_a} and {rec.n_b} runs give p ≥ "
                    f"{fmt_p(rec.min_p_less)} whatever the data)"
                )
            rep.claims.append(
                Claim(
                    "Sec. 8.4.3",
                    f"{name} error of {str(rec.a).upper()} is less than {str(rec.b).upper()}'s",
                    f"{thesis_means[channel][str(rec.a)]:g} vs "
                    f"{thesis_means[channel][str(rec.b)]:g} "
                    f"{unit[channel]}, p < {bound:g}",
                    f"{rec.mean_a:.3f} vs {rec.mean_b:.3f} {unit[channel]}, {p_text}",
                    _verdict(bool(rec.p_less < bound), np.nan if powerless else rec.p_less),
                )
            )
    means_df = pd.DataFrame(means_rows)
    # "in the first step of the exploration performances are not significantly different"
    first = w[w["step"] == w["step"].min()]
    kw0 = kruskal_wallis([g["wmse"].to_numpy() for _, g in first.groupby("strategy")])
    rep.claims.append(
        Claim(
            "Sec. 8.4.3",
            "At the first step the strategies do not differ (weighted MSE, Kruskal-Wallis)",
            "not significant",
            f"H({kw0.df}) undefined: {kw0.reason}"
            if kw0.reason
            else f"H({kw0.df}) = {kw0.h:.2f}, p = {fmt_p(kw0.p)}",
            _verdict(bool(not kw0.p < 0.05), kw0.p),
        )
    )

    def body(png: dict[str, bytes]) -> str:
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
        return (
            figure_html(
                png["strategies"],
                "Weighted MSE of IME (LP), FC (fixed curriculum) and "
                "SGS (single goal space, all selected regions pooled), mean ± std.",
            )
            + "<h3>Last step: error means (Δy in cm, Δφz in degrees)</h3>"
            + table_html(
                means_df,
                left=["channel", "strategy"],
                formats={"ours": lambda v: f"{v:.3f}", "thesis": lambda v: f"{v:g}"},
            )
            + "<h3>Mann-Whitney U: is the error of a less than that of b?</h3>"
            + table_html(
                view[
                    [
                        "channel",
                        "a",
                        "b",
                        "n_a",
                        "n_b",
                        "mean_a",
                        "mean_b",
                        "U",
                        "p_less",
                        "stars",
                        "min_p_less",
                        "p_two_sided",
                    ]
                ],
                raw=["p_less", "p_two_sided"],
                formats={"min_p_less": fmt_p},
                headers={"min_p_less": "smallest possible p_less"},
                left=["channel", "a", "b"],
            )
            + notes.html()
            + "<p class='note'>Smallest possible p: that of complete separation, "
            "1 / C(n_a + n_b, n_a). A claim whose bound is below it cannot be tested with "
            "these runs (untestable).</p>"
        )

    rep.sections.append(("sec8_4_3", "Section 8.4.3 — exploration strategies", body))


def _custom(rep: Report, exp: Experiment, wmse: pd.DataFrame, grid: str) -> None:
    w = wmse[wmse["grid"] == grid]
    summary = T.summary_over_steps(w, by="method")
    rep.tables[f"{grid}_wmse_over_steps"] = summary
    rep.figures[grid] = F.error_over_steps(summary, "method", title=f"Grid {grid}")
    final = T.last_step(w)
    cond = final.groupby(["method", "strategy", "epsilon", "n_regions"])["wmse"]
    table = cond.agg(mean="mean", std="std", n="count").reset_index()
    rep.tables[f"{grid}_last_step"] = table

    def body(png: dict[str, bytes]) -> str:
        return figure_html(png[grid], f"Weighted MSE of the runs of grid {grid}.") + table_html(
            table, left=["method", "strategy"], formats={"mean": _mse, "std": _mse}
        )

    rep.sections.append((grid, f"Grid {grid}", body))


def _regions(rep: Report, exp: Experiment) -> None:
    if exp.regions.empty:
        return
    purity = T.region_purity(exp.regions)
    rep.tables["region_purity"] = purity
    # Show the region count the LatentIM runs mostly used (5 in the thesis); the CSV has all.
    latent_runs = exp.runs[exp.runs["method"] == "latent"]
    k = int(latent_runs["n_regions"].mode().iloc[0]) if len(latent_runs) else 5
    latent = purity[(purity["method"] == "latent") & (purity["n_regions"] == k)]
    shown = latent if not latent.empty else purity

    def body(png: dict[str, bytes]) -> str:
        share_cols = [c for c in shown.columns if c.startswith("share_")]
        cols = ["n_regions", "name", "label", "n_points", *share_cols]
        if "dphi_std_deg" in shown:
            cols.append("dphi_std_deg")
        view = shown[[c for c in cols if c in shown.columns]]
        pct = {c: _percent for c in share_cols}
        return (
            "<p>What each region holds (Section 8.1): shares of the end-effector apertures, the "
            "objects and of lifted objects, and the spread of Δφz. Labels are descriptive only, "
            "as in the thesis. All region formers' rows are in <code>region_purity.csv</code>.</p>"
            + table_html(view, formats=pct, left=["name", "label"])
        )

    rep.sections.append(("regions", "Section 8.1 — what the regions contain", body))


def compute_report(exp: Experiment, settings: ReportSettings | None = None) -> Report:
    """All tables, figures, claims and section bodies for the grids present in ``exp``."""
    s = settings or ReportSettings()
    rep = Report()
    wmse = with_run_info(weighted_probe_errors(exp.probes), exp.runs)
    if wmse.empty:
        raise DataError("the experiment folders hold no probe records; nothing to report")
    rep.overview = _overview(exp)
    rep.provenance = report_provenance(exp)
    present = exp.grids
    builders = {
        "fig8_2": _fig8_2,
        "table8_1": _table8_1,
        "table8_2": _table8_2,
        "strategies": _strategies,
    }
    _regions(rep, exp)
    for grid in present:
        if grid in builders:
            builders[grid](rep, exp, wmse, s)
        else:
            _custom(rep, exp, wmse, grid)
    for grid, content in GRID_CONTENT.items():
        if grid not in present:
            rep.missing.append(grid)
            rep.claims.append(Claim(content, f"grid {grid} was not run", "—", "—", MISSING))
    return rep


# ------------------------------------------------------------------ HTML and files


def _summary_html(rep: Report) -> str:
    counts = {
        v: sum(c.verdict == v for c in rep.claims)
        for v in (REPRODUCED, DIFFERS, MISSING, UNTESTABLE)
    }
    cards = (
        "<div class='cards'>"
        f"<div class='card ok'><b>{counts[REPRODUCED]}</b>claims reproduced</div>"
        f"<div class='card bad'><b>{counts[DIFFERS]}</b>claims differ</div>"
        f"<div class='card miss'><b>{counts[MISSING]}</b>grids missing</div>"
        + (
            f"<div class='card'><b>{counts[UNTESTABLE]}</b>claims untestable</div>"
            if counts[UNTESTABLE]
            else ""
        )
        + "</div>"
    )
    claims = pd.DataFrame(
        [
            dict(
                where=esc(c.where),
                claim=esc(c.claim),
                thesis=esc(c.thesis),
                ours=esc(c.ours),
                verdict=badge(c.verdict),
            )
            for c in rep.claims
        ]
    )
    missing = ""
    if rep.missing:
        items = "".join(
            f"<li><code>{esc(g)}</code>: {esc(GRID_CONTENT[g])}</li>" for g in rep.missing
        )
        missing = (
            "<p><b>Not in these experiment folders</b> (run the grid with <code>latentim "
            "explore --inputs MODELS --grid GRID --out EXP/GRID</code> and pass its folder "
            f"to the report too):</p><ul>{items}</ul>"
        )
    overview = table_html(rep.overview, left=["grid", "content", "folders"])
    return (
        cards
        + "<h3>Thesis claims beside ours</h3>"
        + (
            table_html(claims, left=["where", "claim", "thesis", "ours"], raw=list(claims.columns))
            if len(claims)
            else "<p>No claim could be checked.</p>"
        )
        + missing
        + "<h3>What was run</h3>"
        + overview
        + "<p class='note'>Absolute MSE values depend on the simulator, data and scaling, so the "
        "verdicts judge the thesis's claims (orderings, significance); its numbers stand beside "
        "ours for comparison. With fewer runs than the thesis, p-values are larger.</p>"
    )


def render_html(rep: Report, png: dict[str, bytes], sources: list[str]) -> str:
    """The report page from computed results and rendered figures."""
    body = [section("summary", "Summary", _summary_html(rep))]
    nav = [("summary", "Summary")]
    for anchor, title, make in rep.sections:
        body.append(section(anchor, title, make(png)))
        nav.append((anchor, title.split(" — ")[0]))
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    prov = rep.provenance
    made_by = "<code>latentim report</code>"
    if prov is not None:
        commit = f", commit <code>{esc(prov.git_commit)}</code>" if prov.git_commit else ""
        made_by = f"<code>latentim report</code> {esc(prov.package_version)}{commit}"
    footer = (
        f"Generated by {made_by} on {stamp} from "
        + ", ".join(f"<code>{esc(s)}</code>" for s in sources)
        + ". Tables as CSV in <code>tables/</code>, figures as PNG in <code>figures/</code>, "
        "provenance in <code>provenance.json</code>."
    )
    # The title says what the page is; whether the claims hold is the verdict cards' to say.
    return page(
        "LatentIM — Chapter 8, rerun",
        "Sener's thesis, Chapter 8: its figures, tables and statistical tests recomputed from "
        "our runs, each claim set beside our measurement",
        nav,
        "".join(body),
        footer,
        provenance_html(prov) if prov is not None else "",
    )


def build_report(
    experiment_dirs: list[Path],
    out_dir: Path,
    settings: ReportSettings | None = None,
    sensitivity: SensitivityResult | None = None,
    iac_dir: Path | None = None,
) -> Path:
    """Load the experiment folders, compute everything, write the report; return the HTML path.

    Writes ``out_dir/index.html``, ``out_dir/tables/*.csv`` (including ``claims.csv``),
    ``out_dir/figures/*.png`` and ``out_dir/provenance.json`` (what made the report). Files
    are first written to a temporary folder beside ``out_dir`` and moved in at the end, so a
    failure leaves an earlier report intact. ``iac_dir`` (a folder of ``latentim
    iac-compare`` or ``iac-readings``) adds Chapter 5.
    """
    s = settings or ReportSettings()
    out_dir = check_output_path(out_dir)
    refuse_other_outputs(out_dir, "report")
    exp = load_experiments([Path(p) for p in experiment_dirs])
    rep = compute_report(exp, s)
    if iac_dir is not None:
        from latentim.iac.report_section import add_chapter5

        add_chapter5(rep, Path(iac_dir))
    if sensitivity is not None:  # "How robust is each claim?" (analysis/sensitivity.py)
        from latentim.analysis.sensitivity import add_to_report

        add_to_report(rep, sensitivity)
    png = {name: figure_png(fig, s.dpi) for name, fig in rep.figures.items()}
    html_text = render_html(rep, png, [str(p) for p in experiment_dirs])
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    with writer_lock(out_dir, f"--out {out_dir}"):
        remove_stale_staging(out_dir)
        owned = OwnedFiles(out_dir, "report")
        tmp = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        try:
            (tmp / "tables").mkdir()
            (tmp / "figures").mkdir()
            for name, df in rep.tables.items():
                df.to_csv(tmp / "tables" / f"{name}.csv", index=False)
            pd.DataFrame([c.__dict__ for c in rep.claims]).to_csv(
                tmp / "tables" / "claims.csv", index=False
            )
            for name, data in png.items():
                (tmp / "figures" / f"{name}.png").write_bytes(data)
            if rep.provenance is not None:
                (tmp / "provenance.json").write_text(
                    json.dumps(rep.provenance.to_dict(), indent=2) + "\n", encoding="utf-8"
                )
            (tmp / "index.html").write_text(html_text, encoding="utf-8")
            written = sorted(p.relative_to(tmp).as_posix() for p in tmp.rglob("*") if p.is_file())
            # only the files this command wrote before are replaced or removed; a user's
            # file in OUT (or in OUT/figures) stays, and one in the way is refused
            owned.install(tmp, written)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return out_dir / "index.html"
