"""Tests whose statistic is undefined for their input say so (NaN + reason), never p = 0.

Each case first shows what scipy / pingouin return there (inf, p = 0, or a constant H),
so that a test of ours fails if the guard goes and the library's answer leaks through.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
from scipy import stats as sps

from latentim.config.report import ReportConfig
from latentim.report import build_report, ch8_tables
from latentim.statistics import (
    kruskal_wallis,
    levene,
    mann_whitney,
    one_way_anova,
    posthoc_pairs,
)

ORDER = ["latent", "effect", "random"]
# scipy and pingouin warn on the degenerate inputs these tests feed them on purpose
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


def _frame(groups: dict[str, list[float]]) -> pd.DataFrame:
    return pd.DataFrame([(k, float(v)) for k, vs in groups.items() for v in vs], columns=["m", "y"])


# ---------------------------------------------------------------- Levene


def test_levene_two_values_per_group_is_undefined_not_p_zero():
    groups = [[0, 1], [0, 2], [0, 3]]
    assert np.isinf(sps.levene(*groups, center="median").statistic)  # what we guard against
    res = levene(groups)
    assert np.isnan(res.w) and np.isnan(res.p)
    assert res.reason.startswith("2 values per group")
    assert not res.defined
    assert res.equal  # falls back to Tukey, the thesis's test for Tables 8.1 / 8.2
    assert levene(groups, center="mean").reason.startswith("2 values per group")


def test_levene_constant_groups_and_one_value_are_undefined():
    assert levene([[1, 1, 1], [2, 2, 2]]).reason.startswith("every group is constant")
    assert levene([[1.0], [2.0, 3.0]]).reason == "a group has fewer than 2 values"


def test_levene_three_values_per_group_is_defined_and_matches_scipy():
    groups = [[0, 1, 5], [0, 2, 3], [0, 3, 1]]
    res = levene(groups)
    ref = sps.levene(*groups, center="median")
    assert res.defined and res.reason == ""
    assert (res.w, res.p) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))


# ---------------------------------------------------------------- ANOVA


def test_anova_without_within_group_variance_is_undefined():
    groups = [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]
    assert np.isinf(sps.f_oneway(*groups).statistic)  # scipy: F = inf, p = 0
    res = one_way_anova(groups)
    assert np.isnan(res.f) and np.isnan(res.p)
    assert res.reason.startswith("no variance within any group")
    assert (res.df_between, res.df_within) == (2, 3)


def test_anova_one_value_per_group_and_one_group_are_undefined():
    assert one_way_anova([[1.0], [2.0], [3.0]]).reason.startswith("one value per group")
    assert one_way_anova([[1.0, 2.0]]).reason.startswith("1 group(s)")
    # one constant group among varying ones is fine
    assert one_way_anova([[1.0, 1.0], [2.0, 3.0]]).defined


# ---------------------------------------------------------------- Tukey / Games-Howell


def test_tukey_without_within_group_variance_is_undefined_not_p_zero():
    groups = {"latent": [1, 1], "effect": [2, 2], "random": [3, 3]}
    ref = pg.pairwise_tukey(data=_frame(groups), dv="y", between="m")
    assert (ref["p_tukey"] == 0).all()  # pingouin: T = -inf, p = 0
    pairs = posthoc_pairs(_frame(groups), "y", "m", ORDER, test="tukey")
    assert pairs["p"].isna().all()
    assert set(pairs["stars"]) == {"n/a"}
    assert pairs["reason"].str.startswith("no variance within any group").all()


def test_tukey_one_value_per_group_is_undefined():
    pairs = posthoc_pairs(_frame({"latent": [1], "effect": [2]}), "y", "m", ORDER, "tukey")
    assert pairs["p"].isna().all()
    assert pairs["reason"].iloc[0].startswith("one value per group")


def test_games_howell_needs_a_variance_from_one_of_the_two_groups():
    both_constant = {"latent": [1, 1], "effect": [2, 2], "random": [3, 5]}
    pairs = posthoc_pairs(_frame(both_constant), "y", "m", ORDER, test="games-howell")
    by_pair = {(a, b): r for a, b, r in zip(pairs["a"], pairs["b"], pairs["reason"], strict=True)}
    assert by_pair[("latent", "effect")].startswith("both groups are constant")
    assert by_pair[("latent", "random")] == "" and by_pair[("effect", "random")] == ""
    ref = pg.pairwise_gameshowell(data=_frame(both_constant), dv="y", between="m")
    row = ref[(ref["A"] == "effect") & (ref["B"] == "random")].iloc[0]
    defined = pairs[(pairs["a"] == "effect") & (pairs["b"] == "random")].iloc[0]
    assert defined["p"] == pytest.approx(float(row["pval"]))
    single = posthoc_pairs(
        _frame({"latent": [1], "effect": [2, 3]}), "y", "m", ORDER, "games-howell"
    )
    assert single["reason"].iloc[0].startswith("a group has one value")


def test_auto_posthoc_at_two_runs_uses_tukey_not_a_spurious_games_howell():
    # Levene at N = 2 used to give p = 0 and so switched to Games-Howell
    groups = {"latent": [0.0, 1.0], "effect": [0.0, 2.0], "random": [0.0, 3.0]}
    pairs = posthoc_pairs(_frame(groups), "y", "m", ORDER)
    assert set(pairs["test"]) == {"tukey"}
    assert (pairs["reason"] == "").all() and pairs["p"].notna().all()


# ---------------------------------------------------------------- Kruskal-Wallis


def test_kruskal_one_value_per_group_is_undefined():
    assert sps.kruskal([1.0], [5.0], [2.0]).statistic == pytest.approx(2.0)  # always k - 1
    assert sps.kruskal([9.0], [0.0], [4.0]).statistic == pytest.approx(2.0)
    res = kruskal_wallis([[1.0], [5.0], [2.0]])
    assert np.isnan(res.h) and np.isnan(res.p) and res.df == 2
    assert res.reason.startswith("one value per group")


def test_kruskal_all_ties_and_one_group_are_undefined():
    assert kruskal_wallis([[1, 1], [1, 1]]).reason.startswith("every value ties")
    assert kruskal_wallis([[1, 2, 3]]).reason.startswith("1 group(s)")
    assert kruskal_wallis([[1.0], [2.0, 3.0]]).defined  # mixed sizes are fine


# ---------------------------------------------------------------- Mann-Whitney


def test_mann_whitney_all_ties_is_undefined_not_p_one():
    assert sps.mannwhitneyu([1, 1], [1, 1]).pvalue == 1.0  # scipy
    res = mann_whitney([1, 1], [1, 1], "less")
    assert np.isnan(res.p) and res.reason.startswith("every value ties")
    assert mann_whitney([], [1.0, 2.0]).reason == "a sample is empty"
    # ties between the samples but not everywhere: defined, as scipy
    ok = mann_whitney([1, 1, 1], [2, 2, 2], "less")
    assert ok.defined and ok.p == pytest.approx(
        sps.mannwhitneyu([1] * 3, [2] * 3, alternative="less").pvalue
    )


# ---------------------------------------------------------------- tables and the report


def _wmse(per_method: dict[str, list[float]], epsilon: float = 0.0) -> pd.DataFrame:
    rows, run = [], 0
    for m, values in per_method.items():
        for v in values:
            rows.append(dict(run_id=run, step=99, method=m, epsilon=epsilon, n_regions=5, wmse=v))
            run += 1
    return pd.DataFrame(rows)


def test_table8_1_rows_carry_the_reason_and_no_zero_p():
    wmse = _wmse({"latent": [0.1, 0.2], "effect": [0.3, 0.5], "random": [0.6, 0.9]})
    row = ch8_tables.table8_1(wmse).iloc[0]
    assert np.isnan(row["levene_p"]) and row["levene_reason"].startswith("2 values per group")
    assert row["anova_reason"] == "" and np.isfinite(row["F"])
    const = ch8_tables.table8_1(
        _wmse({"latent": [0.1, 0.1], "effect": [0.3, 0.3], "random": [0.6, 0.6]})
    )
    assert const["anova_reason"].iloc[0].startswith("no variance")
    assert const["reason_L_E"].iloc[0].startswith("no variance")
    assert np.isnan(const["p_L_E"].iloc[0]) and const["stars_L_E"].iloc[0] == "n/a"


def test_report_at_two_runs_shows_levene_undefined_with_the_reason(make_experiment, tmp_path):
    folder = make_experiment("table8_1", n_runs=2, steps=31)
    out = build_report([folder], tmp_path / "r", ReportConfig(dpi=50))
    text = out.read_text()
    section = text[
        text.index('id="table8_1"') : text.index("</section>", text.index('id="table8_1"'))
    ]
    assert "&lt;1e-16" not in section  # the old "Levene p <1e-16" on every row
    assert section.count("undefined<sup>1</sup>") == 4  # one per epsilon row
    assert "Levene&#x27;s test undefined: 2 values per group" in section
    t81 = pd.read_csv(tmp_path / "r" / "tables" / "table8_1.csv")
    assert t81["levene_p"].isna().all()
    assert t81["levene_reason"].str.startswith("2 values per group").all()


def test_mann_whitney_knows_the_smallest_p_its_sample_sizes_allow():
    # complete separation is the most extreme outcome: 1 / C(n_x + n_y, n_x)
    res = mann_whitney([1.0, 2.0], [3.0, 4.0], "less")
    assert res.p == pytest.approx(1 / 6) and res.min_p == pytest.approx(1 / 6)
    assert not res.can_reach(0.05)
    assert mann_whitney([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]).min_p == pytest.approx(0.1)
    assert mann_whitney(np.arange(30.0), np.arange(30.0) + 0.5, "less").can_reach(1e-3)


def test_strategy_claims_with_two_runs_are_indicative_not_differs(make_experiment):
    from latentim.report import compute_report
    from latentim.report.records import load_experiment

    rep = compute_report(load_experiment(make_experiment("strategies", n_runs=2, steps=31)))
    pairs = [c for c in rep.claims if c.where == "Sec. 8.4.3" and "is less than" in c.claim]
    assert len(pairs) == 6
    # p is defined, but 2 + 2 runs cannot reach the thesis's p < 0.01: not a difference
    assert {c.verdict for c in pairs} == {"indicative"}
    assert all("2 and 2 runs give p ≥ 0.17 whatever the data" in c.ours for c in pairs)
    # with enough runs the same planted data is tested, and IME < SGS holds
    rep8 = compute_report(load_experiment(make_experiment("strategies", n_runs=8, steps=31)))
    dy = next(c for c in rep8.claims if c.claim == "Δy error of IME is less than SGS's")
    assert dy.verdict == "reproduced"


@pytest.mark.parametrize(("n_runs", "powerless"), [(3, True), (8, False)])
def test_point_orderings_say_when_no_ordering_can_be_significant(
    make_experiment, n_runs, powerless
):
    from latentim.report import compute_report
    from latentim.report.page import section_body
    from latentim.report.records import load_experiment

    rep = compute_report(load_experiment(make_experiment("fig8_2", n_runs=n_runs, steps=61)))
    body = section_body(next(s for s in rep.sections if s.anchor == "sec8_3"), {})
    tests = rep.tables["fig8_4_point_tests"]
    assert np.allclose(tests["min_p"], 2 / math.comb(2 * n_runs, n_runs))
    assert (f"With {n_runs} runs no ordering can be significant" in body) is powerless


@pytest.mark.parametrize(("n_runs", "verdict"), [(2, "indicative"), (40, "differs")])
def test_kruskal_claim_is_indicative_only_where_fewer_runs_cannot_reach_the_thesis_p(
    n_runs, verdict
):
    """5 regions of 2 runs: Kruskal-Wallis gives p >= 0.068 whatever the data, so p = 0.4 is
    no evidence against the thesis's p < 0.01; at the thesis's N (40) it is."""
    from latentim.report.sections.developmental_order import _kruskal_claim

    claim = _kruskal_claim(3.9, 0.42, 4, "", (0, 139), "[0, 99]", n_runs)
    assert claim.verdict == verdict
    assert ("2 runs per region give p ≥ 0.068 whatever the data" in claim.ours) is (
        verdict == "indicative"
    )
    assert _kruskal_claim(3.9, 0.42, 4, "", (0, 139), "[0, 99]", 3).verdict == "differs"
