"""Chapter 8's figures: one pure function per figure, returning a matplotlib ``Figure``.

Figures are built on ``matplotlib.figure.Figure`` directly (no pyplot global state), so
they can be drawn in worker processes and never open a window; the report saves them.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from latentim.contract import EFFECT_POSITION, EFFECT_ROTATION, SHIPPED_METHODS
from latentim.report.ch8_development import LPCube
from latentim.report.ch8_tables import SHORT
from latentim.report.thesis.chapter8 import N_REGIONS
from latentim.smoothing import THESIS_WINDOW, SmoothingMode, moving_average


class _ForAnyName(dict[str, str]):
    """A name -> colour (or label) table whose ``[]`` also answers for a plug-in's name
    (``get`` keeps dict's meaning: only the names it holds)."""

    def __init__(self, values: dict[str, str], fallback: Callable[[str], str]) -> None:
        super().__init__(values)
        self._fallback = fallback

    def __missing__(self, key: str) -> str:
        return self._fallback(key)


# Colours for methods that do not come with latentim, picked by a hash of the name so that a
# plug-in's method keeps its colour from figure to figure.
_EXTRA_COLOURS = ("#17becf", "#bcbd22", "#e377c2", "#8c564b", "#d62728")

METHOD_COLOURS = _ForAnyName(
    {
        "latent": "#1f5fbf",
        "effect": "#e07b00",
        "state": "#2a9d4b",
        "action": "#8e44ad",
        "random": "#7f7f7f",
        # EffectIM's effect-space variants: EffectIM's orange, darker and lighter
        EFFECT_POSITION: "#9c4f00",
        EFFECT_ROTATION: "#f2b544",
    },
    lambda m: _EXTRA_COLOURS[zlib.crc32(m.encode()) % len(_EXTRA_COLOURS)],
)
STRATEGY_COLOURS = _ForAnyName(
    {
        "ime": "#1f5fbf",
        "fc": "#2a9d4b",
        "sgs": "#c0392b",
        "random": "#7f7f7f",
        "exp3": "#e07b00",
        "exp3s": "#8e44ad",
        "alp_greedy": "#17becf",
        "alp_prop": "#8c564b",
        "riac": "#bcbd22",
        "viac": "#e377c2",
        "peiac": "#9467bd",
        "alp_gmm": "#5d4037",
    },
    lambda m: _EXTRA_COLOURS[zlib.crc32(m.encode()) % len(_EXTRA_COLOURS)],
)
METHOD_NAMES = _ForAnyName(
    {
        "latent": "LatentIM",
        "effect": "EffectIM",
        "state": "StateIM",
        "action": "ActionIM",
        "random": "RandomIM",
        EFFECT_POSITION: "EffectIM-position",
        EFFECT_ROTATION: "EffectIM-rotation",
    },
    lambda m: m,
)


def method_order(methods: Iterable[str]) -> list[str]:
    """The methods present: the thesis's five in its order, EffectIM's effect-space
    variants, then any others by name.

    >>> method_order(["random", "halves", "effect_rotation", "latent"])
    ['latent', 'random', 'effect_rotation', 'halves']
    """
    present = set(methods)
    shipped = [m for m in SHIPPED_METHODS if m in present]
    return shipped + sorted(present - set(SHIPPED_METHODS))


STRATEGY_NAMES = _ForAnyName(
    {"ime": "IME", "fc": "FC", "sgs": "SGS", "random": "random", "exp3": "EXP3",
     "exp3s": "EXP3.S", "alp_greedy": "ALP ε-greedy", "alp_prop": "ALP proportional",
     "riac": "R-IAC (online)", "viac": "V-IAC (online)", "peiac": "PE-IAC (online)",
     "alp_gmm": "ALP-GMM (online)"},
    lambda s: s,
)  # fmt: skip
# The report's column is about 1020 px wide; at the default 110 dpi a figure of at most this
# many inches is shown at its own size, so its legends keep their point size.
MAX_WIDTH_IN = 9.2
REGION_COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip


def _style(ax: Axes, xlabel: str, ylabel: str, title: str = "") -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=11)
    ax.grid(True, alpha=0.3, linewidth=0.6)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def error_over_steps(
    summary: pd.DataFrame,
    by: str = "method",
    order: Sequence[str] | None = None,
    ylabel: str = "weighted MSE (scaled effect space)",
    title: str = "",
    thesis_end: dict[str, float] | None = None,
    thesis_end_label: str = "thesis, last step",
) -> Figure:
    """Mean ± std band of an error per probe step, one line per ``by`` level.

    Figure 8.2(a) with ``by="method"`` (bootstrapping excluded: steps >= 0 only), the
    Section 8.4.3 figure with ``by="strategy"``. ``summary`` is ``summary_over_steps``'s.
    ``thesis_end`` (level -> value) marks the thesis's number for a curve's last step.
    """
    levels = list(order) if order else sorted(summary[by].unique())
    colours: Mapping[str, str] = METHOD_COLOURS if by == "method" else STRATEGY_COLOURS
    names: Mapping[str, str] = METHOD_NAMES if by == "method" else STRATEGY_NAMES
    if by not in ("method", "strategy"):  # conditions (method, strategy): their own lines
        names = {level: str(level) for level in levels}
        cycle = [f"C{i % 10}" for i in range(len(levels))]
        colours = dict(zip(levels, cycle, strict=True))
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for level in levels:
        sub = summary[(summary[by] == level) & (summary["step"] >= 0)].sort_values("step")
        if sub.empty:
            continue
        colour = colours[level]
        n = int(sub["n"].max())
        ax.plot(
            sub["step"],
            sub["mean"],
            color=colour,
            lw=1.8,
            label=f"{names[level]} (N={n})",
        )
        std = sub["std"].fillna(0.0)
        ax.fill_between(
            sub["step"], sub["mean"] - std, sub["mean"] + std, color=colour, alpha=0.18, lw=0
        )
    marked = False
    last = summary.loc[summary["step"] >= 0, "step"].max() if len(summary) else 0
    for level, value in (thesis_end or {}).items():
        if level in levels and (summary[by] == level).any():
            ax.plot([last], [value], ls="none", marker="D", ms=7, mfc="white",
                    mec=colours[level], mew=1.8, zorder=5)  # fmt: skip
            marked = True
    _style(ax, "exploration step", ylabel, title)
    handles, _ = ax.get_legend_handles_labels()
    if marked:
        handles.append(Line2D([], [], ls="none", marker="D", ms=7, mfc="white", mec="black",
                              mew=1.5, label=thesis_end_label))  # fmt: skip
    ax.legend(handles=handles, frameon=False, fontsize=9, ncol=2 if len(handles) > 6 else 1)
    return fig


