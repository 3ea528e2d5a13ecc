"""The experiment runner (the edge): a grid of runs -> lockstep shards -> an experiment folder.

``run_grid`` expands a :class:`Grid` into runs, cuts them into shards of
``exploration.shard_runs`` runs, advances each shard's runs in lockstep (in this
process, ``n_jobs`` local processes, or the workers of a Dask cluster), writes each
finished shard here as it arrives, and merges the shards into ``runs.parquet``,
``steps.parquet`` and ``probes.parquet``. Rerunning the same command skips the finished
shards, so an interrupted experiment resumes where it stopped. Workers read and write no
file (exploration/shards.py): the records are the same bytes whichever backend ran them.
Runs whose label array has an empty region are not run: ``experiment.yaml`` lists their
cells under ``skipped_cells`` (method, strategy, epsilon, n_regions, runs, empty regions,
reason), for the report to show as such.

A grid's region formers and strategies are names in their registries: the built-in
ones, and those of the plug-ins loaded in this process (latentim.plugins), whose modules
the workers import too; ``experiment.yaml`` lists those modules under ``plugins``.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable, Generator, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml
from pydantic import ValidationError

from latentim.atomic import atomic_write
from latentim.config import LatentIMConfig, comparable_config
from latentim.config.base import ConfigError, format_validation_error
from latentim.config.exploration import GridSpec
from latentim.config.yaml_io import safe_load
from latentim.contract import (
    CUSTOM_GRID,
    EFFECT_SPACE_VARIANTS,
    EXPERIMENT_FILE,
    MANIFEST_FILE,
    ONLINE_TEACHERS,
    REGIONS_FILE,
    SHARDS_DIR,
    labels_key,
)
from latentim.errors import DataError
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.inputs import inputs_file, load_inputs
from latentim.exploration.record_writer import merge_shards, shard_done, write_shard
from latentim.exploration.selection import BUILTIN_STRATEGIES, STRATEGIES, strategy_names
from latentim.exploration.shards import (
    ONLINE_RUNNERS,
    GridProgress,
    ShardJob,
    ShardOutcome,
    needed_inputs,
    online_names,
    run_shard,
)
from latentim.exploration.streams import run_seed, stream
from latentim.names import name_problem
from latentim.outputs import file_sha256, reader_lock
from latentim.parallel import DaskPool, Pool, open_pool
from latentim.plugins import check_registered, loaded_plugins
from latentim.regions.formers import former_names
from latentim.versions import PROVENANCE_KEY, code_provenance, library_versions


@dataclass(frozen=True)
class Grid:
    """A grid of the config (:class:`GridSpec`: its lists and runs) with the name that
    labels its runs and files: every combination of methods x strategies x epsilons x
    region counts, ``runs`` each. ``None`` for epsilons / region_counts means the config's
    single value.

    >>> g = Grid.of(name="demo", methods=("latent", "effect"), runs=2)
    >>> len(g.expand(LatentIMConfig()))
    4
    """

    spec: GridSpec
    name: str = CUSTOM_GRID

    @classmethod
    def of(cls, name: str = CUSTOM_GRID, **axes: Any) -> Grid:
        """A grid from its axes (``methods=("latent",), runs=2``, ...), checked by the
        config's own rules for a grid: ConfigError (one line) for a bad value."""
        lists = {k: list(v) if isinstance(v, tuple) else v for k, v in axes.items()}
        try:
            spec = GridSpec.model_validate(lists)
        except ValidationError as err:
            inner = err.errors()[0].get("ctx", {}).get("error")
            if isinstance(inner, ConfigError):  # a rule of ours: its own line
                raise inner from None
            raise ConfigError(format_validation_error(err, f"grid {name!r}: ")) from None
        return cls(spec, name)

    @classmethod
    def named(cls, config: LatentIMConfig, name: str, runs: int | None = None) -> Grid:
        """One of ``config.exploration.grids`` (fig8_2, table8_1, table8_2, strategies)."""
        grids = config.exploration.grids
        if name not in grids:
            raise ConfigError(f"--grid {name!r} is unknown; the config defines {', '.join(grids)}")
        if runs is None:
            return cls(grids[name], name)
        return cls.of(name, **{**grids[name].model_dump(), "runs": runs})

    @property
    def methods(self) -> tuple[str, ...]:
        return tuple(self.spec.methods)

    @property
    def strategies(self) -> tuple[str, ...]:
        return tuple(self.spec.strategies)

    @property
    def epsilons(self) -> tuple[float, ...] | None:
        return None if self.spec.epsilons is None else tuple(self.spec.epsilons)

    @property
    def region_counts(self) -> tuple[int, ...] | None:
        return None if self.spec.region_counts is None else tuple(self.spec.region_counts)

    @property
    def runs(self) -> int:
        return self.spec.runs

    def validate(self) -> None:
        """ConfigError (one line) for a name no registry knows (a plug-in's must be loaded
        by now); the values were checked when the spec was made."""
        if name_problem(self.name) is not None:  # it names the report's files of this grid
            raise ConfigError(f"grid {self.name!r}: not a grid name ({name_problem(self.name)})")
        check_registered(f"grid {self.name!r}: methods", self.methods, former_names())
        # the online teachers' names are known before latentim.online (a layer above this
        # one) has registered their loops: run_grid refuses to run them until it has
        online = (*online_names(), *(n for n in ONLINE_TEACHERS if n not in ONLINE_RUNNERS))
        check_registered(
            f"grid {self.name!r}: strategies", self.strategies, (*strategy_names(), *online)
        )

    def expand(self, config: LatentIMConfig) -> list[RunSpec]:
        """The grid's runs, run ids 0..n-1; seeds depend on the cell and repetition only."""
        self.validate()
        ex = config.exploration
        specs: list[RunSpec] = []
        for k in self.region_counts or (ex.n_regions,):
            for eps in self.epsilons or (ex.epsilon,):
                for strategy in self.strategies:
                    for method in self.methods:
                        cell = f"{self.name}/{method}/{strategy}/{eps}/{k}"
                        for rep in range(self.runs):
                            seed = run_seed(config.seed, cell, rep)
                            sgs = -1
                            if strategy == "sgs":
                                if ex.sgs_region is not None:
                                    sgs = ex.sgs_region
                                else:
                                    sgs = int(stream(seed, "sgs").integers(k))
                            specs.append(
                                RunSpec.from_config(
                                    ex,
                                    run_id=len(specs),
                                    method=method,
                                    strategy=strategy,
                                    epsilon=float(eps),
                                    n_regions=k,
                                    seed=seed,
                                    sgs_region=sgs,
                                    grid=self.name,
                                )
                            )
        return specs

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **self.spec.model_dump()}


