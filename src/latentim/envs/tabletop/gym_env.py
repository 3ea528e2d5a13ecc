"""A Gymnasium environment of the table-top world: one interaction per episode.

``reset`` samples an object (type, size, z-orientation) and returns the depth image
before the action; ``step(action)`` runs one interaction and returns the effect in
``info``; the episode then ends. The action is normalised to [0, 1]^5 (what Gymnasium
recommends, and how the data set samples it): ``r_path = low + a[0] (high - low)``,
``phi_path = 2 pi a[1]``, and the aperture is the argmax of ``a[2:5]`` (closed,
half-open, open). ``info["action"]`` is the thesis's 5D action vector (Section 7.1.2,
r_path [m], phi_path [rad], one-hot aperture), as the data set stores it.

>>> import gymnasium
>>> import latentim.envs.tabletop  # registers the environment
>>> env = gymnasium.make("latentim/TableTop-v0")
>>> depth, info = env.reset(seed=0)
>>> depth.shape
(128, 128)
>>> _, reward, terminated, truncated, info = env.step(np.array([0.4, 0.0, 0, 0, 1.0]))
>>> terminated, info["effect"].shape, [round(float(a), 3) for a in info["action"]]
(True, (5,), [0.28, 0.0, 0.0, 0.0, 1.0])

Render modes: ``rgb_array`` (MuJoCo's offscreen renderer, from the ``overview``
camera; needs an OpenGL backend, e.g. ``MUJOCO_GL=egl`` set before mujoco is
imported) and ``depth_array`` (the depth camera's image, by ray casting, no GL: the
last observation). The frame shows the scene after the last ``reset`` or ``step``;
``render_fps`` is one frame per second, as each step is a whole interaction.

Gymnasium 1.x no longer loads plugin entry points by itself: import ``latentim.envs``
(or ``latentim.envs.tabletop``) first, or name the module in the id,
``gymnasium.make("latentim.envs.tabletop:latentim/TableTop-v0")``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from latentim.config.tabletop import TableTopConfig
from latentim.envs.registration import TABLETOP_ID as ENV_ID
from latentim.envs.registration import register_envs
from latentim.envs.tabletop.names import APERTURE_NAMES

from .interaction import InteractionSpec, TableTopSimulator
from .objects import ObjectParams, object_from_unit
from .path import SemicirclePath


class TableTopEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One-step episodes: observe the object's depth image, act once, get the effect."""

    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 1}  # noqa: RUF012

    def __init__(
        self,
        config: TableTopConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = " or ".join(self.metadata["render_modes"])
            raise ValueError(f"render_mode = {render_mode!r}: choose {modes}")
        self.render_mode = render_mode
        self._size = (height, width)
        self._scene: tuple[mujoco.MjModel, mujoco.MjData] | None = None
        self._depth: np.ndarray | None = None
        self._renderer: mujoco.Renderer | None = None
        if isinstance(config, dict):
            config = TableTopConfig.model_validate(config)
        self.cfg = config or TableTopConfig(carrier="floating")
        self.sim = TableTopSimulator(self.cfg)
        size = self.cfg.camera.image_size
        self.observation_space = spaces.Box(
            0.0, self.cfg.camera.max_depth, (size, size), np.float32
        )
        self.action_space = spaces.Box(0.0, 1.0, (5,), np.float32)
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
            name,
            (float(u[0]), float(u[1])),
            float(2 * np.pi * u[2]),
            self.cfg.resolved_object_model(),
        )
        depth = self._observe(self._object)
        return depth, {"object": name, "object_params": self._object.as_array()}

    def _observe(self, obj: ObjectParams) -> np.ndarray:
        spec = InteractionSpec(0, obj, "closed", self.cfg.path.r_path.low, 0.0)
        model, data, _ = self.sim.build(spec)
        mujoco.mj_step(
            model, data, nstep=max(1, round(self.cfg.path.settle_time / self.cfg.timestep))
        )
        self._show(model, data)
        self._depth = self.sim.camera.render(model, data)
        return self._depth.copy()

    def _show(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Keep the scene that render() draws in rgb_array mode."""
        if self.render_mode != "rgb_array":
            return
        if self._renderer is not None and self._scene is not None and self._scene[0] is not model:
            self._renderer.close()
            self._renderer = None
        self._scene = (model, data)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._object is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape != (5,) or not np.isfinite(a).all():
            raise ValueError(f"action must be 5 finite numbers in [0, 1], got {a!r}")
        u = np.clip(a, 0.0, 1.0)
        r = self.cfg.path.r_path
        aperture = APERTURE_NAMES[int(np.argmax(u[2:5]))]
        r_path = float(r.low + u[0] * (r.high - r.low))
        spec = InteractionSpec(
            self._episode, self._object, aperture, r_path, float(2 * np.pi * u[1])
        )
        # Recording keeps qpos copies only: the interaction's numbers are the same.
        rgb = self.render_mode == "rgb_array"
        result = self.sim.run(
            spec, record_every=self.cfg.path.duration if rgb else None, depth_after=True
        )
        if rgb:
            model, data, _ = self.sim.build(spec)
            data.qpos[:] = result.frames[-1]
            mujoco.mj_forward(model, data)
            self._show(model, data)
        self._episode += 1
        path = SemicirclePath(spec.r_path, spec.phi_path, self.cfg.path.clearance)
        info = {
            "effect": result.effect,
            "action": spec.action,
            "flags": result.flags,
            "aperture": aperture,
            "object": self._object.name,
            "object_pose_before": result.first_pose,
            "object_pose_after": result.last_pose,
            "path_end": path.point(1.0),
        }
        self._object = None
        assert result.depth_after is not None
        self._depth = result.depth_after
        return result.depth_after.copy(), 0.0, True, False, info

    def render(self) -> np.ndarray | None:
        """The scene after the last reset/step: uint8 [H, W, 3] or float32 depth [m]."""
        if self.render_mode is None:
            return None
        if self.render_mode == "depth_array":
            if self._depth is None:
                raise RuntimeError("call reset() before render()")
            return self._depth.copy()
        if self._scene is None:
            raise RuntimeError("call reset() before render()")
        model, data = self._scene
        if self._renderer is None:
            height, width = self._size
            try:
                self._renderer = mujoco.Renderer(model, height, width)
            except Exception as err:
                raise RuntimeError(
                    f"rgb_array needs an OpenGL backend ({err}); set MUJOCO_GL=egl (or osmesa) "
                    "before importing mujoco, or use render_mode='depth_array'"
                ) from None
        self._renderer.update_scene(data, camera="overview")
        return np.asarray(self._renderer.render()).copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._scene = None
        self._depth = None


__all__ = ["ENV_ID", "TableTopEnv", "register_envs"]
