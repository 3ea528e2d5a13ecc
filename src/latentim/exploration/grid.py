"""The experiment runner (the edge): a grid of runs -> lockstep shards -> an experiment folder.

``run_grid`` expands a :class:`Grid` into runs, cuts them into shards of
``exploration.shard_runs`` runs, advances each shard's runs in lockstep (``n_jobs``
processes over shards), writes each finished shard at once, and merges the shards into
``runs.parquet``, ``steps.parquet`` and ``probes.parquet``. Rerunning the same command
skips the finished shards, so an interrupted experiment resumes where it stopped.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from latentim.config import LatentIMConfig, comparable_config
from latentim.config.base import ConfigError
from latentim.errors import DataError
from latentim.exploration.inputs import file_sha256, inputs_file, load_inputs
from latentim.exploration.records import merge_shards, shard_done, write_shard
from latentim.exploration.spec import RunSpec
from latentim.exploration.strategies import (
    BUILTIN_STRATEGIES,
    STRATEGIES,
    StrategyFactory,
    register_strategy,
)
from latentim.exploration.streams import run_seed, stream
from latentim.parallel import parallel_imap

METHODS = ("latent", "effect", "state", "action", "random")


@dataclass(frozen=True)
class Grid:
    """Every combination of methods x strategies x epsilons x region counts, ``runs`` each.

    ``None`` for epsilons / region_counts means the config's single value.

    >>> g = Grid(name="demo", methods=("latent", "effect"), runs=2)
    >>> len(g.expand(LatentIMConfig()))
    4
    """

    name: str = "custom"
    methods: tuple[str, ...] = ("latent",)
    strategies: tuple[str, ...] = ("ime",)
    epsilons: tuple[float, ...] | None = None
    region_counts: tuple[int, ...] | None = None
    runs: int = 30

    @classmethod
    def named(cls, config: LatentIMConfig, name: str, runs: int | None = None) -> Grid:
        """One of ``config.exploration.grids`` (fig8_2, table8_1, table8_2, strategies)."""
        grids = config.exploration.grids
        if name not in grids:
            raise ConfigError(f"--grid {name!r} is unknown; the config defines {', '.join(grids)}")
        spec = grids[name]
        return cls(
            name=name,
            methods=tuple(spec.methods),
            strategies=tuple(spec.strategies),
            epsilons=tuple(spec.epsilons) if spec.epsilons is not None else None,
            region_counts=tuple(spec.region_counts) if spec.region_counts is not None else None,
            runs=runs if runs is not None else spec.runs,
        )

    def validate(self) -> None:
        bad_methods = [m for m in self.methods if m not in METHODS]
        if bad_methods:
            raise ConfigError(f"methods {bad_methods} unknown; choose from {', '.join(METHODS)}")
        bad = [s for s in self.strategies if s not in STRATEGIES]
        if bad:
            raise ConfigError(f"strategies {bad} unknown; choose from {', '.join(STRATEGIES)}")
        for eps in self.epsilons or ():
            if not 0.0 <= eps <= 1.0:
                raise ConfigError(f"epsilon {eps} is outside [0, 1]")
        for k in self.region_counts or ():
            if k < 1:
                raise ConfigError(f"region count {k} must be >= 1")
        if self.runs < 1:
            raise ConfigError(f"runs = {self.runs} must be >= 1")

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
                                RunSpec(
                                    run_id=len(specs),
                                    method=method,
                                    strategy=strategy,
                                    epsilon=float(eps),
                                    n_regions=k,
                                    seed=seed,
                                    sgs_region=sgs,
                                    theta=ex.theta,
                                    K=ex.K,
                                    kappa=ex.kappa,
                                    steps=ex.steps,
                                    grid=self.name,
                                )
                            )
        return specs

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def named_grid(config: LatentIMConfig, name: str, runs: int | None = None) -> Grid:
    """The grid ``name`` of ``config.exploration.grids`` (fig8_2, table8_1, table8_2,
    strategies), optionally with another number of runs per cell."""
    return Grid.named(config, name, runs)


def shards_of(specs: Sequence[RunSpec], shard_runs: int) -> list[list[RunSpec]]:
    return [list(specs[i : i + shard_runs]) for i in range(0, len(specs), shard_runs)]


def _run_shard(
    job: tuple[dict[str, Any], str, list[RunSpec], str, dict[str, StrategyFactory]],
    on_step: Callable[[int], None] | None = None,
) -> str:
    """Run one shard in this process and write it (top level so that loky can pickle it)."""
    import torch

    from latentim.config import load_config_dict
    from latentim.exploration.engine import LockstepEngine

    config_dict, inputs_path, specs, folder, user_strategies = job
    # A worker process starts with the built-in strategies only: the user's, registered
    # in the parent (even in a script's __main__), travel with the job (cloudpickle).
    for name, factory in user_strategies.items():
        register_strategy(name, factory)
    config = load_config_dict(config_dict)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.exploration.torch_threads)
    try:
        data = load_inputs(Path(inputs_path))
        results = LockstepEngine(data, specs, config.exploration).run(on_step=on_step)
        write_shard(results, Path(folder))
    finally:
        torch.set_num_threads(threads)
    return folder


def _experiment_header(
    config: LatentIMConfig, inputs: Path, grid: Grid, n_runs: int
) -> dict[str, Any]:
    return {
        "grid": grid.to_dict(),
        "n_runs": n_runs,
        "inputs": {"path": str(inputs.resolve()), "sha256": file_sha256(inputs)},
        "config": config.model_dump(mode="json"),
    }


def _check_or_write_header(out_dir: Path, header: dict[str, Any]) -> None:
    path = out_dir / "experiment.yaml"
    if path.is_file():
        try:
            old = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError:
            old = {}
        same = all(old.get(k) == header[k] for k in ("grid", "n_runs")) and (
            old.get("inputs", {}).get("sha256") == header["inputs"]["sha256"]
        )  # a resume may change exploration.shard_runs: the runs are the same
        same = same and comparable_config(old.get("config")) == comparable_config(header["config"])
        if not same:
            raise DataError(
                f"{path}: {out_dir} already holds a different experiment (grid, config or "
                "inputs differ); choose another --out or delete the folder"
            )
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(header, sort_keys=False))
    tmp.replace(path)


def _copy_regions(inputs: Path, out_dir: Path, specs: Sequence[RunSpec]) -> None:
    source = inputs.parent / "regions.parquet"
    if not source.is_file():
        return
    regions = pd.read_parquet(source)
    wanted = {(s.method, s.n_regions) for s in specs}
    keep = [(m, k) in wanted for m, k in zip(regions["method"], regions["n_regions"], strict=True)]
    regions[keep].to_parquet(out_dir / "regions.parquet", index=False)


def check_labels(inputs: Path, specs: Sequence[RunSpec]) -> dict[str, list[Any]]:
    """The region points of every label array the runs need; DataError naming the file."""
    data = load_inputs(inputs)
    out = {}
    for key, k in sorted({(s.labels_key, s.n_regions) for s in specs}):
        try:
            out[key] = data.region_points(key, k)
        except DataError as err:
            raise DataError(f"{inputs}: {str(err).removeprefix('inputs: ')}") from None
    return out


def small_regions(config: LatentIMConfig, inputs: Path, specs: Sequence[RunSpec]) -> list[str]:
    """Regions with fewer points than K: their FM takes every point, then starts a new pass."""
    notes = []
    for key, points in check_labels(inputs, specs).items():
        for m, pts in enumerate(points):
            if len(pts) < config.exploration.K:
                notes.append(f"{key} region {m}: {len(pts)} points < K = {config.exploration.K}")
    return notes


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
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(),
        transient=False,
    )


def run_grid(
    config: LatentIMConfig,
    inputs: Path,
    out_dir: Path,
    grid: Grid,
    n_jobs: int = 1,
    progress: bool = True,
    on_shard: Callable[[int, int, float], None] | None = None,
) -> Path:
    """Run ``grid`` on ``inputs`` (MODELS folder or its npz) into ``out_dir``; returns it.

    ``on_shard(done, total, seconds)`` is called after each shard (the CLI's progress).
    Finished shards of an earlier, interrupted call with the same grid, config and
    inputs are kept and skipped.
    """
    inputs = inputs_file(Path(inputs))
    out_dir = Path(out_dir)
    specs = grid.expand(config)
    check_labels(inputs, specs)  # fail early, with one line, on unusable inputs
    _check_or_write_header(out_dir, _experiment_header(config, inputs, grid, len(specs)))
    shards = shards_of(specs, config.exploration.shard_runs)
    folders = [out_dir / "shards" / f"shard_{i:04d}" for i in range(len(shards))]
    todo = [i for i, f in enumerate(folders) if not shard_done(f, [s.run_id for s in shards[i]])]
    for i in todo:  # a shard interrupted while writing is started again
        if folders[i].exists():
            shutil.rmtree(folders[i])
    config_dict = config.model_dump(mode="json")
    user_strategies = {
        name: STRATEGIES[name]
        for name in sorted({s.strategy for s in specs})
        if name not in BUILTIN_STRATEGIES
    }
    jobs = [(config_dict, str(inputs), shards[i], str(folders[i]), user_strategies) for i in todo]
    start = time.perf_counter()
    done = len(shards) - len(todo)
    steps_per_shard = config.exploration.K // config.exploration.kappa + config.exploration.steps
    with _progress_bar(progress and on_shard is None) as bar:
        task = bar.add_task(f"{grid.name}: {len(specs)} runs", total=len(shards) * steps_per_shard)
        bar.update(task, completed=done * steps_per_shard)
        if n_jobs == 1:
            for job in jobs:
                _run_shard(job, on_step=lambda _s: bar.advance(task))
                done += 1
                if on_shard is not None:
                    on_shard(done, len(shards), time.perf_counter() - start)
        else:
            results: Iterator[str] = parallel_imap(_run_shard, jobs, n_jobs=n_jobs, ordered=False)
            for _ in results:
                done += 1
                bar.update(task, completed=done * steps_per_shard)
                if on_shard is not None:
                    on_shard(done, len(shards), time.perf_counter() - start)
    merge_shards(folders, out_dir)
    _copy_regions(inputs, out_dir, specs)
    return out_dir
