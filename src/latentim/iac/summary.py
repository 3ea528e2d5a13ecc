"""Chapter 5 summary: test error per training size with Mann-Whitney U tests, tree statistics.

``summarise`` is pure (runs -> tables as plain dicts); ``write_report`` writes
``summary.md`` (with the figures), ``summary.json`` and ``test_errors.csv``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from latentim.config.iac import IACConfig
from latentim.envs.playground2d import Playground2D
from latentim.iac.agent import METHOD_LABEL
from latentim.iac.evaluation import SM_DIM_NAMES, RunResult
from latentim.statistics import mann_whitney, sample_sd, stars


def error_frame(runs: dict[str, list[RunResult]]) -> pd.DataFrame:
    """One row per (method, seed, training size, test set) with its MSE."""
    rows = []
    for method, results in runs.items():
        for r in results:
            for i, size in enumerate(r.training_sizes):
                for j, mse in enumerate(r.test_mse[i]):
                    rows.append(
                        {
                            "method": method,
                            "seed": r.seed,
                            "training_size": size,
                            "test_set": j,
                            "mse": float(mse),
                        }
                    )
    return pd.DataFrame(rows)


def _mean_sd(x: np.ndarray) -> dict[str, float]:
    return {"mean": float(np.mean(x)), "sd": float(sample_sd(x)), "n": int(x.size)}


def summarise(config: IACConfig, runs: dict[str, list[RunResult]]) -> dict[str, Any]:
    """The numbers of Section 5.4: per-size tests, cut dimensions, A3 leaves, area errors.

    The unit of the Mann-Whitney U test is a seed (its MSE averaged over the test sets).
    """
    out: dict[str, Any] = {"n_seeds": {m: len(rs) for m, rs in runs.items()}}
    per_seed = {m: np.stack([r.test_mse.mean(axis=1) for r in rs]) for m, rs in runs.items()}
    sizes = next(iter(runs.values()))[0].training_sizes
    table = []
    for i, size in enumerate(sizes):
        row: dict[str, Any] = {"training_size": size}
        for m in runs:
            row[m] = _mean_sd(per_seed[m][:, i])
        if "pe" in runs and "v" in runs:
            two = mann_whitney(per_seed["pe"][:, i], per_seed["v"][:, i], "two-sided")
            less = mann_whitney(per_seed["pe"][:, i], per_seed["v"][:, i], "less")
            row["mann_whitney"] = {"U": two.u, "p_two_sided": two.p, "p_pe_less": less.p}
        table.append(row)
    out["test_error"] = table
    world = Playground2D(config.playground)
    grid = (np.arange(400) + 0.5) * config.playground.size / 400
    gx, gy = np.meshgrid(grid, grid)
    grid_area = world.area_of(gx.ravel(), gy.ravel())
    out["uniform_share_by_area"] = {f"A{a}": float(np.mean(grid_area == a)) for a in (1, 2, 3)}
    trees: dict[str, Any] = {}
    for m, rs in runs.items():
        dims = [d for r in rs for d in r.cuts_on]
        a3_in, a3_out = [], []
        for r in rs:
            i_, o_ = r.a3_leaf_errors(config.a3_leaf_share)
            a3_in += i_
            a3_out += o_
        by_area = {
            a: float(np.mean([r.test_mse_by_area.get(a, np.nan) for r in rs]))
            for a in ("A1", "A2", "A3")
        }
        tail = max(1, len(rs[0].sm) // 5)
        f_tail = np.concatenate([r.sm[-tail:, 2] for r in rs])
        pg = config.playground
        bands = {
            "reverse": float(np.mean(f_tail < pg.reverse_below)),
            "cancel": float(np.mean((f_tail >= pg.reverse_below) & (f_tail < pg.keep_from))),
            "keep": float(np.mean(f_tail >= pg.keep_from)),
        }
        areas = np.concatenate([world.area_of(r.sm[:, 3], r.sm[:, 4]) for r in rs])
        f_cuts = np.array(
            [g["cut_value"] for r in rs for g in r.regions if g["cut_dim"] == 2], dtype=float
        )
        near = np.minimum(abs(f_cuts - pg.reverse_below), abs(f_cuts - pg.keep_from)) <= 0.05
        trees[m] = {
            "per_seed": [_per_seed_tree(config, r, tail) for r in rs],
            "a3_leaf_recent_errors": a3_in,
            "other_leaf_recent_errors": a3_out,
            "f_cut_values": sorted(f_cuts.tolist()),
            "share_of_f_cuts_near_a_threshold": float(near.mean()) if f_cuts.size else None,
            "exemplar_share_by_area": {f"A{a}": float(np.mean(areas == a)) for a in (1, 2, 3)},
            "f_band_share_last_fifth": bands,
            "share_of_trees_cutting_on_f": float(np.mean(["f" in r.cuts_on for r in rs])),
            "splits_per_tree": _mean_sd(np.array([len(r.cuts_on) for r in rs], dtype=float)),
            "cut_dimension_counts": {d: dims.count(d) for d in SM_DIM_NAMES},
            "first_cut": {d: sum(r.cuts_on[:1] == [d] for r in rs) for d in SM_DIM_NAMES},
            "a3_leaves": _mean_sd(np.array(a3_in)) if a3_in else {"mean": None, "sd": None, "n": 0},
            "other_leaves": _mean_sd(np.array(a3_out))
            if a3_out
            else {"mean": None, "sd": None, "n": 0},
            "final_test_mse_by_area": by_area,
        }
    out["trees"] = trees
    out["config"] = config.model_dump(mode="json")
    return out


def _cut(region: dict[str, Any] | None) -> dict[str, Any] | None:
    if region is None or region["cut_dim"] is None:
        return None
    return {"dim": SM_DIM_NAMES[region["cut_dim"]], "value": float(region["cut_value"])}


def _per_seed_tree(config: IACConfig, r: RunResult, tail: int) -> dict[str, Any]:
    """One run's tree facts that the Chapter 5 claims test over seeds (docs/iac.md)."""
    pg = config.playground
    by_id = {g["id"]: g for g in r.regions}
    root = by_id.get(0)
    children = (
        [_cut(by_id.get(root[side])) for side in ("left", "right")]
        if root is not None and root["cut_dim"] is not None
        else []
    )
    f = r.sm[-tail:, 2]
    bands = {
        "reverse": float(np.mean(f < pg.reverse_below)),
        "cancel": float(np.mean((f >= pg.reverse_below) & (f < pg.keep_from))),
        "keep": float(np.mean(f >= pg.keep_from)),
    }
    leaves = [g for g in r.regions if g["is_leaf"]]
    a3_total = sum(g["n_exemplars"] * g["a3_share"] for g in leaves)
    a3_mixed = sum(
        g["n_exemplars"] * g["a3_share"] for g in leaves if g["a3_share"] < config.a3_leaf_share
    )
    return {
        "seed": r.seed,
        "splits": len(r.cuts_on),
        "cuts_on_f": "f" in r.cuts_on,
        "root_cut": _cut(root),
        "root_children_cuts": children,
        "f_band_share_last_fifth": bands,
        "a3_leaves": sum(g["a3_share"] >= config.a3_leaf_share for g in leaves),
        "share_of_a3_exemplars_in_mixed_leaves": a3_mixed / a3_total if a3_total else None,
    }


