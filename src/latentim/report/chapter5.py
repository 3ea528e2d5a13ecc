"""Chapter 5 for the report: an IAC results folder read, and the thesis's claims judged.

Reads an IAC results folder — one written by ``latentim iac-compare`` (``summary.json``,
``figures/*.png``) or by ``latentim iac-readings`` (``readings.json`` and one such folder
per reading of PE-IAC's split rule) — and judges each claim of Sections 5.4.1-5.4.3 with
the verdicts and badges every report uses (:mod:`latentim.report`).

:func:`chapter5_claims` is pure (a ``summary.json`` in, claims out);
:func:`load_chapter5` reads a folder and :func:`compute_chapter5` computes the section's
content from it; :mod:`latentim.report.sections.chapter5` draws it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from math import comb
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from latentim.errors import DataError
from latentim.iac.agent import METHOD_LABEL
from latentim.names import check_stored_name, contained
from latentim.report.ch5_figures import readings_figure
from latentim.report.claims import (
    DIFFERS,
    MISSING,
    Claim,
    claims_frame,
    verdict_for,
)
from latentim.report.content import SectionContent
from latentim.report.html import (
    fmt_p,
)
from latentim.report.thesis import chapter5 as thesis_values
from latentim.statistics import mann_whitney

ANCHOR = "ch5"
TITLE = "Chapter 5 — IAC in the 2D playground: PE-IAC vs V-IAC"

# Our choices for judging the claims (docs/iac.md, "The Chapter 5 section of the report").
ALPHA = 0.05  # one-sided Mann-Whitney over seeds
NEAR_THRESHOLD = 0.05  # an f cut "at" 0.33 / 0.66
MAJORITY = 0.5  # "PE-IAC's trees cut on f": more than half of them

FIGURE_CAPTIONS = {
    "fig5_2_tree": "Figure 5.2: region trees (thesis: (a), (b) PE-IAC, (c), (d) V-IAC; "
    "each node: ID, cut dimension, cut value).",
    "fig5_3_frequency": "Figure 5.3: sound frequency f of the chosen SM vectors, smoothed "
    "over a time window (thesis: one run).",
    "fig5_4_region_errors": "Figure 5.4: smoothed error curves of each region, each child's "
    "after its parent's (thesis: (a) PE-IAC, (b) V-IAC).",
    "fig5_5_test_error": "Figure 5.5: mean test error per training size, PE-IAC and V-IAC "
    "(thesis: shaded = variance; ours: ± 1 sd over seeds).",
}


@dataclass
class Chapter5:
    """One IAC results folder, read: the main comparison, its figures, the readings."""

    source: Path
    summary: dict[str, Any]
    figures: dict[str, bytes] = field(default_factory=dict)
    readings: dict[str, Any] | None = None
    reading_summaries: dict[str, dict[str, Any]] = field(default_factory=dict)


# ------------------------------------------------------------------ claims (pure)


def _min_p(n1: int, n2: int) -> float:
    """The smallest one-sided p an exact Mann-Whitney test can give with n1, n2 samples."""
    return 1.0 / comb(n1 + n2, n1) if n1 and n2 else float("nan")


def _testable_p(p: float, n1: int, n2: int) -> float:
    """``p``, or NaN (-> untestable) when no outcome could reach ``ALPHA`` with so few seeds."""
    return p if _min_p(n1, n2) < ALPHA else float("nan")


def _f3(x: float | None) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.3f}"


def _tv_from_bands(bands: dict[str, float], lo: float, hi: float) -> float:
    """Total variation between the chosen f's band shares and uniform f (band widths)."""
    widths = {"reverse": lo, "cancel": hi - lo, "keep": 1.0 - hi}
    return 0.5 * sum(abs(bands[k] - widths[k]) for k in widths)


