"""Chapter 5's section: Figures 5.2-5.5 and the thesis's claims beside ours, as HTML."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from latentim.config.report import DEFAULT_DPI
from latentim.report.chapter5 import (
    ALPHA,
    ANCHOR,
    FIGURE_CAPTIONS,
    NEAR_THRESHOLD,
    TITLE,
    Chapter5Content,
    compute_chapter5,
    load_chapter5,
    near_border,
)
from latentim.report.claims import DIFFERS, MISSING, REPRODUCED, UNTESTABLE, Claim, count_verdicts
from latentim.report.html import (
    badge,
    claims_table,
    esc,
    figure_grid,
    figure_html,
    figure_png,
    fmt_p,
    section,
    table_html,
)
from latentim.report.section import ReportContext
from latentim.report.thesis import chapter5 as thesis_values


def _parameters_table(cfg: dict[str, Any], n_seeds: dict[str, int]) -> str:
    rows = [
        dict(parameter=k, thesis=str(v), ours=str(cfg[k]))
        for k, v in thesis_values.PARAMETERS.items()
    ]
    seeds = ", ".join(f"{m}: {k}" for m, k in n_seeds.items())
    n_runs = thesis_values.N_RUNS
    rows.append(
        dict(
            parameter="runs per method",
            thesis="not stated" if n_runs is None else str(n_runs),
            ours=seeds,
        )
    )
    playground = cfg["playground"]
    reverse, keep = thesis_values.FREQUENCY_THRESHOLDS
    rows.append(
        dict(
            parameter="f bands (reverse below, keep from)",
            thesis=f"{reverse:g}, {keep:g}",
            ours=f"{playground['reverse_below']:g}, {playground['keep_from']:g}",
        )
    )
    rows.append(
        dict(
            parameter="A1/A2 border (x)",
            thesis=f"{thesis_values.A1_A2_BORDER:g}",
            ours=f"{playground['sticky_area']['x_max']:g}",
        )
    )
    rows.append(
        dict(
            parameter="pe_aggregate (PE split rule)",
            thesis="5.2.2, see below",
            ours=cfg["pe_aggregate"],
        )
    )
    return table_html(pd.DataFrame(rows), left=["parameter", "thesis", "ours"])


TREES_CAPTION = FIGURE_CAPTIONS["fig5_2_tree"]


def _verdict_matrix(per_reading: dict[str, list[Claim]]) -> str:
    names = list(per_reading)
    first = per_reading[names[0]]
    rows = []
    for i, c in enumerate(first):
        row = {"where": esc(c.where), "claim": esc(c.claim)}
        for name in names:
            other = per_reading[name]
            row[name] = badge(other[i].verdict) if i < len(other) else "—"
        rows.append(row)
    df = pd.DataFrame(rows)
    return table_html(df, left=["where", "claim"], raw=list(df.columns), stacked=True)


def _body(content: Chapter5Content, png: Mapping[str, bytes]) -> str:
    """The section's inner HTML; ``png`` holds the report's rendered figures (readings)."""
    ch5 = content.folder
    summary = ch5.summary
    counts = count_verdicts(content.claims, (REPRODUCED, DIFFERS, UNTESTABLE, MISSING))
    size = summary["config"]["playground"]["size"]
    out = [
        f"<p>From <code>{esc(ch5.source)}</code>: PE-IAC (split by potential error) against "
        f"V-IAC (split by variance, Oudeyer et al.) in the {size:g}×{size:g} playground, "
        "Section 5.3. " + ", ".join(f"{badge(v)} {k}" for v, k in counts.items() if k) + ".</p>",
        "<h3>Thesis claims beside ours</h3>",
        claims_table(content.claims),
        "<p class='note'>Verdicts: one-sided Mann-Whitney U over seeds at α = "
        f"{ALPHA:g} where a claim compares the methods (untestable when so few seeds cannot "
        f"reach α); an f cut counts as at a band edge within {NEAR_THRESHOLD}, a cut as "
        f"near an area border within {near_border(summary['config']):.2f} (half the spacing "
        'of the candidate cuts); "trees cut on f" means more than half of them. '
        "The thesis gives no numbers for these claims (its figures are lost), so "
        "the verdicts judge the claims, not values. Why each choice: docs/iac.md.</p>",
        "<h3>Parameters</h3>",
        _parameters_table(summary["config"], summary["n_seeds"]),
        "<h3>Test error (Figure 5.5)</h3>",
        table_html(
            content.test_error,
            formats={c: fmt_p for c in ("p (two-sided)", "p (PE < V)")},
        ),
    ]
    trees: list[str] = []
    for stem, data in ch5.figures.items():
        shown = png.get(stem, data)  # the report's copy (figures/STEM.png) links to its file
        if stem.startswith("fig5_2_tree"):
            ours = stem.removeprefix("fig5_2_tree_").replace("_", ", ")
            trees.append(figure_html(shown, f"Figure 5.2, ours: {ours}."))
            continue
        if trees:  # the trees two by two, under the caption they share
            out.append(figure_grid(trees) + f"<p class='note'>{esc(TREES_CAPTION)}</p>")
            trees = []
        out.append(figure_html(shown, FIGURE_CAPTIONS.get(stem, stem)))
    if trees:
        out.append(figure_grid(trees) + f"<p class='note'>{esc(TREES_CAPTION)}</p>")
    missing = [k for k in FIGURE_CAPTIONS if not any(f.startswith(k) for f in ch5.figures)]
    if missing:
        out.append(
            "<p class='note'>Not in the folder: "
            + ", ".join(f"<code>{esc(m)}</code>" for m in missing)
            + " (rerun <code>latentim iac-compare</code> on it).</p>"
        )
    if content.readings is not None:
        out.append("<h3>The three readings of PE-IAC's split rule (5.2.2)</h3>")
        out.append(
            '<p>5.2.2 defines pe<sub>j,i</sub> as "the sum of the errors of each child region '
            "is divided into the length of the exemplar set, and the minimum of these two "
            'values is taken", and sums up: "the pair with the lowest total potential '
            "error is selected\". <code>min_child_mean</code>: min of each child's mean error; "
            "<code>min_child</code>: min of the children's error sums divided by the parent's "
            "size; <code>sum_children</code>: both children's errors summed. The main results "
            f"above use <code>{esc(summary['config']['pe_aggregate'])}</code>; why it is the "
            "default: docs/iac.md.</p>"
        )
        out.append(table_html(content.readings, left=["reading", "where they fall"]))
        if "ch5_readings" in png:
            out.append(
                figure_html(
                    png["ch5_readings"],
                    "PE-IAC under each reading: (a) test error (V-IAC does not depend on the "
                    "reading); (b) the f value of every cut on f.",
                )
            )
        out.append("<h4>Verdicts under each reading</h4>")
        out.append(_verdict_matrix(content.reading_claims))
    return "".join(out)


class Chapter5Section:
    """Chapter 5's section (first on the page), when the report is given an IAC folder."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return context.iac_dir is not None

    def compute(self, context: ReportContext) -> Chapter5Content:
        assert context.iac_dir is not None  # applies() holds
        return compute_chapter5(load_chapter5(context.iac_dir))

    def render(self, content: Chapter5Content, png: Mapping[str, bytes]) -> str:
        return _body(content, png)


def standalone_html(iac_dir: Path, dpi: int = DEFAULT_DPI) -> str:
    """Chapter 5's ``<section>`` alone, figures embedded, from an IAC results folder."""
    content = compute_chapter5(load_chapter5(iac_dir))
    png = {name: figure_png(fig, dpi) for name, fig in content.figures.items()}
    return section(ANCHOR, TITLE, _body(content, png))
