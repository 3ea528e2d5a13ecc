"""What the figures say to a reader: width, thesis marks, colour bars, explained lines."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from latentim.fit.figures import elbow_figure, reconstructions_figure
from latentim.iac.evaluation import RunResult
from latentim.iac.figures import frequency_choice_figure
from latentim.report import ch8_figures, compute_report
from latentim.report.records import load_experiments
from latentim.report.thesis import chapter8 as thesis_values


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    from .conftest import write_experiment

    root = tmp_path_factory.mktemp("figs")
    folders = [
        write_experiment(root, g, n_runs=3, steps=41, seed=i)
        for i, g in enumerate(("fig8_2", "table8_1"))
    ]
    return compute_report(load_experiments(folders))


def test_every_report_figure_fits_the_column_unscaled(small_report):
    assert {"fig8_2a", "fig8_3", "fig8_5"} <= set(small_report.figures)
    for name, fig in small_report.figures.items():
        assert fig.get_size_inches()[0] <= ch8_figures.MAX_WIDTH_IN, name
    # 3 and 4 panels: two a row, every panel keeps its legend
    assert len(small_report.figures["fig8_3"].axes) == 3
    assert all(ax.get_legend() is not None for ax in small_report.figures["fig8_5"].axes)


def test_fig8_2a_marks_the_thesis_last_step_means(small_report):
    ax = small_report.figures["fig8_2a"].axes[0]
    diamonds = [ln for ln in ax.get_lines() if ln.get_marker() == "D"]
    marked = sorted(float(ln.get_ydata()[0]) for ln in diamonds)
    assert marked == pytest.approx(sorted(thesis_values.FIG8_2A_END.values()))
    assert {float(ln.get_xdata()[0]) for ln in diamonds} == {40.0}  # the last probe step
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "thesis, last step (Table 8.2, 5 clusters)" in labels
    assert thesis_values.FIG8_2A_END["latent"] == thesis_values.TABLE8_2[5].mu_latent


def test_elbow_figure_says_which_k_is_used_and_why():
    ks = np.arange(2, 11)
    elbow = pd.DataFrame({"method": "latent", "n_components": ks, "score": np.log(ks)})
    fig = elbow_figure(elbow, {"latent": 6}, used=5)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "elbow k=6" in texts and " used k=5" in texts
    assert "reported only" in fig._suptitle.get_text()
    assert "the thesis uses 5" in fig._suptitle.get_text()
    plt.close(fig)


def test_reconstructions_have_a_depth_colour_bar():
    rng = np.random.default_rng(0)
    fig = reconstructions_figure(
        rng.uniform(0.9, 1.1, (3, 96, 96)), rng.uniform(0.9, 1.1, (3, 96, 96))
    )
    assert len(fig.axes) == 2 * 3 + 1  # the images and one colour bar
    bar = fig.axes[-1]
    assert bar.get_ylabel() == "depth (m)"
    lo, hi = bar.get_ylim()
    assert 0.9 <= lo < hi <= 1.1
    plt.close(fig)


def test_fig5_3_names_its_axis_and_the_dashed_bands():
    n = 200
    sm = np.column_stack([np.zeros(n), np.zeros(n), np.linspace(0, 0.99, n), np.zeros((n, 2))])
    run = RunResult("pe", 0, [100], np.zeros((1, 1)), {}, sm, sm, np.zeros(n), np.zeros(n, np.intp))
    fig = frequency_choice_figure([run], 20, bands=(0.3, 0.7))
    ax = fig.axes[0]
    assert ax.get_ylabel().startswith("sound frequency f")
    dashed = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--")
    assert dashed == [0.3, 0.7]
    texts = [t.get_text() for t in ax.texts]
    assert texts == [
        "f1 < 0.3: command reversed",
        "f2: command cancelled",
        "f3 ≥ 0.7: as commanded",
    ]
    assert "dashed: f's effect bands" in ax.get_title()
    plt.close(fig)


def test_a_plugin_method_is_drawn_in_its_own_colour_after_the_thesis_methods() -> None:
    from matplotlib.colors import to_hex

    rows = [
        {"method": m, "step": s, "mean": 0.01 + 0.001 * i, "std": 0.001, "n": 3}
        for i, m in enumerate(("halves", "latent"))
        for s in (0, 10, 20)
    ]
    fig = ch8_figures.fig8_2a(pd.DataFrame(rows))
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label().endswith("(N=3)")]
    labels = [ln.get_label() for ln in lines]
    assert labels == ["LatentIM (N=3)", "halves (N=3)"]
    colours = [to_hex(ln.get_color()) for ln in lines]
    assert colours[0] == ch8_figures.METHOD_COLOURS["latent"]
    assert colours[1] == ch8_figures.METHOD_COLOURS["halves"]
    assert colours[1] not in {
        ch8_figures.METHOD_COLOURS[m] for m in ("latent", "effect", "state", "action", "random")
    }
