"""Figures 5.2-5.5 of Chapter 5, as PNG files, from stored IAC runs.

One function per thesis figure; each takes runs (``RunResult``) and a path and writes
one PNG. ``write_figures`` makes all of them for a comparison.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from latentim.config.iac import IACConfig
from latentim.config.report import DEFAULT_DPI
from latentim.iac.agent import METHOD_LABEL
from latentim.iac.evaluation import SM_DIM_NAMES, RunResult
from latentim.smoothing import moving_average
from latentim.statistics import sample_sd

METHOD_COLOUR = {"pe": "tab:blue", "v": "tab:orange"}


def _tree_layout(regions: list[dict[str, Any]]) -> dict[int, tuple[float, float]]:
    by_id = {r["id"]: r for r in regions}
    pos: dict[int, tuple[float, float]] = {}
    next_x = [0.0]

    def place(node_id: int) -> float:
        r = by_id[node_id]
        if r["is_leaf"]:
            x = next_x[0]
            next_x[0] += 1.0
        else:
            x = 0.5 * (place(r["left"]) + place(r["right"]))
        pos[node_id] = (x, -float(r["depth"]))
        return x

    place(0)
    return pos


# Text sizes in points: at DEFAULT_DPI (110) a point is 1.53 px, so 8.5 pt is 13 px, still
# 11 px when the report shows two trees side by side (Fig. 5.2 as a 2 x 2 grid) at 1280 px,
# and the 7.5 pt legend of Fig. 5.4 is 11.5 px (it was 5 pt: 7.6 px).
TREE_TEXT = 8.5
LEGEND_TEXT = 7.5


def plot_region_tree(result: RunResult, path: Path, title: str | None = None) -> Path:
    """Fig. 5.2: the region tree; each node shows its ID, cut dimension and cut value."""
    regions = result.regions
    pos = _tree_layout(regions)
    n_leaves = sum(r["is_leaf"] for r in regions)
    depth = max(r["depth"] for r in regions)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * n_leaves), max(2.5, 1.2 * (depth + 1))))
    for r in regions:
        if r["parent"] is not None:
            (x0, y0), (x1, y1) = pos[r["parent"]], pos[r["id"]]
            ax.annotate(
                "",
                xy=(x1, y1 + 0.25),
                xytext=(x0, y0 - 0.25),
                arrowprops={"arrowstyle": "->", "color": "0.4", "lw": 0.8},
            )
    for r in regions:
        x, y = pos[r["id"]]
        if r["is_leaf"]:
            label = f"{r['id']}\nleaf\nn={r['n_exemplars']}"
            face = "#fde0c5" if r["a3_share"] >= 0.5 else "#e8f1fa"
        else:
            label = f"{r['id']}\n{SM_DIM_NAMES[r['cut_dim']]}\n{r['cut_value']:.3f}"
            face = "#d5ecd4" if r["cut_dim"] == 2 else "white"
        ax.text(
            x,
            y,
            label,
            ha="center",
            va="center",
            fontsize=TREE_TEXT,
            bbox={"boxstyle": "round,pad=0.3", "fc": face, "ec": "0.3", "lw": 0.6},
        )
    ax.set_xlim(-0.7, n_leaves - 0.3)
    ax.set_ylim(-depth - 0.6, 0.6)
    ax.axis("off")
    ax.set_title(
        title
        or f"{METHOD_LABEL.get(result.method, result.method)} region tree, seed {result.seed}"
        " (green: cut on f; orange leaf: mostly A3)",
        fontsize=TREE_TEXT,
        wrap=True,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=DEFAULT_DPI)
    plt.close(fig)
    return path


def plot_frequency_choice(
    results: list[RunResult],
    window: int,
    path: Path,
    bands: tuple[float, float] = (0.33, 0.66),
) -> Path:
    """Write :func:`frequency_choice_figure` to ``path``."""
    fig = frequency_choice_figure(results, window, bands)
    fig.savefig(path, dpi=DEFAULT_DPI)
    plt.close(fig)
    return path


def frequency_choice_figure(
    results: list[RunResult], window: int, bands: tuple[float, float] = (0.33, 0.66)
) -> Figure:
    """Fig. 5.3: the sound frequency f of the chosen SM vectors, smoothed over time.

    The dashed lines are the borders of f's three effects (Section 5.3; ``bands`` =
    ``PlaygroundConfig.reverse_below``, ``keep_from``), each band named at the right.
    """
    lo, hi = bands
    names = (
        (lo / 2, f"f1 < {lo:g}: command reversed"),
        ((lo + hi) / 2, "f2: command cancelled"),
        ((hi + 1) / 2, f"f3 ≥ {hi:g}: as commanded"),
    )
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.4 * len(results)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, r in zip(axes, results, strict=True):
        f = r.sm[:, 2]
        t = np.arange(1, f.size + 1)
        ax.plot(t, f, ",", color="0.75")
        ax.plot(t, moving_average(f, window, mode="trailing"), color=METHOD_COLOUR.get(r.method))
        for b in bands:
            ax.axhline(b, color="0.35", lw=0.7, ls="--")
        for y, name in names:
            ax.text(1.01, y, name, transform=ax.get_yaxis_transform(), va="center", fontsize=7,
                    color="0.3")  # fmt: skip
        for reg in r.regions:
            if reg["split_at"] is not None:
                ax.axvline(reg["split_at"], color="0.85", lw=0.5)
        ax.set_ylim(0, 1)
        ax.set_ylabel("sound frequency f\nof the chosen exemplar", fontsize=8)
        ax.set_title(
            f"{METHOD_LABEL.get(r.method, r.method)}, seed {r.seed} (line: trailing mean of "
            f"{window}; dots: each exemplar; dashed: f's effect bands; grey: splits)",
            fontsize=8,
        )
    axes[-1].set_xlabel("exemplars collected")
    fig.tight_layout()
    return fig


def plot_region_errors(results: list[RunResult], window: int, path: Path) -> Path:
    """Fig. 5.4: each region's live prediction errors, smoothed, against time."""
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.8 * len(results)), sharex=True)
    axes = np.atleast_1d(axes)
    cmap = plt.get_cmap("tab20")
    for ax, r in zip(axes, results, strict=True):
        for reg in r.regions:
            errs = np.asarray(reg["live_errors"], dtype=np.float64)
            if errs.size == 0:
                continue
            times = np.asarray(reg["error_times"])
            ax.plot(
                times,
                moving_average(errs, window, mode="trailing"),
                lw=0.9,
                color=cmap(reg["id"] % 20),
                label=f"R{reg['id']}",
            )
        ax.set_yscale("symlog", linthresh=0.1)
        ax.set_ylabel("error (Eq. 5.1)")
        ax.set_title(
            f"{METHOD_LABEL.get(r.method, r.method)}, seed {r.seed}: errors of each region "
            f"while it was a leaf (trailing mean of {window})",
            fontsize=8,
        )
        ax.legend(fontsize=LEGEND_TEXT, ncol=2 if len(r.regions) <= 24 else 3,
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # fmt: skip
    axes[-1].set_xlabel("exemplars collected")
    fig.tight_layout()
    fig.savefig(path, dpi=DEFAULT_DPI)
    plt.close(fig)
    return path


def plot_test_error(runs: dict[str, list[RunResult]], path: Path) -> Path:
    """Fig. 5.5: mean test error against training size; band = +-1 s.d. over seeds."""
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for method, results in runs.items():
        sizes = np.asarray(results[0].training_sizes)
        per_seed = np.stack([r.test_mse.mean(axis=1) for r in results])
        mean, sd = per_seed.mean(axis=0), sample_sd(per_seed, axis=0)
        colour = METHOD_COLOUR.get(method)
        ax.plot(sizes, mean, "o-", color=colour, label=f"{METHOD_LABEL.get(method, method)}")
        ax.fill_between(sizes, mean - sd, mean + sd, color=colour, alpha=0.2)
    n = len(next(iter(runs.values())))
    ax.set_xlabel("training exemplars")
    ax.set_ylabel("test MSE (Eq. 5.1, mean over test sets)")
    ax.set_title(f"mean over {n} seeds, band = +-1 s.d.", fontsize=8)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=DEFAULT_DPI)
    plt.close(fig)
    return path


def write_figures(
    config: IACConfig, runs: dict[str, list[RunResult]], fig_dir: Path
) -> dict[str, Path]:
    """All Chapter 5 figures for a comparison; representative runs are seeds 0 and 1."""
    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    for method, results in runs.items():
        for r in results[:2]:
            name = f"fig5_2_tree_{method}_seed{r.seed}"
            out[name] = plot_region_tree(r, fig_dir / f"{name}.png")
    first = [results[0] for results in runs.values() if results]
    out["fig5_3_frequency"] = plot_frequency_choice(
        first,
        config.frequency_smoothing_window,
        fig_dir / "fig5_3_frequency.png",
        (config.playground.reverse_below, config.playground.keep_from),
    )
    out["fig5_4_region_errors"] = plot_region_errors(
        first, config.error_smoothing_window, fig_dir / "fig5_4_region_errors.png"
    )
    out["fig5_5_test_error"] = plot_test_error(runs, fig_dir / "fig5_5_test_error.png")
    return out
