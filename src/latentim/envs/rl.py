"""latentim's worlds with the spaces that RL libraries expect: :func:`for_rl`.

The environments keep the spaces of the thesis: the table-top observes a float32 depth
image in metres, ``(128, 128)``, and acts in ``[0, 1]^5``; the playground acts with
``(h, v, f)`` in ``[-1, 1]^2 x [0, 1]``. stable-baselines3 (and most PPO/SAC code)
wants an image as ``uint8`` with a channel axis and actions in a symmetric float32
Box ``[-1, 1]^n``. :func:`for_rl` wraps an environment so that both hold, with nothing
changed in the world: an action ``a`` in ``[-1, 1]`` is rescaled to the env's own bounds,
``low + (a + 1) / 2 (high - low)``, and the depth image becomes the height above the
table, ``255 (far - depth) / (far - near)`` clipped to ``[0, 255]``, channel first.

>>> import gymnasium, latentim.envs  # registers the ids
>>> env = for_rl(gymnasium.make("latentim/Playground2D-v0"))
>>> env.action_space
Box(-1.0, 1.0, (3,), float32)
>>> obs, info = env.reset(seed=0, options={"position": (1.2, 4.0)})
>>> obs, *_ = env.step(np.array([0.0, -1.0, 0.8], np.float32))  # h 0.0, v -1.0, f 0.9
>>> obs.round(3).tolist()
[1.2, 1.0]
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

PIXEL_MAX = 255


class SymmetricActions(gymnasium.ActionWrapper[Any, np.ndarray, np.ndarray]):
    """Actions in the float32 Box ``[-1, 1]^n``, rescaled to the wrapped env's bounds."""

    def __init__(self, env: gymnasium.Env[Any, np.ndarray]) -> None:
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, spaces.Box) or not (
            np.isfinite(space.low).all() and np.isfinite(space.high).all()
        ):
            raise ValueError(f"action_space = {space}: a Box with finite bounds is needed")
        self._low = space.low.astype(np.float64)
        self._span = space.high.astype(np.float64) - self._low
        self._dtype = space.dtype
        self.action_space = spaces.Box(-1.0, 1.0, space.shape, np.float32)

    def action(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return (self._low + (a + 1.0) / 2.0 * self._span).astype(self._dtype)


class DepthImage(gymnasium.ObservationWrapper[np.ndarray, Any, np.ndarray]):
    """A depth image in metres, ``[H, W]``, as a ``uint8`` image ``[1, H, W]``: nearer is
    brighter, ``far`` (the table, by default: the camera's height) reads 0, ``near``
    (default 0 m, the camera) reads 255. 255 levels over the 0.85 m of the table-top's
    camera are 3.3 mm each; the objects stand 5-30 cm tall."""

    def __init__(
        self,
        env: gymnasium.Env[np.ndarray, Any],
        near: float = 0.0,
        far: float | None = None,
    ) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 2:
            raise ValueError(f"observation_space = {space}: a depth image [H, W] is needed")
        if far is None:
            camera = getattr(getattr(env.unwrapped, "cfg", None), "camera", None)
            far = float(camera.height) if camera is not None else float(space.high.max())
        if not far > near >= 0:
            raise ValueError(f"near = {near}, far = {far}: need 0 <= near < far [m]")
        self.near, self.far = float(near), float(far)
        self.observation_space = spaces.Box(0, PIXEL_MAX, (1, *space.shape), np.uint8)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        height = (self.far - np.asarray(observation, dtype=np.float64)) / (self.far - self.near)
        pixels = np.rint(np.clip(height, 0.0, 1.0) * PIXEL_MAX).astype(np.uint8)
        return pixels[None]


def for_rl(
    env: gymnasium.Env[Any, Any], near: float = 0.0, far: float | None = None
) -> gymnasium.Env[Any, Any]:
    """``env`` with symmetric float32 actions and, if it observes a depth image, that image
    as ``uint8 [1, H, W]`` (:class:`DepthImage`, with ``near`` and ``far``): ready for
    stable-baselines3's ``CnnPolicy`` (table-top) or ``MlpPolicy`` (playground)."""
    space = env.observation_space
    if isinstance(space, spaces.Box) and len(space.shape) == 2:
        env = DepthImage(env, near=near, far=far)
    return SymmetricActions(env)


__all__ = ["DepthImage", "SymmetricActions", "for_rl"]
