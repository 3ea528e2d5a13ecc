"""Section 7.2: collect the interaction data set in parallel, chunk by chunk, resumable.

Every interaction's parameters derive from ``(seed, index)`` alone, so a chunk gives the
same bytes whichever worker runs it and whenever; a restarted collection skips the
chunks whose ``done`` flag is set and redoes only those in flight when it stopped.

>>> import tempfile
>>> from latentim.config import load_config
>>> from latentim.data.store import InteractionStore
>>> config = load_config("demo")
>>> config.tabletop.collection.n_per_combination = 1  # 9 interactions, one per combination
>>> store = collect(config, Path(tempfile.mkdtemp()) / "tiny.zarr", n_jobs=1, progress=False)
>>> len(InteractionStore.open(store).interactions())
9
"""

from __future__ import annotations

import json
import shutil
import time
import warnings
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from latentim.atomic import remove_stale_staging
from latentim.config import LatentIMConfig, comparable_config
from latentim.config.tabletop import TableTopConfig
from latentim.data.integrity import CONTENT_HASH_KEY, damaged_chunks, record_hashes
from latentim.data.interactions import Interactions
from latentim.data.store import Chunk, InteractionStore
from latentim.envs.world import WorldFactory, default_world
from latentim.errors import DataError
from latentim.outputs import check_output_path, writer_lock
from latentim.parallel import check_backend, open_pool
from latentim.versions import PROVENANCE_KEY, check_same_mujoco


@dataclass(frozen=True)
class ChunkJob:
    """Interactions ``start .. stop - 1`` of a data set made with ``cfg`` and ``seed`` in
    the world ``world(cfg)`` makes."""

    cfg: TableTopConfig
    seed: int
    start: int
    stop: int
    world: WorldFactory = default_world


def run_chunk(job: ChunkJob) -> Chunk:
    """Make one chunk (runs in a worker process; a top-level function for pickling)."""
    world = job.world(job.cfg)
    results = [world.interact(job.seed, i) for i in range(job.start, job.stop)]
    world_warnings = tuple(world.drain_warnings())
    rows = Interactions(
        depth=np.stack([r.depth for r in results]),
        object_type=np.array([r.object_type for r in results], dtype=np.int8),
        object_params=np.stack([r.object_params for r in results]),
        action=np.stack([r.action for r in results]),
        effect=np.stack([r.effect for r in results]),
        flags=np.array([r.flags for r in results], dtype=np.uint8),
        index=np.arange(job.start, job.stop, dtype=np.int64),
    )
    return Chunk(start=job.start, rows=rows, warnings=world_warnings)


def report_mujoco_warnings(messages: list[str], what: str) -> None:
    """One line for all of MuJoCo's warnings (instead of one print each and a log file)."""
    if messages:
        warnings.warn(
            f"MuJoCo warned {len(messages)} time(s) {what} (first: {messages[0]}); "
            "an interaction whose simulation became unstable is flagged (flag 4)",
            RuntimeWarning,
            stacklevel=2,
        )


def _stored_world(config: LatentIMConfig) -> dict[str, Any]:
    """What decides the data: the seed and the table-top section (not the later stages)."""
    return {"seed": config.seed, "tabletop": config.tabletop.model_dump(mode="json")}


def open_or_create(
    config: LatentIMConfig,
    out: Path,
    *,
    allow_version_mismatch: bool = False,
    world: WorldFactory = default_world,
) -> InteractionStore:
    """The store at ``out``: new, or an earlier run of the same config to resume.

    A store begun under another MuJoCo version is refused unless ``allow_version_mismatch``:
    its finished chunks would not match the ones this install writes.
    """
    tt = config.tabletop
    if out.exists() and _interrupted_creation(out):
        shutil.rmtree(out)  # nothing but zarr metadata: made by an older, non-atomic create
    if out.exists():
        store = InteractionStore.open(out, mode="r+")
        store.remove_partial_writes()
        stored = store.attrs["config"]
        wanted = comparable_config(_stored_world(config))
        stored_world = comparable_config(
            {"seed": stored.get("seed"), "tabletop": stored.get("tabletop")}
        )
        if stored_world != wanted:  # n_jobs may differ: the chunks are the same
            theirs = stored_world.get("tabletop") or {}
            diff = sorted(
                k
                for k in set(wanted["tabletop"]) | set(theirs)
                if theirs.get(k) != wanted["tabletop"].get(k)
            )
            what = (
                "seed"
                if stored.get("seed") != config.seed
                else f"tabletop.{', tabletop.'.join(diff)}"
            )
            raise DataError(
                f"{out} was collected with a different config ({what} differ); "
                "resume it with the same config, or choose another --out"
            )
        check_same_mujoco(
            store.attrs.get(PROVENANCE_KEY), f"store {out}", allow=allow_version_mismatch
        )
        damaged = damaged_chunks(store)
        if damaged:  # every chunk derives from (seed, index): collect them again
            first = next(iter(damaged.values()))
            warnings.warn(
                f"{out}: {len(damaged)} finished chunk(s) are damaged ({first}); "
                "collecting them again",
                RuntimeWarning,
                stacklevel=2,
            )
            store.mark_not_done(sorted(damaged))
        return store
    out.parent.mkdir(parents=True, exist_ok=True)
    return InteractionStore.create(
        out,
        n=tt.n_interactions,
        chunk_size=tt.collection.chunk_size,
        image_size=world(tt).image_size,
        seed=config.seed,
        config=config.model_dump(mode="json"),
    )


