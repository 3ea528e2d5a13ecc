"""``latentim iac`` and ``latentim iac-compare`` (Chapter 5). Owned by the IAC stage."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, cast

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
from latentim.config.iac import PE_AGGREGATES
from latentim.stages import load_config, run_iac, run_iac_readings

if TYPE_CHECKING:
    from latentim.iac.agent import Method

METHOD = Choice("--method", ("pe", "v"))
READINGS = Choice("--readings", PE_AGGREGATES, many=True)
OutOpt = Annotated[Path, out_option("output folder (runs, figures, summary.md; resumed)")]
SeedsOpt = Annotated[
    int | None, typer.Option("--seeds", help="runs per method (default: iac.n_seeds)")
]


def iac(
    method: Annotated[str, METHOD.option("--method", "-m", help="pe (PE-IAC) or v (V-IAC)")],
    out: OutOpt,
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run one IAC method (Chapter 5) over seeds; write its runs, figures and summary."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    path = run_iac(
        cfg,
        out,
        methods=[cast("Method", method)],
        seeds=seeds,
        n_jobs=n_jobs,
        progress=not quiet,
        backend=backend,
        scheduler=scheduler,
    )
    result(str(path))


def iac_compare(
    out: OutOpt,
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Run PE-IAC and V-IAC over seeds; write Figures 5.2-5.5 and the Mann-Whitney summary."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    path = run_iac(
        cfg,
        out,
        seeds=seeds,
        n_jobs=n_jobs,
        progress=not quiet,
        backend=backend,
        scheduler=scheduler,
    )
    result(str(path))


def iac_readings(
    out: OutOpt,
    readings: Annotated[
        Any,
        READINGS.option("--readings", help="pe_aggregate readings, comma-separated"),
    ] = ",".join(PE_AGGREGATES),
    seeds: SeedsOpt = None,
    config: ConfigOpt = "thesis",
    set_: SetOpt = None,
    seed: SeedOpt = None,
    n_jobs: JobsOpt = DEFAULT_JOBS,
    backend: BackendOpt = "loky",
    scheduler: SchedulerOpt = None,
    quiet: QuietOpt = False,
    verbose: VerboseOpt = 0,
    log_file: LogFileOpt = None,
) -> None:
    """Compare PE-IAC and V-IAC once per reading of PE-IAC's split rule; write the table."""
    start_logging(verbose, quiet, log_file, out / LOG_NAME)
    cfg = load_config(config, set_, seed)
    n = cfg.iac.n_seeds if seeds is None else seeds
    path = run_iac_readings(
        cfg,
        out,
        list(readings),
        seeds=seeds,
        n_jobs=n_jobs,
        progress=not quiet,
        command=f"latentim iac-readings --seeds {n} --config {config} --out {out}",
        backend=backend,
        scheduler=scheduler,
    )
    result(str(path))


def register(app: typer.Typer) -> None:
    """Add the Chapter 5 commands to the app."""
    app.command("iac")(iac)
    app.command("iac-compare")(iac_compare)
    app.command("iac-readings")(iac_readings)
