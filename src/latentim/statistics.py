"""The statistical tests of Sections 8.2-8.4, with the post-hoc choice of Section 8.2.

* one-way ANOVA over methods, then pairwise post-hoc tests: Tukey's HSD when Levene's
  test does not reject equal variances at ``alpha`` (0.05), Games-Howell otherwise;
* Kruskal-Wallis over regions (Section 8.3); Mann-Whitney U for pairs (8.3, 8.4.3),
  two-sided or one-sided ("the error of IME is less than FC's");
* significance stars: ``***`` p < 0.001, ``**`` p < 0.01, ``*`` p < 0.05, ``ns``.

A test whose statistic is undefined for its input (too few values, no variance where the
statistic divides by it) returns NaN and says why in ``reason``; scipy and pingouin
would give ``inf`` and p = 0 there, which would read as overwhelming significance.

Pure functions on arrays / DataFrames (scipy and pingouin do the arithmetic).

>>> stars(0.0004), stars(0.004), stars(0.04), stars(0.4)
('***', '**', '*', 'ns')
"""

from __future__ import annotations

import math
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


def _constant(x: np.ndarray, scale: float | None = None) -> bool:
    """All values equal, up to rounding (1e-10 of ``scale``, by default the largest |x|).

    Rounding matters: the two deviations of ``[0.1, 0.2]`` from its median differ by 1e-17,
    enough for scipy's Levene W to come out finite (p ~ 1e-46) rather than infinite.
    """
    if x.size == 0:
        return True
    size = float(np.max(np.abs(x))) if scale is None else scale
    return bool(np.ptp(x) <= 1e-10 * size)