def _interrupted_creation(out: Path) -> bool:
    """A store whose creation was cut short before ``create`` was atomic: every file in it
    is zarr metadata (nothing collected), and the root lacks the store's attributes."""
    files = [p for p in out.rglob("*") if p.is_file()]
    if not files or any(p.name != "zarr.json" for p in files):
        return False
    try:
        root = json.loads((out / "zarr.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return (out / "depth" / "zarr.json").is_file()
    attrs = root.get("attributes", {}) if isinstance(root, dict) else {}
    needed = {"schema", "n", "chunk_size", "image_size", "seed", "config"}
    return isinstance(attrs, dict) and not needed <= set(attrs)


def pending_jobs(
    store: InteractionStore, config: LatentIMConfig, world: WorldFactory = default_world
) -> list[ChunkJob]:
    done = store.done()
    return [
        ChunkJob(config.tabletop, config.seed, *store.chunk_bounds(int(c)), world=world)
        for c in np.flatnonzero(~done)
    ]


def collect_iter(
    config: LatentIMConfig,
    out: Path,
    n_jobs: int,
    backend: str = "loky",
    scheduler: str | None = None,
    allow_version_mismatch: bool = False,
    world: WorldFactory = default_world,
) -> Iterator[tuple[int, int, int]]:
    """Collect, yielding (interactions done, total, interactions just written) per chunk.

    Workers (local processes or a Dask cluster's) only simulate: each returns its chunk
    and this process writes it into the store, so no worker needs the store's path. A
    Dask scheduler is connected (or refused) before the store is created. The store is
    locked while it is written: a second collection into it is refused with one line
    naming the holder. ``world`` makes the rows (:mod:`latentim.envs.world`; the
    table-top by default).
    """
    out = check_output_path(Path(out))
    with open_pool(backend, n_jobs, scheduler) as pool, writer_lock(out, f"store {out}"):
        remove_stale_staging(out)
        store = open_or_create(
            config, out, allow_version_mismatch=allow_version_mismatch, world=world
        )
        jobs = pending_jobs(store, config, world)
        finished = store.n - sum(j.stop - j.start for j in jobs)
        yield finished, store.n, 0
        world_warnings: list[str] = []
        with closing(pool.imap(run_chunk, jobs, ordered=False)) as chunks:
            for chunk in chunks:
                store.write_chunk(chunk)
                world_warnings.extend(chunk.warnings)
                finished += len(chunk.rows)
                yield finished, store.n, len(chunk.rows)
        report_mujoco_warnings(world_warnings, f"while collecting {out}")
        if store.complete and CONTENT_HASH_KEY not in store.attrs:
            record_hashes(store)


def collect(
    config: LatentIMConfig,
    out: Path,
    n_jobs: int,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool = True,
    allow_version_mismatch: bool = False,
    world: WorldFactory = default_world,
) -> Path:
    """Collect (or resume) the data set of ``config`` into the Zarr store ``out``.

    ``n_jobs <= 0`` uses every core; ``backend='dask'`` with ``scheduler`` runs the
    chunks on an existing Dask cluster. A progress bar shows rate and time left. ``world``
    (a :data:`~latentim.envs.world.WorldFactory`) makes the rows: the table-top by default.
    """
    check_backend(backend, scheduler)
    out = Path(out)
    steps = collect_iter(
        config,
        out,
        n_jobs,
        backend,
        scheduler,
        allow_version_mismatch=allow_version_mismatch,
        world=world,
    )
    if not progress:
        for _ in steps:
            pass
        return out
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeRemainingColumn,
    )

    from latentim.progress import progress_bar

    columns = (
        TextColumn("collect"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"),
        TimeRemainingColumn(),
    )
    with progress_bar(*columns) as bar:
        finished, total, _ = next(steps)
        task = bar.add_task("collect", total=total, completed=finished, rate="")
        t0, start_count = time.monotonic(), finished
        for finished, _total, _new in steps:
            elapsed = max(time.monotonic() - t0, 1e-9)
            rate = (finished - start_count) / elapsed
            bar.update(task, completed=finished, rate=f"{rate:.1f} interactions/s")
    return out
