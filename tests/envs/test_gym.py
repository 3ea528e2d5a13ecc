"""The Gymnasium environments: check_env passes without a warning; steps follow the worlds."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import latentim.envs  # registers both ids
from latentim.config.tabletop import TableTopConfig
from latentim.envs.playground2d import AREA_RANDOM, AREA_SLIPPERY, AREA_STICKY

REPO = Path(__file__).resolve().parents[2]


def _no_warnings(env: gymnasium.Env) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_playground_passes_check_env_without_warnings() -> None:
    env = gymnasium.make(latentim.envs.PLAYGROUND_ID)
    assert env.spec is not None and env.spec.max_episode_steps == 1000
    _no_warnings(env.unwrapped)


@pytest.mark.parametrize(
    ("start", "action", "end", "area"),
    [
        ((1.2, 4.0), (0.5, 0.0, 0.9), (2.7, 4.0), AREA_SLIPPERY),  # x3
        ((0.5, 4.0), (0.4, -0.2, 0.9), (0.7, 3.9), AREA_STICKY),  # /2
        ((4.0, 4.0), (0.5, 0.5, 0.5), (4.0, 4.0), AREA_SLIPPERY),  # f in [0.33, 0.66): no move
        ((4.0, 4.0), (0.5, 0.0, 0.1), (2.5, 4.0), AREA_SLIPPERY),  # f < 0.33: reversed
        ((7.5, 4.0), (1.0, 0.0, 0.9), (8.0, 4.0), AREA_SLIPPERY),  # clipped to the wall
    ],
)
def test_playground_steps_by_section_5_3(start, action, end, area) -> None:
    env = gymnasium.make(latentim.envs.PLAYGROUND_ID)
    obs, _ = env.reset(seed=0, options={"position": start})
    np.testing.assert_allclose(obs, start)
    obs, reward, terminated, truncated, info = env.step(np.array(action))
    np.testing.assert_allclose(obs, end, atol=1e-12)
    assert (reward, terminated, truncated, info["area"]) == (0.0, False, False, area)
    np.testing.assert_allclose(info["sm"], [*action, *start])


def test_playground_same_seed_same_walk_and_random_area_moves() -> None:
    def walk(seed: int) -> np.ndarray:
        env = gymnasium.make(latentim.envs.PLAYGROUND_ID)
        env.reset(seed=seed, options={"position": (4.0, 0.5)})  # in A3, the random area
        env.action_space.seed(seed)
        return np.array([env.step(env.action_space.sample())[0] for _ in range(50)])

    a, b, c = walk(3), walk(3), walk(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    env = gymnasium.make(latentim.envs.PLAYGROUND_ID)
    env.reset(seed=0, options={"position": (4.0, 0.5)})
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.9]))
    assert info["area"] == AREA_RANDOM  # a zero command still moves there
    with pytest.raises(ValueError, match="position"):
        env.reset(options={"position": (9.0, 1.0)})


def test_playground_rgb_array_shows_the_areas_and_the_robot() -> None:
    env = gymnasium.make(latentim.envs.PLAYGROUND_ID, render_mode="rgb_array")
    env.reset(seed=0, options={"position": (6.0, 6.0)})
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    px = lambda x, y: tuple(img[int((1 - y / 8) * 256), int(x / 8 * 256)])  # noqa: E731
    assert px(6.0, 6.0) == (0, 0, 0)  # the robot
    sticky, random_, slippery = px(0.5, 4.0), px(4.0, 0.5), px(4.0, 4.0)
    assert len({sticky, random_, slippery}) == 3 and (0, 0, 0) not in {sticky, random_, slippery}
    plain = gymnasium.make(latentim.envs.PLAYGROUND_ID)
    plain.reset(seed=0)
    assert plain.render() is None


@pytest.fixture(scope="module")
def tabletop() -> gymnasium.Env:
    return gymnasium.make(latentim.envs.TABLETOP_ID, render_mode="depth_array")


def test_tabletop_depth_render_is_the_scene_of_reset_and_step(tabletop) -> None:
    obs, info = tabletop.reset(seed=0, options={"object": "cup"})
    np.testing.assert_array_equal(tabletop.render(), obs)
    after, _, terminated, _, info = tabletop.step(np.array([0.4, 0.25, 0.0, 0.0, 1.0]))
    r = TableTopConfig().path.r_path
    np.testing.assert_allclose(
        info["action"], [r.low + 0.4 * (r.high - r.low), np.pi / 2, 0, 0, 1], rtol=1e-6
    )
    assert terminated and info["aperture"] == "open"
    np.testing.assert_array_equal(tabletop.render(), after)
    assert not np.array_equal(after, obs)  # the open hand lifted or moved the cup


def test_tabletop_refuses_an_unknown_render_mode() -> None:
    from latentim.envs.tabletop import TableTopEnv

    with pytest.raises(ValueError, match="render_mode = 'human'"):
        TableTopEnv(render_mode="human")


CHECK_TABLETOP = """
import warnings, gymnasium, numpy as np, latentim.envs
from gymnasium.utils.env_checker import check_env
env = gymnasium.make(latentim.envs.TABLETOP_ID)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(env.unwrapped)  # also makes one env per render mode and renders it
assert [str(w.message) for w in caught] == [], caught
rgb = gymnasium.make(latentim.envs.TABLETOP_ID, render_mode="rgb_array")
rgb.reset(seed=0, options={"object": "cup"})
before = rgb.render()
assert before.shape == (240, 320, 3) and before.dtype == np.uint8 and before.std() > 10
rgb.step(np.array([0.4, 0.25, 0.0, 0.0, 1.0]))
after = rgb.render()
assert np.abs(after.astype(int) - before).mean() > 1  # the hand and the cup have moved
rgb.close()
rgb.close()
print("ok")
"""


def test_tabletop_passes_check_env_without_warnings_rgb_included() -> None:
    # its own process: MuJoCo picks its GL backend at import, and EGL renders headless
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(REPO / "src")}
    probe = subprocess.run(
        [sys.executable, "-c", "import mujoco; mujoco.GLContext(8, 8).make_current()"],
        capture_output=True,
        env=env,
    )
    if probe.returncode != 0:
        pytest.skip("no EGL here: rgb_array cannot render (depth_array is tested above)")
    r = subprocess.run(
        [sys.executable, "-c", CHECK_TABLETOP], capture_output=True, text=True, env=env, cwd=REPO
    )
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-3000:]
