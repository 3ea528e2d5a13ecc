"""The sensitivity section: Chapter 8's claims across variants, as one table, one figure
and one summary line (HTML and markdown), from a :class:`~latentim.report.sensitivity.
SensitivityResult` (computed by :func:`latentim.report.sensitivity.compute_sensitivity`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from latentim.report.ch8_figures import METHOD_COLOURS, METHOD_NAMES, method_order
from latentim.report.content import SectionContent
from latentim.report.html import badge, esc, figure_html, fmt_p, table_html
from latentim.report.section import ReportContext

if TYPE_CHECKING:
    from latentim.report.sensitivity import SensitivityResult, VariantResult

TITLE = "How robust is each claim?"
ANCHOR = "sensitivity"
HOLDS, FAILS, DEPENDS = "holds in every variant", "fails in every variant", "depends on the variant"
NOT_EVERYWHERE, NOWHERE = "not testable in every variant", "untestable in every variant"
CI_LEVEL = 0.95


def _order_text(r: VariantResult) -> str:
    return " < ".join(METHOD_NAMES.get(m, m) for m in r.order)


def _p(p: float) -> str:
    """'p = 0.012', or 'p < 1e-16' below double precision."""
    text = fmt_p(p)
    return f"p < {text[1:]}" if text.startswith("<") else f"p = {text}"


def _diff_text(r: VariantResult) -> str:
    if not np.isfinite(r.diff_latent_effect):
        return "—"
    test = {"tukey": "Tukey", "games-howell": "Games-Howell"}.get(r.posthoc, r.posthoc)
    return f"{r.diff_latent_effect:+.6f} ({test} {_p(r.p_latent_effect)})"


def _kruskal_text(r: VariantResult) -> str:
    if not r.kruskal_steps:
        return "—"
    return f"H({r.kruskal_df}) = {r.kruskal_h:.2f}, {_p(r.kruskal_p)} on {r.kruskal_steps}"


def _runs_text(r: VariantResult) -> str:
    lo, hi = int(r.final["n"].min()), int(r.final["n"].max())
    return str(lo) if lo == hi else f"{lo}-{hi}"


def _probe_order_text(probe: str) -> Callable[[VariantResult], str]:
    def text(r: VariantResult) -> str:
        order = r.probe_orders.get(probe, ())
        if not order:
            return "not recorded" if not r.probes_recorded else "—"
        return " < ".join(METHOD_NAMES.get(m, m) for m in order)

    return text


def _bound_text(r: VariantResult) -> str:
    if not np.isfinite(r.bound):
        return "not recorded"
    lowest = r.final.iloc[0] if len(r.final) else None
    best = "" if lowest is None else f"; lowest thesis probe {lowest['mean']:.4f}"
    return f"{r.bound:.4f}{best}"


def _world_text(name: str) -> Callable[[VariantResult], str]:
    return lambda r: r.world.get(name, "not recorded")


def measurements(result: SensitivityResult) -> pd.DataFrame:
    """The table's measurement rows as plain text: one row per quantity, a column per variant.

    The world each variant was collected in comes first (its rotation reading and physics),
    then its numbers."""
    from latentim.report.sensitivity import WORLD_SETTINGS

    rows: dict[str, Callable[[VariantResult], str]] = {
        label: _world_text(name) for name, label in WORLD_SETTINGS
    }
    rows.update({
        "runs per method": _runs_text,
        "last-step order (weighted MSE)": _order_text,
        "last-step order, routed by (S, A)": _probe_order_text("routed"),
        "last-step order, unseen points": _probe_order_text("unseen"),
        "(S, A) bound (weighted MSE)": _bound_text,
        "LatentIM − EffectIM, last probe": _diff_text,
        "kinds of the latent regions (R1, R2, ...)": lambda r: ", ".join(r.kinds) or "—",
        "Kruskal-Wallis over the regions' LP": _kruskal_text,
    })  # fmt: skip
    return pd.DataFrame(
        [{"": label, **{r.name: fn(r) for r in result.variants}} for label, fn in rows.items()]
    )


def summary_line(result: SensitivityResult) -> str:
    """'Holds in every variant: ...; depends on the variant: ...' in plain text."""
    names = [r.name for r in result.variants]
    parts = []
    for across in (HOLDS, DEPENDS, FAILS, NOT_EVERYWHERE, NOWHERE):
        rows = result.claims[result.claims["across"] == across]
        if rows.empty:
            continue
        items = []
        for row in rows.to_dict("records"):
            text = f"{row['where']}: {row['claim']}"
            if across in (DEPENDS, NOT_EVERYWHERE):
                by_verdict: dict[str, list[str]] = {}
                for n in names:
                    by_verdict.setdefault(row[n], []).append(n)
                text += " (" + "; ".join(f"{v} in {', '.join(ns)}" for v, ns in
                                         by_verdict.items()) + ")"  # fmt: skip
            items.append(text)
        parts.append(f"{across[0].upper()}{across[1:]} ({len(items)}): " + "; ".join(items) + ".")
    return " ".join(parts)


def sensitivity_figure(result: SensitivityResult) -> Figure:
    """Each variant's last-step weighted MSE per method: mean with its 95 % interval."""
    n = len(result.variants)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    methods = method_order(m for r in result.variants for m in r.order)
    fig = Figure(figsize=(max(3.2 * cols, 5.0), 3.3 * rows + 0.5), layout="constrained")
    for i, r in enumerate(result.variants):
        ax = fig.add_subplot(rows, cols, i + 1)
        final = r.final.set_index("method")
        for x, m in enumerate(methods):
            if m not in final.index:
                continue
            row = final.loc[m]
            err = np.array([[row["mean"] - row["ci_low"]], [row["ci_high"] - row["mean"]]])
            ax.errorbar([x], [row["mean"]], yerr=np.nan_to_num(err), fmt="o", ms=6, capsize=4,
                        color=METHOD_COLOURS[m], label=METHOD_NAMES[m])  # fmt: skip
        ax.set_xticks(range(len(methods)))
        ax.set_xticklabels([METHOD_NAMES[m].removesuffix("IM") for m in methods], fontsize=8.5)
        ax.set_xlim(-0.6, len(methods) - 0.4)
        ax.set_title(f"{r.name} (N = {_runs_text(r)})", fontsize=10.5)
        ax.grid(True, axis="y", alpha=0.3, linewidth=0.6)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
        if i % cols == 0:
            ax.set_ylabel("last-step weighted MSE")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    fig.suptitle(
        f"Fig. 8.2's last step in each variant: mean and {100 * CI_LEVEL:.0f}% interval over runs",
        fontsize=11.5,
    )
    return fig


