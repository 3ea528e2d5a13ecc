"""Section 7.1.3: the readings of dphi_z, the effect's "change of the orientation around
the z axis", from the object's first and last (w, x, y, z) quaternions.

The text does not say how the angle is read from a pose; docs/preregistration.md §1 lists
the readings it allows and why each. All agree for a body that stays upright; they differ
for one that tips or rolls. Every reading returns an angle in [-pi, pi):

>>> turn = np.array([np.cos(np.pi / 12), 0, 0, np.sin(np.pi / 12)])  # 30 deg about z
>>> up = np.array([1.0, 0, 0, 0])
>>> [round(float(np.rad2deg(f(up, turn, "cup"))), 6) for f in READINGS.values()]
[30.0, 30.0, 30.0, 30.0]
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# (q_first, q_last, object name) -> dphi_z [rad] in [-pi, pi)
Reading = Callable[[np.ndarray, np.ndarray, str], float]


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi).

    >>> wrap_angle(np.pi) == -np.pi
    True
    """
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def yaw_of(quat: np.ndarray) -> float:
    """Rotation about the world z axis of a (w, x, y, z) quaternion (ZYX Euler yaw): the
    heading of the body's x axis."""
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _gamma_xyz(quat: np.ndarray) -> float:
    """Third angle g of intrinsic X-Y-Z Euler angles, R = Rx(a) Ry(b) Rz(g):
    R[0, 1] = -cos(b) sin(g), R[0, 0] = cos(b) cos(g)."""
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z - x * y), 1 - 2 * (y * y + z * z)))


def relative_rotation(q_first: np.ndarray, q_last: np.ndarray) -> np.ndarray:
    """q_last * conj(q_first): the rotation R_last R_first^T, in the world frame."""
    w1, x1, y1, z1 = q_last
    w0, x0, y0, z0 = q_first[0], -q_first[1], -q_first[2], -q_first[3]
    return np.array(
        [
            w1 * w0 - x1 * x0 - y1 * y0 - z1 * z0,
            w1 * x0 + x1 * w0 + y1 * z0 - z1 * y0,
            w1 * y0 - x1 * z0 + y1 * w0 + z1 * x0,
            w1 * z0 + x1 * y0 - y1 * x0 + z1 * w0,
        ]
    )


def euler_zyx_yaw(q_first: np.ndarray, q_last: np.ndarray, obj: str = "") -> float:
    """Section 7.1.3, today's reading: the difference of the two poses' ZYX-Euler yaws.
    Ill-conditioned when the body's x axis nears the vertical (gimbal lock)."""
    return wrap_angle(yaw_of(q_last) - yaw_of(q_first))


def twist_z(q_first: np.ndarray, q_last: np.ndarray, obj: str = "") -> float:
    """Section 7.1.3 read as the twist about the world z axis of the relative rotation
    q_last * conj(q_first) (swing-twist decomposition): 0 for a pure tip or roll about a
    horizontal axis, well defined for every pose."""
    r = relative_rotation(q_first, q_last)
    # the twist quaternion is (w, 0, 0, z) normalised; its angle is 2 atan2(z, w)
    return wrap_angle(2 * float(np.arctan2(r[3], r[0])))


def euler_xyz_gamma(q_first: np.ndarray, q_last: np.ndarray, obj: str = "") -> float:
    """Section 7.1.3 read as a CoppeliaSim script may have: the difference of the third
    intrinsic X-Y-Z Euler angles (our guess at what the thesis's code read)."""
    return wrap_angle(_gamma_xyz(q_last) - _gamma_xyz(q_first))


def zero_for_sphere(q_first: np.ndarray, q_last: np.ndarray, obj: str = "") -> float:
    """Section 7.1.3 as :func:`twist_z`, with 0 for the sphere, whose orientation no sensor
    of the setup can see.

    >>> turn = np.array([np.cos(np.pi / 12), 0, 0, np.sin(np.pi / 12)])
    >>> zero_for_sphere(np.array([1.0, 0, 0, 0]), turn, "sphere")
    0.0
    """
    return 0.0 if obj == "sphere" else twist_z(q_first, q_last, obj)


# Section 7.1.3's readings, by the names of tabletop.rotation_reading
READINGS: dict[str, Reading] = {
    "euler_zyx_yaw": euler_zyx_yaw,
    "twist_z": twist_z,
    "euler_xyz_gamma": euler_xyz_gamma,
    "zero_for_sphere": zero_for_sphere,
}

__all__ = [
    "READINGS",
    "Reading",
    "euler_xyz_gamma",
    "euler_zyx_yaw",
    "relative_rotation",
    "twist_z",
    "wrap_angle",
    "yaw_of",
    "zero_for_sphere",
]
