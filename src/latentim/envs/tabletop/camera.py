"""The Kinect-like depth camera above the table (Section 7.2), by ray casting.

``mujoco.mj_multiRay`` casts one ray per pixel from the camera centre, so no display or
GL context is needed. The image holds the z-depth along the optical axis (what a Kinect
reports), in metres; rays that hit nothing read ``max_depth``. Robot geoms (group 1)
are invisible to it, so the image shows only the table and the object.

Most rays see only the table or the floor, which never move. Their hits are cast once
per static scene and kept; each image casts only the rays that pass within a moving
geom's bounding sphere. ``mj_multiRay`` computes every ray on its own, so the image is
the same bytes as casting all of them (``render_all``, which the tests compare).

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
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[SCENE_GROUP] = 1
        self._origin = np.array([0.0, 0.0, self.height])
        # static scene (its geoms' bytes) -> (geomid, dist) of every ray with the moving
        # geoms hidden; a data set has one static scene, the bound only guards misuse
        self._background: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def _cast(
        self, model: mujoco.MjModel, data: mujoco.MjData, vec: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(vec) // 3
        geomid = np.zeros(n, dtype=np.int32)
        dist = np.zeros(n, dtype=np.float64)
        mujoco.mj_multiRay(
            model, data, self._origin, vec, self._groups, 1, -1, geomid, dist, None, n,
            self.max_depth,
        )  # fmt: skip
        return geomid, dist

    def _image(self, geomid: np.ndarray, dist: np.ndarray) -> np.ndarray:
        depth = np.where(geomid >= 0, dist * self._z_of_distance, self.max_depth)
        return depth.reshape(self.size, self.size).astype(np.float32)

    def render_all(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """:meth:`render` casting every ray: the definition the fast path must equal."""
        return self._image(*self._cast(model, data, self._vec))

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """[size, size] float32 depth in metres of the current (forward-computed) scene."""
        seen = self._groups[np.clip(model.geom_group, 0, len(self._groups) - 1)] > 0
        moving = np.flatnonzero(seen & (model.geom_bodyid != 0))
        static = np.flatnonzero(seen & (model.geom_bodyid == 0))
        radius = model.geom_rbound[moving]
        if not len(moving) or not np.all(radius > 0):  # an unbounded moving geom: cast all
            return self.render_all(model, data)
        geomid, dist = self._static_hits(model, data, static, moving)
        geomid, dist = geomid.copy(), dist.copy()
        # one sphere per body around all its seen geoms (a cup is a dozen of them)
        bodies, of_body = np.unique(model.geom_bodyid[moving], return_inverse=True)
        centres = data.xpos[bodies]
        reach = np.linalg.norm(data.geom_xpos[moving] - centres[of_body], axis=1) + radius
        body_radius = np.zeros(len(bodies))
        np.maximum.at(body_radius, of_body, reach)
        rays = self._rays_near(centres - self._origin, body_radius)
        if len(rays):
            vec = np.ascontiguousarray(self.directions[rays].ravel())
            geomid[rays], dist[rays] = self._cast(model, data, vec)
        return self._image(geomid, dist)

    def _rays_near(self, centres: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Indices of the rays that pass within any sphere (centres relative to the
        camera), with a margin far above rounding: the others cannot hit its geom."""
        along = self.directions @ centres.T  # [rays, spheres]
        off2 = np.einsum("ij,ij->i", centres, centres)[None, :] - along**2
        reach = radius * (1 + 1e-6) + 1e-6
        near = (off2 <= reach**2) & (along >= -reach)
        return np.flatnonzero(near.any(axis=1))

    def _static_hits(
        self, model: mujoco.MjModel, data: mujoco.MjData, static: np.ndarray, moving: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        key = b"".join(
            np.ascontiguousarray(a).tobytes()
            for a in (
                static,
                model.geom_type[static],
                model.geom_size[static],
                data.geom_xpos[static],
                data.geom_xmat[static],
            )
        )
        hit = self._background.get(key)
        if hit is None:
            saved = model.geom_group[moving].copy()
            model.geom_group[moving] = len(self._groups) - 1  # a group the camera ignores
            try:
                hit = self._cast(model, data, self._vec)
            finally:
                model.geom_group[moving] = saved
            if len(self._background) >= 8:
                self._background.clear()
            self._background[key] = hit
        return hit