def named_grid(config: LatentIMConfig, name: str, runs: int | None = None) -> Grid:
    """The grid ``name`` of ``config.exploration.grids`` (fig8_2, table8_1, table8_2,
    strategies), optionally with another number of runs per cell."""
    return Grid.named(config, name, runs)


def shards_of(
    specs: Sequence[RunSpec], shard_runs: int, online: Sequence[str] = ()
) -> list[list[RunSpec]]:
    """Consecutive runs, ``shard_runs`` a shard; a run of an ``online`` strategy (a loop of
    its own, shards.ONLINE_RUNNERS) never shares a shard with a lockstep one."""
    shards: list[list[RunSpec]] = []
    for spec in specs:
        kind = spec.strategy in online
        if (
            not shards
            or len(shards[-1]) >= shard_runs
            or (shards[-1][0].strategy in online) != kind
        ):
            shards.append([])
        shards[-1].append(spec)
    return shards


def _experiment_header(
    config: LatentIMConfig, inputs: Path, grid: Grid, n_runs: int
) -> dict[str, Any]:
    header = {
        "grid": grid.to_dict(),
        "n_runs": n_runs,
        "inputs": {"path": str(inputs.resolve()), "sha256": file_sha256(inputs)},
        "config": config.model_dump(mode="json"),
        # the install that ran the grid; each run's training kernel build is in runs.parquet
        PROVENANCE_KEY: library_versions(),
        "latentim": code_provenance(),  # version, and commit or "installed from a wheel"
    }
    if loaded_plugins():  # whose formers and strategies the names may be
        header["plugins"] = list(loaded_plugins())
    return header


def _with_defaults(stored: Any, defaults: Any) -> Any:
    """``stored`` with every key it lacks taken from ``defaults`` (recursively)."""
    if not isinstance(stored, dict) or not isinstance(defaults, dict):
        return stored
    out = {k: _with_defaults(v, defaults[k]) if k in defaults else v for k, v in stored.items()}
    out.update({k: v for k, v in defaults.items() if k not in stored})
    return out


def _resumable(config: Any) -> Any:
    """What a resumed experiment must share with the folder's record: the config without
    the grid table (the grid run is compared by its own spec; other grids' entries change
    none of its bytes), and with the schema's defaults for keys a folder written before
    they existed lacks (an added field's default keeps the earlier behaviour: the demo
    fingerprint test holds every addition to that)."""
    if not isinstance(config, dict):
        return config
    full = _with_defaults(config, LatentIMConfig().model_dump(mode="json"))
    full = comparable_config(full)
    if isinstance(full.get("exploration"), dict):
        full["exploration"] = {k: v for k, v in full["exploration"].items() if k != "grids"}
    return full


