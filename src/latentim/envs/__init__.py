"""Worlds the agents act in: the Chapter 5 playground (here) and the table-top scene.

The table-top scene lives in :mod:`latentim.envs.tabletop` and is imported on its own,
so that the light 2D world does not pull in MuJoCo.
"""

from __future__ import annotations

from latentim.envs.playground2d import Playground2D, SensorimotorWorld

__all__ = ["Playground2D", "SensorimotorWorld"]
