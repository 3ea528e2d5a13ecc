"""Other teachers on LatentIM's regions (issue 20, docs/teachers.md): IME, FC and SGS beside
EXP3, EXP3.S (Graves et al. 2017) and the absolute-learning-progress choosers of ALP-GMM
(Portelas et al. 2019), compared on the weighted MSE and on where they spend their steps.

Not one of the thesis's analyses: grid ``teachers`` (N = 20 each at paper scale, 400
steps). The error is Section 8.2's weighted MSE under the thesis's probe and, where the
experiment recorded it (``probe_decomposition.parquet``), under the (S, A)-routed probe;
the last-step test is the chapter's (one-way ANOVA, then Tukey HSD or Games-Howell by
Levene's test, Section 8.2), with Kruskal-Wallis beside it. Where the steps go is each
teacher's share of exploration steps per region (LatentIM's five regions are the thesis's
five kinds of interaction, Section 8.1), and Figure 8.4's mean LP per region, drawn for
every teacher.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from latentim.config.report import ReportConfig
from latentim.contract import TEACHERS_GRID, TEACHERS_STRATEGIES
from latentim.report import ch8_development, ch8_figures, ch8_tables
from latentim.report import probe_decomposition as pdc
from latentim.report.cells import mse_text, percent_text
from latentim.report.content import SectionContent
from latentim.report.html import UndefinedNotes, esc, figure_html, fmt_p, table_html
from latentim.report.records import Experiment, region_labels
from latentim.report.section import ReportContext
from latentim.statistics import compare_groups, kruskal_wallis, t_interval

GRID = TEACHERS_GRID
ANCHOR = "teachers"
TITLE = "Other teachers on LatentIM's regions: bandits and absolute learning progress"
CI_LEVEL = 0.95
# The probes compared at the last step: the thesis's (Section 8.2) and the (S, A)-routed.
PROBE_COLUMNS = {"thesis": "wmse", "routed": "routed"}
SOURCES = {
    "ime": "thesis, Section 6.6",
    "fc": "thesis, Section 8.4.3",
    "sgs": "thesis, Section 8.4.3",
    "exp3": "Graves et al. 2017",
    "exp3s": "Graves et al. 2017",
    "alp_greedy": "Portelas et al. 2019 (reward), IME's rule",
    "alp_prop": "Portelas et al. 2019",
    "riac": "Baranes & Oudeyer 2009; regions online over (S, A)",
    "viac": "thesis Ch. 5's split; regions online over (S, A)",
    "peiac": "thesis Ch. 5's split; regions online over (S, A)",
    "alp_gmm": "Portelas et al. 2019; regions online over (S, A)",
}


@dataclass(kw_only=True)
class Teachers(SectionContent):
    """The teachers' errors over steps, their last-step tests and where their steps go."""

    order: list[str]  # the strategies, in the grid's order
    last_step: pd.DataFrame  # probe, strategy, n, mean, std, ci_low, ci_high
    tests: pd.DataFrame  # one row per probe: ANOVA, Levene, post-hoc, Kruskal-Wallis
    pairs: pd.DataFrame  # probe + statistics.posthoc_pairs' columns
    spending: pd.DataFrame  # strategy, region, label, share, std (over runs)
    step: int  # the last probe step
    lp_figures: list[tuple[str, str]] = field(default_factory=list)  # (figure, strategy)


def strategy_order(strategies: Sequence[str]) -> list[str]:
    """The grid's strategies first, in its order; any other after, sorted.

    >>> strategy_order(["exp3", "mine", "ime"])
    ['ime', 'exp3', 'mine']
    """
    present = set(strategies)
    return [s for s in TEACHERS_STRATEGIES if s in present] + sorted(
        present - set(TEACHERS_STRATEGIES)
    )


def last_step_table(final: pd.DataFrame, value: str, order: list[str]) -> pd.DataFrame:
    """n, mean, std and the 95 % t-interval of ``value`` at the last step per strategy."""
    stats = final.groupby("strategy")[value].agg(n="count", mean="mean", std="std")
    stats = stats.reindex(order).reset_index()
    low, high = t_interval(stats["mean"], stats["std"], stats["n"], CI_LEVEL)
    return stats.assign(ci_low=low, ci_high=high)


