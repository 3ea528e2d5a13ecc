"""The pose study: the same interactions as the data set, both poses read (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config import load_config
from latentim.data.pose_study import pose_study, rotation_deg, summarise, tilt_deg
from latentim.envs.tabletop.rotation import READINGS
from latentim.envs.world import default_world


def test_tilt_and_rotation_of_known_rotations() -> None:
    half = np.deg2rad(30) / 2
    about_x = np.array([np.cos(half), np.sin(half), 0, 0])
    about_z = np.array([np.cos(half), 0, 0, np.sin(half)])
    assert tilt_deg(about_x) == pytest.approx(30)
    assert rotation_deg(about_x) == pytest.approx(30)
    assert tilt_deg(about_z) == pytest.approx(0, abs=1e-9)
    assert rotation_deg(about_z) == pytest.approx(30)


def test_the_study_re_simulates_the_data_sets_interactions() -> None:
    cfg = load_config("demo")
    tt = cfg.tabletop
    study = pose_study(tt, cfg.seed, [("cup", "closed"), ("sphere", "open")], per_cell=1)
    assert sorted(zip(study.object, study.aperture, strict=True)) == [
        ("cup", "closed"),
        ("sphere", "open"),
    ]
    world = default_world(tt)
    for row in study.itertuples():
        stored = world.interact(cfg.seed, int(row.index)).effect  # what collect stores
        assert row.dx_cm == pytest.approx(100 * stored[0], abs=1e-4)
        assert row.dz_cm == pytest.approx(100 * stored[2], abs=1e-4)
        reading = getattr(row, f"{tt.rotation_reading}_deg")
        assert np.sin(np.deg2rad(reading)) == pytest.approx(stored[3], abs=1e-5)
        assert np.cos(np.deg2rad(reading)) == pytest.approx(stored[4], abs=1e-5)
    assert {f"{name}_deg" for name in READINGS} <= set(study.columns)
    summary = summarise(study)
    assert summary["n"].sum() == len(study)


def test_cells_outside_the_world_are_refused() -> None:
    cfg = load_config("demo")
    with pytest.raises(ValueError, match="not \\(object, aperture\\) pairs"):
        pose_study(cfg.tabletop, 0, [("mug", "closed")], per_cell=1)
    with pytest.raises(ValueError, match="per_cell = 0"):
        pose_study(cfg.tabletop, 0, [("cup", "closed")], per_cell=0)
