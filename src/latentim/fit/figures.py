"""Figures and tables of a fit: elbow, 3D latent scatters, AE reconstructions, region purity
tables (Markdown). Reads arrays / DataFrames; writes PNGs. The models folder's writer
(:mod:`latentim.fit.artifacts`) calls these; they read no file themselves.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from latentim.contract import BUILTIN_METHODS, EFFECT_POSITION, EFFECT_ROTATION
from latentim.regions.elbow import chord_distances

METHOD_TITLES = dict(
    zip(
        BUILTIN_METHODS,
        (
            "LatentIM (latent space)",
            "EffectIM (effect space)",
            "StateIM (state space)",
            "ActionIM (action space)",
            "RandomIM",
        ),
        strict=True,
    ),
    **{
        EFFECT_POSITION: "EffectIM-position (dx, dy, dz)",
        EFFECT_ROTATION: "EffectIM-rotation (sin, cos Δφz)",
    },
)


def plot_elbow(elbow: pd.DataFrame, found: dict, path: Path, used: int | None = None) -> Path:
    """Write :func:`elbow_figure` to ``path``."""
    fig = elbow_figure(elbow, found, used)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def elbow_figure(elbow: pd.DataFrame, found: dict, used: int | None = None) -> Figure:
    """Per-sample average log-likelihood against the number of Gaussians, elbow marked.

    ``used`` is the region count the exploration uses (``regions.n_regions``; the thesis's
    5 whatever the elbow); where it differs from the elbow it is marked too, and the title
    says that the elbow is reported, not used.
    """
    methods = list(dict.fromkeys(elbow["method"]))
    fig, axes = plt.subplots(1, len(methods), figsize=(3.2 * len(methods), 3.2), squeeze=False)
    for ax, method in zip(axes[0], methods, strict=True):
        d = elbow[elbow["method"] == method].sort_values("n_components")
        ks, scores = d["n_components"].to_numpy(), d["score"].to_numpy()
        ax.plot(ks, scores, "o-", ms=3, color="C0")
        ax.plot([ks[0], ks[-1]], [scores[0], scores[-1]], ":", color="grey", lw=1)
        k_elbow = found.get(method)
        if used is not None and used in ks:
            ax.axvline(used, color="C2", lw=0.9, ls="--")
            ax.text(used, 0.04, f" used k={used}", transform=ax.get_xaxis_transform(),
                    color="C2", fontsize=8)  # fmt: skip
        if k_elbow is not None:
            i = int(np.flatnonzero(ks == k_elbow)[0])
            ax.plot(ks[i], scores[i], "o", ms=9, mfc="none", color="C3")
            ax.annotate(
                f"elbow k={k_elbow}",
                (ks[i], scores[i]),
                xytext=(8, -14),
                textcoords="offset points",
                color="C3",
                fontsize=8,
            )
            if len(ks) >= 3:
                ax.set_xlabel(
                    f"Gaussians (max chord distance {chord_distances(ks, scores).max():.2f})",
                    fontsize=8,
                )
        else:
            ax.set_xlabel("Gaussians", fontsize=8)
        ax.set_title(METHOD_TITLES.get(method, method), fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("avg log-likelihood per sample", fontsize=8)
    if used is not None:
        fig.suptitle(
            f"red: the elbow (max distance to the dotted chord), reported only; green: the "
            f"k = {used} regions the exploration uses (regions.n_regions; the thesis uses 5)",
            fontsize=8,
        )
    fig.tight_layout()
    return fig


def plot_latent_scatter(
    latent: np.ndarray,
    colour: np.ndarray,
    path: Path,
    title: str,
    names: Sequence[str],
    max_points: int = 6000,
    seed: int = 0,
) -> Path:
    """3D scatter of the latent points mu(z), coloured by a small integer (region, aperture)."""
    rows = np.arange(len(latent))
    if len(rows) > max_points:
        rows = np.sort(np.random.default_rng(seed).choice(len(rows), max_points, replace=False))
    fig = plt.figure(figsize=(4.6, 4.0))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("tab10")
    for c in range(len(names)):
        m = rows[colour[rows] == c]
        if len(m):
            ax.scatter(
                latent[m, 0],
                latent[m, 1],
                latent[m, 2],
                s=2,
                color=cmap(c % 10),
                label=f"{names[c]} ({int((colour == c).sum())})",
                depthshade=False,
            )
    ax.set_xlabel("z1", fontsize=8)
    ax.set_ylabel("z2", fontsize=8)
    ax.set_zlabel("z3", fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, markerscale=4, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_reconstructions(
    originals: np.ndarray, reconstructions: np.ndarray, path: Path, zoom: int = 64
) -> Path:
    """Write :func:`reconstructions_figure` to ``path``."""
    fig = reconstructions_figure(originals, reconstructions, zoom)
    fig.savefig(path, dpi=80, bbox_inches="tight")  # keeps the colour bar's label
    plt.close(fig)
    return path


def reconstructions_figure(
    originals: np.ndarray, reconstructions: np.ndarray, zoom: int = 64
) -> Figure:
    """Originals (top row) above their autoencoder reconstructions (bottom row), depth in m,
    one colour scale for all with its colour bar.

    The object sits at the table centre, so only the central ``zoom`` x ``zoom`` pixels
    are drawn (0 = the whole image).
    """
    side = originals.shape[-1]
    if zoom and zoom < side:
        lo_px = (side - zoom) // 2
        originals = originals[:, lo_px : lo_px + zoom, lo_px : lo_px + zoom]
        reconstructions = reconstructions[:, lo_px : lo_px + zoom, lo_px : lo_px + zoom]
    n = len(originals)
    lo = float(min(originals.min(), reconstructions.min()))
    hi = float(max(originals.max(), reconstructions.max()))
    fig, axes = plt.subplots(2, n, figsize=(1.4 * n + 0.9, 3.0), squeeze=False)
    image = None
    for i in range(n):
        for row, img in enumerate((originals[i], reconstructions[i])):
            ax = axes[row][i]
            image = ax.imshow(img, cmap="viridis", vmin=lo, vmax=hi)
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0][0].set_ylabel("depth", fontsize=8)
    axes[1][0].set_ylabel("reconstruction", fontsize=8)
    shown = f"centre {originals.shape[-1]}x{originals.shape[-1]} of {side}x{side} px"
    fig.suptitle(f"depth autoencoder ({shown}; one colour scale for all)", fontsize=8)
    fig.tight_layout()
    if image is not None:  # after the layout, so the colour bar takes its own column
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), fraction=0.04, pad=0.02)
        bar.set_label("depth (m)", fontsize=7)
        bar.ax.tick_params(labelsize=6)
    return fig


def purity_table_markdown(regions: pd.DataFrame, method: str, n_regions: int) -> str:
    """Markdown table of one method's regions: size, aperture/object shares, lifted, label."""
    d = regions[(regions["method"] == method) & (regions["n_regions"] == n_regions)]
    head = (
        "| region | n | closed | half-open | open | cup | cylinder | sphere | lifted |"
        " dphi std (deg) | label |"
    )
    lines = [
        f"**{METHOD_TITLES.get(method, method)}, {n_regions} regions**",
        "",
        head,
        "|" + "---|" * 11,
    ]

    def pct(v: float) -> str:
        return "-" if not np.isfinite(v) else f"{100 * v:.0f}%"

    for r in d.sort_values("region").itertuples():
        lines.append(
            f"| R{r.region + 1} | {r.n_points} | {pct(r.share_closed)} | {pct(r.share_half_open)}"
            f" | {pct(r.share_open)} | {pct(r.share_cup)} | {pct(r.share_cylinder)}"
            f" | {pct(r.share_sphere)} | {pct(r.share_lifted)} | {r.dphi_std_deg:.1f} | {r.label} |"
        )
    return "\n".join(lines)
