"""Why the central claim fails (or holds): each Fig. 8.2 method under probes that do not
read the answer, beside the region-mean floor and the data set's (S, A) bound.

Thesis Section 8.2 probes each method by sending every point to the forward model of its
own region; Section 9.4 reads the result as the regions' merit. The probes of
:mod:`latentim.report.probe_decomposition` separate that: the same FMs on the same points,
routed by (S, A) alone, on the points they never trained on, and a constant per region.
The section's title and sentences are computed from the numbers: what they support and
what they rule out, never a cause they did not test. The two probes (thesis, routed)
differ only in which FM predicts each point, so a lead that the routed probe removes is a
lead of the routing; this is the one inference the title draws.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from latentim.contract import FIG8_2, TABLE8_2
from latentim.data.predictability import CHANNELS, MEAN_ROW
from latentim.report import ch8_figures
from latentim.report import probe_decomposition as pdc
from latentim.report.ch8_figures import METHOD_NAMES
from latentim.report.ch8_tables import TRIO
from latentim.report.claims import UNTESTABLE, Claim, verdict_for
from latentim.report.content import SectionContent
from latentim.report.html import esc, figure_html, table_html
from latentim.report.records import Experiment
from latentim.report.section import ReportContext
from latentim.report.sections.fig8_2 import _ranking_claims
from latentim.report.thesis import chapter8 as thesis_values

ANCHOR = "probes"
TITLE = "Probes — the thesis's probe beside probes that do not read the effect"
PREFIX = "Probes — "  # the page's navigation bar shows what comes before " — "
# The methods whose region label is computed from the point's own effect: EffectIM's GMM
# on E, LatentIM's GMM on the VAE of (S, A, E) (Sections 6.4-6.6).
EFFECT_READING = frozenset({"effect", "latent"})
WHERE_ROUTED = "Fig. 8.2(a), routed by (S, A)"
WHERE_UNSEEN = "Fig. 8.2(a), unseen points"
WHERE_BOUND = "Sec. 8.2, probe check"
BOUND_CLAIM = "Some method's thesis-probe error is below the (S, A) bound"
NO_TABLE = (
    f"The experiment folders hold no <code>{pdc.DECOMPOSITION_FILE}</code> (recorded by "
    "<code>latentim explore</code> since issue 22): only the thesis's probe is known here."
)


@dataclass(kw_only=True)
class ProbeDecomposition(SectionContent):
    """The section's numbers; ``absent`` is the one line shown when nothing was recorded."""

    title: str = ""  # computed from the numbers ("" = the section's own)
    absent: str = ""
    last_step: pd.DataFrame = field(default_factory=pd.DataFrame)  # summarise(): by method
    channels: pd.DataFrame = field(default_factory=pd.DataFrame)  # method x channel, + bound
    orders: dict[str, tuple[str, ...]] = field(default_factory=dict)  # probe -> methods
    bound: dict[str, float] = field(default_factory=dict)  # channel / "mean" -> bound
    routing: pd.DataFrame | None = None
    sentences: list[str] = field(default_factory=list)  # plain text
    table8_2: pd.DataFrame | None = None  # n_regions, method, probe, n, mean, ...
    claims: list[Claim] = field(default_factory=list)  # the probe claims (also untestable)

    def summary_claims(self) -> list[Claim]:
        # the thesis's Fig. 8.2(a) claims under the other probes; the bound check is not
        # a thesis claim, so it stays in the section (and the sensitivity panel)
        return [c for c in self.claims if c.where != WHERE_BOUND and c.verdict != UNTESTABLE]


# ------------------------------------------------------------------ claims


def _last_frame(summary: pd.DataFrame, probe: str) -> pd.DataFrame:
    rows = summary[(summary["probe"] == probe) & summary["mean"].notna()]
    return rows[["method", "mean"]].sort_values(["mean", "method"]).reset_index(drop=True)


