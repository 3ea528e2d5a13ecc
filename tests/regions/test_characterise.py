"""Region characterisation (Section 8.1): shares, lifted share, dphi spread, labels."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.regions.characterise import characterise_regions, describe


def test_shares_by_hand() -> None:
    labels = np.array([0, 0, 0, 0, 1, 1])
    profiles = characterise_regions(
        labels,
        3,
        aperture=np.array([1, 1, 1, 2, 0, 0]),
        object_type=np.array([0, 0, 1, 2, 2, 2]),
        dz=np.array([0.2, 0.06, 0.04, 0.3, 0.0, 0.0]),
        dphi=np.zeros(6),
        lifted_threshold_m=0.05,
    )
    r0, r1, r2 = profiles
    assert r0.n_points == 4 and r1.n_points == 2 and r2.n_points == 0
    assert r0.aperture_shares == (0.0, 0.75, 0.25)
    assert r0.object_shares == (0.5, 0.25, 0.25)
    assert r0.share_lifted == 0.75  # 0.2, 0.06, 0.3 are above 5 cm
    assert r0.label == "l_pinch"
    assert r1.aperture_shares == (1.0, 0.0, 0.0) and r1.label == "n_push"
    assert r2.label == "empty" and np.isnan(r2.share_lifted)


def test_lifted_threshold_is_respected() -> None:
    args = dict(aperture=np.array([2, 2]), object_type=np.array([0, 0]), dphi=np.zeros(2))
    dz = np.array([0.04, 0.08])
    assert characterise_regions(np.zeros(2, int), 1, dz=dz, **args)[0].share_lifted == 0.5
    p = characterise_regions(np.zeros(2, int), 1, dz=dz, lifted_threshold_m=0.1, **args)[0]
    assert p.share_lifted == 0.0 and p.label == "n_power"


def test_dphi_spread_is_circular() -> None:
    # +-179 degrees are 2 degrees apart, not 358: the spread must be small
    dphi = np.radians([179.0, -179.0, 179.0, -179.0])
    p = characterise_regions(
        np.zeros(4, int),
        1,
        aperture=np.zeros(4, int),
        object_type=np.zeros(4, int),
        dz=np.zeros(4),
        dphi=dphi,
    )[0]
    assert p.dphi_std_deg == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize(
    ("shares", "lifted", "label"),
    [
        ((0.0, 0.0, 1.0), 0.9, "l_power"),
        ((0.0, 0.0, 1.0), 0.1, "n_power"),
        ((0.1, 0.7, 0.2), 0.5, "l_pinch"),
        ((0.4, 0.3, 0.3), 0.0, "n_mixed"),
    ],
)
def test_describe(shares: tuple[float, ...], lifted: float, label: str) -> None:
    assert describe(np.array(shares), lifted, label_share=0.6) == label
