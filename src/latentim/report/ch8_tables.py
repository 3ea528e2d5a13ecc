"""Chapter 8's tables and statistical analyses: pure functions, DataFrames in and out.

Inputs are the frames of :mod:`latentim.report.records`: ``wmse`` is
``with_run_info(weighted_probe_errors(probes), runs)`` (one row per run and probe step),
``steps`` the per-step records. Nothing here reads or writes files or draws.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from latentim.report.thesis.chapter8 import FIG8_2B_ALPHA
from latentim.statistics import (
    LEVENE_ALPHA,
    PosthocChoice,
    compare_groups,
    mann_whitney,
    stars,
)

TRIO: tuple[str, ...] = ("latent", "effect", "random")
SHORT = {"latent": "L", "effect": "E", "state": "S", "action": "A", "random": "R"}
# EffectIM's effect-space variants (no "_": a pair's key is "<A>_<B>")
SHORT |= {"effect_position": "Ep", "effect_rotation": "Er"}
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
