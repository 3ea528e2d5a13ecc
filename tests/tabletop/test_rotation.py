"""Section 7.1.3's readings of dphi_z (docs/preregistration.md §1) and the physics choices
of §2-3: each option changes what it should, and only that."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from latentim.config import ConfigError, load_config, load_config_dict
from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop.interaction import (
    InteractionSpec,
    TableTopSimulator,
    effect_of,
    sample_interaction,
)
from latentim.envs.tabletop.objects import ObjectParams
from latentim.envs.tabletop.rotation import (
    READINGS,
    euler_xyz_gamma,
    euler_zyx_yaw,
    twist_z,
    wrap_angle,
    zero_for_sphere,
)


def _q(rot: Rotation) -> np.ndarray:
    """scipy's (x, y, z, w) as MuJoCo's (w, x, y, z)."""
    x, y, z, w = rot.as_quat()
    return np.array([w, x, y, z])


def _about(axis: str, deg: float) -> Rotation:
    return Rotation.from_euler(axis, deg, degrees=True)


UP = _about("z", 0)


# -- the readings --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(READINGS))
@pytest.mark.parametrize("start", [0.0, 100.0, -170.0])
def test_an_upright_turn_of_30_degrees_is_30_degrees_under_every_reading(
    name: str, start: float
) -> None:
    q0, q1 = _q(_about("z", start)), _q(_about("z", start + 30))
    assert np.rad2deg(READINGS[name](q0, q1, "cylinder")) == pytest.approx(30)


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("start", [0.0, 40.0, -120.0])
def test_a_pure_tip_about_a_world_horizontal_axis_has_no_twist(axis: str, start: float) -> None:
    first = _about("z", start)
    last = _about(axis, 90) * first  # about the world axis, after the start's heading
    assert twist_z(_q(first), _q(last)) == pytest.approx(0, abs=1e-9)


def test_twist_is_the_turn_about_z_of_a_turned_and_tipped_body() -> None:
    first = _about("z", 10)
    last = _about("z", 25) * _about("x", 60) * first  # tip about world x, then turn 25 deg
    assert np.rad2deg(twist_z(_q(first), _q(last))) == pytest.approx(25)


def test_zyx_yaw_is_ill_conditioned_near_a_90_degree_tip_where_the_twist_is_not() -> None:
    # a body tipped about its own y axis by 89.5 or 90.5 deg: nearly the same pose
    first = _about("z", 20)
    a, b = (first * _about("y", deg) for deg in (89.5, 90.5))
    yaw_a, yaw_b = (np.rad2deg(euler_zyx_yaw(_q(first), _q(p))) for p in (a, b))
    assert abs(wrap_angle(np.deg2rad(yaw_a - yaw_b))) > np.deg2rad(170)  # half a turn apart
    for p in (a, b):
        assert twist_z(_q(first), _q(p)) == pytest.approx(0, abs=1e-6)


def test_euler_xyz_gamma_is_the_third_intrinsic_xyz_angle() -> None:
    a0, a1 = np.array([10.0, -20.0, 35.0]), np.array([-40.0, 25.0, -150.0])
    q0, q1 = (_q(Rotation.from_euler("XYZ", e, degrees=True)) for e in (a0, a1))
    assert np.rad2deg(euler_xyz_gamma(q0, q1)) == pytest.approx(-185 + 360)


def test_zero_for_sphere_is_zero_only_for_the_sphere() -> None:
    q0, q1 = _q(UP), _q(_about("z", 50))
    assert zero_for_sphere(q0, q1, "sphere") == 0.0
    assert zero_for_sphere(q0, q1, "cup") == pytest.approx(twist_z(q0, q1))


@pytest.mark.parametrize("name", sorted(READINGS))
def test_every_reading_wraps_to_minus_pi_inclusive_pi_exclusive(name: str) -> None:
    q0, q1 = _q(_about("z", 170)), _q(_about("z", -170))
    assert np.rad2deg(READINGS[name](q0, q1, "cup")) == pytest.approx(20)
    rng = np.random.default_rng(0)
    for _ in range(200):
        p, q = (_q(Rotation.random(random_state=rng.integers(1 << 31))) for _ in range(2))
        assert -np.pi <= READINGS[name](p, q, "cylinder") < np.pi


def test_effect_of_uses_the_named_reading() -> None:
    first = np.concatenate([[0, 0, 0.1], _q(UP)])
    last = np.concatenate([[0, 0, 0.1], _q(_about("z", 30) * _about("x", 90))])
    sin_default = effect_of(first, last)[3]
    assert sin_default == effect_of(first, last, "twist_z")[3]
    assert sin_default == pytest.approx(np.sin(np.pi / 6), abs=1e-6)


# -- the config ----------------------------------------------------------------------------


def test_the_defaults_are_the_preregistered_ones() -> None:
    # docs/preregistration.md §1-3: twist_z, condim 3 for cup and cylinder, no settle
    cfg = TableTopConfig()
    assert cfg.rotation_reading == "twist_z"
    assert cfg.object_model.torsional_friction is False
    assert cfg.path.settle_after == 0.0


@pytest.mark.parametrize(
    ("update", "field"),
    [
        ({"rotation_reading": "quaternion"}, "tabletop.rotation_reading = 'quaternion'"),
        ({"object_model": {"torsional_friction": "maybe"}}, "torsional_friction = 'maybe'"),
        ({"path": {"settle_after": -0.5}}, "tabletop.path.settle_after = -0.5"),
    ],
)
def test_bad_choices_are_one_line_config_errors(update: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config_dict({"tabletop": update})
    assert field in str(err.value)
    assert "\n" not in str(err.value)


# -- the physics, on a handful of interactions ---------------------------------------------

DEMO = load_config("demo")


def _world(**update: object) -> TableTopSimulator:
    tt = DEMO.tabletop
    parts: dict[str, object] = {}
    for key, value in update.items():
        if key == "torsional_friction":
            parts["object_model"] = tt.object_model.model_copy(update={key: value})
        elif key == "settle_after":
            parts["path"] = tt.path.model_copy(update={key: value})
        else:
            parts[key] = value
    return TableTopSimulator(tt.model_copy(update=parts))


def _specs(objects: set[str], aperture: str, n: int) -> list[InteractionSpec]:
    out = []
    for i in range(200):
        spec = sample_interaction(DEMO.tabletop, DEMO.seed, i)
        if spec.object.name in objects and spec.aperture == aperture:
            out.append(spec)
        if len(out) == n:
            return out
    raise AssertionError("too few interactions of that kind in the demo's first 200")


def test_torsional_friction_changes_pushed_cups_and_cylinders_not_spheres() -> None:
    today, torsion = _world(), _world(torsional_friction=True)
    pushed = _specs({"cup", "cylinder"}, "closed", 3)
    changed = [not np.array_equal(today.run(s).effect, torsion.run(s).effect) for s in pushed]
    assert any(changed)
    (ball,) = _specs({"sphere"}, "closed", 1)
    assert np.array_equal(today.run(ball).effect, torsion.run(ball).effect)


def test_settle_after_changes_some_final_poses_but_not_the_first() -> None:
    today, settled = _world(), _world(settle_after=0.5)
    specs = _specs({"cup", "cylinder", "sphere"}, "closed", 3)
    runs = [(today.run(s), settled.run(s)) for s in specs]
    assert all(np.array_equal(a.first_pose, b.first_pose) for a, b in runs)
    assert all(np.array_equal(a.depth, b.depth) for a, b in runs)
    assert any(not np.array_equal(a.last_pose, b.last_pose) for a, b in runs)


def test_the_readings_agree_for_a_lifted_upright_object() -> None:
    # a thin cylinder that the half-open hand lifts (test_world.py) stays upright in it
    thin = ObjectParams("cylinder", radius=0.026, height=0.15, yaw=0.3)
    sim = TableTopSimulator(TableTopConfig(carrier="floating"))
    res = sim.run(InteractionSpec(0, thin, "half_open", 0.28, 0.0))
    assert res.effect[2] > 0.15
    tilt = Rotation.from_quat(np.roll(res.last_pose[3:], -1)).apply([0, 0, 1])[2]
    assert tilt > np.cos(np.deg2rad(20))  # within 20 deg of upright
    angles = [f(res.first_pose[3:], res.last_pose[3:], "cylinder") for f in READINGS.values()]
    assert np.ptp(np.unwrap(angles)) < np.deg2rad(2)
