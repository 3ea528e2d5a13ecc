"""Section 8.1's verdict, stated precisely: the right five kinds, and objects near uniform.

Thesis Section 8.1 describes each latent region by its end-effector configuration and
whether it lifts, and says it has "a uniform distribution in all [other] features". Two
verdicts stand side by side:

* **kinds** (today's, unchanged): the latent regions' descriptive labels are the thesis's
  five kinds, one each (``l_pinch, l_power, n_pinch, n_power, n_push``);
* **strict**: the kinds are right **and** every region's object shares are near uniform:
  each of cup, cylinder and sphere within ``1/3 ± OBJECT_SHARE_TOLERANCE`` (0.1).

Why 1/3 ± 0.1, fixed from the text and the data set before any paper-scale number: the
collection crosses every object with every aperture and action (interaction i has
(object, aperture) = i mod 9, docs/tabletop.md), so the data set's object shares are 1/3
each and "uniform" means a region keeps them; ± 0.1 (a share in [0.233, 0.433]) lets
through the unevenness a region of a few thousand points gets from physics (a lifted
sphere and a lifted cup are not equally common) while refusing a region that is mostly
one object (a half of it cups, 0.5, fails). The demo's numbers played no part.

**Purity** is the share of a region's points of its dominant kind. ``regions.parquet``
holds the marginal shares only (aperture, lifted), so three columns are reported:
``purity_aperture`` (the dominant aperture's share), ``purity_lift`` (the share on the
label's side: lifted for ``l_``, not lifted for ``n_``) and ``purity_kind_min`` =
max(0, purity_aperture + purity_lift − 1), the share that is certainly of the kind (the
joint share lies between it and the smaller of the two).

>>> uniform_objects((0.30, 0.30, 0.40)), uniform_objects((0.80, 0.10, 0.10))
(True, False)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES
from latentim.report.claims import DIFFERS, REPRODUCED, UNTESTABLE, Claim
from latentim.report.thesis import chapter8 as thesis_values

# Section 8.1 names the five kinds of latent region that Section 8.3 then orders.
THESIS_KINDS: tuple[str, ...] = tuple(sorted(thesis_values.DEVELOPMENTAL_ORDER))
UNIFORM_SHARE = 1 / len(OBJECT_NAMES)  # the data set's share of each object
OBJECT_SHARE_TOLERANCE = 0.1
OBJECT_COLUMNS: tuple[str, ...] = tuple(f"share_{o}" for o in OBJECT_NAMES)
APERTURE_COLUMNS: tuple[str, ...] = tuple(f"share_{a}" for a in APERTURE_NAMES)
WHERE = "Sec. 8.1"
KINDS_CLAIM = "The latent regions are the thesis's five kinds, one each"
STRICT_CLAIM = "The latent regions are the thesis's five kinds with near-uniform objects"


def uniform_objects(shares: Sequence[float], tolerance: float = OBJECT_SHARE_TOLERANCE) -> bool:
    """Every object share within ``1/3 ± tolerance`` (False when a share is unknown)."""
    values = np.asarray(shares, dtype=float)
    return bool(np.isfinite(values).all() and (np.abs(values - UNIFORM_SHARE) <= tolerance).all())


def _columns(df: pd.DataFrame, columns: Sequence[str]) -> np.ndarray:
    """[N, len(columns)] floats of ``df``; NaN for a column it lacks."""
    nan = np.full(len(df), np.nan)
    return np.column_stack([df[c].to_numpy(dtype=float) if c in df else nan for c in columns])


def region_uniformity(purity: pd.DataFrame) -> pd.DataFrame:
    """Per region of ``ch8_tables.region_purity``: object shares, the three purities, the
    largest object deviation from 1/3 and ``objects_uniform``. Rows without object shares
    (an older ``regions.parquet``) get NaN and ``objects_uniform`` False."""
    keys = [c for c in ("method", "n_regions", "region", "name", "label", "n_points")
            if c in purity]  # fmt: skip
    out = purity[keys].reset_index(drop=True)
    objects = _columns(purity, OBJECT_COLUMNS)
    top = _columns(purity, APERTURE_COLUMNS).max(axis=1, initial=-np.inf)
    top = np.where(np.isfinite(top), top, np.nan)
    lifted = _columns(purity, ("share_lifted",))[:, 0]
    labels = purity["label"].astype(str) if "label" in purity else pd.Series("", purity.index)
    lift_side = np.where(labels.str.startswith("l_").to_numpy(), lifted, 1.0 - lifted)
    for i, c in enumerate(OBJECT_COLUMNS):
        out[c] = objects[:, i]
    out["purity_aperture"] = top
    out["purity_lift"] = lift_side
    out["purity_kind_min"] = np.maximum(0.0, top + lift_side - 1.0)
    out["max_object_deviation"] = np.abs(objects - UNIFORM_SHARE).max(axis=1, initial=0.0)
    out.loc[~np.isfinite(objects).all(axis=1), "max_object_deviation"] = np.nan
    out["objects_uniform"] = [uniform_objects(row) for row in objects]
    return out


def kinds_claim(kinds: tuple[str, ...]) -> Claim:
    """Today's verdict: the latent regions' labels are the thesis's five kinds, one each."""
    ok = tuple(sorted(kinds)) == THESIS_KINDS
    return Claim(
        WHERE,
        KINDS_CLAIM,
        ", ".join(THESIS_KINDS),
        ", ".join(kinds) if kinds else "no region labels",
        (REPRODUCED if ok else DIFFERS) if kinds else UNTESTABLE,
    )


def strict_claim(latent: pd.DataFrame) -> Claim:
    """The strict verdict on the latent regions (``region_uniformity`` rows, R1..Rk): the
    five kinds and every region's objects within 1/3 ± 0.1; untestable without labels or
    object shares."""
    thesis = (f"{', '.join(THESIS_KINDS)}; each a uniform distribution in the other "
              f"features (objects within 1/3 ± {OBJECT_SHARE_TOLERANCE:g})")  # fmt: skip
    rows = latent.sort_values("region") if "region" in latent else latent
    kinds = tuple(str(v) for v in rows.get("label", pd.Series(dtype=object)))
    objects = rows[[c for c in OBJECT_COLUMNS if c in rows]].to_numpy(dtype=float)
    if not kinds or objects.shape[1] < len(OBJECT_COLUMNS) or not np.isfinite(objects).all():
        why = "no region labels" if not kinds else "no object shares in regions.parquet"
        return Claim(WHERE, STRICT_CLAIM, thesis, why, UNTESTABLE)
    kinds_ok = tuple(sorted(kinds)) == THESIS_KINDS
    uneven = [
        f"R{int(r) + 1} {label}: " + ", ".join(
            f"{o} {100 * s:.0f}%" for o, s in zip(OBJECT_NAMES, shares, strict=True))
        for r, label, shares in zip(rows["region"], kinds, objects, strict=True)
        if not uniform_objects(shares)
    ]  # fmt: skip
    ours = ("kinds right" if kinds_ok else "kinds differ") + "; " + (
        f"objects uneven in {len(uneven)} of {len(kinds)} ({'; '.join(uneven)})"
        if uneven else f"objects within 1/3 ± {OBJECT_SHARE_TOLERANCE:g} in all {len(kinds)}"
    )  # fmt: skip
    return Claim(WHERE, STRICT_CLAIM, thesis, ours,
                 REPRODUCED if kinds_ok and not uneven else DIFFERS)  # fmt: skip
