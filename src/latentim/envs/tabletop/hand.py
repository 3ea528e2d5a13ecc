"""Section 7.1.2: the three-finger hand and its apertures (closed, half-open, open).

Hand frame: x is the approach direction (the fingers point along it), y lateral, z up.
Two fingers sit on the +y side of the palm, one opposing "thumb" on the -y side; each
has two links on hinges about z, with force-limited position actuators, so a finger
stops on contact instead of crushing through the object. Positive joint angles curl a
finger inwards.

* closed: every finger curled into a fist in front of the palm; it can only push.
* half_open: the fingers bent in and their distal links parallel, close together in
  front of the palm (a 6.7 cm gap); the same grasp reflex closes them, so only an
  object that ends up between the parallel fingers is held and lifted; a wider one is
  pushed by the finger tips.
* open: the fingers spread (a power grasp, 19 cm between the tips); a grasp reflex
  closes them once the object is inside the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from latentim.envs.tabletop.names import APERTURE_NAMES

from .objects import ROBOT_CONTACT

HAND_BODY = "hand"
TCP_SITE = "tcp"
ROBOT_GROUP = 1  # the depth camera ignores this group

PALM_HALF = (0.015, 0.08, 0.035)  # half sizes [m] along (x, y, z)
FINGER_BASE_Y = 0.06
FINGER_BASE_Z = 0.022
PROXIMAL_LENGTH = 0.07
DISTAL_LENGTH = 0.05
FINGER_RADIUS = 0.01
TCP_X = 0.10  # grasp centre in front of the palm: the point that follows the path
FINGER_KP = 8.0  # N m / rad
FINGER_TORQUE = 1.2  # N m force limit
HAND_MASS = 0.6  # kg, palm + fingers

# (name, base y, base z, side): side +1 curls towards -y, -1 towards +y
FINGERS = (
    ("f1", FINGER_BASE_Y, FINGER_BASE_Z, 1),
    ("f2", FINGER_BASE_Y, -FINGER_BASE_Z, 1),
    ("thumb", -FINGER_BASE_Y, 0.0, -1),
)

# (proximal, distal) joint targets [rad] of each aperture, the same for every finger
APERTURE_POSE: dict[str, tuple[float, float]] = {
    "closed": (1.5, 1.5),
    "half_open": (0.25, -0.25),
    "open": (-0.6, 0.5),
}
REFLEX_POSE = (1.2, 1.2)  # the open hand's grasp reflex: close until the force limit stops it


@dataclass(frozen=True)
class Aperture:
    """One aperture: finger targets before the path, and whether the grasp reflex is armed."""

    name: str
    pose: tuple[float, float]
    reflex: bool

    @classmethod
    def named(cls, name: str) -> Aperture:
        if name not in APERTURE_POSE:
            raise ValueError(f"unknown aperture {name!r}; choose from {list(APERTURE_NAMES)}")
        return cls(name, APERTURE_POSE[name], reflex=name != "closed")

    @property
    def one_hot(self) -> np.ndarray:
        v = np.zeros(3, dtype=np.float32)
        v[APERTURE_NAMES.index(self.name)] = 1.0
        return v


def finger_joint_names() -> list[str]:
    """Joint names in actuator order: for each finger, proximal then distal."""
    return [f"{f}_{link}" for f, *_ in FINGERS for link in ("prox", "dist")]


def _robot_geom(body: mujoco.MjsBody, **kw: object) -> mujoco.MjsGeom:
    g = body.add_geom(**kw)
    g.contype, g.conaffinity = ROBOT_CONTACT
    g.group = ROBOT_GROUP
    g.friction = [1.0, 0.005, 0.0001]
    g.condim = 4  # torsional friction: a held object does not spin out of the fingers
    g.rgba = [0.35, 0.35, 0.4, 1]
    return g


def add_hand(
    spec: mujoco.MjSpec, parent: mujoco.MjsBody, pos: list[float], quat: list[float], free: bool
) -> mujoco.MjsBody:
    """Add the palm, three two-link fingers, their actuators and the ``tcp`` site."""
    hand = parent.add_body(name=HAND_BODY, pos=pos, quat=quat, gravcomp=1.0)
    if free:
        hand.add_freejoint(name="hand_free")
    link_volume = np.pi * FINGER_RADIUS**2 * (PROXIMAL_LENGTH + DISTAL_LENGTH) * len(FINGERS)
    palm_volume = 8 * PALM_HALF[0] * PALM_HALF[1] * PALM_HALF[2]
    density = HAND_MASS / (link_volume + palm_volume)
    palm = _robot_geom(hand, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PALM_HALF))
    palm.density = density
    hand.add_site(name=TCP_SITE, pos=[TCP_X, 0, 0], size=[0.005, 0, 0])
    base_x = PALM_HALF[0] + FINGER_RADIUS
    for name, y, z, side in FINGERS:
        prox = hand.add_body(name=f"{name}_prox", pos=[base_x, y, z], gravcomp=1.0)
        prox.add_joint(
            name=f"{name}_prox",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, -side],
            range=[-0.8, 1.6],
            damping=0.05,
            armature=0.001,
        )
        g = _robot_geom(prox, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[FINGER_RADIUS, 0, 0])
        g.fromto = [0, 0, 0, PROXIMAL_LENGTH, 0, 0]
        g.density = density
        dist = prox.add_body(name=f"{name}_dist", pos=[PROXIMAL_LENGTH, 0, 0], gravcomp=1.0)
        dist.add_joint(
            name=f"{name}_dist",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, -side],
            range=[-0.3, 1.6],
            damping=0.05,
            armature=0.001,
        )
        g = _robot_geom(dist, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[FINGER_RADIUS * 0.9, 0, 0])
        g.fromto = [0, 0, 0, DISTAL_LENGTH, 0, 0]
        g.density = density
    for joint in finger_joint_names():
        act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=FINGER_KP, kv=0.05)
        act.forcelimited = True
        act.forcerange = [-FINGER_TORQUE, FINGER_TORQUE]
    return hand


def finger_targets(pose: tuple[float, float]) -> np.ndarray:
    """Actuator targets for every finger at one (proximal, distal) pose."""
    return np.tile(np.asarray(pose, dtype=np.float64), len(FINGERS))


def object_inside_hand(
    hand_pos: np.ndarray, hand_rot: np.ndarray, obj_pos: np.ndarray, obj_top: float
) -> bool:
    """Grasp-reflex trigger: the object's axis is between the fingers, at the grasp centre.

    ``hand_rot`` is the 3x3 world rotation of the hand frame; positions are world [m].
    """
    local = hand_rot.T @ (obj_pos - hand_pos)
    return bool(local[0] < TCP_X + 0.01 and abs(local[1]) < FINGER_BASE_Y and hand_pos[2] < obj_top)
