"""Pictures of one interaction (Fig. 8.1): before and after, and an animated GIF.

RGB via MuJoCo's offscreen renderer when an OpenGL backend works (set ``MUJOCO_GL=egl``
or ``osmesa`` before mujoco is imported; the CLI does so); depth images otherwise.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop import InteractionResult, InteractionSpec, TableTopSimulator


def _depth_to_rgb(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    v = np.clip((far - depth) / max(far - near, 1e-6), 0, 1)
    g = (v * 255).astype(np.uint8)
    return np.stack([g, g, g], axis=-1)


class FrameRenderer:
    """Draws states of one interaction's model: RGB if GL works, else the depth camera."""

    def __init__(
        self, sim: TableTopSimulator, spec: InteractionSpec, width: int = 320, height: int = 240
    ) -> None:
        self.sim = sim
        self.model, self.data, _ = sim.build(spec)
        self.rgb: mujoco.Renderer | None
        try:
            self.rgb = mujoco.Renderer(self.model, height, width)
        except Exception:  # no GL backend here: fall back to depth pictures
            self.rgb = None
        self.camera_height = sim.cfg.camera.height

    @property
    def mode(self) -> str:
        return "rgb" if self.rgb is not None else "depth"

    def frame(self, qpos: np.ndarray, camera: str = "overview") -> np.ndarray:
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        if self.rgb is not None:
            self.rgb.update_scene(self.data, camera=camera)
            return np.asarray(self.rgb.render()).copy()
        depth = self.sim.camera.render(self.model, self.data)
        img = _depth_to_rgb(depth, self.camera_height - 0.3, self.camera_height)
        return np.asarray(Image.fromarray(img).resize((240, 240), Image.Resampling.NEAREST))

    def close(self) -> None:
        if self.rgb is not None:
            self.rgb.close()


def _label(img: np.ndarray, text: str) -> np.ndarray:
    pil = Image.fromarray(img)
    ImageDraw.Draw(pil).text((6, 4), text, fill=(255, 255, 255))
    return np.asarray(pil)


def render_interaction(
    cfg: TableTopConfig,
    spec: InteractionSpec,
    png: Path,
    gif: Path | None = None,
    frame_period: float = 0.08,
) -> tuple[InteractionResult, str]:
    """Run ``spec`` and write before | after to ``png`` (and every frame to ``gif``).

    Returns the interaction's result and the picture mode (``rgb`` or ``depth``).
    """
    from latentim.data.collect import report_mujoco_warnings
    from latentim.envs.tabletop import drain_mujoco_warnings
    from latentim.outputs import check_output_path

    check_output_path(png, kind="file", suffixes=(".png",))
    if gif is not None:
        check_output_path(gif, flag="--gif", kind="file", suffixes=(".gif",))
    sim = TableTopSimulator(cfg)
    drain_mujoco_warnings()
    result = sim.run(spec, record_every=frame_period)
    report_mujoco_warnings(drain_mujoco_warnings(), f"in interaction {spec.index}")
    renderer = FrameRenderer(sim, spec)
    try:
        before = renderer.frame(result.frames[0])
        after = renderer.frame(result.frames[-1])
        e = result.effect
        caption = (
            f"{spec.object.name}, {spec.aperture}: dx={e[0]:+.3f} dy={e[1]:+.3f} dz={e[2]:+.3f} m"
        )
        panel = np.concatenate(
            [_label(before, "before"), _label(after, "after  " + caption)], axis=1
        )
        png.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(panel).save(png, optimize=True)
        if gif is not None:
            frames = [Image.fromarray(renderer.frame(q)) for q in result.frames]
            gif.parent.mkdir(parents=True, exist_ok=True)
            frames[0].save(
                gif,
                save_all=True,
                append_images=frames[1:],
                duration=int(frame_period * 1000),
                loop=0,
            )
    finally:
        renderer.close()
    return result, renderer.mode