def _check_or_write_header(out_dir: Path, header: dict[str, Any]) -> None:
    path = out_dir / EXPERIMENT_FILE
    if path.is_file():
        try:
            old = safe_load(path.read_text()) or {}
        except yaml.YAMLError:
            old = {}
        same = all(old.get(k) == header[k] for k in ("grid", "n_runs")) and (
            old.get("inputs", {}).get("sha256") == header["inputs"]["sha256"]
        )  # a resume may change exploration.shard_runs: the runs are the same
        same = same and _resumable(old.get("config")) == _resumable(header["config"])
        if not same:
            raise DataError(
                f"{path}: {out_dir} already holds a different experiment (grid, config or "
                "inputs differ); choose another --out or delete the folder"
            )
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(path, yaml.safe_dump(header, sort_keys=False))


def _copy_regions(inputs: Path, out_dir: Path, specs: Sequence[RunSpec]) -> None:
    source = inputs.parent / REGIONS_FILE
    if not source.is_file():
        return
    regions = pd.read_parquet(source)
    wanted = {(s.method, s.n_regions) for s in specs}
    keep = [(m, k) in wanted for m, k in zip(regions["method"], regions["n_regions"], strict=True)]
    regions[keep].to_parquet(out_dir / REGIONS_FILE, index=False)


def empty_label_arrays(
    inputs: Path, specs: Sequence[RunSpec], data: ExplorationData | None = None
) -> dict[str, list[int]]:
    """The label arrays the runs need that have empty regions, with those regions;
    DataError naming the file for any other unusable label array."""
    data = load_inputs(inputs) if data is None else data
    out = {}
    variants = {
        labels_key(s.method, s.n_regions) for s in specs if s.method in EFFECT_SPACE_VARIANTS
    }
    for key, k in sorted({(s.labels_key, s.n_regions) for s in specs}):
        if key in variants and key not in data.labels:  # analysis formers: fitted when asked
            raise DataError(
                f"{inputs}: no label array {key!r}: EffectIM's effect-space variants are fitted"
                " only when asked; refit with --set 'representation.regions."
                f"effect_space_variants=[{','.join(EFFECT_SPACE_VARIANTS)}]'"
            )
        try:
            empty = data.empty_regions(key, k)
        except DataError as err:
            raise DataError(f"{inputs}: {str(err).removeprefix('inputs: ')}") from None
        if empty:
            out[key] = empty
    return out


def check_labels(inputs: Path, specs: Sequence[RunSpec]) -> dict[str, list[Any]]:
    """The region points of every usable label array the runs need (those with an empty
    region are left out: :func:`run_grid` skips their runs); DataError naming the file."""
    empty = empty_label_arrays(inputs, specs)
    data = load_inputs(inputs)
    return {
        key: data.region_points(key, k)
        for key, k in sorted({(s.labels_key, s.n_regions) for s in specs})
        if key not in empty
    }


def skipped_cells(
    inputs: Path, specs: Sequence[RunSpec], empty: dict[str, list[int]]
) -> list[dict[str, Any]]:
    """One record per grid cell whose label array has an empty region: the report shows
    the cell as such instead of a number. The reason comes from the models folder's
    manifest (``empty_regions``, written by ``latentim fit``) when there is one."""
    reasons: dict[str, str] = {}
    manifest = inputs.parent / MANIFEST_FILE
    if manifest.is_file():
        try:
            for e in json.loads(manifest.read_text()).get("empty_regions", []):
                reasons[labels_key(e["method"], e["n_regions"])] = str(e["reason"])
        except (ValueError, KeyError, TypeError, AttributeError):
            pass  # an unreadable reason is not worth failing the grid for
    cells: dict[tuple[str, str, float, int], dict[str, Any]] = {}
    for s in specs:
        if s.labels_key not in empty:
            continue
        cell = (s.method, s.strategy, s.epsilon, s.n_regions)
        if cell not in cells:
            cells[cell] = {
                "method": s.method,
                "strategy": s.strategy,
                "epsilon": s.epsilon,
                "n_regions": s.n_regions,
                "runs": 0,
                "empty_regions": empty[s.labels_key],
                "reason": reasons.get(s.labels_key, "the region(s) hold no interactions"),
            }
        cells[cell]["runs"] += 1
    return list(cells.values())


