"""The MuJoCo table-top of Chapter 7 as a :class:`latentim.envs.world.World`."""

from __future__ import annotations

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop.interaction import (
    TableTopSimulator,
    drain_mujoco_warnings,
    sample_interaction,
)
from latentim.envs.world import WorldRow


class TableTopWorld:
    """Interaction ``index`` of ``seed``: its parameters drawn by ``sample_interaction``, then
    simulated. The simulator is built on the first interaction, in the worker that runs it."""

    def __init__(self, cfg: TableTopConfig) -> None:
        self.cfg = cfg
        self._sim: TableTopSimulator | None = None

    @property
    def image_size(self) -> int:
        return self.cfg.camera.image_size

    def interact(self, seed: int, index: int) -> WorldRow:
        if self._sim is None:
            self._sim = TableTopSimulator(self.cfg)
            drain_mujoco_warnings()  # building the scene's parts is not an interaction
        r = self._sim.run(sample_interaction(self.cfg, seed, index))
        return WorldRow(
            depth=r.depth,
            object_type=r.spec.object.type_index,
            object_params=r.spec.object.as_array(),
            action=r.spec.action,
            effect=r.effect,
            flags=r.flags,
        )

    def drain_warnings(self) -> list[str]:
        return drain_mujoco_warnings()


__all__ = ["TableTopWorld"]
