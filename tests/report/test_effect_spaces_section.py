"""The report's section on grid effect_spaces: last-step error per effect space with its
95 % interval and the chapter's tests; the Fig. 8.2 section keeps its five methods."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from latentim.config.report import ReportConfig
from latentim.report import build_report, compute_report
from latentim.report.records import load_experiment, load_experiments
from latentim.statistics import t_interval

from .conftest import write_experiment

# Planted last-step floors: position far above the two others, which are close.
FLOORS = {"effect": 0.0095, "effect_position": 0.0181, "effect_rotation": 0.0093}
RUNS, STEPS = 6, 31


def write_effect_spaces(root: Path, floors: dict[str, float] = FLOORS, seed: int = 0) -> Path:
    """An effect_spaces folder as ``latentim explore`` writes it, with planted errors."""
    rng = np.random.default_rng(seed)
    runs, probes, steps, regions = [], [], [], []
    for method, floor in floors.items():
        for _ in range(RUNS):
            run_id = len(runs)
            runs.append(
                dict(run_id=run_id, grid="effect_spaces", method=method, strategy="ime",
                     epsilon=0.3, n_regions=5, seed=10 * run_id, sgs_region=-1, steps=STEPS)
            )  # fmt: skip
            for t in (0, 10, 20, 30):
                for r in range(5):
                    mse = floor * (1 + np.exp(-t / 10)) * (1 + rng.normal(0, 0.03))
                    probes.append((run_id, t, r, 100 + r, mse, 1.0, 1.0, 1.0, 10.0))
            for t in range(-2, STEPS):
                for r in range(5):
                    steps.append((run_id, t, "bootstrap" if t < 0 else "explore", r, r == 0,
                                  0.01, 0.001))  # fmt: skip
        for r in range(5):
            regions.append(
                dict(method=method, n_regions=5, region=r, n_points=100 + r, label=f"{method}{r}",
                     share_closed=0.3, share_half_open=0.3, share_open=0.4, share_cup=0.3,
                     share_cylinder=0.3, share_sphere=0.4, share_lifted=0.2, dphi_std_deg=20.0)
            )  # fmt: skip
    folder = root / "effect_spaces"
    folder.mkdir(parents=True)
    pd.DataFrame(runs).to_parquet(folder / "runs.parquet")
    metrics = ["mse", "mae_dx_cm", "mae_dy_cm", "mae_dz_cm", "mae_dphi_deg"]
    pd.DataFrame(probes, columns=["run_id", "step", "region", "n_points", *metrics]).to_parquet(
        folder / "probes.parquet"
    )
    pd.DataFrame(
        steps, columns=["run_id", "step", "phase", "region", "chosen", "error", "lp"]
    ).to_parquet(folder / "steps.parquet")
    pd.DataFrame(regions).to_parquet(folder / "regions.parquet")
    # a header without the grid's method list: the variants are latentim's own names
    (folder / "experiment.yaml").write_text(yaml.safe_dump({"grid": "effect_spaces"}))
    return folder


def section_of(report, anchor: str):
    return next(part.content for part in report.sections if part.anchor == anchor)


def test_the_section_gives_each_space_s_last_step_error_with_its_interval(tmp_path) -> None:
    exp = load_experiment(write_effect_spaces(tmp_path))
    content = section_of(compute_report(exp), "effect_spaces")
    last = content.last_step.set_index("method")
    assert list(last.index) == ["effect", "effect_position", "effect_rotation"]
    wmse = content.tables["effect_spaces_wmse_over_steps"]
    final = wmse[wmse["step"] == 30].set_index("method")
    for method in FLOORS:
        row = last.loc[method]
        assert row["n"] == RUNS and row["mean"] == pytest.approx(final.loc[method, "mean"])
        half = stats.t.ppf(0.975, RUNS - 1) * row["std"] / np.sqrt(RUNS)
        assert row["ci_low"] == pytest.approx(row["mean"] - half)
        assert row["ci_high"] == pytest.approx(row["mean"] + half)
    assert last.loc["effect_position", "ci_low"] > last.loc["effect", "ci_high"]
    test = content.tests.iloc[0]
    assert test["p_anova"] < 1e-6 and test["p_kruskal"] < 0.01 and test["df_between"] == 2
    pairs = content.pairs.set_index(["a", "b"])
    assert pairs.loc[("effect", "effect_position"), "p"] < 0.001
    assert set(content.regions["method"]) == set(FLOORS) and len(content.regions) == 15


def test_spaces_with_the_same_error_do_not_differ(tmp_path) -> None:
    same = dict.fromkeys(FLOORS, 0.01)
    content = section_of(
        compute_report(load_experiment(write_effect_spaces(tmp_path, same, seed=3))),
        "effect_spaces",
    )
    assert content.tests.iloc[0]["p_anova"] > 0.05


def test_the_page_shows_the_section_and_fig8_2_keeps_its_five_methods(tmp_path) -> None:
    folders = [
        write_effect_spaces(tmp_path / "exp"),
        write_experiment(tmp_path / "exp", "fig8_2", n_runs=4, steps=31),
    ]
    page = build_report(folders, tmp_path / "rep", ReportConfig(dpi=50))
    text = page.read_text()
    assert 'id="effect_spaces"' in text and "EffectIM-rotation" in text
    assert 'id="other_grids"' not in text  # it has its own section
    tables = tmp_path / "rep" / "tables"
    last = pd.read_csv(tables / "effect_spaces_last_step.csv")
    assert list(last["method"]) == ["effect", "effect_position", "effect_rotation"]
    fig = pd.read_csv(tables / "fig8_2a_last_step.csv")
    assert set(fig["method"]) == {"latent", "effect", "state", "action", "random"}
    assert (tmp_path / "rep" / "figures" / "effect_spaces.png").is_file()
    claims = pd.read_csv(tables / "claims.csv")
    assert not claims["claim"].str.contains("effect_spaces").any()  # no claim, never missing
    exp = load_experiments(folders)
    overview = compute_report(exp).overview.set_index("grid")
    assert overview.loc["effect_spaces", "runs"] == 3 * RUNS


def test_t_interval_is_none_for_a_single_run() -> None:
    low, high = t_interval(np.array([0.01, 0.02]), np.array([0.001, np.nan]), np.array([5, 1]))
    assert np.isfinite(low[0]) and np.isnan(low[1]) and np.isnan(high[1])