def _verdict_cell(verdict: str, ours: str) -> str:
    return f'<span title="{esc(ours)}">{badge(verdict)}</span>'


def section_html(result: SensitivityResult, png: bytes) -> str:
    """The section's body: what it is, the summary line, the table, the figure."""
    names = [r.name for r in result.variants]
    meas = measurements(result)
    rows = [{"": f"<b>{esc(row[''])}</b>", **{n: esc(row[n]) for n in names}, "across": ""}
            for _, row in meas.iterrows()]  # fmt: skip
    ours = {(c.where, c.claim, r.name): c.ours for r in result.variants for c in r.claims}
    for row in result.claims.to_dict("records"):
        key = (row["where"], row["claim"])
        rows.append({
            "": f"{esc(key[0])}: {esc(key[1])}<br><span class='th'>thesis: "
                f"{esc(row['thesis'])}</span>",
            **{n: _verdict_cell(row[n], ours.get((*key, n), "")) for n in names},
            "across": f"<b>{esc(row['across'])}</b>",
        })  # fmt: skip
    view = pd.DataFrame(rows)
    described = "".join(
        f"<li><b>{esc(r.name)}</b>: {esc(r.description or '—')}</li>" for r in result.variants
    )
    return (
        "<p>The conclusions of Sections 8.1-8.3 rest on choices the thesis leaves open. Each "
        "variant below changes one of them and is run end to end (collect, fit, the Fig. 8.2 "
        "grid); every number is what that variant's own report computes. A claim "
        "<i>holds in every variant</i> only if it is reproduced in each; one that is reproduced "
        "in some and differs in others <i>depends on the variant</i>.</p>"
        f"<ul>{described}</ul>"
        f"<p><b>{esc(summary_line(result))}</b></p>"
        + table_html(view, left=["", *names, "across"], raw=list(view.columns))
        + "<p class='note'>Last-step order: each run's last probe, mean over runs. LatentIM − "
        "EffectIM: difference of those means with the post-hoc p of Fig. 8.2(b) (Tukey or "
        "Games-Howell by Levene's test). Kinds: the descriptive labels of Section 8.1 "
        "(<code>regions.parquet</code> of the models folder). Hover a verdict for our "
        "measurement.</p>"
        + figure_html(
            png,
            f"Last-step weighted MSE per method in each variant, mean and "
            f"{100 * CI_LEVEL:.0f}% t-interval over runs. Compare orders within a panel; "
            "absolute values depend on the data set.",
        )
    )


