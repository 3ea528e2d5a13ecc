"""The Kinect-like depth camera above the table (Section 7.2), by ray casting.

``mujoco.mj_multiRay`` casts one ray per pixel from the camera centre, so no display or
GL context is needed. The image holds the z-depth along the optical axis (what a Kinect
reports), in metres; rays that hit nothing read ``max_depth``. Robot geoms (group 1)
are invisible to it, so the image shows only the table and the object.

>>> cam = DepthCamera(height=0.85, fov_deg=57.0, size=4)
>>> cam.directions.shape
(16, 3)
"""

from __future__ import annotations

import mujoco
import numpy as np

from .objects import SCENE_GROUP


class DepthCamera:
    """A pinhole depth camera at (0, 0, height) looking straight down at the table centre.

    Row 0 of the image is the +y edge of the view, column 0 the -x edge.
    """

    def __init__(self, height: float, fov_deg: float, size: int, max_depth: float = 4.0) -> None:
        self.height = height
        self.size = size
        self.max_depth = max_depth
        half = np.tan(np.deg2rad(fov_deg) / 2)
        c = (np.arange(size) + 0.5) / size * 2 - 1  # pixel centres in (-1, 1)
        xs = c[None, :] * half
        ys = -c[:, None] * half
        rays = np.stack(np.broadcast_arrays(xs, ys, -np.ones((size, size))), axis=-1).reshape(-1, 3)
        norm = np.linalg.norm(rays, axis=1)
        self.directions = rays / norm[:, None]
        # distance along a ray times this is the depth along the optical axis
        self._z_of_distance = 1.0 / norm
        self._vec = np.ascontiguousarray(self.directions.ravel())
        self._geomid = np.zeros(size * size, dtype=np.int32)
        self._dist = np.zeros(size * size, dtype=np.float64)
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[SCENE_GROUP] = 1

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """[size, size] float32 depth in metres of the current (forward-computed) scene."""
        origin = np.array([0.0, 0.0, self.height])
        mujoco.mj_multiRay(
            model,
            data,
            origin,
            self._vec,
            self._groups,
            1,
            -1,
            self._geomid,
            self._dist,
            None,
            self.size * self.size,
            self.max_depth,
        )
        depth = np.where(self._geomid >= 0, self._dist * self._z_of_distance, self.max_depth)
        return depth.reshape(self.size, self.size).astype(np.float32)