def probe_claims(summary: pd.DataFrame | None, bound: float | None) -> list[Claim]:
    """Fig. 8.2(a)'s two claims under the routed probe and on unseen points, and the
    bound check; untestable (with why) when the decomposition or the bound is absent."""
    claims: list[Claim] = []
    for probe, where in (("routed", WHERE_ROUTED), ("unseen", WHERE_UNSEEN)):
        last = None if summary is None else _last_frame(summary, probe)
        if last is None or last.empty:
            every = pd.DataFrame({"method": list(thesis_values.FIG8_2_METHODS), "mean": np.nan})
            why = f"no {pdc.DECOMPOSITION_FILE}" if summary is None else f"no {probe} points"
            claims += [
                replace(c, where=where, ours=why, verdict=UNTESTABLE)
                for c in _ranking_claims(every)
            ]
        else:
            claims += [replace(c, where=where) for c in _ranking_claims(last)]
    thesis = None if summary is None else _last_frame(summary, "thesis")
    if thesis is None or thesis.empty or bound is None or not np.isfinite(bound):
        why = f"no {pdc.DECOMPOSITION_FILE}" if thesis is None else "no (S, A) bound"
        claims.append(Claim(WHERE_BOUND, BOUND_CLAIM, "— (the thesis gives no bound)", why,
                            UNTESTABLE))  # fmt: skip
    else:
        lowest = thesis.iloc[0]
        below = bool(lowest["mean"] < bound)
        ours = f"lowest {METHOD_NAMES[lowest['method']]} {lowest['mean']:.6f}; bound {bound:.6f}"
        claims.append(Claim(WHERE_BOUND, BOUND_CLAIM, "— (the thesis gives no bound)", ours,
                            verdict_for(below)))  # fmt: skip
    return claims


# ------------------------------------------------------------------ sentences


def _names(methods: Sequence[str]) -> str:
    names = [METHOD_NAMES[m] for m in methods]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _order_text(order: Sequence[str], values: Mapping[str, float]) -> str:
    return " < ".join(f"{METHOD_NAMES[m]} {values[m]:.4f}" for m in order)


def headline(orders: Mapping[str, Sequence[str]]) -> str:
    """What the title says (after :data:`PREFIX`), from who is best under the thesis's
    probe and routed by (S, A).

    >>> headline({"thesis": ("effect", "latent"), "routed": ("state", "effect")})
    "EffectIM's lead comes from routing by the effect: routed by (S, A), StateIM predicts best"
    >>> headline({"thesis": ("state", "latent"), "routed": ("state", "latent")})
    'StateIM predicts best under the thesis probe and routed by (S, A)'
    """
    thesis, routed = tuple(orders.get("thesis", ())), tuple(orders.get("routed", ()))
    if not thesis:
        return TITLE.removeprefix(PREFIX)
    best = METHOD_NAMES[thesis[0]]
    if not routed:
        return f"{best} predicts best under the thesis probe; no point was routed"
    if routed[0] == thesis[0]:
        return f"{best} predicts best under the thesis probe and routed by (S, A)"
    how = "routing by the effect" if thesis[0] in EFFECT_READING else "the thesis probe's routing"
    return (
        f"{best}'s lead comes from {how}: routed by (S, A), {METHOD_NAMES[routed[0]]} predicts best"
    )