def _md_cell(text: object) -> str:
    # markdown passes HTML through: escape it (a variant's description is the user's text)
    return esc(text).replace("|", "\\|").replace("\n", " ")


def sensitivity_markdown(result: SensitivityResult) -> str:
    """The table as GitHub markdown (for docs/results.md), with the summary line."""
    names = [r.name for r in result.variants]
    meas = measurements(result)
    lines = [
        f"| | {' | '.join(_md_cell(n) for n in names)} | across variants |",
        "|---" * (len(names) + 2) + "|",
    ]
    for _, row in meas.iterrows():
        lines.append(f"| {_md_cell(row[''])} | " + " | ".join(_md_cell(row[n]) for n in names)
                     + " | |")  # fmt: skip
    for row in result.claims.to_dict("records"):
        lines.append(
            f"| {_md_cell(row['where'])}: {_md_cell(row['claim'])} "
            f"(thesis: {_md_cell(row['thesis'])}) | "
            + " | ".join(_md_cell(row[n]) for n in names)
            + f" | **{_md_cell(row['across'])}** |"
        )
    variants = "\n".join(
        f"* **{_md_cell(r.name)}**: {_md_cell(r.description or '—')}" for r in result.variants
    )
    return (
        f"### {TITLE}\n\n{variants}\n\n"
        + "\n".join(lines)
        + f"\n\n{_md_cell(summary_line(result))}\n"
    )


def tables(result: SensitivityResult) -> dict[str, pd.DataFrame]:
    """The CSV tables: the section's table, the claims, every variant's last-step means."""
    final = pd.concat([r.final.assign(variant=r.name) for r in result.variants], ignore_index=True)
    return {
        "sensitivity": measurements(result),
        "sensitivity_claims": result.claims,
        "sensitivity_final_mse": final[["variant", *[c for c in final.columns if c != "variant"]]],
    }


@dataclass(kw_only=True)
class SensitivityContent(SectionContent):
    """The section inside a report: the result, its table(s) and its figure."""

    result: SensitivityResult


class SensitivitySection:
    """The variants' section, when the report is given a sensitivity result."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return context.sensitivity is not None

    def compute(self, context: ReportContext) -> SensitivityContent:
        result = context.sensitivity
        assert result is not None  # applies() holds
        return SensitivityContent(
            tables=tables(result), figures={ANCHOR: sensitivity_figure(result)}, result=result
        )

    def render(self, content: SensitivityContent, png: Mapping[str, bytes]) -> str:
        return section_html(content.result, png[ANCHOR])
