"""The 2D playground of Section 5.3: ``SM = (h, v, f, x, y) -> S(t+1) = (x', y')``.

Stateless and vectorised over a batch of SM vectors. The sound frequency acts first
(f < 0.33 reverses the command, [0.33, 0.66) cancels it, >= 0.66 keeps it), then the
area the robot stands in (A1 slippery x3, A2 sticky /2, A3 a uniformly random move);
the new position is clipped to the walls.

>>> import numpy as np
>>> world = Playground2D()
>>> world.step(np.array([[0.5, 0.0, 0.9, 1.2, 4.0]]), np.random.default_rng(0))
array([[2.7, 4. ]])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from latentim.config.iac import AreaRect, PlaygroundConfig

FloatArray = NDArray[np.float64]

SM_NAMES = ("h", "v", "f", "x", "y")
S_NAMES = ("x", "y")
AREA_SLIPPERY, AREA_STICKY, AREA_RANDOM = 1, 2, 3


class SensorimotorWorld(Protocol):
    """What the IAC agent needs of a world: SM bounds, sampling and one vectorised step."""

    @property
    def sm_low(self) -> FloatArray: ...

    @property
    def sm_high(self) -> FloatArray: ...

    @property
    def position_dims(self) -> tuple[int, ...]:
        """Indices of the SM vector that hold the sensory state S(t)."""
        ...

    def sample_sm(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` SM vectors drawn uniformly from the SM space."""
        ...

    def step(self, sm: FloatArray, rng: np.random.Generator) -> FloatArray:
        """Outcomes ``S(t+1)`` (shape ``[n, len(position_dims)]``) of a batch ``[n, d]``."""
        ...


def _in_rect(x: FloatArray, y: FloatArray, r: AreaRect, size: float) -> NDArray[np.bool_]:
    # An upper edge on the wall also holds positions clipped onto that wall.
    x_hi = np.inf if r.x_max >= size else r.x_max
    y_hi = np.inf if r.y_max >= size else r.y_max
    return (x >= r.x_min) & (x < x_hi) & (y >= r.y_min) & (y < y_hi)


@dataclass(frozen=True)
class Playground2D:
    """The 8x8 world of Section 5.3 (layout and factors from :class:`PlaygroundConfig`)."""

    config: PlaygroundConfig = field(default_factory=PlaygroundConfig)

    @property
    def sm_low(self) -> FloatArray:
        return np.array([-1.0, -1.0, 0.0, 0.0, 0.0])

    @property
    def sm_high(self) -> FloatArray:
        s = self.config.size
        return np.array([1.0, 1.0, 1.0, s, s])

    @property
    def position_dims(self) -> tuple[int, ...]:
        return (3, 4)

    def area_of(self, x: FloatArray, y: FloatArray) -> NDArray[np.int8]:
        """Area id per position: 2 = sticky, 3 = random, 1 = slippery (the rest)."""
        c = self.config
        area = np.full(np.shape(x), AREA_SLIPPERY, dtype=np.int8)
        random = _in_rect(x, y, c.random_area, c.size)
        sticky = _in_rect(x, y, c.sticky_area, c.size)
        area[random] = AREA_RANDOM
        area[sticky] = AREA_STICKY  # sticky wins where a user makes the two overlap
        return area

    def sample_sm(self, n: int, rng: np.random.Generator) -> FloatArray:
        # h, v in the open interval (-1, 1): a draw of exactly -1 (prob. 2^-53) is nudged in.
        lo, hi = self.sm_low, self.sm_high
        sm = lo + (hi - lo) * rng.random((n, 5))
        sm[:, :2] = np.where(sm[:, :2] <= -1.0, np.nextafter(-1.0, 0.0), sm[:, :2])
        return sm

    def step(self, sm: FloatArray, rng: np.random.Generator) -> FloatArray:
        """Outcome positions of a batch of SM vectors ``[n, 5]`` -> ``[n, 2]``.

        ``rng`` is used only for the robots standing in A3 (one draw of two numbers per
        such robot, in batch order).
        """
        sm = np.asarray(sm, dtype=np.float64)
        if sm.ndim != 2 or sm.shape[1] != 5:
            raise ValueError(f"sm must have shape [n, 5] (h, v, f, x, y), got {sm.shape}")
        if not np.isfinite(sm).all():
            bad = np.flatnonzero(~np.isfinite(sm).all(axis=1))
            raise ValueError(f"sm has NaN/inf in rows {bad[:5].tolist()}: {sm[bad[0]].tolist()}")
        c = self.config
        command = sm[:, :2].copy()
        f, x, y = sm[:, 2], sm[:, 3], sm[:, 4]
        # Frequency rule first (5.3): reverse, cancel or keep.
        sign = np.where(f < c.reverse_below, -1.0, np.where(f < c.keep_from, 0.0, 1.0))
        command *= sign[:, None]
        # Then the area rule, decided by where the robot stands now.
        area = self.area_of(x, y)
        command[area == AREA_SLIPPERY] *= c.slippery_factor
        command[area == AREA_STICKY] /= c.sticky_divisor
        n_random = int(np.count_nonzero(area == AREA_RANDOM))
        if n_random:
            s = c.random_move_scale
            command[area == AREA_RANDOM] = rng.uniform(-s, s, size=(n_random, 2))
        return np.clip(sm[:, 3:5] + command, 0.0, c.size)