def small_regions(config: LatentIMConfig, inputs: Path, specs: Sequence[RunSpec]) -> list[str]:
    """Regions with fewer points than K: their FM takes every point, then starts a new pass."""
    notes = []
    for key, points in check_labels(inputs, specs).items():
        for m, pts in enumerate(points):
            if len(pts) < config.exploration.K:
                notes.append(f"{key} region {m}: {len(pts)} points < K = {config.exploration.K}")
    return notes


def small_regions_note(notes: Sequence[str], k: int) -> str:
    """The notes of :func:`small_regions` as one line: how many, and the first of them.

    >>> note = small_regions_note(["labels_latent_k5 region 0: 22 points < K = 128",
    ...                            "labels_state_k5 region 3: 20 points < K = 128"], 128)
    >>> note.split(";")[0]
    'note: 2 regions hold fewer points than K = 128 (labels_latent_k5 region 0: 22 points, ...)'
    """
    if len(notes) == 1:
        return f"note: {notes[0]}; its FM takes every point, then starts a new pass"
    first = notes[0].split(" < ")[0]
    return (
        f"note: {len(notes)} regions hold fewer points than K = {k} ({first}, ...); their FMs "
        "take every point, then start a new pass (-v lists them)"
    )


class _NoBar:
    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, *args: Any, **kwargs: Any) -> int:
        return 0

    def update(self, *args: Any, **kwargs: Any) -> None:
        return None

    def advance(self, *args: Any, **kwargs: Any) -> None:
        return None


