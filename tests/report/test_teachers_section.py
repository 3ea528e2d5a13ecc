"""Grid teachers end to end: ``latentim explore --grid teachers -j 2`` on a demo-sized
models folder, and the report's section on it (errors, tests, where the steps go); the
section's tests on planted errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from latentim.contract import ONLINE_TEACHERS, TEACHERS_STRATEGIES
from latentim.exploration.synthetic import write_synthetic_inputs
from latentim.fit.routing import route_out_of_fold
from latentim.report import build_report, compute_report
from latentim.report.records import load_experiment

from .conftest import LATENT_LABELS

DEMO_POINTS = 288  # the demo's data set: 3 objects x 3 apertures x 32
DEMO_STEPS = 100  # configs/demo.yaml's exploration.steps


def section_of(report, anchor: str):
    return next(part.content for part in report.sections if part.anchor == anchor)


@pytest.fixture(scope="module")
def teachers_experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A demo-sized models folder (288 points, LatentIM's 5 regions with labels and their
    (S, A) routing) explored by the CLI with the demo config's grid teachers."""
    root = tmp_path_factory.mktemp("teachers")
    inputs = write_synthetic_inputs(
        root / "models" / "exploration_inputs.npz", n=DEMO_POINTS, region_counts=[5]
    )
    with np.load(inputs) as npz:
        x = np.concatenate([npz["state"], npz["action"]], axis=1)
        labels = npz["labels_latent_k5"]
    np.savez(inputs.parent / "routing.npz", routed_latent_k5=route_out_of_fold(x, labels, 0).routed)
    pd.DataFrame(
        {"method": "latent", "n_regions": 5, "region": range(5), "label": LATENT_LABELS,
         "n_points": np.bincount(labels, minlength=5)}
    ).to_parquet(inputs.parent / "regions.parquet")  # fmt: skip
    out = root / "exp"
    run = subprocess.run(
        [sys.executable, "-m", "latentim", "explore", "-c", "demo", "--inputs",
         str(inputs.parent), "--out", str(out), "--grid", "teachers", "-j", "2", "-q"],
        capture_output=True, text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    return out


def test_explore_runs_every_teacher_of_the_grid(teachers_experiment: Path) -> None:
    runs = pd.read_parquet(teachers_experiment / "runs.parquet")
    assert runs.groupby("strategy").size().to_dict() == dict.fromkeys(TEACHERS_STRATEGIES, 2)
    assert set(runs["method"]) == {"latent"} and set(runs["steps"]) == {DEMO_STEPS}
    steps = pd.read_parquet(teachers_experiment / "steps.parquet")
    chosen = steps[(steps["step"] >= 0) & steps["chosen"]].merge(runs[["run_id", "strategy"]])
    per_run = chosen.groupby(["strategy", "run_id"]).size()
    assert (per_run == DEMO_STEPS).all()  # one region per step, every run
    fc = chosen[chosen["strategy"] == "fc"].groupby(["run_id", "region"]).size()
    assert (fc == DEMO_STEPS // 5).all()
    # the bandits and the proportional chooser visit more than one region
    for name in ("exp3", "exp3s", "alp_prop"):
        assert chosen.loc[chosen["strategy"] == name, "region"].nunique() > 1


def test_the_section_shows_both_probes_the_tests_and_the_step_shares(
    teachers_experiment: Path, tmp_path: Path
) -> None:
    exp = load_experiment(teachers_experiment)
    content = section_of(compute_report(exp), "teachers")
    assert content.order == list(TEACHERS_STRATEGIES)
    last = content.last_step
    assert set(last["probe"]) == {"thesis", "routed"}  # routing.npz was beside the inputs
    assert (last.groupby("probe").size() == len(TEACHERS_STRATEGIES)).all()
    assert (last["n"] == 2).all() and last["mean"].notna().all()
    assert list(content.tests["probe"]) == ["thesis", "routed"]
    assert content.tests["p_anova"].between(0, 1).all()
    shares = content.spending.groupby("strategy")["share"].sum()
    np.testing.assert_allclose(shares, 1.0)
    sgs = content.spending[content.spending["strategy"] == "sgs"]
    assert sorted(sgs["share"].round(12)) == [0, 0, 0, 0, 1]
    assert set(content.spending["label"]) == {f"R{i + 1} {n}" for i, n in enumerate(LATENT_LABELS)}
    # the online teachers record no LP per LatentIM region (they have regions of their own)
    fixed = [s for s in TEACHERS_STRATEGIES if s not in ONLINE_TEACHERS]
    assert [s for _, s in content.lp_figures] == fixed
    # their thesis probe is their (S, A)-routed probe: each point predicted by its leaf
    # (the same predictions; the thesis's metric sums in float32, the decomposition in
    # float64, as for every run)
    online = last[last["strategy"].isin(ONLINE_TEACHERS)].pivot(
        index="strategy", columns="probe", values="mean"
    )
    np.testing.assert_allclose(online["routed"], online["thesis"], rtol=1e-6)
    assert len(online) == len(ONLINE_TEACHERS)
    # when each teacher explores what: every teacher, online ones too, each bin's shares
    # sum to 1, and SGS spends every bin in its one region
    over_time = content.tables["teachers_steps_over_time"]
    assert set(over_time["strategy"]) == set(TEACHERS_STRATEGIES)
    per_bin = over_time.groupby(["strategy", "bin_start"])["share"].sum()
    np.testing.assert_allclose(per_bin, 1.0)
    sgs_bins = over_time[over_time["strategy"] == "sgs"].groupby("bin_start")["share"].max()
    assert (sgs_bins == 1.0).all()

    page = build_report([teachers_experiment], tmp_path / "report")
    html = page.read_text()
    assert 'id="teachers"' in html and "EXP3.S" in html and "ALP proportional" in html
    assert "R-IAC (online)" in html and "ALP-GMM (online)" in html
    tables = tmp_path / "report" / "tables"
    for name in ("last_step", "tests", "pairs", "steps_per_region", "routed_over_steps"):
        assert (tables / f"teachers_{name}.csv").is_file(), name
    assert (tmp_path / "report" / "figures" / "teachers_lp_exp3s.png").is_file()
    assert (tmp_path / "report" / "figures" / "teachers_steps_over_time.png").is_file()
    assert "its developmental order" in html


# ------------------------------------------------------------------ planted errors

PLANTED = {"ime": 0.010, "fc": 0.011, "sgs": 0.020, "exp3": 0.0105, "alp_prop": 0.006}


def write_planted(root: Path, runs_per: int = 6, seed: int = 0) -> Path:
    """A teachers folder with last-step floors ``PLANTED``: ALP proportional lowest."""
    rng = np.random.default_rng(seed)
    runs, probes, steps = [], [], []
    for strategy, floor in PLANTED.items():
        for _ in range(runs_per):
            run_id = len(runs)
            runs.append(
                dict(run_id=run_id, grid="teachers", method="latent", strategy=strategy,
                     epsilon=0.3, n_regions=5, seed=run_id, steps=31,
                     sgs_region=2 if strategy == "sgs" else -1)
            )  # fmt: skip
            for t in (0, 10, 20, 30):
                for r in range(5):
                    mse = floor * (1 + np.exp(-t / 10)) * (1 + rng.normal(0, 0.03))
                    probes.append((run_id, t, r, 100, mse, 1.0, 1.0, 1.0, 10.0))
            for t in range(-2, 31):
                pick = 2 if strategy == "sgs" else t % 5
                for r in range(5):
                    steps.append((run_id, t, "bootstrap" if t < 0 else "explore", r,
                                  t < 0 or r == pick, 0.01, 0.001 * r))  # fmt: skip
    folder = root / "teachers"
    folder.mkdir(parents=True)
    pd.DataFrame(runs).to_parquet(folder / "runs.parquet")
    metrics = ["mse", "mae_dx_cm", "mae_dy_cm", "mae_dz_cm", "mae_dphi_deg"]
    pd.DataFrame(probes, columns=["run_id", "step", "region", "n_points", *metrics]).to_parquet(
        folder / "probes.parquet"
    )
    pd.DataFrame(
        steps, columns=["run_id", "step", "phase", "region", "chosen", "error", "lp"]
    ).to_parquet(folder / "steps.parquet")
    (folder / "experiment.yaml").write_text(yaml.safe_dump({"grid": "teachers"}))
    return folder


def test_the_tests_find_the_planted_best_teacher(tmp_path: Path) -> None:
    content = section_of(compute_report(load_experiment(write_planted(tmp_path))), "teachers")
    assert content.order == ["ime", "fc", "sgs", "exp3", "alp_prop"]  # the grid's order
    last = content.last_step.set_index("strategy")
    assert last["mean"].idxmin() == "alp_prop"
    assert last.loc["alp_prop", "mean"] == pytest.approx(0.006 * (1 + np.exp(-3)), rel=0.05)
    test = content.tests.iloc[0]
    assert test["probe"] == "thesis" and test["p_anova"] < 1e-6  # no routed probe recorded
    assert test["posthoc"] in ("tukey", "games-howell")
    pairs = {frozenset((p.a, p.b)): p.p for p in content.pairs.itertuples()}
    assert len(pairs) == 10  # every pair of the 5 teachers
    assert pairs[frozenset(("sgs", "alp_prop"))] < 1e-6  # twice the error
    spending = content.spending.set_index(["strategy", "region"])["share"]
    assert spending[("sgs", 2)] == 1.0
    # FC-like picks t mod 5 over 31 steps: region 0 takes 7 of them
    assert spending[("ime", 0)] == pytest.approx(7 / 31)
