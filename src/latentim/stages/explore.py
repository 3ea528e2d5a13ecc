"""``explore``: an exploration grid run in lockstep into an experiment folder (Chapter 8)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from latentim.config import ConfigError, LatentIMConfig
from latentim.contract import CUSTOM_GRID, FIG8_2, PROBES_FILE, RUNS_FILE
from latentim.parallel import check_backend

if TYPE_CHECKING:
    from latentim.exploration.runner import Grid

LOG = logging.getLogger("latentim")


def _split(value: str | None, kind: type, flag: str) -> tuple | None:
    if value is None:
        return None
    try:
        items = tuple(kind(v.strip()) for v in value.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{flag} {value!r}: expected a comma-separated list") from None
    if not items:
        raise ConfigError(f"{flag} {value!r}: empty list")
    return items


def build_grid(
    config: LatentIMConfig,
    name: str | None = None,
    *,
    runs: int | None = None,
    methods: Sequence[str] | None = None,
    strategies: Sequence[str] | None = None,
    epsilons: str | None = None,
    region_counts: str | None = None,
) -> Grid:
    """The named grid (default fig8_2) with the given axes over it; a grid with axes
    given and no name is the custom grid. ``epsilons``/``region_counts``: comma lists."""
    from latentim.exploration.runner import Grid

    base = Grid.named(config, name or FIG8_2, runs=runs)
    custom: dict[str, tuple | None] = {
        "methods": tuple(methods) if methods is not None else None,
        "strategies": tuple(strategies) if strategies is not None else None,
        "epsilons": _split(epsilons, float, "--epsilons"),
        "region_counts": _split(region_counts, int, "--region-counts"),
    }
    given = {k: v for k, v in custom.items() if v is not None}
    if runs is not None and runs < 1:
        raise ConfigError(f"--runs {runs}: must be >= 1")
    return Grid.of(
        name=base.name if (name or not given) else CUSTOM_GRID,
        methods=given.get("methods", base.methods),
        strategies=given.get("strategies", base.strategies),
        epsilons=given.get("epsilons", base.epsilons),
        region_counts=given.get("region_counts", base.region_counts),
        runs=base.runs,
    )


def run_explore(
    config: LatentIMConfig,
    inputs: Path,
    out: Path,
    grid: Grid,
    *,
    n_jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] = LOG.info,
) -> Path:
    """Run (or resume) ``grid`` on the models folder ``inputs`` into ``out``; returns it."""
    check_backend(backend, scheduler)
    import latentim.online  # noqa: F401  (registers the online teachers: grid teachers)
    from latentim.exploration.inputs import inputs_file
    from latentim.exploration.runner import run_grid, small_regions, small_regions_note
    from latentim.outputs import EXPLORE, check_output_path, refuse_other_outputs, writing_folder

    specs = grid.expand(config)
    # Every refusal (the output folder, the inputs) comes before the native kernel's build
    # (seconds) and before any note; nothing is written before the folder's lock.
    refuse_other_outputs(check_output_path(out), EXPLORE.owner)
    small = small_regions(config, inputs_file(inputs), specs)
    with writing_folder(out, EXPLORE):  # lock, never overwrite a file explore did not write
        if backend != "dask":  # on Dask each worker builds it or falls back: run_grid says
            # Built here, once, before the workers start: they find it in the cache, and
            # engine_kernel=native fails before any run does.
            from latentim.exploration.engine import kernel_label, select_kernel

            kernel = select_kernel(
                config.exploration.engine_kernel, config.exploration.hidden_units
            )
            # the torch fallback of `auto` is 2.5x slower: worth a line even with -q
            fell_back = kernel is None and config.exploration.engine_kernel != "torch"
            LOG.log(
                logging.WARNING if fell_back else logging.INFO,
                f"training kernel: {kernel_label(kernel)}",
            )
        if small:
            LOG.info(small_regions_note(small, config.exploration.K))
            for note in small:
                LOG.debug(f"note: {note}")
        return run_grid(
            config,
            inputs,
            out,
            grid,
            n_jobs=n_jobs,
            progress=progress,
            backend=backend,
            scheduler=scheduler,
            log=log,
        )


def explore_summary(exp: Path, seconds: float) -> list[str]:
    """The runs, the time and each cell's final weighted MSE (mean ± sd over runs)."""
    import pandas as pd

    from latentim.report.records import weighted_probe_errors

    weighted = weighted_probe_errors(pd.read_parquet(exp / PROBES_FILE))
    last = weighted[weighted["step"] == weighted["step"].max()]
    per_run = last.set_index("run_id")["wmse"].rename("weighted_mse")
    runs_df = pd.read_parquet(exp / RUNS_FILE)
    table = runs_df.set_index("run_id").join(per_run)
    summary = table.groupby(["method", "strategy", "epsilon", "n_regions"])["weighted_mse"]
    lines = [f"{len(runs_df)} runs in {seconds:.1f} s -> {exp}"]
    for key, values in summary:
        lines.append(
            f"  {'/'.join(str(k) for k in key)}: final weighted MSE "
            f"{values.mean():.6f} ± {values.std(ddof=1) if len(values) > 1 else 0:.6f} "
            f"(n={len(values)})"
        )
    exhausted = int(runs_df["n_exhausted_regions"].sum())
    if exhausted:
        LOG.info(f"note: {exhausted} region(s) ran out of new points during runs")
    return lines
