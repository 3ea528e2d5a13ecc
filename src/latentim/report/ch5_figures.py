"""Chapter 5 figures of the report beyond the thesis's own (those are in ``iac_figures``).

Built on ``matplotlib.figure.Figure`` directly (no pyplot state), like ``ch8_figures``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

READING_COLOURS = {"min_child_mean": "#1f5fbf", "min_child": "#c0392b", "sum_children": "#2a9d4b"}


def readings_figure(readings: list[dict[str, Any]], thresholds: tuple[float, float]) -> Figure:
    """The readings of pe_{j,i} side by side: (a) test MSE per training size, PE-IAC under
    each reading and V-IAC (the same under all of them); (b) where PE-IAC's f cuts fall.

    ``readings`` is ``readings.json``'s list (``iac_report.readings_table``).
    """
    fig = Figure(figsize=(10.5, 3.8), layout="constrained")
    ax_err, ax_f = fig.subplots(1, 2, width_ratios=(1.1, 1))
    for r in readings:
        rows = r["test_error"]
        sizes = np.array([row["training_size"] for row in rows])
        mean = np.array([row["pe"]["mean"] for row in rows])
        sd = np.array([row["pe"]["sd"] for row in rows])
        colour = READING_COLOURS.get(r["reading"])
        ax_err.plot(sizes, mean, "o-", color=colour, ms=4, label=f"PE-IAC, {r['reading']}")
        ax_err.fill_between(sizes, mean - sd, mean + sd, color=colour, alpha=0.15)
    if readings:
        rows = readings[0]["test_error"]
        sizes = np.array([row["training_size"] for row in rows])
        ax_err.plot(
            sizes, [row["v"]["mean"] for row in rows], "s--", color="0.3", ms=4, label="V-IAC"
        )
    ax_err.set_xlabel("training exemplars")
    ax_err.set_ylabel("test MSE (Eq. 5.1)")
    ax_err.set_title("(a) test error, mean ± 1 sd over seeds", fontsize=10)
    ax_err.legend(fontsize=8)
    rng = np.random.default_rng(0)  # jitter only
    for i, r in enumerate(readings):
        v = np.asarray(r["f_cut_values"], dtype=np.float64)
        ax_f.plot(
            v,
            i + 0.25 * rng.uniform(-1, 1, v.size),
            "o",
            ms=3.5,
            alpha=0.6,
            color=READING_COLOURS.get(r["reading"]),
        )
    for t in thresholds:
        ax_f.axvline(t, color="0.4", ls="--", lw=0.8)
    ax_f.set_yticks(range(len(readings)), [r["reading"] for r in readings])
    ax_f.set_ylim(-0.6, len(readings) - 0.4)
    ax_f.set_xlim(0, 1)
    ax_f.set_xlabel(f"f of a cut on f (dashed: band edges {thresholds[0]:g}, {thresholds[1]:g})")
    ax_f.set_title("(b) where PE-IAC cuts f, all trees of all seeds", fontsize=10)
    for ax in (ax_err, ax_f):
        ax.grid(True, alpha=0.3, linewidth=0.6)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
    return fig
