"""The rotation table (issue 22: where our rotation comes from) and ``data check --rotation``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tests.data.test_store import tiny_config

from latentim.data.collect import collect
from latentim.data.rotation_summary import abs_turn_deg, outcome_of, rotation_table
from latentim.data.store import InteractionStore
from latentim.envs.tabletop.rotation import READINGS


def _effect(dx: float, dz: float, deg: float) -> list[float]:
    a = np.deg2rad(deg)
    return [dx, 0.0, dz, float(np.sin(a)), float(np.cos(a))]


def test_outcomes_and_quantiles_per_cell() -> None:
    effect = np.array(
        [
            *(_effect(0.05, 0, deg) for deg in (10, 30, 50)),  # pushed cups
            _effect(0.0, 0.10, 5),  # a lifted cup
            _effect(0.002, 0, 170),  # a sphere that stayed put but reads 170°
        ]
    )
    obj = np.array([0, 0, 0, 0, 2])
    ape = np.array([0, 0, 0, 0, 1])
    t = rotation_table(effect, obj, ape, lift_threshold=0.05).set_index(
        ["object", "aperture", "outcome"]
    )
    pushed = t.loc[("cup", "closed", "pushed")]
    assert pushed.n == 3 and pushed.share == pytest.approx(0.75)
    assert pushed.median_deg == pytest.approx(30.0, abs=1e-9)
    assert pushed.over_45deg == pytest.approx(1 / 3)
    assert t.loc[("cup", "closed", "lifted")].share == pytest.approx(0.25)
    still = t.loc[("sphere", "half_open", "still")]
    assert still.n == 1 and still.median_deg == pytest.approx(170.0, abs=1e-6)
    assert len(t) == 3  # empty cells get no row


def test_turn_is_read_from_sin_and_cos() -> None:
    e = np.array([_effect(0, 0, -120), _effect(0, 0, 179)])
    assert abs_turn_deg(e) == pytest.approx([120, 179], abs=1e-4)
    assert list(outcome_of(np.array([_effect(0, 0.06, 0), _effect(0, 0, 0)]), 0.05)) == [
        "lifted",
        "still",
    ]


def test_twist_is_ill_conditioned_for_a_half_turn_roll() -> None:
    # Why the sphere gets a variant (docs/preregistration.md §1): the twist of a roll by θ
    # about an axis tilted ε from the horizontal is 2 atan2(sin(θ/2) sin ε, cos(θ/2)). For
    # a quarter-turn roll a 1° tilt reads about 1.4°; near a half turn it reads ~130°,
    # though the ball turned about the vertical by a degree at most.
    up = np.array([1.0, 0, 0, 0])

    def twist_deg(roll_deg: float, tilt_deg: float) -> float:
        tilt = np.deg2rad(tilt_deg)
        axis = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
        q = Rotation.from_rotvec(np.deg2rad(roll_deg) * axis).as_quat()
        return float(np.rad2deg(READINGS["twist_z"](up, np.r_[q[3], q[:3]], "sphere")))

    assert twist_deg(90, 0) == pytest.approx(0, abs=1e-9)
    assert abs(twist_deg(90, 1)) < 2
    assert abs(twist_deg(179, 1)) > 100


def test_check_prints_the_rotation_table(tmp_path: Path) -> None:
    out = tmp_path / "tiny.zarr"
    collect(tiny_config(), out, n_jobs=1, progress=False)
    run = subprocess.run(
        [sys.executable, "-m", "latentim", "data", "check", str(out), "--rotation"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "|dphi_z| of the valid interactions" in run.stdout
    valid = InteractionStore.open(out).interactions(only_valid=True)
    table = rotation_table(valid.effect, valid.object_type, valid.aperture, 0.05)
    for r in table.itertuples():  # every cell of the table is printed with its median
        assert f"{r.median_deg:.1f}°" in run.stdout
