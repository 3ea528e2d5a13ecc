"""The statistical tests of Sections 8.2-8.4, with the post-hoc choice of Section 8.2.

* one-way ANOVA over methods, then pairwise post-hoc tests: Tukey's HSD when Levene's
  test does not reject equal variances at ``alpha`` (0.05), Games-Howell otherwise;
* Kruskal-Wallis over regions (Section 8.3); Mann-Whitney U for pairs (8.3, 8.4.3),
  two-sided or one-sided ("the error of IME is less than FC's");
* significance stars: ``***`` p < 0.001, ``**`` p < 0.01, ``*`` p < 0.05, ``ns``.

Pure functions on arrays / DataFrames (scipy and pingouin do the arithmetic).

>>> stars(0.0004), stars(0.004), stars(0.04), stars(0.4)
('***', '**', '*', 'ns')
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
import pingouin as pg
from scipy import stats

Alternative = Literal["two-sided", "less", "greater"]
PosthocChoice = Literal["auto", "tukey", "games-howell"]
LEVENE_ALPHA = 0.05


def stars(p: float) -> str:
    """Significance stars as in Table 8.2 (NaN -> ``"n/a"``)."""
    if p is None or not np.isfinite(p):
        return "n/a"
    if p < 0.001:
        return "***"
    if p < 0.01:
        return "**"
    if p < 0.05:
        return "*"
    return "ns"


def _clean(x: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.asarray(x, dtype=float).ravel()
    return arr[np.isfinite(arr)]


@dataclass(frozen=True)
class AnovaResult:
    """One-way ANOVA: F(df_between, df_within), p."""

    f: float
    p: float
    df_between: int
    df_within: int


def one_way_anova(groups: Sequence[Sequence[float] | np.ndarray]) -> AnovaResult:
    """One-way ANOVA over groups (non-finite values dropped); NaN result if undefined.

    >>> r = one_way_anova([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    >>> round(r.f, 3), r.df_between, r.df_within
    (13.5, 1, 4)
    """
    clean = [_clean(g) for g in groups]
    clean = [g for g in clean if g.size > 0]
    n = sum(g.size for g in clean)
    k = len(clean)
    if k < 2 or n - k < 1:
        return AnovaResult(float("nan"), float("nan"), max(k - 1, 0), max(n - k, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # constant groups: scipy warns and returns nan/inf
        res = stats.f_oneway(*clean)
    return AnovaResult(float(res.statistic), float(res.pvalue), k - 1, n - k)


@dataclass(frozen=True)
class LeveneResult:
    """Levene's test of equal variances; ``equal`` = not rejected at ``alpha``."""

    w: float
    p: float
    equal: bool


def levene(
    groups: Sequence[Sequence[float] | np.ndarray],
    alpha: float = LEVENE_ALPHA,
    center: Literal["mean", "median"] = "median",
) -> LeveneResult:
    """Levene's test (Brown-Forsythe median centring by default, robust to skew).

    Degenerate input (all groups constant) counts as equal variances.
    """
    clean = [_clean(g) for g in groups]
    if any(g.size < 2 for g in clean):
        return LeveneResult(float("nan"), float("nan"), True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.levene(*clean, center=center)
    p = float(res.pvalue)
    return LeveneResult(float(res.statistic), p, bool(not np.isfinite(p) or p >= alpha))


def posthoc_pairs(
    data: pd.DataFrame,
    dv: str,
    between: str,
    order: Sequence[str],
    test: PosthocChoice = "auto",
    levene_alpha: float = LEVENE_ALPHA,
) -> pd.DataFrame:
    """Pairwise post-hoc comparisons of ``dv`` between the levels in ``order``.

    ``test="auto"`` is Section 8.2's rule: Tukey HSD if Levene's test keeps equal variances
    at ``levene_alpha``, else Games-Howell. One row per pair (a, b) with a before b in
    ``order``: a, b, mean_a, mean_b, diff (= mean_a - mean_b), p, stars, test.
    """
    sub = data[data[between].isin(order)][[between, dv]].dropna()
    present = [g for g in order if (sub[between] == g).sum() > 0]
    groups = [sub.loc[sub[between] == g, dv].to_numpy() for g in present]
    chosen = test
    if test == "auto":
        chosen = "tukey" if levene(groups, levene_alpha).equal else "games-howell"
    rows = []
    if len(present) >= 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if chosen == "tukey":
                table = pg.pairwise_tukey(data=sub, dv=dv, between=between)
                pcol = "p_tukey"
            else:
                table = pg.pairwise_gameshowell(data=sub, dv=dv, between=between)
                pcol = "pval"
        lookup = {
            (a, b): float(p) for a, b, p in zip(table["A"], table["B"], table[pcol], strict=True)
        }
        means = {g: float(np.mean(x)) for g, x in zip(present, groups, strict=True)}
        for i, a in enumerate(present):
            for b in present[i + 1 :]:
                p = lookup.get((a, b), lookup.get((b, a), float("nan")))
                rows.append((a, b, means[a], means[b], means[a] - means[b], p, stars(p), chosen))
    return pd.DataFrame(rows, columns=["a", "b", "mean_a", "mean_b", "diff", "p", "stars", "test"])


@dataclass(frozen=True)
class GroupComparison:
    """ANOVA + Levene + the chosen post-hoc pairs for one set of groups."""

    anova: AnovaResult
    levene: LeveneResult
    pairs: pd.DataFrame


def compare_groups(
    data: pd.DataFrame,
    dv: str,
    between: str,
    order: Sequence[str],
    test: PosthocChoice = "auto",
    levene_alpha: float = LEVENE_ALPHA,
) -> GroupComparison:
    """Section 8.2's procedure: one-way ANOVA, then post-hoc pairs (see :func:`posthoc_pairs`)."""
    groups = [data.loc[data[between] == g, dv].to_numpy() for g in order]
    return GroupComparison(
        one_way_anova(groups),
        levene(groups, levene_alpha),
        posthoc_pairs(data, dv, between, order, test, levene_alpha),
    )


@dataclass(frozen=True)
class KruskalResult:
    """Kruskal-Wallis H(df), p."""

    h: float
    p: float
    df: int


def kruskal_wallis(groups: Sequence[Sequence[float] | np.ndarray]) -> KruskalResult:
    """Kruskal-Wallis H test over groups (non-finite values dropped)."""
    clean = [g for g in (_clean(x) for x in groups) if g.size > 0]
    if len(clean) < 2:
        return KruskalResult(float("nan"), float("nan"), max(len(clean) - 1, 0))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # all values identical: scipy warns, gives NaN
            res = stats.kruskal(*clean)
    except ValueError:  # older scipy raises on all-identical values
        return KruskalResult(float("nan"), float("nan"), len(clean) - 1)
    return KruskalResult(float(res.statistic), float(res.pvalue), len(clean) - 1)


@dataclass(frozen=True)
class MannWhitneyResult:
    """Mann-Whitney U of x against y; ``alternative`` is about x (``"less"``: x < y)."""

    u: float
    p: float
    alternative: str


def mann_whitney(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    alternative: Alternative = "two-sided",
) -> MannWhitneyResult:
    """Mann-Whitney U test; ``alternative="less"`` tests "x is less than y"."""
    a, b = _clean(x), _clean(y)
    if a.size == 0 or b.size == 0:
        return MannWhitneyResult(float("nan"), float("nan"), alternative)
    res = stats.mannwhitneyu(a, b, alternative=alternative)
    return MannWhitneyResult(float(res.statistic), float(res.pvalue), alternative)


def kendalls_w(ranks: np.ndarray) -> tuple[float, float]:
    """Kendall's coefficient of concordance W of ``ranks`` [m raters, n items], and its p.

    W = 12 S / (m^2 (n^3 - n)), S = sum over items of (R_i - mean R)^2 with R_i the rank sum
    (no tie correction); p from chi^2 = m (n - 1) W with n - 1 degrees of freedom.
    1 = every rater (run) gives the same order, 0 = no agreement.

    >>> kendalls_w(np.array([[1, 2, 3], [1, 2, 3]]))
    (1.0, 0.1353352832366127)
    """
    r = np.asarray(ranks, dtype=float)
    m, n = r.shape
    if m < 1 or n < 2:
        return float("nan"), float("nan")
    sums = r.sum(axis=0)
    s = float(((sums - sums.mean()) ** 2).sum())
    w = 12.0 * s / (m**2 * (n**3 - n))
    p = float(stats.chi2.sf(m * (n - 1) * w, n - 1))
    return w, p
