"""The table-top world of Chapter 7 in MuJoCo: a robot hand pushes or grasps one object.

Usable without the rest of latentim:

>>> from latentim.config.tabletop import TableTopConfig
>>> from latentim.envs.tabletop import TableTopSimulator, sample_interaction
>>> sim = TableTopSimulator(TableTopConfig(carrier="floating"))
>>> result = sim.run(sample_interaction(sim.cfg, seed=0, index=0))
>>> result.effect.shape
(5,)

Importing this package also registers the Gymnasium environment ``latentim/TableTop-v0``.
"""

from __future__ import annotations

from .gym_env import ENV_ID, TableTopEnv, register_envs
from .interaction import (
    InteractionResult,
    InteractionSpec,
    TableTopSimulator,
    combination,
    drain_mujoco_warnings,
    effect_of,
    override_spec,
    sample_interaction,
    validate_spec,
)
from .objects import ObjectParams
from .path import SemicirclePath
from .robot import Carrier, FloatingCarrier, UR10Carrier, make_carrier

register_envs()

__all__ = [
    "ENV_ID",
    "Carrier",
    "FloatingCarrier",
    "InteractionResult",
    "InteractionSpec",
    "ObjectParams",
    "SemicirclePath",
    "TableTopEnv",
    "TableTopSimulator",
    "UR10Carrier",
    "combination",
    "drain_mujoco_warnings",
    "effect_of",
    "make_carrier",
    "override_spec",
    "register_envs",
    "sample_interaction",
    "validate_spec",
]
