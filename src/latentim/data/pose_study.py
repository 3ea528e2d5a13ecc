"""The poses behind the rotation effect: do pushed objects tip, and what does each reading say?

The data set stores the effect, not the object's two poses, so how a turn was read cannot be
checked afterwards. This study re-simulates interactions of a world (the same (seed, index)
give the same interaction as in the data set, Section 7.2) and keeps both poses, to answer
the questions of issue 22's item 3:

* ``tilt_deg``: the angle between the body's z axis before and after (the swing of the
  relative rotation); a cup or cylinder that fell over reads about 90°;
* ``rotation_deg``: the angle of the whole relative rotation R_last R_firstᵀ;
* one column per reading of :data:`latentim.envs.tabletop.rotation.READINGS` (dphi_z, deg).

All readings agree for a body that stays upright (tilt ≈ 0); where they disagree, the body
tipped or rolled. A study is small (tens of interactions per cell): it asks how, not how much.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop.interaction import TableTopSimulator, combination, sample_interaction
from latentim.envs.tabletop.rotation import READINGS, relative_rotation

TIPPED_DEG = 45.0  # a body whose z axis turned further than this lies on its side


def tilt_deg(q_rel: np.ndarray) -> float:
    """Angle [deg] between the world z axis and its image under the (w, x, y, z) rotation:
    R[2, 2] = 1 - 2 (x² + y²).

    >>> round(tilt_deg(np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])), 6)
    90.0
    >>> tilt_deg(np.array([np.cos(0.3), 0, 0, np.sin(0.3)]))  # a pure turn about z
    0.0
    """
    _, x, y, _ = q_rel
    return float(np.rad2deg(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1.0, 1.0))))


def rotation_deg(q_rel: np.ndarray) -> float:
    """Angle [deg] of the whole rotation (w, x, y, z), in [0, 180]."""
    return float(np.rad2deg(2 * np.arccos(min(1.0, abs(float(q_rel[0]))))))


def pose_study(
    cfg: TableTopConfig,
    seed: int,
    cells: Iterable[tuple[str, str]],
    per_cell: int,
    max_index: int = 100_000,
) -> pd.DataFrame:
    """One row per valid interaction of the first ``per_cell`` indices of each
    (object, aperture) cell; columns: object, aperture, index, flags, dx_cm, dy_cm, dz_cm,
    tilt_deg, rotation_deg, tipped and one ``<reading>_deg`` per reading."""
    if per_cell < 1:
        raise ValueError(f"per_cell = {per_cell}: give at least 1")
    wanted = {c: 0 for c in cells}
    unknown = [c for c in wanted if c[0] not in cfg.objects or c[1] not in cfg.apertures]
    if unknown:
        raise ValueError(f"cells {unknown}: not (object, aperture) pairs of this world")
    sim = TableTopSimulator(cfg)
    rows = []
    for index in range(max_index):
        if all(n >= per_cell for n in wanted.values()):
            break
        cell = combination(cfg, index)
        if wanted.get(cell, per_cell) >= per_cell:
            continue
        wanted[cell] += 1
        r = sim.run(sample_interaction(cfg, seed, index))
        if r.flags:
            continue
        q0, q1 = r.first_pose[3:], r.last_pose[3:]
        rel = relative_rotation(q0, q1)
        d = (r.last_pose[:3] - r.first_pose[:3]) * 100
        tilt = tilt_deg(rel)
        row = {
            "object": cell[0],
            "aperture": cell[1],
            "index": index,
            "dx_cm": d[0],
            "dy_cm": d[1],
            "dz_cm": d[2],
            "tilt_deg": tilt,
            "rotation_deg": rotation_deg(rel),
            "tipped": tilt > TIPPED_DEG,
        }
        for name, read in READINGS.items():
            row[f"{name}_deg"] = float(np.rad2deg(read(q0, q1, cell[0])))
        rows.append(row)
    return pd.DataFrame(rows)


def summarise(study: pd.DataFrame) -> pd.DataFrame:
    """Per object x aperture x (tipped or upright): n, median tilt and median |dphi_z| of
    every reading."""
    readings = [c for c in study.columns if c.endswith("_deg") and c[:-4] in READINGS]
    agg: dict[str, tuple[str, object]] = {
        "n": ("index", "size"),
        "median_tilt_deg": ("tilt_deg", "median"),
        "median_dxy_cm": ("dxy_cm", "median"),
    }
    for c in readings:
        agg[f"median_abs_{c}"] = (f"abs_{c}", "median")
    frame = study.assign(
        dxy_cm=np.hypot(study["dx_cm"], study["dy_cm"]),
        **{f"abs_{c}": study[c].abs() for c in readings},
    )
    return frame.groupby(["object", "aperture", "tipped"], sort=True).agg(**agg).reset_index()


__all__ = ["TIPPED_DEG", "pose_study", "rotation_deg", "summarise", "tilt_deg"]