def _bound_sentences(
    thesis: Mapping[str, float],
    routed: Mapping[str, float],
    unseen: Mapping[str, float],
    bound: float | None,
) -> list[str]:
    if bound is None or not np.isfinite(bound):
        return [
            f"The models folder holds no {pdc.PREDICTABILITY_FILE} (`latentim data "
            "predictability MODELS --out MODELS/predictability.csv`): no error can be set "
            "against what (S, A) can predict."
        ]
    out = []
    below = [m for m in ch8_figures.method_order(thesis) if thesis[m] < bound]
    if not below:
        best = min(thesis, key=lambda m: thesis[m])
        out.append(
            f"No method's thesis-probe error is below the data set's (S, A) bound of "
            f"{bound:.4f} (the lowest: {METHOD_NAMES[best]} {thesis[best]:.4f}), so the thesis "
            "probe's numbers do not by themselves show that it was told the answer."
        )
    else:
        told = [m for m in below if m in EFFECT_READING]
        other = [m for m in below if m not in EFFECT_READING]
        values = ", ".join(f"{METHOD_NAMES[m]} {thesis[m]:.4f}" for m in below)
        out.append(
            f"Under the thesis probe {values} {'is' if len(below) == 1 else 'are'} below the "
            f"data set's (S, A) bound of {bound:.4f}, the best out-of-fold error of the "
            "(S, A)-only models tried."
        )
        if told:
            out.append(
                f"{_names(told)}'s region labels are computed from each point's effect, so "
                "the thesis probe picks the model that predicts a point by knowing that "
                "point's effect; an error below the bound is what such a probe can reach and "
                "a model of (S, A) cannot."
            )
        if other:
            out.append(
                f"{_names(other)}'s labels come from (S, A) alone, so for "
                f"{'it' if len(other) == 1 else 'them'} the bound is not a floor: a better "
                "(S, A) model than those tried exists."
            )
        still = [m for m in told if np.isfinite(unseen.get(m, np.nan))]
        for m in still:
            v = unseen[m]
            if v < bound:
                out.append(
                    f"On the points its FMs never trained on, {METHOD_NAMES[m]} scores "
                    f"{v:.4f}, still below the bound: memorising its training points does "
                    "not explain why it is below."
                )
            else:
                out.append(
                    f"On the points its FMs never trained on, {METHOD_NAMES[m]} scores "
                    f"{v:.4f}, not below the bound: its advantage there is on points it "
                    "trained on."
                )
    routed_below = [m for m in ch8_figures.method_order(routed) if routed[m] < bound]
    if routed:
        if routed_below:
            out.append(
                f"Routed by (S, A), {_names(routed_below)} "
                f"{'is' if len(routed_below) == 1 else 'are'} below the bound too: the "
                "bound is an estimate from the models tried, and these FMs beat them."
            )
        else:
            out.append("Routed by (S, A), no method is below the bound, as none can be if the "
                       "bound is a floor.")  # fmt: skip
    return out


def _order_sentences(
    orders: Mapping[str, Sequence[str]], values: Mapping[str, Mapping[str, float]]
) -> list[str]:
    thesis, routed = orders.get("thesis", ()), orders.get("routed", ())
    out = [f"Last step, mean over runs. Thesis probe: {_order_text(thesis, values['thesis'])}."]
    if routed:
        if tuple(routed) == tuple(thesis):
            out.append(f"Routed by (S, A) the order is the same: "
                       f"{_order_text(routed, values['routed'])}.")  # fmt: skip
        else:
            moves = [
                f"{METHOD_NAMES[m]} {thesis.index(m) + 1} → {routed.index(m) + 1}"
                for m in thesis
                if m in routed and thesis.index(m) != routed.index(m)
            ]
            out.append(
                f"Routed by (S, A) the order changes: {_order_text(routed, values['routed'])} "
                f"(rank under the thesis probe → routed: {', '.join(moves)})."
            )
    unseen = orders.get("unseen", ())
    if unseen:
        same = "the thesis probe's order" if tuple(unseen) == tuple(thesis) else "another order"
        out.append(f"On unseen points ({same}): {_order_text(unseen, values['unseen'])}.")
    return out