def fig8_2a(summary: pd.DataFrame, thesis_end: dict[str, float] | None = None) -> Figure:
    """Figure 8.2(a): weighted MSE vs exploration step, mean and std band, per method;
    ``thesis_end`` marks the thesis's last-step means (``thesis_values.FIG8_2A_END``)."""
    return error_over_steps(
        summary,
        "method",
        method_order(summary["method"]),
        title="Weighted MSE through exploration (shaded: ± 1 std over runs)",
        thesis_end=thesis_end,
        thesis_end_label=f"thesis, last step (Table 8.2, {N_REGIONS} clusters)",
    )


def fig8_2b(significance: pd.DataFrame) -> Figure:
    """Figure 8.2(b): p of the post-hoc pairs (and the ANOVA) per probe step, log scale,
    with the 0.05 / 0.01 / 0.001 lines; markers show which post-hoc test was used."""
    fig = Figure(figsize=(9.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    floor = 1e-16  # pingouin reports p = 0 below double precision; draw it at the floor
    pairs = [c[2:] for c in significance.columns if c.startswith("p_") and c != "p_anova"]
    long = {v: k for k, v in SHORT.items()}
    colours = {"L_E": "#e07b00", "L_R": "#1f5fbf", "E_R": "#7f7f7f"}
    steps = significance["step"].to_numpy()
    ax.plot(
        steps,
        np.clip(significance["p_anova"], floor, 1),
        color="black",
        lw=1,
        ls=":",
        label="ANOVA",
    )
    for pair in pairs:
        a, b = pair.split("_")
        p = np.clip(significance[f"p_{pair}"].to_numpy(dtype=float), floor, 1)
        label = f"{METHOD_NAMES.get(long.get(a, a), a)} vs {METHOD_NAMES.get(long.get(b, b), b)}"
        ax.plot(steps, p, color=colours.get(pair), lw=1.6, marker="o", ms=3, label=label)
    games = significance["test"] == "games-howell"
    if games.any():
        ax.scatter(steps[games.to_numpy()], np.full(int(games.sum()), 1.0), marker="v", s=14,
                   color="#555", label="Games-Howell used (else Tukey)")  # fmt: skip
    for level, ls in ((0.05, "-"), (0.01, "--"), (0.001, "-.")):
        ax.axhline(level, color="#c0392b", lw=0.9, ls=ls, alpha=0.8)
        ax.text(
            steps.max() if len(steps) else 0,
            level,
            f" {level:g}",
            va="center",
            fontsize=8,
            color="#c0392b",
        )
    ax.set_yscale("log")
    _style(
        ax,
        "exploration step",
        "p (post-hoc, log scale)",
        "Significance of the pairwise differences",
    )
    ax.legend(frameon=False, fontsize=8, loc="upper left", bbox_to_anchor=(1.08, 1.0))
    return fig


def _lp_axes(
    ax: Axes, cube: LPCube, run_index: int, window: int, mode: SmoothingMode, title: str
) -> None:
    lp = moving_average(cube.lp[run_index], window, mode)
    for r in range(lp.shape[0]):
        ax.plot(cube.steps, lp[r], lw=1.5, color=REGION_COLOURS[r % len(REGION_COLOURS)],
                label=cube.labels.get(r, f"R{r + 1}"))  # fmt: skip
    ax.axhline(0, color="black", lw=0.6)
    _style(ax, "exploration step", "LP (smoothed)", title)


def lp_single_runs(
    panels: Sequence[tuple[str, LPCube, int]],
    window: int = THESIS_WINDOW,
    mode: SmoothingMode = "centred",
    suptitle: str = "",
) -> Figure:
    """One LP panel per (title, cube, run index): each region's LP in one run, smoothed.

    Figure 8.3 (LatentIM, EffectIM, RandomIM) and Figure 8.5 (one panel per epsilon).
    Two panels a row at most, so that the figure fits the report's column unscaled.
    """
    n = len(panels)
    cols = min(n, 2) or 1
    rows = int(np.ceil(n / cols)) if n else 1
    fig = Figure(figsize=(MAX_WIDTH_IN / 2 * cols, 3.4 * rows), layout="constrained")
    for i, (title, cube, run_index) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1)
        run_id = int(cube.run_ids[run_index])
        _lp_axes(ax, cube, run_index, window, mode, f"{title} (run {run_id})")
        ax.legend(frameon=False, fontsize=8)
    if suptitle:
        fig.suptitle(suptitle, fontsize=12)
    return fig


def fig8_4(
    cube: LPCube,
    mean: np.ndarray,
    std: np.ndarray,
    points: pd.DataFrame | None = None,
    who: str = "LatentIM",
) -> Figure:
    """Figure 8.4: mean LP of each region over runs with a std band (both smoothed), and
    the points A, B, ... where the Mann-Whitney tests are taken; ``who`` names the runs
    in the title (the teachers section draws one per teacher)."""
    fig = Figure(figsize=(8.5, 4.6), layout="constrained")
    ax = fig.add_subplot()
    for r in range(mean.shape[0]):
        colour = REGION_COLOURS[r % len(REGION_COLOURS)]
        ax.plot(cube.steps, mean[r], color=colour, lw=1.8, label=cube.labels.get(r, f"R{r + 1}"))
        ax.fill_between(
            cube.steps, mean[r] - std[r], mean[r] + std[r], color=colour, alpha=0.12, lw=0
        )
    if points is not None:
        for pt in points.itertuples():
            ax.axvline(pt.step, color="#444", lw=0.8, ls="--")
            ax.text(pt.step, 1.0, f" {pt.point}", transform=ax.get_xaxis_transform(), va="top",
                    fontsize=10, fontweight="bold")  # fmt: skip
    ax.axhline(0, color="black", lw=0.6)
    title = f"{who}: mean LP per region over {len(cube.run_ids)} runs (shaded: ± 1 std)"
    _style(ax, "exploration step", "mean LP (smoothed)", title)
    ax.legend(frameon=False, fontsize=8.5)
    return fig


def fig_strategies(summary: pd.DataFrame) -> Figure:
    """Section 8.4.3: weighted MSE over steps for IME, FC and SGS (mean ± std)."""
    return error_over_steps(
        summary,
        "strategy",
        [name for name in STRATEGY_COLOURS if name in set(summary["strategy"])],
        title="Exploration strategies in the latent space",
    )


def probes_over_steps(
    summary: pd.DataFrame, bound: float | None = None, probes: Sequence[str] = ("thesis", "routed")
) -> Figure:
    """Weighted MSE per probe step, mean over runs, per method: the thesis's probe solid,
    the (S, A)-routed one dashed; ``bound`` (the data set's (S, A) bound) as a line.

    ``summary`` is :func:`latentim.report.probe_decomposition.summarise`'s long table by
    (method, step) with ``probe`` in ``probes``.
    """
    styles = {"thesis": "-", "routed": "--", "unseen": ":", "floor": "-."}
    labels = {"thesis": "thesis probe", "routed": "routed by (S, A)", "unseen": "unseen points",
              "floor": "region-mean floor"}  # fmt: skip
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for method in method_order(summary["method"]):
        for probe in probes:
            sub = summary[(summary["method"] == method) & (summary["probe"] == probe)]
            sub = sub[sub["step"] >= 0].sort_values("step")
            if sub.empty or sub["mean"].isna().all():
                continue
            ax.plot(sub["step"], sub["mean"], color=METHOD_COLOURS[method],
                    ls=styles.get(probe, "-"), lw=1.8 if probe == "thesis" else 1.5)  # fmt: skip
    if bound is not None and np.isfinite(bound):
        ax.axhline(bound, color="black", lw=1.0, ls=":")
    _style(ax, "exploration step", "weighted MSE (scaled effect space)",
           "Weighted MSE through exploration, mean over runs, by probe")  # fmt: skip
    present = method_order(summary["method"])
    handles = [Line2D([], [], color=METHOD_COLOURS[m], lw=1.8, label=METHOD_NAMES[m])
               for m in present]  # fmt: skip
    handles += [Line2D([], [], color="black", ls=styles.get(p, "-"), lw=1.5, label=labels.get(p, p))
                for p in probes]  # fmt: skip
    if bound is not None and np.isfinite(bound):
        handles.append(Line2D([], [], color="black", ls=":", lw=1.0, label="(S, A) bound"))
    ax.legend(handles=handles, frameon=False, fontsize=8.5, ncol=2)
    return fig
