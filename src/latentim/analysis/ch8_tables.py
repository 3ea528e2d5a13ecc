"""Chapter 8's tables and statistical analyses: pure functions, DataFrames in and out.

Inputs are the frames of :mod:`latentim.analysis.record_reader`: ``wmse`` is
``with_run_info(weighted_probe_errors(probes), runs)`` (one row per run and probe step),
``steps`` the per-step records. Nothing here reads or writes files or draws.
"""

from __future__ import annotations

import itertools
import string
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.analysis.record_reader import region_count, region_labels
from latentim.analysis.thesis_values import FIG8_2B_ALPHA, KRUSKAL_INTERVAL
from latentim.reporting.smoothing import THESIS_WINDOW, SmoothingMode, moving_average
from latentim.reporting.statistics import (
    LEVENE_ALPHA,
    PosthocChoice,
    compare_groups,
    kendalls_w,
    kruskal_wallis,
    mann_whitney,
    stars,
)

TRIO: tuple[str, ...] = ("latent", "effect", "random")
SHORT = {"latent": "L", "effect": "E", "state": "S", "action": "A", "random": "R"}
# Our level where the thesis says "significant" or "not significant" without one (Table 8.2's
# italics, Sections 8.4.1 and 8.4.3's first step).
SIGNIFICANCE_LEVEL = 0.05


def last_step(wmse: pd.DataFrame) -> pd.DataFrame:
    """The rows of each run's last probe step (the tables' "last exploration step")."""
    idx = wmse.groupby("run_id")["step"].idxmax()
    return wmse.loc[idx].reset_index(drop=True)


def summary_over_steps(wmse: pd.DataFrame, by: str = "method", value: str = "wmse") -> pd.DataFrame:
    """Mean, std (ddof = 1) and number of runs of ``value`` per (``by``, step): Figure 8.2(a)."""
    g = wmse[wmse["step"] >= 0].groupby([by, "step"])[value]
    return g.agg(mean="mean", std="std", n="count").reset_index()


def _pair_key(a: str, b: str) -> str:
    return f"{SHORT.get(a, a)}_{SHORT.get(b, b)}"


def significance_over_steps(
    wmse: pd.DataFrame,
    methods: Sequence[str] = TRIO,
    test: PosthocChoice = "auto",
    levene_alpha: float = LEVENE_ALPHA,
) -> pd.DataFrame:
    """Figure 8.2(b): at every probe step, ANOVA over ``methods`` then the post-hoc pairs
    (``test="auto"``: Tukey HSD unless Levene's p is below ``levene_alpha``, then
    Games-Howell).

    One row per step: step, F, p_anova, levene_p, test (tukey / games-howell), and for
    each pair (a, b) ``diff_<A>_<B>`` (mean_a - mean_b) and ``p_<A>_<B>``; ``*_reason``
    columns say why a test is undefined at that step ("" where it is defined).
    """
    rows = []
    for step, sub in wmse[wmse["method"].isin(methods)].groupby("step", sort=True):
        if step < 0:
            continue
        cmp = compare_groups(sub, "wmse", "method", list(methods), test, levene_alpha)
        row: dict[str, object] = {
            "step": int(step),
            "F": cmp.anova.f,
            "p_anova": cmp.anova.p,
            "levene_p": cmp.levene.p,
            "test": cmp.pairs["test"].iloc[0] if len(cmp.pairs) else "",
            "anova_reason": cmp.anova.reason,
            "levene_reason": cmp.levene.reason,
            "posthoc_reason": _first_reason(cmp.pairs),
        }
        for rec in cmp.pairs.itertuples():
            key = _pair_key(str(rec.a), str(rec.b))
            row[f"diff_{key}"] = rec.diff
            row[f"p_{key}"] = rec.p
        rows.append(row)
    return pd.DataFrame(rows)


def first_step_staying_significant(
    significance: pd.DataFrame,
    pair: tuple[str, str] = ("latent", "effect"),
    alpha: float = FIG8_2B_ALPHA,
) -> int | None:
    """The first probe step from which ``pair[0]`` stays significantly below ``pair[1]``.

    Every probe step from the returned one to the last must have p < ``alpha`` and a
    negative difference (the first method better). None if the last step already fails.

    >>> sig = pd.DataFrame({"step": [0, 10, 20, 30], "p_L_E": [0.5, 1e-4, 0.2, 1e-5],
    ...                     "diff_L_E": [-1, -1, -1, -1]})
    >>> first_step_staying_significant(sig)
    30
    """
    key = _pair_key(*pair)
    if significance.empty or f"p_{key}" not in significance:
        return None
    sig = significance.sort_values("step")
    ok = (sig[f"p_{key}"] < alpha).to_numpy() & (sig[f"diff_{key}"] < 0).to_numpy()
    if not ok[-1]:
        return None
    failing = np.flatnonzero(~ok)
    start = 0 if failing.size == 0 else int(failing[-1]) + 1
    return int(sig["step"].iloc[start])