def chapter5_claims(summary: dict[str, Any]) -> list[Claim]:
    """Each claim of Sections 5.4.1-5.4.3 with our measurement and a verdict."""
    cfg = summary["config"]
    pg = cfg["playground"]
    trees = summary["trees"]
    n = summary["n_seeds"]
    claims: list[Claim] = []
    both = "pe" in trees and "v" in trees
    q = thesis_values.QUOTES

    def missing(where: str, claim: str, key: str, what: str) -> None:
        claims.append(Claim(where, claim, q[key], what, MISSING))

    # ---- Fig. 5.5 / 5.4.3: the test error per training size
    where = "Sec. 5.4.3, Fig. 5.5"
    rows = summary["test_error"]
    if not both:
        missing(where, "PE-IAC's test error below V-IAC's", "pe_better", "only one method run")
    else:
        first = rows[0]
        size0 = first["training_size"]
        diff = abs(first["pe"]["mean"] - first["v"]["mean"])
        no_split = size0 <= cfg["split_threshold"]
        claims.append(
            Claim(
                where,
                f"No difference before the first split ({size0} exemplars)",
                q["no_split"],
                f"PE-IAC {_f3(first['pe']['mean'])}, V-IAC {_f3(first['v']['mean'])} "
                f"(|difference| = {diff:.2g}; split at {cfg['split_threshold']})",
                verdict_for(
                    diff <= 1e-12 * max(1.0, abs(first["v"]["mean"])), 1.0 if no_split else np.nan
                ),
            )
        )
        for row in rows[1:]:
            mw = row["mann_whitney"]
            p = _testable_p(mw["p_pe_less"], n["pe"], n["v"])
            claims.append(
                Claim(
                    where,
                    f"PE-IAC's test error below V-IAC's at {row['training_size']} exemplars",
                    q["pe_better"],
                    f"PE-IAC {_f3(row['pe']['mean'])} ± {row['pe']['sd']:.3f}, V-IAC "
                    f"{_f3(row['v']['mean'])} ± {row['v']['sd']:.3f}; Mann-Whitney "
                    f"p(PE < V) = {fmt_p(mw['p_pe_less'])} ({n['pe']} + {n['v']} seeds)",
                    verdict_for(bool(mw["p_pe_less"] < ALPHA), p),
                )
            )

    # ---- Fig. 5.2 / 5.4.1: what the trees cut
    where = "Sec. 5.4.1, Fig. 5.2"
    if "pe" in trees:
        pe = trees["pe"]
        share = pe["share_of_trees_cutting_on_f"]
        claims.append(
            Claim(
                where,
                "PE-IAC's trees cut on f",
                q["pe_cuts_f"],
                f"{round(share * n['pe'])} of {n['pe']} PE-IAC trees "
                f"({len(pe['f_cut_values'])} f cuts)",
                verdict_for(share > MAJORITY),
            )
        )
        f = np.asarray(pe["f_cut_values"], dtype=np.float64)
        lo, hi = pg["reverse_below"], pg["keep_from"]
        near = np.minimum(abs(f - lo), abs(f - hi)) <= NEAR_THRESHOLD
        others = f[~near]
        rest = (
            f"; the other{'s' if others.size > 1 else ''} at "
            + ", ".join(sorted({_f3(float(x)) for x in others}))
            if 0 < others.size <= 3
            else f"; the others at {_f3(float(others.min()))}-{_f3(float(others.max()))}"
            if others.size
            else ""
        )
        claims.append(
            Claim(
                where,
                f"PE-IAC cuts f where it changes the dynamics ({lo}, {hi})",
                q["f_cuts_at_thresholds"],
                f"{int(near.sum())} of {f.size} f cuts within {NEAR_THRESHOLD} of {lo} or "
                f"{hi}{rest}"
                if f.size
                else "no PE-IAC tree cuts on f",
                verdict_for(bool(f.size) and float(near.mean()) > MAJORITY),
            )
        )
        claims.append(_border_claim(pe["per_seed"], cfg, q["border_cuts"]))
    else:
        missing(where, "PE-IAC's trees cut on f", "pe_cuts_f", "PE-IAC not run")
    if "v" in trees:
        v = trees["v"]
        n_f = round(v["share_of_trees_cutting_on_f"] * n["v"])
        claims.append(
            Claim(
                where,
                "V-IAC never cuts on f",
                q["v_no_f"],
                f"{n_f} of {n['v']} V-IAC trees cut on f ({cfg['n_iterations']} iterations)",
                verdict_for(n_f == 0),
            )
        )
        long_enough = cfg["n_iterations"] >= thesis_values.V_IAC_NO_F_AFTER
        claims.append(
            Claim(
                where,
                f"V-IAC still does not cut on f after {thesis_values.V_IAC_NO_F_AFTER} iterations",
                q["v_no_f_10000"],
                f"{n_f} of {n['v']} trees"
                if long_enough
                else f"our runs stop at {cfg['n_iterations']} iterations",
                verdict_for(n_f == 0, 1.0 if long_enough else np.nan),
            )
        )
    else:
        missing(where, "V-IAC never cuts on f", "v_no_f", "V-IAC not run")

    # ---- Fig. 5.4 / 5.4.2: errors of the A3 regions
    where = "Sec. 5.4.2, Fig. 5.4"
    if "pe" in trees:
        a3 = trees["pe"]["a3_leaf_recent_errors"]
        other = trees["pe"]["other_leaf_recent_errors"]
        if a3 and other:
            mw = mann_whitney(a3, other, "greater")
            ours = (
                f"PE-IAC leaves mostly in A3: recent error {_f3(float(np.mean(a3)))} "
                f"(n = {len(a3)}) vs {_f3(float(np.mean(other)))} for the other leaves "
                f"(n = {len(other)}); Mann-Whitney p(A3 > other) = {fmt_p(mw.p)}"
            )
            verdict = verdict_for(mw.p < ALPHA, _testable_p(mw.p, len(a3), len(other)))
        else:
            ours, verdict = "no PE-IAC leaf lies mostly in A3", DIFFERS
        claims.append(
            Claim(
                where,
                "The error of PE-IAC's A3 region stays high",
                q["a3_error_high"],
                ours,
                verdict,
            )
        )
    if both:
        mixed = {
            m: [
                seed["share_of_a3_exemplars_in_mixed_leaves"]
                for seed in trees[m]["per_seed"]
                if seed["share_of_a3_exemplars_in_mixed_leaves"] is not None
            ]
            for m in ("pe", "v")
        }
        mw = mann_whitney(mixed["v"], mixed["pe"], "greater")
        claims.append(
            Claim(
                where,
                "V-IAC's regions mix in parts of A3 (more than PE-IAC's)",
                q["v_mixes_a3"],
                "share of A3's exemplars in leaves mostly outside A3: V-IAC "
                f"{_f3(float(np.mean(mixed['v'])))}, PE-IAC {_f3(float(np.mean(mixed['pe'])))}"
                f" (mean over seeds); Mann-Whitney p(V > PE) = {fmt_p(mw.p)}",
                verdict_for(mw.p < ALPHA, _testable_p(mw.p, len(mixed["v"]), len(mixed["pe"]))),
            )
        )

        # ---- Fig. 5.3: frequency preference
        lo, hi = pg["reverse_below"], pg["keep_from"]
        tv = {
            m: [
                _tv_from_bands(seed["f_band_share_last_fifth"], lo, hi)
                for seed in trees[m]["per_seed"]
            ]
            for m in ("pe", "v")
        }
        mw = mann_whitney(tv["pe"], tv["v"], "greater")
        claims.append(
            Claim(
                "Sec. 5.4.1, Fig. 5.3",
                "PE-IAC comes to prefer some frequencies, V-IAC does not",
                q["frequency_preference"],
                "distance of the last fifth's chosen f from uniform over the bands "
                f"(total variation): PE-IAC {_f3(float(np.mean(tv['pe'])))}, V-IAC "
                f"{_f3(float(np.mean(tv['v'])))} (mean over seeds); Mann-Whitney "
                f"p(PE > V) = {fmt_p(mw.p)}",
                verdict_for(mw.p < ALPHA, _testable_p(mw.p, len(tv["pe"]), len(tv["v"]))),
            )
        )
    return claims


