"""Section 8.1: what each region holds, and a descriptive label for reports only.

Per region: the share of each aperture and each object, the share lifted
(dz above a threshold), the circular spread of dphi_z. The label (``l_pinch``,
``n_power``, ``n_push``, ...) follows the thesis's names: ``l_``/``n_`` for a lifted
share at or above / below one half, then ``push`` (closed), ``pinch`` (half-open),
``power`` (open) when one aperture holds at least ``label_share`` of the region,
else ``mixed``. The learner never reads it.

>>> import numpy as np
>>> p = characterise_regions(np.array([0, 0, 1]), 2, aperture=np.array([1, 1, 0]),
...     object_type=np.array([0, 1, 2]), dz=np.array([0.1, 0.2, 0.0]), dphi=np.zeros(3))
>>> [r.label for r in p], p[0].share_lifted
(['l_pinch', 'n_push'], 1.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import circstd

from latentim.envs.tabletop.names import APERTURE_NAMES, OBJECT_NAMES

APERTURE_SKILL = {"closed": "push", "half_open": "pinch", "open": "power"}


@dataclass(frozen=True)
class RegionProfile:
    region: int
    n_points: int
    aperture_shares: tuple[float, ...]  # in APERTURE_NAMES order
    object_shares: tuple[float, ...]  # in OBJECT_NAMES order
    share_lifted: float
    dphi_std_deg: float
    label: str


def describe(aperture_shares: np.ndarray, share_lifted: float, label_share: float = 0.6) -> str:
    """The thesis-style name of a region from its aperture shares and lifted share."""
    if not np.isfinite(share_lifted):
        return "empty"
    lift = "l" if share_lifted >= 0.5 else "n"
    top = int(np.argmax(aperture_shares))
    skill = APERTURE_SKILL[APERTURE_NAMES[top]] if aperture_shares[top] >= label_share else "mixed"
    return f"{lift}_{skill}"


def characterise_regions(
    labels: np.ndarray,
    n_regions: int,
    *,
    aperture: np.ndarray,
    object_type: np.ndarray,
    dz: np.ndarray,
    dphi: np.ndarray,
    lifted_threshold_m: float = 0.05,
    label_share: float = 0.6,
) -> list[RegionProfile]:
    """One profile per region 0..n_regions-1 (empty regions get NaN shares, label "empty").

    ``dz`` in metres, ``dphi`` in radians; the spread of dphi is the circular standard
    deviation (scipy.stats.circstd) in degrees, since dphi wraps at +-180 degrees.
    """
    profiles = []
    lifted = np.asarray(dz) > lifted_threshold_m
    for r in range(n_regions):
        m = np.asarray(labels) == r
        n = int(m.sum())
        if n == 0:
            nan3 = (float("nan"),) * 3
            profiles.append(RegionProfile(r, 0, nan3, nan3, float("nan"), float("nan"), "empty"))
            continue
        ap = np.bincount(aperture[m], minlength=len(APERTURE_NAMES))[: len(APERTURE_NAMES)] / n
        ob = np.bincount(object_type[m], minlength=len(OBJECT_NAMES))[: len(OBJECT_NAMES)] / n
        share_lifted = float(lifted[m].mean())
        spread = float(np.degrees(circstd(np.asarray(dphi)[m], high=np.pi, low=-np.pi)))
        profiles.append(
            RegionProfile(
                region=r,
                n_points=n,
                aperture_shares=tuple(float(v) for v in ap),
                object_shares=tuple(float(v) for v in ob),
                share_lifted=share_lifted,
                dphi_std_deg=spread,
                label=describe(ap, share_lifted, label_share),
            )
        )
    return profiles