def _comparison_row(
    final: pd.DataFrame, methods: Sequence[str], test: PosthocChoice, levene_alpha: float
) -> dict:
    cmp = compare_groups(final, "wmse", "method", list(methods), test, levene_alpha)
    row: dict[str, object] = {
        "F": cmp.anova.f,
        "df_between": cmp.anova.df_between,
        "df_within": cmp.anova.df_within,
        "p_anova": cmp.anova.p,
        "levene_p": cmp.levene.p,
        "anova_reason": cmp.anova.reason,
        "levene_reason": cmp.levene.reason,
    }
    for m in methods:
        vals = final.loc[final["method"] == m, "wmse"]
        row[f"n_{m}"] = int(vals.count())
        row[f"mu_{m}"] = float(vals.mean()) if len(vals) else float("nan")
        row[f"sd_{m}"] = float(vals.std()) if len(vals) > 1 else float("nan")
    for rec in cmp.pairs.itertuples():
        key = _pair_key(str(rec.a), str(rec.b))
        row[f"diff_{key}"] = rec.diff
        row[f"p_{key}"] = rec.p
        row[f"stars_{key}"] = rec.stars
        row[f"reason_{key}"] = rec.reason
    row["posthoc"] = cmp.pairs["test"].iloc[0] if len(cmp.pairs) else ""
    row["lowest_significant"] = lowest_significant(cmp.pairs, row, methods)
    return row


def _first_reason(pairs: pd.DataFrame) -> str:
    """The reason of the first undefined post-hoc pair ("" when every pair is defined)."""
    reasons = [r for r in pairs.get("reason", pd.Series(dtype=object)) if r]
    return str(reasons[0]) if reasons else ""


def lowest_significant(
    pairs: pd.DataFrame, means: dict, methods: Sequence[str], alpha: float = SIGNIFICANCE_LEVEL
) -> str | None:
    """The method with the lowest mean if it differs from every other one at ``alpha``
    (Table 8.2's italics), else None."""
    mus = {m: means.get(f"mu_{m}", float("nan")) for m in methods}
    finite = {m: v for m, v in mus.items() if np.isfinite(v)}
    if len(finite) < 2:
        return None
    best = min(finite, key=lambda m: finite[m])
    mine = pairs[(pairs["a"] == best) | (pairs["b"] == best)]
    if len(mine) == len(finite) - 1 and bool((mine["p"] < alpha).all()):
        return best
    return None


def table8_1(
    wmse: pd.DataFrame,
    methods: Sequence[str] = TRIO,
    test: PosthocChoice = "tukey",
    levene_alpha: float = LEVENE_ALPHA,
) -> pd.DataFrame:
    """Table 8.1: per epsilon, ANOVA F over ``methods`` at the last step, means, Tukey pairs.

    The thesis applies Tukey's HSD here; ``levene_p`` is reported so that the reader sees
    whether its equal-variance assumption holds (``test="auto"`` switches as in 8.2, at
    ``levene_alpha``).
    """
    final = last_step(wmse)
    rows = []
    for eps, sub in final.groupby("epsilon", sort=True):
        rows.append({"epsilon": float(eps), **_comparison_row(sub, methods, test, levene_alpha)})
    return pd.DataFrame(rows)


def table8_2(
    wmse: pd.DataFrame,
    methods: Sequence[str] = TRIO,
    test: PosthocChoice = "tukey",
    levene_alpha: float = LEVENE_ALPHA,
) -> pd.DataFrame:
    """Table 8.2: per region count, mean / std of the last-step weighted MSE, pairwise
    differences with stars (ANOVA + Tukey HSD, or as in 8.2 with ``test="auto"``), and the
    lowest significant mean."""
    final = last_step(wmse)
    rows = []
    for k, sub in final.groupby("n_regions", sort=True):
        rows.append({"n_regions": int(k), **_comparison_row(sub, methods, test, levene_alpha)})
    return pd.DataFrame(rows)


STRATEGY_CHANNELS = {"dy_cm": "mae_dy_cm", "dphi_deg": "mae_dphi_deg"}


