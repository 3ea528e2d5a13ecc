"""The user's ``--plugin`` modules on a Dask cluster, loaded with Dask's own plug-ins.

The scheduler unpickles every task graph, and a job's arguments may hold a plug-in's
objects (a strategy, a region former), so the scheduler needs the modules as much as the
workers do; without them it fails with "Error during deserialization of the task graph".
:class:`SchedulerModules` imports them on the scheduler when it is registered, and
:class:`WorkerModules` on every worker, also on one that joins later (Dask runs a
registered worker plug-in's ``setup`` on each new worker). A module that cannot be
imported is a ConfigError of one line naming the machine (by its address) and the module.

Imported only where ``distributed`` is installed (:func:`latentim.parallel.connect`).
"""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import SchedulerPlugin, WorkerPlugin

from latentim.plugins import load_plugins

NAME = "latentim-plugins"  # registering again replaces: one plug-in per cluster


class WorkerModules(WorkerPlugin):
    """Imports ``modules`` on each worker as it starts to serve this client's jobs."""

    name = NAME

    def __init__(self, modules: tuple[str, ...]) -> None:
        self.modules = tuple(modules)

    def setup(self, worker: Any) -> None:
        load_plugins(self.modules, source=f"Dask worker {worker.address}: plug-in")


class SchedulerModules(SchedulerPlugin):
    """Imports ``modules`` on the scheduler, so that it can read the task graphs."""

    name = NAME

    def __init__(self, modules: tuple[str, ...]) -> None:
        self.modules = tuple(modules)

    async def start(self, scheduler: Any) -> None:
        load_plugins(self.modules, source=f"the Dask scheduler at {scheduler.address}: plug-in")
