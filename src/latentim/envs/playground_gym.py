"""The Chapter 5 playground as a Gymnasium environment, for agents of your own.

The observation is the robot's position ``S(t) = (x, y)``; the action is the motor
command and the sound, ``M(t) = (h, v, f)``; ``step`` applies Section 5.3's rules
(:class:`~latentim.envs.playground2d.Playground2D`) to ``SM(t) = (h, v, f, x, y)`` and
returns ``S(t+1)``. There is no task: the reward is 0 and episodes do not end (the
registered id truncates after 1000 steps), so an agent brings its own
intrinsic reward. ``info`` holds the area the robot stood in (1 slippery, 2 sticky,
3 random) and the SM vector, the exemplar an IAC agent stores.

IAC proposes SM vectors anywhere in the world; ``reset(options={"position": (x, y)})``
puts the robot at a chosen position, like those proposals.

>>> import gymnasium, latentim.envs  # registers latentim/Playground2D-v0
>>> env = gymnasium.make("latentim/Playground2D-v0")
>>> obs, info = env.reset(seed=0, options={"position": (1.2, 4.0)})
>>> obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0, 0.9]))
>>> obs.round(3).tolist(), info["area"]
([2.7, 4.0], 1)
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from latentim.config.iac import PlaygroundConfig
from latentim.envs.playground2d import Playground2D
from latentim.envs.registration import PLAYGROUND_ID as ENV_ID
from latentim.envs.registration import register_envs

# area id -> RGB of the picture: A1 slippery blue, A2 sticky orange, A3 random grey
_AREA_COLOURS = np.array(
    [[0, 0, 0], [120, 170, 230], [235, 170, 90], [170, 170, 170]], dtype=np.uint8
)


class Playground2DEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Section 5.3's 8x8 world: act with (h, v, f), observe the new (x, y)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        config: PlaygroundConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
        pixels: int = 256,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: choose rgb_array")
        if isinstance(config, dict):
            config = PlaygroundConfig.model_validate(config)
        self.world = Playground2D(config or PlaygroundConfig())
        self.render_mode = render_mode
        self.pixels = int(pixels)
        size = self.world.config.size
        self.observation_space = spaces.Box(0.0, size, (2,), np.float64)
        self.action_space = spaces.Box(
            low=np.array([-1.0, -1.0, 0.0]), high=np.array([1.0, 1.0, 1.0]), dtype=np.float64
        )
        self._position = np.zeros(2)
        self._background: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A uniform position, or ``options={"position": (x, y)}``."""
        super().reset(seed=seed)
        options = options or {}
        if "position" in options:
            pos = np.asarray(options["position"], dtype=np.float64).ravel()
            if pos.shape != (2,) or not self.observation_space.contains(pos):
                size = self.world.config.size
                raise ValueError(
                    f"position = {options['position']!r}: expected (x, y) in [0, {size}]"
                )
        else:
            pos = self.world.sample_sm(1, self.np_random)[0, 3:5]
        self._position = pos.copy()
        return self._position.copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape != (3,) or not np.isfinite(a).all():
            raise ValueError(f"action must be 3 finite numbers (h, v, f), got {action!r}")
        sm = np.concatenate([a, self._position])
        area = int(self.world.area_of(self._position[0], self._position[1]))
        self._position = self.world.step(sm[None, :], self.np_random)[0]
        return self._position.copy(), 0.0, False, False, {"area": area, "sm": sm}

    def render(self) -> np.ndarray | None:
        """The world from above: areas in colour, the robot as a black dot."""
        if self.render_mode is None:
            return None
        n, size = self.pixels, self.world.config.size
        if self._background is None:
            centres = (np.arange(n) + 0.5) / n * size
            x, y = np.meshgrid(centres, centres[::-1])  # row 0 is the top (y = size)
            self._background = _AREA_COLOURS[self.world.area_of(x, y)]
        img = self._background.copy()
        col = self._position[0] / size * n
        row = (1.0 - self._position[1] / size) * n
        rr, cc = np.ogrid[:n, :n]
        dot = (rr + 0.5 - row) ** 2 + (cc + 0.5 - col) ** 2 <= (n / 64) ** 2
        img[dot] = 0
        return img


register_envs()

__all__ = ["ENV_ID", "Playground2DEnv", "register_envs"]
