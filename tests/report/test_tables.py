"""Chapter 8's tables and LP analyses: hand cases and the answers planted in synthetic runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from latentim.report import ch8_development, ch8_tables
from latentim.report.records import load_experiment, weighted_probe_errors, with_run_info

from .conftest import LATENT_PEAKS


def _wmse(folder):
    exp = load_experiment(folder)
    return exp, with_run_info(weighted_probe_errors(exp.probes), exp.runs)


def test_first_step_staying_significant_cases():
    sig = pd.DataFrame({"step": [0, 10, 20, 30], "p_L_E": [0.5, 1e-4, 1e-4, 1e-5],
                        "diff_L_E": [-1.0, -1.0, 1.0, -1.0]})  # fmt: skip
    # step 20 is significant but latent is worse there, so only 30 counts
    assert ch8_tables.first_step_staying_significant(sig) == 30
    sig["diff_L_E"] = -1.0
    assert ch8_tables.first_step_staying_significant(sig) == 10
    sig.loc[3, "p_L_E"] = 0.2
    assert ch8_tables.first_step_staying_significant(sig) is None
    assert ch8_tables.first_step_staying_significant(sig.assign(p_L_E=1e-9)) == 0


def test_lowest_significant_needs_every_pair_significant():
    pairs = pd.DataFrame({"a": ["latent", "latent", "effect"], "b": ["effect", "random", "random"],
                          "p": [0.01, 0.001, 0.2]})  # fmt: skip
    means = {"mu_latent": 1.0, "mu_effect": 2.0, "mu_random": 3.0}
    assert ch8_tables.lowest_significant(pairs, means, ch8_tables.TRIO) == "latent"
    pairs.loc[0, "p"] = 0.06
    assert ch8_tables.lowest_significant(pairs, means, ch8_tables.TRIO) is None


def test_fig8_2_planted_ranking_and_significance(make_experiment):
    _, w = _wmse(make_experiment("fig8_2", n_runs=6, steps=61))
    final = ch8_tables.last_step(w)
    assert set(final["step"]) == {60}
    means = final.groupby("method")["wmse"].mean()
    assert means.idxmin() == "latent" and means.idxmax() == "random"
    summary = ch8_tables.summary_over_steps(w)
    assert set(summary["n"]) == {6}
    sig = ch8_tables.significance_over_steps(w)
    assert list(sig["step"]) == [0, 10, 20, 30, 40, 50, 60]
    # the planted gap is ~25 noise standard deviations: latent beats effect from the start
    assert ch8_tables.first_step_staying_significant(sig, alpha=0.001) == 0
    step60 = final[final["method"].isin(ch8_tables.TRIO)]
    ref = sps.f_oneway(*[step60.loc[step60["method"] == m, "wmse"] for m in ch8_tables.TRIO])
    assert sig["F"].iloc[-1] == pytest.approx(ref.statistic)


def test_table8_1_and_8_2_shape_and_values(make_experiment):
    _, w = _wmse(make_experiment("table8_1", n_runs=5, steps=31))
    t = ch8_tables.table8_1(w)
    assert t["epsilon"].tolist() == [0.0, 0.5, 0.7, 1.0]
    assert (t["df_between"] == 2).all() and (t["df_within"] == 12).all()
    assert (t["lowest_significant"] == "latent").all()
    final = ch8_tables.last_step(w)
    sub = final[final["epsilon"] == 0.5]
    assert t.loc[1, "mu_effect"] == pytest.approx(sub.loc[sub["method"] == "effect", "wmse"].mean())
    assert (t["posthoc"] == "tukey").all()
    _, w2 = _wmse(make_experiment("table8_2", n_runs=5, steps=31))
    t2 = ch8_tables.table8_2(w2)
    assert t2["n_regions"].tolist() == [2, 5]
    assert (t2["stars_L_R"] == "***").all()
    assert (t2["diff_L_E"] < 0).all()


def test_strategy_tests_directions(make_experiment):
    _, w = _wmse(make_experiment("strategies", n_runs=6, steps=31))
    t = ch8_tables.strategy_tests(w)
    assert len(t) == 6
    dy = t[t["channel"] == "dy_cm"].set_index(["a", "b"])
    assert dy.loc[("ime", "sgs"), "mean_a"] < dy.loc[("ime", "sgs"), "mean_b"]
    # 6 vs 6 fully separated samples: exact one-sided p = 1 / C(12, 6)
    assert dy.loc[("fc", "sgs"), "p_less"] == pytest.approx(1 / 924)
    assert (t["p_two_sided"] >= t["p_less"]).all()


def test_leader_points_drop_flicker_and_merge():
    # region 1 leads for 1 step inside region 0's lead: flicker, merged away
    mean = np.array([[5, 5, 5, 0, 5, 5, 0, 0, 0, 0], [0, 0, 0, 9, 0, 0, 4, 4, 4, 4.0]])
    pts = ch8_development.leader_points(mean, np.arange(10) * 2, min_segment=2)
    assert pts["leader"].tolist() == [0, 1]
    assert pts["start"].tolist() == [0, 12] and pts["end"].tolist() == [10, 18]


def test_developmental_order_recovers_planted_order(make_experiment):
    exp = load_experiment(make_experiment("fig8_2", n_runs=6, steps=121))
    cube = ch8_development.cube_for(exp.runs, exp.steps, exp.regions, "latent")
    assert cube.lp.shape == (6, 5, 121)
    assert not np.isnan(cube.lp).any()
    dev = ch8_development.developmental_order(cube)
    planted = sorted(LATENT_PEAKS, key=LATENT_PEAKS.get)
    assert dev.mean_order == planted
    for r, peak in LATENT_PEAKS.items():
        assert abs(dev.mean_peaks[r] - peak) <= 4
    assert dev.kendall_w > 0.9
    assert dev.precedence.loc["R3 l_pinch", "R2 n_power"] == 1.0
    mean, _ = ch8_development.mean_lp(cube)
    pts = ch8_development.leader_points(mean, cube.steps)
    assert [cube.labels[r] for r in pts["leader"]] == [cube.labels[r] for r in planted]
    orderings = ch8_development.point_orderings(ch8_development.point_tests(cube, pts))
    assert orderings["ordering"].iloc[0].startswith("R3 l_pinch >")


def test_lp_kruskal_detects_a_dominant_region():
    rng = np.random.default_rng(0)
    lp = rng.normal(0, 1, (10, 3, 50))
    lp[:, 1] += 3.0
    cube = ch8_development.LPCube(np.arange(10), np.arange(50), lp, {0: "a", 1: "b", 2: "c"})
    h, p, df, summary = ch8_development.lp_kruskal(cube, (0, 39))
    per_run = lp[:, :, :40].mean(axis=2)
    ref = sps.kruskal(*per_run.T)
    assert (h, p, df) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue), 2)
    assert summary["median_lp"].idxmax() == 1