def group_tests(
    final: pd.DataFrame, value: str, order: list[str], levene_alpha: float
) -> tuple[dict[str, object], pd.DataFrame]:
    """The chapter's test over the strategies (ANOVA, Levene, Tukey or Games-Howell) and
    Kruskal-Wallis beside it: one row, and the post-hoc pairs."""
    rows = final.dropna(subset=[value])
    cmp = compare_groups(rows, value, "strategy", order, "auto", levene_alpha)
    kw = kruskal_wallis([rows.loc[rows["strategy"] == s, value].to_numpy() for s in order])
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


def step_shares(steps: pd.DataFrame, runs: pd.DataFrame, labels: dict[int, str]) -> pd.DataFrame:
    """Each strategy's share of exploration steps per region: per run, then mean and std
    over its runs (bootstrapping, which visits every region alike, left out).

    >>> steps = pd.DataFrame({"run_id": [0, 0, 0, 0], "step": [0, 0, 1, 1],
    ...     "region": [0, 1, 0, 1], "chosen": [True, False, True, False]})
    >>> runs = pd.DataFrame({"run_id": [0], "strategy": ["ime"]})
    >>> step_shares(steps, runs, {0: "R1", 1: "R2"})[["label", "share"]].to_numpy().tolist()
    [['R1', 1.0], ['R2', 0.0]]
    """
    explore = steps[(steps["step"] >= 0) & steps["run_id"].isin(runs["run_id"])]
    counts = explore.groupby(["run_id", "region"])["chosen"].sum().unstack(fill_value=0)
    per_run = counts.div(counts.sum(axis=1), axis=0)
    per_run = per_run.join(runs.set_index("run_id")["strategy"])
    long = per_run.melt(
        id_vars="strategy", var_name="region", value_name="share", ignore_index=False
    )
    out = long.groupby(["strategy", "region"])["share"].agg(share="mean", std="std").reset_index()
    out["region"] = out["region"].astype(int)
    out["label"] = out["region"].map(lambda r: labels.get(r, f"R{r + 1}"))
    return out[["strategy", "region", "label", "share", "std"]]


def fig_step_shares(spending: pd.DataFrame, order: list[str], labels: dict[int, str]) -> Figure:
    """One horizontal bar per teacher, split by the share of its steps in each region."""
    fig = Figure(figsize=(8.5, 0.55 * len(order) + 1.6), layout="constrained")
    ax = fig.add_subplot()
    table = spending.pivot(index="strategy", columns="region", values="share").reindex(order)
    left = np.zeros(len(order))
    for region in table.columns:
        share = table[region].fillna(0.0).to_numpy()
        colour = ch8_figures.REGION_COLOURS[int(region) % len(ch8_figures.REGION_COLOURS)]
        ax.barh(range(len(order)), share, left=left, color=colour,
                label=labels.get(int(region), f"R{int(region) + 1}"))  # fmt: skip
        left += share
    ax.set_yticks(range(len(order)), [ch8_figures.STRATEGY_NAMES[s] for s in order])
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("share of the exploration steps")
    ax.set_title("Where each teacher spends its steps (mean over runs)")
    ax.legend(frameon=False, fontsize=8.5, ncol=min(5, len(table.columns)), loc="lower center",
              bbox_to_anchor=(0.5, 1.08))  # fmt: skip
    return fig


SHARE_BIN_STEPS = 40  # the developmental order's time resolution: 10 bins of 400 steps