def strategy_tests(
    wmse: pd.DataFrame, strategies: Sequence[str] = ("ime", "fc", "sgs")
) -> pd.DataFrame:
    """Section 8.4.3: at the last step, Mann-Whitney U on the dy error (cm) and dphi_z error
    (degrees) between strategies: "the error of a is less than that of b" (one-sided) and
    the two-sided p beside it. SGS runs of every selected region are pooled. ``reason``
    says why the test is undefined ("" where it is defined), ``min_p_less`` is the
    smallest one-sided p that samples of these sizes can give."""
    final = last_step(wmse)
    rows = []
    for channel, col in STRATEGY_CHANNELS.items():
        for i, a in enumerate(strategies):
            for b in strategies[i + 1 :]:
                xa = final.loc[final["strategy"] == a, col].to_numpy()
                xb = final.loc[final["strategy"] == b, col].to_numpy()
                less = mann_whitney(xa, xb, "less")
                two = mann_whitney(xa, xb, "two-sided")
                rows.append(
                    dict(
                        channel=channel, a=a, b=b,
                        n_a=int(xa.size), n_b=int(xb.size),
                        mean_a=float(np.mean(xa)) if xa.size else float("nan"),
                        mean_b=float(np.mean(xb)) if xb.size else float("nan"),
                        U=less.u, p_less=less.p, stars=stars(less.p), p_two_sided=two.p,
                        reason=less.reason, min_p_less=less.min_p,
                    )
                )  # fmt: skip
    return pd.DataFrame(rows)


def region_purity(regions: pd.DataFrame) -> pd.DataFrame:
    """Per region: size, label, aperture / object / lifted shares, dphi spread (regions.parquet)."""
    cols = [
        "method", "n_regions", "region", "label", "n_points",
        "share_closed", "share_half_open", "share_open",
        "share_cup", "share_cylinder", "share_sphere", "share_lifted", "dphi_std_deg",
    ]  # fmt: skip
    present = [c for c in cols if c in regions.columns]
    out = regions[present].sort_values(["method", "n_regions", "region"]).reset_index(drop=True)
    return out.assign(name=[f"R{int(r) + 1}" for r in out["region"]])


# ---------------------------------------------------------------- learning progress (8.3)


@dataclass(frozen=True)
class LPCube:
    """LP of every region of a set of runs: ``lp[run, region, step]`` on exploration steps."""

    run_ids: np.ndarray
    steps: np.ndarray
    lp: np.ndarray
    labels: dict[int, str]


def lp_cube(
    steps: pd.DataFrame,
    run_ids: Sequence[int],
    n_regions: int,
    labels: dict[int, str] | None = None,
) -> LPCube:
    """Gather the exploration-phase LP of ``run_ids`` into a [run, region, step] array.

    Missing (run, region, step) cells stay NaN.
    """
    ids = np.asarray(sorted(run_ids), dtype=np.int64)
    sub = steps[steps["run_id"].isin(ids) & (steps["step"] >= 0)]
    step_axis = np.sort(sub["step"].unique()).astype(np.int64)
    cube = np.full((ids.size, n_regions, step_axis.size), np.nan)
    ri = np.searchsorted(ids, sub["run_id"].to_numpy())
    si = np.searchsorted(step_axis, sub["step"].to_numpy())
    reg = sub["region"].to_numpy().astype(np.int64)
    keep = reg < n_regions
    cube[ri[keep], reg[keep], si[keep]] = sub["lp"].to_numpy(dtype=float)[keep]
    names = labels or {k: f"R{k + 1}" for k in range(n_regions)}
    return LPCube(ids, step_axis, cube, names)


def cube_for(
    runs: pd.DataFrame, steps: pd.DataFrame, regions: pd.DataFrame, method: str
) -> LPCube | None:
    """The LP cube of the runs of ``method`` at the region count they explored
    (read from the records by ``region_count``); None without one."""
    k = region_count(runs, method)
    if k is None:
        return None
    sel = runs[(runs["method"] == method) & (runs["n_regions"] == k)]
    return lp_cube(steps, sel["run_id"].tolist(), k, region_labels(regions, method, k))


