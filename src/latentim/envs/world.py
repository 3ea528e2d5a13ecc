"""What the collector asks of a world: the fourth extension point, beside the region former,
the selection strategy and the report section.

A LatentIM world makes the data set's rows: interaction ``index`` of the data set of
``seed`` (the object, the action, its effect, the depth image before it). It must depend on
``(seed, index)`` alone, so that a chunk gives the same bytes whichever worker makes it. The
MuJoCo table-top of Chapter 7 (:class:`latentim.envs.tabletop.world.TableTopWorld`) is one;
docs/world.md has a toy one in a single file. (The Chapter 5 playground,
:class:`~latentim.envs.playground2d.SensorimotorWorld`, is the other kind of world: the IAC
agent acts in it step by step.)

The collector calls ``world_factory(config.tabletop)`` in each worker process, so the
factory (a class or a top-level function) must pickle by reference.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from latentim.config.tabletop import TableTopConfig


@dataclass(frozen=True)
class WorldRow:
    """One interaction, as the data set stores it (``latentim.data.interactions``)."""

    depth: np.ndarray  # [image_size, image_size] float32 metres, before the action
    object_type: int  # index into the world's object names
    object_params: np.ndarray  # [3] float32: radius, height [m], yaw [rad]
    action: np.ndarray  # [5] float32: r_path, phi_path, one-hot aperture (3)
    effect: np.ndarray  # [5] float32: dx, dy, dz, sin dphi_z, cos dphi_z
    flags: int  # bit mask; 0: the interaction is usable


class World(Protocol):
    """A world the collector can fill a data set from."""

    @property
    def image_size(self) -> int:
        """The side of every depth image, in pixels."""
        ...

    def interact(self, seed: int, index: int) -> WorldRow:
        """Interaction ``index`` of the data set of ``seed``: a function of both alone."""
        ...

    def drain_warnings(self) -> list[str]:
        """The simulator's warnings since the last call (reported once per collection)."""
        ...


WorldFactory = Callable[[TableTopConfig], World]


def default_world(cfg: TableTopConfig) -> World:
    """The MuJoCo table-top of Chapter 7, imported only where a world is made (a worker)."""
    from latentim.envs.tabletop.world import TableTopWorld

    return TableTopWorld(cfg)
