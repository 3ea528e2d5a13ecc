"""A shard of a grid as a job (the edge): what travels to a worker, what comes back.

A :class:`ShardJob` holds the config, the runs and any user-registered strategies (a
plug-in's are registered on the worker anyway: it imports the plug-in modules first,
:mod:`latentim.parallel`); the inputs (:class:`ExplorationData`, only the label arrays
the grid needs) travel beside it, once per worker (:func:`latentim.parallel.open_pool`'s
``shared``). The worker reads no file and writes none: :func:`run_shard` returns the
shard's results, the training kernel that made them and where it ran, and the caller
writes them. So a grid runs the same in this process, on local cores and on a cluster
without a shared filesystem, and gives the same bytes.

:class:`GridProgress` counts runs done, running and left for the progress bar, from the
``report`` messages of the shards (per step, in this process or on Dask) or, where
those do not arrive (loky), from the shards handed out.
"""

from __future__ import annotations

import platform
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from latentim.config.exploration import ExplorationConfig
from latentim.exploration.data_model import ExplorationData, RunRecord, RunSpec
from latentim.exploration.selection import StrategyFactory, register_strategy
from latentim.parallel import Message, report, worker_name

STEP_REPORT_SECONDS = 0.2  # a running shard tells its progress at most this often

# A strategy that is no region chooser of the lockstep engine but a loop of its own (the
# teachers that form their regions online, latentim.online, which fills this on import:
# that layer sits above this one). ``runner(data, spec, config)`` runs one run and
# returns its record in the engine's format, over the regions of ``spec.labels_key``.
OnlineRunner = Callable[[ExplorationData, RunSpec, ExplorationConfig], RunRecord]
ONLINE_RUNNERS: dict[str, OnlineRunner] = {}
ONLINE_KERNEL = "torch (online loop)"  # runs.parquet's kernel of an online run


def register_online(name: str, runner: OnlineRunner) -> None:
    """Make ``name`` a strategy whose runs ``runner`` runs one by one (not in lockstep)."""
    ONLINE_RUNNERS[name] = runner


def online_names() -> tuple[str, ...]:
    """The strategies run by a loop of their own (:data:`ONLINE_RUNNERS`)."""
    return tuple(ONLINE_RUNNERS)


@dataclass(frozen=True)
class ShardJob:
    """Shard ``index`` of a grid: its runs, the config (as JSON) and the user strategies."""

    index: int
    config: dict[str, Any]
    specs: list[RunSpec]
    user_strategies: dict[str, StrategyFactory]
    # the loops of the shard's online strategies (pickled by reference: the worker imports
    # their module, which registers them there too)
    online: dict[str, OnlineRunner] = field(default_factory=dict)


@dataclass(frozen=True)
class ShardOutcome:
    """What a worker sends back: the results and which kernel, on which worker, made them."""

    index: int
    results: list[RunRecord]
    kernel: str  # kernel_label(): "native C (16 float lanes, <build>)" or "torch"
    why_torch: str  # why the native kernel was not used ("" when it was)
    worker: str
    host: str


def needed_inputs(data: ExplorationData, specs: Sequence[RunSpec]) -> ExplorationData:
    """``data`` with only the label arrays that ``specs`` use: what a worker needs."""
    keys = {s.labels_key for s in specs}
    return ExplorationData(
        data.x,
        data.y,
        data.effect_min,
        data.effect_max,
        {k: v for k, v in data.labels.items() if k in keys},
        {k: v for k, v in data.routed.items() if k in keys},
    )


def _why_torch(choice: str, hidden_units: int) -> str:
    from latentim.exploration.native import NativeKernelUnavailable, load_kernel

    if choice == "torch":
        return "exploration.engine_kernel = torch"
    try:
        load_kernel().require(hidden_units)
    except NativeKernelUnavailable as exc:
        return f"native kernel unavailable: {exc}"
    return ""


