"""The `cup_sized` object set lies within what the hand can do (docs/tabletop.md).

Its bounds were chosen from the setup's description: the largest objects must still be
grasped by the open hand, the smallest held between the half-open hand's fingers.
"""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.tabletop import OBJECT_SETS, TableTopConfig
from latentim.envs.tabletop import InteractionSpec, ObjectParams, TableTopSimulator

BOUNDS = OBJECT_SETS["cup_sized"]
R_MAX = BOUNDS["cylinder_radius"][1]
R_MIN = BOUNDS["cylinder_radius"][0]
H_MAX = BOUNDS["cylinder_height"][1]


def _lifted_share(name: str, radius: float, height: float, aperture: str, n: int = 12) -> float:
    sim = TableTopSimulator(TableTopConfig(carrier="arm"))
    rng = np.random.default_rng(1)
    lifted = 0
    for i in range(n):
        obj = ObjectParams(name, radius, height, float(rng.uniform(0, 2 * np.pi)))
        spec = InteractionSpec(
            index=i,
            object=obj,
            aperture=aperture,
            r_path=float(rng.uniform(0.26, 0.31)),
            phi_path=float(rng.uniform(0, 2 * np.pi)),
        )
        res = sim.run(spec)
        lifted += int(res.flags == 0 and res.effect[2] > 0.05)
    return lifted / n


@pytest.mark.parametrize(
    ("name", "radius", "height", "aperture"),
    [
        ("cylinder", R_MAX, H_MAX, "open"),  # the widest, tallest, heaviest (1.6 kg)
        ("sphere", BOUNDS["sphere_radius"][1], 2 * BOUNDS["sphere_radius"][1], "open"),
        ("cylinder", R_MIN, H_MAX, "half_open"),  # the narrowest fits the parallel fingers
        ("sphere", BOUNDS["sphere_radius"][0], 2 * BOUNDS["sphere_radius"][0], "half_open"),
    ],
)
def test_cup_sized_bounds_are_within_the_hands_reach(
    name: str, radius: float, height: float, aperture: str
) -> None:
    assert _lifted_share(name, radius, height, aperture) >= 0.25


def test_cup_sized_objects_are_no_wider_than_the_cup() -> None:
    cup = TableTopConfig().object_model.cup_radius
    assert BOUNDS["cylinder_radius"][1] == BOUNDS["sphere_radius"][1] == cup
    # and the smallest fit half the half-open hand's 6.7 cm gap
    assert BOUNDS["cylinder_radius"][0] < 0.0335 and BOUNDS["sphere_radius"][0] < 0.0335


def test_an_unknown_object_set_is_one_line_and_exit_2(capsys) -> None:
    from latentim.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["config", "show", "thesis", "--set", "tabletop.object_set=box"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 2
    assert len(err) == 1 and "tabletop.object_set = 'box'" in err[0] and "cup_sized" in err[0]
