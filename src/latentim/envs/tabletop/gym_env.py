"""A Gymnasium environment of the table-top world: one interaction per episode.

``reset`` samples an object (type, size, z-orientation) and returns the depth image
before the action; ``step(action)`` runs one interaction and returns the effect in
``info``; the episode then ends. The action is the thesis's 5D vector
(r_path, phi_path, closed, half_open, open); the aperture is the argmax of the last three.

>>> import gymnasium
>>> import latentim.envs.tabletop  # registers the environment
>>> env = gymnasium.make("latentim/TableTop-v0")
>>> depth, info = env.reset(seed=0)
>>> depth.shape
(128, 128)
>>> _, reward, terminated, truncated, info = env.step(np.array([0.28, 0.0, 0, 0, 1.0]))
>>> terminated, info["effect"].shape
(True, (5,))

Gymnasium 1.x no longer loads plugin entry points by itself: import
``latentim.envs.tabletop`` first, or name the module in the id,
``gymnasium.make("latentim.envs.tabletop:latentim/TableTop-v0")``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from latentim.config.tabletop import TableTopConfig
from latentim.data.interactions import APERTURE_NAMES

from .interaction import InteractionSpec, TableTopSimulator
from .objects import ObjectParams, object_from_unit
from .path import SemicirclePath

ENV_ID = "latentim/TableTop-v0"


class TableTopEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One-step episodes: observe the object's depth image, act once, get the effect."""

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium's class attribute

    def __init__(self, config: TableTopConfig | dict[str, Any] | None = None) -> None:
        if isinstance(config, dict):
            config = TableTopConfig.model_validate(config)
        self.cfg = config or TableTopConfig(carrier="floating")
        self.sim = TableTopSimulator(self.cfg)
        size = self.cfg.camera.image_size
        self.observation_space = spaces.Box(
            0.0, self.cfg.camera.max_depth, (size, size), np.float32
        )
        r = self.cfg.path.r_path
        self.action_space = spaces.Box(
            low=np.array([r.low, 0.0, 0.0, 0.0, 0.0], dtype=np.float32),
            high=np.array([r.high, 2 * np.pi, 1.0, 1.0, 1.0], dtype=np.float32),
            dtype=np.float32,
        )
        self._object: ObjectParams | None = None
        self._episode = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Sample an object (``options={"object": "cup"}`` fixes its type)."""
        super().reset(seed=seed)
        options = options or {}
        name = (
            options.get("object")
            or self.cfg.objects[int(self.np_random.integers(len(self.cfg.objects)))]
        )
        if name not in self.cfg.objects:
            raise ValueError(f"unknown object {name!r}; choose from {self.cfg.objects}")
        u = self.np_random.random(3)
        self._object = object_from_unit(
            name, (float(u[0]), float(u[1])), float(2 * np.pi * u[2]), self.cfg.object_model
        )
        depth = self._observe(self._object)
        return depth, {"object": name, "object_params": self._object.as_array()}

    def _observe(self, obj: ObjectParams) -> np.ndarray:
        spec = InteractionSpec(0, obj, "closed", self.cfg.path.r_path.low, 0.0)
        model, data, _ = self.sim.build(spec)
        import mujoco

        mujoco.mj_step(
            model, data, nstep=max(1, round(self.cfg.path.settle_time / self.cfg.timestep))
        )
        return self.sim.camera.render(model, data)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._object is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape != (5,) or not np.isfinite(a).all():
            raise ValueError(
                f"action must be 5 finite numbers (r_path, phi_path, one-hot), got {a!r}"
            )
        aperture = APERTURE_NAMES[int(np.argmax(a[2:5]))]
        spec = InteractionSpec(self._episode, self._object, aperture, float(a[0]), float(a[1]))
        result = self.sim.run(spec, depth_after=True)
        self._episode += 1
        path = SemicirclePath(spec.r_path, spec.phi_path, self.cfg.path.clearance)
        info = {
            "effect": result.effect,
            "flags": result.flags,
            "aperture": aperture,
            "object": self._object.name,
            "object_pose_before": result.first_pose,
            "object_pose_after": result.last_pose,
            "path_end": path.point(1.0),
        }
        self._object = None
        assert result.depth_after is not None
        return result.depth_after, 0.0, True, False, info


def register_envs() -> None:
    """Register ``latentim/TableTop-v0`` with Gymnasium (idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="latentim.envs.tabletop.gym_env:TableTopEnv")