def near_border(cfg: dict[str, Any]) -> float:
    """How close a cut must be to an area border to count as "at" it: half the spacing of
    the candidate cuts over uniform positions, ``size / (n_cut_values + 1) / 2``
    (0.36 with the thesis's parameters; the thesis's cuts are 0.195 and 0.147 away)."""
    return 0.5 * cfg["playground"]["size"] / (cfg["n_cut_values"] + 1)


def _border_claim(per_seed: list[dict[str, Any]], cfg: dict[str, Any], quote: str) -> Claim:
    """Fig. 5.2(b): the root cut on x near the A1/A2 border, then y near the A1/A3 border."""
    pg = cfg["playground"]
    x_border, y_border = pg["sticky_area"]["x_max"], pg["random_area"]["y_max"]
    tol = near_border(cfg)

    def near(cut: dict[str, Any] | None, dim: str, border: float) -> bool:
        return cut is not None and cut["dim"] == dim and abs(cut["value"] - border) <= tol

    root_x = [seed for seed in per_seed if near(seed["root_cut"], "x", x_border)]
    # the child x >= cut (the right one) holds A1 and A3: the thesis's "3rd region"
    then_y = [seed for seed in root_x if near(seed["root_children_cuts"][1], "y", y_border)]
    (d1, v1), (d2, v2) = thesis_values.FIG5_2B_CUTS
    return Claim(
        "Sec. 5.4.1, Fig. 5.2(b)",
        f"A PE-IAC tree cuts {d1} near the A1/A2 border first, then {d2} near the A1/A3 border",
        quote,
        f"root cut on x within {tol:.2f} of x = {x_border:g} in {len(root_x)} of "
        f"{len(per_seed)} PE-IAC trees, its x-above child then cut on y within {tol:.2f} of "
        f"y = {y_border:g} in {len(then_y)} (thesis: {d1} = {v1}, {d2} = {v2})",
        verdict_for(bool(then_y)),
    )


