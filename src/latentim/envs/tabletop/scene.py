"""The table-top scene built with ``mujoco.MjSpec``: table, one object, hand, carrier.

The table surface is the plane z = 0 with its centre at the origin; the object rests at
the centre; the floor is ``TABLE_HEIGHT`` below. One model is compiled per interaction
(a few ms), because the object's size and the hand's start pose change every time.
"""

from __future__ import annotations

import mujoco
import numpy as np

from latentim.config.tabletop import TableTopConfig

from .hand import HAND_BODY, TCP_X
from .objects import SCENE_GROUP, TABLE_CONTACT, ObjectParams, add_object
from .path import SemicirclePath
from .robot import Carrier

TABLE_HEIGHT = 0.75
TABLE_THICKNESS = 0.03


def hand_pose_at(path: SemicirclePath, s: float) -> tuple[np.ndarray, np.ndarray]:
    """World (position, quaternion) of the hand body when its grasp centre is at ``s``."""
    rot = path.rotation
    return path.point(s) - rot @ np.array([TCP_X, 0.0, 0.0]), path.quat


def build_spec(
    cfg: TableTopConfig, obj: ObjectParams, path: SemicirclePath, carrier: Carrier
) -> mujoco.MjSpec:
    """The whole scene for one interaction, with the hand at the start of ``path``."""
    spec = mujoco.MjSpec()
    spec.modelname = "latentim_tabletop"
    spec.compiler.degree = False  # every angle in this package is in radians
    spec.option.timestep = cfg.timestep
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0  # stiffer friction: held objects slip less
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    world = spec.worldbody
    hs = cfg.table_half_size
    # The table top is a plane (cheap, specialised contacts; rays respect its size). An
    # object past its edge would fall: it is flagged as having left the table instead.
    table = world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[hs, hs, 0.01],
        rgba=[0.75, 0.65, 0.5, 1],
    )
    slab = world.add_geom(
        name="table_slab",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hs, hs, TABLE_THICKNESS / 2],
        pos=[0, 0, -TABLE_THICKNESS / 2 - 0.001],
        rgba=[0.6, 0.5, 0.38, 1],
    )
    slab.contype = slab.conaffinity = 0
    slab.group = 2  # drawn, not seen by the depth camera
    floor = world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, -TABLE_HEIGHT],
        rgba=[0.3, 0.3, 0.3, 1],
    )
    for g in (table, floor):
        g.contype, g.conaffinity = TABLE_CONTACT
        g.group = SCENE_GROUP
        g.friction = [0.6, 0.005, 0.0001]
    world.add_light(
        pos=[0.5, -0.5, 2.0], dir=[-0.25, 0.25, -1], diffuse=[0.9, 0.9, 0.9], castshadow=False
    )
    world.add_camera(
        name="overview", pos=[0.96, -0.96, 0.78], xyaxes=[0.707, 0.707, 0, -0.295, 0.295, 0.908]
    )
    world.add_camera(
        name="top",
        pos=[0, 0, cfg.camera.height],
        xyaxes=[1, 0, 0, 0, 1, 0],
        fovy=cfg.camera.fov_deg,
    )
    add_object(spec, obj, cfg.resolved_object_model())
    pos, quat = hand_pose_at(path, 0.0)
    carrier.build(spec, pos, quat)
    return spec


def compile_scene(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


__all__ = ["HAND_BODY", "TABLE_HEIGHT", "build_spec", "compile_scene", "hand_pose_at"]
