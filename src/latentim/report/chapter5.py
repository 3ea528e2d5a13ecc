"""Chapter 5's section of the HTML report: Figures 5.2-5.5 and the thesis's claims beside ours.

Reads an IAC results folder — one written by ``latentim iac-compare`` (``summary.json``,
``figures/*.png``) or by ``latentim iac-readings`` (``readings.json`` and one such folder
per reading of PE-IAC's split rule) — and judges each claim of Sections 5.4.1-5.4.3 with
the verdicts and badges every report uses (:mod:`latentim.report`).

:func:`chapter5_claims` is pure (a ``summary.json`` in, claims out);
:func:`load_chapter5` reads a folder, :func:`compute_chapter5` computes the section's
content from it and :func:`chapter5_body` draws that as HTML; :func:`add_chapter5` adds the
section to a :class:`~latentim.report.content.Report`; :func:`render_section` gives the
section alone.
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
from latentim.report.thesis import chapter5 as thesis_values
from latentim.iac.agent import METHOD_LABEL
from latentim.report.ch5_figures import readings_figure
from latentim.names import check_stored_name, contained
from latentim.report.claims import (
    DIFFERS,
    MISSING,
    REPRODUCED,
    UNTESTABLE,
    Claim,
    claims_frame,
    count_verdicts,
    verdict_for,
)
from latentim.report.html import (
    badge,
    claims_table,
    esc,
    figure_html,
    figure_png,
    fmt_p,
    section,
    table_html,
)
from latentim.report.content import Report, SectionContent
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
class Chapter5Section(SectionContent):
    """Chapter 5's section: its claims, tables and figures, computed from one folder.

    Its claims are shown in the section (``ch5_claims.csv``), not counted in the summary
    of the report it is part of.
    """

    folder: Chapter5
    claims: list[Claim]
    reading_claims: dict[str, list[Claim]]  # reading of PE-IAC's split rule -> its claims
    test_error: pd.DataFrame
    readings: pd.DataFrame | None  # one row per reading (a readings folder only)


def compute_chapter5(ch5: Chapter5) -> Chapter5Section:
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
    return Chapter5Section(
        tables=tables,
        figures=figures,
        folder=ch5,
        claims=claims,
        reading_claims={r: chapter5_claims(x) for r, x in ch5.reading_summaries.items()},
        test_error=test_error,
        readings=readings,
    )


# ------------------------------------------------------------------ HTML


def _parameters_table(cfg: dict[str, Any], n_seeds: dict[str, int]) -> str:
    rows = [
        dict(parameter=k, thesis=str(v), ours=str(cfg[k]))
        for k, v in thesis_values.PARAMETERS.items()
    ]
    seeds = ", ".join(f"{m}: {k}" for m, k in n_seeds.items())
    n_runs = thesis_values.N_RUNS
    rows.append(
        dict(
            parameter="runs per method",
            thesis="not stated" if n_runs is None else str(n_runs),
            ours=seeds,
        )
    )
    playground = cfg["playground"]
    reverse, keep = thesis_values.FREQUENCY_THRESHOLDS
    rows.append(
        dict(
            parameter="f bands (reverse below, keep from)",
            thesis=f"{reverse:g}, {keep:g}",
            ours=f"{playground['reverse_below']:g}, {playground['keep_from']:g}",
        )
    )
    rows.append(
        dict(
            parameter="A1/A2 border (x)",
            thesis=f"{thesis_values.A1_A2_BORDER:g}",
            ours=f"{playground['sticky_area']['x_max']:g}",
        )
    )
    rows.append(
        dict(
            parameter="pe_aggregate (PE split rule)",
            thesis="5.2.2, see below",
            ours=cfg["pe_aggregate"],
        )
    )
    return table_html(pd.DataFrame(rows), left=["parameter", "thesis", "ours"])


def _verdict_matrix(per_reading: dict[str, list[Claim]]) -> str:
    names = list(per_reading)
    first = per_reading[names[0]]
    rows = []
    for i, c in enumerate(first):
        row = {"where": esc(c.where), "claim": esc(c.claim)}
        for name in names:
            other = per_reading[name]
            row[name] = badge(other[i].verdict) if i < len(other) else "—"
        rows.append(row)
    df = pd.DataFrame(rows)
    return table_html(df, left=["where", "claim"], raw=list(df.columns))


def chapter5_body(content: Chapter5Section, png: dict[str, bytes]) -> str:
    """The section's inner HTML; ``png`` holds the report's rendered figures (readings)."""
    ch5 = content.folder
    summary = ch5.summary
    counts = count_verdicts(content.claims, (REPRODUCED, DIFFERS, UNTESTABLE, MISSING))
    size = summary["config"]["playground"]["size"]
    out = [
        f"<p>From <code>{esc(ch5.source)}</code>: PE-IAC (split by potential error) against "
        f"V-IAC (split by variance, Oudeyer et al.) in the {size:g}×{size:g} playground, "
        "Section 5.3. " + ", ".join(f"{badge(v)} {k}" for v, k in counts.items() if k) + ".</p>",
        "<h3>Thesis claims beside ours</h3>",
        claims_table(content.claims),
        "<p class='note'>Verdicts: one-sided Mann-Whitney U over seeds at α = "
        f"{ALPHA:g} where a claim compares the methods (untestable when so few seeds cannot "
        f"reach α); an f cut counts as at a band edge within {NEAR_THRESHOLD}, a cut as "
        f"near an area border within {near_border(summary['config']):.2f} (half the spacing "
        'of the candidate cuts); "trees cut on f" means more than half of them. '
        "The thesis gives no numbers for these claims (its figures are lost), so "
        "the verdicts judge the claims, not values. Why each choice: docs/iac.md.</p>",
        "<h3>Parameters</h3>",
        _parameters_table(summary["config"], summary["n_seeds"]),
        "<h3>Test error (Figure 5.5)</h3>",
        table_html(
            content.test_error,
            formats={c: fmt_p for c in ("p (two-sided)", "p (PE < V)")},
        ),
    ]
    for stem, data in ch5.figures.items():
        key = "fig5_2_tree" if stem.startswith("fig5_2_tree") else stem
        caption = FIGURE_CAPTIONS.get(key, stem)
        if key == "fig5_2_tree":
            caption += f" Ours: {stem.removeprefix('fig5_2_tree_').replace('_', ', ')}."
        out.append(figure_html(data, caption))
    missing = [k for k in FIGURE_CAPTIONS if not any(f.startswith(k) for f in ch5.figures)]
    if missing:
        out.append(
            "<p class='note'>Not in the folder: "
            + ", ".join(f"<code>{esc(m)}</code>" for m in missing)
            + " (rerun <code>latentim iac-compare</code> on it).</p>"
        )
    if content.readings is not None:
        out.append("<h3>The three readings of PE-IAC's split rule (5.2.2)</h3>")
        out.append(
            '<p>5.2.2 defines pe<sub>j,i</sub> as "the sum of the errors of each child region '
            "is divided into the length of the exemplar set, and the minimum of these two "
            'values is taken", and sums up: "the pair with the lowest total potential '
            "error is selected\". <code>min_child_mean</code>: min of each child's mean error; "
            "<code>min_child</code>: min of the children's error sums divided by the parent's "
            "size; <code>sum_children</code>: both children's errors summed. The main results "
            f"above use <code>{esc(summary['config']['pe_aggregate'])}</code>; why it is the "
            "default: docs/iac.md.</p>"
        )
        out.append(table_html(content.readings, left=["reading", "where they fall"]))
        if "ch5_readings" in png:
            out.append(
                figure_html(
                    png["ch5_readings"],
                    "PE-IAC under each reading: (a) test error (V-IAC does not depend on the "
                    "reading); (b) the f value of every cut on f.",
                )
            )
        out.append("<h4>Verdicts under each reading</h4>")
        out.append(_verdict_matrix(content.reading_claims))
    return "".join(out)


def add_chapter5(report: Report, iac_dir: Path) -> None:
    """Put Chapter 5's section (first, before Chapter 8's), tables and figures into ``report``."""
    report.add(ANCHOR, TITLE, compute_chapter5(load_chapter5(iac_dir)), first=True)


def render_section(iac_dir: Path, dpi: int = 110) -> str:
    """Chapter 5's ``<section>`` alone, figures embedded, from an IAC results folder."""
    content = compute_chapter5(load_chapter5(iac_dir))
    png = {name: figure_png(fig, dpi) for name, fig in content.figures.items()}
    return section(ANCHOR, TITLE, chapter5_body(content, png))
