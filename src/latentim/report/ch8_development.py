"""Section 8.3's analyses: learning progress per region (the LP cube), Kruskal-Wallis over
an interval, the points A-D where the leading region changes, and the developmental order.

Pure functions, DataFrames and arrays in and out (cf. :mod:`latentim.report.ch8_tables`).
"""

from __future__ import annotations

import itertools
import string
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from latentim.report.records import region_count, region_labels
from latentim.report.thesis.chapter8 import KRUSKAL_INTERVAL
from latentim.smoothing import THESIS_WINDOW, SmoothingMode, moving_average
from latentim.statistics import kendalls_w, kruskal_wallis, mann_whitney, stars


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
