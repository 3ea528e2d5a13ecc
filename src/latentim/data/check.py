"""``latentim data check``: verify a data set and summarise what the robot did.

Checks the schema, the counts, the value ranges and the absence of NaN; the summary
gives, per object and aperture, the share lifted (dz above the lift threshold), moved
(the object's centre moved more than 1 cm) and flagged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from latentim.config.base import ConfigError
from latentim.data.integrity import HASHED_ARRAYS, verify_integrity
from latentim.data.store import DEPTH_SCALE, InteractionStore
from latentim.envs.tabletop.names import (
    APERTURE_NAMES,
    FLAG_IK_FAILED,
    FLAG_LEFT_TABLE,
    FLAG_UNSTABLE,
    OBJECT_NAMES,
)
from latentim.errors import DataError

MOVED_THRESHOLD = 0.01  # m


@dataclass
class GroupSummary:
    object: str
    aperture: str
    n: int
    lifted: float
    moved: float
    flagged: float
    mean_dz: float


@dataclass
class CheckReport:
    path: Path
    n: int
    n_valid: int
    groups: list[GroupSummary] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    code_version: str = ""
    carrier: str = ""
    verified: bool = True  # every chunk decoded, the index and the hashes matched
    lift_threshold: float = 0.05  # the dz [m] counted as a lift in the summary


def check_store(
    path: str | Path, lift_threshold: float | None = None, depth_rows: int = 2048
) -> CheckReport:
    """Verify the store at ``path``; raise DataError on the first structural problem.

    Value problems (NaN, out-of-range numbers) are collected in ``problems`` so that
    the caller can print them all. ``depth_rows`` evenly spaced images are decoded and
    checked (all of them when the data set is smaller).
    """
    store = InteractionStore.open(path)
    done = store.done()
    store.refuse_lost_done(done)
    if not done.all():
        raise DataError(
            f"{path}: collection incomplete ({int(done.sum())} of {len(done)} chunks done); "
            "rerun the same `latentim collect` command to resume it"
        )
    cfg = store.attrs["config"].get("tabletop", {})
    if not isinstance(cfg, dict):
        raise DataError(f"{Path(path) / 'zarr.json'}: config.tabletop is not a mapping")
    if lift_threshold is None:
        lift_threshold = cfg.get("lift_threshold", 0.05)
        if isinstance(lift_threshold, bool) or not isinstance(lift_threshold, int | float):
            raise DataError(f"{Path(path) / 'zarr.json'}: config.tabletop.lift_threshold is "
                            f"{lift_threshold!r}, not a number")  # fmt: skip
        lift_threshold = float(lift_threshold)
    if not (np.isfinite(lift_threshold) and 0 < lift_threshold <= 1):
        raise ConfigError(f"lift threshold = {lift_threshold!r} m: must lie in (0, 1]")
    integrity = verify_integrity(store)
    if integrity:  # the values of a damaged store are not worth summarising
        return CheckReport(
            Path(path),
            store.n,
            0,
            problems=integrity,
            code_version=str(store.attrs.get("code_version", "")),
            carrier=str(cfg.get("carrier", "")),
            verified=False,
        )
    data = store.interactions()
    n = len(data)
    problems: list[str] = []
    for name in ("object_params", "action", "effect"):
        arr = getattr(data, name)
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            problems.append(
                f"{name}: {int(bad.sum())} rows hold NaN/inf "
                f"(first index {int(data.index[bad][0])})"
            )
    if not np.array_equal(data.index, np.arange(n)):
        problems.append("index: not 0..N-1 in order")
    if data.object_type.min(initial=0) < 0 or data.object_type.max(initial=0) >= len(OBJECT_NAMES):
        problems.append(f"object_type: values outside 0..{len(OBJECT_NAMES) - 1}")
    r_range = cfg.get("path", {}).get("r_path", {"low": 0.26, "high": 0.31})
    r = data.action[:, 0]
    if (r < r_range["low"] - 1e-6).any() or (r > r_range["high"] + 1e-6).any():
        problems.append(f"action r_path: values outside [{r_range['low']}, {r_range['high']}]")
    phi = data.action[:, 1]
    if (phi < 0).any() or (phi > 2 * np.pi + 1e-6).any():
        problems.append("action phi_path: values outside [0, 2 pi]")
    onehot = data.action[:, 2:5]
    if not (np.isin(onehot, (0.0, 1.0)).all() and np.allclose(onehot.sum(axis=1), 1.0)):
        problems.append("action: the aperture part is not one-hot")
    eff = data.effect
    unit = eff[:, 3] ** 2 + eff[:, 4] ** 2
    if not np.allclose(unit, 1.0, atol=1e-4):
        problems.append(
            f"effect: sin^2 + cos^2 != 1 in {int((~np.isclose(unit, 1.0, atol=1e-4)).sum())} rows"
        )
    if (np.abs(eff[:, :3]) > 3.0).any():
        problems.append("effect: a displacement beyond 3 m")
    known = FLAG_IK_FAILED | FLAG_LEFT_TABLE | FLAG_UNSTABLE
    if (data.flags & ~np.uint8(known)).any():
        problems.append("flags: unknown bits set")
    rows = (
        np.unique(np.linspace(0, n - 1, min(n, depth_rows)).astype(np.int64))
        if n
        else np.zeros(0, np.int64)
    )
    depth = np.asarray(data.depth[rows])
    max_depth = float(cfg.get("camera", {}).get("max_depth", 4.0))
    if not np.isfinite(depth).all():
        problems.append("depth: NaN/inf")
    elif depth.size and (depth.min() <= 0 or depth.max() > max_depth + 1 / DEPTH_SCALE):
        problems.append(
            f"depth: values outside (0, {max_depth}] m "
            f"(min {depth.min():.3f}, max {depth.max():.3f})"
        )
    report = CheckReport(
        Path(path),
        n,
        int(data.valid.sum()),
        problems=problems,
        code_version=str(store.attrs.get("code_version", "")),
        carrier=str(cfg.get("carrier", "")),
        lift_threshold=lift_threshold,
    )
    aperture = data.aperture
    objects = cfg.get("objects", list(OBJECT_NAMES))
    apertures = cfg.get("apertures", list(APERTURE_NAMES))
    per = cfg.get("collection", {}).get("n_per_combination")
    if per is not None and n != per * len(objects) * len(apertures):
        problems.append(
            f"count: {n} interactions, config implies {per * len(objects) * len(apertures)}"
        )
    for oname in objects:
        for aname in apertures:
            o, a = OBJECT_NAMES.index(oname), APERTURE_NAMES.index(aname)
            k = int(((data.object_type == o) & (aperture == a)).sum())
            if per is not None and k != per:
                problems.append(f"count: {k} interactions of ({oname}, {aname}), expected {per}")
    if n and not data.valid.any():
        problems.append(f"flags: all {n} interactions are flagged; nothing to learn from")
    for oname in objects:
        for aname in apertures:
            o, a = OBJECT_NAMES.index(oname), APERTURE_NAMES.index(aname)
            group = (data.object_type == o) & (aperture == a)
            if group.any() and not (group & data.valid).any() and data.valid.any():
                problems.append(f"flags: every interaction of ({oname}, {aname}) is flagged")
    moved = np.linalg.norm(eff[:, :3], axis=1) > MOVED_THRESHOLD
    lifted = eff[:, 2] > lift_threshold
    for o, oname in enumerate(OBJECT_NAMES):
        for a, aname in enumerate(APERTURE_NAMES):
            m = (data.object_type == o) & (aperture == a)
            if not m.any():
                continue
            valid = m & data.valid
            report.groups.append(
                GroupSummary(
                    oname,
                    aname,
                    int(m.sum()),
                    lifted=float(lifted[valid].mean()) if valid.any() else 0.0,
                    moved=float(moved[valid].mean()) if valid.any() else 0.0,
                    flagged=float((~data.valid[m]).mean()),
                    mean_dz=float(eff[valid, 2].mean()) if valid.any() else 0.0,
                )
            )
    return report


@dataclass
class FieldDifference:
    field: str
    rows_differing: int
    max_abs_diff: float  # in the field's unit (metres for depth); NaN if not comparable
    note: str = ""


@dataclass
class Comparison:
    """``latentim data check A --against B``: field by field, and both summaries."""

    a: CheckReport
    b: CheckReport
    fields: list[FieldDifference] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        return all(f.rows_differing == 0 and not f.note for f in self.fields)


def compare_stores(
    path_a: str | Path, path_b: str | Path, lift_threshold: float | None = None
) -> Comparison:
    """Compare two data sets interaction by interaction (same indices), field by field.

    Both are checked first (a damaged one is refused); the depth images are compared
    chunk by chunk, so memory stays at one chunk of each.
    """
    a, b = check_store(path_a, lift_threshold), check_store(path_b, lift_threshold)
    for report in (a, b):
        if not report.verified:
            raise DataError(report.problems[0])
    sa, sb = InteractionStore.open(path_a), InteractionStore.open(path_b)
    out = Comparison(a, b)
    if sa.n != sb.n:
        out.fields.append(
            FieldDifference("n", abs(sa.n - sb.n), float("nan"), f"{sa.n} vs {sb.n} interactions")
        )
    n = min(sa.n, sb.n)
    for name in HASHED_ARRAYS:
        rows, worst, note = 0, 0.0, ""
        xa_all, xb_all = sa.array(name), sb.array(name)
        if xa_all.shape[1:] != xb_all.shape[1:]:
            out.fields.append(FieldDifference(name, n, float("nan"),
                              f"shapes {xa_all.shape} vs {xb_all.shape}"))  # fmt: skip
            continue
        step = sa.chunk_size if name == "depth" else n
        for lo in range(0, n, max(step, 1)):
            hi = min(n, lo + step)
            xa = sa.read(name, lo, hi).astype(np.float64)
            xb = sb.read(name, lo, hi).astype(np.float64)
            if name == "depth":
                xa, xb = xa / DEPTH_SCALE, xb / DEPTH_SCALE
            diff = np.abs(xa - xb).reshape(hi - lo, -1)
            rows += int((diff > 0).any(axis=1).sum())
            worst = max(worst, float(diff.max(initial=0.0)))
        out.fields.append(FieldDifference(name, rows, worst, note))
    return out


def print_comparison(
    path_a: str | Path, path_b: str | Path, lift_threshold: float | None = None
) -> int:
    """Print the comparison of two data sets; return the exit code (0 identical, 1 not)."""
    from rich.console import Console
    from rich.table import Table

    cmp = compare_stores(path_a, path_b, lift_threshold)
    console = Console(width=max(Console().width, 130))  # two summaries side by side
    fields = Table(title=f"{path_a} against {path_b}: field by field")
    for col in ("field", "rows differing", "max |difference|", "note"):
        fields.add_column(col, justify="left" if col in ("field", "note") else "right")
    for f in cmp.fields:
        unit = " m" if f.field == "depth" else ""
        worst = "—" if not np.isfinite(f.max_abs_diff) else f"{f.max_abs_diff:.6g}{unit}"
        fields.add_row(f.field, str(f.rows_differing), worst, f.note)
    console.print(fields)
    side = Table(title=f"summaries side by side: A = {path_a}, B = {path_b}")
    columns = [("n", "n", "d"), ("lifted", "lift", ".1%"), ("moved", "moved", ".1%"),
               ("flagged", "flag", ".1%"), ("mean_dz", "dz", "+.3f")]  # fmt: skip
    side.add_column("object")
    side.add_column("aperture")
    for _attr, short, _fmt in columns:
        side.add_column(f"{short} A", justify="right")
        side.add_column(f"{short} B", justify="right")
    groups_a = {(g.object, g.aperture): g for g in cmp.a.groups}
    groups_b = {(g.object, g.aperture): g for g in cmp.b.groups}
    for key in [*groups_a, *(k for k in groups_b if k not in groups_a)]:
        cells = list(key)
        for attr, _short, fmt in columns:
            for groups in (groups_a, groups_b):
                g = groups.get(key)
                cells.append(format(getattr(g, attr), fmt) if g else "—")
        side.add_row(*cells)
    console.print(side)
    if cmp.identical:
        console.print("identical: every field of every interaction is equal")
        return 0
    differing = ", ".join(f.field for f in cmp.fields if f.rows_differing or f.note)
    console.print(f"differ: {differing}")
    return 1