def _fmt(x: float | None, digits: int = 3) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def render_markdown(
    config: IACConfig, summary: dict[str, Any], figures: dict[str, Path], root: Path
) -> str:
    methods = list(summary["n_seeds"])
    seeds = ", ".join(f"{METHOD_LABEL[m]} {n}" for m, n in summary["n_seeds"].items())
    has_mw = "pe" in methods and "v" in methods
    title = " vs ".join(METHOD_LABEL[m] for m in methods)
    lines = [
        f"# Chapter 5: {title}",
        "",
        f"Seeds per method: {seeds}; "
        f"{config.n_iterations} iterations, split at {config.split_threshold} exemplars, "
        f"epsilon = {config.epsilon}, theta = {config.theta}, tau = {config.tau}, "
        f"k = {config.knn_k}; test: {config.n_test_sets} sets x {config.test_set_size}.",
        f"Open choices (docs/iac.md): pe_aggregate = {config.pe_aggregate}, "
        f"pe_online_order = {config.pe_online_order}, pe_child_errors = {config.pe_child_errors}, "
        f"candidate_position = {config.candidate_position}, {config.n_cut_values} cuts "
        f"({config.cut_placement}), lp_divisor = {config.lp_divisor}.",
        "",
        "## Test error (Fig. 5.5)" + (" and Mann-Whitney U per training size" if has_mw else ""),
        "",
        "Unit: one seed (its MSE averaged over the test sets)."
        + (" p(two-sided) and p(PE < V) are the two-sided and one-sided tests." if has_mw else ""),
        "",
    ]
    columns = ["training size"] + [f"{METHOD_LABEL[m]} mean ± sd" for m in methods]
    if has_mw:
        columns += ["U", "p (two-sided)", "p (PE < V)", ""]
    lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in summary["test_error"]:
        cells = [str(row["training_size"])]
        cells += [f"{_fmt(row[m]['mean'], 4)} ± {_fmt(row[m]['sd'], 2)}" for m in methods]
        if has_mw:
            mw = row["mann_whitney"]
            cells += [
                _fmt(mw["U"], 4),
                _fmt(mw["p_two_sided"]),
                _fmt(mw["p_pe_less"]),
                stars(mw["p_two_sided"]),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Trees",
        "",
        "| | " + " | ".join(METHOD_LABEL[m] for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    t = summary["trees"]

    def trow(label: str, fn: Any) -> None:
        lines.append(f"| {label} | " + " | ".join(fn(t[m]) for m in methods) + " |")

    trow("share of trees with a cut on f", lambda d: f"{d['share_of_trees_cutting_on_f']:.2f}")
    trow(
        "splits per tree (mean ± sd)",
        lambda d: f"{d['splits_per_tree']['mean']:.1f} ± {d['splits_per_tree']['sd']:.1f}",
    )
    trow(
        "f cuts within 0.05 of a frequency threshold "
        f"({config.playground.reverse_below}, {config.playground.keep_from})",
        lambda d: _fmt(d["share_of_f_cuts_near_a_threshold"], 2),
    )
    trow(
        "cuts per dimension (h, v, f, x, y)",
        lambda d: ", ".join(str(d["cut_dimension_counts"][k]) for k in SM_DIM_NAMES),
    )
    trow(
        "first cut (h, v, f, x, y)",
        lambda d: ", ".join(str(d["first_cut"][k]) for k in SM_DIM_NAMES),
    )
    trow(
        f"recent error of A3 leaves (>= {config.a3_leaf_share:.0%} of exemplars in A3)",
        lambda d: f"{_fmt(d['a3_leaves']['mean'])} (n = {d['a3_leaves']['n']})",
    )
    trow(
        "recent error of the other leaves",
        lambda d: f"{_fmt(d['other_leaves']['mean'])} (n = {d['other_leaves']['n']})",
    )
    uniform = " / ".join(f"{v:.2f}" for v in summary["uniform_share_by_area"].values())
    trow(
        f"share of exemplars in A1 / A2 / A3 (uniform sampling: {uniform})",
        lambda d: " / ".join(f"{v:.2f}" for v in d["exemplar_share_by_area"].values()),
    )
    trow(
        "chosen f in the last fifth of a run: reverse / cancel / keep",
        lambda d: " / ".join(f"{v:.2f}" for v in d["f_band_share_last_fifth"].values()),
    )
    for area in ("A1", "A2", "A3"):
        trow(f"final test MSE in {area}", lambda d, a=area: _fmt(d["final_test_mse_by_area"][a]))
    lines += [
        "",
        "Recent error = mean of a leaf's last theta + 1 errors at the end of the run.",
        "",
    ]
    lines += ["## Figures", ""]
    for name, path in figures.items():
        rel = os.path.relpath(path, root)
        lines += [f"### {name}", "", f"![{name}]({rel})", ""]
    return "\n".join(lines)


def write_report(
    config: IACConfig, runs: dict[str, list[RunResult]], figures: dict[str, Path], out_dir: Path
) -> Path:
    """Write summary.md, summary.json and test_errors.csv into ``out_dir``; return summary.md."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(config, runs)
    error_frame(runs).to_csv(out_dir / "test_errors.csv", index=False)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    path = out_dir / "summary.md"
    path.write_text(render_markdown(config, summary, figures, out_dir))
    return path


# ------------------------------------------------------------------ the three PE readings

READING_LABEL = {
    "min_child_mean": "min of the children's mean errors",
    "min_child": "min of the children's error sums / parent size",
    "sum_children": "sum of both children's errors / parent size",
}


def f_cut_places(values: list[float], reverse_below: float, keep_from: float) -> dict[str, int]:
    """Where f cuts fall: within 0.05 of a frequency threshold, between them, or outside."""
    v = np.asarray(values, dtype=np.float64)
    near_low = np.abs(v - reverse_below) <= 0.05
    near_high = np.abs(v - keep_from) <= 0.05
    rest = ~(near_low | near_high)
    return {
        f"below {reverse_below - 0.05:.2f}": int(np.sum(rest & (v < reverse_below))),
        f"near {reverse_below}": int(np.sum(near_low)),
        "between": int(np.sum(rest & (v > reverse_below) & (v < keep_from))),
        f"near {keep_from}": int(np.sum(near_high)),
        f"above {keep_from + 0.05:.2f}": int(np.sum(rest & (v > keep_from))),
    }


def readings_table(summaries: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Side by side, one entry per reading: PE-IAC's trees, f cuts and test errors vs V-IAC."""
    rows = []
    for reading, summary in summaries.items():
        pg = summary["config"]["playground"]
        pe, v = summary["trees"]["pe"], summary["trees"]["v"]
        rows.append(
            {
                "reading": reading,
                "n_seeds": summary["n_seeds"],
                "splits_per_tree": {"pe": pe["splits_per_tree"], "v": v["splits_per_tree"]},
                "share_of_trees_cutting_on_f": pe["share_of_trees_cutting_on_f"],
                "f_cuts": len(pe["f_cut_values"]),
                "f_cut_places": f_cut_places(
                    pe["f_cut_values"], pg["reverse_below"], pg["keep_from"]
                ),
                "f_cut_values": pe["f_cut_values"],
                "first_cut": pe["first_cut"],
                "test_error": summary["test_error"],
            }
        )
    return {"readings": rows}


def render_readings_markdown(table: dict[str, Any], command: str) -> str:
    """The readings table as Markdown (the one in docs/iac.md)."""
    rows = table["readings"]
    lines = [
        "# PE-IAC: the three readings of pe_{j,i} (5.2.2)",
        "",
        f"Command: `{command}`. Each reading is a full comparison in its own folder.",
        "",
        "| reading (`iac.pe_aggregate`) | splits per tree PE / V | PE trees cutting on f "
        "| PE f cuts | where the f cuts fall | PE first cut (h, v, f, x, y) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        sp = r["splits_per_tree"]
        places = ", ".join(f"{k}: {n}" for k, n in r["f_cut_places"].items())
        lines.append(
            f"| `{r['reading']}` ({READING_LABEL.get(r['reading'], '')}) "
            f"| {sp['pe']['mean']:.1f} ± {sp['pe']['sd']:.1f} / "
            f"{sp['v']['mean']:.1f} ± {sp['v']['sd']:.1f} "
            f"| {r['share_of_trees_cutting_on_f']:.2f} | {r['f_cuts']} | {places} "
            f"| {', '.join(str(r['first_cut'][d]) for d in SM_DIM_NAMES)} |"
        )
    lines += [
        "",
        "Test MSE (mean ± sd over seeds; Mann-Whitney U over seeds, PE-IAC against V-IAC):",
        "",
        "| reading | training size | PE-IAC | V-IAC | U | p (two-sided) | p (PE < V) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for row in r["test_error"]:
            mw = row.get("mann_whitney", {})
            lines.append(
                f"| `{r['reading']}` | {row['training_size']} "
                f"| {row['pe']['mean']:.3f} ± {row['pe']['sd']:.3f} "
                f"| {row['v']['mean']:.3f} ± {row['v']['sd']:.3f} "
                f"| {_fmt(mw.get('U'), 4)} | {_fmt(mw.get('p_two_sided'), 2)} "
                f"| {_fmt(mw.get('p_pe_less'), 2)} |"
            )
    return "\n".join(lines) + "\n"