def _progress_bar(show: bool) -> Any:
    if not show:
        return _NoBar()
    from rich.progress import (
        BarColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from latentim.progress import progress_bar

    return progress_bar(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TextColumn("{task.fields[runs]}"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )


def run_grid(
    config: LatentIMConfig,
    inputs: Path,
    out_dir: Path,
    grid: Grid,
    n_jobs: int = 1,
    progress: bool = True,
    on_shard: Callable[[int, int, float], None] | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Run ``grid`` on ``inputs`` (MODELS folder or its npz) into ``out_dir``; returns it.

    ``n_jobs`` local processes over shards (``<= 0``: all cores), or with
    ``backend='dask'`` the workers of the cluster at ``scheduler``: each shard is a task,
    the inputs go to every worker once, and the shards' records come back here to be
    written, so that the files are the same bytes whichever backend ran them.
    ``on_shard(done, total, seconds)`` is called after each shard is written. Finished
    shards of an earlier, interrupted call with the same grid, config and inputs are
    kept and skipped. ``log`` gets one line per worker naming its training kernel
    (Dask; default: the ``latentim`` logger).

    The models folder is read under its shared lock from start to end: a ``fit`` into
    it meanwhile is refused, so that the runs and the copied ``regions.parquet`` come
    from one fit.
    """
    folder = inputs_file(Path(inputs)).parent
    with reader_lock(folder, f"--inputs {folder}"):
        return _run_grid(
            config, inputs, out_dir, grid, n_jobs, progress, on_shard, backend, scheduler, log
        )


def _run_grid(
    config: LatentIMConfig,
    inputs: Path,
    out_dir: Path,
    grid: Grid,
    n_jobs: int = 1,
    progress: bool = True,
    on_shard: Callable[[int, int, float], None] | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    log: Callable[[str], None] | None = None,
) -> Path:
    """:func:`run_grid`, with the inputs' lock held."""
    inputs = inputs_file(Path(inputs))
    out_dir = Path(out_dir)
    say = log if log is not None else logging.getLogger("latentim").info
    all_specs = grid.expand(config)
    unregistered = sorted({s.strategy for s in all_specs} - set(strategy_names() + online_names()))
    if unregistered:  # the online teachers, before latentim.online registered their loops
        raise ConfigError(
            f"grid {grid.name!r}: strategies {unregistered} are run by latentim.online's "
            "loops: `import latentim.online` before run_grid (the CLI does)"
        )
    data = load_inputs(inputs)
    # A cell whose regions include an empty one is skipped and recorded, not refused.
    empty = empty_label_arrays(inputs, all_specs, data)  # fails early on unusable inputs
    specs = [s for s in all_specs if s.labels_key not in empty]
    if not specs:
        raise DataError(
            f"{inputs}: every run of grid {grid.name!r} needs a label array with an empty"
            f" region ({', '.join(f'{k}: {v}' for k, v in empty.items())}); refit with fewer"
            " regions or another region former"
        )
    header = _experiment_header(config, inputs, grid, len(all_specs))
    if empty:
        header["skipped_cells"] = skipped_cells(inputs, all_specs, empty)
    shards = shards_of(specs, config.exploration.shard_runs, online_names())
    # Connected (or refused) before anything is written.
    with open_pool(backend, n_jobs, scheduler) as pool:
        # warned once the backend is known good: a refusal stays one line
        unrouted = sorted({s.labels_key for s in specs} - set(data.routed))
        if config.exploration.decomposed_probes and unrouted:
            logging.getLogger("latentim").warning(
                f"{inputs.parent}: no (S, A) routing of {', '.join(unrouted)} (models fitted"
                " before routing.npz existed): the routed probe columns are NaN; refit the"
                " models (`latentim fit`) to get them"
            )
        _check_or_write_header(out_dir, header)
        folders = [out_dir / SHARDS_DIR / f"shard_{i:04d}" for i in range(len(shards))]
        decomposed = config.exploration.decomposed_probes
        todo = [
            i
            for i, f in enumerate(folders)
            if not shard_done(f, [s.run_id for s in shards[i]], decomposed)
        ]
        for i in todo:  # a shard interrupted while writing is started again
            if folders[i].exists():
                shutil.rmtree(folders[i])
        if todo:
            _run_shards(config, grid, data, shards, folders, todo, pool, progress, on_shard, say)
    merge_shards(folders, out_dir, config.exploration.decomposed_probes)
    _copy_regions(inputs, out_dir, all_specs)  # skipped cells too: their empty regions
    return out_dir


def _run_shards(
    config: LatentIMConfig,
    grid: Grid,
    data: ExplorationData,
    shards: Sequence[list[RunSpec]],
    folders: Sequence[Path],
    todo: Sequence[int],
    pool: Pool,
    progress: bool,
    on_shard: Callable[[int, int, float], None] | None,
    say: Callable[[str], None],
) -> None:
    """Hand the shards ``todo`` to ``pool`` and write each outcome here as it arrives."""
    specs = [s for shard in shards for s in shard]
    if isinstance(pool, DaskPool):
        say(pool.describe())
    config_dict = config.model_dump(mode="json")
    names = sorted({s.strategy for s in specs})
    online = {name: ONLINE_RUNNERS[name] for name in names if name in ONLINE_RUNNERS}
    user_strategies = {
        name: STRATEGIES[name]
        for name in names
        if name not in BUILTIN_STRATEGIES and name not in online
    }
    jobs = [ShardJob(i, config_dict, shards[i], user_strategies, online) for i in todo]
    steps_per_shard = config.exploration.K // config.exploration.kappa + config.exploration.steps
    start = time.perf_counter()
    waiting = list(todo)  # in the order the pool hands them out
    seen: dict[str, str] = {}
    with _progress_bar(progress and on_shard is None) as bar:
        task = bar.add_task(
            f"{grid.name}: {len(specs)} runs", total=len(shards) * steps_per_shard, runs=""
        )
        tracker = GridProgress(bar, task, [len(s) for s in shards], steps_per_shard)
        tracker.finished_before([i for i in range(len(shards)) if i not in set(todo)])
        if not pool.reports:
            tracker.handed_out(waiting[: pool.slots])
        outcomes: Generator[ShardOutcome, None, None] = pool.imap(
            run_shard,
            jobs,
            shared=needed_inputs(data, specs),
            ordered=False,
            on_message=tracker.on_message,
        )
        with closing(outcomes):  # stopped early: the pool cancels what is left, now
            for outcome in outcomes:
                _write_outcome(outcome, folders, tracker, waiting, pool, seen, say)
                if on_shard is not None:
                    on_shard(len(tracker.done), len(shards), time.perf_counter() - start)


def _write_outcome(
    outcome: ShardOutcome,
    folders: Sequence[Path],
    tracker: GridProgress,
    waiting: list[int],
    pool: Pool,
    seen: dict[str, str],
    say: Callable[[str], None],
) -> None:
    """Write one shard here, count it, and say a worker's kernel the first time."""
    write_shard(outcome.results, folders[outcome.index], kernel=outcome.kernel)
    tracker.finished(outcome.index)
    waiting.remove(outcome.index)
    if not pool.reports:
        tracker.handed_out(waiting[: pool.slots])
    if pool.remote and seen.get(outcome.worker) != outcome.kernel:
        seen[outcome.worker] = outcome.kernel
        why = f" ({outcome.why_torch})" if outcome.why_torch else ""
        say(f"worker {outcome.worker} ({outcome.host}): {outcome.kernel}{why}")
