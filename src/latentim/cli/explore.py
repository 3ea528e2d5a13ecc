"""``latentim explore``: run an exploration grid in lockstep into an experiment folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from latentim.cli.log import LOG_NAME, result, start_logging
from latentim.cli.options import (
    DEFAULT_JOBS,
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
    out_option,
)
from latentim.contract import (
    ANALYSIS_GRIDS,
    FIG8_2,
    ONLINE_TEACHERS,
    SHIPPED_METHODS,
    THESIS_GRIDS,
)
from latentim.stages import load_config
from latentim.stages.explore import build_grid, explore_summary, run_explore

# Listed in --help; others pass to the grid, which knows the registered ones.
GRID = Choice("--grid", (*THESIS_GRIDS, *ANALYSIS_GRIDS), open_=True)
METHODS = Choice("--methods", SHIPPED_METHODS, many=True, open_=True)
STRATEGIES = Choice(
    "--strategies",
    ("ime", "fc", "sgs", "random", "exp3", "exp3s", "alp_greedy", "alp_prop", *ONLINE_TEACHERS),
    many=True,
    open_=True,
)


def explore(
    inputs: Annotated[Path, typer.Option("--inputs", help="MODELS folder of `latentim fit`")],
    out: Annotated[Path, out_option("experiment folder (resumed if it holds this grid)")],
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    grid_name: Annotated[
        str | None,
        GRID.option("--grid", help=f"a named grid of the config [default: {FIG8_2}]"),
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

    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    grid = build_grid(
        cfg,
        grid_name,
        runs=runs,
        methods=methods,
        strategies=strategies,
        epsilons=epsilons,
        region_counts=region_counts,
    )
    start = time.perf_counter()
    exp = run_explore(
        cfg,
        inputs,
        out,
        grid,
        n_jobs=n_jobs,
        backend=backend,
        scheduler=scheduler,
        progress=not quiet,
    )
    for line in explore_summary(exp, time.perf_counter() - start):
        result(line)


def register(app: typer.Typer) -> None:
    app.command("explore")(explore)