def _channel_sentences(channels: pd.DataFrame, predictability: pd.DataFrame | None) -> list[str]:
    """Which channels carry most of the thesis-probe error, and how predictable they are."""
    shares = channels.pivot(index="method", columns="channel", values="thesis")[list(CHANNELS)]
    shares = shares.div(shares.sum(axis=1), axis=0)
    if shares.empty or shares.isna().all().all():
        return []
    ranked = list(shares.mean().sort_values(ascending=False).index)
    top: list[str] = []
    for ch in ranked:  # the fewest channels that carry at least half the error on average
        top.append(ch)
        if shares[top].sum(axis=1).mean() >= 0.5:
            break
    top.sort(key=list(CHANNELS).index)
    carried = shares[top].sum(axis=1)
    lo, hi = 100 * carried.min(), 100 * carried.max()
    span = f"{lo:.0f} %" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f} %"
    out = [f"{' and '.join(top)} carry {span} of the thesis-probe error (over the methods)."]
    if predictability is not None and {"ratio", "group", "channel"} <= set(predictability):
        rows = predictability[predictability["group"].astype(str) == "all"].set_index("channel")
        ratios = [f"{ch} {rows.loc[ch, 'ratio']:.2f}" for ch in top if ch in rows.index]
        if ratios:
            out.append(
                "The (S, A) bound as a share of the channel's variance (1: (S, A) predicts "
                f"nothing of it): {', '.join(ratios)}."
            )
    return out


def _floor_sentence(thesis: Mapping[str, float], floor: Mapping[str, float]) -> list[str]:
    both = [m for m in ch8_figures.method_order(thesis) if np.isfinite(floor.get(m, np.nan))]
    if not both:
        return []
    ratio = {m: thesis[m] / floor[m] for m in both if floor[m] > 0}
    above = [m for m in both if thesis[m] >= floor[m]]
    text = ", ".join(f"{METHOD_NAMES[m]} {r:.2f}" for m, r in ratio.items())
    if above:
        return [f"{_names(above)} {'does' if len(above) == 1 else 'do'} no better under the "
                f"thesis probe than {'its' if len(above) == 1 else 'their'} regions' mean "
                f"effect (thesis / floor: {text})."]  # fmt: skip
    return [f"Every method's FMs beat their regions' mean effect (thesis probe / region-mean "
            f"floor: {text})."]  # fmt: skip


def _routing_sentence(routing: pd.DataFrame | None) -> list[str]:
    if routing is None or routing.empty:
        return [f"The models folder holds no {pdc.ROUTING_FILE}: the (S, A) classifier's "
                "accuracy is not known here."]  # fmt: skip
    acc = routing["accuracy"].astype(float)
    kinds = sorted(
        {
            f"{c}, {int(f)}-fold"
            for c, f in zip(routing["classifier"], routing["folds"], strict=True)
        }
    )
    per = ", ".join(f"{k} {100 * a:.0f} %" for k, a in zip(routing["key"], acc, strict=True))
    return [
        f"The (S, A) classifier ({'; '.join(kinds)}, out of fold) sends {100 * acc.min():.0f}-"
        f"{100 * acc.max():.0f} % of the points to their own region ({per})."
    ]


# ------------------------------------------------------------------ computing


def _table8_2(exp: Experiment, per_run_all: pd.DataFrame) -> pd.DataFrame | None:
    ids = set(exp.grid_runs(TABLE8_2)["run_id"])
    sub = per_run_all[per_run_all["run_id"].isin(ids)]
    if sub.empty:
        return None
    last = pdc.last_steps(sub)
    return pdc.summarise(last, ["thesis", "routed"], by=("n_regions", "method"))