def step_shares_over_time(
    steps: pd.DataFrame, runs: pd.DataFrame, labels: dict[int, str], bin_steps: int
) -> pd.DataFrame:
    """Each strategy's share of steps per region in bins of ``bin_steps`` exploration
    steps, mean over its runs: *when* a teacher explores what (its developmental order),
    recorded for every teacher alike, online ones included (their ``chosen`` region is the
    region holding most of the step's points).

    >>> steps = pd.DataFrame({"run_id": [0] * 8, "step": [0, 0, 1, 1, 2, 2, 3, 3],
    ...     "region": [0, 1] * 4, "chosen": [True, False, True, False, False, True, True, False]})
    >>> runs = pd.DataFrame({"run_id": [0], "strategy": ["fc"]})
    >>> t = step_shares_over_time(steps, runs, {0: "R1", 1: "R2"}, bin_steps=2)
    >>> t[t.label == "R2"][["bin_start", "share"]].to_numpy().tolist()
    [[0.0, 0.0], [2.0, 0.5]]
    """
    explore = steps[(steps["step"] >= 0) & steps["run_id"].isin(runs["run_id"])]
    explore = explore.assign(bin_start=(explore["step"] // bin_steps) * bin_steps)
    counts = explore.groupby(["run_id", "bin_start", "region"])["chosen"].sum()
    counts = counts.unstack(fill_value=0)
    per_run = counts.div(counts.sum(axis=1).replace(0, np.nan), axis=0)
    per_run = per_run.reset_index().merge(runs[["run_id", "strategy"]], on="run_id")
    long = per_run.melt(
        id_vars=["run_id", "bin_start", "strategy"], var_name="region", value_name="share"
    )
    out = long.groupby(["strategy", "bin_start", "region"])["share"].mean().reset_index()
    out["region"] = out["region"].astype(int)
    out["label"] = out["region"].map(lambda r: labels.get(r, f"R{r + 1}"))
    return out[["strategy", "bin_start", "region", "label", "share"]]


def fig_step_shares_over_time(
    table: pd.DataFrame, order: list[str], labels: dict[int, str], bin_steps: int
) -> Figure:
    """One panel per teacher: each region's share of the steps in each bin, over time."""
    ncols = min(4, len(order))
    nrows = -(-len(order) // ncols)
    fig = Figure(figsize=(3.0 * ncols, 2.3 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    regions = sorted(table["region"].unique())
    for i, strategy in enumerate(order):
        ax = axes[i // ncols][i % ncols]
        mine = table[table["strategy"] == strategy]
        for region in regions:
            line = mine[mine["region"] == region].sort_values("bin_start")
            colour = ch8_figures.REGION_COLOURS[int(region) % len(ch8_figures.REGION_COLOURS)]
            ax.plot(line["bin_start"] + bin_steps / 2, line["share"], color=colour, marker=".",
                    label=labels.get(int(region), f"R{int(region) + 1}"))  # fmt: skip
        ax.set_title(ch8_figures.STRATEGY_NAMES[strategy], fontsize=10)
        ax.set_ylim(0, 1)
    for j in range(len(order), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("exploration step")
    for row in axes:
        row[0].set_ylabel("share of steps")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside upper center", ncol=len(regions), frameon=False)
    return fig


def _routed_per_run(exp: Experiment, runs_wmse: pd.DataFrame) -> pd.DataFrame | None:
    """Per (run, probe step) the routed probe's weighted MSE of the grid's runs; None when
    no folder recorded the decomposition or no run has a routed value."""
    decomp = pdc.load_decomposition(exp)
    if decomp is None:
        return None
    decomp = decomp[decomp["run_id"].isin(runs_wmse["run_id"].unique())]
    if decomp.empty:
        return None
    per_run = pdc.weighted_decomposition(decomp, runs_wmse)
    if not per_run["routed"].notna().any():
        return None
    return per_run.merge(runs_wmse[["run_id", "strategy"]].drop_duplicates(), on="run_id")


def compute(exp: Experiment, wmse: pd.DataFrame, settings: ReportConfig) -> Teachers:
    """The section from the ``teachers`` grid's runs."""
    runs_wmse = wmse[wmse["grid"] == GRID]
    runs = exp.grid_runs(GRID)
    order = strategy_order(runs_wmse["strategy"].unique())
    over_steps = ch8_tables.summary_over_steps(runs_wmse, by="strategy")
    final = ch8_tables.last_step(runs_wmse)
    per_probe = {"thesis": final}
    routed = _routed_per_run(exp, runs_wmse)
    tables: dict[str, pd.DataFrame] = {f"{GRID}_wmse_over_steps": over_steps}
    figures = {
        GRID: ch8_figures.error_over_steps(
            over_steps, "strategy", order=order, title="Weighted MSE per teacher (thesis probe)"
        )
    }
    if routed is not None:
        routed_steps = ch8_tables.summary_over_steps(routed, by="strategy", value="routed")
        tables[f"{GRID}_routed_over_steps"] = routed_steps
        figures[f"{GRID}_routed"] = ch8_figures.error_over_steps(
            routed_steps,
            "strategy",
            order=order,
            title="Weighted MSE per teacher, routed by (S, A)",
        )
        per_probe["routed"] = pdc.last_steps(routed)
    lasts, tests, pairs = [], [], []
    for probe, frame in per_probe.items():
        value = PROBE_COLUMNS[probe]
        lasts.append(last_step_table(frame, value, order).assign(probe=probe))
        row, probe_pairs = group_tests(frame, value, order, settings.levene_alpha)
        tests.append({"probe": probe, **row})
        pairs.append(probe_pairs.assign(probe=probe))
    last = pd.concat(lasts, ignore_index=True)
    last = last[["probe", *(c for c in last.columns if c != "probe")]]
    test_table = pd.DataFrame(tests)
    pair_table = pd.concat(pairs, ignore_index=True)
    if len(pair_table):
        pair_table = pair_table[["probe", *(c for c in pair_table.columns if c != "probe")]]
    tables[f"{GRID}_last_step"] = last
    tables[f"{GRID}_tests"] = test_table
    tables[f"{GRID}_pairs"] = pair_table

    counts = sorted(set(runs["n_regions"])) if len(runs) else []
    k = int(counts[0]) if len(counts) == 1 else None
    known = k is not None and not exp.regions.empty
    labels = region_labels(exp.regions, "latent", k) if known and k is not None else {}
    spending = step_shares(exp.steps, runs[["run_id", "strategy"]], labels)
    tables[f"{GRID}_steps_per_region"] = spending
    if len(spending):
        figures[f"{GRID}_steps"] = fig_step_shares(spending, order, labels)
    over_time = step_shares_over_time(
        exp.steps, runs[["run_id", "strategy"]], labels, SHARE_BIN_STEPS
    )
    tables[f"{GRID}_steps_over_time"] = over_time
    if len(over_time):
        figures[f"{GRID}_steps_over_time"] = fig_step_shares_over_time(
            over_time, order, labels, SHARE_BIN_STEPS
        )
    lp_figures = []
    if k is not None:
        for strategy in order:
            ids = runs.loc[runs["strategy"] == strategy, "run_id"].tolist()
            if not exp.steps.loc[exp.steps["run_id"].isin(ids), "lp"].notna().any():
                continue  # no LP per region recorded (the online teachers: their own regions)
            cube = ch8_development.lp_cube(exp.steps, ids, k, labels)
            if not cube.steps.size:
                continue
            mean, std = ch8_development.mean_lp(
                cube, settings.smoothing_window, settings.smoothing_mode
            )
            name = f"{GRID}_lp_{strategy}"
            figures[name] = ch8_figures.fig8_4(
                cube, mean, std, who=ch8_figures.STRATEGY_NAMES[strategy]
            )
            lp_figures.append((name, strategy))
    return Teachers(
        tables=tables,
        figures=figures,
        order=order,
        last_step=last,
        tests=test_table,
        pairs=pair_table,
        spending=spending,
        step=int(final["step"].max()) if len(final) else 0,
        lp_figures=lp_figures,
    )


def _p(p: object) -> str:
    return esc(fmt_p(p))  # "<1e-16" is text, not markup


def _summary(section: Teachers) -> str:
    """One sentence per probe: the lowest last-step mean and whether the teachers differ."""
    names = ch8_figures.STRATEGY_NAMES
    out = []
    for test in section.tests.itertuples():
        last = section.last_step[section.last_step["probe"] == test.probe].dropna(subset=["mean"])
        if last.empty:
            continue
        best = last.loc[last["mean"].idxmin()]
        p = test.p_anova
        differ = bool(np.isfinite(p) and p < ch8_tables.SIGNIFICANCE_LEVEL)
        probe = pdc.PROBE_NAMES[str(test.probe)]
        out.append(
            f"<p>{esc(probe[:1].upper() + probe[1:])}, step {section.step}: lowest mean "
            f"{esc(names[str(best['strategy'])])} ({mse_text(best['mean'])}); the teachers "
            f"{'differ' if differ else 'do not differ'} at {ch8_tables.SIGNIFICANCE_LEVEL:g} "
            f"(one-way ANOVA p = {_p(p)}; Kruskal-Wallis p = {_p(test.p_kruskal)}).</p>"
        )
    return "".join(out)


def _tests_html(section: Teachers) -> str:
    notes = UndefinedNotes()
    rows = []
    for test in section.tests.itertuples():
        rows.append(
            {
                "probe": esc(pdc.PROBE_NAMES[str(test.probe)]),
                "ANOVA F": notes.cell(f"{test.F:.3g}", test.anova_reason, "ANOVA"),
                "p (ANOVA)": notes.cell(_p(test.p_anova), test.anova_reason, "ANOVA"),
                "post-hoc": esc(test.posthoc),
                "Kruskal-Wallis H": notes.cell(
                    f"{test.H:.3g}", test.kruskal_reason, "Kruskal-Wallis"
                ),
                "p (Kruskal-Wallis)": notes.cell(
                    _p(test.p_kruskal), test.kruskal_reason, "Kruskal-Wallis"
                ),
            }
        )
    table = pd.DataFrame(rows)
    return table_html(table, raw=list(table.columns), left=["probe"]) + notes.html()


def render(section: Teachers, png: Mapping[str, bytes]) -> str:
    """The section's HTML; ``png`` holds the report's rendered figures."""
    names = ch8_figures.STRATEGY_NAMES
    out = [
        "<p>IME, FC and SGS (the thesis's strategies) beside EXP3 and EXP3.S (Graves et al. "
        "2017, learning progress as the bandit's reward) and absolute learning progress with "
        "an ε-greedy or a proportional choice (ALP-GMM's reward, Portelas et al. 2019), all "
        "on LatentIM's regions (docs/teachers.md; not an analysis of the thesis). Weighted "
        "MSE under the thesis's probe (Section 8.2) and, where recorded, routed by (S, A); "
        f"last step: mean, std and the {CI_LEVEL:.0%} t-interval over runs.</p>",
        _summary(section),
    ]
    if GRID in png:
        out.append(figure_html(png[GRID], "Weighted MSE (thesis probe), mean ± std over runs."))
    if f"{GRID}_routed" in png:
        out.append(
            figure_html(
                png[f"{GRID}_routed"],
                "Weighted MSE routed by (S, A): each point predicted by the FM of the region "
                "its (S, A) is routed to; mean ± std over runs.",
            )
        )
    last = section.last_step.assign(
        probe=section.last_step["probe"].map(pdc.PROBE_NAMES),
        strategy=section.last_step["strategy"].map(names),
        source=section.last_step["strategy"].map(lambda s: SOURCES.get(s, "plug-in")),
    )[["probe", "strategy", "source", "n", "mean", "std", "ci_low", "ci_high"]]
    out.append(
        table_html(
            last,
            left=["probe", "strategy", "source"],
            formats={c: mse_text for c in ("mean", "std", "ci_low", "ci_high")},
            headers={"ci_low": "95 % CI low", "ci_high": "95 % CI high"},
        )
    )
    out.append(_tests_html(section))
    if len(section.pairs):
        pairs = section.pairs.assign(
            probe=section.pairs["probe"].map(pdc.PROBE_NAMES),
            a=section.pairs["a"].map(names),
            b=section.pairs["b"].map(names),
        )[["probe", "a", "b", "diff", "p", "stars", "test"]]
        out.append(
            "<details><summary>Post-hoc pairs</summary>"
            + table_html(
                pairs, left=["probe", "a", "b", "test"], formats={"diff": mse_text, "p": _p}
            )
            + "</details>"
        )
    out.append("<h3>Where the teachers spend their steps</h3>")
    if f"{GRID}_steps" in png:
        out.append(
            figure_html(
                png[f"{GRID}_steps"],
                "Share of exploration steps per LatentIM region (the thesis's kinds of "
                "interaction, Section 8.1), mean over runs; bootstrapping left out.",
            )
        )
    if f"{GRID}_steps_over_time" in png:
        out.append(
            figure_html(
                png[f"{GRID}_steps_over_time"],
                f"When each teacher explores what, its developmental order (Section 8.3's "
                f"question, for every teacher, the online ones too): the share of its steps "
                f"in each LatentIM region per {SHARE_BIN_STEPS} exploration steps, mean over "
                "runs.",
            )
        )
    if len(section.spending):
        wide = section.spending.assign(strategy=section.spending["strategy"].map(names))
        wide = wide.pivot(index="strategy", columns="label", values="share")
        wide = wide.reindex([names[s] for s in section.order]).reset_index()
        out.append(
            table_html(
                wide,
                left=["strategy"],
                formats={c: percent_text for c in wide.columns if c != "strategy"},
            )
        )
    if section.lp_figures:
        figures = "".join(
            figure_html(
                png[name],
                f"{names[strategy]}: mean LP per region over its runs ± std (Figure 8.4's "
                "drawing).",
            )
            for name, strategy in section.lp_figures
            if name in png
        )
        out.append(
            "<details><summary>Mean LP per region, for every teacher</summary>"
            + figures
            + "</details>"
        )
    return "".join(out)


class TeachersSection:
    """The section, when the runs hold grid ``teachers``."""

    anchor = ANCHOR
    title = TITLE

    def applies(self, context: ReportContext) -> bool:
        return GRID in context.experiment.grids

    def compute(self, context: ReportContext) -> Teachers:
        return compute(context.experiment, context.wmse, context.settings)

    def render(self, content: Teachers, png: Mapping[str, bytes]) -> str:
        return render(content, png)
