"""One interaction (Section 7.2): place an object, take a depth image, follow the path.

Pure: parameters in, arrays out. ``sample_interaction(cfg, seed, index)`` derives every
parameter of interaction ``index`` from ``(seed, index)`` alone, so any one interaction
of a data set can be recomputed bit-identically without the others:

>>> from latentim.config.tabletop import TableTopConfig
>>> spec = sample_interaction(TableTopConfig(), seed=0, index=4)
>>> spec.object.name, spec.aperture
('cylinder', 'half_open')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop.names import (
    APERTURE_NAMES,
    FLAG_IK_FAILED,
    FLAG_LEFT_TABLE,
    FLAG_UNSTABLE,
    OBJECT_NAMES,
)
from latentim.errors import SimulationError

from .camera import DepthCamera
from .hand import (
    REFLEX_POSE,
    TCP_X,
    Aperture,
    finger_joint_names,
    finger_targets,
    object_inside_hand,
)
from .objects import OBJECT_BODY, ObjectParams, object_from_unit
from .path import SemicirclePath
from .robot import Carrier, make_carrier
from .rotation import READINGS, wrap_angle, yaw_of
from .scene import build_spec, compile_scene, hand_pose_at

CONTROL_PERIOD = 0.01  # s between updates of the carrier's targets (100 Hz)

# MuJoCo prints each warning to stdout and appends it to MUJOCO_LOG.TXT in the working
# directory. Its instabilities are already detected (``_bad_state_counters``) and flagged, so the
# messages are kept here instead, for the caller to report in one line.
_MAX_KEPT_WARNINGS = 1000
_mujoco_warnings: list[str] = []


def _keep_mujoco_warning(message: str) -> None:
    if len(_mujoco_warnings) < _MAX_KEPT_WARNINGS:
        _mujoco_warnings.append(" ".join(str(message).split()))


def drain_mujoco_warnings() -> list[str]:
    """The MuJoCo warnings of this process since the last call (and forget them)."""
    out = list(_mujoco_warnings)
    _mujoco_warnings.clear()
    return out


mujoco.set_mju_user_warning(_keep_mujoco_warning)


@dataclass(frozen=True)
class InteractionSpec:
    """Everything that defines one interaction."""

    index: int
    object: ObjectParams
    aperture: str
    r_path: float
    phi_path: float

    @property
    def action(self) -> np.ndarray:
        """[5] float32 (r_path, phi_path, one-hot aperture), Section 7.1.2."""
        a = np.zeros(5, dtype=np.float32)
        a[0], a[1] = self.r_path, self.phi_path
        a[2:] = Aperture.named(self.aperture).one_hot
        return a


@dataclass
class InteractionResult:
    """What the data set stores of one interaction; never NaN or inf."""

    spec: InteractionSpec
    depth: np.ndarray  # [H, W] float32 metres, before the action
    effect: np.ndarray  # [5] float32 (dx, dy, dz, sin dphi, cos dphi)
    flags: int
    first_pose: np.ndarray  # [7] object (pos, quat) before
    last_pose: np.ndarray  # [7] object (pos, quat) after
    frames: list[np.ndarray] = field(default_factory=list)  # qpos snapshots if asked for
    depth_after: np.ndarray | None = None  # [H, W] after the action, if asked for


def combination(cfg: TableTopConfig, index: int) -> tuple[str, str]:
    """(object, aperture) of interaction ``index``: index mod the number of combinations,
    so every block of ``n_combinations`` consecutive indices holds each once."""
    k = index % cfg.n_combinations
    return cfg.objects[k // len(cfg.apertures)], cfg.apertures[k % len(cfg.apertures)]


def sample_interaction(cfg: TableTopConfig, seed: int, index: int) -> InteractionSpec:
    """The parameters of interaction ``index``, uniform in their ranges (Section 7.2).

    The random stream is keyed by ``SeedSequence([seed, index])``; five numbers are
    always drawn in the same order, whatever the object, so streams never shift.
    """
    if index < 0:
        raise ValueError(f"interaction index must be >= 0, got {index}")
    obj_name, aperture = combination(cfg, index)
    u = np.random.default_rng(np.random.SeedSequence([seed, index])).random(5)
    r = cfg.path.r_path
    yaw = float(2 * np.pi * u[2])
    return InteractionSpec(
        index=index,
        object=object_from_unit(
            obj_name, (float(u[3]), float(u[4])), yaw, cfg.resolved_object_model()
        ),
        aperture=aperture,
        r_path=float(r.low + u[0] * (r.high - r.low)),
        phi_path=float(2 * np.pi * u[1]),
    )


def validate_spec(cfg: TableTopConfig, spec: InteractionSpec) -> None:
    """Refuse parameters outside the world's ranges with a message naming the value."""
    r = cfg.path.r_path
    if not np.isfinite(spec.r_path) or not r.low <= spec.r_path <= r.high:
        raise ValueError(
            f"r_path = {spec.r_path!r} m is outside [{r.low}, {r.high}] m (Section 7.1.2)"
        )
    if not np.isfinite(spec.phi_path):
        raise ValueError(f"phi_path = {spec.phi_path!r} must be a finite angle in radians")
    obj = spec.object
    for name in ("radius", "height", "yaw"):
        value = getattr(obj, name)
        if not np.isfinite(value):
            unit = "rad" if name == "yaw" else "m"
            raise ValueError(f"object {name} = {value!r} must be a finite number [{unit}]")
    if not (obj.radius > 0 and obj.height > 0):
        raise ValueError(f"object size {obj.radius!r} x {obj.height!r} m must be positive")
    if spec.object.name not in cfg.objects:
        raise ValueError(f"unknown object {spec.object.name!r}; choose from {cfg.objects}")
    if spec.aperture not in cfg.apertures:
        raise ValueError(f"unknown aperture {spec.aperture!r}; choose from {cfg.apertures}")


