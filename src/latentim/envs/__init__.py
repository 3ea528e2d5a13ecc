"""Worlds the agents act in: the Chapter 5 playground (here) and the table-top scene.

The table-top scene lives in :mod:`latentim.envs.tabletop` and is imported on its own,
so that the light 2D world does not pull in MuJoCo. Importing this package registers
the Gymnasium ids ``latentim/Playground2D-v0`` and ``latentim/TableTop-v0``.
"""

from __future__ import annotations

from latentim.envs.playground2d import Playground2D, SensorimotorWorld
from latentim.envs.registration import PLAYGROUND_ID, TABLETOP_ID, register_envs

register_envs()

__all__ = ["PLAYGROUND_ID", "TABLETOP_ID", "Playground2D", "SensorimotorWorld", "register_envs"]