# ------------------------------------------------------------------ reading the folder


def _read_summary(folder: Path) -> dict[str, Any]:
    path = folder / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(f"{path}: unreadable IAC summary ({err.__class__.__name__})") from None
    trees = summary.get("trees") if isinstance(summary, dict) else None
    if not isinstance(trees, dict) or not all(isinstance(t, dict) for t in trees.values()):
        raise DataError(f"{path}: not an IAC summary (no trees); it is damaged")
    if "config" not in summary or "per_seed" not in next(iter(trees.values()), {}):
        raise DataError(
            f"{path}: written by an older latentim; rerun `latentim iac-compare --out {folder}`"
        )
    return summary


# What each reading of readings.json must hold (summary.readings_table writes them).
_READING_KEYS: tuple[tuple[str, type | tuple[type, ...]], ...] = (
    ("reading", str),
    ("splits_per_tree", dict),
    ("share_of_trees_cutting_on_f", (int, float)),
    ("f_cuts", int),
    ("f_cut_places", dict),
    ("f_cut_values", list),
    ("test_error", list),
)


def _check_readings(payload: object, path: Path) -> list[str]:
    """The reading names of a ``readings.json``, or a DataError (one line) naming what is wrong:
    it is read like every other file, so a damaged or crafted one is refused, not crashed on."""
    rows = payload.get("readings") if isinstance(payload, dict) else None
    if not isinstance(rows, list) or not rows:
        raise DataError(f"{path}: not a readings file (no list of readings); it is damaged")
    names: list[str] = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise DataError(f"{path}: readings[{i}] is a {type(row).__name__}, not a mapping")
        for key, kind in _READING_KEYS:
            value = row.get(key)
            if not isinstance(value, kind) or isinstance(value, bool):
                got = "missing" if key not in row else f"a {type(value).__name__}"
                raise DataError(f"{path}: readings[{i}].{key} is {got}; it is damaged")
        for method in ("pe", "v"):
            split = row["splits_per_tree"].get(method)
            if not isinstance(split, dict) or not isinstance(split.get("mean"), int | float):
                raise DataError(
                    f"{path}: readings[{i}].splits_per_tree.{method}.mean is missing; damaged"
                )
        if not all(isinstance(t, dict) for t in row["test_error"]):
            raise DataError(f"{path}: readings[{i}].test_error holds a non-mapping; damaged")
        names.append(check_stored_name(row["reading"], path, f"readings[{i}].reading"))
    if len(set(names)) != len(names):
        raise DataError(f"{path}: a reading is listed twice ({names}); it is damaged")
    return names