def override_spec(
    cfg: TableTopConfig,
    spec: InteractionSpec,
    *,
    object_name: str | None = None,
    yaw: float | None = None,
    aperture: str | None = None,
    r_path: float | None = None,
    phi_path: float | None = None,
) -> InteractionSpec:
    """``spec`` with the given parameters replaced, checked by :func:`validate_spec`.

    Any object and aperture of the world may be named, also ones ``cfg`` does not
    sample; another object takes the middle of its size range and keeps the yaw.
    ValueError naming the value if one is outside the world's ranges.

    >>> cfg = TableTopConfig()
    >>> spec = override_spec(cfg, sample_interaction(cfg, seed=0, index=0),
    ...                      object_name="sphere", r_path=0.3)
    >>> spec.object.name, spec.r_path
    ('sphere', 0.3)
    """
    obj = spec.object
    if object_name is not None and object_name != obj.name:
        obj = object_from_unit(object_name, (0.5, 0.5), obj.yaw, cfg.resolved_object_model())
    if yaw is not None:
        obj = replace(obj, yaw=yaw)
    spec = replace(
        spec,
        object=obj,
        aperture=spec.aperture if aperture is None else aperture,
        r_path=spec.r_path if r_path is None else r_path,
        phi_path=spec.phi_path if phi_path is None else phi_path,
    )
    world = cfg.model_copy(
        update={"objects": list(OBJECT_NAMES), "apertures": list(APERTURE_NAMES)}
    )
    validate_spec(world, spec)
    return spec


def effect_of(
    first_pose: np.ndarray,
    last_pose: np.ndarray,
    reading: str = "twist_z",
    obj: str = "",
) -> np.ndarray:
    """Section 7.1.3: E = (dx, dy, dz, sin dphi_z, cos dphi_z) from two (pos, quat) poses;
    dphi_z is read by ``reading`` (rotation.READINGS; ``obj`` names the object, which
    zero_for_sphere needs).

    >>> q0 = np.array([0, 0, 0.1, 1, 0, 0, 0.0])
    >>> q1 = np.array([0.1, 0, 0.1, np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    >>> [round(float(v), 3) for v in effect_of(q0, q1)]
    [0.1, 0.0, 0.0, 1.0, 0.0]
    """
    d = last_pose[:3] - first_pose[:3]
    dphi = READINGS[reading](first_pose[3:], last_pose[3:], obj)
    return np.array([d[0], d[1], d[2], np.sin(dphi), np.cos(dphi)], dtype=np.float32)