def run_shard(job: ShardJob, data: ExplorationData) -> ShardOutcome:
    """Run one shard where this is called (a top-level function, so that it pickles).

    The native kernel is built on this machine on first use (its cache), or the engine
    falls back to torch (``exploration.engine_kernel = auto``); the outcome says which.
    """
    import torch

    from latentim.config import load_config_dict
    from latentim.exploration.engine import LockstepEngine, kernel_label

    # A worker starts with the built-in strategies only: the user's, registered in the
    # client (even in a script's __main__), travel with the job (cloudpickle).
    for name, factory in job.user_strategies.items():
        register_strategy(name, factory)
    config = load_config_dict(job.config)
    where = worker_name()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.exploration.torch_threads)
    last = [time.monotonic()]

    def on_step(step: int) -> None:
        now = time.monotonic()
        if now - last[0] >= STEP_REPORT_SECONDS:
            last[0] = now
            report({"shard": job.index, "steps": step + 1, "worker": where})

    if job.online and all(s.strategy in job.online for s in job.specs):
        try:  # one run after the other (runner.shards_of keeps them apart from the others)
            report({"shard": job.index, "steps": 0, "worker": where})
            results = []
            for i, spec in enumerate(job.specs):
                results.append(job.online[spec.strategy](data, spec, config.exploration))
                done = (spec.n_boot + spec.steps) * (i + 1) // len(job.specs)  # the bar's share
                report({"shard": job.index, "steps": done, "worker": where})
        finally:
            torch.set_num_threads(threads)
        return ShardOutcome(job.index, results, ONLINE_KERNEL, "", where, platform.node())
    try:
        engine = LockstepEngine(data, job.specs, config.exploration)
        report({"shard": job.index, "steps": 0, "worker": where})
        results = engine.run(on_step=on_step)
    finally:
        torch.set_num_threads(threads)
    why = (
        ""
        if engine.kernel is not None
        else _why_torch(config.exploration.engine_kernel, config.exploration.hidden_units)
    )
    return ShardOutcome(
        index=job.index,
        results=results,
        kernel=kernel_label(engine.kernel),
        why_torch=why,
        worker=where,
        host=platform.node(),
    )


class GridProgress:
    """Runs done, running and left, and the steps behind the bar; thread-safe.

    ``on_message`` takes the shards' reports (on Dask they arrive on the client's event
    loop thread); ``handed_out`` is the estimate where no report arrives.
    """

    def __init__(
        self, bar: Any, task: Any, shard_sizes: Sequence[int], steps_per_shard: int
    ) -> None:
        self.bar, self.task = bar, task
        self.sizes = list(shard_sizes)
        self.steps_per_shard = steps_per_shard
        self.done: set[int] = set()
        self.running: dict[int, int] = {}  # shard -> steps it has done
        self._lock = threading.Lock()

    def finished_before(self, shards: Sequence[int]) -> None:
        with self._lock:
            self.done.update(shards)
        self.refresh()

    def on_message(self, message: Message) -> None:
        shard = int(message["shard"])
        with self._lock:
            if shard in self.done:  # a late report of a shard already back
                return
            self.running[shard] = int(message["steps"])
        self.refresh()

    def handed_out(self, shards: Sequence[int]) -> None:
        """Without reports: these shards are taken to be running, none of their steps done."""
        with self._lock:
            for shard in shards:
                if shard not in self.done:
                    self.running.setdefault(shard, 0)
        self.refresh()

    def finished(self, shard: int) -> None:
        with self._lock:
            self.done.add(shard)
            self.running.pop(shard, None)
        self.refresh()

    def counts(self) -> tuple[int, int, int]:
        """(runs done, runs running, runs left)."""
        with self._lock:
            done = sum(self.sizes[i] for i in self.done)
            running = sum(self.sizes[i] for i in self.running)
        return done, running, sum(self.sizes) - done - running

    def refresh(self) -> None:
        with self._lock:
            steps = len(self.done) * self.steps_per_shard + sum(self.running.values())
        done, running, left = self.counts()
        self.bar.update(
            self.task, completed=steps, runs=f"{done} done, {running} running, {left} left"
        )
