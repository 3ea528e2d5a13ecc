"""The tests of Sections 8.2-8.4 against scipy / pingouin and hand-computed values."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
from scipy import stats as sps

from latentim.statistics import (
    compare_groups,
    kendalls_w,
    kruskal_wallis,
    levene,
    mann_whitney,
    one_way_anova,
    posthoc_pairs,
    stars,
)


@pytest.mark.parametrize(
    ("p", "expected"),
    [(0.0009, "***"), (0.001, "**"), (0.0099, "**"), (0.01, "*"), (0.0499, "*"),
     (0.05, "ns"), (0.9, "ns"), (float("nan"), "n/a")],
)  # fmt: skip
def test_stars_thresholds_are_strict(p, expected):
    assert stars(p) == expected


def test_anova_hand_computed():
    # means 2 and 5, grand mean 3.5; SSB = 3*(1.5^2)*2 = 13.5, SSW = 4 -> F = 13.5 / (4/4)
    res = one_way_anova([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    assert res.f == pytest.approx(13.5)
    assert (res.df_between, res.df_within) == (1, 4)
    assert res.p == pytest.approx(sps.f.sf(13.5, 1, 4))


def test_anova_matches_pingouin_and_drops_nan():
    rng = np.random.default_rng(1)
    groups = [rng.normal(m, 1, 12) for m in (0.0, 0.5, 1.5)]
    df = pd.DataFrame({"g": np.repeat(list("abc"), 12), "y": np.concatenate(groups)})
    ref = pg.anova(df, dv="y", between="g")
    with_nan = [np.append(g, np.nan) for g in groups]
    res = one_way_anova(with_nan)
    assert res.f == pytest.approx(float(ref["F"].iloc[0]))
    assert res.p == pytest.approx(float(ref["p_unc"].iloc[0]))
    assert res.df_within == 33


def _frame(groups: dict[str, np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame(
        {"m": np.concatenate([[k] * len(v) for k, v in groups.items()]),
         "y": np.concatenate(list(groups.values()))}
    )  # fmt: skip


def test_posthoc_switches_on_levene():
    rng = np.random.default_rng(2)
    equal = {"latent": rng.normal(0, 1, 30), "effect": rng.normal(1, 1, 30),
             "random": rng.normal(2, 1, 30)}  # fmt: skip
    unequal = {"latent": rng.normal(0, 0.1, 30), "effect": rng.normal(1, 3, 30),
               "random": rng.normal(2, 6, 30)}  # fmt: skip
    order = ["latent", "effect", "random"]
    assert levene(list(equal.values())).equal
    assert not levene(list(unequal.values())).equal
    assert set(posthoc_pairs(_frame(equal), "y", "m", order)["test"]) == {"tukey"}
    assert set(posthoc_pairs(_frame(unequal), "y", "m", order)["test"]) == {"games-howell"}


def test_posthoc_p_and_orientation_match_pingouin():
    rng = np.random.default_rng(3)
    groups = {"random": rng.normal(2, 1, 20), "latent": rng.normal(0, 1, 20),
              "effect": rng.normal(0.6, 1, 20)}  # fmt: skip
    df = _frame(groups)
    pairs = posthoc_pairs(df, "y", "m", ["latent", "effect", "random"], test="tukey")
    assert list(zip(pairs["a"], pairs["b"], strict=True)) == [
        ("latent", "effect"),
        ("latent", "random"),
        ("effect", "random"),
    ]
    ref = pg.pairwise_tukey(data=df, dv="y", between="m")
    row = ref[(ref["A"] == "effect") & (ref["B"] == "latent")].iloc[0]
    first = pairs.iloc[0]
    assert first["p"] == pytest.approx(float(row["p_tukey"]))
    assert first["diff"] == pytest.approx(groups["latent"].mean() - groups["effect"].mean())
    gh = posthoc_pairs(df, "y", "m", ["latent", "effect", "random"], test="games-howell")
    ref_gh = pg.pairwise_gameshowell(data=df, dv="y", between="m")
    row = ref_gh[(ref_gh["A"] == "effect") & (ref_gh["B"] == "latent")].iloc[0]
    assert gh.iloc[0]["p"] == pytest.approx(float(row["pval"]))


def test_compare_groups_bundles_anova_and_pairs():
    df = _frame({"a": np.array([1.0, 2, 3, 4]), "b": np.array([11.0, 12, 13, 14])})
    cmp = compare_groups(df, "y", "m", ["a", "b"])
    assert cmp.anova.f == pytest.approx(120.0)  # SSB = 200, SSW = 10, df 1 and 6: 200 / (10 / 6)
    assert cmp.pairs.iloc[0]["stars"] == "***"


def test_kruskal_matches_scipy_and_handles_constant():
    x, y, z = [1, 2, 3, 4], [5, 6, 7, 8], [2, 9, 10, 11]
    res = kruskal_wallis([x, y, z])
    ref = sps.kruskal(x, y, z)
    assert (res.h, res.p, res.df) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue), 2)
    assert np.isnan(kruskal_wallis([[1, 1], [1, 1]]).p)


def test_mann_whitney_exact_one_sided():
    # x entirely below y: U = 0, exact one-sided p = 1 / C(6, 3) = 0.05
    res = mann_whitney([1, 2, 3], [4, 5, 6], "less")
    assert res.u == 0
    assert res.p == pytest.approx(0.05)
    assert mann_whitney([1, 2, 3], [4, 5, 6], "greater").p == pytest.approx(1.0)
    assert mann_whitney([1, 2, 3], [4, 5, 6]).p == pytest.approx(0.1)


def test_kendalls_w_extremes():
    same = np.array([[1, 2, 3, 4]] * 5)
    assert kendalls_w(same)[0] == pytest.approx(1.0)
    opposite = np.array([[1, 2, 3, 4], [4, 3, 2, 1]])
    assert kendalls_w(opposite)[0] == pytest.approx(0.0)


# Five runs ranking four regions, three of the runs with a tie (two regions peaking at the
# same probe step): the ties correction matters here.
TIED = np.array([[1, 2.5, 2.5, 4], [1, 2, 3, 4], [1.5, 1.5, 3, 4], [1, 2, 3.5, 3.5], [2, 1, 3, 4]])


def test_kendalls_w_with_ties_is_friedmans_from_scipy_and_pingouin():
    w, p = kendalls_w(TIED)
    m, n = TIED.shape
    friedman = sps.friedmanchisquare(*TIED.T)
    assert w == pytest.approx(friedman.statistic / (m * (n - 1)), rel=1e-12)
    assert p == pytest.approx(friedman.pvalue, rel=1e-12)
    wide = pd.DataFrame(TIED, columns=[f"r{i}" for i in range(n)])
    ping = pg.friedman(wide).iloc[0]
    assert w == pytest.approx(ping["W"], rel=1e-12)
    assert p == pytest.approx(ping["p_unc"], rel=1e-12)
    # the formula without the correction gives a lower W: the defect this replaces
    sums = TIED.sum(axis=0)
    uncorrected = 12 * ((sums - sums.mean()) ** 2).sum() / (m**2 * (n**3 - n))
    assert uncorrected < w - 0.01


def test_kendalls_w_undefined_cases_are_nan():
    assert np.isnan(kendalls_w(np.array([[1, 2, 3]]))[0])  # one rater
    assert np.isnan(kendalls_w(np.array([[1, 2], [1, 2]]))[0])  # two items
    assert np.isnan(kendalls_w(np.full((3, 4), 2.0))[0])  # every item ties


def test_chapter5_sd_is_the_sample_sd_as_in_chapter8():
    from latentim.iac.summary import _mean_sd

    values = np.array([0.1, 0.3, 0.35])
    assert _mean_sd(values)["sd"] == pytest.approx(pd.Series(values).std())  # ddof = 1
    assert _mean_sd(values)["sd"] != pytest.approx(float(np.std(values)))
    assert np.isnan(_mean_sd(np.array([0.2]))["sd"])
