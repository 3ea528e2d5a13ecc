"""Section 7.1.2: the semicircular path of the hand's grasp centre.

The path lies in the vertical plane through the table centre along the approach
direction ``u = (cos phi, sin phi, 0)``; its lowest point is ``clearance`` above the
table centre, its start and end are at the same height ``clearance + r``. The hand's
orientation follows the approach direction: its x axis is ``u``, its z axis up.

>>> p = SemicirclePath(r=0.3, phi=0.0, clearance=0.05)
>>> np.round(p.point(0.5), 6).tolist() == [0.0, 0.0, 0.05]
True
>>> np.round(p.point(0.0), 6).tolist()
[-0.3, 0.0, 0.35]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SemicirclePath:
    """The grasp centre's path as a function of the path fraction ``s`` in [0, 1]."""

    r: float
    phi: float
    clearance: float

    @property
    def direction(self) -> np.ndarray:
        return np.array([np.cos(self.phi), np.sin(self.phi), 0.0])

    def point(self, s: float | np.ndarray) -> np.ndarray:
        """[3] (or [len(s), 3]) world position of the grasp centre at fraction ``s``."""
        a = np.pi + np.pi * np.asarray(s, dtype=np.float64)
        centre = np.array([0.0, 0.0, self.clearance + self.r])
        horiz = np.multiply.outer(self.r * np.cos(a), self.direction)
        vert = np.multiply.outer(self.r * np.sin(a), np.array([0.0, 0.0, 1.0]))
        return centre + horiz + vert

    @property
    def rotation(self) -> np.ndarray:
        """3x3 world rotation of the hand frame (constant along the path)."""
        c, s = np.cos(self.phi), np.sin(self.phi)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def quat(self) -> np.ndarray:
        """(w, x, y, z) of :attr:`rotation`."""
        return np.array([np.cos(self.phi / 2), 0.0, 0.0, np.sin(self.phi / 2)])