def _object_pose(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    body = model.body(OBJECT_BODY).id
    return np.concatenate([data.xpos[body], data.xquat[body]]).copy()


_BAD_STATE = tuple(
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
    )
)
# the three are neighbours in mjtWarning: one slice of the counters, read every tick
_BAD_SLICE = slice(min(_BAD_STATE), max(_BAD_STATE) + 1)
assert tuple(range(_BAD_SLICE.start, _BAD_SLICE.stop)) == tuple(sorted(_BAD_STATE))


def _bad_state_counters(data: mujoco.MjData) -> np.ndarray:
    """A live view of the bad-state warning counters. MuJoCo resets the state (to the
    initial one) and counts a warning when positions, velocities or accelerations blow
    up: after that the object's pose means nothing. Reading the view costs a microsecond,
    fetching each warning's struct ten (the control loop reads it every tick)."""
    return data.warning.number[_BAD_SLICE]


def _finite(data: mujoco.MjData) -> bool:
    return bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())


class TableTopSimulator:
    """Runs interactions of one world configuration. Reusable and deterministic.

    >>> from latentim.config.tabletop import TableTopConfig
    >>> sim = TableTopSimulator(TableTopConfig(carrier="floating"))
    >>> res = sim.run(sample_interaction(sim.cfg, seed=0, index=0))
    >>> res.depth.shape, res.effect.shape
    ((128, 128), (5,))
    """

    def __init__(self, cfg: TableTopConfig, carrier: Carrier | None = None) -> None:
        self.cfg = cfg
        self.carrier = carrier if carrier is not None else make_carrier(cfg.carrier)
        c = cfg.camera
        self.camera = DepthCamera(c.height, c.fov_deg, c.image_size, c.max_depth)

    def build(self, spec: InteractionSpec) -> tuple[mujoco.MjModel, mujoco.MjData, SemicirclePath]:
        """The compiled scene of one interaction, the hand at the path's start."""
        path = SemicirclePath(spec.r_path, spec.phi_path, self.cfg.path.clearance)
        model, data = compile_scene(build_spec(self.cfg, spec.object, path, self.carrier))
        return model, data, path

    def run(
        self, spec: InteractionSpec, record_every: float | None = None, depth_after: bool = False
    ) -> InteractionResult:
        """Execute one interaction; ``record_every`` [s] keeps qpos snapshots for rendering,
        ``depth_after`` also takes the depth image at the end."""
        validate_spec(self.cfg, spec)
        timestep = self.cfg.timestep
        for _attempt in range(2):
            result = self._attempt(spec, timestep, record_every, depth_after)
            if not result.flags & FLAG_UNSTABLE:
                return result
            timestep /= 2  # one retry with a smaller step, then the interaction is flagged
        return result

    def _attempt(
        self, spec: InteractionSpec, timestep: float, record_every: float | None, want_after: bool
    ) -> InteractionResult:
        cfg = self.cfg
        model, data, path = self.build(spec)
        model.opt.timestep = timestep
        fingers = np.array([model.actuator(n).id for n in finger_joint_names()])
        aperture = Aperture.named(spec.aperture)
        k_way = cfg.path.ik_waypoints
        waypoints = np.array(
            [np.concatenate(hand_pose_at(path, s)) for s in np.linspace(0, 1, k_way)]
        )
        planned = self.carrier.plan(model, data, waypoints)
        # fingers start in the aperture's pose (the thesis: the robot sets the gripper first)
        for j, name in enumerate(finger_joint_names()):
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = finger_targets(aperture.pose)[j]
        data.ctrl[fingers] = finger_targets(aperture.pose)
        mujoco.mj_forward(model, data)

        steps_per_control = max(1, round(CONTROL_PERIOD / timestep))
        dt = steps_per_control * timestep
        frames: list[np.ndarray] = []
        record_period = None if record_every is None else max(1, round(record_every / dt))
        tick = 0
        bad_state = _bad_state_counters(data)

        def advance() -> bool:
            nonlocal tick
            mujoco.mj_step(model, data, steps_per_control)  # positional: cheaper to bind
            if record_period is not None and tick % record_period == 0:
                frames.append(data.qpos.copy())
            tick += 1
            return any(bad_state.tolist())  # a list of 3 ints: ten times faster than .any()

        hand_pose0 = waypoints[0]
        unstable = False
        for _ in range(round(cfg.path.settle_time / dt)):
            if planned:
                self.carrier.command(model, data, 0.0, hand_pose0)
            unstable |= advance()
        depth = self.camera.render(model, data)
        first = _object_pose(model, data)
        if record_period is not None:
            frames.clear()  # the recording starts at the picture the camera takes
            frames.append(data.qpos.copy())
        flags = 0
        if not planned:
            flags |= FLAG_IK_FAILED
        else:
            unstable |= self._follow(model, data, path, aperture, fingers, dt, spec.object, advance)
        last = _object_pose(model, data)
        if record_period is not None:
            frames.append(data.qpos.copy())
        if unstable or not (np.all(np.isfinite(last)) and np.all(np.isfinite(first))):
            flags |= FLAG_UNSTABLE
            effect = np.zeros(5, dtype=np.float32)
            effect[4] = 1.0  # no rotation: sin 0, cos 0
            last = first.copy()
        else:
            effect = (
                effect_of(first, last, cfg.rotation_reading, spec.object.name)
                if planned
                else np.array([0, 0, 0, 0, 1], dtype=np.float32)
            )
            hs = cfg.table_half_size
            if abs(last[0]) > hs or abs(last[1]) > hs or last[2] < -0.01:
                flags |= FLAG_LEFT_TABLE
        if not np.all(np.isfinite(depth)):
            raise SimulationError(f"interaction {spec.index}: the depth image holds NaN or inf")
        after = self.camera.render(model, data) if want_after else None
        return InteractionResult(spec, depth, effect, flags, first, last, frames, after)

    def _follow(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        path: SemicirclePath,
        aperture: Aperture,
        fingers: np.ndarray,
        dt: float,
        obj: ObjectParams,
        advance: Callable[[], bool],
    ) -> bool:
        """Move along the path at constant speed; the grasp reflex pauses it. True if the
        simulation became unstable."""
        cfg = self.cfg.path
        n_path = max(1, round(cfg.duration / dt))
        s_grid = np.arange(n_path + 1) / n_path
        rot = path.rotation
        positions = path.point(s_grid) - rot @ np.array([TCP_X, 0.0, 0.0])
        poses = np.concatenate([positions, np.broadcast_to(path.quat, (n_path + 1, 4))], axis=1)
        pause_ticks = round(cfg.reflex_pause / dt)
        hand = model.body("hand").id
        obj_body = model.body(OBJECT_BODY).id
        # live views of the poses the reflex reads, taken once instead of every tick
        hand_pos, hand_rot = data.xpos[hand], data.xmat[hand].reshape(3, 3)
        obj_pos = data.xpos[obj_body]
        reflex_armed = aperture.reflex
        unstable = False
        command = self.carrier.command
        s_list = s_grid.tolist()
        i = 0
        while i <= n_path:
            command(model, data, s_list[i], poses[i])
            if reflex_armed and object_inside_hand(
                hand_pos, hand_rot, obj_pos, obj_pos[2] + obj.height / 2
            ):
                reflex_armed = False
                data.ctrl[fingers] = finger_targets(REFLEX_POSE)
                for _ in range(pause_ticks):
                    unstable |= advance()
            unstable |= advance()
            if unstable:
                return True
            i += 1
        # the hand holds its last pose while a pushed or dropped object comes to rest
        # (docs/preregistration.md §3); 0 s reads the final pose at the path's end (7.2)
        for _ in range(round(cfg.settle_after / dt)):
            self.carrier.command(model, data, 1.0, poses[n_path])
            if advance():
                return True
        return unstable or not _finite(data)


__all__ = [
    "InteractionResult",
    "InteractionSpec",
    "TableTopSimulator",
    "combination",
    "effect_of",
    "sample_interaction",
    "validate_spec",
    "wrap_angle",
    "yaw_of",
]
