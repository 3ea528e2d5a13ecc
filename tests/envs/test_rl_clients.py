"""A client nobody here wrote: stable-baselines3's env checker and PPO, on ``for_rl(env)``.

Without the wrapper SB3 warns that the table-top's (128, 128) depth image is "neither an
image nor a 1D vector" and that the action Boxes are not symmetric; with it, ``check_env``
is silent and PPO trains, ``CnnPolicy`` on the depth image and ``MlpPolicy`` on the
playground. The table-top runs on a fast world (a 64 px image, a 0.3 s path) in the
default suite; the thesis's world is the slow check.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env

import latentim.envs  # registers both ids
from latentim.envs.rl import DepthImage, SymmetricActions, for_rl

FAST_TABLETOP = {
    "carrier": "floating",
    "timestep": 0.005,
    "path": {"duration": 0.3},
    "camera": {"image_size": 64},
}


@pytest.fixture(autouse=True)
def _one_torch_thread() -> Any:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _warnings_of(fn: Any, *args: Any) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args)
    return [str(w.message) for w in caught]


def _tabletop(config: dict[str, Any] | None = FAST_TABLETOP) -> gymnasium.Env:
    return gymnasium.make(latentim.envs.TABLETOP_ID, config=config)


def test_sb3_warns_about_the_bare_envs() -> None:
    """The defect the wrapper is for: what SB3 says about the thesis's own spaces."""
    said = " ".join(_warnings_of(check_env, _tabletop()))
    assert "neither an image, nor a 1D vector" in said and "symmetric" in said
    said = " ".join(_warnings_of(check_env, gymnasium.make(latentim.envs.PLAYGROUND_ID)))
    assert "symmetric" in said and "float32" in said


@pytest.mark.parametrize("env_id", [latentim.envs.PLAYGROUND_ID, latentim.envs.TABLETOP_ID])
def test_for_rl_passes_both_checkers_without_a_warning(env_id: str) -> None:
    kwargs = {"config": FAST_TABLETOP} if env_id == latentim.envs.TABLETOP_ID else {}
    env = for_rl(gymnasium.make(env_id, **kwargs))
    assert env.action_space == gymnasium.spaces.Box(-1, 1, env.action_space.shape, np.float32)
    assert _warnings_of(check_env, env) == []
    assert _warnings_of(gymnasium_check_env, env.unwrapped) == []


def test_actions_are_rescaled_to_the_env_bounds() -> None:
    env = SymmetricActions(gymnasium.make(latentim.envs.PLAYGROUND_ID))
    inner = env.env.action_space
    np.testing.assert_array_equal(env.action(-np.ones(3, np.float32)), inner.low)
    np.testing.assert_array_equal(env.action(np.ones(3, np.float32)), inner.high)
    np.testing.assert_allclose(env.action(np.zeros(3, np.float32)), [0.0, 0.0, 0.5])
    np.testing.assert_array_equal(env.action(np.full(3, 7.0)), inner.high)  # clipped
    assert env.action(np.zeros(3)).dtype == inner.dtype


def test_depth_image_is_height_above_the_table_channel_first() -> None:
    env = DepthImage(_tabletop())
    assert env.far == pytest.approx(0.85) and env.near == 0.0  # the camera's height
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (1, 64, 64), np.uint8)
    np.testing.assert_array_equal(
        env.observation(np.array([[0.85, 4.0], [0.0, 0.6375]], np.float32)),
        [[[0, 0], [255, 64]]],  # table and missed rays 0, the camera 255, a quarter up 64
    )
    obs, _ = env.reset(seed=0, options={"object": "cylinder"})
    assert obs.dtype == np.uint8 and obs.shape == (1, 64, 64)
    assert obs.min() == 0 and 10 < obs.max() < 255  # the table, and an object on it
    with pytest.raises(ValueError, match=r"near = 0\.9, far = 0\.85"):
        DepthImage(_tabletop(), near=0.9)


def test_for_rl_refuses_an_env_it_cannot_wrap() -> None:
    class Discrete(gymnasium.Env):
        observation_space = gymnasium.spaces.Discrete(2)
        action_space = gymnasium.spaces.Discrete(2)

    with pytest.raises(ValueError, match="a Box with finite bounds"):
        for_rl(Discrete())


def _ppo(env: gymnasium.Env, policy: str, steps: int) -> PPO:
    model = PPO(policy, env, n_steps=steps // 2, batch_size=32, n_epochs=1, seed=0, device="cpu")
    assert _warnings_of(model.learn, steps) == []
    assert model.num_timesteps == steps
    return model


def test_ppo_trains_on_the_playground() -> None:
    model = _ppo(for_rl(gymnasium.make(latentim.envs.PLAYGROUND_ID)), "MlpPolicy", 256)
    action, _ = model.predict(np.array([4.0, 4.0]), deterministic=True)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)


def test_ppo_cnn_policy_trains_on_the_tabletop_depth_image() -> None:
    env = for_rl(_tabletop())
    model = _ppo(env, "CnnPolicy", 128)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (5,) and np.all(np.abs(action) <= 1)


@pytest.mark.slow
def test_ppo_cnn_policy_trains_on_the_thesis_tabletop() -> None:
    """The thesis's world (128 px, the whole path), a few hundred steps: minutes."""
    _ppo(for_rl(_tabletop(None)), "CnnPolicy", 384)
