"""What carries the hand along the path: the UR10 arm (IK) or a floating mocap weld.

Both share one interface, :class:`Carrier`; the hand, the path and the effect are the
same, only the carrier differs. A user can plug in another robot by implementing it.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from .hand import HAND_BODY, PALM_HALF, ROBOT_GROUP, add_hand
from .objects import ROBOT_CONTACT

MOCAP_BODY = "hand_target"

# UR10 Denavit-Hartenberg parameters (Universal Robots' public values) [m, rad]
UR10_D = (0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922)
UR10_A = (0.0, -0.612, -0.5723, 0.0, 0.0, 0.0)
UR10_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
UR10_LINK_RADIUS = (0.075, 0.06, 0.05, 0.045, 0.045, 0.04)
UR10_LINK_MASS = (7.1, 12.7, 4.3, 1.2, 1.2, 0.4)  # kg, close to the published link masses
UR10_KP = (4000.0, 4000.0, 2500.0, 600.0, 600.0, 300.0)
UR10_JOINTS = tuple(f"ur10_j{k + 1}" for k in range(6))
# Base off the table's -x edge. The hand hangs below the flange, so the wrist is above
# the palm: every palm position lies within 0.41 m of the table centre, and 0.68 m keeps
# all of them, for every approach direction, between ~0.25 m and ~1.1 m from the base.
UR10_BASE = (-0.68, 0.0, 0.0)
# hand frame in the flange frame: the tool axis (flange z) points down into the palm's
# top, so the wrist stays above the hand and clear of the table at the path's bottom
# the flange sits this far behind the palm's centre (a bracket), so the wrist does not
# push the back of a large object (the cup) that is inside the hand
WRIST_BEHIND_PALM = 0.05
_FLANGE_TO_HAND = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def _mat_quat(mat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(mat, dtype=np.float64).ravel())
    return q


class Carrier(Protocol):
    """Moves the hand body along the path; ``plan`` may fail (the interaction is flagged)."""

    name: str

    def build(self, spec: mujoco.MjSpec, pos: np.ndarray, quat: np.ndarray) -> None:
        """Add the carrier and the hand (at world pose ``pos``, ``quat``) to the scene."""
        ...

    def plan(self, model: mujoco.MjModel, data: mujoco.MjData, hand_poses: np.ndarray) -> bool:
        """Prepare to follow ``hand_poses`` [K, 7] (pos, quat) at s = linspace(0, 1, K);
        put the robot at the first one. False if the path cannot be followed."""
        ...

    def command(
        self, model: mujoco.MjModel, data: mujoco.MjData, s: float, path_pose: np.ndarray
    ) -> None:
        """Set the controls for path fraction ``s``; ``path_pose`` is the exact hand pose there."""
        ...


class FloatingCarrier:
    """The hand on a weld to a mocap body that follows the path exactly (fast)."""

    name = "floating"

    def build(self, spec: mujoco.MjSpec, pos: np.ndarray, quat: np.ndarray) -> None:
        target = spec.worldbody.add_body(
            name=MOCAP_BODY, pos=pos.tolist(), quat=quat.tolist(), mocap=True
        )
        target.add_site(name="hand_target_site", size=[0.005, 0, 0], group=ROBOT_GROUP)
        add_hand(spec, spec.worldbody, pos.tolist(), quat.tolist(), free=True)
        eq = spec.add_equality(
            type=mujoco.mjtEq.mjEQ_WELD,
            name1=MOCAP_BODY,
            name2=HAND_BODY,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
        )
        eq.solref = [0.01, 1.0]

    def plan(self, model: mujoco.MjModel, data: mujoco.MjData, hand_poses: np.ndarray) -> bool:
        return True

    def command(
        self, model: mujoco.MjModel, data: mujoco.MjData, s: float, path_pose: np.ndarray
    ) -> None:
        data.mocap_pos[0] = path_pose[:3]
        data.mocap_quat[0] = path_pose[3:]


class UR10Carrier:
    """A UR10 from its DH parameters, capsule links, position servos, gravity compensation.

    ``plan`` solves damped-least-squares IK (on MuJoCo Jacobians) at a coarse grid of
    waypoints, warm-started from the previous one, from several starting guesses for
    the first; ``command`` interpolates the joint targets in joint space.
    """

    name = "arm"

    def __init__(self, damping: float = 0.05, max_iters: int = 60, tol: float = 1e-3) -> None:
        self.damping = damping
        self.max_iters = max_iters
        self.tol = tol
        self._q_plan: np.ndarray | None = None
        self._qadr: np.ndarray | None = None
        self._dadr: np.ndarray | None = None
        self._hand = -1
        self._frames: list[int] = []
        self._blend = (np.zeros(len(UR10_JOINTS)), np.zeros(len(UR10_JOINTS)))

    def build(self, spec: mujoco.MjSpec, pos: np.ndarray, quat: np.ndarray) -> None:
        pedestal = spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.09, 0.375, 0],
            pos=[UR10_BASE[0], UR10_BASE[1], -0.375],
        )
        pedestal.group = ROBOT_GROUP
        pedestal.contype, pedestal.conaffinity = 0, 0
        parent = spec.worldbody.add_body(name="ur10_base", pos=list(UR10_BASE))
        for k in range(6):
            body = parent.add_body(name=f"ur10_link{k + 1}", gravcomp=1.0)
            body.add_joint(
                name=UR10_JOINTS[k],
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 0, 1],
                range=[-2 * np.pi, 2 * np.pi],
                damping=2.0,
                armature=0.1,
            )
            end = [UR10_A[k], 0.0, UR10_D[k]]
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[UR10_LINK_RADIUS[k], 0, 0])
            g.fromto = [0, 0, 0, *end] if np.linalg.norm(end) > 1e-6 else [0, 0, -0.02, 0, 0, 0.02]
            g.mass = UR10_LINK_MASS[k]
            g.contype, g.conaffinity = ROBOT_CONTACT
            g.group = ROBOT_GROUP
            g.rgba = [0.6, 0.65, 0.7, 1]
            act = spec.add_actuator(
                name=UR10_JOINTS[k], target=UR10_JOINTS[k], trntype=mujoco.mjtTrn.mjTRN_JOINT
            )
            act.set_to_position(kp=UR10_KP[k], kv=UR10_KP[k] / 20)
            child_quat = [np.cos(UR10_ALPHA[k] / 2), np.sin(UR10_ALPHA[k] / 2), 0.0, 0.0]
            # the next link's frame: Tz(d) Tx(a) Rx(alpha) in this link's (rotating) frame
            parent = body.add_body(name=f"ur10_frame{k + 1}", pos=end, quat=child_quat)
        add_hand(
            spec,
            parent,
            [WRIST_BEHIND_PALM, 0.0, PALM_HALF[2]],
            _mat_quat(_FLANGE_TO_HAND).tolist(),
            free=False,
        )
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    # -- IK ---------------------------------------------------------------------------------
    def _setup(self, model: mujoco.MjModel) -> None:
        ids = [model.joint(n).id for n in UR10_JOINTS]
        self._qadr = model.jnt_qposadr[ids]
        self._dadr = model.jnt_dofadr[ids]
        self._hand = model.body(HAND_BODY).id
        self._frames = [model.body(f"ur10_frame{k + 1}").id for k in range(1, 6)]

    def _solve(
        self, model: mujoco.MjModel, data: mujoco.MjData, target: np.ndarray, q0: np.ndarray
    ) -> np.ndarray | None:
        assert self._qadr is not None and self._dadr is not None
        hand = self._hand
        jacp = np.zeros((3, model.nv))
        jacr = np.zeros((3, model.nv))
        # Fortran order, as np.vstack of the fancy-indexed columns gave it: the layout
        # decides BLAS's summation order, so it keeps the plans' bytes
        jac = np.empty((6, len(self._dadr)), order="F")
        q = q0.copy()
        err = np.zeros(6)
        err_pos, err_rot = err[:3], err[3:]
        quat_err = np.zeros(3)
        cur = np.zeros(4)
        damped = self.damping**2 * np.eye(6)
        xpos, xmat = data.xpos[hand], data.xmat[hand]
        rot = xmat.reshape(3, 3)
        target_pos, target_quat = target[:3], target[3:]
        for _ in range(self.max_iters):
            data.qpos[self._qadr] = q
            mujoco.mj_kinematics(model, data)
            np.subtract(target_pos, xpos, out=err_pos)
            mujoco.mju_mat2Quat(cur, xmat)
            mujoco.mju_subQuat(quat_err, target_quat, cur)
            err[3:] = rot @ quat_err
            # np.linalg.norm's own arithmetic (sqrt of the dot), without its checks
            if (
                np.sqrt(err_pos.dot(err_pos)) < self.tol
                and np.sqrt(err_rot.dot(err_rot)) < 10 * self.tol
            ):
                return q
            mujoco.mj_comPos(model, data)  # the Jacobian's inputs; the error needs none
            mujoco.mj_jacBody(model, data, jacp, jacr, hand)
            np.take(jacp, self._dadr, axis=1, out=jac[:3])
            np.take(jacr, self._dadr, axis=1, out=jac[3:])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + damped, err)
            step = np.sqrt(dq.dot(dq))
            if step > 0.5:
                dq *= 0.5 / step
            q = q + dq
        return None

    def _clear_of_table(self, model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> bool:
        """No link's capsule dips to the table (the links' end points, minus their radius)."""
        assert self._qadr is not None
        data.qpos[self._qadr] = q
        mujoco.mj_kinematics(model, data)
        for k, body in enumerate(self._frames, start=1):
            if data.xpos[body, 2] - UR10_LINK_RADIUS[min(k + 1, 5)] < -0.005:
                return False
        return True

    def _guesses(self, target: np.ndarray) -> list[np.ndarray]:
        """Starting configurations: the base turned towards the target, elbow up or down,
        the wrist pointing down or up, in the order that usually works."""
        yaw = float(np.arctan2(target[1] - UR10_BASE[1], target[0] - UR10_BASE[0]))
        arms = ((np.pi, -1.2, 1.6), (0.0, -2.0, -1.6), (np.pi, -0.6, 0.9), (0.0, -2.4, -1.2))
        return [
            np.array([yaw + base, shoulder, elbow, -1.6, wrist2, 0.0])
            for base, shoulder, elbow in arms
            for wrist2 in (-np.pi / 2, np.pi / 2)
        ]

    def _track(
        self, model: mujoco.MjModel, data: mujoco.MjData, poses: np.ndarray, q_start: np.ndarray
    ) -> list[np.ndarray] | None:
        """Solve each pose warm-started from the previous solution."""
        plan = [q_start]
        for pose in poses:
            q = self._solve(model, data, pose, plan[-1])
            if q is None or not self._clear_of_table(model, data, q):
                return None
            plan.append(q)
        return plan[1:]

    def plan(self, model: mujoco.MjModel, data: mujoco.MjData, hand_poses: np.ndarray) -> bool:
        """Solve the lowest waypoint first (where the wrist is nearest the table), then
        track outwards to both ends; try the next starting guess if any solve fails."""
        self._setup(model)
        assert self._qadr is not None
        ik_data = mujoco.MjData(model)
        ik_data.qpos[:] = data.qpos
        mid = len(hand_poses) // 2
        for guess in self._guesses(hand_poses[mid]):
            q_mid = self._solve(model, ik_data, hand_poses[mid], guess)
            if q_mid is None or not self._clear_of_table(model, ik_data, q_mid):
                continue
            after = self._track(model, ik_data, hand_poses[mid + 1 :], q_mid)
            if after is None:
                continue
            before = self._track(model, ik_data, hand_poses[:mid][::-1], q_mid)
            if before is None:
                continue
            self._q_plan = np.array([*before[::-1], q_mid, *after])
            data.qpos[self._qadr] = self._q_plan[0]
            data.ctrl[: len(UR10_JOINTS)] = self._q_plan[0]
            mujoco.mj_forward(model, data)
            return True
        return False

    def command(
        self, model: mujoco.MjModel, data: mujoco.MjData, s: float, path_pose: np.ndarray
    ) -> None:
        assert self._q_plan is not None
        k = len(self._q_plan) - 1
        x = min(max(s, 0.0), 1.0) * k
        i = min(int(x), k - 1)
        frac = x - i
        # (1 - frac) q_i + frac q_i+1, into buffers: called every control tick
        a, b = self._blend
        np.multiply(self._q_plan[i], 1 - frac, out=a)
        np.multiply(self._q_plan[i + 1], frac, out=b)
        np.add(a, b, out=data.ctrl[: len(UR10_JOINTS)])


def make_carrier(name: str) -> Carrier:
    """``'arm'`` (the thesis's UR10) or ``'floating'``."""
    if name == "arm":
        return UR10Carrier()
    if name == "floating":
        return FloatingCarrier()
    raise ValueError(f"unknown carrier {name!r}; choose 'arm' or 'floating'")