def mean_lp(
    cube: LPCube, window: int = THESIS_WINDOW, mode: SmoothingMode = "centred"
) -> tuple[np.ndarray, np.ndarray]:
    """Figure 8.4: mean and std over runs of each region's LP per step, then smoothed
    (the thesis's order: "calculating the mean and the variances ... then smoothing")."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(cube.lp, axis=0)
        std = np.nanstd(cube.lp, axis=0, ddof=1) if cube.lp.shape[0] > 1 else np.zeros_like(mean)
    return moving_average(mean, window, mode), moving_average(std, window, mode)


def lp_kruskal(
    cube: LPCube, interval: tuple[int, int] = KRUSKAL_INTERVAL
) -> tuple[float, float, int, pd.DataFrame]:
    """Section 8.3's Kruskal-Wallis over the regions' LP on steps in ``interval`` (inclusive).

    One sample per run and region: the run's mean LP over the interval (samples then are
    independent runs, not autocorrelated steps). Returns H, p, df and the per-region medians
    (with a ``reason`` column: why H is undefined, "" where it is defined).
    """
    lo, hi = interval
    mask = (cube.steps >= lo) & (cube.steps <= hi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        per_run = np.nanmean(cube.lp[:, :, mask], axis=2)  # [run, region]
        medians = np.nanmedian(per_run, axis=0) if per_run.size else np.nan
        means = np.nanmean(per_run, axis=0) if per_run.size else np.nan
    res = kruskal_wallis([per_run[:, r] for r in range(per_run.shape[1])])
    summary = pd.DataFrame(
        {
            "region": np.arange(per_run.shape[1]),
            "label": [cube.labels.get(r, f"R{r + 1}") for r in range(per_run.shape[1])],
            "median_lp": medians,
            "mean_lp": means,
            "reason": res.reason,
        }
    )
    return res.h, res.p, res.df, summary


def leader_points(mean: np.ndarray, step_axis: np.ndarray, min_segment: int = 5) -> pd.DataFrame:
    """The points A, B, C, ... of Figure 8.4, defined reproducibly.

    The leader at a step is the region with the maximum smoothed mean LP. Runs of the same
    leader shorter than ``min_segment`` steps are dropped as flicker and neighbouring runs of
    one leader merged; each remaining run gives one point, at the step where the leader's
    margin over the runner-up is largest. Columns: point, step, leader, start, end, margin.

    >>> m = np.array([[3, 3, 3, 0, 0, 0], [0, 1, 0, 2, 5, 2.0]])
    >>> leader_points(m, np.arange(6), min_segment=2)[["point", "step", "leader"]].values.tolist()
    [['A', 0, 0], ['B', 4, 1]]
    """
    valid = ~np.all(np.isnan(mean), axis=0)
    filled = np.where(np.isnan(mean), -np.inf, mean)
    leader = np.where(valid, np.argmax(filled, axis=0), -1)
    segments: list[list[int]] = []  # [leader, start index, end index (inclusive)]
    for i, who in enumerate(leader):
        if who < 0:
            continue
        if segments and segments[-1][0] == who and segments[-1][2] == i - 1:
            segments[-1][2] = i
        else:
            segments.append([int(who), i, i])
    kept: list[list[int]] = []
    for seg in segments:
        if seg[2] - seg[1] + 1 < min_segment:
            continue
        if kept and kept[-1][0] == seg[0]:
            kept[-1][2] = seg[2]
        else:
            kept.append(list(seg))
    rows = []
    for n, (who, start, end) in enumerate(kept):
        window = filled[:, start : end + 1]
        others = np.delete(window, who, axis=0)
        margin = window[who] - (others.max(axis=0) if others.size else 0.0)
        best = start + int(np.argmax(margin))
        name = string.ascii_uppercase[n] if n < 26 else f"P{n}"
        rows.append(
            dict(
                point=name, step=int(step_axis[best]), leader=who,
                start=int(step_axis[start]), end=int(step_axis[end]),
                margin=float(margin.max()),
            )
        )  # fmt: skip
    return pd.DataFrame(rows, columns=["point", "step", "leader", "start", "end", "margin"])


def point_tests(
    cube: LPCube,
    points: pd.DataFrame,
    window: int = THESIS_WINDOW,
    mode: SmoothingMode = "centred",
) -> pd.DataFrame:
    """Mann-Whitney U (two-sided) between every pair of regions at each point.

    Samples: each run's LP smoothed with the same window, at the point's step. Rows:
    point, step, a, b (a has the higher mean), mean_a, mean_b, U, p, stars, reason (why p
    is undefined, "" where it is defined), min_p (the smallest p these run counts allow).
    """
    smoothed = moving_average(cube.lp, window, mode)  # [run, region, step]
    rows = []
    for pt in points.itertuples():
        col = int(np.searchsorted(cube.steps, pt.step))
        values = smoothed[:, :, col]
        means = np.nanmean(values, axis=0)
        order = [int(r) for r in np.argsort(-np.nan_to_num(means, nan=-np.inf))]
        for i, a in enumerate(order):
            for b in order[i + 1 :]:
                res = mann_whitney(values[:, a], values[:, b])
                rows.append(
                    dict(
                        point=pt.point, step=int(pt.step), a=a, b=b,
                        label_a=cube.labels.get(a, f"R{a + 1}"),
                        label_b=cube.labels.get(b, f"R{b + 1}"),
                        mean_a=float(means[a]), mean_b=float(means[b]),
                        U=res.u, p=res.p, stars=stars(res.p), reason=res.reason,
                        min_p=res.min_p,
                    )
                )  # fmt: skip
    return pd.DataFrame(rows)


def point_orderings(tests: pd.DataFrame, alpha: float = 0.05) -> pd.DataFrame:
    """One line per point: regions by decreasing mean LP, each ``>`` (significant at
    ``alpha``) or ``~`` (not) with the stars of the consecutive pair, e.g.
    ``l_pinch >* l_power >*** n_pinch ~ns n_push``."""
    rows = []
    for (point, step), sub in tests.groupby(["point", "step"], sort=True):
        order: list[int] = []
        for a, b in zip(sub["a"], sub["b"], strict=True):
            for r in (a, b):
                if r not in order:
                    order.append(int(r))
        # regions sorted by mean: the first 'a' of each pair list is already descending
        means = dict(zip(sub["a"], sub["mean_a"], strict=True)) | dict(
            zip(sub["b"], sub["mean_b"], strict=True)
        )
        order = sorted(order, key=lambda r: -means[r])
        label = dict(zip(sub["a"], sub["label_a"], strict=True)) | dict(
            zip(sub["b"], sub["label_b"], strict=True)
        )
        text = label[order[0]]
        for hi, lo in itertools.pairwise(order):
            rec = sub[(sub["a"] == hi) & (sub["b"] == lo)].iloc[0]
            sign = ">" if rec["p"] < alpha else "~"
            text += f" {sign}{rec['stars']} {label[lo]}"
        rows.append(dict(point=point, step=int(step), ordering=text, leader=label[order[0]]))
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class DevelopmentalOrder:
    """The order in which regions reach their LP peak, on the mean curve and per run."""

    mean_order: list[int]
    mean_peaks: dict[int, int]
    per_run: pd.DataFrame  # run_id, region, peak_step, rank
    kendall_w: float
    kendall_p: float
    share_same_as_mean: float
    share_same_first: float
    precedence: pd.DataFrame  # [i, j] = share of runs where i peaks before j


def developmental_order(
    cube: LPCube, window: int = THESIS_WINDOW, mode: SmoothingMode = "centred"
) -> DevelopmentalOrder:
    """Order of the regions by the step of their (smoothed) LP peak, and its consistency.

    On the mean curve: the argmax step of each region's smoothed mean LP. Per run: the same
    on the run's smoothed LP. Consistency: Kendall's W of the runs' peak ranks (1 = all runs
    agree), the share of runs with exactly the mean order / the same first region, and the
    precedence matrix (share of runs in which the row region peaks before the column one).
    """
    from scipy.stats import rankdata

    mean, _ = mean_lp(cube, window, mode)
    k = cube.lp.shape[1]
    filled_mean = np.where(np.isnan(mean), -np.inf, mean)
    mean_peaks = {r: int(cube.steps[int(np.argmax(filled_mean[r]))]) for r in range(k)}
    mean_order = sorted(range(k), key=lambda r: (mean_peaks[r], r))
    smoothed = np.where(np.isnan(sm := moving_average(cube.lp, window, mode)), -np.inf, sm)
    peak_idx = np.argmax(smoothed, axis=2)  # [run, region]
    peak_steps = cube.steps[peak_idx]
    ranks = (
        np.vstack([rankdata(row) for row in peak_steps]) if len(peak_steps) else np.zeros((0, k))
    )
    w, p = kendalls_w(ranks) if len(ranks) else (float("nan"), float("nan"))
    run_orders = [tuple(int(r) for r in np.lexsort((np.arange(k), row))) for row in peak_steps]
    same = float(np.mean([o == tuple(mean_order) for o in run_orders])) if run_orders else np.nan
    first = float(np.mean([o[0] == mean_order[0] for o in run_orders])) if run_orders else np.nan
    names = [cube.labels.get(r, f"R{r + 1}") for r in range(k)]
    before = (
        (peak_steps[:, :, None] < peak_steps[:, None, :]).mean(axis=0)
        if len(peak_steps)
        else np.full((k, k), np.nan)
    )
    per_run = pd.DataFrame(
        {
            "run_id": np.repeat(cube.run_ids, k),
            "region": np.tile(np.arange(k), len(cube.run_ids)),
            "peak_step": peak_steps.ravel(),
            "rank": ranks.ravel(),
        }
    )
    return DevelopmentalOrder(
        mean_order, mean_peaks, per_run, w, p, same, first,
        pd.DataFrame(before, index=names, columns=names),
    )  # fmt: skip