def compute(exp: Experiment, wmse: pd.DataFrame, models: Path | None = None) -> ProbeDecomposition:
    """The section from the experiment's records and, for the bound and the routing
    accuracy, ``models`` (default: the models folder the Fig. 8.2 runs explored)."""
    fig_runs = exp.grid_runs(FIG8_2)
    if models is None:
        models = pdc.models_folder(exp, set(fig_runs["source"].astype(str)))
    decomp = pdc.load_decomposition(exp)
    per_run_all = (
        None
        if decomp is None
        else pdc.with_methods(pdc.weighted_decomposition(decomp, wmse), exp.runs)
    )
    per_run = (
        None
        if per_run_all is None
        else per_run_all[per_run_all["run_id"].isin(set(fig_runs["run_id"]))]
    )
    predictability = pdc.load_predictability(models)
    bound = pdc.bounds(predictability)
    if per_run is None or per_run.empty:
        return ProbeDecomposition(absent=NO_TABLE, bound=bound,
                                  claims=probe_claims(None, bound.get(MEAN_ROW)))  # fmt: skip
    last = pdc.last_steps(per_run)
    summary = pdc.summarise(last, list(pdc.PROBES))
    summary = summary.assign(bound=bound.get(MEAN_ROW, np.nan))
    channel_cols = [f"{p}_{c}" for p in ("thesis", "routed", "floor") for c in CHANNELS]
    ch_long = pdc.summarise(last, channel_cols)
    split = ch_long["probe"].str.rsplit("_", n=1, expand=True)
    ch_long = ch_long.assign(probe=split[0], channel=split[1])
    channels = ch_long.pivot_table(index=["method", "channel"], columns="probe", values="mean",
                                   sort=False).reset_index()  # fmt: skip
    channels.columns.name = None
    channels = channels.assign(bound=channels["channel"].map(bound).astype(float))
    orders = {p: pdc.method_order_by(summary, p) for p in pdc.PROBES}
    values = {p: pdc.means(summary, p) for p in pdc.PROBES}
    finite = {p: {m: v for m, v in values[p].items() if np.isfinite(v)} for p in pdc.PROBES}
    routing = pdc.load_routing(models)
    sentences = [
        *_order_sentences(orders, values),
        *_bound_sentences(
            finite["thesis"], finite["routed"], finite["unseen"], bound.get(MEAN_ROW)
        ),
        *_channel_sentences(channels, predictability),
        *_floor_sentence(finite["thesis"], finite["floor"]),
        *_routing_sentence(routing),
    ]
    over = pdc.summarise(per_run[per_run["step"] >= 0], ["thesis", "routed"],
                         by=("method", "step"))  # fmt: skip
    t82 = _table8_2(exp, per_run_all) if per_run_all is not None else None
    tables = {"probes_last_step": summary, "probes_channels": channels,
              "probes_over_steps": over}  # fmt: skip
    if t82 is not None:
        tables["probes_table8_2"] = t82
    return ProbeDecomposition(
        tables=tables,
        figures={"probes_over_steps": ch8_figures.probes_over_steps(over, bound.get(MEAN_ROW))},
        title=PREFIX + headline(orders),
        last_step=summary,
        channels=channels,
        orders=orders,
        bound=bound,
        routing=routing,
        sentences=sentences,
        table8_2=t82,
        claims=probe_claims(summary, bound.get(MEAN_ROW)),
    )


# ------------------------------------------------------------------ rendering


def _cell(row: pd.Series) -> str:
    if not np.isfinite(row["mean"]):
        return "—"
    text = f"{row['mean']:.6f}"
    if np.isfinite(row["ci_low"]):
        text += f" [{row['ci_low']:.6f}, {row['ci_high']:.6f}]"
    return text


def _last_step_view(content: ProbeDecomposition) -> pd.DataFrame:
    s = content.last_step
    rows = []
    for m in ch8_figures.method_order(s["method"]):
        mine = s[s["method"] == m].set_index("probe")
        entry = {"method": METHOD_NAMES[m], "runs": int(mine["n"].max())}
        for p in pdc.PROBES:
            entry[pdc.PROBE_NAMES[p]] = _cell(mine.loc[p]) if p in mine.index else "—"
        b = content.bound.get(MEAN_ROW)
        entry["(S, A) bound"] = f"{b:.6f}" if b is not None and np.isfinite(b) else "—"
        rows.append(entry)
    order = {"method": "order, lowest first", "runs": ""}
    for p in pdc.PROBES:
        order[pdc.PROBE_NAMES[p]] = " < ".join(
            METHOD_NAMES[m].removesuffix("IM") for m in content.orders.get(p, ())
        )
    order["(S, A) bound"] = ""
    return pd.DataFrame([*rows, order])


