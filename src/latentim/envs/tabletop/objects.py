"""Section 7.1.1: the three objects (cup, cylinder, sphere) as MuJoCo bodies.

Every object is one free body whose origin is its geometric centre, so that the effect
(7.1.3) is the motion of that point. ``ObjectParams`` is what the data set stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from latentim.config.tabletop import ObjectsConfig, Range
from latentim.envs.tabletop.names import OBJECT_NAMES

OBJECT_BODY = "object"
SCENE_GROUP = 0  # geoms the depth camera sees
COLLISION_GROUP = 3  # collision-only geoms, invisible to the camera and the renderer
CUP_WALL_SEGMENTS = 12
CUP_WALL_THICKNESS = 0.006
CUP_HANDLE_RADIUS = 0.008

# contype / conaffinity bits: objects touch everything, the robot touches objects and
# the table but never itself (the fist's fingers overlap when curled).
OBJECT_CONTACT = (1, 3)
TABLE_CONTACT = (1, 1)
ROBOT_CONTACT = (2, 1)


@dataclass(frozen=True)
class ObjectParams:
    """One object instance: type, size and z-orientation on the table."""

    name: str
    radius: float
    height: float
    yaw: float

    def as_array(self) -> np.ndarray:
        """(radius, height, yaw) as stored in ``Interactions.object_params``."""
        return np.array([self.radius, self.height, self.yaw], dtype=np.float32)

    @property
    def type_index(self) -> int:
        return OBJECT_NAMES.index(self.name)


def _size(r: Range | None) -> Range:
    if r is None:
        raise ValueError(
            "object size range not resolved: pass TableTopConfig.resolved_object_model()"
        )
    return r


def object_from_unit(
    name: str, u_size: tuple[float, float], yaw: float, cfg: ObjectsConfig
) -> ObjectParams:
    """Map two uniform numbers in [0, 1) to the object's size within its configured range."""
    if name == "cup":
        return ObjectParams("cup", cfg.cup_radius, cfg.cup_height, yaw)
    if name == "cylinder":
        radius, height = _size(cfg.cylinder_radius), _size(cfg.cylinder_height)
        r = radius.low + u_size[0] * (radius.high - radius.low)
        h = height.low + u_size[1] * (height.high - height.low)
        return ObjectParams("cylinder", r, h, yaw)
    if name == "sphere":
        radius = _size(cfg.sphere_radius)
        r = radius.low + u_size[0] * (radius.high - radius.low)
        return ObjectParams("sphere", r, 2 * r, yaw)
    raise ValueError(f"unknown object {name!r}; choose from {list(OBJECT_NAMES)}")


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _set_contact(geom: mujoco.MjsGeom, bits: tuple[int, int]) -> None:
    geom.contype, geom.conaffinity = bits


def add_object(spec: mujoco.MjSpec, obj: ObjectParams, cfg: ObjectsConfig) -> None:
    """Add the object as a free body resting at the table centre (table surface is z = 0)."""
    body = spec.worldbody.add_body(
        name=OBJECT_BODY, pos=[0, 0, obj.height / 2], quat=_yaw_quat(obj.yaw)
    )
    body.add_freejoint(name="object_free")
    friction = [cfg.friction, 0.005, cfg.rolling_friction]
    geoms: list[mujoco.MjsGeom] = []
    if obj.name == "sphere":
        g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[obj.radius, 0, 0])
        g.condim = 6  # rolling friction, so that a pushed ball comes to rest
        g.density = cfg.density
        geoms.append(g)
    elif obj.name == "cylinder":
        g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[obj.radius, obj.height / 2, 0])
        g.density = cfg.density
        geoms.append(g)
    else:
        geoms.extend(_add_cup_geoms(body, obj, cfg))
    for g in geoms:
        if cfg.torsional_friction and obj.name != "sphere":
            # condim 3 ignores the torsional coefficient; 4 lets the contact patch resist
            # turning (docs/preregistration.md §2)
            g.condim = 4
        _set_contact(g, OBJECT_CONTACT)
        g.friction = friction
        if g.group != COLLISION_GROUP:
            g.group = SCENE_GROUP
        g.rgba = {
            "cup": [0.85, 0.3, 0.25, 1],
            "cylinder": [0.25, 0.45, 0.85, 1],
            "sphere": [0.3, 0.75, 0.35, 1],
        }[obj.name]


def _add_cup_geoms(
    body: mujoco.MjsBody, obj: ObjectParams, cfg: ObjectsConfig
) -> list[mujoco.MjsGeom]:
    """A cup: a hollow shell the camera sees, a solid cylinder that collides, a handle.

    The shell (a bottom disc and a ring of wall boxes) is only drawn and seen by the
    depth camera: colliding with 13 boxes costs 50 contacts on the table. Contacts use
    one solid cylinder of the cup's size instead; nothing ever enters the cup.
    The handle's vertical bar is ``cup_handle_offset`` from the axis and
    ``cup_handle_length`` long (7.1.1); two horizontal bars join it to the wall.
    Returns the geoms that collide and carry the mass.
    """
    r, h, t = obj.radius, obj.height, CUP_WALL_THICKNESS
    shell = [
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, t / 2, 0], pos=[0, 0, -h / 2 + t / 2]
        )
    ]
    half_width = (r - t / 2) * np.tan(np.pi / CUP_WALL_SEGMENTS) + t / 2
    for k in range(CUP_WALL_SEGMENTS):
        a = 2 * np.pi * k / CUP_WALL_SEGMENTS
        shell.append(
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[t / 2, half_width, h / 2],
                pos=[(r - t / 2) * np.cos(a), (r - t / 2) * np.sin(a), 0],
                quat=_yaw_quat(a),
            )
        )
    for g in shell:
        g.contype = g.conaffinity = 0
        g.density = 0.0
        g.group = SCENE_GROUP
        g.rgba = [0.85, 0.3, 0.25, 1]
    solid = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, h / 2, 0])
    solid.group = COLLISION_GROUP
    geoms = [solid]
    volumes = [np.pi * r**2 * h * 0.25]  # a mug's mass sits in its walls: count a quarter
    off, half_len, hr = cfg.cup_handle_offset, cfg.cup_handle_length / 2, CUP_HANDLE_RADIUS
    bars = [
        ([off, 0, -half_len], [off, 0, half_len]),
        ([r - t, 0, -half_len], [off, 0, -half_len]),
        ([r - t, 0, half_len], [off, 0, half_len]),
    ]
    for a_end, b_end in bars:
        g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[hr, 0, 0])
        g.fromto = [*a_end, *b_end]
        geoms.append(g)
        length = float(np.linalg.norm(np.subtract(b_end, a_end)))
        volumes.append(np.pi * hr**2 * length)
    density = cfg.cup_mass / float(np.sum(volumes))
    for g in geoms:
        # the solid carries the mass of its walls' share of its volume, not all of it
        g.density = density * (0.25 if g is solid else 1.0)
    return geoms
