"""``latentim explore``: run an exploration grid in lockstep into an experiment folder."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated, Any

import typer

from latentim.cli.common import (
    DEFAULT_JOBS,
    LOG,
    LOG_NAME,
    BackendOpt,
    Choice,
    ConfigOpt,
    JobsOpt,
    LogFileOpt,
    QuietOpt,
    SchedulerOpt,
    SeedOpt,
    SetOpt,
    VerboseOpt,
    check_backend_options,
    out_option,
    resolve_config,
    result,
    start_logging,
)
from latentim.config import ConfigError
from latentim.contract import BUILTIN_METHODS, PROBES_FILE, RUNS_FILE

# Listed in --help; others pass to the grid, which knows the registered ones.
GRID = Choice("--grid", ("fig8_2", "table8_1", "table8_2", "strategies"), open_=True)
METHODS = Choice("--methods", BUILTIN_METHODS, many=True, open_=True)
STRATEGIES = Choice("--strategies", ("ime", "fc", "sgs", "random"), many=True, open_=True)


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


def explore(
    inputs: Annotated[Path, typer.Option("--inputs", help="MODELS folder of `latentim fit`")],
    out: Annotated[Path, out_option("experiment folder (resumed if it holds this grid)")],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    grid_name: Annotated[
        str | None,
        GRID.option("--grid", help="a named grid of the config [default: fig8_2]"),
    ] = None,
    methods: Annotated[
        Any, METHODS.option("--methods", help="region formers (yours too, once registered)")
    ] = None,
    runs: Annotated[int | None, typer.Option("--runs", help="runs per grid cell")] = None,
    epsilons: Annotated[
        str | None, typer.Option("--epsilons", help="comma list, e.g. 0,0.5,1")
    ] = None,
    strategies: Annotated[
        Any, STRATEGIES.option("--strategies", help="selection strategies (yours too)")
    ] = None,
    region_counts: Annotated[
        str | None, typer.Option("--region-counts", help="comma list, e.g. 2,3,5")
    ] = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Explore: bootstrapping, LP-driven steps and probes for every run of a grid."""
    import time

    import pandas as pd

    from latentim.analysis.record_reader import weighted_probe_errors
    from latentim.exploration.runner import Grid, run_grid, small_regions

    check_backend_options(backend, scheduler)
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = resolve_config(config, set_, seed)
    base = Grid.named(cfg, grid_name or "fig8_2", runs=runs)
    custom = {
        "methods": methods,
        "strategies": strategies,
        "epsilons": _split(epsilons, float, "--epsilons"),
        "region_counts": _split(region_counts, int, "--region-counts"),
    }
    given = {k: v for k, v in custom.items() if v is not None}
    if runs is not None and runs < 1:
        raise ConfigError(f"--runs {runs}: must be >= 1")
    name = base.name if (grid_name or not given) else "custom"
    grid = Grid(
        name=name,
        methods=given.get("methods", base.methods),
        strategies=given.get("strategies", base.strategies),
        epsilons=given.get("epsilons", base.epsilons),
        region_counts=given.get("region_counts", base.region_counts),
        runs=base.runs,
    )
    specs = grid.expand(cfg)
    from latentim.exploration.inputs import inputs_file

    kernel_line = None  # on Dask each worker builds it or falls back: run_grid says which
    if backend != "dask":
        # Built here, once, before the workers start: they find it in the cache, and
        # engine_kernel=native fails before any run does.
        from latentim.exploration.engine import kernel_label, select_kernel

        kernel = select_kernel(cfg.exploration.engine_kernel, cfg.exploration.hidden_units)
        kernel_line = f"training kernel: {kernel_label(kernel)}"
    for note in small_regions(cfg, inputs_file(inputs), specs):
        LOG.info(f"note: {note}; its FM takes every point, then starts a new pass")
    if kernel_line is not None:
        # the torch fallback of `auto` is 2.5x slower: worth a line even with -q
        fell_back = kernel is None and cfg.exploration.engine_kernel != "torch"
        LOG.log(logging.WARNING if fell_back else logging.INFO, kernel_line)
    start = time.perf_counter()
    from latentim.outputs import EXPLORE, writing_folder

    with writing_folder(out, EXPLORE):  # lock, never overwrite a file explore did not write
        exp = run_grid(
            cfg,
            inputs,
            out,
            grid,
            n_jobs=n_jobs,
            progress=not quiet,
            backend=backend,
            scheduler=scheduler,
            log=LOG.info,
        )
    seconds = time.perf_counter() - start
    weighted = weighted_probe_errors(pd.read_parquet(exp / PROBES_FILE))
    last = weighted[weighted["step"] == weighted["step"].max()]
    per_run = last.set_index("run_id")["wmse"].rename("weighted_mse")
    runs_df = pd.read_parquet(exp / RUNS_FILE)
    table = runs_df.set_index("run_id").join(per_run)
    summary = table.groupby(["method", "strategy", "epsilon", "n_regions"])["weighted_mse"]
    exhausted = int(runs_df["n_exhausted_regions"].sum())
    result(f"{len(runs_df)} runs in {seconds:.1f} s -> {exp}")
    for key, values in summary:
        result(
            f"  {'/'.join(str(k) for k in key)}: final weighted MSE "
            f"{values.mean():.6f} ± {values.std(ddof=1) if len(values) > 1 else 0:.6f} "
            f"(n={len(values)})"
        )
    if exhausted:
        LOG.info(f"note: {exhausted} region(s) ran out of new points during runs")


def register(app: typer.Typer) -> None:
    app.command("explore")(explore)