def _channels_view(content: ProbeDecomposition) -> pd.DataFrame:
    c = content.channels
    rows = []
    for m in ch8_figures.method_order(c["method"]):
        mine = c[c["method"] == m].set_index("channel")
        for probe in ("thesis", "routed", "floor"):
            if probe not in mine:
                continue
            rows.append({"method": METHOD_NAMES[m], "probe": pdc.PROBE_NAMES[probe],
                         **{ch: mine.loc[ch, probe] for ch in CHANNELS}})  # fmt: skip
    rows.append({"method": "data set", "probe": "(S, A) bound",
                 **{ch: content.bound.get(ch, np.nan) for ch in CHANNELS}})  # fmt: skip
    return pd.DataFrame(rows)


def _table8_2_view(t82: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for k, sub in t82.groupby("n_regions", sort=True):
        entry: dict[str, object] = {"clusters": int(k)}
        routed = {}
        for m in TRIO:
            mine = sub[sub["method"] == m].set_index("probe")
            if mine.empty:
                continue
            thesis_v, routed_v = mine.loc["thesis", "mean"], mine.loc["routed", "mean"]
            entry[f"{METHOD_NAMES[m]} thesis / routed"] = f"{thesis_v:.6f} / {routed_v:.6f}"
            if np.isfinite(routed_v):
                routed[m] = float(routed_v)
        entry["routed order"] = " < ".join(
            METHOD_NAMES[m].removesuffix("IM") for m in sorted(routed, key=lambda m: routed[m])
        )
        rows.append(entry)
    return pd.DataFrame(rows)


def render(content: ProbeDecomposition, png: Mapping[str, bytes]) -> str:
    """The section's HTML: the one line when nothing was recorded, else tables, figure,
    sentences."""
    if content.absent:
        return f"<p>{content.absent}</p>"
    out = [
        "<p>Each method's weighted MSE under four probes (last step, mean over runs, 95 % "
        "t-interval where runs differ): the <b>thesis probe</b> sends each point to its own "
        "region's FM; <b>routed by (S, A)</b> sends it to the FM of the region an out-of-fold "
        "classifier predicts from (S, A) alone; <b>unseen points</b> is the thesis probe on "
        "the points the FM never trained on; the <b>region-mean floor</b> predicts each "
        "region's mean effect. The <b>(S, A) bound</b> is the best out-of-fold error of any "
        "(S, A)-only model tried on this data set.</p>",
        "<ul>" + "".join(f"<li>{esc(s)}</li>" for s in content.sentences) + "</ul>",
        table_html(_last_step_view(content), left=["method"]),
    ]
    if "probes_over_steps" in png:
        out.append(figure_html(
            png["probes_over_steps"],
            "Weighted MSE per probe step, mean over runs: the thesis probe solid, routed by "
            "(S, A) dashed; dotted: the data set's (S, A) bound.",
        ))  # fmt: skip
    out.append("<h3>Per channel, last step</h3>")
    out.append(table_html(_channels_view(content), left=["method", "probe"]))
    if content.routing is not None:
        out.append("<h3>Routing accuracy</h3>")
        out.append(table_html(content.routing, left=["key", "classifier"]))
    if content.table8_2 is not None:
        out.append("<h3>Table 8.2 under the (S, A)-routed probe</h3>")
        out.append(table_html(_table8_2_view(content.table8_2), left=["routed order"]))
    return "".join(out)


class ProbeDecompositionSection:
    """The section, when the runs hold grid ``fig8_2`` (one line if nothing was recorded)."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return FIG8_2 in context.experiment.grids

    def compute(self, context: ReportContext) -> ProbeDecomposition:
        return compute(context.experiment, context.wmse)

    def render(self, content: ProbeDecomposition, png: Mapping[str, bytes]) -> str:
        return render(content, png)