def sample_sd(values: Sequence[float] | np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """The sample standard deviation (ddof = 1) over ``axis``: the one convention of every
    "± sd" in the report, Chapter 5 and Chapter 8 alike (the spread of the runs as an
    estimate of the spread of all runs, as pandas' ``std`` and the thesis's tables give it).
    NaN with fewer than 2 values, where it is undefined.

    >>> sample_sd([1.0, 2.0, 3.0]), sample_sd([4.0])
    (1.0, nan)
    """
    x = np.asarray(values, dtype=float)
    n = x.size if axis is None else x.shape[axis]
    if n < 2:
        nan = np.full(np.delete(x.shape, axis) if axis is not None else (), np.nan)
        return float(nan) if nan.ndim == 0 else nan
    sd = np.std(x, axis=axis, ddof=1)
    return float(sd) if np.ndim(sd) == 0 else sd


def t_interval(
    mean: np.ndarray | float, std: np.ndarray | float, n: np.ndarray | float, level: float = 0.95
) -> tuple[np.ndarray, np.ndarray]:
    """Student's t interval of a mean from ``n`` values of sample std ``std`` (ddof = 1):
    mean ± t_{(1+level)/2, n-1} · std / sqrt(n); NaN where n < 2.

    >>> low, high = t_interval(1.0, 0.5, 4)
    >>> round(float(low), 4), round(float(high), 4)
    (0.2044, 1.7956)
    """
    m, sd = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    count = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        half = stats.t.ppf(0.5 + level / 2, count - 1) * sd / np.sqrt(count)
    half = np.where(count >= 2, half, np.nan)
    return m - half, m + half


@dataclass(frozen=True)
class AnovaResult:
    """One-way ANOVA: F(df_between, df_within), p."""

    f: float
    p: float
    df_between: int
    df_within: int
    reason: str = ""  # why F is undefined; "" when it is defined

    @property
    def defined(self) -> bool:
        return not self.reason


def one_way_anova(groups: Sequence[Sequence[float] | np.ndarray]) -> AnovaResult:
    """One-way ANOVA over groups (non-finite values dropped); NaN and a reason if undefined.

    F divides by the within-group variance, so it is undefined without within-group
    degrees of freedom or when every group is constant.

    >>> r = one_way_anova([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    >>> round(r.f, 3), r.df_between, r.df_within
    (13.5, 1, 4)
    >>> one_way_anova([[1.0, 1.0], [2.0, 2.0]]).reason
    'no variance within any group: F divides by zero'
    """
    clean = [_clean(g) for g in groups]
    clean = [g for g in clean if g.size > 0]
    n = sum(g.size for g in clean)
    k = len(clean)
    dfs = (max(k - 1, 0), max(n - k, 0))
    nan = float("nan")
    if k < 2:
        return AnovaResult(nan, nan, *dfs, reason=f"{k} group(s) with data: needs 2")
    if n - k < 1:
        return AnovaResult(nan, nan, *dfs, reason="one value per group: no within-group df")
    if all(_constant(g) for g in clean):
        return AnovaResult(nan, nan, *dfs, reason="no variance within any group: F divides by zero")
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
    reason: str = ""  # why W is undefined; "" when it is defined

    @property
    def defined(self) -> bool:
        return not self.reason


def levene(
    groups: Sequence[Sequence[float] | np.ndarray],
    alpha: float = LEVENE_ALPHA,
    center: Literal["mean", "median"] = "median",
) -> LeveneResult:
    """Levene's test (Brown-Forsythe median centring by default, robust to skew).

    W is an ANOVA on the deviations ``|x - centre(group)|``, so it is undefined when those
    do not vary within any group. That is always so with 2 values per group (both lie
    equally far from their centre): scipy then returns W = inf, p = 0. An undefined test
    gives NaN with the reason, and counts as equal variances (Tukey, as in the thesis).

    >>> r = levene([[0, 1], [0, 2], [0, 3]])
    >>> r.w, r.equal, r.reason.split(":")[0]
    (nan, True, '2 values per group')
    """
    clean = [_clean(g) for g in groups]
    nan = float("nan")
    if any(g.size < 2 for g in clean):
        return LeveneResult(nan, nan, True, "a group has fewer than 2 values")
    centre = np.median if center == "median" else np.mean
    deviations = [np.abs(g - centre(g)) for g in clean]
    scale = max(float(np.max(np.abs(g))) for g in clean)
    if all(_constant(d, scale) for d in deviations):
        if all(g.size == 2 for g in clean):
            why = (
                f"2 values per group: both lie equally far from their group's {center}, so "
                "the deviations do not vary and W is infinite (needs 3 or more per group)"
            )
        elif all(_constant(g) for g in clean):
            why = "every group is constant: no spread to compare"
        else:
            why = f"the deviations from each group's {center} do not vary: W is infinite"
        return LeveneResult(nan, nan, True, why)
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
    ``order``: a, b, mean_a, mean_b, diff (= mean_a - mean_b), p, stars, test, reason.
    ``reason`` says why p is undefined (NaN): Tukey's HSD needs within-group degrees of
    freedom and variance (pooled over all groups), Games-Howell a variance from each of
    the two groups (2 or more values each, not both constant); else it is "".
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
        by_name = dict(zip(present, groups, strict=True))
        tukey_reason = _tukey_reason(groups) if chosen == "tukey" else ""
        for i, a in enumerate(present):
            for b in present[i + 1 :]:
                p = lookup.get((a, b), lookup.get((b, a), float("nan")))
                why = tukey_reason or (
                    _games_howell_reason(by_name[a], by_name[b]) if chosen != "tukey" else ""
                )
                if why:
                    p = float("nan")
                d = means[a] - means[b]
                rows.append((a, b, means[a], means[b], d, p, stars(p), chosen, why))
    columns = ["a", "b", "mean_a", "mean_b", "diff", "p", "stars", "test", "reason"]
    return pd.DataFrame(rows, columns=columns)


def _tukey_reason(groups: Sequence[np.ndarray]) -> str:
    """Why Tukey's HSD is undefined for these groups ("" if it is defined)."""
    n = sum(len(g) for g in groups)
    if n - len(groups) < 1:
        return "one value per group: no within-group df"
    if all(_constant(np.asarray(g, dtype=float)) for g in groups):
        return "no variance within any group: the studentized range divides by zero"
    return ""


def _games_howell_reason(x: np.ndarray, y: np.ndarray) -> str:
    """Why Games-Howell is undefined for the pair (x, y) ("" if it is defined)."""
    if min(len(x), len(y)) < 2:
        return "a group has one value: no variance estimate"
    if _constant(np.asarray(x, dtype=float)) and _constant(np.asarray(y, dtype=float)):
        return "both groups are constant: Welch's df divides by zero"
    return ""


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
    reason: str = ""  # why H is undefined; "" when it is defined

    @property
    def defined(self) -> bool:
        return not self.reason


def kruskal_wallis(groups: Sequence[Sequence[float] | np.ndarray]) -> KruskalResult:
    """Kruskal-Wallis H test over groups (non-finite values dropped).

    Undefined (NaN, with the reason) when every value ties (H is 0 / 0) or each group
    holds one value: the ranks are then 1..k in some order and H = k - 1 whatever the data.

    >>> kruskal_wallis([[1.0], [5.0], [2.0]]).reason
    'one value per group: H is always k - 1, whatever the data'
    """
    clean = [g for g in (_clean(x) for x in groups) if g.size > 0]
    k = len(clean)
    nan = float("nan")
    if k < 2:
        return KruskalResult(nan, nan, max(k - 1, 0), f"{k} group(s) with data: needs 2")
    if _constant(np.concatenate(clean)):
        return KruskalResult(nan, nan, k - 1, "every value ties: H is 0 / 0")
    if all(g.size == 1 for g in clean):
        return KruskalResult(
            nan, nan, k - 1, "one value per group: H is always k - 1, whatever the data"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.kruskal(*clean)
    return KruskalResult(float(res.statistic), float(res.pvalue), k - 1)


@dataclass(frozen=True)
class MannWhitneyResult:
    """Mann-Whitney U of x against y; ``alternative`` is about x (``"less"``: x < y)."""

    u: float
    p: float
    alternative: str
    reason: str = ""  # why p is undefined; "" when it is defined
    min_p: float = float("nan")  # the smallest p these sample sizes can give (exact test)

    @property
    def defined(self) -> bool:
        return not self.reason

    def can_reach(self, alpha: float) -> bool:
        """Whether some data of these sizes could give p < ``alpha`` (False: no power at all)."""
        return bool(self.min_p < alpha)


def smallest_mann_whitney_p(n_x: int, n_y: int, alternative: Alternative = "two-sided") -> float:
    """The smallest p of the exact Mann-Whitney test for samples of n_x and n_y values.

    It is that of complete separation, one ordering among C(n_x + n_y, n_x); two-sided
    doubles it. With 2 runs each, p >= 1/6 one-sided: no data can give p < 0.05.

    >>> smallest_mann_whitney_p(2, 2, "less"), smallest_mann_whitney_p(3, 3)
    (0.16666666666666666, 0.1)
    """
    if n_x < 1 or n_y < 1:
        return float("nan")
    one_sided = 1.0 / math.comb(n_x + n_y, n_x)
    return one_sided if alternative != "two-sided" else min(1.0, 2.0 * one_sided)


def smallest_kruskal_p(sizes: Sequence[int]) -> float:
    """The smallest p of the Kruskal-Wallis test (chi^2 approximation, as
    :func:`kruskal_wallis` computes it) for groups of ``sizes``: that of complete
    separation, the ranks of no two groups overlapping, in the order of groups that gives
    the largest H. With 5 groups of 2 runs it is 0.068: no data can give p < 0.01.

    >>> round(smallest_kruskal_p([2] * 5), 3), round(smallest_kruskal_p([3] * 5), 4)
    (0.068, 0.0091)
    """
    from itertools import permutations

    sizes = [int(n) for n in sizes if n > 0]
    k, total = len(sizes), sum(sizes)
    if k < 2 or total <= k:
        return float("nan")
    best = 0.0
    # every order of the group sizes (7 groups: 5040); beyond that, the sorted ones
    orders = (
        set(permutations(sizes)) if k <= 7 else {tuple(sorted(sizes)), tuple(sorted(sizes))[::-1]}
    )
    for order in orders:
        start, h = 0, 0.0
        for n in order:
            mean_rank = start + (n + 1) / 2  # ranks start+1 .. start+n
            h += n * mean_rank**2
            start += n
        best = max(best, 12.0 / (total * (total + 1)) * h - 3.0 * (total + 1))
    return float(stats.chi2.sf(best, k - 1))


def mann_whitney(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    alternative: Alternative = "two-sided",
) -> MannWhitneyResult:
    """Mann-Whitney U test; ``alternative="less"`` tests "x is less than y".

    Undefined (NaN, with the reason) for an empty sample, or when every value of both
    samples ties: the ranks then carry no order (scipy would report p = 1).

    >>> mann_whitney([2.0, 2.0], [2.0, 2.0]).reason
    'every value ties: the ranks carry no order'
    """
    a, b = _clean(x), _clean(y)
    nan = float("nan")
    if a.size == 0 or b.size == 0:
        return MannWhitneyResult(nan, nan, alternative, "a sample is empty")
    if _constant(np.concatenate([a, b])):
        why = "every value ties: the ranks carry no order"
        return MannWhitneyResult(nan, nan, alternative, why)
    res = stats.mannwhitneyu(a, b, alternative=alternative)
    floor = smallest_mann_whitney_p(a.size, b.size, alternative)
    return MannWhitneyResult(float(res.statistic), float(res.pvalue), alternative, "", floor)


def kendalls_w(ranks: np.ndarray) -> tuple[float, float]:
    """Kendall's coefficient of concordance W of ``ranks`` [m raters, n items], and its p.

    Through Friedman's test, whose chi^2 is corrected for ties (thesis Section 8.3 gives
    the order, not the formula): ``scipy.stats.friedmanchisquare`` over the n items,
    W = chi^2 / (m (n - 1)), p from chi^2 with n - 1 degrees of freedom; ``ranks`` may be
    the raw values, each rater's row is ranked (ties averaged). Tied runs are common here
    (two regions that peak at the same probe step), and without the correction W comes
    out too low. 1 = every rater (run) gives the same order, 0 = no agreement. NaN when
    it is undefined: fewer than 2 raters or 3 items (scipy's Friedman test needs 3), or
    every rater ties every item.

    >>> kendalls_w(np.array([[1, 2, 3], [1, 2, 3]]))
    (1.0, 0.1353352832366127)
    >>> w, p = kendalls_w(np.array([[1, 2, 2], [1, 2, 3], [1, 3, 2]]))  # a tie in row 1
    >>> round(w, 4), round(p, 4)
    (0.8182, 0.0859)
    """
    r = np.asarray(ranks, dtype=float)
    nan = float("nan")
    if r.ndim != 2:
        return nan, nan
    m, n = r.shape
    if m < 2 or n < 3 or all(_constant(row) for row in r):
        return nan, nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rows that all tie: scipy divides by zero, gives nan
        res = stats.friedmanchisquare(*r.T)
    chi2 = float(res.statistic)
    if not np.isfinite(chi2):
        return nan, nan
    return chi2 / (m * (n - 1)), float(res.pvalue)
