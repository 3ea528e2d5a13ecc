"""The table-top world: grasp and push physics, effects, the depth camera, determinism."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest

from latentim.config import ConfigError, load_config_dict
from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop import (
    ENV_ID,
    InteractionSpec,
    ObjectParams,
    SemicirclePath,
    TableTopSimulator,
    effect_of,
    override_spec,
    sample_interaction,
    validate_spec,
)
from latentim.envs.tabletop.interaction import wrap_angle, yaw_of
from latentim.envs.tabletop.names import FLAG_IK_FAILED


@pytest.fixture(scope="module")
def sim() -> TableTopSimulator:
    return TableTopSimulator(TableTopConfig(carrier="floating"))


CYLINDER = ObjectParams("cylinder", radius=0.035, height=0.15, yaw=0.3)


def _yaw_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    return np.array([x, y, z, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])


# -- physics -------------------------------------------------------------------------------


@pytest.mark.parametrize("phi", [0.0, 2.2])
def test_open_hand_lifts_a_cylinder_on_a_centred_approach(
    sim: TableTopSimulator, phi: float
) -> None:
    res = sim.run(InteractionSpec(0, CYLINDER, "open", 0.28, phi))
    assert res.flags == 0
    # the path ends r_path + clearance above the table: a held object rises most of that
    assert res.effect[2] > 0.15


def test_closed_hand_moves_but_does_not_lift(sim: TableTopSimulator) -> None:
    phi = 0.7
    res = sim.run(InteractionSpec(0, CYLINDER, "closed", 0.28, phi))
    assert res.flags == 0
    assert res.effect[2] < 0.02
    moved = res.last_pose[:2] - res.first_pose[:2]
    assert np.linalg.norm(moved) > 0.03
    # pushed along the approach direction, not against it
    assert moved @ np.array([np.cos(phi), np.sin(phi)]) > 0.03


def test_half_open_lifts_a_thin_cylinder_but_pushes_the_wide_cup(sim: TableTopSimulator) -> None:
    thin = dataclasses.replace(CYLINDER, radius=0.026)
    cup = ObjectParams("cup", 0.075, 0.15, yaw=np.pi)  # handle away from the approach
    assert sim.run(InteractionSpec(0, thin, "half_open", 0.28, 0.0)).effect[2] > 0.15
    assert sim.run(InteractionSpec(0, cup, "half_open", 0.28, 0.0)).effect[2] < 0.05


# -- effect (7.1.3) ------------------------------------------------------------------------


def test_effect_of_a_translation_and_a_quarter_turn() -> None:
    e = effect_of(_yaw_pose(0, 0, 0.075, 0.0), _yaw_pose(0.1, -0.05, 0.3, np.pi / 2))
    np.testing.assert_allclose(e, [0.1, -0.05, 0.225, 1.0, 0.0], atol=1e-6)


def test_effect_angle_is_wrapped_across_pi() -> None:
    # 170 deg -> -170 deg is a +20 deg turn, not -340 deg
    a0, a1 = np.deg2rad(170), np.deg2rad(-170)
    e = effect_of(_yaw_pose(0, 0, 0, a0), _yaw_pose(0, 0, 0, a1))
    np.testing.assert_allclose(e[3:], [np.sin(np.deg2rad(20)), np.cos(np.deg2rad(20))], atol=1e-6)
    assert wrap_angle(a1 - a0) == pytest.approx(np.deg2rad(20))
    assert wrap_angle(np.pi) == pytest.approx(-np.pi)


def test_yaw_of_a_tumbled_object_ignores_the_tilt() -> None:
    # a 90 deg roll about x, then a 30 deg yaw about world z: the yaw is still 30 deg
    roll = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    yaw = np.array([np.cos(np.pi / 12), 0, 0, np.sin(np.pi / 12)])
    w1, x1, y1, z1 = yaw
    w2, x2, y2, z2 = roll
    q = np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )
    assert yaw_of(q) == pytest.approx(np.pi / 6)


# -- path ----------------------------------------------------------------------------------


def test_semicircle_starts_and_ends_at_one_height_with_its_lowest_point_at_the_centre() -> None:
    p = SemicirclePath(r=0.3, phi=np.pi / 2, clearance=0.04)
    s = np.linspace(0, 1, 101)
    pts = p.point(s)
    np.testing.assert_allclose(pts[0], [0, -0.3, 0.34], atol=1e-12)
    np.testing.assert_allclose(pts[-1], [0, 0.3, 0.34], atol=1e-12)
    np.testing.assert_allclose(pts[50], [0, 0, 0.04], atol=1e-12)
    assert pts[:, 2].min() == pytest.approx(0.04)
    np.testing.assert_allclose(np.linalg.norm(pts - [0, 0, 0.34], axis=1), 0.3)


# -- depth camera --------------------------------------------------------------------------


def test_depth_image_sees_the_object_and_the_table(sim: TableTopSimulator) -> None:
    cam_h = sim.cfg.camera.height
    for obj, top in ((CYLINDER, CYLINDER.height), (ObjectParams("sphere", 0.05, 0.1, 0.0), 0.1)):
        res = sim.run(InteractionSpec(0, obj, "closed", 0.28, 0.0))
        d = res.depth
        assert d.shape == (128, 128) and d.dtype == np.float32
        centre = d[63:65, 63:65]
        np.testing.assert_allclose(centre, cam_h - top, atol=0.004)
        # the corners see the table top: z-depth equals the camera height
        np.testing.assert_allclose([d[0, 0], d[-1, -1]], cam_h, atol=1e-4)
        # the object covers about as many pixels as its footprint
        half = np.tan(np.deg2rad(sim.cfg.camera.fov_deg) / 2)
        px = 128 / (2 * half * cam_h)  # pixels per metre at the table
        area = (d < cam_h - 0.01).sum()
        expected = np.pi * (obj.radius * px) ** 2
        assert 0.6 * expected < area < 1.8 * expected


def test_depth_image_does_not_see_the_robot(sim: TableTopSimulator) -> None:
    from latentim.envs.tabletop.hand import ROBOT_GROUP

    # phi = 0, r = 0.26: the fingers start inside the camera's view, 0.3 m above the table
    model, data, _ = sim.build(InteractionSpec(0, CYLINDER, "open", 0.26, 0.0))
    seen = sim.camera.render(model, data)
    sim.camera._groups[ROBOT_GROUP] = 1
    try:
        with_robot = sim.camera.render(model, data)
    finally:
        sim.camera._groups[ROBOT_GROUP] = 0
    hand_pixels = with_robot < seen - 0.05
    assert hand_pixels.sum() > 20  # the hand is in view ...
    np.testing.assert_allclose(seen[hand_pixels], sim.cfg.camera.height, atol=1e-4)  # ... unseen


# -- determinism and sampling ------------------------------------------------------------------


def test_one_index_gives_identical_bytes_twice() -> None:
    cfg = TableTopConfig(carrier="floating")
    a = TableTopSimulator(cfg).run(sample_interaction(cfg, seed=5, index=13))
    b = TableTopSimulator(cfg).run(sample_interaction(cfg, seed=5, index=13))
    assert a.depth.tobytes() == b.depth.tobytes()
    assert a.effect.tobytes() == b.effect.tobytes()
    assert a.spec == b.spec


def test_parameters_depend_on_seed_and_index_only() -> None:
    cfg = TableTopConfig()
    s1 = sample_interaction(cfg, 0, 100)
    assert s1 == sample_interaction(cfg, 0, 100)
    assert s1 != sample_interaction(cfg, 1, 100)
    assert s1 != sample_interaction(cfg, 0, 109)
    # index mod 9 fixes (object, aperture): each block of nine holds every combination once
    combos = {
        (sample_interaction(cfg, 0, i).object.name, sample_interaction(cfg, 0, i).aperture)
        for i in range(9)
    }
    assert len(combos) == 9
    spec = sample_interaction(cfg, 0, 100 + 9)
    assert (spec.object.name, spec.aperture) == (s1.object.name, s1.aperture)


def test_object_sets_name_the_sizes_and_an_unknown_set_is_refused() -> None:
    small = load_config_dict({"tabletop": {"object_set": "small"}}).tabletop.resolved_object_model()
    cup_sized = load_config_dict({}).tabletop.resolved_object_model()  # the thesis config's
    assert (small.cylinder_radius.low, small.cylinder_radius.high) == (0.025, 0.05)
    assert (cup_sized.sphere_radius.low, cup_sized.sphere_radius.high) == (0.03, 0.075)
    assert cup_sized.sphere_radius.high == cup_sized.cup_radius  # as wide as the cup
    # a size given explicitly overrides the set's
    own = load_config_dict(
        {
            "tabletop": {
                "object_set": "small",
                "object_model": {"sphere_radius": {"low": 0.04, "high": 0.05}},
            }
        }
    ).tabletop.resolved_object_model()
    assert (own.sphere_radius.low, own.cylinder_radius.high) == (0.04, 0.05)
    # the set named last wins, also over a dumped config (what `--set` merges into)
    from latentim.stages import load_config as resolve_config

    via_cli = resolve_config("thesis", ["tabletop.object_set=small"]).tabletop
    assert via_cli.resolved_object_model().sphere_radius == small.sphere_radius
    with pytest.raises(ConfigError, match=r"tabletop\.object_set = 'box'.*cup_sized"):
        load_config_dict({"tabletop": {"object_set": "box"}})


def test_sampled_parameters_are_uniform_in_their_ranges() -> None:
    cfg = TableTopConfig()
    specs = [sample_interaction(cfg, 3, i) for i in range(3, 3600, 9)]  # index 3 mod 9
    assert {(s.object.name, s.aperture) for s in specs} == {("cylinder", "closed")}
    r = np.array([s.r_path for s in specs])
    phi = np.array([s.phi_path for s in specs])
    radius = np.array([s.object.radius for s in specs])
    assert r.min() >= 0.26 and r.max() <= 0.31
    assert phi.min() >= 0 and phi.max() < 2 * np.pi
    bounds = cfg.resolved_object_model().cylinder_radius
    assert bounds is not None
    lo, hi = bounds.low, bounds.high
    assert radius.min() >= lo and radius.max() <= hi
    # uniform: each mean within ~4 standard errors of its range's middle (400 draws)
    assert abs(r.mean() - 0.285) < 0.003
    assert abs(phi.mean() - np.pi) < 0.37
    assert abs(radius.mean() - (lo + hi) / 2) < 0.06 * (hi - lo)
    # and not one value repeated: a histogram of 5 bins is roughly flat
    counts, _ = np.histogram(phi, bins=5, range=(0, 2 * np.pi))
    assert counts.min() > 50


# -- bad input -------------------------------------------------------------------------------


def test_r_path_outside_the_range_is_refused(sim: TableTopSimulator) -> None:
    with pytest.raises(ValueError, match=r"r_path = 0\.5 m is outside \[0\.26, 0\.31\]"):
        sim.run(InteractionSpec(0, CYLINDER, "open", 0.5, 0.0))
    with pytest.raises(ValueError, match="r_path = nan"):
        validate_spec(sim.cfg, InteractionSpec(0, CYLINDER, "open", float("nan"), 0.0))


def test_unknown_object_or_aperture_is_refused(sim: TableTopSimulator) -> None:
    with pytest.raises(ValueError, match="unknown aperture 'wide'"):
        sim.run(InteractionSpec(0, CYLINDER, "wide", 0.28, 0.0))
    with pytest.raises(ValueError, match="unknown object 'mug'"):
        sim.run(InteractionSpec(0, ObjectParams("mug", 0.05, 0.1, 0.0), "open", 0.28, 0.0))


def test_overrides_replace_only_what_they_name_and_are_checked() -> None:
    cfg = TableTopConfig(objects=["cup"], apertures=["closed"])
    spec = sample_interaction(cfg, seed=0, index=3)
    assert override_spec(cfg, spec) == spec
    other = override_spec(cfg, spec, object_name="sphere", aperture="open", phi_path=1.0)
    # the world's other objects and apertures are allowed, the yaw is kept
    assert (other.object.name, other.aperture, other.phi_path) == ("sphere", "open", 1.0)
    assert (other.object.yaw, other.r_path) == (spec.object.yaw, spec.r_path)
    assert override_spec(cfg, spec, yaw=0.25).object == dataclasses.replace(spec.object, yaw=0.25)
    with pytest.raises(ValueError, match="unknown aperture 'wide'"):
        override_spec(cfg, spec, aperture="wide")
    with pytest.raises(ValueError, match="unknown object 'mug'"):
        override_spec(cfg, spec, object_name="mug")
    with pytest.raises(ValueError, match=r"r_path = 0\.5 m is outside"):
        override_spec(cfg, spec, r_path=0.5)


def test_config_refuses_unknown_names_and_bad_ranges() -> None:
    with pytest.raises(ConfigError, match=r"tabletop\.objects.*unknown object\(s\) \['mug'\]"):
        load_config_dict({"tabletop": {"objects": ["cup", "mug"]}})
    with pytest.raises(ConfigError, match=r"tabletop\.apertures.*unknown aperture\(s\) \['wide'\]"):
        load_config_dict({"tabletop": {"apertures": ["wide"]}})
    with pytest.raises(ConfigError, match=r"r_path.*must be >= low"):
        load_config_dict({"tabletop": {"path": {"r_path": {"low": 0.31, "high": 0.26}}}})
    with pytest.raises(ConfigError, match=r"r_path = \[0\.26, 0\.9\] m must lie in"):
        load_config_dict({"tabletop": {"path": {"r_path": {"low": 0.26, "high": 0.9}}}})
    with pytest.raises(ConfigError, match="carrier"):
        load_config_dict({"tabletop": {"carrier": "hexapod"}})


# -- the arm carrier -------------------------------------------------------------------------


def test_arm_follows_the_path_and_grasps() -> None:
    sim = TableTopSimulator(TableTopConfig(carrier="arm"))
    res = sim.run(InteractionSpec(0, CYLINDER, "open", 0.28, 1.0))
    assert not res.flags & FLAG_IK_FAILED
    assert res.effect[2] > 0.15


# -- Gymnasium ------------------------------------------------------------------------------


def test_gymnasium_environment_runs_one_step_episodes() -> None:
    env = gymnasium.make(ENV_ID)
    depth, info = env.reset(seed=1, options={"object": "cylinder"})
    assert depth.shape == (128, 128) and info["object"] == "cylinder"
    assert env.observation_space.contains(depth)
    obs, reward, terminated, truncated, info = env.step(
        np.array([0.28, 0.4, 0.0, 0.0, 1.0], dtype=np.float32)
    )
    assert terminated and not truncated and reward == 0.0
    assert info["aperture"] == "open" and info["effect"].shape == (5,)
    assert info["effect"][2] > 0.1  # the open hand lifted the cylinder
    assert obs.min() < depth.min()  # the lifted cylinder is nearer the camera
    with pytest.raises(ValueError, match="unknown object 'mug'"):
        env.reset(options={"object": "mug"})
    env.close()


# -- instability ------------------------------------------------------------------------------


class _Exploding:
    """A floating carrier that puts NaN into the velocities mid-path, on chosen attempts."""

    name = "floating"

    def __init__(self, explode_on: set[int]) -> None:
        from latentim.envs.tabletop import FloatingCarrier

        self.inner = FloatingCarrier()
        self.explode_on = explode_on
        self.attempt = -1
        self.timesteps: list[float] = []

    def build(self, spec, pos, quat):  # type: ignore[no-untyped-def]
        self.attempt += 1
        self.inner.build(spec, pos, quat)

    def plan(self, model, data, hand_poses):  # type: ignore[no-untyped-def]
        self.timesteps.append(model.opt.timestep)
        return True

    def command(self, model, data, s, path_pose):  # type: ignore[no-untyped-def]
        self.inner.command(model, data, s, path_pose)
        if self.attempt in self.explode_on and s > 0.5:
            data.qvel[:] = np.nan


def test_an_unstable_step_is_retried_with_a_smaller_timestep_then_flagged() -> None:
    from latentim.envs.tabletop.names import FLAG_UNSTABLE

    cfg = TableTopConfig(carrier="floating")
    spec = InteractionSpec(0, CYLINDER, "closed", 0.28, 0.0)
    once = _Exploding({0})
    res = TableTopSimulator(cfg, carrier=once).run(spec)
    assert once.timesteps == [0.002, 0.001]
    assert res.flags == 0 and np.isfinite(res.effect).all()
    always = _Exploding({0, 1})
    res = TableTopSimulator(cfg, carrier=always).run(spec)
    assert res.flags & FLAG_UNSTABLE
    np.testing.assert_array_equal(res.effect, [0, 0, 0, 0, 1])
    assert np.isfinite(res.depth).all() and np.isfinite(res.last_pose).all()