def load_chapter5(iac_dir: Path) -> Chapter5:
    """Read a folder of ``latentim iac-compare`` or ``latentim iac-readings``."""
    iac_dir = Path(iac_dir)
    readings = None
    reading_summaries: dict[str, dict[str, Any]] = {}
    main = iac_dir
    if (iac_dir / "readings.json").is_file():
        try:
            readings = json.loads((iac_dir / "readings.json").read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise DataError(
                f"{iac_dir / 'readings.json'}: unreadable ({err.__class__.__name__})"
            ) from None
        names = _check_readings(readings, iac_dir / "readings.json")
        # each name is a folder of iac_dir: safe (checked above) and resolved inside it
        reading_summaries = {
            r: _read_summary(contained(iac_dir, r, iac_dir / "readings.json")) for r in names
        }
        configured = readings.get("configured")
        main = contained(iac_dir, configured if configured in names else names[0])
    elif not (iac_dir / "summary.json").is_file():
        raise DataError(
            f"--iac {iac_dir}: no summary.json or readings.json there; run "
            f"`latentim iac-compare --out {iac_dir}` first"
        )
    figures = {p.stem: p.read_bytes() for p in sorted((main / "figures").glob("fig5_*.png"))}
    return Chapter5(iac_dir, _read_summary(main), figures, readings, reading_summaries)


# ------------------------------------------------------------------ the section's content


def _test_error_table(summary: dict[str, Any]) -> pd.DataFrame:
    rows = []
    for row in summary["test_error"]:
        out: dict[str, Any] = {"training size": row["training_size"]}
        for m, label in METHOD_LABEL.items():
            if m in row:
                out[f"{label} mean"] = row[m]["mean"]
                out[f"{label} sd"] = row[m]["sd"]
        if "mann_whitney" in row:
            out["U"] = row["mann_whitney"]["U"]
            out["p (two-sided)"] = row["mann_whitney"]["p_two_sided"]
            out["p (PE < V)"] = row["mann_whitney"]["p_pe_less"]
        rows.append(out)
    return pd.DataFrame(rows)


def _readings_frame(readings: dict[str, Any]) -> pd.DataFrame:
    rows = []
    for r in readings["readings"]:
        sp = r["splits_per_tree"]
        out: dict[str, Any] = {
            "reading": r["reading"],
            "splits PE / V": f"{sp['pe']['mean']:.1f} / {sp['v']['mean']:.1f}",
            "PE trees cutting f": r["share_of_trees_cutting_on_f"],
            "PE f cuts": r["f_cuts"],
            "where they fall": ", ".join(f"{k}: {v}" for k, v in r["f_cut_places"].items()),
        }
        for row in r["test_error"][1:]:
            mw = row.get("mann_whitney", {})
            out[f"PE / V at {row['training_size']}"] = (
                f"{row['pe']['mean']:.3f} / {row['v']['mean']:.3f} "
                f"(p = {fmt_p(mw.get('p_two_sided', float('nan')))})"
            )
        rows.append(out)
    return pd.DataFrame(rows)


@dataclass(kw_only=True)
class Chapter5Content(SectionContent):
    """Chapter 5's section: its claims, tables and figures, computed from one folder.

    Its claims are shown in the section (``ch5_claims.csv``), not in the summary's claims
    table (``claims.csv``); the summary's verdict cards count them (``counted_claims``).
    Its figures, drawn by ``iac-compare``, are ``images``: copied into ``figures/``.
    """

    folder: Chapter5
    claims: list[Claim]
    reading_claims: dict[str, list[Claim]]  # reading of PE-IAC's split rule -> its claims
    test_error: pd.DataFrame
    readings: pd.DataFrame | None  # one row per reading (a readings folder only)

    def counted_claims(self) -> list[Claim]:
        return self.claims


def compute_chapter5(ch5: Chapter5) -> Chapter5Content:
    """The section's content: claims, tables (``ch5_*.csv``) and the readings figure."""
    claims = chapter5_claims(ch5.summary)
    test_error = _test_error_table(ch5.summary)
    tables = {"ch5_claims": claims_frame(claims), "ch5_test_error": test_error}
    figures: dict[str, Figure] = {}
    readings = None
    if ch5.readings is not None:
        readings = _readings_frame(ch5.readings)
        tables["ch5_readings"] = readings
        pg = ch5.summary["config"]["playground"]
        figures["ch5_readings"] = readings_figure(
            ch5.readings["readings"], (pg["reverse_below"], pg["keep_from"])
        )
    return Chapter5Content(
        tables=tables,
        figures=figures,
        images=dict(ch5.figures),
        folder=ch5,
        claims=claims,
        reading_claims={r: chapter5_claims(x) for r, x in ch5.reading_summaries.items()},
        test_error=test_error,
        readings=readings,
    )
